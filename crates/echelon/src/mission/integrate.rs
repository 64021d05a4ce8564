//! Stage 9, integrate and guard: the members move, the virtual leader and the subswarm leaders
//! take their steps, and a member whose state went non-finite or absurd is quarantined (taken
//! out as if crashed: the survivors detect the silence and re-form as after any crash). No NaN
//! reaches the record.

use glam::DVec3;

use super::log::Log;
use super::state::SwarmState;
use crate::faults::FaultKind;
use crate::params::Params;
use crate::record::EventKind;
use crate::vehicle::fleet::Broken;
use crate::world::Status;

/// The most a member moves in one step before the guard takes it out (and the record relies
/// on it): the leader's step fed forward plus a clamped formation step, with the collision
/// guard's correction on top, twice over. Anything past it is a broken model or a broken
/// sensor, not a manoeuvre. Under a physical model the vehicle's envelope decides what is
/// broken, and a falling or gust-blown vehicle goes further than any command: 30 m/s then, at
/// least.
pub(crate) fn step_limit(params: &Params, physical: bool) -> f64 {
    let commanded = 2.0 * (params.max_step + params.lambda);
    if physical {
        commanded.max(30.0 * params.dt)
    } else {
        commanded
    }
}

/// What the control and the vehicles did this step.
pub(crate) struct Moved<'a> {
    /// Every member's next position.
    pub next: &'a [DVec3],
    /// Terms of the paper potential that fell back to the Newton reading.
    pub singular: u32,
    /// Members whose vehicle left its envelope, and how.
    pub broken: &'a [(usize, Broken)],
    /// [`step_limit`].
    pub limit: f64,
}

/// Member i is taken out as if crashed, for `why`.
fn quarantine(t: u64, i: usize, why: String, swarm: &mut SwarmState, log: &mut Log) {
    swarm.status[i] = Status::Crashed;
    swarm.lost_since[i] = t;
    let detail = format!("{why}: member taken out of the swarm");
    log.event(t, EventKind::Quarantine, Some(i), detail);
    // A motor loss's report stays the one open for this member: physics decided its crash.
    if !swarm.motor_lost[i] {
        log.report(t, i, FaultKind::Quarantine);
    }
}

/// Moves the members to `next`, each unless the guard stops it.
pub(crate) fn guard(t: u64, moved: Moved, swarm: &mut SwarmState, log: &mut Log) {
    let Moved {
        next,
        singular,
        broken,
        limit: absurd,
    } = moved;
    for (i, p) in next.iter().enumerate() {
        let moved = (*p - swarm.position[i]).length();
        if p.is_finite() && moved <= absurd {
            swarm.position[i] = *p;
            continue;
        }
        if swarm.status[i] == Status::Crashed {
            continue;
        }
        let why = if p.is_finite() {
            format!("step of {moved:.3} units, over the limit {absurd:.3}")
        } else {
            "non-finite state".to_string()
        };
        quarantine(t, i, why, swarm, log);
    }
    // Vehicles that left their envelope: where they are (their last finite state), taken out.
    for &(i, b) in broken {
        if swarm.status[i] != Status::Crashed {
            quarantine(t, i, b.to_string(), swarm, log);
        }
    }
    if singular > 0 {
        log.singular += u64::from(singular);
        let detail =
            format!("{singular} pull/push terms at x2 = T2 - 1 fell back to the Newton reading");
        log.event(t, EventKind::Singularity, None, detail);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_absurd_or_non_finite_step_quarantines_the_member() {
        let mut swarm = SwarmState::new(vec![DVec3::ZERO; 3]);
        let mut log = Log::default();
        let next = [
            DVec3::X * 0.1,
            DVec3::X * 10.0,
            DVec3::new(f64::NAN, 0.0, 0.0),
        ];
        let moved = |singular| Moved {
            next: &next,
            singular,
            broken: &[],
            limit: step_limit(&Params::default(), false),
        };
        guard(4, moved(0), &mut swarm, &mut log);
        assert_eq!(swarm.position[0], DVec3::X * 0.1, "a sound step is taken");
        assert_eq!(
            swarm.position[1..],
            [DVec3::ZERO; 2],
            "the others keep their state"
        );
        assert_eq!(
            swarm.status,
            [Status::Active, Status::Crashed, Status::Crashed]
        );
        assert_eq!(log.reports.len(), 2);
        assert!(log.events.iter().all(|e| e.kind == EventKind::Quarantine));
        guard(5, moved(2), &mut swarm, &mut log);
        assert_eq!(
            log.reports.len(),
            2,
            "a crashed member is not taken out twice"
        );
        assert_eq!(log.singular, 2);
    }
}
