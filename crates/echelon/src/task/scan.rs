//! Field scanning (`task = "scan"`): a polygon to cover at the swarm's altitude, each member
//! seeing the ground within its sensor footprint. The virtual leader flies a boustrophedon:
//! lanes across the area's shorter side, as far apart as the formation's swath (the contiguous
//! band its members' footprints sweep) less the overlap, and the planner routes each leg round
//! what is in the way. Coverage is counted on a grid of cells: a cell is free when its centre at
//! the scan altitude is outside every obstacle and no geofence forbids it (inside a keep-out,
//! outside a keep-in: ground the swarm may not fly over), and seen once an active member in
//! flight has come within the footprint of it (in x–y).

use glam::{DVec2, DVec3};

use crate::geofence::Geofence;
use crate::world::Obstacle;

/// How far a lane's point keeps from every obstacle beyond the formation's radius (and the
/// planner's ε_r band), map units: more than the planner's margin, so that the point is a goal
/// it can reach.
pub const END_MARGIN: f64 = 0.5;

/// Where a formation of `radius` may be taken: clear of every obstacle as the planner judges a
/// goal, with [`END_MARGIN`] to spare.
#[derive(Clone, Copy, Debug)]
pub struct Clear<'a> {
    /// The obstacles.
    pub obstacles: &'a [Obstacle],
    /// The geofences.
    pub fences: &'a [crate::geofence::Geofence],
    /// The formation's clearance radius, map units.
    pub radius: f64,
    /// The planner's band, ε_r.
    pub epsilon_r: f64,
}

impl Clear<'_> {
    /// Whether `p` is such a place.
    pub fn at(&self, p: DVec3) -> bool {
        let r = self.radius + END_MARGIN;
        (self.obstacles.iter()).all(|o| crate::tracking::clearance(o, p, r, self.epsilon_r) > 0.0)
            && !self.fences.iter().any(|f| f.blocks(p, r + self.epsilon_r))
    }
}

/// The swath of `offsets` whichever way the formation turns: the narrowest band over its
/// headings, in whole degrees (before flight, when the formation's heading is not known).
pub fn narrowest_band(area: &ScanArea, offsets: &[DVec2]) -> (f64, f64) {
    (0..360)
        .map(|deg| {
            let turn = DVec2::from_angle((deg as f64).to_radians());
            let turned: Vec<DVec2> = offsets.iter().map(|o| turn.rotate(*o)).collect();
            area.swath(&turned)
        })
        .min_by(|a, b| (a.1 - a.0).total_cmp(&(b.1 - b.0)))
        .expect("360 headings")
}

/// The area and the sensor.
#[derive(Clone, Debug, PartialEq)]
pub struct ScanArea {
    /// The polygon, x–y, in order (either winding), simple.
    pub polygon: Vec<DVec2>,
    /// Each member's sensor footprint radius, map units.
    pub footprint: f64,
    /// The fraction of the swath neighbouring lanes share, in [0, 1).
    pub overlap: f64,
    /// The coverage grid's cell side, map units.
    pub cell: f64,
}

/// The first pair of non-adjacent edges of a closed polygon that touch or cross, by index
/// (edge k runs from vertex k to vertex k + 1).
pub fn crossing_edges(p: &[DVec2]) -> Option<(usize, usize)> {
    let n = p.len();
    let edge = |k: usize| (p[k], p[(k + 1) % n]);
    let cross = |a: DVec2, b: DVec2| a.perp_dot(b);
    for i in 0..n {
        for j in i + 1..n {
            if j == i + 1 || (i == 0 && j == n - 1) {
                continue;
            }
            let ((a, b), (c, d)) = (edge(i), edge(j));
            let (d1, d2) = (cross(b - a, c - a), cross(b - a, d - a));
            let (d3, d4) = (cross(d - c, a - c), cross(d - c, b - c));
            let on = |o: DVec2, e: DVec2, q: DVec2| {
                q.x >= o.x.min(e.x)
                    && q.x <= o.x.max(e.x)
                    && q.y >= o.y.min(e.y)
                    && q.y <= o.y.max(e.y)
            };
            let proper = d1 * d2 < 0.0 && d3 * d4 < 0.0;
            let touch = (d1 == 0.0 && on(a, b, c))
                || (d2 == 0.0 && on(a, b, d))
                || (d3 == 0.0 && on(c, d, a))
                || (d4 == 0.0 && on(c, d, b));
            if proper || touch {
                return Some((i, j));
            }
        }
    }
    None
}

