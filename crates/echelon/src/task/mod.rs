//! What the swarm is sent to do in flight (`[mission]`, SPEC 5): fly to one target (`goto`,
//! the paper's mission and the meaning of a lone `[target]`), pass an ordered list of
//! waypoints, patrol them in a loop until a time limit, scan a polygon (see [`scan`]), or
//! intercept and escort a moving target (see [`pursuit`]). A waypoint is passed as the target
//! is reached (SPEC 4): the (virtual) leader within the tolerance of it and the formation in
//! shape (E under the threshold), so a formation broken on the way re-forms before it goes on.

use serde::Serialize;

pub mod plan;
pub mod pursuit;
pub mod scan;

pub use pursuit::{Pursuit, PursuitMetrics};
pub use scan::ScanArea;

/// The kind of task.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TaskKind {
    /// To the target, and arrive there.
    Goto,
    /// Through each waypoint in order; arrive at the last.
    Waypoints,
    /// Round the waypoints, the last back to the first, until the time limit.
    Patrol,
    /// Lanes over a polygon (the waypoints, two a lane), re-planned for a narrower swath
    /// after a loss; arrive at the last lane's end.
    Scan,
    /// Intercept a moving target, then escort it until the time limit.
    Pursue,
}

impl TaskKind {
    /// The word in the scenario and in `metrics.json`.
    pub fn as_str(self) -> &'static str {
        match self {
            TaskKind::Goto => "goto",
            TaskKind::Waypoints => "waypoints",
            TaskKind::Patrol => "patrol",
            TaskKind::Scan => "scan",
            TaskKind::Pursue => "pursue",
        }
    }
}

/// A validated task.
#[derive(Clone, Debug, PartialEq)]
pub struct Task {
    /// What kind.
    pub kind: TaskKind,
    /// The points to pass, in order, clear of every obstacle: the target alone for `goto`.
    pub waypoints: Vec<glam::DVec3>,
    /// Iterations the formation holds at each waypoint passed before it goes on (not at the
    /// last of `waypoints`, where the mission arrives).
    pub hold: u64,
    /// `patrol` and `pursue`: the mission ends after this iteration's row, successfully if in
    /// flight (a pursuit, if it intercepted the target).
    pub until: Option<u64>,
    /// `scan`: the area and the sensor (`waypoints` are then the lanes planned at load for the
    /// scenario's shape, until flight plans them for the formation in force).
    pub scan: Option<ScanArea>,
    /// `pursue`: the target (`waypoints` are then its path).
    pub pursuit: Option<Pursuit>,
}

impl Task {
    /// The paper's mission: to `target`.
    pub fn goto(target: glam::DVec3) -> Task {
        Task {
            kind: TaskKind::Goto,
            waypoints: vec![target],
            hold: 0,
            until: None,
            scan: None,
            pursuit: None,
        }
    }

    /// Length of the task's first pass from `from`: through every waypoint in order (a patrol's
    /// one lap, without the way back to the first), straight lines.
    pub fn straight_length(&self, from: glam::DVec3) -> f64 {
        let mut at = from;
        let mut length = 0.0;
        for &w in &self.waypoints {
            length += (w - at).length();
            at = w;
        }
        length
    }
}

/// A waypoint passed, in `metrics.json`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Pass {
    /// Which waypoint (0-based, as listed).
    pub waypoint: usize,
    /// Which lap of a patrol (0 for the first; always 0 otherwise).
    pub lap: u64,
    /// The row at which it was passed: the first after the previous waypoint's hold with the
    /// leader within the tolerance and E under the threshold.
    pub iteration: u64,
}

/// `metrics.json`'s `task` block (absent for `goto`, which `success` says all of).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TaskMetrics {
    /// "waypoints" or "patrol".
    pub kind: &'static str,
    /// How many waypoints the task lists.
    pub waypoints: usize,
    /// Each waypoint passed, in order.
    pub passes: Vec<Pass>,
    /// Laps of a patrol completed (its last waypoint passed); for `waypoints`, 1 once the last
    /// is passed.
    pub laps: u64,
    /// Flight iterations up to the first pass of the last waypoint, its row included (a
    /// waypoints run's whole flight); `null` before it.
    pub first_lap_iterations: Option<u64>,
    /// `scan` only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub coverage: Option<CoverageMetrics>,
    /// `pursue` only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pursuit: Option<PursuitMetrics>,
    /// A task given by an order of the timed plan (`[[plan]]`): the order's iteration. The
    /// block is the last task's; the passes, laps and coverage count from this iteration on.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub given_at: Option<u64>,
}

/// What a scan covered.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CoverageMetrics {
    /// The grid's cell side, map units.
    pub cell: f64,
    /// Cells inside the area and outside every obstacle at the scan altitude.
    pub free_cells: usize,
    /// Free cells some active member in flight came within its footprint of.
    pub seen_cells: usize,
    /// seen / free.
    pub fraction: f64,
    /// Lanes flown or planned (each re-plan after a loss replaces those left).
    pub lanes: usize,
    /// The width of the swath the first lanes were planned for, map units.
    pub swath: f64,
    /// The virtual leader's (LT: the leader's) flight path, map units.
    pub leader_path_length: f64,
}
