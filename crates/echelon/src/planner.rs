//! A global path for the leader (SPEC 4.5, the paper's "offline path planning" future work):
//! A* on an occupancy grid of the obstacle map at flight altitude, every obstacle grown by the
//! formation radius r_f horizontally plus ε_r (the same clearance the leader's steering keeps),
//! then shortened by line-of-sight pruning.
//!
//! The grid is a cross-section at the leader's altitude: an obstacle that leaves room above or
//! below the formation (a low box, a sphere out of the flight band) does not block it.

use std::time::Instant;

use glam::{DVec2, DVec3};
use pathfinding::prelude::astar;

use crate::tracking::clearance;
use crate::world::Obstacle;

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
    pub waypoints: Vec<DVec3>,
    /// Length from the start through every waypoint, map units.
    pub length: f64,
    /// "straight" or "astar".
    pub planner: &'static str,
}

/// Why no path was found.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PlanError {
    #[error("the target is inside the obstacles grown by the formation's clearance {0:.2}")]
    GoalBlocked(f64),
    #[error("no path to the target keeps the formation's clearance {0:.2} from every obstacle")]
    NoPath(f64),
}

/// An occupancy grid at one altitude: a cell is blocked when its centre is inside an obstacle
/// grown by `radius` horizontally and ε_r all round.
#[derive(Clone, Debug)]
pub struct Grid {
    origin: DVec2,
    cell: f64,
    width: i32,
    height: i32,
    z: f64,
    blocked: Vec<bool>,
}

/// Most cells a grid may have: the resolution is coarsened to stay under it.
pub const MAX_CELLS: usize = 250_000;

impl Grid {
    /// A grid over the box spanned by `corners` (plus a margin of the clearance), at altitude z.
    pub fn new(
        obstacles: &[Obstacle],
        radius: f64,
        epsilon_r: f64,
        z: f64,
        corners: &[DVec2],
        finest: f64,
    ) -> Grid {
        let margin = 2.0 * (radius + epsilon_r) + 2.0;
        let mut lo = corners
            .iter()
            .copied()
            .fold(DVec2::splat(f64::INFINITY), DVec2::min);
        let mut hi = corners
            .iter()
            .copied()
            .fold(DVec2::splat(f64::NEG_INFINITY), DVec2::max);
        lo -= DVec2::splat(margin);
        hi += DVec2::splat(margin);
        let span = hi - lo;
        let cell = finest.max((span.x * span.y / MAX_CELLS as f64).sqrt());
        let (width, height) = (
            (span.x / cell).ceil() as i32 + 1,
            (span.y / cell).ceil() as i32 + 1,
        );
        let mut grid = Grid {
            origin: lo,
            cell,
            width,
            height,
            z,
            blocked: vec![false; (width * height) as usize],
        };
        // Only obstacles that reach the flight band at all can block a cell.
        let near: Vec<&Obstacle> = obstacles
            .iter()
            .filter(|o| reaches_band(o, z, epsilon_r))
            .collect();
        for y in 0..height {
            for x in 0..width {
                let p = grid.centre((x, y));
                if near
                    .iter()
                    .any(|o| clearance(o, p, radius, epsilon_r) < 0.0)
                {
                    grid.blocked[(y * width + x) as usize] = true;
                }
            }
        }
        grid
    }

    pub fn cell_size(&self) -> f64 {
        self.cell
    }

    pub fn cells(&self) -> usize {
        self.blocked.len()
    }

    /// Cells across (x) and along (y).
    pub fn dims(&self) -> (usize, usize) {
        (self.width as usize, self.height as usize)
    }

    /// The grid `plan_astar` builds for this query (for benchmarks and figures).
    pub fn for_query(
        start: DVec3,
        goal: DVec3,
        obstacles: &[Obstacle],
        radius: f64,
        epsilon_r: f64,
        finest: f64,
    ) -> Grid {
        let mut corners = vec![start.truncate(), goal.truncate()];
        for o in obstacles {
            let (lo, hi) = o.bounds_xy();
            corners.extend([lo, hi]);
        }
        Grid::new(obstacles, radius, epsilon_r, start.z, &corners, finest)
    }

    fn centre(&self, (x, y): (i32, i32)) -> DVec3 {
        (self.origin + DVec2::new(x as f64, y as f64) * self.cell).extend(self.z)
    }

    fn cell_of(&self, p: DVec3) -> (i32, i32) {
        let c = ((p.truncate() - self.origin) / self.cell).round();
        (c.x as i32, c.y as i32)
    }

