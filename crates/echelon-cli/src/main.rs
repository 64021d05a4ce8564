//! `echelon`: run, compare and validate UAV swarm formation missions.
//!
//! The binary is thin: parsing, files and printing. The algorithm is the `echelon` crate.

mod bench;
mod files;
mod progress;
mod report;
mod sweep;

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use echelon::builtin::{BUILTINS, LARGE_BUILTINS, builtin};
use echelon::output::{write_frame, write_trajectory_header};
use echelon::planner::PlannerKind;
use echelon::{Algorithm, Mission, Run, Scenario};
use echelon_viz::{RunData, figures, replay};
use progress::Progress;

#[derive(Parser)]
#[command(
    name = "echelon",
    version,
    about = "UAV swarm formation control: consensus-based virtual leader tracking (CBVLT)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// No progress bar on stderr.
    #[arg(long, short, global = true)]
    quiet: bool,
}

#[derive(Subcommand)]
enum Command {
    /// Run one mission, print a Table-2-style summary and write trajectory.csv, events.csv and
    /// metrics.json.
    Run {
        /// A scenario file, or the name of a built-in (see `echelon scenarios`).
        scenario: String,
        /// Override the scenario's algorithm.
        #[arg(long)]
        algorithm: Option<Algorithm>,
        /// Override the scenario's seed.
        #[arg(long)]
        seed: Option<u64>,
        /// Output directory [default: runs/<scenario>-<algorithm>-seed<seed>].
        #[arg(long)]
        out: Option<PathBuf>,
        /// Also draw the run's figures (PNG and SVG) into the output directory.
        #[arg(long)]
        plot: bool,
        /// Write every K-th row of trajectory.csv (and the last); the metrics still see every
        /// row. Rows stream to disk as they are made, whatever K.
        #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
        record_every: u64,
    },
    /// Fly LT and VLT on the same seed and print them side by side (with the paper's Table 2
    /// beside the paper scenarios).
    Compare {
        scenario: String,
        #[arg(long)]
        seed: Option<u64>,
        /// Also write both runs' files into DIR/lt and DIR/vlt.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Draw both runs' figures and the side-by-side sheet DIR/compare.png (needs --out,
        /// default runs/<scenario>-compare-seed<seed>).
        #[arg(long)]
        plot: bool,
        /// Compare two planners instead (the scenario's algorithm), e.g. `straight,astar`.
        #[arg(long, value_delimiter = ',')]
        planner: Vec<PlannerKind>,
    },
    /// Fly N variants of a scenario in parallel (each determined by the scenario and its run
    /// index): runs.csv and summary.json in DIR, a summary table on stdout.
    Sweep {
        scenario: String,
        #[arg(long, default_value_t = 100)]
        runs: u64,
        /// vlt, lt or both.
        #[arg(long, default_value = "vlt")]
        algorithm: String,
        /// What varies besides the spawn: faults, obstacles (comma-separated).
        #[arg(long, value_delimiter = ',')]
        vary: Vec<String>,
        /// Output directory [default: runs/<scenario>-sweep].
        #[arg(long)]
        out: Option<PathBuf>,
        /// Worker threads [default: all cores].
        #[arg(long)]
        threads: Option<usize>,
    },
    /// Fly N generated random city layouts (seeded; box count, sizes and gaps varied) and print
    /// the statistics, as `seeds` does.
    Cities {
        #[arg(long, default_value_t = 100)]
        count: u64,
        #[arg(long, default_value_t = 0)]
        first: u64,
        #[arg(long)]
        planner: Option<PlannerKind>,
    },
    /// Benchmark the planner: A* with line-of-sight pruning on a 200 x 200-cell city map.
    BenchPlanner {
        /// Plans to time.
        #[arg(long, default_value_t = 30)]
        runs: u32,
    },
    /// Benchmark the step (issue 6): for each swarm size, flight iterations per second and
    /// agent-steps per second through an obstacle lattice, peak memory per UAV, and the cost per
    /// agent-step relative to N = 1,000. Each size runs in a fresh process.
    Bench {
        #[arg(
            long,
            value_delimiter = ',',
            default_value = "10,100,1000,10000,100000"
        )]
        agents: Vec<usize>,
        /// Worker threads [default: all cores].
        #[arg(long)]
        threads: Option<usize>,
        /// Agent-steps to time per size (the iterations are this over N, 3 at least).
        #[arg(long, default_value_t = 20_000_000)]
        work: u64,
        /// Largest subswarm beyond 64 UAVs (`formation.subswarm`); 0: one flat formation.
        #[arg(long, default_value_t = echelon::scenario::DEFAULT_SUBSWARM)]
        subswarm: usize,
    },
    /// One size of `bench`, in its own process (prints one JSON line).
    #[command(hide = true)]
    BenchOne {
        #[arg(long)]
        agents: usize,
        #[arg(long)]
        iterations: u64,
        #[arg(long)]
        subswarm: usize,
    },
    /// Draw a finished run's figures (PNG and SVG) into its directory.
    Plot {
        /// A directory written by `echelon run`.
        run_dir: PathBuf,
    },
    /// Write a self-contained 3-D replay page of a finished run.
    Replay {
        run_dir: PathBuf,
        /// The page to write [default: RUN_DIR/replay.html].
        #[arg(short, long)]
        output: Option<PathBuf>,
    },
    /// Run a scenario over consecutive seeds and print medians and extremes (iterations, ratio
    /// to the lower bound, formation error, recovery, collisions).
    Seeds {
        scenario: String,
        #[arg(long)]
        algorithm: Option<Algorithm>,
        /// How many seeds, starting at --first.
        #[arg(long, default_value_t = 50)]
        count: u64,
        #[arg(long, default_value_t = 0)]
        first: u64,
    },
    /// Fly a scenario as a networked swarm: one `echelon-agent` process per UAV and an
    /// observer, over zenoh on loopback; crashes kill their process, comm losses stop it.
    /// Writes the run's files as `echelon run` does, plus network.json and consensus.csv.
    /// Needs the `net` feature (`cargo build --release --features net`).
    Swarm {
        /// A scenario file, or the name of a built-in (see `echelon scenarios`).
        scenario: String,
        /// Ticks per second in real time.
        #[arg(long, default_value_t = 20.0)]
        rate: f64,
        /// Reproducible: each tick waits for every live UAV (the result is the simulator's,
        /// bit for bit), instead of real time at --rate.
        #[arg(long)]
        lock_step: bool,
        /// Output directory [default: runs/<scenario>-swarm].
        #[arg(long)]
        out: Option<PathBuf>,
        /// The zenoh transport lease, ms: how soon a dead process's liveliness token goes.
        #[arg(long, default_value_t = 500)]
        lease_ms: u64,
    },
    /// List the built-in scenarios.
    Scenarios,
    /// Check a scenario file without running it.
    Validate { file: PathBuf },
}

