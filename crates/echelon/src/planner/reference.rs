//! The planner as it was before the speed work, kept verbatim as the reference the identity
//! tests hold the fast grid, segment test and search to: every cell tested against every
//! obstacle, every sample against every obstacle, and the `pathfinding` crate's A*.

use glam::{DVec2, DVec3};
use pathfinding::prelude::astar;

use super::{Path, PlanError};
use crate::tracking::clearance;
use crate::world::Obstacle;

/// An occupancy grid at one altitude: a cell is blocked when its centre is inside an obstacle
/// grown by `radius` horizontally and ε_r all round.
#[derive(Clone, Debug)]
pub struct Grid {
    pub origin: DVec2,
    pub cell: f64,
    pub width: i32,
    pub height: i32,
    pub z: f64,
    pub blocked: Vec<bool>,
}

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
        let cell = finest.max((span.x * span.y / super::MAX_CELLS as f64).sqrt());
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

    pub fn centre(&self, (x, y): (i32, i32)) -> DVec3 {
        (self.origin + DVec2::new(x as f64, y as f64) * self.cell).extend(self.z)
    }

    pub fn cell_of(&self, p: DVec3) -> (i32, i32) {
        let c = ((p.truncate() - self.origin) / self.cell).round();
        (c.x as i32, c.y as i32)
    }

    pub fn free(&self, (x, y): (i32, i32)) -> bool {
        x >= 0
            && y >= 0
            && x < self.width
            && y < self.height
            && !self.blocked[(y * self.width + x) as usize]
    }

    /// The free cell nearest to `c` (itself when free), searching rings outward.
    pub fn nearest_free(&self, c: (i32, i32)) -> Option<(i32, i32)> {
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
    let cells = cell_path(&grid, from, to).ok_or(PlanError::NoPath(radius + epsilon_r))?;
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

/// The A* cell path of `plan_astar` on `grid`.
pub(super) fn cell_path(grid: &Grid, from: (i32, i32), to: (i32, i32)) -> Option<Vec<(i32, i32)>> {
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
    astar(&from, successors, heuristic, |c| *c == to).map(|(cells, _)| cells)
}
