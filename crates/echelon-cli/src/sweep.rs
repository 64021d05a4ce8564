//! `echelon sweep`: N variants of a scenario in parallel (rayon), each determined by (scenario,
//! run index) alone, so the files do not depend on the number of threads. Ctrl-C stops starting
//! new runs; the rows already finished are written and the summary says it was interrupted.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use anyhow::{Context, Result, bail};
use echelon::sweep::{Vary, variant, wilson_95};
use echelon::{Algorithm, Mission, Scenario};
use rayon::prelude::*;
use serde_json::json;

use crate::files::atomic;
use crate::progress::Progress;
use crate::scenario::load;

/// One run's parameters and metrics: a line of `runs.csv`.
#[derive(Clone, Debug)]
pub struct Row {
    run: u64,
    algorithm: Algorithm,
    seed: u64,
    faults: String,
    success: bool,
    reason: String,
    gathering: u64,
    flight: u64,
    collisions: u64,
    min_separation: Option<f64>,
    max_error_pct: f64,
    recovery: Vec<u64>,
}

const HEADER: &str = "run,algorithm,seed,faults,success,reason,gathering_iterations,flight_iterations,collisions,min_separation,max_flight_pct,recovery_max";

impl Row {
    fn csv(&self) -> String {
        format!(
            "{},{},{},{},{},{},{},{},{},{},{},{}",
            self.run,
            self.algorithm,
            self.seed,
            self.faults,
            self.success,
            self.reason.replace(',', ";"),
            self.gathering,
            self.flight,
            self.collisions,
            self.min_separation
                .map(|v| v.to_string())
                .unwrap_or_default(),
            self.max_error_pct,
            self.recovery
                .iter()
                .max()
                .map(|v| v.to_string())
                .unwrap_or_default()
        )
    }
}

fn fly(s: Scenario, run: u64) -> Result<Row> {
    let algorithm = s.algorithm;
    let seed = s.seed;
    let r = Mission::new(s)?.without_frames().run();
    let m = &r.metrics;
    let faults = m
        .faults
        .iter()
        .map(|f| format!("{}:{}@{}", f.uav, f.kind.as_str(), f.iteration))
        .collect::<Vec<_>>()
        .join(" ");
    Ok(Row {
        run,
        algorithm,
        seed,
        faults,
        success: m.success,
        reason: r.outcome.reason.clone(),
        gathering: m.phases.gathering.iterations,
        flight: m.phases.flight.iterations,
        collisions: m.collisions,
        min_separation: m.min_separation,
        max_error_pct: m.formation_error.max_flight_pct,
        recovery: m
            .faults
            .iter()
            .filter_map(|f| Some(f.recovered? - f.reformed?))
            .collect(),
    })
}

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
            .map(|&(i, algorithm)| -> Result<Option<Row>> {
                if stop.load(Ordering::SeqCst) {
                    return Ok(None);
                }
                let mut s = variant(base, i, spec.vary)?;
                s.algorithm = algorithm;
                let row = fly(s, i)?;
                let n = done.fetch_add(1, Ordering::SeqCst) + 1;
                if let Ok(mut p) = progress.try_lock() {
                    p.set(n, "sweep");
                }
                Ok(Some(row))
            })
            .collect::<Result<Vec<Option<Row>>>>()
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
    let rows: Vec<Row> = results.into_iter().flatten().collect();

    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    atomic(out, "runs.csv", |w| {
        use std::io::Write;
        writeln!(w, "{HEADER}")?;
        rows.iter().try_for_each(|r| writeln!(w, "{}", r.csv()))
    })?;
    let mut summary = serde_json::Map::new();
    summary.insert("scenario".into(), json!(base.name));
    summary.insert("runs".into(), json!(spec.runs));
    summary.insert("completed".into(), json!(rows.len()));
    summary.insert("interrupted".into(), json!(interrupted));
    summary.insert(
        "vary".into(),
        json!({"faults": spec.vary.faults, "obstacles": spec.vary.obstacles}),
    );
    let mut table = String::new();
    let _ = writeln!(
        table,
        "{} — {} runs{}{}",
        base.name,
        spec.runs,
        if spec.vary.faults {
            ", random faults"
        } else {
            ""
        },
        if spec.vary.obstacles {
            ", obstacle jitter"
        } else {
            ""
        }
    );
    let _ = writeln!(
        table,
        "{:<5} {:>8} {:>18} {:>10} {:>14} {:>14} {:>20} {:>10}",
        "",
        "success",
        "95 % Wilson",
        "collisions",
        "flight med/p95",
        "recovery runs",
        "recovery med/p95/max",
        "max E %"
    );
    for &a in &spec.algorithms {
        let mine: Vec<&Row> = rows.iter().filter(|r| r.algorithm == a).collect();
        let n = mine.len() as u64;
        let ok = mine.iter().filter(|r| r.success).count() as u64;
        let (lo, hi) = wilson_95(ok, n);
        let collisions: u64 = mine.iter().map(|r| r.collisions).sum();
        let flights: Vec<u64> = mine
            .iter()
            .filter(|r| r.success)
            .map(|r| r.flight)
            .collect();
        let recovery: Vec<u64> = mine
            .iter()
            .flat_map(|r| r.recovery.iter().copied())
            .collect();
        let max_error = mine
            .iter()
            .filter(|r| r.success)
            .map(|r| r.max_error_pct)
            .fold(0.0, f64::max);
        let q = |v: &[u64], p: f64| quantile(v, p);
        summary.insert(
            a.to_string(),
            json!({
                "runs": n, "successes": ok, "success_rate": if n > 0 { ok as f64 / n as f64 } else { 0.0 },
                "wilson_95": [lo, hi], "collisions": collisions,
                "runs_with_collisions": mine.iter().filter(|r| r.collisions > 0).count(),
                "flight_iterations": {"median": q(&flights, 0.5), "p95": q(&flights, 0.95)},
                "recovery_iterations": {"count": recovery.len(), "median": q(&recovery, 0.5), "p95": q(&recovery, 0.95), "max": recovery.iter().max()},
                "max_flight_error_pct": max_error,
            }),
        );
        let fmt = |v: Option<u64>| v.map_or("-".to_string(), |v| v.to_string());
        let _ = writeln!(
            table,
            "{:<5} {:>7.2}% {:>18} {:>10} {:>14} {:>14} {:>20} {:>10.3}",
            a.to_string().to_uppercase(),
            if n > 0 {
                100.0 * ok as f64 / n as f64
            } else {
                0.0
            },
            format!("[{:.2}, {:.2}] %", 100.0 * lo, 100.0 * hi),
            collisions,
            format!("{}/{}", fmt(q(&flights, 0.5)), fmt(q(&flights, 0.95))),
            recovery.len(),
            format!(
                "{}/{}/{}",
                fmt(q(&recovery, 0.5)),
                fmt(q(&recovery, 0.95)),
                fmt(recovery.iter().max().copied())
            ),
            max_error
        );
    }
    atomic(out, "summary.json", |w| {
        serde_json::to_writer_pretty(&mut *w, &serde_json::Value::Object(summary))?;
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

/// The `p` quantile (nearest rank) of unsorted values; `None` when empty.
fn quantile(values: &[u64], p: f64) -> Option<u64> {
    if values.is_empty() {
        return None;
    }
    let mut v = values.to_vec();
    v.sort_unstable();
    let rank = ((p * v.len() as f64).ceil() as usize).clamp(1, v.len());
    Some(v[rank - 1])
}
