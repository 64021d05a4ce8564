//! The record stage's figures at scale (see [`crate::metrics::scale`]), for swarms of more than
//! [`EXACT_MAX`](crate::formation::EXACT_MAX) members: each row's φ percentiles and fraction in
//! formation, and in subswarms each subswarm's own E, its losses' recovery in it and its
//! largest E outside its own recovery windows.
//!
//! A subswarm s is in a recovery window at row t while a loss of one of its members has not
//! been repaired yet (from the fault on), or from the repair of a loss in s until s's own E is
//! under the threshold; and every subswarm is while the whole swarm re-forms (a loss not
//! repaired in place, a squeeze, a restore, an order of the timed plan).

use glam::DVec3;

use super::log::Log;
use crate::faults::FaultKind;
use crate::formation::Formation;
use crate::metrics::scale::{ScaleRow, SubswarmMetrics, percentile, row_figures};
use crate::params::Params;
use crate::spatial::CellGrid;
use crate::world::{Obstacle, Status};

/// What one row is measured from.
pub(crate) struct ScaleInputs<'a> {
    pub t: u64,
    pub flight: bool,
    /// Every member's φ from true positions (0 for one not an active formation member).
    pub phis: &'a [f64],
    pub formation: &'a Formation,
    pub status: &'a [Status],
    pub positions: &'a [DVec3],
    pub obstacles: &'a [Obstacle],
    /// The physical bodies by cell, where they are at this row.
    pub bodies: &'a CellGrid,
    pub params: &'a Params,
}

/// The figures so far.
#[derive(Clone, Debug, Default)]
pub(crate) struct Scale {
    pub rows: Vec<ScaleRow>,
    /// The row's φ, for its percentiles (as many as the formation has members).
    phis: Vec<f64>,
    /// Each member within ε_r of an obstacle, this row.
    pushed: Vec<bool>,
    /// Each subswarm's E_s this row (its worst φ, map units), and whether it is in a window.
    own: Vec<f64>,
    window: Vec<bool>,
    /// Each subswarm's largest E_s over flight rows outside its windows (NaN: none yet).
    worst: Vec<f64>,
    /// Per fault report, the subswarm its member was in when it struck.
    struck_in: Vec<Option<usize>>,
}

/// Rows reserved at most up front: a longer mission's rows grow as they come.
const RESERVED_ROWS: u64 = 100_000;

impl Scale {
    /// For a mission of at most `max_iterations` steps. Its rows are reserved now (address
    /// space, not memory, until they are written), so that a steady step allocates nothing.
    pub fn new(max_iterations: u64) -> Scale {
        let rows = max_iterations.saturating_add(1).min(RESERVED_ROWS) as usize;
        Scale {
            rows: Vec::with_capacity(rows),
            ..Scale::default()
        }
    }

    /// Row `r.t`; the fault reports in `log` learn their subswarm recoveries.
    pub fn observe(&mut self, r: &ScaleInputs, log: &mut Log) {
        let (f, eps) = (r.formation, r.params.epsilon_r);
        // Who is within ε_r of an obstacle, found from the obstacles: the bodies within its
        // footprint's reach, each tested (a member is near one far more rarely than not).
        self.pushed.clear();
        self.pushed.resize(r.positions.len(), false);
        for o in r.obstacles {
            let (lo, hi) = o.bounds_xy();
            let reach = 0.5 * (hi - lo).length() + eps;
            let centre = (0.5 * (lo + hi)).extend(0.0);
            r.bodies.near(centre, reach, |j| {
                self.pushed[j] |= o.signed_distance(r.positions[j]) < eps;
            });
        }
        // The active members' φ, those clear of the obstacles from the front, the others from
        // the back, then brought up behind them.
        let members = f.members();
        self.phis.resize(members.len(), 0.0);
        let (mut front, mut back) = (0, members.len());
        for &m in members {
            if r.status[m] != Status::Active {
                continue;
            }
            if self.pushed[m] {
                back -= 1;
                self.phis[back] = r.phis[m];
            } else {
                self.phis[front] = r.phis[m];
                front += 1;
            }
        }
        self.phis.copy_within(back.., front);
        let values = &mut self.phis[..front + members.len() - back];
        let threshold = r.params.error_threshold;
        let row = row_figures(r.t, r.flight, values, front, threshold, eps);
        self.rows.push(row);
        if let Some(sub) = f.subswarms() {
            self.subswarms(r, sub, log);
        }
    }