fn main() -> ExitCode {
    match run_cli(Cli::parse()) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run_cli(cli: Cli) -> Result<ExitCode> {
    let quiet = cli.quiet;
    match cli.command {
        Command::Run {
            scenario,
            algorithm,
            seed,
            out,
            plot,
            record_every,
        } => {
            let scenario = configure(load(&scenario)?, algorithm, seed)?;
            let out = out.unwrap_or_else(|| default_out(&scenario));
            let run = fly_streaming(scenario, quiet, &out, record_every)?;
            print!("{}", report::summary(&run));
            println!("files: {}", out.display());
            if plot {
                for f in plot_dir(&out)? {
                    println!("figure: {}", f.display());
                }
            }
            Ok(exit_code(&run))
        }
        Command::Compare {
            scenario,
            seed,
            out,
            plot,
            planner,
        } if planner.len() == 2 => {
            let base = configure(load(&scenario)?, None, seed)?;
            let (mut a, mut b) = (base.clone(), base);
            a.planner = planner[0];
            b.planner = planner[1];
            let (ra, rb) = (fly(a, quiet)?, fly(b, quiet)?);
            let out = out.or_else(|| {
                plot.then(|| {
                    PathBuf::from("runs").join(format!(
                        "{}-planners-seed{}",
                        ra.metrics.scenario, ra.metrics.seed
                    ))
                })
            });
            let (da, db) = (planner[0].as_str(), planner[1].as_str());
            if let Some(out) = &out {
                files::write_run(&ra, &out.join(da))?;
                files::write_run(&rb, &out.join(db))?;
            }
            print!(
                "{}",
                report::compare_labelled(&ra, &rb, (da, db), "planners side by side", false)
            );
            if let (true, Some(out)) = (plot, &out) {
                let (a, b) = (RunData::load(&out.join(da))?, RunData::load(&out.join(db))?);
                for f in figures::plot_compare(&a, &b, out).map_err(|e| anyhow::anyhow!("{e}"))? {
                    println!("figure: {}", f.display());
                }
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Compare { planner, .. } if !planner.is_empty() => {
            bail!("--planner takes two planners to compare, e.g. straight,astar")
        }
        Command::Compare {
            scenario,
            seed,
            out,
            plot,
            ..
        } => {
            let base = load(&scenario)?;
            let lt = fly(configure(base.clone(), Some(Algorithm::Lt), seed)?, quiet)?;
            let vlt = fly(configure(base, Some(Algorithm::Vlt), seed)?, quiet)?;
            let out = out.or_else(|| {
                plot.then(|| {
                    PathBuf::from("runs").join(format!(
                        "{}-compare-seed{}",
                        lt.metrics.scenario, lt.metrics.seed
                    ))
                })
            });
            if let Some(out) = &out {
                files::write_run(&lt, &out.join("lt"))?;
                files::write_run(&vlt, &out.join("vlt"))?;
            }
            print!("{}", report::compare(&lt, &vlt));
            if let (true, Some(out)) = (plot, &out) {
                plot_dir(&out.join("lt"))?;
                plot_dir(&out.join("vlt"))?;
                let (a, b) = (
                    RunData::load(&out.join("lt"))?,
                    RunData::load(&out.join("vlt"))?,
                );
                for f in figures::plot_compare(&a, &b, out).map_err(|e| anyhow::anyhow!("{e}"))? {
                    println!("figure: {}", f.display());
                }
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Plot { run_dir } => {
            for f in plot_dir(&run_dir)? {
                println!("{}", f.display());
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Replay { run_dir, output } => {
            let data = RunData::load(&run_dir)?;
            let output = output.unwrap_or_else(|| run_dir.join("replay.html"));
            replay::write_replay(&data, &output)
                .with_context(|| format!("writing {}", output.display()))?;
            println!("{}", output.display());
            Ok(ExitCode::SUCCESS)
        }
        Command::Seeds {
            scenario,
            algorithm,
            count,
            first,
        } => {
            let base = load(&scenario)?;
            let mut runs = Vec::with_capacity(count as usize);
            let mut progress = Progress::new(count, "seeds", quiet);
            let Some(end) = first.checked_add(count) else {
                bail!(
                    "--first {first} --count {count}: the seeds run past {}",
                    u64::MAX
                );
            };
            for seed in first..end {
                runs.push(Mission::new(configure(base.clone(), algorithm, Some(seed))?)?.run());
                progress.set(seed - first + 1, &format!("seed {seed}"));
            }
            progress.finish();
            print!("{}", report::seeds(&runs));
            Ok(ExitCode::SUCCESS)
        }
        Command::Cities {
            count,
            first,
            planner,
        } => {
            let Some(end) = first.checked_add(count) else {
                bail!(
                    "--first {first} --count {count}: the seeds run past {}",
                    u64::MAX
                );
            };
            let mut runs = Vec::with_capacity(count as usize);
            let mut progress = Progress::new(count, "cities", quiet);
            for seed in first..end {
                let mut s = echelon::generate::city(seed)?;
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
        Command::Sweep {
            scenario,
            runs,
            algorithm,
            vary,
            out,
            threads,
        } => {
            let base = load(&scenario)?;
            let algorithms = match algorithm.as_str() {
                "both" => vec![Algorithm::Lt, Algorithm::Vlt],
                other => vec![
                    other
                        .parse()
                        .map_err(|e: String| anyhow::anyhow!("--algorithm: {e}"))?,
                ],
            };
            let mut v = echelon::sweep::Vary::default();
            for what in &vary {
                match what.as_str() {
                    "faults" => v.faults = true,
                    "obstacles" => v.obstacles = true,
                    "spawn" => {}
                    other => {
                        bail!("--vary: unknown {other:?}, expected faults, obstacles or spawn")
                    }
                }
            }
            let out =
                out.unwrap_or_else(|| PathBuf::from("runs").join(format!("{}-sweep", base.name)));
            let spec = sweep::Sweep {
                runs,
                algorithms,
                vary: v,
                threads,
            };
            print!("{}", sweep::sweep(&base, &spec, &out, quiet)?);
            Ok(ExitCode::SUCCESS)
        }
        Command::Bench {
            agents,
            threads,
            work,
            subswarm,
        } => {
            print!("{}", bench::run(&agents, threads, work, subswarm)?);
            Ok(ExitCode::SUCCESS)
        }
        Command::BenchOne {
            agents,
            iterations,
            subswarm,
        } => {
            println!("{}", bench::one(agents, iterations, subswarm)?);
            Ok(ExitCode::SUCCESS)
        }
        Command::BenchPlanner { runs } => {
            print!("{}", report::bench_planner(runs));
            Ok(ExitCode::SUCCESS)
        }
        Command::Swarm {
            scenario,
            rate,
            lock_step,
            out,
            lease_ms,
        } => {
            let scenario = load(&scenario)?;
            let out = out
                .unwrap_or_else(|| PathBuf::from("runs").join(format!("{}-swarm", scenario.name)));
            swarm::fly(scenario, &out, rate, lock_step, lease_ms)
        }
        Command::Scenarios => {
            for (name, about, _) in BUILTINS.iter().chain(LARGE_BUILTINS) {
                println!("{name:<18} {about}");
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Validate { file } => {
            let s = Scenario::load(&file)?;
            println!(
                "{}: ok ({}, {} UAVs, {} obstacles, {} fault entries)",
                file.display(),
                s.algorithm,
                s.count,
                s.obstacles.len(),
                s.faults.len()
            );
            Ok(ExitCode::SUCCESS)
        }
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
    let mut trajectory = files::Streamed::create(out, "trajectory.csv")?;
    write_trajectory_header(trajectory.writer())?;
    write_frame(&mission.latest(), trajectory.writer())?;
    let mut written = 0;
    let mission = fly_with(mission, &label, quiet, |m| {
        if m.iteration().is_multiple_of(every) {
            write_frame(&m.latest(), trajectory.writer())?;
            written = m.iteration();
        }
        Ok(())
    })?;
    if mission.iteration() != written {
        write_frame(&mission.latest(), trajectory.writer())?;
    }
    let run = mission.finish();
    trajectory.persist()?;
    files::write_run_except_trajectory(&run, out)?;
    Ok(run)
}

/// Draws the figures of a run directory.
fn plot_dir(dir: &Path) -> Result<Vec<PathBuf>> {
    let data = RunData::load(dir)?;
    figures::plot_run(&data)
        .map_err(|e| anyhow::anyhow!("drawing the figures of {}: {e}", dir.display()))
}

/// A file path, or else a built-in's name.
mod swarm {
    use std::path::Path;
    use std::process::ExitCode;

    use anyhow::Result;
    use echelon::Scenario;

    #[cfg(not(feature = "net"))]
    pub fn fly(_: Scenario, _: &Path, _: f64, _: bool, _: u64) -> Result<ExitCode> {
        anyhow::bail!("this echelon was built without the network: build it with `--features net`")
    }

    /// `echelon swarm`: the launcher, with `echelon-agent` from beside this executable.
    #[cfg(feature = "net")]
    pub fn fly(
        scenario: Scenario,
        out: &Path,
        rate: f64,
        lock_step: bool,
        lease_ms: u64,
    ) -> Result<ExitCode> {
        use echelon_net::launch::{Mode, Options, swarm};
        let positive = rate.is_finite() && rate > 0.0;
        if !lock_step && !positive {
            anyhow::bail!("--rate: {rate} is not a positive number of ticks per second");
        }
        let agent = std::env::current_exe()?.with_file_name("echelon-agent");
        if !agent.exists() {
            anyhow::bail!(
                "{}: not found (build the workspace with --features net, or `cargo build -p echelon-net --features zenoh`)",
                agent.display()
            );
        }
        let mode = if lock_step {
            Mode::LockStep
        } else {
            Mode::RealTime { rate_hz: rate }
        };
        let summary = swarm(Options {
            scenario,
            out: out.to_path_buf(),
            mode,
            agent,
            lease: std::time::Duration::from_millis(lease_ms),
        })?;
        let metrics: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json"))?)?;
        let f = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.2}"));
        println!(
            "{} members, {} ticks in {:.1} s ({:.1} Hz, {})",
            summary.members, summary.ticks, summary.wall_s, summary.tick_rate_hz, summary.mode
        );
        println!(
            "messages: {:.0} sent/s, {:.0} received/s; CPU per member {} % (max {} %)",
            summary.sent_per_s,
            summary.received_per_s,
            f(summary.cpu_pct_mean),
            f(summary.cpu_pct_max)
        );
        println!(
            "neighbour state age: p50 {} ms, p99 {} ms; leader estimates spread at most {}",
            f(summary.age_p50_ms),
            f(summary.age_p99_ms),
            summary
                .max_leader_spread
                .map_or("-".into(), |v| format!("{v:.3e}"))
        );
        let r = &summary.rejected;
        println!(
            "dropped: {} malformed, {} unsigned, {} unknown key, {} bad signature, {} replayed",
            r.malformed, r.unsigned, r.unknown_key, r.bad_signature, r.replayed
        );
        for fault in &summary.faults {
            println!(
                "fault at {}: uav {} {}, token gone after {} ms",
                fault.iteration,
                fault.uav,
                fault.kind,
                f(fault.token_gone_after_ms)
            );
        }
        let success = metrics["success"].as_bool() == Some(true);
        println!(
            "success: {success}; formation error final {} %, max in flight {} %",
            metrics["formation_error"]["final_pct"], metrics["formation_error"]["max_flight_pct"]
        );
        println!("files: {}", out.display());
        Ok(if success {
            ExitCode::SUCCESS
        } else {
            ExitCode::from(2)
        })
    }
}

fn load(name: &str) -> Result<Scenario> {
    let path = Path::new(name);
    if path.exists() {
        return Ok(Scenario::load(path)?);
    }
    match builtin(name) {
        Some(s) => Ok(s?),
        None => bail!("{name}: no such file or built-in scenario (see `echelon scenarios`)"),
    }
}

fn configure(mut s: Scenario, algorithm: Option<Algorithm>, seed: Option<u64>) -> Result<Scenario> {
    if let Some(a) = algorithm {
        s.algorithm = a;
    }
    if let Some(seed) = seed {
        s = s.with_seed(seed).context("with the seed given")?;
    }
    Ok(s)
}

fn default_out(s: &Scenario) -> PathBuf {
    PathBuf::from("runs").join(format!("{}-{}-seed{}", s.name, s.algorithm, s.seed))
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
