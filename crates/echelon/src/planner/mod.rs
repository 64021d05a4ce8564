//! A global path for the leader (SPEC 4.5, the paper's "offline path planning" future work):
//! A* on an occupancy grid of the obstacle map at flight altitude, every obstacle grown by the
//! formation radius r_f horizontally plus ε_r (the same clearance the leader's steering keeps),
//! then shortened by line-of-sight pruning.
//!
//! The grid is a cross-section at the leader's altitude: an obstacle that leaves room above or
//! below the formation (a low box, a sphere out of the flight band) does not block it.

use std::time::Instant;

use glam::DVec3;

use reach::{Reach, modest};

use crate::geofence::Geofence;
use crate::tracking::clearance;
use crate::world::Obstacle;

mod grid;
mod reach;
mod search;

pub use grid::{Grid, MAX_CELLS};

/// Which planner the leader follows (`[tracking] planner`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlannerKind {
    /// Straight at the target (the potential field alone).
    Straight,
    /// A* on the occupancy grid.
    Astar,
    /// A* when the straight segment is blocked for the formation, else straight (the default).
    Auto,
}

impl PlannerKind {
    /// The name used in scenarios and in the output files.
    pub fn as_str(self) -> &'static str {
        match self {
            PlannerKind::Straight => "straight",
            PlannerKind::Astar => "astar",
            PlannerKind::Auto => "auto",
        }
    }
}

impl std::str::FromStr for PlannerKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "straight" => Ok(PlannerKind::Straight),
            "astar" => Ok(PlannerKind::Astar),
            "auto" => Ok(PlannerKind::Auto),
            other => Err(format!(
                "unknown planner {other:?}, expected straight, astar or auto"
            )),
        }
    }
}

/// A planned path: waypoints from the start (excluded) to the goal (last).
#[derive(Clone, Debug, PartialEq)]
pub struct Path {
    /// Where the leader goes, in order; the last one is the goal.
    pub waypoints: Vec<DVec3>,
    /// Length from the start through every waypoint, map units.
    pub length: f64,
    /// "straight" or "astar".
    pub planner: &'static str,
}

/// Why no path was found.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// The goal itself is inside a grown obstacle (the clearance r_f + ε_r it was grown by).
    #[error("the target is inside the obstacles grown by the formation's clearance {0:.2}")]
    GoalBlocked(f64),
    /// No free cell path joins the start and the goal (the clearance r_f + ε_r).
    #[error("no path to the target keeps the formation's clearance {0:.2} from every obstacle")]
    NoPath(f64),
}

/// Whether the segment a–b keeps the clearance everywhere (sampled every 0.1 units), from the
/// obstacles and the geofences.
pub fn segment_clear(
    a: DVec3,
    b: DVec3,
    obstacles: &[Obstacle],
    fences: &[Geofence],
    radius: f64,
    epsilon_r: f64,
) -> bool {
    let n = ((b - a).length() / 0.1).ceil().max(1.0) as usize;
    let sample = |k: usize| a.lerp(b, k as f64 / n as f64);
    let fenced = |k: usize| {
        fences
            .iter()
            .any(|f| f.blocks(sample(k), radius + epsilon_r))
    };
    if !fences.is_empty() && (0..=n).any(fenced) {
        return false;
    }
    let keeps = |o: &Obstacle, k: usize| clearance(o, sample(k), radius, epsilon_r) >= 0.0;
    // A sum, not a maximum: a NaN anywhere makes it NaN (and every sample tested).
    let scale = a.abs().element_sum() + b.abs().element_sum();
    // No two successive samples are further apart (a hair over the spacing, for rounding).
    let gap = (b - a).length() / n as f64 * (1.0 + 1e-9);
    // Every (sample, obstacle) pair must keep the clearance: obstacle by obstacle will do.
    obstacles.iter().all(|o| {
        let Some(reach) = Reach::new(o, radius + epsilon_r).filter(|_| modest(scale)) else {
            return (0..=n).all(|k| keeps(o, k));
        };
        let slack = reach.rounding(scale);
        let reach = reach.grown(slack);
        // From each sample measured, skip those nearer to it than it is to the obstacle's
        // reach, or than its clearance less the slack: they keep the clearance too.
        let mut k = 0;
        while k <= n {
            let p = sample(k);
            let mut free = reach.distance(p.truncate());
            if free <= 0.0 {
                let c = clearance(o, p, radius, epsilon_r);
                if c.is_nan() || c < 0.0 {
                    return false;
                }
                free = c - slack;
            }
            k = k.saturating_add(((free / gap).max(0.0) + 1.0) as usize);
        }
        true
    })
}

