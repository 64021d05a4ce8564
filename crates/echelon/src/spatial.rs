//! A uniform grid over the x–y plane: points binned into square cells, so that what
//! lies within a distance r of a point is found in the block of cells around it instead of by a
//! scan of every point. This is what keeps a step linear in the swarm size.
//!
//! Built by a counting sort, so within a cell points keep ascending index order; queries hand
//! out candidates (the caller tests the exact distance). Deterministic: no hashing.

use glam::{DVec2, DVec3};
use rayon::prelude::*;

use crate::world::Obstacle;

/// Up to this many members, sensing scans every body (in index order, as the paper's small
/// swarms always did) and the closest pair is found by a sweep; beyond, through a [`CellGrid`].
pub const GRID_FROM: usize = 64;

/// From this many points (bodies) a pass over them runs on rayon, in chunks of
/// [`POINT_CHUNK`]: a grid's rebuild, a row's closest pair and obstacle clearance.
pub(crate) const PARALLEL_POINTS: usize = 4096;
pub(crate) const POINT_CHUNK: usize = 1024;

/// `f` over `items` in chunks, the results merged: on rayon from [`PARALLEL_POINTS`] items, in
/// one go below. `merge` must give the same in any order (a minimum, a count), so that the
/// result is the same on any number of threads.
pub(crate) fn merged<I: Sync, T: Send>(
    items: &[I],
    empty: impl Fn() -> T + Sync + Send,
    f: impl Fn(&[I]) -> T + Sync + Send,
    merge: impl Fn(T, T) -> T + Sync + Send,
) -> T {
    if items.len() >= PARALLEL_POINTS {
        items.par_chunks(POINT_CHUNK).map(f).reduce(empty, merge)
    } else {
        f(items)
    }
}

/// `out` refilled with `f` of each of `0..n`, in order: on rayon from [`PARALLEL_POINTS`].
pub(crate) fn mapped<T: Send>(n: usize, out: &mut Vec<T>, f: impl Fn(usize) -> T + Sync + Send) {
    out.clear();
    if n >= PARALLEL_POINTS {
        out.par_extend((0..n).into_par_iter().map(f));
    } else {
        out.extend((0..n).map(f));
    }
}

/// The key of a point left out of the grid.
const OUT: u32 = u32::MAX;

/// Points binned by x–y cell (row-major cells, ascending point index within a cell).
#[derive(Clone, Debug, Default)]
pub struct CellGrid {
    cell: f64,
    origin: DVec2,
    cols: usize,
    rows: usize,
    /// `start[c]..start[c + 1]` indexes `items` for cell c (row-major).
    start: Vec<u32>,
    items: Vec<u32>,
    /// While rebuilding: each point's cell ([`OUT`] for one left out), in point order.
    keys: Vec<u32>,
}

impl CellGrid {
    /// Bins `points` (index, position) into cells of side `cell` (at least; a very spread set
    /// gets larger cells so that the grid never has more than ~4 cells per point).
    pub fn build(points: impl IntoIterator<Item = (usize, DVec3)>, cell: f64) -> CellGrid {
        let points: Vec<(usize, DVec2)> = points
            .into_iter()
            .map(|(i, p)| (i, p.truncate()))
            .filter(|(_, p)| p.is_finite())
            .collect();
        let (lo, hi) = bounds(points.iter().map(|(_, p)| (*p, *p)));
        let (cell, cols, rows) = layout(lo, hi, cell, 4 * points.len() + 64);
        let mut grid = CellGrid {
            cell,
            origin: lo,
            cols,
            rows,
            start: vec![0; cols * rows + 1],
            items: vec![0; points.len()],
            keys: Vec::new(),
        };
        let cells: Vec<usize> = points.iter().map(|(_, p)| grid.cell_of(*p)).collect();
        for &c in &cells {
            grid.start[c + 1] += 1;
        }
        for c in 0..cols * rows {
            grid.start[c + 1] += grid.start[c];
        }
        let mut fill = grid.start.clone();
        for ((i, _), &c) in points.iter().zip(&cells) {
            grid.items[fill[c] as usize] = *i as u32;
            fill[c] += 1;
        }
        grid
    }

