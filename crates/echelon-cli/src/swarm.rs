//! `echelon swarm`: a scenario flown as a networked swarm, one `echelon-agent` process per UAV
//! (the `net` feature); without the feature it says how to get it.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Result;
use echelon::Scenario;

use crate::scenario::load;

/// How the swarm's processes connect.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum Topology {
    Router,
    Mesh,
}

/// How the swarm keeps time: `--lock-step`, `--own-clocks`, or neither (the relay at --rate).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Clocks {
    LockStep,
    Relay,
    Own,
}

impl Clocks {
    /// From the two flags (clap keeps them apart).
    pub fn from_flags(lock_step: bool, own_clocks: bool) -> Clocks {
        match (lock_step, own_clocks) {
            (true, _) => Clocks::LockStep,
            (false, true) => Clocks::Own,
            (false, false) => Clocks::Relay,
        }
    }
}

/// `echelon swarm`: the scenario by name or file, its files in `out` or else
/// `runs/<scenario>-swarm`.
pub fn command(
    scenario: &str,
    rate: f64,
    clocks: Clocks,
    out: Option<PathBuf>,
    lease_ms: u64,
    topology: Topology,
) -> Result<ExitCode> {
    let scenario = load(scenario)?;
    let out = out.unwrap_or_else(|| crate::files::default_dir(format!("{}-swarm", scenario.name)));
    fly(scenario, &out, rate, clocks, lease_ms, topology)
}

/// Without the network built in, `echelon swarm` can only say how to get it.
#[cfg(not(feature = "net"))]
fn fly(_: Scenario, _: &Path, _: f64, _: Clocks, _: u64, _: Topology) -> Result<ExitCode> {
    anyhow::bail!("this echelon was built without the network: build it with `--features net`")
}

/// `echelon swarm`: the launcher, with `echelon-agent` from beside this executable.
#[cfg(feature = "net")]
fn fly(
    scenario: Scenario,
    out: &Path,
    rate: f64,
    clocks: Clocks,
    lease_ms: u64,
    topology: Topology,
) -> Result<ExitCode> {
    use echelon_net::launch::{Mode, Options, swarm};
    use echelon_net::rundir::Topology as Links;
    let positive = rate.is_finite() && rate > 0.0;
    if clocks != Clocks::LockStep && !positive {
        anyhow::bail!("--rate: {rate} is not a positive number of ticks per second");
    }
    let agent = std::env::current_exe()?.with_file_name("echelon-agent");
    if !agent.exists() {
        anyhow::bail!(
            "{}: not found (build the workspace with --features net, or `cargo build -p echelon-net --features zenoh`)",
            agent.display()
        );
    }
    let mode = match clocks {
        Clocks::LockStep => Mode::LockStep,
        Clocks::Own => Mode::OwnClocks { rate_hz: rate },
        Clocks::Relay => Mode::RealTime { rate_hz: rate },
    };
    // Ctrl-C, SIGTERM or SIGHUP end the run: every process goes, the files say so.
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let flag = stop.clone();
    let _ = ctrlc::set_handler(move || flag.store(true, std::sync::atomic::Ordering::SeqCst));
    let summary = swarm(Options {
        scenario,
        out: out.to_path_buf(),
        mode,
        agent,
        lease: std::time::Duration::from_millis(lease_ms),
        topology: match topology {
            Topology::Router => Links::Router,
            Topology::Mesh => Links::Mesh,
        },
        stop,
    })?;
    if summary.interrupted {
        eprintln!(
            "interrupted at tick {}: every process ended; files (network.json says interrupted) in {}",
            summary.ticks,
            out.display()
        );
        return Ok(ExitCode::from(130));
    }
    let metrics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json"))?)?;
    let f = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.2}"));
    println!(
        "{} members ({topology:?}), ready in {:.1} s, {} ticks in {:.1} s ({:.1} Hz, {}; {} held for a quorum, {:.2} s)",
        summary.members,
        summary.mesh_s,
        summary.ticks,
        summary.wall_s,
        summary.tick_rate_hz,
        summary.mode,
        summary.held_ticks,
        summary.held_s
    );
    println!(
        "messages: {:.0} sent/s, {:.0} received/s ({:.0} others' states/s stepped with); CPU per member {} % (max {} %)",
        summary.sent_per_s,
        summary.received_per_s,
        summary.heard_per_s,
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
