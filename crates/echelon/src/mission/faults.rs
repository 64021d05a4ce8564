//! Stage 1, faults (SPEC 4.6): the faults due now strike. Nobody is told: the survivors find out
//! from the silence (the membership stage).

use super::log::Log;
use super::state::SwarmState;
use crate::faults::{Fault, FaultKind};
use crate::record::EventKind;
use crate::world::Status;

/// The fault schedule and how far into it the mission is.
#[derive(Clone, Debug)]
pub(crate) struct Schedule {
    pub faults: Vec<Fault>,
    next: usize,
}

impl Schedule {
    /// The schedule, sorted by iteration (as `faults::schedule` gives it).
    pub fn new(faults: Vec<Fault>) -> Schedule {
        Schedule { faults, next: 0 }
    }
}

/// Faults due at step t: the UAV is down from this step on (a Byzantine one starts lying).
pub(crate) fn apply(t: u64, schedule: &mut Schedule, swarm: &mut SwarmState, log: &mut Log) {
    while let Some(f) = schedule
        .faults
        .get(schedule.next)
        .copied()
        .filter(|f| f.at <= t)
    {
        schedule.next += 1;
        if swarm.status[f.uav] != Status::Active {
            continue;
        }
        swarm.status[f.uav] = match f.kind {
            FaultKind::Crash | FaultKind::Quarantine => Status::Crashed,
            FaultKind::CommLoss => Status::CommLost,
            FaultKind::MotorLoss => {
                swarm.motor_lost[f.uav] = true;
                Status::Active
            }
            FaultKind::Byzantine(lie) => {
                swarm.lies[f.uav] = Some(lie);
                Status::Active
            }
        };
        swarm.lost_since[f.uav] = t;
        swarm.touched = true;
        log.event(t, EventKind::Fault, Some(f.uav), f.kind.as_str());
        log.report(t, f.uav, f.kind);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::faults::Lie;
    use glam::DVec3;

    #[test]
    fn faults_strike_when_due_and_only_active_members() {
        let fault = |at, uav, kind| Fault { at, uav, kind };
        let mut schedule = Schedule::new(vec![
            fault(2, 0, FaultKind::Crash),
            fault(2, 1, FaultKind::CommLoss),
            fault(3, 0, FaultKind::CommLoss),
            fault(5, 2, FaultKind::Byzantine(Lie::Pull)),
        ]);
        let mut swarm = SwarmState::new(vec![DVec3::ZERO; 3]);
        let mut log = Log::default();
        apply(1, &mut schedule, &mut swarm, &mut log);
        assert!(log.events.is_empty(), "nothing due yet");
        apply(3, &mut schedule, &mut swarm, &mut log);
        assert_eq!(swarm.status[..2], [Status::Crashed, Status::CommLost]);
        assert_eq!(swarm.lost_since[..2], [3, 3]);
        assert_eq!(
            log.reports.len(),
            2,
            "a crashed member does not lose its link too"
        );
        apply(5, &mut schedule, &mut swarm, &mut log);
        assert_eq!(swarm.status[2], Status::Active, "a liar flies on");
        assert_eq!(swarm.lies[2], Some(Lie::Pull));
        assert_eq!(log.events.len(), 3);
    }
}
