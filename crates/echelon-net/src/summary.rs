//! `network.json`: what the launcher and every process measured of a networked run, summed.

use std::path::Path;

use serde::Serialize;

use crate::launch::Mode;
use crate::roster::Guard;
use crate::rundir::{Ages, MemberStats, ObserverStats, stats_path};

/// `network.json`: the run as the network saw it.
#[derive(Debug, Serialize)]
pub struct Summary {
    pub run: String,
    pub mode: &'static str,
    /// Ended early by a signal (SIGINT, SIGTERM): the record stops where the swarm was.
    pub interrupted: bool,
    pub rate_hz: Option<f64>,
    /// Real time: ticks the clock held past their due time because fewer than three quarters
    /// of the live members' states had come (a swarm-wide stall of the machine), and the time
    /// held in all, s; the schedule moved on by it.
    pub held_ticks: u64,
    pub held_s: f64,
    pub members: usize,
    pub ticks: u64,
    pub wall_s: f64,
    /// From the launch to every process ready (the mesh complete), s.
    pub mesh_s: f64,
    /// Tick rate achieved, per s of the ticking (after the start-up).
    pub tick_rate_hz: f64,
    /// State messages the members sent, per s, summed over the swarm.
    pub sent_per_s: f64,
    /// Messages the members accepted (every member's first states, then the clock's ticks), per
    /// s, summed over the swarm.
    pub received_per_s: f64,
    /// Other members' states the members stepped with (each relayed in a tick), per s, summed.
    pub heard_per_s: f64,
    /// CPU per member process, % of one core (mean and largest over those that reported).
    pub cpu_pct_mean: Option<f64>,
    pub cpu_pct_max: Option<f64>,
    /// Age of the neighbour states used in the steps, pooled over the members, ms.
    pub age_p50_ms: Option<f64>,
    pub age_p99_ms: Option<f64>,
    pub age_samples: u64,
    /// Everything the members and the observer dropped, by kind.
    pub rejected: RejectedTotals,
    /// Largest spread of the members' virtual-leader estimates, map units (`consensus.csv`).
    pub max_leader_spread: Option<f64>,
    pub faults: Vec<FaultRecord>,
    /// Listed states the observer never got within its wait (lock-step; 0 in a sound run).
    pub missing: u64,
    /// Lock-step: members that stopped answering without a fault (their process died).
    pub lost_without_fault: Vec<u32>,
    pub member_stats: usize,
    /// Of those, the processes that flew only their own member (distributed coordination).
    pub flying_only_themselves: usize,
    /// Of those, the processes that stepped on their own clocks, hearing the others directly.
    pub on_own_clocks: usize,
    /// On their own clocks: the steps taken more than half a period late, summed.
    pub late_steps: u64,
    /// State bytes the members sent, per s, summed over the swarm.
    pub sent_bytes_per_s: f64,
    /// Sayings the members dropped as not fitting the swarm.
    pub unfit_sayings: u64,
    /// Sayings that were not what the observer's replica of their member held (each taken in
    /// instead; 0 in lock-step). A member whose own mission ended while the observer's went on
    /// repeats its last saying, which is not counted again.
    pub observer_replica_apart: u64,
    /// The first and last iteration at which a member's own mission ended (arrived, or not),
    /// beside the observer's record of the run; members still flying when the run stopped are
    /// not in it.
    pub members_ended: Option<(u64, u64)>,
    /// The members whose own re-formations (iterations and slots, to the last digit) were not
    /// those the observer recorded, up to where each member's mission ended.
    pub formed_otherwise: Vec<u32>,
}

#[derive(Debug, Default, Serialize)]
pub struct RejectedTotals {
    pub malformed: u64,
    pub unsigned: u64,
    pub unknown_key: u64,
    pub bad_signature: u64,
    pub replayed: u64,
}

#[derive(Debug, Serialize)]
pub struct FaultRecord {
    pub iteration: u64,
    pub uav: u32,
    pub kind: &'static str,
    /// From the kill (or stop) to its liveliness token going, as the launcher saw it, ms.
    pub token_gone_after_ms: Option<f64>,
}

