//! The mission's log: its events, each fault's report, the recovery windows and how it ended.

use crate::faults::{FaultKind, FaultReport};
use crate::record::{Event, EventKind};

/// How a mission ended.
#[derive(Clone, Debug, PartialEq)]
pub struct Outcome {
    /// Arrived (or patrolled until its time limit).
    pub success: bool,
    /// "arrived", "patrolled …", or why it failed.
    pub reason: String,
    /// The last recorded iteration.
    pub iteration: u64,
}

/// Events, fault reports and the outcome, in the order they happened.
#[derive(Clone, Debug, Default)]
pub(crate) struct Log {
    pub events: Vec<Event>,
    pub reports: Vec<FaultReport>,
    pub outcome: Option<Outcome>,
    /// A re-formation that no fault explains (a squeeze, a restore, a loss to silence) took
    /// effect at this iteration and E has not come back under the threshold since: a recovery
    /// window like a fault's, left out of the flight maximum.
    pub reshaping: Option<u64>,
    /// Of those, one that re-formed the whole swarm (not a repair in a subswarm), in force
    /// until the same row: every subswarm is in a window meanwhile (see `mission::scale`).
    pub whole: Option<u64>,
    /// Pull/push terms that hit the paper potential's singularity.
    pub singular: u64,
}

impl Log {
    /// Whether the mission goes on.
    pub fn running(&self) -> bool {
        self.outcome.is_none()
    }

    pub fn event(&mut self, iteration: u64, kind: EventKind, uav: Option<usize>, detail: String) {
        self.events.push(Event {
            iteration,
            kind,
            uav,
            detail,
        });
    }

    /// The whole swarm re-forms at t, for no fault: a window for its E and for every subswarm's.
    pub fn reshape_whole(&mut self, t: u64) {
        self.reshaping = Some(t);
        self.whole = Some(t);
    }

    /// The mission ends as failed at `iteration`, for `reason`.
    pub fn fail(&mut self, iteration: u64, reason: String) {
        self.event(iteration, EventKind::MissionFailed, None, reason.clone());
        self.outcome = Some(Outcome {
            success: false,
            reason,
            iteration,
        });
    }

    /// The mission arrived: the last row is `iteration`.
    pub fn arrive(&mut self, iteration: u64) {
        self.event(iteration, EventKind::Phase, None, "arrived".into());
        self.outcome = Some(Outcome {
            success: true,
            reason: "arrived".into(),
            iteration,
        });
    }

    /// A patrol's time limit: the mission ends, successfully, at `iteration` with `reason`.
    pub fn complete(&mut self, iteration: u64, reason: String) {
        self.event(iteration, EventKind::Phase, None, reason.clone());
        self.outcome = Some(Outcome {
            success: true,
            reason,
            iteration,
        });
    }

    /// A fault (or a quarantine) of member `uav` at iteration t: its report opens.
    pub fn report(&mut self, t: u64, uav: usize, kind: FaultKind) {
        self.reports.push(FaultReport {
            iteration: t,
            uav,
            kind,
            detected: None,
            reformed: None,
            recovered: None,
            subswarm: None,
            subswarm_recovered: None,
        });
    }

    /// The survivors declared `uav` lost at t: its open report, if any, says so.
    pub fn detected(&mut self, t: u64, uav: usize) {
        if let Some(r) = self
            .reports
            .iter_mut()
            .find(|r| r.uav == uav && r.detected.is_none())
        {
            r.detected = Some(t);
        }
    }

    /// The loss of `uav`, just detected, is repaired in subswarm `s`.
    pub fn repaired_in(&mut self, uav: usize, s: usize) {
        if let Some(r) = (self.reports.iter_mut().rev())
            .find(|r| r.uav == uav && r.detected.is_some() && r.reformed.is_none())
        {
            r.subswarm = Some(s);
        }
    }

    /// Every detected loss not yet re-formed around is, as of t.
    pub fn reformed(&mut self, t: u64) {
        for r in self
            .reports
            .iter_mut()
            .filter(|r| r.detected.is_some() && r.reformed.is_none())
        {
            r.reformed = Some(t);
        }
    }

    /// Row t's formation error is `error` (a fraction): the recovery windows it closes close,
    /// with an event for each fault. Returns whether row t is still inside a window.
    pub fn recovery(&mut self, t: u64, error: f64, threshold: f64) -> bool {
        for k in 0..self.reports.len() {
            let r = &mut self.reports[k];
            if r.recovered.is_none() && r.reformed.is_some_and(|at| t >= at) && error < threshold {
                r.recovered = Some(t);
                let uav = r.uav;
                self.event(
                    t,
                    EventKind::Recovered,
                    Some(uav),
                    format!("formation error {:.3} % after the loss", 100.0 * error),
                );
            }
        }
        if self.reshaping.is_some_and(|from| t > from) && error < threshold {
            self.reshaping = None;
            self.whole = None;
        }
        // A Byzantine member is never detected nor re-formed around: no window of its own.
        self.reports
            .iter()
            .any(|r| r.recovered.is_none() && !matches!(r.kind, FaultKind::Byzantine(_)))
            || self.reshaping.is_some()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_window_runs_from_the_fault_to_the_first_row_under_the_threshold_after_re_forming() {
        let mut log = Log::default();
        log.report(10, 3, FaultKind::Crash);
        assert!(log.recovery(10, 0.001, 0.02), "open until re-formed");
        log.detected(13, 3);
        log.reformed(13);
        assert!(log.recovery(13, 0.05, 0.02), "over the threshold");
        assert!(!log.recovery(14, 0.01, 0.02), "recovered at 14");
        let r = &log.reports[0];
        assert_eq!(
            (r.detected, r.reformed, r.recovered),
            (Some(13), Some(13), Some(14))
        );
        let kinds: Vec<EventKind> = log.events.iter().map(|e| e.kind).collect();
        assert_eq!(kinds, [EventKind::Recovered]);
        // A reshaping window closes only after the row it opened in.
        log.reshaping = Some(20);
        assert!(log.recovery(20, 0.0, 0.02));
        assert!(!log.recovery(21, 0.0, 0.02));
    }
}
