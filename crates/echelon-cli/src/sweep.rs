//! `echelon sweep`: N variants of a scenario in parallel (rayon), each determined by (scenario,
//! run index) alone, so the files do not depend on the number of threads. Ctrl-C stops starting
//! new runs; the rows already finished are written and the summary says it was interrupted.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use anyhow::{Context, Result, bail};
use echelon::sweep::{HEADER, Plan, RunRow, Vary, summary, variant};
use echelon::{Algorithm, Scenario};
use rayon::prelude::*;

use crate::files::atomic;
use crate::progress::Progress;
use crate::scenario::load;

/// `echelon sweep`: the command line's choices (`--algorithm vlt|lt|both`, `--vary`) read into a
/// [`Sweep`], flown, and the summary table printed.
pub fn command(
    scenario: &str,
    runs: u64,
    algorithm: &str,
    vary: &[String],
    out: Option<PathBuf>,
    threads: Option<usize>,
    quiet: bool,
) -> Result<ExitCode> {
    let base = load(scenario)?;
    let algorithms = match algorithm {
        "both" => vec![Algorithm::Lt, Algorithm::Vlt],
        other => vec![
            other
                .parse()
                .map_err(|e: String| anyhow::anyhow!("--algorithm: {e}"))?,
        ],
    };
    let mut v = Vary::default();
    for what in vary {
        match what.as_str() {
            "faults" => v.faults = true,
            "obstacles" => v.obstacles = true,
            "spawn" => {}
            other => {
                bail!("--vary: unknown {other:?}, expected faults, obstacles or spawn")
            }
        }
    }
    let out = out.unwrap_or_else(|| PathBuf::from("runs").join(format!("{}-sweep", base.name)));
    let spec = Sweep {
        runs,
        algorithms,
        vary: v,
        threads,
    };
    print!("{}", sweep(&base, &spec, &out, quiet)?);
    Ok(ExitCode::SUCCESS)
}

/// What a sweep flies: how many runs of which algorithms, what varies, on how many threads.
pub struct Sweep {
    pub runs: u64,
    pub algorithms: Vec<Algorithm>,
    pub vary: Vary,
    pub threads: Option<usize>,
}

/// Runs the sweep, writes `runs.csv` and `summary.json` into `out`, returns the printed table.
pub fn sweep(base: &Scenario, spec: &Sweep, out: &Path, quiet: bool) -> Result<String> {
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = Arc::clone(&stop);
        // Only one handler per process; a second sweep in the same process keeps the first.
        let _ = ctrlc::set_handler(move || stop.store(true, Ordering::SeqCst));
    }
    let jobs: Vec<(u64, Algorithm)> = (0..spec.runs)
        .flat_map(|i| spec.algorithms.iter().map(move |a| (i, *a)))
        .collect();
    let done = AtomicU64::new(0);
    let progress = std::sync::Mutex::new(Progress::new(jobs.len() as u64, "runs", quiet));
    let started = std::time::Instant::now();
    let work = || {
        jobs.par_iter()
            .map(|&(i, algorithm)| -> Result<Option<RunRow>> {
                if stop.load(Ordering::SeqCst) {
                    return Ok(None);
                }
                let mut s = variant(base, i, spec.vary)?;
                s.algorithm = algorithm;
                let row = RunRow::fly(s, i)?;
                let n = done.fetch_add(1, Ordering::SeqCst) + 1;
                if let Ok(mut p) = progress.try_lock() {
                    p.set(n, "sweep");
                }
                Ok(Some(row))
            })
            .collect::<Result<Vec<Option<RunRow>>>>()
    };
    let results = match spec.threads {
        Some(t) => rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build()?
            .install(work)?,
        None => work()?,
    };
    progress.into_inner().map(Progress::finish).ok();
    let seconds = started.elapsed().as_secs_f64();
    let interrupted = results.iter().any(Option::is_none);
    let rows: Vec<RunRow> = results.into_iter().flatten().collect();

    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    atomic(out, "runs.csv", |w| {
        use std::io::Write;
        writeln!(w, "{HEADER}")?;
        rows.iter().try_for_each(|r| writeln!(w, "{}", r.csv()))
    })?;
    let plan = Plan {
        scenario: base.name.clone(),
        runs: spec.runs,
        algorithms: spec.algorithms.clone(),
        vary: spec.vary,
    };
    let (summary, mut table) = summary(&plan, &rows);
    atomic(out, "summary.json", |w| {
        serde_json::to_writer_pretty(&mut *w, &summary)?;
        std::io::Write::write_all(w, b"\n")
    })?;
    let threads = spec.threads.unwrap_or_else(rayon::current_num_threads);
    let _ = writeln!(
        table,
        "{} runs in {seconds:.1} s on {threads} threads; files in {}",
        rows.len(),
        out.display()
    );
    if interrupted {
        let _ = writeln!(
            table,
            "interrupted (Ctrl-C): {} of {} runs finished and written",
            rows.len(),
            jobs.len()
        );
    }
    Ok(table)
}