pub(crate) fn guard_totals(guard: &Guard) -> RejectedTotals {
    let c = guard.counts;
    RejectedTotals {
        malformed: c.malformed,
        unsigned: c.unsigned,
        unknown_key: c.unknown_key,
        bad_signature: c.bad_signature,
        replayed: c.replayed,
    }
}

#[allow(clippy::too_many_arguments)]
pub(crate) fn summarise(
    out: &Path,
    run: &str,
    mode: Mode,
    n: usize,
    ticks: u64,
    wall_s: f64,
    ticking_s: f64,
    launcher: RejectedTotals,
    faults: Vec<FaultRecord>,
    lost: Vec<u32>,
) -> anyhow::Result<Summary> {
    let read = |who: &str| -> Option<String> { std::fs::read_to_string(stats_path(out, who)).ok() };
    let members: Vec<MemberStats> = (0..n)
        .filter_map(|u| serde_json::from_str(&read(&u.to_string())?).ok())
        .collect();
    let observer: ObserverStats = read("observer")
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or_default();
    let mut ages = Ages::default();
    let mut rejected = launcher;
    for m in &members {
        ages.merge(&m.ages);
    }
    for c in members
        .iter()
        .map(|m| m.received)
        .chain([observer.received])
    {
        rejected.malformed += c.malformed;
        rejected.unsigned += c.unsigned;
        rejected.unknown_key += c.unknown_key;
        rejected.bad_signature += c.bad_signature;
        rejected.replayed += c.replayed;
    }
    let cpu: Vec<f64> = members
        .iter()
        .filter(|m| m.wall_s > 0.0)
        .map(|m| 100.0 * m.cpu_s / m.wall_s)
        .collect();
    let per_s = |v: u64| v as f64 / ticking_s.max(1e-9);
    Ok(Summary {
        run: run.into(),
        mode: match mode {
            Mode::LockStep => "lock-step",
            Mode::RealTime { .. } => "real-time",
            Mode::OwnClocks { .. } => "own-clocks",
        },
        interrupted: false,
        held_ticks: 0,
        held_s: 0.0,
        rate_hz: mode.rate_hz(),
        members: n,
        ticks,
        wall_s,
        mesh_s: (wall_s - ticking_s).max(0.0),
        tick_rate_hz: per_s(ticks),
        sent_per_s: per_s(members.iter().map(|m| m.sent).sum()),
        received_per_s: per_s(members.iter().map(|m| m.received.accepted).sum()),
        heard_per_s: per_s(ages.count()),
        cpu_pct_mean: (!cpu.is_empty()).then(|| cpu.iter().sum::<f64>() / cpu.len() as f64),
        cpu_pct_max: cpu.iter().copied().reduce(f64::max),
        age_p50_ms: ages.quantile_ms(0.5),
        age_p99_ms: ages.quantile_ms(0.99),
        age_samples: ages.count(),
        rejected,
        max_leader_spread: (observer.steps > 0).then_some(observer.max_leader_spread),
        faults,
        missing: observer.missing,
        lost_without_fault: lost,
        member_stats: members.len(),
        flying_only_themselves: members.iter().filter(|m| m.flies_only_itself).count(),
        on_own_clocks: members.iter().filter(|m| m.own_clock).count(),
        late_steps: members.iter().map(|m| m.late_steps).sum(),
        sent_bytes_per_s: per_s(members.iter().map(|m| m.sent_bytes).sum()),
        unfit_sayings: members.iter().map(|m| m.unfit_sayings).sum(),
        observer_replica_apart: observer.replica_apart,
        formed_otherwise: (members.iter())
            .filter(|m| {
                let end = m.outcome.as_ref().map_or(u64::MAX, |o| o.0);
                let recorded = observer.reformations.iter().filter(|r| r.0 <= end);
                !m.reformations.iter().eq(recorded)
            })
            .map(|m| m.uav)
            .collect(),
        members_ended: {
            let ended = members
                .iter()
                .filter_map(|m| m.outcome.as_ref().map(|o| o.0));
            ended.clone().min().zip(ended.max())
        },
    })
}
