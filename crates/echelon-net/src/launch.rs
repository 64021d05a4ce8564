//! `echelon swarm`: launches one `echelon-agent` process per member and the observer, keeps
//! the swarm's time, makes the scenario's faults real, and gathers what the processes measured.
//!
//! The launcher is the swarm's clock (GPS time, in a real swarm): it signs a tick per step,
//! carrying the states of the previous tick that everyone is to hear, each as its member signed
//! it. In lock-step a tick goes out once every live member's state has come; in real time one
//! goes out every 1/rate s, waiting for no one, and carries the states that came by then. Every
//! replica hears exactly what the tick carries, so all take the same decisions in both modes.
//! The clock checks each state once; a member checks one signature a tick, the clock's.
//!
//! A fault due at step t is made real so that its member is last heard at step t − 1, as in
//! the simulator: a `crash` kills the process (SIGKILL), a `comm_loss` stops it (SIGSTOP). Neither
//! is announced: the survivors notice the silence as the simulator's members do, and the
//! liveliness token goes when the transport lease runs out (the time is measured).

use std::collections::BTreeMap;
use std::fs::File;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use echelon::faults::{FaultKind, schedule};
use echelon::{Mission, Role, Scenario};

use crate::roster::{Roster, Sender};
use crate::rundir::{SwarmConfig, Topology, write_json};
pub use crate::summary::{FaultRecord, RejectedTotals, Summary};
use crate::summary::{guard_totals, summarise};
use crate::transport::{Link, peer_config, router_config};
use crate::watch::{Input, Watch};
use crate::wire::{CLOCK, END, Relayed, Tick, now_us};

/// How the swarm keeps time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Mode {
    /// A tick waits for every live member: reproducible, and the same as the simulator.
    LockStep,
    /// A tick every 1/rate s.
    RealTime { rate_hz: f64 },
    /// Each member's process steps on its own clock, every 1/rate s from the first tick's
    /// time, with the states it heard directly from the others by then (distributed
    /// coordination only). The ticks carry no states: they pace the observer and the faults.
    OwnClocks { rate_hz: f64 },
}

impl Mode {
    /// The ticks a second, in real time.
    pub fn rate_hz(self) -> Option<f64> {
        match self {
            Mode::LockStep => None,
            Mode::RealTime { rate_hz } | Mode::OwnClocks { rate_hz } => Some(rate_hz),
        }
    }
}

pub struct Options {
    pub scenario: Scenario,
    pub out: PathBuf,
    pub mode: Mode,
    /// The `echelon-agent` executable.
    pub agent: PathBuf,
    /// The zenoh transport lease (how soon a dead process's token goes).
    pub lease: Duration,
    /// Through the launcher as a router, or a full mesh of peers.
    pub topology: Topology,
    /// Set (by a signal handler) to end the run early: the launcher stops ticking, ends every
    /// process within [`INTERRUPT_GRACE`] and writes `network.json` with `interrupted`.
    pub stop: Arc<AtomicBool>,
}

/// How long the processes may take to start and mesh.
const START_TIMEOUT: Duration = Duration::from_secs(300);
/// Lock-step: how long a tick waits for a live member's state before it counts it lost.
const TICK_TIMEOUT: Duration = Duration::from_secs(10);
/// Lock-step: how long a member whose fault is due lives on after the clock heard its last
/// state. The observer hears that state on a path of its own (through the router, or on a
/// link of its own in a mesh), so the clock having it does not mean the observer does; a kill
/// at once can take the observer's copy with it (the observer then waits for it in vain, and
/// the record misses that member's last move). The other members hear it in the next tick.
const KILL_SETTLE: Duration = Duration::from_millis(100);
/// Interrupted: how long the processes have to write their files before they are killed.
pub const INTERRUPT_GRACE: Duration = Duration::from_millis(500);
/// How many ticks the clock runs past `max_iterations`: a mission that has not ended by then
/// never will, and the observer's real-time record, a few ticks behind, still ends where it
/// would.
pub(crate) const OVERRUN: u64 = 10;
/// Real time: how long past its due time the clock holds a tick for a quorum of reports (see
/// [`Watch::hold`]). A held tick moves the schedule on by the hold.
const HOLD_LIMIT: Duration = Duration::from_secs(2);
/// How often a wait looks at the stop flag.
const POLL: Duration = Duration::from_millis(50);