    fn subswarms(&mut self, r: &ScaleInputs, sub: &crate::formation::Subswarms, log: &mut Log) {
        let (eps, threshold, t) = (r.params.epsilon_r, r.params.error_threshold, r.t);
        let count = sub.count();
        self.own.clear();
        self.own.resize(count, 0.0);
        if self.worst.len() < count {
            self.worst.resize(count, f64::NAN);
        }
        for &m in r.formation.members() {
            if let Some(s) = sub.of(m).filter(|_| r.status[m] == Status::Active) {
                self.own[s] = self.own[s].max(r.phis[m]);
            }
        }
        // A new fault's member is still in the formation: its subswarm now.
        while self.struck_in.len() < log.reports.len() {
            let uav = log.reports[self.struck_in.len()].uav;
            self.struck_in.push(sub.of(uav));
        }
        self.window.clear();
        self.window.resize(count, log.whole.is_some());
        // A subswarm number from a layout since replaced by one with fewer subswarms (a timed
        // plan re-forms the whole swarm) names none of the subswarms now.
        let gone = |s: Option<usize>| s.is_some_and(|s| s >= count);
        for (k, report) in log.reports.iter_mut().enumerate() {
            let stale = gone(report.subswarm) || gone(self.struck_in[k]);
            if matches!(report.kind, FaultKind::Byzantine(_)) || stale {
                continue;
            }
            match (report.reformed, report.subswarm) {
                (None, _) => {
                    if let Some(s) = self.struck_in[k] {
                        self.window[s] = true;
                    }
                }
                (Some(at), Some(s)) if at <= t => {
                    if report.subswarm_recovered.is_none() && self.own[s] / eps < threshold {
                        report.subswarm_recovered = Some(t);
                    }
                    self.window[s] |= report.subswarm_recovered.is_none();
                }
                // Re-formed whole: every subswarm until the swarm has recovered.
                (Some(at), None) if at <= t && report.recovered.is_none_or(|rec| t < rec) => {
                    self.window.iter_mut().for_each(|w| *w = true);
                }
                _ => {}
            }
        }
        if r.flight {
            for s in 0..count {
                if !self.window[s] {
                    self.worst[s] = self.worst[s].max(self.own[s]);
                }
            }
        }
    }

    /// The subswarms' block, if the swarm flew in subswarms.
    pub fn subswarm_metrics(&self, log: &Log, epsilon_r: f64) -> Option<SubswarmMetrics> {
        if self.own.is_empty() {
            return None;
        }
        let mut worst: Vec<f64> = (self.worst.iter())
            .filter(|w| !w.is_nan())
            .map(|w| 100.0 * w / epsilon_r)
            .collect();
        let recoveries: Vec<u64> = (log.reports.iter())
            .filter_map(|r| Some(r.subswarm_recovered? - r.reformed?))
            .collect();
        let mut sorted: Vec<f64> = recoveries.iter().map(|&v| v as f64).collect();
        Some(SubswarmMetrics {
            count: self.own.len(),
            error_outside_recovery_worst_pct: worst.iter().copied().fold(f64::NAN, f64::max),
            error_outside_recovery_median_pct: percentile(&mut worst, 0.5),
            repaired_losses: (log.reports.iter())
                .filter(|r| r.subswarm.is_some())
                .count(),
            recovery_median: (!sorted.is_empty()).then(|| percentile(&mut sorted, 0.5)),
            recovery_max: recoveries.iter().copied().max(),
        })
    }
}
