//! A member's process: its replica of the mission, stepped on the clock's ticks with the states
//! they carry, or on its own clock with the states it heard directly.

use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::bail;
use echelon::world::Status;
use echelon::{Mission, Role};

use super::{HELLO_EVERY, Inbox, LISTEN, Node, heard, own_state};
use crate::roster::Sender;
use crate::rundir::{MemberStats, cpu_seconds, reformations, stats_path, write_json};
use crate::transport::Link;
use crate::wire::{State, now_us};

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
    let mut clock = OwnClock::new(node.config.own_clocks, node.config.rate_hz);
    // On its own clock: the step of the newest state of each member it stepped with.
    let mut stepped_with: Vec<Option<u64>> = vec![None; n];
    'run: loop {
        let wait = clock.wait(inbox.first);
        if !inbox.listen(&mut node, mission.iteration(), wait) {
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
        // Each step: the states to step with (of the step before), or none once the
        // mission is over (then it holds and says its last state again).
        let mut due: Vec<(u64, Vec<State>)> = Vec::new();
        if clock.on {
            // On its own clock: at each step's time, the newest state of each other member
            // that came since its last step (heard directly, checked now), of the step before
            // or, from a member running late, older (the store keeps each member's newest,
            // however old); and its own.
            inbox.ticks.clear();
            while let Some(step) = clock.due(inbox.first, mission.iteration()) {
                let fresh = node.states(|u, t| inbox.store.at(u, t).is_some());
                for s in fresh {
                    inbox.store.put(s, mission.iteration());
                }
                let mut states = Vec::with_capacity(n);
                for j in (0..n).filter(|&j| j != me) {
                    let newest = inbox.store.newest_before(j, step);
                    let fresh = |s: &&State| stepped_with[j].is_none_or(|h| s.tick > h);
                    if let Some(s) = newest.filter(fresh) {
                        stepped_with[j] = Some(s.tick);
                        states.push(s.clone());
                    }
                }
                states.push(last.clone());
                due.push((step, states));
            }
        } else {
            if inbox.clock_seen && node.states.take().is_some() {
                // The first tick says everyone is ready: from now on the states come in the
                // ticks, and the router need not pass this process every other member's.
                node.unchecked.clear();
            }
            // Exactly the states the tick carries, this member's own among them, in both
            // modes: every replica then hears the same and takes the same decisions (in real
            // time, a state that missed the tick's deadline is unheard by everyone alike, its
            // sender's replica included). A tick ahead of the replica's step (one was lost)
            // carries none of this step's.
            while let Some((t, tick)) = inbox.ticks.pop_first() {
                let step = mission.iteration() + 1 + due.len() as u64;
                if mission.outcome().is_some() || t == step {
                    due.push((t, tick.states.into_iter().map(|r| r.state).collect()));
                } else if t > step {
                    due.push((step, Vec::new()));
                    inbox.ticks.insert(t, tick);
                }
            }
        }
        for (t, states) in due {
            if mission.outcome().is_some() {
                // The mission is over for this replica: hold, and keep answering the clock.
                last.tick = t;
                last.time_us = now_us();
                send(&last, &mut stats)?;
                continue;
            }
            let step = mission.iteration() + 1;
            let now = now_us();
            // A tick carries the states of the step before; on its own clock a member may also
            // hear a late one.
            for s in states.iter().filter(|s| s.tick < step) {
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
    stats.own_clock = clock.on;
    stats.late_steps = clock.late;
    stats.cpu_s = cpu_seconds();
    stats.wall_s = started.elapsed().as_secs_f64();
    write_json(&stats_path(dir, &uav.to_string()), &stats)?;
    node.link.close()?;
    Ok(())
}

/// A member's own clock (see [`crate::launch::Mode::OwnClocks`]): step s is due a period after
/// step s − 1, the first tick's step at that tick's time, as the launcher's ticks are (GPS time,
/// in a real swarm). A process that fell behind (the machine stalled) catches up at 4/3 of the
/// rate, as the launcher's clock does: steps back to back would hear no one.
struct OwnClock {
    on: bool,
    period_us: u64,
    /// The steps it has counted (its mission's, then those it held after the mission ended).
    beat: u64,
    /// When it last stepped, µs.
    last_us: u64,
    /// Steps taken more than half a period after they were due.
    late: u64,
}

impl OwnClock {
    fn new(on: bool, rate_hz: f64) -> OwnClock {
        let period_us = if rate_hz > 0.0 { 1e6 / rate_hz } else { 0.0 };
        OwnClock {
            on,
            period_us: period_us as u64,
            beat: 0,
            last_us: 0,
            late: 0,
        }
    }

    /// When the next step is due, µs (once the first tick has come).
    fn next_us(&self, first: Option<(u64, u64)>) -> Option<u64> {
        let (tick, at) = first?;
        let on_time = at + (self.beat + 1).saturating_sub(tick) * self.period_us;
        Some(on_time.max(self.last_us + self.period_us * 3 / 4))
    }

    /// How long to listen before looking again.
    fn wait(&self, first: Option<(u64, u64)>) -> Duration {
        match self.next_us(first).filter(|_| self.on) {
            Some(due) => Duration::from_micros(due.saturating_sub(now_us())).min(LISTEN),
            None => LISTEN,
        }
    }

    /// The step due now, if one is: counted as taken. `iteration` is the mission's, which
    /// the clock follows while the mission runs.
    fn due(&mut self, first: Option<(u64, u64)>, iteration: u64) -> Option<u64> {
        let due = self.next_us(first)?;
        let now = now_us();
        if now < due {
            return None;
        }
        self.late += u64::from(now > due + self.period_us / 2);
        self.beat = self.beat.max(iteration) + 1;
        self.last_us = now;
        Some(self.beat)
    }
}