/// Flies `options.scenario` as a networked swarm; the run's files go into `options.out`.
pub fn swarm(options: Options) -> anyhow::Result<Summary> {
    let Options {
        scenario,
        out,
        mode,
        agent,
        lease,
        topology,
        stop,
    } = options;
    let interrupted = || stop.load(Ordering::SeqCst);
    // The scenario must be one the replicas accept (perfect links, real faults only).
    drop(Mission::replica(scenario.clone(), Role::Observer, 0)?);
    let own_clocks = matches!(mode, Mode::OwnClocks { .. });
    if own_clocks && scenario.params.coordination != echelon::Coordination::Distributed {
        bail!(
            "{}: params.coordination: own clocks need \"distributed\" (the centralised replicas \
             agree only by hearing the same ticks)",
            scenario.origin
        );
    }
    let n = scenario.count;
    std::fs::create_dir_all(out.join("logs")).with_context(|| out.display().to_string())?;
    std::fs::write(out.join("scenario.toml"), &scenario.source)
        .with_context(|| out.join("scenario.toml").display().to_string())?;
    let run = format!("r{}x{}", std::process::id(), now_us() % 1_000_000_000_000);
    let roster = Roster::create(&out, &run, n)?;
    let port = std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port();
    let hub = format!("tcp/127.0.0.1:{port}");
    let lock_step = mode == Mode::LockStep;
    let rate_hz = mode.rate_hz().unwrap_or(0.0);
    let config = SwarmConfig {
        run: run.clone(),
        hub: hub.clone(),
        lock_step,
        rate_hz,
        lease_ms: lease.as_millis() as u64,
        // In real time a member may miss a tick or two and still be there.
        grace: if lock_step { 0 } else { 2 },
        topology,
        own_clocks,
    };
    write_json(&out.join("swarm.json"), &config)?;

    let listen = std::slice::from_ref(&hub);
    let link = Link::open(
        &run,
        match topology {
            Topology::Router => router_config(listen, lease)?,
            Topology::Mesh => peer_config(listen, &[], lease)?,
        },
    )?;
    let (tx, rx) = mpsc::channel();
    let (a, b, c) = (tx.clone(), tx.clone(), tx);
    let _subscribers = [
        link.on_states(move |p| drop(a.send(Input::State(p))))?,
        link.on_liveliness(move |l| drop(b.send(Input::Token("alive", l))))?,
        link.on_tokens("ready", move |l| drop(c.send(Input::Token("ready", l))))?,
    ];
    let ticks = link.tick_publisher()?;
    let mut clock = Sender::load(&out, CLOCK)?;

    let spawn = |args: &[String], log: &str| -> anyhow::Result<Child> {
        let log = File::create(out.join("logs").join(log))?;
        let mut command = Command::new(&agent);
        die_with_parent(&mut command);
        command
            .args(args)
            .stdin(Stdio::null())
            .stdout(log.try_clone()?)
            .stderr(log)
            .spawn()
            .with_context(|| format!("starting {}", agent.display()))
    };
    let dir = out.display().to_string();
    let mut processes = Processes {
        observer: Some(spawn(&["observe".into(), dir.clone()], "observer.log")?),
        members: Vec::with_capacity(n),
        stopped: Vec::new(),
        lost: Vec::new(),
    };
    for uav in 0..n {
        let args = ["member".into(), dir.clone(), uav.to_string()];
        processes
            .members
            .push(Some(spawn(&args, &format!("{uav}.log"))?));
    }
    let started = Instant::now();
    // The members and the observer report ready.
    let mut watch = Watch::new(rx, roster, n, n + 1);
    // The last tick sent, kept if the run ends in an error (an interrupted one's, often: a
    // signal to the whole process group takes the agents too, and the launcher sees them die).
    let mut t = 0u64;
    // Real time: the ticks held for a quorum, and for how long in all.
    let (mut held_ticks, mut held) = (0u64, Duration::ZERO);
    let result = (|| -> anyhow::Result<(f64, Vec<FaultRecord>)> {
        while !watch.ready.iter().all(|r| *r) {
            if interrupted() {
                return Ok((0.0, Vec::new()));
            }
            if started.elapsed() > START_TIMEOUT {
                let waiting: Vec<usize> = (0..=n).filter(|&k| !watch.ready[k]).collect();
                bail!(
                    "the swarm did not mesh in {START_TIMEOUT:?} (not ready: {waiting:?}; see {}/logs)",
                    out.display()
                );
            }
            processes.check_alive()?;
            watch.take(Duration::from_millis(50));
        }
        let faults = schedule(&scenario.faults, n, scenario.seed);
        let mut down = vec![false; n];
        let mut killed_at: BTreeMap<u32, u64> = BTreeMap::new();
        let ticking = Instant::now();
        let mut last_tick = ticking;
        let limit = scenario.params.max_iterations + OVERRUN;
        while t < limit && !interrupted() {
            t += 1;
            match mode {
                Mode::LockStep => {
                    let since = Instant::now();
                    loop {
                        // A process whose token went (it died on its own) is not waited for.
                        for &u in watch.gone_at.keys().filter(|&&u| (u as usize) < n) {
                            if !std::mem::replace(&mut down[u as usize], true) {
                                processes.lost.push(u);
                            }
                        }
                        let waiting: Vec<usize> = (0..n)
                            .filter(|&j| !down[j] && !watch.reported[j].contains_key(&(t - 1)))
                            .collect();
                        if waiting.is_empty() || processes.observer_done() || interrupted() {
                            break;
                        }
                        if since.elapsed() > TICK_TIMEOUT {
                            for &j in &waiting {
                                down[j] = true;
                                processes.lost.push(j as u32);
                            }
                            break;
                        }
                        watch.take(Duration::from_millis(20));
                    }
                }
                Mode::RealTime { rate_hz } | Mode::OwnClocks { rate_hz } => {
                    // On schedule, but never sooner than three quarters of a period after the
                    // last tick: a clock that fell behind (the machine stalled) and caught up
                    // with ticks sent back to back would give no one time to report, and every
                    // member left unlisted for more than the heartbeat would be taken as lost.
                    // It catches up at 4/3 of the rate instead.
                    let gap = Duration::from_secs_f64(0.75 / rate_hz);
                    let due = (ticking + held + Duration::from_secs_f64(t as f64 / rate_hz))
                        .max(last_tick + gap);
                    if own_clocks {
                        // The members step at the tick's time on their own: a fault due at t
                        // strikes half a period before, between its member's steps t − 1 and t.
                        // Its state of t − 1 has left by then, so the others hear it a step
                        // longer than the simulator's radio lets them.
                        let strike = due - Duration::from_secs_f64(0.5 / rate_hz);
                        while let Some(left) = strike.checked_duration_since(Instant::now())
                            && !interrupted()
                        {
                            watch.take(left.min(POLL));
                        }
                        strike_due(&faults, t, &mut down, &mut killed_at, &mut processes)?;
                    }
                    while let Some(left) = due.checked_duration_since(Instant::now())
                        && !interrupted()
                    {
                        watch.take(left.min(POLL));
                    }
                    // On their own clocks the members do not wait for the ticks: a hold would
                    // only part the observer's time from theirs.
                    if !own_clocks
                        && let Some(h) = watch.hold(&down, t - 1, HOLD_LIMIT, interrupted)
                    {
                        held_ticks += 1;
                        held += h;
                    }
                }
            }
            if processes.observer_done() || interrupted() {
                break;
            }
            // The member dies just after reporting t − 1 (the record has its last move), and
            // tick t does not list it: it is last heard at step t − 1, as in the simulator.
            if matches!(mode, Mode::LockStep) && faults.iter().any(|f| f.at <= t && !down[f.uav]) {
                watch.take(KILL_SETTLE);
            }
            strike_due(&faults, t, &mut down, &mut killed_at, &mut processes)?;
            // The states of t − 1 everyone is to hear: those that came (in real time, by the
            // tick's deadline; a late one is unheard by every replica alike). Members on their
            // own clocks hear each other directly.
            let states: Vec<Relayed> = (0..n)
                .filter(|&j| !down[j] && !own_clocks)
                .filter_map(|j| watch.reported[j].get(&(t - 1)).cloned())
                .collect();
            let tick = Tick {
                tick: t,
                time_us: now_us(),
                states,
                ..Tick::default()
            };
            Link::send(&ticks, &clock.seal_tick(tick))?;
            last_tick = Instant::now();
        }
        // Let the last tokens go (a stopped process's goes after the lease).
        let settle = Instant::now() + lease * 3;
        while Instant::now() < settle
            && !interrupted()
            && !killed_at.keys().all(|u| watch.gone_at.contains_key(u))
        {
            watch.take(Duration::from_millis(20));
        }
        let records = faults
            .iter()
            .filter(|f| killed_at.contains_key(&(f.uav as u32)))
            .map(|f| FaultRecord {
                iteration: f.at,
                uav: f.uav as u32,
                kind: f.kind.as_str(),
                token_gone_after_ms: watch
                    .gone_at
                    .get(&(f.uav as u32))
                    .map(|g| g.saturating_sub(killed_at[&(f.uav as u32)]) as f64 / 1000.0),
            })
            .collect();
        Ok((ticking.elapsed().as_secs_f64(), records))
    })();
    // Whatever happened: end the run, let the processes write their stats, then clear up.
    for _ in 0..3 {
        let end = Tick {
            tick: END,
            time_us: now_us(),
            ..Tick::default()
        };
        drop(Link::send(&ticks, &clock.seal_tick(end)));
        std::thread::sleep(Duration::from_millis(30));
    }
    let stopped = interrupted();
    let observer_ok = processes.finish(if stopped {
        INTERRUPT_GRACE
    } else {
        Duration::from_secs(10)
    });
    drop(link.close());
    let (ticking_s, records) = match result {
        Err(_) if stopped => (started.elapsed().as_secs_f64(), Vec::new()),
        r => r?,
    };
    // Interrupted, the observer may not have written its files in the grace it had.
    if !stopped && !observer_ok {
        bail!(
            "the observer failed (see {}/logs/observer.log)",
            out.display()
        );
    }
    if !stopped && !out.join("metrics.json").exists() {
        bail!(
            "the observer wrote no metrics.json (see {}/logs)",
            out.display()
        );
    }
    let mut summary = summarise(
        &out,
        &run,
        mode,
        n,
        t,
        started.elapsed().as_secs_f64(),
        ticking_s,
        guard_totals(&watch.guard),
        records,
        processes.lost.clone(),
    )?;
    summary.interrupted = stopped;
    summary.held_ticks = held_ticks;
    summary.held_s = held.as_secs_f64();
    write_json(&out.join("network.json"), &summary)?;
    Ok(summary)
}

