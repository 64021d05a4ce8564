//! The commands that fly missions in this process: `run`, `compare` (LT against VLT, any
//! algorithms, or two planners), `seeds` and `cities`.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Result, bail};
use echelon::output::{
    write_frame, write_trajectory_header, write_vehicle_header, write_vehicle_row,
};
use echelon::planner::PlannerKind;
use echelon::{Algorithm, Mission, Run, Scenario};
use echelon_viz::{RunData, figures};

use crate::plot::plot_dir;
use crate::progress::Progress;
use crate::scenario::{configure, distinct, load};
use crate::{files, report};

/// Set by Ctrl-C during `run` (see [`run`]).
static STOP: AtomicBool = AtomicBool::new(false);

/// A run that Ctrl-C stopped.
#[derive(Debug)]
struct Interrupted;

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("interrupted")
    }
}

impl std::error::Error for Interrupted {}

/// `echelon run`: one mission, its summary on stdout, its files (and figures) in `out`.
pub fn run(
    scenario: &str,
    algorithm: Option<Algorithm>,
    seed: Option<u64>,
    out: Option<PathBuf>,
    plot: bool,
    record_every: u64,
    quiet: bool,
) -> Result<ExitCode> {
    let scenario = configure(load(scenario)?, algorithm, seed)?;
    let out = out.unwrap_or_else(|| default_out(&scenario));
    // Ctrl-C (or SIGTERM) ends the run between two steps, so that the files being streamed are
    // dropped (their temporary files with them) and the directory keeps its earlier ones.
    let _ = ctrlc::set_handler(|| STOP.store(true, Ordering::SeqCst));
    let run = match fly_streaming(scenario, quiet, &out, record_every) {
        Err(e) if e.is::<Interrupted>() => {
            eprintln!("interrupted: {} keeps the files it had", out.display());
            return Ok(ExitCode::from(130));
        }
        run => run?,
    };
    print!("{}", report::summary(&run));
    println!("files: {}", out.display());
    if plot {
        for f in plot_dir(&out)? {
            println!("figure: {}", f.display());
        }
    }
    Ok(exit_code(&run))
}