/// Whether `q` is inside the closed polygon `p` (even–odd rule).
pub fn inside(p: &[DVec2], q: DVec2) -> bool {
    let mut inside = false;
    let mut j = p.len() - 1;
    for i in 0..p.len() {
        let (a, b) = (p[i], p[j]);
        if (a.y > q.y) != (b.y > q.y) && q.x < (b.x - a.x) * (q.y - a.y) / (b.y - a.y) + a.x {
            inside = !inside;
        }
        j = i;
    }
    inside
}

/// The bounding box of the polygon `p`.
pub fn polygon_bounds(p: &[DVec2]) -> (DVec2, DVec2) {
    let lo = p.iter().copied().fold(DVec2::INFINITY, DVec2::min);
    let hi = p.iter().copied().fold(DVec2::NEG_INFINITY, DVec2::max);
    (lo, hi)
}

/// Twice the signed area (shoelace).
pub fn doubled_area(p: &[DVec2]) -> f64 {
    (0..p.len())
        .map(|k| p[k].perp_dot(p[(k + 1) % p.len()]))
        .sum()
}

impl ScanArea {
    /// Whether `q` is inside the polygon (even–odd rule).
    pub fn contains(&self, q: DVec2) -> bool {
        inside(&self.polygon, q)
    }

    /// The polygon's bounding box.
    pub fn bounds(&self) -> (DVec2, DVec2) {
        polygon_bounds(&self.polygon)
    }

    /// At most how many lanes [`ScanArea::lanes`] makes for `band` at `overlap`, and how many
    /// points a lane holds at most (`reach` longer at both ends): found before they are built.
    pub fn lanes_bound(&self, band: (f64, f64), overlap: f64, reach: f64) -> (f64, f64) {
        let (ua, va) = self.axes();
        let (lo, hi) = self.bounds();
        let width = band.1 - band.0;
        let step = (width * (1.0 - overlap)).max(1e-3);
        // One lane a step from the first band's edge to the last's, and the last one clamped.
        let lanes = ((hi.dot(va) - lo.dot(va) - width) / step).max(0.0).ceil() + 2.0;
        let length = hi.dot(ua) - lo.dot(ua) + 2.0 * reach;
        let points = (length / step.clamp(1.0, 10.0)).ceil().max(1.0) + 1.0;
        (lanes, points)
    }

    /// The lanes' direction `u` (along the bounding box's longer side) and the across `v`.
    pub fn axes(&self) -> (DVec2, DVec2) {
        let (lo, hi) = self.bounds();
        if hi.x - lo.x >= hi.y - lo.y {
            (DVec2::X, DVec2::Y)
        } else {
            (DVec2::Y, DVec2::X)
        }
    }

    /// The band across the lanes, relative to the anchor, that the footprints of members on
    /// `offsets` (from the anchor, world frame) sweep without a gap: the widest contiguous run
    /// of their intervals [v − r, v + r].
    pub fn swath(&self, offsets: &[DVec2]) -> (f64, f64) {
        let (_, v) = self.axes();
        let r = self.footprint;
        let mut across: Vec<f64> = offsets.iter().map(|o| o.dot(v)).collect();
        across.sort_by(f64::total_cmp);
        let mut best = (0.0, 0.0);
        let mut run: Option<(f64, f64)> = None;
        for c in across {
            run = match run {
                Some((lo, hi)) if c - r <= hi => Some((lo, hi.max(c + r))),
                _ => Some((c - r, c + r)),
            };
            let (lo, hi) = run.expect("set");
            if hi - lo > best.1 - best.0 {
                best = (lo, hi);
            }
        }
        best
    }

    /// Where the line at `v` across crosses the polygon, as (first, last) along `u`.
    fn span_at(&self, v: f64) -> Option<(f64, f64)> {
        let (ua, va) = self.axes();
        let p = &self.polygon;
        let mut span: Option<(f64, f64)> = None;
        for k in 0..p.len() {
            let (a, b) = (p[k], p[(k + 1) % p.len()]);
            let (av, bv) = (a.dot(va), b.dot(va));
            if (av - v) * (bv - v) > 0.0 || av == bv {
                continue;
            }
            let u = a.dot(ua) + (b.dot(ua) - a.dot(ua)) * (v - av) / (bv - av);
            span = Some(span.map_or((u, u), |(lo, hi)| (lo.min(u), hi.max(u))));
        }
        span
    }

