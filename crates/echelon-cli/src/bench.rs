//! `echelon bench`: the cost of a flight step as the swarm grows.
//!
//! Each size runs in a child process (`echelon bench-one`), so that its peak resident memory is
//! its own: memory per UAV is (peak RSS − RSS before the scenario is built) / N, which counts
//! everything the simulation holds and allocates while stepping (no trajectory is recorded).

use std::fmt::Write as _;
use std::process::Command;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use echelon::Mission;
use echelon::generate::bench_swarm;
use echelon::mission::Phase;
use serde::{Deserialize, Serialize};

#[derive(Serialize, Deserialize)]
pub struct Measure {
    agents: usize,
    threads: usize,
    iterations: u64,
    seconds: f64,
    setup_seconds: f64,
    /// Iterations before flight (the swarm starts in shape: 1 unless obstacles disturb it).
    gathering: u64,
    bytes_per_uav: f64,
    /// Mean distance the virtual leader moved per timed iteration (it does fly).
    leader_step: f64,
}

/// Times `iterations` flight steps of the benchmark swarm of `agents` UAVs (`scattered`:
/// numbered at random over its slots, see [`echelon::generate::scatter`]).
pub fn one(agents: usize, iterations: u64, subswarm: usize, scattered: bool) -> Result<String> {
    let base = rss_kib("VmRSS")?;
    let setup = Instant::now();
    let mut scenario = bench_swarm(agents, subswarm)?;
    if scattered {
        echelon::generate::scatter(&mut scenario, 1);
    }
    if let Some(v) = crate::scenario::vehicle_alone(scenario.params.dt)? {
        scenario.vehicle = v;
    }
    let mut mission = Mission::new(scenario)?.without_frames();
    // The swarm starts in shape at z*: the first step ends gathering.
    while mission.phase() == Phase::Gathering {
        if !mission.step() {
            bail!(
                "the benchmark swarm ended in gathering: {:?}",
                mission.outcome()
            );
        }
    }
    let setup_seconds = setup.elapsed().as_secs_f64();
    let gathering = mission.iteration();
    let leader = |m: &Mission| m.latest().virtual_leader.unwrap_or_default();
    let from = leader(&mission);
    let start = Instant::now();
    let mut done = 0;
    while done < iterations && mission.step() {
        done += 1;
    }
    let seconds = start.elapsed().as_secs_f64();
    if done < iterations {
        bail!(
            "the benchmark mission ended after {done} timed iterations: {:?}",
            mission.outcome()
        );
    }
    let peak = rss_kib("VmHWM")?;
    let m = Measure {
        agents,
        threads: rayon::current_num_threads(),
        iterations: done,
        seconds,
        setup_seconds,
        gathering,
        bytes_per_uav: (peak.saturating_sub(base) * 1024) as f64 / agents as f64,
        leader_step: (leader(&mission) - from).length() / done as f64,
    };
    Ok(serde_json::to_string(&m)?)
}

/// Runs every size in its own process and tabulates.
pub fn run(
    agents: &[usize],
    threads: Option<usize>,
    work: u64,
    subswarm: usize,
    scattered: bool,
) -> Result<String> {
    let exe = std::env::current_exe().context("finding the echelon binary")?;
    let mut rows = Vec::new();
    for &n in agents {
        if n == 0 {
            bail!("--agents: a swarm needs at least one UAV");
        }
        let iterations = (work / n as u64).clamp(3, 2000);
        let mut cmd = Command::new(&exe);
        cmd.args(["bench-one", "--agents", &n.to_string()])
            .args(["--iterations", &iterations.to_string()])
            .args(["--subswarm", &subswarm.to_string()]);
        if scattered {
            cmd.arg("--scattered");
        }
        if let Some(t) = threads {
            cmd.env("RAYON_NUM_THREADS", t.to_string());
        }
        if let Some(Some(v)) = crate::scenario::VEHICLE.get() {
            cmd.args(["--vehicle", v]);
        }
        let out = cmd.output().context("running bench-one")?;
        if !out.status.success() {
            bail!(
                "bench-one --agents {n} failed: {}",
                String::from_utf8_lossy(&out.stderr).trim()
            );
        }
        let m: Measure = serde_json::from_slice(&out.stdout).context("reading bench-one")?;
        eprintln!("{n} agents: {:.1} it/s", m.iterations as f64 / m.seconds);
        rows.push(m);
    }
    let per_step = |m: &Measure| m.seconds / (m.iterations as f64 * m.agents as f64);
    let reference = rows.iter().find(|m| m.agents == 1000).map(per_step);
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:>9} {:>7} {:>6} {:>10} {:>14} {:>12} {:>10} {:>9} {:>8}",
        "agents",
        "threads",
        "iters",
        "iter/s",
        "agent-steps/s",
        "ns/agent-step",
        "vs N=1000",
        "B/UAV",
        "setup s"
    );
    for m in &rows {
        let ratio = reference.map_or("-".to_string(), |r| format!("{:.2}", per_step(m) / r));
        let _ = writeln!(
            s,
            "{:>9} {:>7} {:>6} {:>10.1} {:>14.0} {:>12.0} {:>10} {:>9.0} {:>8.2}",
            m.agents,
            m.threads,
            m.iterations,
            m.iterations as f64 / m.seconds,
            (m.iterations * m.agents as u64) as f64 / m.seconds,
            per_step(m) * 1e9,
            ratio,
            m.bytes_per_uav,
            m.setup_seconds
        );
    }
    let mut layout = if subswarm >= 2 {
        format!("in subswarms of at most {subswarm} beyond 64 UAVs")
    } else {
        "flat beyond 64 UAVs".to_string()
    };
    if scattered {
        layout.push_str(", numbered at random over its slots");
    }
    let _ = writeln!(
        s,
        "flight steps of a grid swarm ({layout}) through a lattice of cylinders \
         (echelon::generate::bench_swarm); B/UAV = (peak RSS - RSS before setup) / N, \
         no trajectory recorded"
    );
    Ok(s)
}

/// A `/proc/self/status` memory line, KiB.
fn rss_kib(key: &str) -> Result<u64> {
    let status =
        std::fs::read_to_string("/proc/self/status").context("reading /proc/self/status")?;
    status
        .lines()
        .find_map(|l| {
            l.strip_prefix(key)?
                .trim_start_matches(':')
                .trim()
                .strip_suffix("kB")
        })
        .and_then(|v| v.trim().parse().ok())
        .with_context(|| format!("no {key} in /proc/self/status"))
}
