//! The mission's log: its events, each fault's report, the recovery windows and how it ended.
//!
//! A recovery window (a fault's, or a re-formation's that no fault explains) closes at the
//! first row, from the re-formation on, from which E holds under the threshold for
//! `params.recovery_hold` rows (or until the mission ends): a dip under it that E climbs out
//! of again, as when a hovering comm-lost member pushes the re-formed swarm, does not end the
//! recovery. So a row under the threshold may be *pending* for up to that many rows: outside
//! every window if E holds, inside if it does not.

use std::collections::VecDeque;

use crate::faults::{FaultKind, FaultReport};
use crate::record::{Detail, Event, EventKind};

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
    /// effect at this iteration and E has not held under the threshold since: a recovery
    /// window like a fault's, left out of the flight maximum (see [`Log::reshape`]).
    reshaping: Option<u64>,
    /// The iteration that window opened at, before any later re-formation extended it.
    reshaping_opened: u64,
    /// Of those, one that re-formed the whole swarm (not a repair in a subswarm), in force
    /// until the same row: every subswarm is in a window meanwhile (see `mission::scale`).
    pub whole: Option<u64>,
    /// Pull/push terms that hit the paper potential's singularity.
    pub singular: u64,
    /// Rows E must hold under the threshold for a window to close (0 reads as 1).
    hold: u64,
    /// Per fault report, the first row of its window's current hold: the run of rows, up to
    /// the last one, with E under the threshold and, for a comm loss, its member out of reach.
    holds: Vec<Option<u64>>,
    /// The same for the reshaping window.
    reshape_hold: Option<u64>,
    /// E of the last `hold` rows, the latest last.
    recent: VecDeque<f64>,
}

/// Where a row stands against the recovery windows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Standing {
    Inside,
    Outside,
    /// Under the threshold with every open window able to close at or before it: outside if
    /// their holds last up to row `until`, inside if one does not.
    Pending {
        until: u64,
    },
}

/// Row t against the windows: where it stands, and the earliest start of a window whose hold
/// this row broke (a pending row from there on is inside after all).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Recovery {
    pub standing: Standing,
    pub broken_from: Option<u64>,
}

impl Log {
    /// A log whose windows close once E holds for `hold` rows (see the module's docs).
    pub fn new(hold: u64) -> Log {
        Log {
            hold,
            recent: VecDeque::with_capacity(hold as usize),
            ..Log::default()
        }
    }

    /// Whether the mission goes on.
    pub fn running(&self) -> bool {
        self.outcome.is_none()
    }

    pub fn event(
        &mut self,
        iteration: u64,
        kind: EventKind,
        uav: Option<usize>,
        detail: impl Into<Detail>,
    ) {
        self.events.push(Event {
            iteration,
            kind,
            uav,
            detail: detail.into(),
        });
    }

    /// The swarm re-forms at t for no fault (a squeeze, a restore, a loss to silence, an
    /// order): a recovery window, or the open one extended, which may then close only after t.
    pub fn reshape(&mut self, t: u64) {
        if self.reshaping.is_none() {
            self.reshaping_opened = t;
        }
        self.reshaping = Some(t);
    }

