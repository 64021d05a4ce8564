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
//! then only the clock. The observer hears every state directly too, late ones included. On
//! their own clocks ([`crate::launch::Mode::OwnClocks`]) the members hear each other directly
//! throughout, and the ticks carry no states.

use std::collections::{BTreeMap, VecDeque};
use std::path::Path;
use std::sync::mpsc::{self, Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

use anyhow::Context;
use echelon::mission::Phase;
use echelon::world::Status;
use echelon::{Heard, Mission, Scenario};
use glam::DVec3;

use crate::roster::{Guard, Roster};
use crate::rundir::{SwarmConfig, Topology};
use crate::transport::{Link, client_config, peer_config};
use crate::wire::{END, Message, State, Tick, now_us};

mod member;
mod observer;

pub use member::member;
pub use observer::observer;

/// How long a process listens before it looks again at what is due.
const LISTEN: Duration = Duration::from_millis(20);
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

    /// Takes in `s`, dropping the states before it of ticks before `floor` (those the process
    /// has stepped past); `s` itself is kept however old, unless a newer state is in hand.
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

    /// Member `uav`'s newest state of a step before `step`.
    fn newest_before(&self, uav: usize, step: u64) -> Option<&State> {
        self.0[uav].iter().rev().find(|s| s.tick < step)
    }
}

/// What a process has taken in: the members' states, the clock's ticks not yet acted on, and
/// when the clock last spoke.
struct Inbox {
    store: Store,
    ticks: BTreeMap<u64, Tick>,
    clock_seen: bool,
    /// The first tick heard and its time (µs): the start of every process's own clock.
    first: Option<(u64, u64)>,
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
            first: None,
            heard_clock: Instant::now(),
            waiting: None,
        }
    }

    /// Takes in what came within a short wait. The states are checked when they are needed:
    /// for a step, or (`starting`) to know who is there. False once the run is over: the clock
    /// ended it or fell silent, or the link is gone.
    fn listen(&mut self, node: &mut Node, iteration: u64, wait: Duration) -> bool {
        let starting = iteration == 0;
        match node.next(wait) {
            Ok(new) => {
                for t in new {
                    if t.tick == END {
                        return false;
                    }
                    self.heard_clock = Instant::now();
                    self.clock_seen = true;
                    self.first.get_or_insert((t.tick, t.time_us));
                    // A process still hearing the states directly (the observer, or a member on
                    // its own clock, whose ticks carry none) keeps the relayed copies with them;
                    // a member in flight on the relay steps with the tick's own.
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
        uav: uav as u32,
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
