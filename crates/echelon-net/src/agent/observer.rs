//! The observer's process: its replica flies no one, records every member's state as they
//! report it, and writes the run's files.

use std::io::Write;
use std::path::Path;
use std::time::Instant;

use echelon::mission::Saying;
use echelon::topology::agreeing_mean;
use echelon::{Mission, Role};
use glam::DVec3;

use super::{Inbox, LISTEN, Node, heard, may_go_on};
use crate::rundir::{
    ObserverStats, cpu_seconds, reformations, stats_path, write_atomic, write_json,
};
use crate::wire::State;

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
    let mut last_said: Vec<Option<Saying>> = vec![None; n];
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
        if !inbox.listen(&mut node, mission.iteration(), LISTEN) {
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
            let store = &inbox.store;
            // On their own clocks the members heard each other directly: who the observer
            // heard is the best guess of who they heard.
            let talked: Vec<usize> = if node.config.own_clocks {
                (0..n)
                    .filter(|&j| store.at(j as u32, t - 1).is_some())
                    .collect()
            } else {
                now.heard().map(|j| j as usize).collect()
            };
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
            // not what the observer's replica of it holds, counted (and the first told). A
            // saying the same as the member's last is a member whose own mission ended saying
            // its last state again (a flying member's own heartbeat moves every step): taken
            // in, as its neighbours take it, but not counted.
            for s in &states {
                let Some(saying) = &s.saying else { continue };
                let j = s.uav as usize;
                let own = mission.saying(j).unwrap_or_default();
                let again = last_said[j].as_ref() == Some(&**saying);
                if !again {
                    last_said[j] = Some((**saying).clone());
                }
                if own != **saying && !again {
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