    /// Bins `positions[i]` for every `i` that `include` takes, in place: the same grid as
    /// [`CellGrid::build`] of those points, reusing this one's memory. From 4,096 points the
    /// bounds and the cells are found on rayon (a minimum, a maximum and each point's own cell:
    /// the same in any order); the binning stays in order.
    pub fn rebuild(
        &mut self,
        positions: &[DVec3],
        include: impl Fn(usize) -> bool + Sync,
        cell: f64,
    ) {
        let point = |i: usize| {
            let p = positions[i].truncate();
            (include(i) && p.is_finite()).then_some(p)
        };
        let n = positions.len();
        let parallel = n >= PARALLEL_POINTS;
        // The count and the bounds: the same fold on one thread or on many.
        let none = || (0usize, DVec2::INFINITY, DVec2::NEG_INFINITY);
        let merge = |a: (usize, DVec2, DVec2), b: (usize, DVec2, DVec2)| {
            (a.0 + b.0, a.1.min(b.1), a.2.max(b.2))
        };
        let one = |p: DVec2| (1, p, p);
        let (count, lo, hi) = if parallel {
            let points = (0..n).into_par_iter().with_min_len(POINT_CHUNK);
            points.filter_map(point).map(one).reduce(none, merge)
        } else {
            (0..n).filter_map(point).map(one).fold(none(), merge)
        };
        let (lo, hi) = if count == 0 {
            (DVec2::ZERO, DVec2::ZERO)
        } else {
            (lo, hi)
        };
        let most = 4 * count + 64;
        let (cell, cols, rows) = layout(lo, hi, cell, most);
        self.cell = cell;
        self.origin = lo;
        self.cols = cols;
        self.rows = rows;
        // Room for the most cells the layout can take, and for every point: a grid rebuilt
        // step after step never allocates again.
        self.start
            .reserve((most + 1).saturating_sub(self.start.len()));
        self.items.reserve(n.saturating_sub(self.items.len()));
        self.keys.reserve(n.saturating_sub(self.keys.len()));
        self.start.clear();
        self.start.resize(cols * rows + 1, 0);
        self.items.clear();
        self.items.resize(count, 0);
        // Each point's cell, `OUT` for those left out.
        let mut keys = std::mem::take(&mut self.keys);
        keys.clear();
        keys.resize(n, OUT);
        let grid = &*self;
        let key = |i: usize| point(i).map_or(OUT, |p| grid.cell_of(p) as u32);
        if parallel {
            let chunks = keys.par_chunks_mut(POINT_CHUNK).enumerate();
            chunks.for_each(|(k, chunk)| {
                for (j, c) in chunk.iter_mut().enumerate() {
                    *c = key(k * POINT_CHUNK + j);
                }
            });
        } else {
            for (i, c) in keys.iter_mut().enumerate() {
                *c = key(i);
            }
        }
        for &c in keys.iter().filter(|&&c| c != OUT) {
            self.start[c as usize + 1] += 1;
        }
        for c in 0..cols * rows {
            self.start[c + 1] += self.start[c];
        }
        // Fill each cell from its start, then shift the starts back into place.
        for (i, &c) in keys.iter().enumerate().filter(|(_, c)| **c != OUT) {
            self.items[self.start[c as usize] as usize] = i as u32;
            self.start[c as usize] += 1;
        }
        for c in (1..=cols * rows).rev() {
            self.start[c] = self.start[c - 1];
        }
        self.start[0] = 0;
        self.keys = keys;
    }

    /// The side of a cell (at least the one asked for).
    pub fn cell_size(&self) -> f64 {
        self.cell
    }

    fn coords(&self, p: DVec2) -> (i64, i64) {
        let q = (p - self.origin) / self.cell;
        (floor(q.x), floor(q.y))
    }

    fn cell_of(&self, p: DVec2) -> usize {
        let (x, y) = self.coords(p);
        let x = x.clamp(0, self.cols as i64 - 1) as usize;
        let y = y.clamp(0, self.rows as i64 - 1) as usize;
        y * self.cols + x
    }