/// Plans from `start` to `goal` at the start's altitude with A*, then prunes the cell path by
/// line of sight. `finest` is the smallest cell size to use.
pub fn plan_astar(
    start: DVec3,
    goal: DVec3,
    obstacles: &[Obstacle],
    fences: &[Geofence],
    radius: f64,
    epsilon_r: f64,
    finest: f64,
) -> Result<Path, PlanError> {
    let z = start.z;
    let goal_flat = goal.truncate().extend(z);
    if obstacles
        .iter()
        .any(|o| clearance(o, goal_flat, radius, epsilon_r) < 0.0)
        || fences
            .iter()
            .any(|f| f.blocks(goal_flat, radius + epsilon_r))
    {
        return Err(PlanError::GoalBlocked(radius + epsilon_r));
    }
    let grid = Grid::for_query(start, goal, obstacles, fences, radius, epsilon_r, finest);
    let from = grid
        .nearest_free(grid.cell_of(start))
        .ok_or(PlanError::NoPath(radius + epsilon_r))?;
    let to = grid.cell_of(goal_flat);
    let to = if grid.free(to) {
        to
    } else {
        grid.nearest_free(to)
            .ok_or(PlanError::NoPath(radius + epsilon_r))?
    };
    let cells = grid
        .search(from, to)
        .ok_or(PlanError::NoPath(radius + epsilon_r))?;
    // Line-of-sight pruning: from each kept point, jump to the furthest cell it can see.
    let points: Vec<DVec3> = cells.iter().map(|c| grid.centre(*c)).collect();
    let mut waypoints = Vec::new();
    let mut here = start;
    let mut k = 0;
    while k < points.len() {
        let mut far = k;
        for j in (k..points.len()).rev() {
            if segment_clear(here, points[j], obstacles, fences, radius, epsilon_r) {
                far = j;
                break;
            }
        }
        here = points[far];
        waypoints.push(here);
        k = far + 1;
    }
    if (here - goal_flat).length() > 1e-9 {
        waypoints.push(goal_flat);
    }
    // The final waypoint is the goal itself (its altitude included).
    *waypoints.last_mut().expect("at least the goal") = goal;
    let length = path_length(start, &waypoints);
    Ok(Path {
        waypoints,
        length,
        planner: "astar",
    })
}

/// Length of the polyline start → waypoints.
pub fn path_length(start: DVec3, waypoints: &[DVec3]) -> f64 {
    let mut prev = start;
    waypoints
        .iter()
        .map(|p| {
            let d = (*p - prev).length();
            prev = *p;
            d
        })
        .sum()
}

/// The leader's path for this planner kind, and how long planning took (seconds).
#[allow(clippy::too_many_arguments)]
pub fn plan(
    kind: PlannerKind,
    start: DVec3,
    goal: DVec3,
    obstacles: &[Obstacle],
    fences: &[Geofence],
    radius: f64,
    epsilon_r: f64,
    finest: f64,
) -> (Result<Path, PlanError>, f64) {
    let started = Instant::now();
    let straight = || Path {
        waypoints: vec![goal],
        length: (goal - start).length(),
        planner: "straight",
    };
    let result = match kind {
        PlannerKind::Straight => Ok(straight()),
        PlannerKind::Auto if segment_clear(start, goal, obstacles, fences, radius, epsilon_r) => {
            Ok(straight())
        }
        PlannerKind::Auto | PlannerKind::Astar => {
            plan_astar(start, goal, obstacles, fences, radius, epsilon_r, finest)
        }
    };
    (result, started.elapsed().as_secs_f64())
}

#[cfg(test)]
mod identity;
#[cfg(test)]
mod reference;
#[cfg(test)]
mod tests;