    /// The lanes from across-position `start` (of the anchor), stepping toward `rising` (up
    /// `v` or down) until the band `band` (from [`ScanArea::swath`]) has reached the far edge.
    /// Each lane the anchor flies is the polygon's span over the band, stretched by `reach`
    /// (the formation's extent along the lane, so that every member passes the edge), as
    /// points about one lane spacing apart: so that the planner, going round an obstacle on
    /// the lane, rejoins the lane right after it instead of cutting the corner. Points not
    /// `clear` are left out (a lane with none left is); the first lane
    /// runs toward `forward` (up `u` or down), then they alternate. At altitude `z`; no more
    /// than `most` + 1 lanes (so that too many are told without building them all).
    #[allow(clippy::too_many_arguments)]
    pub fn lanes(
        &self,
        band: (f64, f64),
        start: f64,
        rising: bool,
        forward: bool,
        reach: f64,
        z: f64,
        clear: Clear,
        most: usize,
    ) -> Vec<Vec<DVec3>> {
        let (ua, va) = self.axes();
        let (lo, hi) = self.bounds();
        let (v_min, v_max) = (lo.dot(va), hi.dot(va));
        let width = band.1 - band.0;
        let step = (width * (1.0 - self.overlap)).max(1e-3);
        let sign = if rising { 1.0 } else { -1.0 };
        let mut out = Vec::new();
        let mut v = start;
        let mut forward = forward;
        loop {
            // The band's lines inside the area: the lane's span is theirs together.
            let samples = 8;
            let span = (0..=samples)
                .map(|k| v + band.0 + width * k as f64 / samples as f64)
                .filter(|&w| (v_min..=v_max).contains(&w))
                .chain([v.clamp(v_min, v_max)])
                .filter_map(|w| self.span_at(w))
                .reduce(|a, b| (a.0.min(b.0), a.1.max(b.1)));
            if let Some((u0, u1)) = span {
                let (a, b) = (u0 - reach, u1 + reach);
                let pieces = ((b - a) / step.clamp(1.0, 10.0)).ceil().max(1.0) as usize;
                let at = |k: usize| {
                    let u = a + (b - a) * k as f64 / pieces as f64;
                    (ua * u + va * v).extend(z)
                };
                let mut lane: Vec<DVec3> = (0..=pieces).map(at).filter(|&p| clear.at(p)).collect();
                if !lane.is_empty() {
                    if !forward {
                        lane.reverse();
                    }
                    out.push(lane);
                    forward = !forward;
                    // One past the most tells the caller there are too many.
                    if out.len() > most {
                        break;
                    }
                }
            }
            let edge_reached = if rising {
                v + band.1 >= v_max
            } else {
                v + band.0 <= v_min
            };
            if edge_reached {
                break;
            }
            v += sign * step;
            // The last lane sits with its band's edge on the area's: no further than needed.
            if rising && v + band.1 > v_max {
                v = (v_max - band.1).max(v - step + 1e-9);
            } else if !rising && v + band.0 < v_min {
                v = (v_min - band.0).min(v + step - 1e-9);
            }
        }
        out
    }
}

/// The coverage grid over the area's bounding box.
#[derive(Clone, Debug)]
pub struct Coverage {
    origin: DVec2,
    cell: f64,
    nx: usize,
    ny: usize,
    free: Vec<bool>,
    seen: Vec<bool>,
    footprint: f64,
}

impl Coverage {
    /// The cells of `area`: free where inside the polygon and, at altitude `z`, outside every
    /// obstacle and breaching no fence.
    pub fn new(area: &ScanArea, obstacles: &[Obstacle], fences: &[Geofence], z: f64) -> Coverage {
        let (lo, hi) = area.bounds();
        let cell = area.cell;
        let nx = ((hi.x - lo.x) / cell).ceil().max(1.0) as usize;
        let ny = ((hi.y - lo.y) / cell).ceil().max(1.0) as usize;
        let mut free = vec![false; nx * ny];
        for j in 0..ny {
            for i in 0..nx {
                let c = lo + DVec2::new((i as f64 + 0.5) * cell, (j as f64 + 0.5) * cell);
                let at = c.extend(z);
                free[j * nx + i] = area.contains(c)
                    && obstacles.iter().all(|o| o.signed_distance(at) > 0.0)
                    && !fences.iter().any(|f| f.breached(at));
            }
        }
        Coverage {
            origin: lo,
            cell,
            nx,
            ny,
            seen: vec![false; nx * ny],
            free,
            footprint: area.footprint,
        }
    }

