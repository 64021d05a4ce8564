//! The processes of a networked swarm: one per member, and the observer.
//!
//! A member's process runs its replica of the mission ([`echelon::Mission::replica`]): on each
//! of the clock's ticks it feeds the replica the states it heard, takes the one
//! [`echelon::Mission::step`], and broadcasts its own member's new state. Nothing of the
//! simulator is re-implemented here: the replica is the simulator's mission.
//!
//! The observer runs the observer's replica: every member's state comes from the network, the
//! fault schedule gives the true statuses, and at the end it writes `trajectory.csv`,
//! `events.csv` and `metrics.json` exactly as `echelon run` does, and `consensus.csv` (the
//! spread of the members' virtual-leader estimates per iteration).
//!
//! A tick carries the states of the previous tick that count as heard, as their members signed
//! them: a member hears every member's first state directly (so it knows the swarm is there),
//! then only the clock. The observer hears every state directly too, late ones included.

use std::collections::{BTreeMap, VecDeque};
use std::io::Write;
use std::path::Path;
use std::sync::mpsc::{self, Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use echelon::mission::{Phase, Saying};
use echelon::topology::agreeing_mean;
use echelon::world::Status;
use echelon::{Heard, Mission, Role, Scenario};
use glam::DVec3;

use crate::roster::{Guard, Roster, Sender};
use crate::rundir::{
    MemberStats, ObserverStats, SwarmConfig, Topology, cpu_seconds, reformations, stats_path,
    write_atomic, write_json,
};
use crate::transport::{Link, client_config, peer_config};
use crate::wire::{END, Message, State, Tick, now_us};

/// How long the lock-step observer waits for a listed state before it goes on without it.
const LISTED_WAIT: Duration = Duration::from_secs(10);
/// A process that hears nothing from the clock for this long takes the run as over (before
/// the first tick, for [`START_SILENCE`]: a large swarm takes a while to mesh).
const CLOCK_SILENCE: Duration = Duration::from_secs(60);
const START_SILENCE: Duration = Duration::from_secs(300);
/// How often a process repeats its first state until the first tick (the mesh is forming), in
/// a swarm of up to 5: every process hears every other's, so the traffic would grow as N² (and
/// each copy is checked); a swarm of N repeats every N/5 times this, so the whole swarm says
/// about 50 hellos a second. 50 processes through a router were ready 19 s after the launch
/// with every process repeating at 10 Hz, 1.2 s with this.
const HELLO_EVERY: Duration = Duration::from_millis(100);
/// States kept per member at most. A process keeps every state it has yet to step with: in
/// lock-step the clock waits for the members, not for the observer, which may fall a few
/// hundred steps behind them (its step records too) and must still find their states.
const KEPT: usize = 4096;

enum Input {
    State(Vec<u8>),
    Tick(Vec<u8>),
}

/// One process's connection: its link, what it hears, its check of it.
struct Node {
    link: Link,
    rx: Receiver<Input>,
    guard: Guard,
    /// States received and not yet checked.
    unchecked: Vec<Vec<u8>>,
    config: SwarmConfig,
    /// The members' states, heard directly; `None` once a member needs only the clock's ticks.
    states: Option<zenoh::pubsub::Subscriber<()>>,
    _ticks: zenoh::pubsub::Subscriber<()>,
}

impl Node {
    fn open(dir: &Path) -> anyhow::Result<(Node, Scenario)> {
        let config = SwarmConfig::load(dir)?;
        let path = dir.join("scenario.toml");
        let text = std::fs::read_to_string(&path).with_context(|| path.display().to_string())?;
        let scenario = Scenario::from_toml_str(&text, &path.display().to_string())?;
        let roster = Roster::load(dir)?;
        let lease = Duration::from_millis(config.lease_ms);
        let hub = std::slice::from_ref(&config.hub);
        let link = Link::open(
            &config.run,
            match config.topology {
                Topology::Router => client_config(hub, lease)?,
                Topology::Mesh => peer_config(&["tcp/127.0.0.1:0".to_string()], hub, lease)?,
            },
        )?;
        let (tx, rx) = mpsc::channel();
        let (a, b) = (tx.clone(), tx);
        let states = link.on_states(move |p| drop(a.send(Input::State(p))))?;
        let ticks = link.on_ticks(move |p| drop(b.send(Input::Tick(p))))?;
        let node = Node {
            link,
            rx,
            guard: Guard::new(roster),
            unchecked: Vec::new(),
            config,
            states: Some(states),
            _ticks: ticks,
        };
        Ok((node, scenario))
    }

    /// Everything that came within `timeout` of waiting, and all that is there already: the
    /// ticks the guard accepts. States are put aside unchecked, for [`Node::states`] to check
    /// as one batch.
    fn next(&mut self, timeout: Duration) -> Result<Vec<Tick>, RecvTimeoutError> {
        let mut ticks = Vec::new();
        let mut input = Some(self.rx.recv_timeout(timeout)?);
        while let Some(i) = input {
            match i {
                Input::Tick(p) => {
                    if let Ok(Message::Tick(t)) = self.guard.accept(&p) {
                        ticks.push(t);
                    }
                }
                Input::State(p) if self.states.is_some() => self.unchecked.push(p),
                Input::State(_) => {}
            }
            input = self.rx.try_recv().ok();
        }
        Ok(ticks)
    }

    /// The states put aside that the guard accepts, checked together; `have` says whether a
    /// sender's state of a tick is in hand already, and then a copy is not checked again (the
    /// first state is repeated until the first tick).
    fn states(&mut self, have: impl Fn(u32, u64) -> bool) -> Vec<State> {
        if self.unchecked.is_empty() {
            return Vec::new();
        }
        let mut payloads = std::mem::take(&mut self.unchecked);
        payloads.retain(|p| !State::peek(p).is_some_and(|(uav, tick)| have(uav, tick)));
        self.guard
            .accept_all(&payloads)
            .into_iter()
            .filter_map(|m| match m {
                Ok(Message::State(s)) => Some(s),
                _ => None,
            })
            .collect()
    }
}

/// The states heard from each member, the newest last.
struct Store(Vec<VecDeque<State>>);

impl Store {
    fn new(n: usize) -> Store {
        Store(vec![VecDeque::new(); n])
    }

    /// Takes in `s`, dropping the states of ticks before `floor` (those the process has
    /// stepped past).
    fn put(&mut self, s: State, floor: u64) {
        if let Some(q) = self.0.get_mut(s.uav as usize) {
            while q.front().is_some_and(|f| f.tick < floor) {
                q.pop_front();
            }
            if q.back().is_some_and(|b| b.tick == s.tick) {
                // A first state said again (before the first tick): the newest copy.
                q.pop_back();
            }
            if q.back().is_some_and(|b| b.tick > s.tick) {
                return;
            }
            q.push_back(s);
            if q.len() > KEPT {
                q.pop_front();
            }
        }
    }

    fn at(&self, uav: u32, tick: u64) -> Option<&State> {
        self.0
            .get(uav as usize)?
            .iter()
            .rev()
            .find(|s| s.tick == tick)
    }

    fn newest(&self, uav: usize) -> Option<&State> {
        self.0[uav].back()
    }
}

/// What a process has taken in: the members' states, the clock's ticks not yet acted on, and
/// when the clock last spoke.
struct Inbox {
    store: Store,
    ticks: BTreeMap<u64, Tick>,
    clock_seen: bool,
    heard_clock: Instant,
    /// Lock-step: since when the coming step has waited for a listed state.
    waiting: Option<Instant>,
}

impl Inbox {
    fn new(n: usize) -> Inbox {
        Inbox {
            store: Store::new(n),
            ticks: BTreeMap::new(),
            clock_seen: false,
            heard_clock: Instant::now(),
            waiting: None,
        }
    }

    /// Takes in what came within a short wait. The states are checked when they are needed:
    /// for a step, or (`starting`) to know who is there. False once the run is over: the clock
    /// ended it or fell silent, or the link is gone.
    fn listen(&mut self, node: &mut Node, iteration: u64) -> bool {
        let starting = iteration == 0;
        match node.next(Duration::from_millis(20)) {
            Ok(new) => {
                for t in new {
                    if t.tick == END {
                        return false;
                    }
                    self.heard_clock = Instant::now();
                    self.clock_seen = true;
                    // A process still hearing the states directly (the observer) keeps the relayed
                    // copies with them; a member in flight steps with the tick's own.
                    if node.states.is_some() {
                        for r in &t.states {
                            self.store.put(r.state.clone(), iteration);
                        }
                    }
                    self.ticks.insert(t.tick, t);
                }
            }
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => return false,
        }
        let n = self.store.0.len();
        if !self.ticks.is_empty() || starting || node.unchecked.len() > 4 * n {
            let fresh = node.states(|u, t| self.store.at(u, t).is_some());
            for s in fresh {
                // The next step needs the states of this iteration, nothing older.
                self.store.put(s, iteration);
            }
        }
        let silence = if self.clock_seen {
            CLOCK_SILENCE
        } else {
            START_SILENCE
        };
        self.heard_clock.elapsed() <= silence
    }
}

/// Lock-step: whether the coming step may go on with `missing` of its listed states not come:
/// not for [`LISTED_WAIT`] from the first `waiting`, then without them (counted in `missed`).
fn may_go_on(waiting: &mut Option<Instant>, missing: usize, missed: &mut u64) -> bool {
    if missing > 0 {
        let since = *waiting.get_or_insert_with(Instant::now);
        if since.elapsed() < LISTED_WAIT {
            return false;
        }
        *missed += missing as u64;
    }
    *waiting = None;
    true
}

fn heard(s: &State) -> Heard {
    let p = s.position;
    let v = s.virtual_leader;
    Heard {
        iteration: s.tick,
        position: DVec3::new(p[0], p[1], p[2]),
        leader: v[0].is_finite().then(|| DVec3::new(v[0], v[1], v[2])),
    }
}

/// The state member `uav` broadcasts after its replica's step (`tick`: the clock's).
fn own_state(m: &Mission, uav: usize, tick: u64) -> State {
    let p = m.position(uav);
    let v = m.virtual_leader().unwrap_or(DVec3::NAN);
    State {
        tick,
        time_us: now_us(),
        position: p.to_array(),
        virtual_leader: v.to_array(),
        phi: m.local_phi(uav),
        status: match m.status(uav) {
            Status::Active => 0,
            Status::CommLost => 1,
            Status::Crashed => 2,
        },
        phase: match (m.outcome(), m.phase()) {
            (Some(o), _) if o.success => 2,
            (_, Phase::Gathering) => 0,
            _ => 1,
        },
        // A member that flies only itself says its estimates and heartbeats: the others keep
        // their own from them (its estimate is the virtual leader it holds).
        saying: m.solo().and_then(|own| m.saying(own)).map(Box::new),
        ..State::default()
    }
}

/// Runs member `uav`'s process until the clock ends the run; writes `stats/<uav>.json`.
pub fn member(dir: &Path, uav: u32) -> anyhow::Result<()> {
    let started = Instant::now();
    let (mut node, scenario) = Node::open(dir)?;
    let n = scenario.count;
    let me = uav as usize;
    if me >= n {
        bail!("member {uav} is not in a swarm of {n}");
    }
    let mut mission = Mission::replica(scenario, Role::Member(me), node.config.grace)?;
    let mut sender = Sender::load(dir, uav)?;
    let publisher = node.link.state_publisher(uav)?;
    let _alive = node.link.alive(uav)?;
    let mut ready = None;
    let mut inbox = Inbox::new(n);
    let mut stats = MemberStats {
        uav,
        ..MemberStats::default()
    };
    let mut last = own_state(&mission, me, 0);
    let mut send = |state: &State, stats: &mut MemberStats| -> anyhow::Result<()> {
        let sealed = sender.seal(state.clone());
        Link::send(&publisher, &sealed)?;
        stats.sent += 1;
        stats.sent_bytes += sealed.len() as u64;
        Ok(())
    };
    send(&last, &mut stats)?;
    let mut hello = Instant::now();
    'run: loop {
        if !inbox.listen(&mut node, mission.iteration()) {
            break 'run;
        }
        // Until the clock speaks (its first tick says everyone is ready), say the first state
        // again now and then: a peer that joined the mesh late missed it.
        if !inbox.clock_seen {
            // Everyone's first state heard: this process is part of the mesh.
            if ready.is_none() && (0..n).all(|j| j == me || inbox.store.newest(j).is_some()) {
                ready = Some(node.link.token("ready", uav)?);
            }
            if hello.elapsed() > HELLO_EVERY * (n as u32 / 5).max(1) {
                send(&last, &mut stats)?;
                hello = Instant::now();
            }
        }
        if inbox.clock_seen && node.states.take().is_some() {
            // The first tick says everyone is ready: from now on the states come in the ticks,
            // and the router need not pass this process every other member's.
            node.unchecked.clear();
        }
        while let Some((&t, tick)) = inbox.ticks.first_key_value() {
            let step = mission.iteration() + 1;
            if mission.outcome().is_some() {
                // The mission is over for this replica: hold, and keep answering the clock.
                last.tick = t;
                last.time_us = now_us();
                send(&last, &mut stats)?;
                inbox.ticks.pop_first();
                continue;
            }
            if t < step {
                inbox.ticks.pop_first();
                continue;
            }
            // Exactly the states the tick carries, this member's own among them, in both
            // modes: every replica then hears the same and takes the same decisions (in real
            // time, a state that missed the tick's deadline is unheard by everyone alike, its
            // sender's replica included). A tick ahead of the replica's step (one was lost)
            // carries none of this step's.
            let now = now_us();
            let carried = tick.states.iter().map(|r| &r.state);
            for s in carried.filter(|s| s.tick == step - 1) {
                if s.uav != uav {
                    stats.ages.add(now.saturating_sub(s.time_us));
                }
                mission.hear(s.uav as usize, heard(s));
                if let Some(saying) = &s.saying {
                    mission.hear_saying(s.uav as usize, (**saying).clone());
                }
            }
            mission.step();
            stats.steps += 1;
            if mission.status(me) != Status::Active {
                // Quarantined by its own replica (a non-finite or absurd state): it leaves.
                eprintln!("member {uav}: taken out of the swarm at step {step}");
                break 'run;
            }
            last = own_state(&mission, me, step);
            send(&last, &mut stats)?;
            if t == step {
                inbox.ticks.pop_first();
            }
        }
    }
    drop(ready);
    stats.received = node.guard.counts;
    stats.outcome = mission.outcome().map(|o| (o.iteration, o.reason.clone()));
    if let Some((at, reason)) = &stats.outcome {
        eprintln!("member {uav}: its mission ended at iteration {at}: {reason}");
    }
    stats.reformations = reformations(mission.events());
    stats.flies_only_itself = mission.solo() == Some(me);
    stats.unfit_sayings = mission.unfit_sayings();
    stats.cpu_s = cpu_seconds();
    stats.wall_s = started.elapsed().as_secs_f64();
    write_json(&stats_path(dir, &uav.to_string()), &stats)?;
    node.link.close()?;
    Ok(())
}