/// Makes real the faults due by step `t` not yet made real: each member killed or stopped,
/// `down`, and when (µs) in `killed_at`.
fn strike_due(
    faults: &[echelon::faults::Fault],
    t: u64,
    down: &mut [bool],
    killed_at: &mut BTreeMap<u32, u64>,
    processes: &mut Processes,
) -> anyhow::Result<()> {
    for f in faults.iter().filter(|f| f.at <= t) {
        if std::mem::replace(&mut down[f.uav], true) {
            continue;
        }
        killed_at.insert(f.uav as u32, now_us());
        processes.make_real(f.uav, f.kind)?;
    }
    Ok(())
}

/// The processes of the run.
struct Processes {
    observer: Option<Child>,
    members: Vec<Option<Child>>,
    /// Stopped (comm_loss) members, to continue and kill at the end.
    stopped: Vec<Child>,
    lost: Vec<u32>,
}

impl Processes {
    /// An error if a process died before the run began.
    fn check_alive(&mut self) -> anyhow::Result<()> {
        for (who, c) in self
            .members
            .iter_mut()
            .enumerate()
            .filter_map(|(k, c)| Some((k.to_string(), c.as_mut()?)))
            .chain(self.observer.as_mut().map(|c| ("observer".to_string(), c)))
        {
            if let Some(status) = c.try_wait()? {
                bail!("process {who} exited at start-up ({status}; see its log)");
            }
        }
        Ok(())
    }