    /// Calls `f` with every point whose cell lies within `r` of `p` in x–y: a superset of the
    /// points within distance r, in cell order.
    #[inline]
    pub fn near(&self, p: DVec3, r: f64, mut f: impl FnMut(usize)) {
        let p = p.truncate();
        if !p.is_finite() || !r.is_finite() {
            return;
        }
        let (lo_x, lo_y) = self.coords(p - DVec2::splat(r));
        let (hi_x, hi_y) = self.coords(p + DVec2::splat(r));
        let clamp_x = |v: i64| v.clamp(0, self.cols as i64 - 1) as usize;
        let clamp_y = |v: i64| v.clamp(0, self.rows as i64 - 1) as usize;
        if hi_x < 0 || hi_y < 0 || lo_x >= self.cols as i64 || lo_y >= self.rows as i64 {
            return;
        }
        for y in clamp_y(lo_y)..=clamp_y(hi_y) {
            let row = y * self.cols;
            let (a, b) = (
                self.start[row + clamp_x(lo_x)],
                self.start[row + clamp_x(hi_x) + 1],
            );
            for &i in &self.items[a as usize..b as usize] {
                f(i as usize);
            }
        }
    }

    /// Indices of the points within distance `r` of `p` (3-D distance, `positions` gives each
    /// index's position), ascending.
    pub fn within(&self, positions: &[DVec3], p: DVec3, r: f64) -> Vec<usize> {
        let mut out = Vec::new();
        self.near(p, r, |i| {
            if (positions[i] - p).length() <= r {
                out.push(i);
            }
        });
        out.sort_unstable();
        out
    }

    /// The `k` points nearest `p` other than `skip` (ties by index), nearest first; `skip` is
    /// expected to be in the grid (the query is about one of its own points).
    pub fn nearest(&self, positions: &[DVec3], p: DVec3, k: usize, skip: usize) -> Vec<usize> {
        let k = k.min(self.items.len().saturating_sub(1));
        let mut r = self.cell;
        loop {
            let mut found: Vec<(f64, usize)> = Vec::new();
            self.near(p, r, |i| {
                let d = (positions[i] - p).length();
                if i != skip && d <= r {
                    found.push((d, i));
                }
            });
            // Everything within r is in the block: with k of them, they are the k nearest.
            if found.len() >= k {
                found.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                return found.into_iter().take(k).map(|(_, i)| i).collect();
            }
            r *= 2.0;
        }
    }
}

/// Obstacles by x–y cell: each is listed in every cell its footprint grown by `reach`
/// overlaps, so the obstacles within `reach` of a point are among those of its cell. A member
/// tests the few near it instead of every obstacle of the world.
#[derive(Clone, Debug)]
pub struct ObstacleIndex {
    reach: f64,
    cell: f64,
    origin: DVec2,
    cols: usize,
    rows: usize,
    start: Vec<u32>,
    items: Vec<u32>,
}

impl ObstacleIndex {
    /// The index of `obstacles` for queries out to `reach`.
    pub fn build(obstacles: &[Obstacle], reach: f64) -> ObstacleIndex {
        let mut index = ObstacleIndex {
            reach,
            cell: 1.0,
            origin: DVec2::ZERO,
            cols: 1,
            rows: 1,
            // A grown footprint spans at most 3 × 3 cells of half the largest one's size.
            start: Vec::with_capacity(64 * obstacles.len() + 65),
            items: Vec::with_capacity(9 * obstacles.len() + 16),
        };
        index.rebuild(obstacles, reach);
        index
    }