    fn free(&self, (x, y): (i32, i32)) -> bool {
        x >= 0
            && y >= 0
            && x < self.width
            && y < self.height
            && !self.blocked[(y * self.width + x) as usize]
    }

    /// The free cell nearest to `c` (itself when free), searching rings outward.
    fn nearest_free(&self, c: (i32, i32)) -> Option<(i32, i32)> {
        let reach = self.width.max(self.height);
        (0..reach).find_map(|r| {
            let ring = (-r..=r)
                .flat_map(move |dx| (-r..=r).map(move |dy| (dx, dy)))
                .filter(move |(dx, dy)| dx.abs() == r || dy.abs() == r);
            ring.map(|(dx, dy)| (c.0 + dx, c.1 + dy))
                .filter(|&q| self.free(q))
                .min_by_key(|q| (q.0 - c.0).pow(2) + (q.1 - c.1).pow(2))
        })
    }
}

/// Whether an obstacle's body comes within ε_r of altitude z (else it cannot block the band).
fn reaches_band(o: &Obstacle, z: f64, epsilon_r: f64) -> bool {
    let (bottom, top) = match *o {
        Obstacle::Sphere { center, radius } => (center.z - radius, center.z + radius),
        Obstacle::Cylinder { height, .. } => (0.0, height),
        Obstacle::Box { min, max } => (min.z, max.z),
    };
    z > bottom - epsilon_r && z < top + epsilon_r
}

/// Whether the segment a–b keeps the clearance everywhere (sampled every 0.1 units).
pub fn segment_clear(
    a: DVec3,
    b: DVec3,
    obstacles: &[Obstacle],
    radius: f64,
    epsilon_r: f64,
) -> bool {
    let n = ((b - a).length() / 0.1).ceil().max(1.0) as usize;
    (0..=n).all(|k| {
        let p = a.lerp(b, k as f64 / n as f64);
        obstacles
            .iter()
            .all(|o| clearance(o, p, radius, epsilon_r) >= 0.0)
    })
}

