//! Formation error (SPEC 4.4, Eq. 22) and the run metrics of `metrics.json` (SPEC 6).
//!
//! Metrics are accumulated online, one recorded row at a time, with exactly the definitions of
//! SPEC 6, so that they equal what anyone recomputes from `trajectory.csv`.

mod accumulator;
mod clearance;
mod pairs;
pub mod scale;

pub use accumulator::{BodyIndex, MetricsAccumulator};
pub use pairs::{PairScratch, close_pairs, close_pairs_among};

use glam::DVec3;
use serde::Serialize;

use crate::faults::FaultReport;

/// Eq. 22, scalar reading, for one member at `position`: the mean of `|d_ij − ‖x_i − x_j‖|` over
/// its neighbours `(position, d_ij)` and, when there is one, the anchor `(position, d)` (d the
/// length of the member's own slot offset). `None` when there is nothing to measure against
/// (a member that hears no one).
pub fn phi(
    position: DVec3,
    anchor: Option<(DVec3, f64)>,
    neighbours: impl IntoIterator<Item = (DVec3, f64)>,
) -> Option<f64> {
    let mut phi = Phi::new(position, anchor);
    for (p, d) in neighbours {
        phi.add(p, d);
    }
    phi.value()
}

/// [`phi`] summed term by term, in the order the terms come (the anchor's first).
#[derive(Clone, Copy, Debug)]
pub struct Phi {
    position: DVec3,
    sum: f64,
    n: usize,
}

impl Phi {
    /// The sum for a member at `position`, with the anchor's term if there is one.
    #[inline]
    pub fn new(position: DVec3, anchor: Option<(DVec3, f64)>) -> Phi {
        Phi {
            position,
            sum: anchor.map_or(0.0, |(a, d)| (d - (position - a).length()).abs()),
            n: usize::from(anchor.is_some()),
        }
    }

    /// A neighbour at `p` with desired distance `d`.
    #[inline]
    pub fn add(&mut self, p: DVec3, d: f64) {
        self.sum += (d - (self.position - p).length()).abs();
        self.n += 1;
    }

    /// A neighbour at distance `r` (‖x_i − x_j‖, measured already) with desired distance `d`.
    #[inline]
    pub fn add_distance(&mut self, r: f64, d: f64) {
        self.sum += (d - r).abs();
        self.n += 1;
    }

    /// φ, or `None` with no term at all.
    #[inline]
    pub fn value(self) -> Option<f64> {
        (self.n > 0).then(|| self.sum / self.n as f64)
    }
}

/// φ of a member that cannot measure its place in a formation of `members` (it hears no one):
/// a full ε_r, as far from its shape as a member can be said to be; nothing for a lone member.
pub fn isolated_phi(members: usize, epsilon_r: f64) -> f64 {
    if members > 1 { epsilon_r } else { 0.0 }
}

/// One phase's figures.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PhaseMetrics {
    /// Steps run in the phase.
    pub iterations: u64,
    /// `iterations · dt`, seconds.
    pub sim_time_s: f64,
    /// Per member of the scenario, map units.
    pub path_length: Vec<f64>,
}

/// The flight phase's figures.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FlightMetrics {
    /// Steps run in flight.
    pub iterations: u64,
    /// `iterations · dt`, seconds.
    pub sim_time_s: f64,
    /// Per member of the scenario, map units.
    pub path_length: Vec<f64>,
    /// Flight iterations in which the leader held because E ≥ threshold.
    pub hold_iterations: u64,
}

/// Both phases' figures (the paper's Table 2 rows).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Phases {
    /// Altitude consensus and shape.
    pub gathering: PhaseMetrics,
    /// To the target.
    pub flight: FlightMetrics,
}

/// The formation error's statistics, percent of ε_r (SPEC 6).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FormationErrorMetrics {
    /// Over flight rows outside the recovery windows, percent; `None` (null) with no such row
    /// (no flight, or a window that never closed), rather than a 0 that reads as perfect.
    pub max_flight_pct: Option<f64>,
    /// Over all flight rows, percent; `None` (null) with no flight row.
    pub mean_flight_pct: Option<f64>,
    /// At the last row, percent.
    pub final_pct: f64,
}

/// Distributed coordination: how well the members' own estimates agreed over the mission.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Agreement {
    /// The largest distance of a member's virtual-leader estimate from the members' mean, over
    /// every row (0 for LT, which has none).
    pub virtual_leader_spread_max: f64,
    /// The largest difference between two members' estimates of E, over every row.
    pub error_spread_max: f64,
    /// The longest stretch of rows in which the estimates of the virtual leader were more than
    /// 1 % of ε_r apart (from their mean): how long they take to agree again.
    pub virtual_leader_disagree_iterations_max: u64,
    /// The longest stretch of rows in which two members' estimates of E differed by more than
    /// the 2 % rule's threshold.
    pub error_disagree_iterations_max: u64,
    /// The longest a loss's first notice took to reach every member, iterations.
    pub loss_notice_iterations_max: u64,
    /// Re-formations some member had not heard of by the deadline (it would re-form late).
    pub late_members: u64,
}

/// `metrics.json`, key for key as in SPEC 6.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Metrics {
    /// The scenario's name.
    pub scenario: String,
    /// "vlt" or "lt".
    pub algorithm: String,
    /// The seed flown.
    pub seed: u64,
    /// Arrived.
    pub success: bool,
    /// Per phase.
    pub phases: Phases,
    /// E's statistics.
    pub formation_error: FormationErrorMetrics,
    /// `null` with fewer than two members.
    pub min_separation: Option<f64>,
    /// `null` without obstacles.
    pub min_obstacle_clearance: Option<f64>,
    /// (row, pair) closer than two body radii plus (row, member, obstacle) closer than one.
    pub collisions: u64,
    /// What happened to each fault.
    pub faults: Vec<FaultReport>,
    /// "straight" or "astar": what the leader followed (the last plan's).
    pub planner: String,
    /// Length of the first plan from the start of flight, map units; `null` without flight.
    pub planned_path_length: Option<f64>,
    /// Time spent planning, all plans together (not deterministic, like `wall_time_s`).
    pub planning_time_s: f64,
    /// Plans made after the first: after re-formations, when blocked, to squeeze or restore.
    pub replans: u64,
    /// Wall time of the run, seconds.
    pub wall_time_s: f64,
    /// Distributed coordination only (absent in the paper's centralised reading).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub agreement: Option<Agreement>,
    /// (row, active member) pairs inside a keep-out or outside a keep-in geofence (absent
    /// without geofences).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub geofence_breaches: Option<u64>,
    /// The task's waypoints passed and laps (absent for `goto`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub task: Option<crate::task::TaskMetrics>,
    /// Figures at scale, for swarms of more than 64 members (see [`scale`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub scale: Option<scale::ScaleMetrics>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec2;

    #[test]
    fn phi_is_zero_in_shape_and_measures_distance_errors() {
        let a = DVec2::new(1.0, 0.0);
        let b = DVec2::new(-1.0, 0.0);
        let d = (a - b).length();
        let anchor = Some((DVec3::ZERO, a.length()));
        let exact = phi(a.extend(0.0), anchor, [(b.extend(0.0), d)]);
        assert_eq!(exact, Some(0.0));
        assert_eq!(
            phi(a.extend(0.0), None, []),
            None,
            "nothing to measure against"
        );
        // Member at 1.3 from the anchor and 2.3 from b: errors 0.3 and 0.3.
        let off = phi(DVec3::new(1.3, 0.0, 0.0), anchor, [(b.extend(0.0), d)]).unwrap();
        assert!((off - 0.3).abs() < 1e-12);
    }
}