    /// Builds it again for another reach, in place.
    pub fn rebuild(&mut self, obstacles: &[Obstacle], reach: f64) {
        let grown = |o: &Obstacle| {
            let (lo, hi) = o.bounds_xy();
            (lo - DVec2::splat(reach), hi + DVec2::splat(reach))
        };
        let boxes = || obstacles.iter().map(grown);
        let (lo, hi) = bounds(boxes());
        // Cells about the size of a typical obstacle's grown footprint, at most ~64 per obstacle.
        let typical = boxes()
            .map(|(l, h)| (h - l).max_element())
            .fold(0.0, f64::max)
            .max(reach)
            .max(1e-9);
        let (cell, cols, rows) = layout(lo, hi, typical / 2.0, 64 * obstacles.len() + 64);
        let span = |l: DVec2, h: DVec2| {
            let a = ((l - lo) / cell).floor();
            let b = ((h - lo) / cell).floor();
            (
                (a.x.max(0.0) as usize)..=((b.x as usize).min(cols - 1)),
                (a.y.max(0.0) as usize)..=((b.y as usize).min(rows - 1)),
            )
        };
        let count = &mut self.start;
        count.clear();
        count.resize(cols * rows + 1, 0);
        for (l, h) in boxes() {
            let (xs, ys) = span(l, h);
            for y in ys {
                for x in xs.clone() {
                    count[y * cols + x + 1] += 1;
                }
            }
        }
        for c in 0..cols * rows {
            count[c + 1] += count[c];
        }
        self.items.clear();
        self.items.resize(count[cols * rows] as usize, 0);
        for (k, (l, h)) in boxes().enumerate() {
            let (xs, ys) = span(l, h);
            for y in ys {
                for x in xs.clone() {
                    let c = y * cols + x;
                    self.items[count[c] as usize] = k as u32;
                    count[c] += 1;
                }
            }
        }
        // Each cell's start went to the next one's: shift them back.
        for c in (1..=cols * rows).rev() {
            count[c] = count[c - 1];
        }
        count[0] = 0;
        self.reach = reach;
        self.cell = cell;
        self.origin = lo;
        self.cols = cols;
        self.rows = rows;
    }

    /// The distance this index answers for.
    pub fn reach(&self) -> f64 {
        self.reach
    }

    /// Indices (ascending) of the obstacles that may lie within `reach` of `p`: every one that
    /// does is among them.
    pub fn near(&self, p: DVec3) -> &[u32] {
        let q = (p.truncate() - self.origin) / self.cell;
        if !(q.x >= 0.0 && q.y >= 0.0 && q.x < self.cols as f64 && q.y < self.rows as f64) {
            return &[];
        }
        // Non-negative: truncation is the floor.
        let c = q.y as usize * self.cols + q.x as usize;
        &self.items[self.start[c] as usize..self.start[c + 1] as usize]
    }
}

/// `x.floor()` as an integer, without the library call `f64::floor` is on baseline x86-64
/// (exact for |x| < 2⁶³; saturates beyond, as `as` does).
#[inline]
fn floor(x: f64) -> i64 {
    let t = x as i64;
    if (t as f64) > x {
        t.saturating_sub(1)
    } else {
        t
    }
}

/// The bounding box of boxes (min, max); the zero box when there are none.
fn bounds(boxes: impl Iterator<Item = (DVec2, DVec2)>) -> (DVec2, DVec2) {
    boxes
        .reduce(|(a, b), (l, h)| (a.min(l), b.max(h)))
        .unwrap_or((DVec2::ZERO, DVec2::ZERO))
}