/// Plans from `start` to `goal` at the start's altitude with A*, then prunes the cell path by
/// line of sight. `finest` is the smallest cell size to use.
pub fn plan_astar(
    start: DVec3,
    goal: DVec3,
    obstacles: &[Obstacle],
    radius: f64,
    epsilon_r: f64,
    finest: f64,
) -> Result<Path, PlanError> {
    let z = start.z;
    let goal_flat = goal.truncate().extend(z);
    if obstacles
        .iter()
        .any(|o| clearance(o, goal_flat, radius, epsilon_r) < 0.0)
    {
        return Err(PlanError::GoalBlocked(radius + epsilon_r));
    }
    let grid = Grid::for_query(start, goal, obstacles, radius, epsilon_r, finest);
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
    // Costs in thousandths of a cell: 1000 straight, 1414 diagonal; octile heuristic.
    let successors = |&(x, y): &(i32, i32)| {
        let mut out = Vec::with_capacity(8);
        for (dx, dy) in [
            (1, 0),
            (-1, 0),
            (0, 1),
            (0, -1),
            (1, 1),
            (1, -1),
            (-1, 1),
            (-1, -1),
        ] {
            let q = (x + dx, y + dy);
            // No corner cutting: a diagonal needs both sides free.
            if grid.free(q)
                && (dx == 0 || dy == 0 || (grid.free((x + dx, y)) && grid.free((x, y + dy))))
            {
                out.push((q, if dx == 0 || dy == 0 { 1000u64 } else { 1414 }));
            }
        }
        out
    };
    let heuristic = |&(x, y): &(i32, i32)| {
        let (dx, dy) = (
            (x - to.0).unsigned_abs() as u64,
            (y - to.1).unsigned_abs() as u64,
        );
        1000 * dx.max(dy) + 414 * dx.min(dy)
    };
    let (cells, _) = astar(&from, successors, heuristic, |c| *c == to)
        .ok_or(PlanError::NoPath(radius + epsilon_r))?;
    // Line-of-sight pruning: from each kept point, jump to the furthest cell it can see.
    let points: Vec<DVec3> = cells.iter().map(|c| grid.centre(*c)).collect();
    let mut waypoints = Vec::new();
    let mut here = start;
    let mut k = 0;
    while k < points.len() {
        let mut far = k;
        for j in (k..points.len()).rev() {
            if segment_clear(here, points[j], obstacles, radius, epsilon_r) {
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
pub fn plan(
    kind: PlannerKind,
    start: DVec3,
    goal: DVec3,
    obstacles: &[Obstacle],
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
        PlannerKind::Auto if segment_clear(start, goal, obstacles, radius, epsilon_r) => {
            Ok(straight())
        }
        PlannerKind::Auto | PlannerKind::Astar => {
            plan_astar(start, goal, obstacles, radius, epsilon_r, finest)
        }
    };
    (result, started.elapsed().as_secs_f64())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wall() -> Vec<Obstacle> {
        // A wall across x = 10 from y = -20 to 16, with a gap above it up to the second block.
        vec![
            Obstacle::Box {
                min: DVec3::new(9.0, -20.0, 0.0),
                max: DVec3::new(11.0, 16.0, 12.0),
            },
            Obstacle::Box {
                min: DVec3::new(9.0, 26.0, 0.0),
                max: DVec3::new(11.0, 40.0, 12.0),
            },
        ]
    }

    #[test]
    fn astar_goes_through_the_gap_with_the_clearance_kept() {
        let obstacles = wall();
        let (start, goal) = (DVec3::new(0.0, 0.0, 5.0), DVec3::new(20.0, 0.0, 5.0));
        let path = plan_astar(start, goal, &obstacles, 1.5, 1.5, 0.25).unwrap();
        assert_eq!(*path.waypoints.last().unwrap(), goal);
        let mut prev = start;
        for w in &path.waypoints {
            assert!(
                segment_clear(prev, *w, &obstacles, 1.5, 1.5),
                "segment {prev} → {w} cuts a grown obstacle"
            );
            prev = *w;
        }
        // It must go over the wall's end at y = 16 (+3 clearance): at least that detour.
        let detour = 2.0 * ((10.0f64).powi(2) + 19.0f64.powi(2)).sqrt();
        assert!(
            path.length >= detour - 1.0 && path.length < detour * 1.2,
            "{}",
            path.length
        );
        // Round the grown wall end (a quarter circle) and no more.
        assert!(
            path.waypoints.len() <= 6,
            "pruned by line of sight: {:?}",
            path.waypoints
        );
    }

    /// A closed room around `goal` with a door of width `door` in its west wall.
    fn room(goal: DVec3, door: f64) -> Vec<Obstacle> {
        let (c, h, t) = (goal.truncate(), 8.0, 1.0);
        let wall = |min: DVec2, max: DVec2| Obstacle::Box {
            min: min.extend(0.0),
            max: max.extend(12.0),
        };
        vec![
            wall(c + DVec2::new(-h, h), c + DVec2::new(h, h + t)),
            wall(c + DVec2::new(-h, -h - t), c + DVec2::new(h, -h)),
            wall(c + DVec2::new(h, -h - t), c + DVec2::new(h + t, h + t)),
            wall(
                c + DVec2::new(-h - t, -h - t),
                c + DVec2::new(-h, -door / 2.0),
            ),
            wall(
                c + DVec2::new(-h - t, door / 2.0),
                c + DVec2::new(-h, h + t),
            ),
        ]
    }

    #[test]
    fn a_door_too_narrow_for_the_formation_has_no_path() {
        // Door 6 wide: a clearance of 1 + 1.5 on each side leaves 1; of 2 + 1.5, nothing.
        let goal = DVec3::new(30.0, 0.0, 5.0);
        let obstacles = room(goal, 6.0);
        let start = DVec3::new(0.0, 3.0, 5.0);
        assert!(plan_astar(start, goal, &obstacles, 1.0, 1.5, 0.25).is_ok());
        assert_eq!(
            plan_astar(start, goal, &obstacles, 2.0, 1.5, 0.25),
            Err(PlanError::NoPath(3.5))
        );
    }

    #[test]
    fn an_enclosed_target_has_no_path() {
        let goal = DVec3::new(30.0, 0.0, 5.0);
        let closed = room(goal, 0.0);
        let r = plan_astar(DVec3::new(0.0, 0.0, 5.0), goal, &closed, 0.0, 1.5, 0.25);
        assert_eq!(
            r,
            Err(PlanError::NoPath(1.5)),
            "even a single UAV cannot get in"
        );
    }

    #[test]
    fn low_obstacles_leave_room_above() {
        let low = [Obstacle::Box {
            min: DVec3::new(9.0, -30.0, 0.0),
            max: DVec3::new(11.0, 30.0, 2.0),
        }];
        let (start, goal) = (DVec3::new(0.0, 0.0, 5.0), DVec3::new(20.0, 0.0, 5.0));
        let (path, _) = plan(PlannerKind::Auto, start, goal, &low, 1.5, 1.5, 0.25);
        assert_eq!(
            path.unwrap().planner,
            "straight",
            "the wall top is 3 below the flight altitude"
        );
    }
}