    fn observer_done(&mut self) -> bool {
        self.observer
            .as_mut()
            .is_none_or(|c| c.try_wait().ok().flatten().is_some())
    }

    fn make_real(&mut self, uav: usize, kind: FaultKind) -> anyhow::Result<()> {
        let Some(mut child) = self.members[uav].take() else {
            return Ok(());
        };
        match kind {
            FaultKind::CommLoss => {
                // SAFETY: signalling our own child by its pid.
                if unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGSTOP) } != 0 {
                    bail!("could not stop member {uav}");
                }
                self.stopped.push(child);
            }
            _ => {
                child
                    .kill()
                    .with_context(|| format!("killing member {uav}"))?;
                drop(child.wait());
            }
        }
        Ok(())
    }

    /// Waits for every process to end (killing what has not within `grace`); whether the
    /// observer ended well.
    fn finish(&mut self, grace: Duration) -> bool {
        let deadline = Instant::now() + grace;
        let mut observer_ok = false;
        if let Some(mut c) = self.observer.take() {
            observer_ok = wait_until(&mut c, deadline).is_some_and(|s| s.success());
        }
        for mut c in self.members.iter_mut().filter_map(Option::take) {
            wait_until(&mut c, deadline);
        }
        for mut c in self.stopped.drain(..) {
            // SAFETY: signalling our own child by its pid.
            unsafe { libc::kill(c.id() as libc::pid_t, libc::SIGCONT) };
            drop(c.kill());
            drop(c.wait());
        }
        observer_ok
    }
}

/// A child the kernel kills when the launcher dies, however it dies (Linux): a launcher
/// killed by SIGKILL leaves no agent behind.
fn die_with_parent(command: &mut Command) {
    #[cfg(target_os = "linux")]
    {
        use std::os::unix::process::CommandExt;
        // SAFETY: prctl is async-signal-safe, and the closure touches nothing else.
        unsafe {
            command.pre_exec(|| {
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                Ok(())
            });
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = command;
}

fn wait_until(c: &mut Child, deadline: Instant) -> Option<std::process::ExitStatus> {
    loop {
        if let Ok(Some(s)) = c.try_wait() {
            return Some(s);
        }
        if Instant::now() > deadline {
            drop(c.kill());
            drop(c.wait());
            return None;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}