/// `echelon compare --planner A,B`: two planners on the same seed, the scenario's algorithm.
pub fn compare_planners(
    scenario: &str,
    seed: Option<u64>,
    out: Option<PathBuf>,
    plot: bool,
    planner: &[PlannerKind],
    quiet: bool,
) -> Result<ExitCode> {
    let base = configure(load(scenario)?, None, seed)?;
    let (mut a, mut b) = (base.clone(), base);
    a.planner = planner[0];
    b.planner = planner[1];
    let out = out.or_else(|| {
        plot.then(|| crate::files::default_dir(format!("{}-planners-seed{}", a.name, a.seed)))
    });
    let (da, db) = (planner[0].as_str(), planner[1].as_str());
    let into = |d: &str| out.as_ref().map(|o| o.join(d));
    let ra = fly_into(a, quiet, into(da).as_deref())?;
    let rb = fly_into(b, quiet, into(db).as_deref())?;
    print!(
        "{}",
        report::compare_labelled(&[(da, &ra), (db, &rb)], "planners side by side", false)
    );
    if let (true, Some(out)) = (plot, &out) {
        // Every run's figures, as `compare --plot` draws them, then the side by side.
        for d in [da, db] {
            plot_dir(&out.join(d))?;
        }
        let (a, b) = (RunData::load(&out.join(da))?, RunData::load(&out.join(db))?);
        for f in figures::plot_compare(&[&a, &b], out).map_err(|e| anyhow::anyhow!("{e}"))? {
            println!("figure: {}", f.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// `echelon compare`: LT and VLT on the same seed, side by side; or the `algorithms` given,
/// in their order.
pub fn compare(
    scenario: &str,
    seed: Option<u64>,
    out: Option<PathBuf>,
    plot: bool,
    algorithms: &[Algorithm],
    quiet: bool,
) -> Result<ExitCode> {
    distinct(algorithms, "--algorithms")?;
    let base = load(scenario)?;
    let chosen = !algorithms.is_empty();
    let algorithms = if chosen {
        algorithms
    } else {
        &[Algorithm::Lt, Algorithm::Vlt]
    };
    let scenarios = (algorithms.iter())
        .map(|&a| configure(base.clone(), Some(a), seed))
        .collect::<Result<Vec<_>>>()?;
    let first = &scenarios[0];
    let out = out.or_else(|| {
        plot.then(|| {
            crate::files::default_dir(format!("{}-compare-seed{}", first.name, first.seed))
        })
    });
    let mut runs = Vec::with_capacity(algorithms.len());
    for (a, s) in algorithms.iter().zip(scenarios) {
        let dir = out.as_ref().map(|o| o.join(a.as_str()));
        runs.push(fly_into(s, quiet, dir.as_deref())?);
    }
    let labelled: Vec<(&str, &Run)> = algorithms.iter().map(|a| heading(*a)).zip(&runs).collect();
    let title = if chosen {
        let names: Vec<&str> = algorithms.iter().map(|a| a.as_str()).collect();
        format!("{} side by side", names.join(", "))
    } else {
        "leader tracking vs consensus-based virtual leader tracking".to_string()
    };
    print!("{}", report::compare_labelled(&labelled, &title, true));
    if let (true, Some(out)) = (plot, &out) {
        let mut data = Vec::with_capacity(runs.len());
        for a in algorithms {
            plot_dir(&out.join(a.as_str()))?;
            data.push(RunData::load(&out.join(a.as_str()))?);
        }
        let data: Vec<&RunData> = data.iter().collect();
        for f in figures::plot_compare(&data, out).map_err(|e| anyhow::anyhow!("{e}"))? {
            println!("figure: {}", f.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// An algorithm's column heading.
fn heading(a: Algorithm) -> &'static str {
    match a {
        Algorithm::Vlt => "VLT",
        Algorithm::Lt => "LT",
        Algorithm::Flocking => "flocking",
    }
}

/// `echelon seeds`: one scenario over consecutive seeds, its statistics on stdout.
pub fn seeds(
    scenario: &str,
    algorithm: Option<Algorithm>,
    count: u64,
    first: u64,
    quiet: bool,
) -> Result<ExitCode> {
    let base = load(scenario)?;
    let seeds = seed_range(first, count)?;
    let mut runs = Vec::with_capacity(count as usize);
    let mut progress = Progress::new(count, "seeds", quiet);
    for seed in seeds {
        runs.push(Mission::new(configure(base.clone(), algorithm, Some(seed))?)?.run());
        progress.set(seed - first + 1, &format!("seed {seed}"));
    }
    progress.finish();
    print!("{}", report::seeds(&runs));
    Ok(ExitCode::SUCCESS)
}

/// `echelon cities`: generated city layouts, one per seed, their statistics on stdout.
pub fn cities(
    count: u64,
    first: u64,
    planner: Option<PlannerKind>,
    quiet: bool,
) -> Result<ExitCode> {
    let seeds = seed_range(first, count)?;
    let mut runs = Vec::with_capacity(count as usize);
    let mut progress = Progress::new(count, "cities", quiet);
    for seed in seeds {
        let mut s = crate::scenario::with_vehicle(echelon::generate::city(seed)?)?;
        if let Some(p) = planner {
            s.planner = p;
        }
        runs.push(Mission::new(s)?.run());
        progress.set(seed - first + 1, &format!("city {seed}"));
    }
    progress.finish();
    print!("{}", report::seeds(&runs));
    Ok(ExitCode::SUCCESS)
}

/// `--first` and `--count` as the seeds they name: the last is first + count - 1 (count is at
/// least 1), so u64::MAX itself is a seed.
fn seed_range(first: u64, count: u64) -> Result<std::ops::RangeInclusive<u64>> {
    match first.checked_add(count - 1) {
        Some(last) => Ok(first..=last),
        None => bail!(
            "--first {first} --count {count}: the seeds run past {}",
            u64::MAX
        ),
    }
}

/// Flies a mission to its end, with a progress bar on a terminal for long runs; `after_step`
/// sees the mission after every step.
fn fly_with(
    mut mission: Mission,
    label: &str,
    quiet: bool,
    mut after_step: impl FnMut(&Mission) -> Result<()>,
) -> Result<Mission> {
    let mut progress = Progress::new(mission.params().max_iterations, "iterations", quiet);
    while mission.step() {
        if STOP.load(Ordering::SeqCst) {
            return Err(Interrupted.into());
        }
        after_step(&mission)?;
        let t = mission.iteration();
        if t.is_multiple_of(64) {
            progress.set(t, &format!("{label} {}", mission.phase().as_str()));
        }
    }
    progress.finish();
    Ok(mission)
}

fn label(scenario: &Scenario) -> String {
    format!("{} {}", scenario.name, scenario.algorithm)
}

/// Flies a mission into `dir` as `run` does (its files, `vehicle.csv` too), or else keeping
/// every frame.
fn fly_into(scenario: Scenario, quiet: bool, dir: Option<&Path>) -> Result<Run> {
    match dir {
        Some(dir) => fly_streaming(scenario, quiet, dir, 1),
        None => fly(scenario, quiet),
    }
}

/// Flies a mission keeping every frame.
fn fly(scenario: Scenario, quiet: bool) -> Result<Run> {
    let label = label(&scenario);
    Ok(fly_with(Mission::new(scenario)?, &label, quiet, |_| Ok(()))?.finish())
}

/// Flies a mission writing `trajectory.csv` row by row as it goes (every `every`-th row and the
/// last), then the other files: nothing but the latest row is held in memory.
fn fly_streaming(scenario: Scenario, quiet: bool, out: &Path, every: u64) -> Result<Run> {
    let label = label(&scenario);
    let mission = Mission::new(scenario)?.without_frames();
    let mut trajectory = files::streamed(out, "trajectory.csv")?;
    write_trajectory_header(&mut trajectory)?;
    // vehicle.csv only under a vehicle model or with navigation error, at the same rows.
    let mut vehicle = match mission.vehicle(0) {
        Some(_) => {
            let mut v = files::streamed(out, "vehicle.csv")?;
            write_vehicle_header(&mut v)?;
            Some(v)
        }
        None => None,
    };
    let mut write = |m: &Mission| -> Result<()> {
        write_frame(&m.latest(), &mut trajectory)?;
        if let Some(v) = &mut vehicle {
            write_vehicle_row(m, v)?;
        }
        Ok(())
    };
    write(&mission)?;
    let mut written = 0;
    let mission = fly_with(mission, &label, quiet, |m| {
        if m.iteration().is_multiple_of(every) {
            write(m)?;
            written = m.iteration();
        }
        Ok(())
    })?;
    if mission.iteration() != written {
        write(&mission)?;
    }
    let run = mission.finish();
    trajectory.persist()?;
    match vehicle {
        Some(v) => v.persist()?,
        None => files::remove_stale(out, "vehicle.csv")?,
    }
    files::write_run_except_trajectory(&run, out)?;
    Ok(run)
}

fn default_out(s: &Scenario) -> PathBuf {
    crate::files::default_dir(format!("{}-{}-seed{}", s.name, s.algorithm, s.seed))
}

/// A failed mission is a result, not an error of the tool: exit 0 for success, 2 for a
/// mission that failed (so that scripts can tell them apart from bad input, exit 1).
fn exit_code(run: &Run) -> ExitCode {
    if run.outcome.success {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(2)
    }
}
