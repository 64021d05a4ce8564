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
use crate::world::Status;

/// Moves the members to `next`, each unless the guard stops it. `singular` terms of the paper
/// potential fell back to the Newton reading this step.
pub(crate) fn guard(
    t: u64,
    next: &[DVec3],
    singular: u32,
    swarm: &mut SwarmState,
    params: &Params,
    log: &mut Log,
) {
    // The largest step the controller can command: the leader's step fed forward plus a
    // clamped formation step, with the collision guard's correction on top. Anything far past
    // it is a broken model or a broken sensor, not a manoeuvre (the record relies on it too).
    let absurd = 2.0 * (params.max_step + params.lambda);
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
        swarm.status[i] = Status::Crashed;
        swarm.lost_since[i] = t;
        let detail = format!("{why}: member taken out of the swarm");
        log.event(t, EventKind::Quarantine, Some(i), detail);
        log.report(t, i, FaultKind::Quarantine);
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
        guard(4, &next, 0, &mut swarm, &Params::default(), &mut log);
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
        guard(5, &next, 2, &mut swarm, &Params::default(), &mut log);
        assert_eq!(
            log.reports.len(),
            2,
            "a crashed member is not taken out twice"
        );
        assert_eq!(log.singular, 2);
    }
}
