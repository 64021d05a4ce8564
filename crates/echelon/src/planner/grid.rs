//! The occupancy grid the planner searches: the obstacle map cut at the flight altitude.

use std::ops::Range;

use glam::{DVec2, DVec3};

use super::reach::{Reach, modest};
use crate::geofence::Geofence;
use crate::tracking::clearance;
use crate::world::Obstacle;

/// An occupancy grid at one altitude: a cell is blocked when its centre is inside an obstacle
/// grown by `radius` horizontally and ε_r all round.
#[derive(Clone, Debug)]
pub struct Grid {
    origin: DVec2,
    cell: f64,
    width: i32,
    height: i32,
    z: f64,
    /// Row-major, with a ring of blocked cells round the grid (see `index`).
    blocked: Vec<bool>,
}

/// Most cells a grid may have: the resolution is coarsened to stay under it.
pub const MAX_CELLS: usize = 250_000;

impl Grid {
    /// A grid over the box spanned by `corners` (plus a margin of the clearance), at altitude z;
    /// a cell is blocked by the obstacles, and by the geofences as [`Geofence::blocks`] says for
    /// the clearance `radius` + ε_r.
    pub fn new(
        obstacles: &[Obstacle],
        fences: &[Geofence],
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
            blocked: Vec::new(),
        };
        // The ring round the grid is blocked: the search then reads any neighbour unchecked.
        // Laid row by row: short fills are cheaper than clearing the whole array at once.
        let (stride, rows) = (grid.stride(), height.max(0) as usize + 2);
        let mut blocked = Vec::with_capacity(stride * rows);
        blocked.resize(stride, true);
        for _ in 2..rows {
            blocked.push(true);
            blocked.resize(blocked.len() + stride - 2, false);
            blocked.push(true);
        }
        blocked.resize(stride * rows, true);
        grid.blocked = blocked;
        // Only obstacles that reach the flight band at all can block a cell, and only the cells
        // in their reach. Each cell has the exact test's verdict: its own test's, or that of a
        // cell on its row nearer to it than that cell's clearance (less the slack), which the
        // clearance, 1-Lipschitz, cannot change sign within. A cell already blocked needs no
        // other obstacle.
        let (cell, origin, stride) = (grid.cell, grid.origin, grid.stride());
        let grow = radius + epsilon_r;
        // A sum, not a maximum: a NaN anywhere makes it NaN (and every cell tested).
        let scale = origin.abs().element_sum() + f64::from(width.max(height)) * cell;
        let step = cell * (1.0 + 1e-9);
        for o in obstacles.iter().filter(|o| reaches_band(o, z, epsilon_r)) {
            let bound = Reach::new(o, grow).filter(|_| modest(scale)).map(|r| {
                let slack = r.rounding(scale);
                (r.grown(slack), slack)
            });
            let rows = match bound {
                Some((r, _)) => {
                    let (lo, hi) = r.bounds();
                    grid.span(lo.y - origin.y, hi.y - origin.y, height)
                }
                None => 0..height,
            };
            for y in rows {
                let cols = match bound {
                    Some((r, _)) => match r.half_width(origin.y + y as f64 * cell) {
                        Some(w) => {
                            grid.span(r.centre.x - w - origin.x, r.centre.x + w - origin.x, width)
                        }
                        None => 0..0,
                    },
                    None => 0..width,
                };
                let row = (y + 1) as usize * stride + 1;
                let mut x = cols.start;
                while x < cols.end {
                    if grid.blocked[row + x as usize] {
                        x += 1;
                        continue;
                    }
                    let c = clearance(o, grid.centre((x, y)), radius, epsilon_r);
                    let same = match bound {
                        Some((_, slack)) => ((c.abs() - slack) / step).max(0.0) as i32,
                        None => 0,
                    };
                    let last = x.saturating_add(same).min(cols.end - 1);
                    if c < 0.0 {
                        let cells = row + x as usize..=row + last as usize;
                        grid.blocked[cells].fill(true);
                    }
                    x = last + 1;
                }
            }
        }
        for f in fences {
            for y in 0..height {
                let row = (y + 1) as usize * stride + 1;
                for x in 0..width {
                    let k = row + x as usize;
                    grid.blocked[k] = grid.blocked[k] || f.blocks(grid.centre((x, y)), grow);
                }
            }
        }
        grid
    }

    /// The cells of `0..n` whose centres lie in `[a, b]` (offsets from the origin).
    fn span(&self, a: f64, b: f64, n: i32) -> Range<i32> {
        let a = (a / self.cell).ceil().max(0.0);
        let b = (b / self.cell).floor().min(f64::from(n) - 1.0);
        if a > b { 0..0 } else { a as i32..b as i32 + 1 }
    }

    /// The side of a cell, map units.
    pub fn cell_size(&self) -> f64 {
        self.cell
    }

    /// How many cells the grid has.
    pub fn cells(&self) -> usize {
        (self.width * self.height) as usize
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
        fences: &[Geofence],
        radius: f64,
        epsilon_r: f64,
        finest: f64,
    ) -> Grid {
        let mut corners = vec![start.truncate(), goal.truncate()];
        for o in obstacles {
            let (lo, hi) = o.bounds_xy();
            corners.extend([lo, hi]);
        }
        for f in fences {
            let (lo, hi) = f.bounds_xy();
            corners.extend([lo, hi]);
        }
        Grid::new(
            obstacles, fences, radius, epsilon_r, start.z, &corners, finest,
        )
    }

    /// The centre of cell `(x, y)`, at the grid's altitude.
    pub(super) fn centre(&self, (x, y): (i32, i32)) -> DVec3 {
        (self.origin + DVec2::new(x as f64, y as f64) * self.cell).extend(self.z)
    }

    /// The cell whose centre is nearest to `p` (maybe outside the grid).
    pub(super) fn cell_of(&self, p: DVec3) -> (i32, i32) {
        let c = ((p.truncate() - self.origin) / self.cell).round();
        (c.x as i32, c.y as i32)
    }

    /// Whether `(x, y)` is a cell of the grid and not blocked.
    pub(super) fn free(&self, (x, y): (i32, i32)) -> bool {
        x >= 0 && y >= 0 && x < self.width && y < self.height && !self.blocked[self.index((x, y))]
    }

    /// Row length of `blocked`: the grid's width and the blocked ring on either side.
    pub(super) fn stride(&self) -> usize {
        self.width.max(0) as usize + 2
    }

    /// Where cell `c` of the grid (or of the ring round it) is in `blocked`.
    pub(super) fn index(&self, (x, y): (i32, i32)) -> usize {
        (y + 1) as usize * self.stride() + (x + 1) as usize
    }

    /// The cell at `blocked[i]`.
    pub(super) fn coords(&self, i: usize) -> (i32, i32) {
        let s = self.stride();
        ((i % s) as i32 - 1, (i / s) as i32 - 1)
    }

    /// The length of `blocked`, ring included.
    pub(super) fn blocked_len(&self) -> usize {
        self.blocked.len()
    }

    /// `blocked[i - 1..=i + 1]` (`i` must not be at either end).
    pub(super) fn blocked_around(&self, i: usize) -> &[bool] {
        &self.blocked[i - 1..=i + 1]
    }

    /// The free cell nearest to `c` (itself when free), searching rings outward.
    pub(super) fn nearest_free(&self, c: (i32, i32)) -> Option<(i32, i32)> {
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

#[cfg(test)]
impl Grid {
    /// A grid with the given layout and blocked cells (row-major, `width * height` of them).
    pub(super) fn from_cells(
        origin: DVec2,
        cell: f64,
        (width, height): (i32, i32),
        z: f64,
        cells: &[bool],
    ) -> Grid {
        let mut grid = Grid::new(&[], &[], 0.0, 0.0, z, &[origin], cell);
        (grid.origin, grid.cell, grid.width, grid.height) = (origin, cell, width, height);
        grid.blocked = vec![true; grid.stride() * (height as usize + 2)];
        for y in 0..height {
            for x in 0..width {
                let i = grid.index((x, y));
                grid.blocked[i] = cells[(y * width + x) as usize];
            }
        }
        grid
    }

    /// Origin, cell size, width, height and altitude, to compare layouts exactly.
    pub(super) fn layout(&self) -> (DVec2, f64, i32, i32, f64) {
        (self.origin, self.cell, self.width, self.height, self.z)
    }

    /// The blocked flags of the grid's cells, row-major, without the ring.
    pub(super) fn blocked_cells(&self) -> Vec<bool> {
        (0..self.height)
            .flat_map(|y| (0..self.width).map(move |x| (x, y)))
            .map(|c| self.blocked[self.index(c)])
            .collect()
    }
}