    /// How many cells are free.
    pub fn free_cells(&self) -> usize {
        self.free.iter().filter(|&&f| f).count()
    }

    /// How many free cells have been seen.
    pub fn seen_cells(&self) -> usize {
        (self.free.iter().zip(&self.seen))
            .filter(|(f, s)| **f && **s)
            .count()
    }

    /// Every cell whose centre is within the footprint of `p` (in x–y) is seen.
    pub fn observe(&mut self, p: DVec3) {
        let (r, c) = (self.footprint, self.cell);
        let q = p.truncate() - self.origin;
        let range = |lo: f64, hi: f64, n: usize| {
            let a = ((lo / c) - 0.5).ceil().max(0.0) as usize;
            let b = ((hi / c) - 0.5).floor().min(n as f64 - 1.0);
            if b < 0.0 {
                a..a
            } else {
                a..(b as usize + 1).max(a)
            }
        };
        for j in range(q.y - r, q.y + r, self.ny) {
            for i in range(q.x - r, q.x + r, self.nx) {
                let centre = DVec2::new((i as f64 + 0.5) * c, (j as f64 + 0.5) * c);
                if (centre - q).length_squared() <= r * r {
                    self.seen[j * self.nx + i] = true;
                }
            }
        }
    }

    /// The cell side, map units.
    pub fn cell(&self) -> f64 {
        self.cell
    }

    /// Every cell: its centre, whether it is free, whether it has been seen.
    pub fn cells(&self) -> impl Iterator<Item = (DVec2, bool, bool)> + '_ {
        let c = self.cell;
        (0..self.nx * self.ny).map(move |k| {
            let centre = DVec2::new(
                ((k % self.nx) as f64 + 0.5) * c,
                ((k / self.nx) as f64 + 0.5) * c,
            );
            (self.origin + centre, self.free[k], self.seen[k])
        })
    }

    /// The centres of the free cells not seen yet.
    pub fn unseen(&self) -> Vec<DVec2> {
        let c = self.cell;
        (0..self.nx * self.ny)
            .filter(|&k| self.free[k] && !self.seen[k])
            .map(|k| {
                self.origin
                    + DVec2::new(
                        ((k % self.nx) as f64 + 0.5) * c,
                        ((k / self.nx) as f64 + 0.5) * c,
                    )
            })
            .collect()
    }
}

/// Where to take the formation (members on `offsets` from the anchor, each seeing `footprint`
/// round it) so that it sees the cells `unseen`, in the order to fly them from `from`: greedily,
/// the nearest cell not yet planned for, seen from the clear point near it that sees the most
/// cells still unplanned (the anchor on the cell, or a member over it or up to nearly a
/// footprint off it in eight directions). Each point counts every cell its members will see as
/// planned for; a cell no clear candidate sees is left out.
pub fn repair_points(
    unseen: &[DVec2],
    offsets: &[DVec2],
    footprint: f64,
    from: DVec2,
    z: f64,
    clear: Clear,
) -> Vec<DVec3> {
    let sees = |p: DVec2, q: DVec2| offsets.iter().any(|o| (p + *o - q).length() <= footprint);
    let shifts: Vec<DVec2> = std::iter::once(DVec2::ZERO)
        .chain((0..8).flat_map(|k| {
            let d = DVec2::from_angle(k as f64 * std::f64::consts::FRAC_PI_4);
            [0.5, 0.95].map(|f| d * f * footprint)
        }))
        .collect();
    let mut done = vec![false; unseen.len()];
    let mut at = from;
    let mut out = Vec::new();
    while let Some(k) = (0..unseen.len()).filter(|&k| !done[k]).min_by(|&a, &b| {
        (unseen[a] - at)
            .length()
            .total_cmp(&(unseen[b] - at).length())
    }) {
        let q = unseen[k];
        let candidates = std::iter::once(q).chain(
            offsets
                .iter()
                .flat_map(|o| shifts.iter().map(move |s| q - *o + *s)),
        );
        let gain = |p: DVec2| {
            (done.iter().zip(unseen))
                .filter(|(d, c)| !**d && sees(p, **c))
                .count()
        };
        let best = candidates
            .filter(|&p| sees(p, q) && clear.at(p.extend(z)))
            .map(|p| (gain(p), p))
            .max_by_key(|g| g.0);
        match best {
            None => done[k] = true,
            Some((_, p)) => {
                for (d, &c) in done.iter_mut().zip(unseen) {
                    *d |= sees(p, c);
                }
                out.push(p.extend(z));
                at = p;
            }
        }
    }
    out
}
