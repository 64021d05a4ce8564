//! `echelon`: run, compare and validate UAV swarm formation missions.
//!
//! The binary is thin: parsing, files and printing. The algorithm is the `echelon` crate. This
//! file is the command line and its dispatch; each command is in the module named after it.

mod ablate;
mod bench;
mod files;
mod merge;
mod plot;
mod progress;
mod report;
mod run;
mod scale;
mod scenario;
mod stability;
mod swarm;
mod sweep;

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Result, bail};
use clap::{Parser, Subcommand};
use echelon::Algorithm;
use echelon::planner::PlannerKind;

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
    /// Fly every scenario with this vehicle: point, double_integrator, quadrotor, or
    /// quadrotor:AIRFRAME (crazyflie, x500); as if the file ended with that [vehicle] table.
    #[arg(long, global = true, value_name = "MODEL[:AIRFRAME]")]
    vehicle: Option<String>,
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
    /// Fly LT and VLT (or the --algorithms given) on the same seed and print them side by
    /// side (with the paper's Table 2 beside the paper scenarios).
    Compare {
        scenario: String,
        #[arg(long)]
        seed: Option<u64>,
        /// Also write every run's files into DIR/<algorithm> (DIR/lt and DIR/vlt by default).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Draw every run's figures and the side-by-side sheet DIR/compare.png (needs --out,
        /// default runs/<scenario>-compare-seed<seed>).
        #[arg(long)]
        plot: bool,
        /// The algorithms to fly, in order, e.g. `vlt,lt,flocking` [default: lt,vlt].
        #[arg(long, value_delimiter = ',', conflicts_with = "planner")]
        algorithms: Vec<Algorithm>,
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
        /// vlt, lt, flocking, a comma-separated list of them, or both (lt,vlt) [default: the
        /// scenario's own].
        #[arg(long)]
        algorithm: Option<String>,
        /// What varies besides the spawn: faults, obstacles (comma-separated).
        #[arg(long, value_delimiter = ',')]
        vary: Vec<String>,
        /// Output directory [default: runs/<scenario>-sweep].
        #[arg(long)]
        out: Option<PathBuf>,
        /// Worker threads [default: all cores].
        #[arg(long)]
        threads: Option<usize>,
        /// Fly only shard I of N (0-based: the run indices ≡ I mod N), for a batch
        /// scheduler's array job; `echelon sweep-merge` joins the shards.
        #[arg(long, value_name = "I/N")]
        shard: Option<String>,
    },
    /// Merge the directories of a sharded sweep (`sweep --shard I/N`) into the runs.csv and
    /// summary.json of the whole sweep, byte for byte those of the unsharded one.
    SweepMerge {
        /// The shards' directories, every shard once.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Output directory [default: runs/<scenario>-sweep].
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Fly N generated random city layouts (seeded; box count, sizes and gaps varied) and print
    /// the statistics, as `seeds` does.
    Cities {
        /// How many layouts, starting at --first.
        #[arg(long, default_value_t = 100, value_parser = clap::value_parser!(u64).range(1..))]
        count: u64,
        #[arg(long, default_value_t = 0)]
        first: u64,
        #[arg(long)]
        planner: Option<PlannerKind>,
    },
    /// Benchmark the planner: A* with line-of-sight pruning on a 200 x 200-cell city map.
    BenchPlanner {
        /// Plans to time.
        #[arg(long, default_value_t = 30, value_parser = clap::value_parser!(u32).range(1..))]
        runs: u32,
    },
    /// Benchmark the step: for each swarm size, flight iterations per second and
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
        /// Number the members at random over their slots, as a swarm spawned at random is
        /// numbered (by default member numbers follow the slots, row by row).
        #[arg(long)]
        scattered: bool,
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
        #[arg(long)]
        scattered: bool,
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
    /// Named variants of a scenario on the same seeds, one table: echelon's readings of the
    /// paper each undone, the paper as printed, and your own (`--variant "NAME: key = value;
    /// …"`); ablate.csv and runs.csv in DIR [default: runs/<scenario>-ablate].
    Ablate {
        scenario: String,
        #[arg(long)]
        algorithm: Option<Algorithm>,
        #[arg(long, default_value_t = 50)]
        seeds: u64,
        /// Built-in variants: default, paper-potential, no-feedforward, fixed-step, per-term,
        /// unit-sum, switch, push-xy, straight, printed.
        #[arg(
            long,
            value_delimiter = ',',
            default_value = "default,paper-potential,no-feedforward,fixed-step,per-term,unit-sum,switch,push-xy,straight,printed"
        )]
        variants: Vec<String>,
        /// A variant of your own, "NAME: key = value; key = value" (repeatable).
        #[arg(long)]
        variant: Vec<String>,
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Where CBVLT keeps the formation: the scenario over a grid of λ (ρ and max_step scaled
    /// with it) and controller rate (dt = 1/rate), a few seeds a cell; stability.csv and the
    /// stability figure (PNG, SVG) in DIR [default: runs/<scenario>-stability].
    Stability {
        scenario: String,
        #[arg(long, value_delimiter = ',', default_value = "0.05,0.1,0.2,0.3")]
        lambda: Vec<f64>,
        /// Controller rates, Hz.
        #[arg(long, value_delimiter = ',', default_value = "5,10,20,50")]
        rate: Vec<f64>,
        #[arg(long, default_value_t = 5)]
        seeds: u64,
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Run a scenario over consecutive seeds and print medians and extremes (iterations, ratio
    /// to the lower bound, formation error, recovery, collisions).
    Seeds {
        scenario: String,
        #[arg(long)]
        algorithm: Option<Algorithm>,
        /// How many seeds, starting at --first.
        #[arg(long, default_value_t = 50, value_parser = clap::value_parser!(u64).range(1..))]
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
        /// Real time with no relay: each UAV's process steps on its own clock at --rate and
        /// hears the others directly (needs params.coordination = "distributed").
        #[arg(long, conflicts_with = "lock_step")]
        own_clocks: bool,
        /// Output directory [default: runs/<scenario>-swarm].
        #[arg(long)]
        out: Option<PathBuf>,
        /// The zenoh transport lease, ms: how soon a dead process's liveliness token goes.
        #[arg(long, default_value_t = 500)]
        lease_ms: u64,
        /// How the processes connect: `router` (the launcher routes, every agent its client)
        /// or `mesh` (peers, a link between every pair).
        #[arg(long, value_enum, default_value_t = swarm::Topology::Router)]
        topology: swarm::Topology,
    },
    /// List the built-in scenarios.
    Scenarios,
    /// Check a scenario file without running it.
    Validate { file: PathBuf },
}

fn main() -> ExitCode {
    // A closed pipe (`echelon seeds … | head`) ends the process quietly, as it does any Unix
    // tool, instead of a panic at the next print (Rust ignores SIGPIPE by default). Files are
    // written atomically, so none is left half-written.
    #[cfg(unix)]
    // SAFETY: sets a signal's disposition to its default, before any other thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    // A bad flag or value is bad input, exit 1 as any other: clap's own 2 is a failed mission's.
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            let _ = e.print();
            return match e.use_stderr() {
                true => ExitCode::FAILURE,
                false => ExitCode::SUCCESS, // --help, --version
            };
        }
    };
    match run_cli(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run_cli(cli: Cli) -> Result<ExitCode> {
    let quiet = cli.quiet;
    // Set once per process (a second call would keep the first).
    let _ = scenario::VEHICLE.set(cli.vehicle.clone());
    match cli.command {
        Command::Run {
            scenario,
            algorithm,
            seed,
            out,
            plot,
            record_every,
        } => run::run(&scenario, algorithm, seed, out, plot, record_every, quiet),
        Command::Compare {
            scenario,
            seed,
            out,
            plot,
            planner,
            ..
        } if planner.len() == 2 => {
            run::compare_planners(&scenario, seed, out, plot, &planner, quiet)
        }
        Command::Compare { planner, .. } if !planner.is_empty() => {
            bail!("--planner takes two planners to compare, e.g. straight,astar")
        }
        Command::Compare {
            scenario,
            seed,
            out,
            plot,
            algorithms,
            ..
        } => run::compare(&scenario, seed, out, plot, &algorithms, quiet),
        Command::Plot { run_dir } => plot::plot(&run_dir),
        Command::Replay { run_dir, output } => plot::replay(&run_dir, output),
        Command::Seeds {
            scenario,
            algorithm,
            count,
            first,
        } => run::seeds(&scenario, algorithm, count, first, quiet),
        Command::Ablate {
            scenario,
            algorithm,
            seeds,
            variants,
            variant,
            out,
        } => {
            let variants = ablate::variants(&variants, &variant)?;
            ablate::command(&scenario, algorithm, seeds, &variants, out)
        }
        Command::Stability {
            scenario,
            lambda,
            rate,
            seeds,
            out,
        } => stability::command(&scenario, &lambda, &rate, seeds, out),
        Command::Cities {
            count,
            first,
            planner,
        } => run::cities(count, first, planner, quiet),
        Command::Sweep {
            scenario,
            runs,
            algorithm,
            vary,
            out,
            threads,
            shard,
        } => {
            let placement = sweep::Placement {
                out,
                threads,
                shard: shard.as_deref(),
            };
            sweep::command(
                &scenario,
                runs,
                algorithm.as_deref(),
                &vary,
                placement,
                quiet,
            )
        }
        Command::SweepMerge { dirs, out } => merge::command(&dirs, out),
        Command::Bench {
            agents,
            threads,
            work,
            subswarm,
            scattered,
        } => {
            print!(
                "{}",
                bench::run(&agents, threads, work, subswarm, scattered)?
            );
            Ok(ExitCode::SUCCESS)
        }
        Command::BenchOne {
            agents,
            iterations,
            subswarm,
            scattered,
        } => {
            println!("{}", bench::one(agents, iterations, subswarm, scattered)?);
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
            own_clocks,
            out,
            lease_ms,
            topology,
        } => swarm::command(
            &scenario,
            rate,
            swarm::Clocks::from_flags(lock_step, own_clocks),
            out,
            lease_ms,
            topology,
        ),
        Command::Scenarios => scenario::list(),
        Command::Validate { file } => scenario::validate(&file),
    }
}
