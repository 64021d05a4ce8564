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
use crate::scenario::{distinct, load};

/// Where a sweep flies and writes: `--out`, `--threads`, `--shard`.
pub struct Placement<'a> {
    pub out: Option<PathBuf>,
    pub threads: Option<usize>,
    pub shard: Option<&'a str>,
}

/// `echelon sweep`: the command line's choices (`--algorithm vlt|lt|both`, `--vary`) read into a
/// [`Sweep`], flown, and the summary table printed.
pub fn command(
    scenario: &str,
    runs: u64,
    algorithm: Option<&str>,
    vary: &[String],
    placement: Placement,
    quiet: bool,
) -> Result<ExitCode> {
    let Placement {
        out,
        threads,
        shard,
    } = placement;
    let base = load(scenario)?;
    let shard = shard.map(parse_shard).transpose()?;
    // The file's own algorithm unless told otherwise, as `run` and `seeds` fly it.
    let algorithm = algorithm.unwrap_or(base.algorithm.as_str());
    let algorithms = match algorithm {
        "both" => vec![Algorithm::Lt, Algorithm::Vlt],
        list => (list.split(','))
            .map(|a| a.trim().parse())
            .collect::<Result<Vec<Algorithm>, String>>()
            .map_err(|e| anyhow::anyhow!("--algorithm: {e}"))?,
    };
    distinct(&algorithms, "--algorithm")?;
    // Refused as the file would be if it named that algorithm (once each, not a run each).
    for &a in &algorithms {
        base.clone()
            .with_algorithm(a)
            .with_context(|| format!("--algorithm {a}"))?;
    }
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
    let out = out.unwrap_or_else(|| match shard {
        Some((i, n)) => crate::files::default_dir(format!("{}-sweep-{i}-of-{n}", base.name)),
        None => crate::files::default_dir(format!("{}-sweep", base.name)),
    });
    let spec = Sweep {
        runs,
        algorithms,
        vary: v,
        threads,
        shard,
    };
    let (table, interrupted) = sweep(&base, &spec, &out, quiet)?;
    print!("{table}");
    // Interrupted, its directory is whole but the sweep is not: 130, as `run` exits on Ctrl-C,
    // so that a batch job's shard cut short is not taken for a finished one.
    Ok(match interrupted {
        true => ExitCode::from(130),
        false => ExitCode::SUCCESS,
    })
}

/// `I/N` of `--shard`: shard I (0-based) of N.
fn parse_shard(text: &str) -> Result<(u64, u64)> {
    let parsed = text
        .split_once('/')
        .and_then(|(i, n)| Some((i.trim().parse().ok()?, n.trim().parse().ok()?)));
    match parsed {
        Some((i, n)) if n > 0 && i < n => Ok((i, n)),
        _ => bail!("--shard: expected I/N with 0 <= I < N (shard I of N, 0-based), got {text:?}"),
    }
}

/// What a sweep flies: how many runs of which algorithms, what varies, on how many threads,
/// and which share of the run indices (shard I of N flies the indices ≡ I mod N).
pub struct Sweep {
    pub runs: u64,
    pub algorithms: Vec<Algorithm>,
    pub vary: Vary,
    pub threads: Option<usize>,
    pub shard: Option<(u64, u64)>,
}

/// Runs the sweep, writes `runs.csv` and `summary.json` into `out`, returns the printed table
/// and whether Ctrl-C cut it short.
pub fn sweep(base: &Scenario, spec: &Sweep, out: &Path, quiet: bool) -> Result<(String, bool)> {
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = Arc::clone(&stop);
        // Only one handler per process; a second sweep in the same process keeps the first.
        let _ = ctrlc::set_handler(move || stop.store(true, Ordering::SeqCst));
    }
    let mine = |i: &u64| spec.shard.is_none_or(|(k, n)| i % n == k);
    // Every run's job and row are held: a count no memory holds is refused, not aborted on.
    let count = (spec.runs / spec.shard.map_or(1, |(_, n)| n))
        .saturating_add(1)
        .saturating_mul(spec.algorithms.len() as u64);
    let mut jobs: Vec<(u64, Algorithm)> = Vec::new();
    let too_many = || anyhow::anyhow!("--runs {}: more runs than this machine can hold", spec.runs);
    let reserve = usize::try_from(count).map_err(|_| too_many())?;
    jobs.try_reserve_exact(reserve).map_err(|_| too_many())?;
    jobs.extend(
        (0..spec.runs)
            .filter(mine)
            .flat_map(|i| spec.algorithms.iter().map(move |a| (i, *a))),
    );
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
    match spec.shard {
        // A shard's rows with what its summary needs beside them; `sweep-merge` writes the
        // summary of them all.
        Some(shard) => crate::merge::write_shard(out, &plan, base, shard, &rows, interrupted)?,
        None => atomic(out, "summary.json", |w| {
            serde_json::to_writer_pretty(&mut *w, &summary)?;
            std::io::Write::write_all(w, b"\n")
        })?,
    }
    let threads = spec.threads.unwrap_or_else(rayon::current_num_threads);
    let _ = writeln!(
        table,
        "{} runs in {seconds:.1} s on {threads} threads; files in {}",
        rows.len(),
        out.display()
    );
    if let Some((i, n)) = spec.shard {
        let _ = writeln!(
            table,
            "shard {i}/{n}: merge the shards' directories with `echelon sweep-merge`"
        );
    }
    if interrupted {
        let _ = writeln!(
            table,
            "interrupted (Ctrl-C): {} of {} runs finished and written",
            rows.len(),
            jobs.len()
        );
    }
    Ok((table, interrupted))
}