/// Cells of side `cell` or larger (doubled until there are at most `most`) over the box:
/// (side, columns, rows).
fn layout(lo: DVec2, hi: DVec2, cell: f64, most: usize) -> (f64, usize, usize) {
    let dims = |cell: f64| {
        let n = ((hi - lo) / cell).floor();
        (n.x as usize + 1, n.y as usize + 1)
    };
    let mut cell = cell.max(f64::MIN_POSITIVE);
    while {
        let (c, r) = dims(cell);
        c.saturating_mul(r) > most
    } {
        cell *= 2.0;
    }
    let (cols, rows) = dims(cell);
    (cell, cols, rows)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn cloud(n: usize, seed: u64) -> Vec<DVec3> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n)
            .map(|_| {
                DVec3::new(
                    rng.random_range(-20.0..20.0),
                    rng.random_range(-5.0..30.0),
                    rng.random_range(0.0..3.0),
                )
            })
            .collect()
    }

    #[test]
    fn within_matches_brute_force() {
        let points = cloud(500, 1);
        let grid = CellGrid::build(points.iter().copied().enumerate(), 1.5);
        for (q, r) in [(0, 1.5), (17, 0.7), (250, 4.0), (499, 20.0)] {
            let p = points[q];
            let brute: Vec<usize> = (0..points.len())
                .filter(|&i| (points[i] - p).length() <= r)
                .collect();
            assert_eq!(grid.within(&points, p, r), brute, "query {q} r {r}");
        }
        // A query point outside the cloud.
        let far = DVec3::new(100.0, 100.0, 0.0);
        assert!(grid.within(&points, far, 5.0).is_empty());
    }

    #[test]
    fn nearest_matches_brute_force() {
        let points = cloud(300, 2);
        let grid = CellGrid::build(points.iter().copied().enumerate(), 0.5);
        for q in [0, 99, 299] {
            let p = points[q];
            let mut brute: Vec<(f64, usize)> = (0..points.len())
                .filter(|&i| i != q)
                .map(|i| ((points[i] - p).length(), i))
                .collect();
            brute.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            let want: Vec<usize> = brute.iter().take(8).map(|x| x.1).collect();
            assert_eq!(grid.nearest(&points, p, 8, q), want);
        }
        assert_eq!(grid.nearest(&points, points[0], 1000, 0).len(), 299);
    }

    #[test]
    fn the_obstacle_index_finds_every_obstacle_within_reach() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let obstacles: Vec<Obstacle> = (0..60)
            .map(|k| {
                let c = DVec2::new(rng.random_range(-50.0..50.0), rng.random_range(-50.0..50.0));
                let r = rng.random_range(0.2..6.0);
                match k % 3 {
                    0 => Obstacle::Sphere {
                        center: c.extend(rng.random_range(0.0..8.0)),
                        radius: r,
                    },
                    1 => Obstacle::Cylinder {
                        base: c,
                        radius: r,
                        height: 10.0,
                    },
                    _ => Obstacle::Box {
                        min: (c - DVec2::splat(r)).extend(0.0),
                        max: (c + DVec2::new(r, 2.0 * r)).extend(7.0),
                    },
                }
            })
            .collect();
        let index = ObstacleIndex::build(&obstacles, 1.5);
        for _ in 0..20_000 {
            let p = DVec3::new(
                rng.random_range(-60.0..60.0),
                rng.random_range(-60.0..60.0),
                rng.random_range(0.0..9.0),
            );
            let near = index.near(p);
            assert!(near.windows(2).all(|w| w[0] < w[1]), "ascending");
            for (k, o) in obstacles.iter().enumerate() {
                if o.signed_distance(p) <= 1.5 {
                    assert!(near.contains(&(k as u32)), "obstacle {k} at {p}");
                }
            }
        }
        assert!(ObstacleIndex::build(&[], 1.5).near(DVec3::ZERO).is_empty());
    }

    #[test]
    fn a_grid_rebuilt_in_place_is_the_grid_built_afresh() {
        // 6,000 points: rebuilt on rayon; k = 1 leaves every point out.
        for n in [700, 6000] {
            let points = cloud(n, 5);
            rebuilt_as_built(&points);
        }
    }

    fn rebuilt_as_built(points: &[DVec3]) {
        let mut grid = CellGrid::default();
        for (k, cell) in [(2, 1.5), (3, 0.4), (5, 7.0), (1, 1.0)] {
            let keep = |i: usize| !i.is_multiple_of(k);
            grid.rebuild(points, keep, cell);
            let fresh = CellGrid::build(
                points.iter().copied().enumerate().filter(|(i, _)| keep(*i)),
                cell,
            );
            assert_eq!(
                (grid.cell, grid.origin, grid.cols, grid.rows),
                (fresh.cell, fresh.origin, fresh.cols, fresh.rows)
            );
            assert_eq!((&grid.start, &grid.items), (&fresh.start, &fresh.items));
            if k > 1 {
                assert!(grid.within(points, points[1], 2.0).contains(&1));
            }
        }
    }

    #[test]
    fn floor_is_the_floor() {
        for x in [
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.0,
            -1.0,
            2.999,
            -2.999,
            1e15 + 0.5,
            -1e15 - 0.5,
            1e20,
            -1e20,
        ] {
            assert_eq!(floor(x), x.floor() as i64, "{x}");
        }
        assert_eq!(floor(f64::NAN), 0);
    }

    #[test]
    fn a_spread_set_gets_bounded_cells() {
        let points = vec![DVec3::ZERO, DVec3::new(1e9, 1e9, 0.0)];
        let grid = CellGrid::build(points.iter().copied().enumerate(), 1.0);
        assert!(grid.cols * grid.rows <= 4 * 2 + 64);
        assert_eq!(grid.within(&points, DVec3::ZERO, 1.0), vec![0]);
    }
}