    /// The whole swarm re-forms at t, for no fault: a window for its E and for every subswarm's.
    pub fn reshape_whole(&mut self, t: u64) {
        self.reshape(t);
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
        self.event(iteration, EventKind::Phase, None, "arrived");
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
        self.holds.push(None);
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

    /// Whether `uav` has a fault report not yet detected: its silence is the fault's.
    pub fn awaits_detection(&self, uav: usize) -> bool {
        (self.reports.iter()).any(|r| r.uav == uav && r.detected.is_none())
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

    /// Row t's formation error is `error` (a fraction): the recovery windows whose hold has
    /// lasted `hold` rows close, at the first row of the hold, each fault's with an event at
    /// that row. A row holds for a window when E is under `threshold` and, for a comm loss,
    /// no active member has the lost one within reach (`in_reach`: it is still there to push
    /// them, so its fault is not over).
    pub fn recovery(
        &mut self,
        t: u64,
        error: f64,
        threshold: f64,
        in_reach: impl Fn(usize) -> bool,
    ) -> Recovery {
        let under = error < threshold;
        let hold = self.hold.max(1);
        if self.recent.len() as u64 == hold {
            self.recent.pop_front();
        }
        self.recent.push_back(error);
        let mut broken_from = None::<u64>;
        let mut broke = |at: u64| broken_from = Some(broken_from.map_or(at, |b| b.min(at)));
        for (k, r) in self.reports.iter().enumerate() {
            if r.recovered.is_some() || matches!(r.kind, FaultKind::Byzantine(_)) {
                continue;
            }
            let holds = under && !(r.kind == FaultKind::CommLoss && in_reach(r.uav));
            if holds {
                self.holds[k] = self.holds[k].or(Some(t));
            } else {
                self.holds[k] = None;
                broke(r.iteration);
            }
        }
        if self.reshaping.is_some() {
            if under {
                self.reshape_hold = self.reshape_hold.or(Some(t));
            } else {
                // Rows pending on the window since it opened, extended or not, are inside it.
                self.reshape_hold = None;
                broke(self.reshaping_opened);
            }
        }
        self.close_held(t, |from| t + 1 - from >= hold);
        Recovery {
            standing: self.standing(t, hold),
            broken_from,
        }
    }

    /// Where row t stands once its windows have closed.
    fn standing(&self, t: u64, hold: u64) -> Standing {
        // Every open window's earliest close, if it can close at row t or before.
        let mut until = None::<u64>;
        for (k, r) in self.reports.iter().enumerate() {
            if r.recovered.is_some() || matches!(r.kind, FaultKind::Byzantine(_)) {
                continue;
            }
            match (r.reformed, self.holds[k]) {
                (Some(at), Some(since)) if at <= t => {
                    until = until.max(Some(at.max(since) + hold - 1));
                }
                _ => return Standing::Inside,
            }
        }
        if let Some(from) = self.reshaping {
            match self.reshape_hold {
                Some(since) if from < t => {
                    until = until.max(Some((from + 1).max(since) + hold - 1));
                }
                _ => return Standing::Inside,
            }
        }
        until.map_or(Standing::Outside, |until| Standing::Pending { until })
    }

    /// The mission has ended at row `last`: a window whose hold is under way closes at its
    /// first row.
    pub fn close_at_end(&mut self, last: u64) {
        self.close_held(last, |_| true);
    }

    /// Closes the open windows whose hold, taken from their re-formation on, `held` accepts
    /// (given its first row), as of row t.
    fn close_held(&mut self, t: u64, held: impl Fn(u64) -> bool) {
        let hold = self.hold.max(1);
        for k in 0..self.reports.len() {
            let r = &self.reports[k];
            let (Some(at), Some(since)) = (r.reformed, self.holds[k]) else {
                continue;
            };
            if r.recovered.is_some() || at > t || !held(at.max(since)) {
                continue;
            }
            let from = at.max(since);
            self.reports[k].recovered = Some(from);
            let uav = self.reports[k].uav;
            // E of row `from`, one of the last `hold` rows.
            let back = (t - from) as usize;
            let error = self.recent[self.recent.len() - 1 - back.min(hold as usize - 1)];
            // Its event goes among row `from`'s, after those logged then.
            let at = self.events.partition_point(|e| e.iteration <= from);
            let detail = format!("formation error {:.3} % after the loss", 100.0 * error);
            let event = Event {
                iteration: from,
                kind: EventKind::Recovered,
                uav: Some(uav),
                detail: detail.into(),
            };
            self.events.insert(at, event);
        }
        if let (Some(from), Some(since)) = (self.reshaping, self.reshape_hold)
            && from < t
            && held((from + 1).max(since))
        {
            self.reshaping = None;
            self.reshape_hold = None;
            self.whole = None;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use Standing::{Inside, Outside, Pending};

    /// No comm-lost member near anyone.
    fn far(_: usize) -> bool {
        false
    }

    /// Row t, E `error` (the threshold 2 %, no comm-lost member near anyone): its standing.
    fn row(log: &mut Log, t: u64, error: f64) -> Standing {
        log.recovery(t, error, 0.02, far).standing
    }

    /// Member `uav` fails (`kind`) at `at`; the survivors detect it and re-form at `reformed`.
    fn lost(log: &mut Log, at: u64, uav: usize, kind: FaultKind, reformed: u64) {
        log.report(at, uav, kind);
        log.detected(reformed, uav);
        log.reformed(reformed);
    }

    #[test]
    fn a_window_runs_from_the_fault_to_the_first_row_under_the_threshold_after_re_forming() {
        let mut log = Log::new(1);
        log.report(10, 3, FaultKind::Crash);
        assert_eq!(row(&mut log, 10, 0.001), Inside, "open until re-formed");
        log.detected(13, 3);
        log.reformed(13);
        assert_eq!(row(&mut log, 13, 0.05), Inside, "over the threshold");
        assert_eq!(row(&mut log, 14, 0.01), Outside, "recovered at 14");
        let r = &log.reports[0];
        assert_eq!(
            (r.detected, r.reformed, r.recovered),
            (Some(13), Some(13), Some(14))
        );
        let kinds: Vec<EventKind> = log.events.iter().map(|e| e.kind).collect();
        assert_eq!(kinds, [EventKind::Recovered]);
        // A reshaping window closes only after the row it opened in.
        log.reshape(20);
        assert_eq!(row(&mut log, 20, 0.0), Inside);
        assert_eq!(row(&mut log, 21, 0.0), Outside);
    }

    #[test]
    fn a_window_closes_at_the_first_row_of_a_hold_under_the_threshold_not_at_a_dip() {
        let mut log = Log::new(3);
        lost(&mut log, 10, 3, FaultKind::CommLoss, 13);
        assert_eq!(row(&mut log, 13, 0.05), Inside);
        assert_eq!(row(&mut log, 14, 0.01), Pending { until: 16 });
        // E climbs out again: 14 was no recovery.
        assert_eq!(row(&mut log, 15, 0.03), Inside);
        assert_eq!(row(&mut log, 16, 0.012), Pending { until: 18 });
        log.event(17, EventKind::Plan, None, "logged at 17");
        assert_eq!(row(&mut log, 17, 0.01), Pending { until: 18 });
        assert_eq!(log.reports[0].recovered, None, "not yet held");
        assert_eq!(row(&mut log, 18, 0.01), Outside);
        assert_eq!(log.reports[0].recovered, Some(16));
        // Its event is row 16's, before the one logged at 17, with row 16's E.
        let e = &log.events[0];
        assert_eq!((e.iteration, e.kind), (16, EventKind::Recovered));
        assert_eq!(e.detail, "formation error 1.200 % after the loss");
        assert_eq!(log.events[1].iteration, 17);
    }

    #[test]
    fn a_hold_under_way_when_the_mission_ends_closes_the_window() {
        let mut log = Log::new(10);
        lost(&mut log, 5, 1, FaultKind::Crash, 8);
        assert_eq!(row(&mut log, 8, 0.03), Inside);
        assert_eq!(row(&mut log, 9, 0.015), Pending { until: 18 });
        assert_eq!(row(&mut log, 10, 0.01), Pending { until: 18 });
        log.close_at_end(10);
        assert_eq!(log.reports[0].recovered, Some(9));
        // A window whose E is over the threshold at the end stays open.
        let mut log = Log::new(10);
        lost(&mut log, 5, 1, FaultKind::Crash, 8);
        row(&mut log, 8, 0.01);
        row(&mut log, 9, 0.03);
        log.close_at_end(9);
        assert_eq!(log.reports[0].recovered, None);
    }

    #[test]
    fn a_row_under_the_threshold_before_a_new_loss_is_re_formed_around_is_inside() {
        let mut log = Log::new(3);
        lost(&mut log, 10, 3, FaultKind::Crash, 13);
        assert_eq!(row(&mut log, 13, 0.01), Pending { until: 15 });
        log.report(14, 2, FaultKind::Crash);
        assert_eq!(row(&mut log, 14, 0.01), Inside, "2 not re-formed around");
        assert_eq!(row(&mut log, 15, 0.01), Inside, "3's window closed at 13");
        assert_eq!(log.reports[0].recovered, Some(13));
        log.detected(17, 2);
        log.reformed(17);
        assert_eq!(row(&mut log, 17, 0.01), Pending { until: 19 });
    }

    #[test]
    fn a_comm_loss_recovers_only_once_its_member_is_out_of_reach_and_e_holds() {
        let mut log = Log::new(2);
        log.report(10, 3, FaultKind::CommLoss);
        log.report(10, 4, FaultKind::Crash);
        log.detected(13, 3);
        log.detected(13, 4);
        log.reformed(13);
        let near = |j: usize| j == 3;
        // E under the threshold, but member 3 still pushes: only the crash's hold begins.
        let r = log.recovery(13, 0.01, 0.02, near);
        assert_eq!((r.standing, r.broken_from), (Inside, Some(10)));
        assert_eq!(log.recovery(14, 0.01, 0.02, near).standing, Inside);
        assert_eq!(
            log.reports[1].recovered,
            Some(13),
            "the crash's held from 13"
        );
        assert_eq!(log.reports[0].recovered, None);
        assert_eq!(row(&mut log, 15, 0.01), Pending { until: 16 });
        assert_eq!(row(&mut log, 16, 0.01), Outside);
        assert_eq!(log.reports[0].recovered, Some(15));
    }

    #[test]
    fn a_hold_broken_after_a_second_re_formation_puts_the_rows_since_the_first_inside() {
        let mut log = Log::new(3);
        log.reshape(10);
        assert_eq!(row(&mut log, 10, 0.01), Inside);
        assert_eq!(row(&mut log, 11, 0.01), Pending { until: 13 });
        // A squeeze at 12 extends the window; E climbs over at 13.
        log.reshape(12);
        assert_eq!(row(&mut log, 12, 0.01), Inside);
        let r = log.recovery(13, 0.03, 0.02, far);
        assert_eq!(
            (r.standing, r.broken_from),
            (Inside, Some(10)),
            "row 11 too"
        );
        assert_eq!(row(&mut log, 14, 0.01), Pending { until: 16 });
    }
}