/// Runs the observer until its replica's mission ends (or the clock ends the run); writes the
/// run's files into `dir`.
pub fn observer(dir: &Path) -> anyhow::Result<()> {
    let started = Instant::now();
    let (mut node, scenario) = Node::open(dir)?;
    let n = scenario.count;
    let scenario_faults = (scenario.faults.clone(), scenario.seed);
    let mut mission = Mission::replica(scenario, Role::Observer, node.config.grace)?;
    let _alive = node.link.alive(n as u32)?;
    let mut ready = None;
    let mut inbox = Inbox::new(n);
    let mut stats = ObserverStats::default();
    let mut spread: Vec<(u64, usize, f64)> = Vec::new();
    // The launcher kills a crash due at t just before tick t, in lock-step after the member
    // reported t − 1 (so the record has its last move): the observer waits for that state too.
    let faults = echelon::faults::schedule(&scenario_faults.0, n, scenario_faults.1);
    let killed_at = |t: u64| {
        faults
            .iter()
            .filter(move |f| f.at == t)
            .map(|f| f.uav as u32)
    };
    // How many ticks the real-time record may lag behind the clock (a recorder has no
    // deadline), fewer than the clock runs past `max_iterations`.
    const LAG: u64 = 5;
    const _: () = assert!(LAG < crate::launch::OVERRUN);
    'run: loop {
        if !inbox.listen(&mut node, mission.iteration()) {
            break 'run;
        }
        if ready.is_none() && (0..n).all(|j| inbox.store.newest(j).is_some()) {
            ready = Some(node.link.token("ready", n as u32)?);
        }
        // Step t: the members heard what tick t listed, and ended in their states of tick t.
        // Tick t + 1 lists whose of those reached the clock, so they exist: the observer waits
        // for them (in lock-step also for the members killed just before tick t + 1). In real
        // time every live member sends its state of t, listed or late: the observer records t
        // once all not down by then (killed, stopped) have come, or `LAG` ticks later at most,
        // so that a late state is recorded where it was, not as a member standing still and
        // then jumping (which the integrate stage would quarantine as an absurd step). A member
        // later still stays where it was last seen.
        loop {
            let t = mission.iteration() + 1;
            let (Some(now), Some(next)) = (inbox.ticks.get(&t), inbox.ticks.get(&(t + 1))) else {
                break;
            };
            let talked: Vec<usize> = now.heard().map(|j| j as usize).collect();
            let store = &inbox.store;
            let killed = killed_at(t + 1).filter(|&j| node.config.lock_step && now.lists(j));
            let missing = next
                .heard()
                .chain(killed)
                .filter(|&j| store.at(j, t).is_none())
                .count();
            if !may_go_on(&mut inbox.waiting, missing, &mut stats.missing) {
                break;
            }
            if !node.config.lock_step && !inbox.ticks.contains_key(&(t + LAG)) {
                let down = |j: u32| faults.iter().any(|f| f.uav == j as usize && f.at <= t);
                if (0..n as u32).any(|j| !down(j) && store.at(j, t).is_none()) {
                    break;
                }
            }
            let states: Vec<State> = (0..n as u32)
                .filter_map(|j| inbox.store.at(j, t).cloned())
                .collect();
            let estimates: Vec<DVec3> = states.iter().filter_map(|s| heard(s).leader).collect();
            // The same mean as the members agree by: estimates that agree spread exactly 0.
            if let Some(mean) = agreeing_mean(estimates.iter().copied()) {
                let s = estimates
                    .iter()
                    .map(|e| (*e - mean).length())
                    .fold(0.0, f64::max);
                stats.max_leader_spread = stats.max_leader_spread.max(s);
                spread.push((t, estimates.len(), s));
            }
            mission.talked(&talked);
            for s in &states {
                mission.hear(s.uav as usize, heard(s));
            }
            inbox.ticks.retain(|&k, _| k > t);
            stats.steps += 1;
            if !mission.step() {
                break 'run;
            }
            // What each member holds after step t, for step t + 1 to start from; where it is
            // not what the observer's replica of it holds, counted (and the first told).
            for s in &states {
                let Some(saying) = &s.saying else { continue };
                let j = s.uav as usize;
                let own = mission.saying(j).unwrap_or_default();
                if own != **saying {
                    stats.replica_apart += 1;
                    if stats.replica_apart_first.is_none() {
                        stats.replica_apart_first = Some((t, s.uav));
                        let parts = apart(&own, saying);
                        eprintln!("observer: member {j} says otherwise after step {t}: {parts}");
                    }
                }
                mission.hear_saying(j, (**saying).clone());
            }
        }
    }
    drop(ready);
    stats.received = node.guard.counts;
    let run = mission.finish();
    let mut trajectory = Vec::new();
    echelon::output::write_trajectory(&run, &mut trajectory)?;
    write_atomic(&dir.join("trajectory.csv"), &trajectory)?;
    let mut events = Vec::new();
    echelon::output::write_events(&run, &mut events)?;
    write_atomic(&dir.join("events.csv"), &events)?;
    let mut consensus = Vec::new();
    writeln!(consensus, "iteration,estimates,spread")?;
    for (t, k, s) in spread {
        writeln!(consensus, "{t},{k},{s}")?;
    }
    write_atomic(&dir.join("consensus.csv"), &consensus)?;
    if !run.scale_rows.is_empty() {
        let mut scale = Vec::new();
        echelon::output::write_scale(&run, &mut scale)?;
        write_atomic(&dir.join("formation.csv"), &scale)?;
    }
    stats.reformations = reformations(&run.events);
    stats.cpu_s = cpu_seconds();
    stats.wall_s = started.elapsed().as_secs_f64();
    write_json(&stats_path(dir, "observer"), &stats)?;
    let mut metrics = Vec::new();
    echelon::output::write_metrics(&run, &mut metrics)?;
    // Last: the launcher takes metrics.json as the sign that the record is complete.
    write_atomic(&dir.join("metrics.json"), &metrics)?;
    node.link.close()?;
    Ok(())
}

/// Which parts of two sayings differ, for the observer's log.
fn apart(own: &Saying, said: &Saying) -> String {
    let parts = [
        ("estimate", own.estimate != said.estimate),
        ("E window", own.error != said.error),
        ("altitude window", own.altitude != said.altitude),
        ("news", own.alive != said.alive || own.hops != said.hops),
        ("reach", own.reach != said.reach),
        ("notices", own.notice != said.notice),
    ];
    let differ: Vec<&str> = parts.iter().filter(|p| p.1).map(|p| p.0).collect();
    format!(
        "{} (estimate {:?} against its replica's {:?})",
        differ.join(", "),
        said.estimate,
        own.estimate
    )
}
