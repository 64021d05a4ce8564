//! The world a mission flies in (SPEC 1): member status and the 3-D obstacles.
//!
//! Every obstacle answers two questions exactly: its signed distance (negative inside) and its
//! nearest surface point. The virtual leader also asks for the signed distance to the obstacle
//! grown by a horizontal disk (the formation's radius), because the formation is flat: a member
//! can be `r_f` away from the leader sideways but never above or below it (SPEC 4.5).

use glam::{DVec2, DVec3};

/// `step` from `x`, not taken below `floor` ([`crate::params::Params::flight_floor`]): a fall
/// stops there, and what is below already goes no lower. Found by flying generated
/// scenarios: steering round a sphere grown by a large formation's clearance, whose centre was
/// above the flight altitude of 1, took the virtual leader to z = −1.5 and the swarm under the
/// ground with it (the mission "arrived"), and liars pulled members to z = −13.9.
pub(crate) fn above_ground(x: DVec3, mut step: DVec3, floor: f64) -> DVec3 {
    if step.z < 0.0 && x.z + step.z < floor {
        step.z = (floor - x.z).min(0.0);
    }
    step
}

/// What a member is doing, as written in the `status` column of `trajectory.csv`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// Flying, sending and receiving.
    Active,
    /// Neither sends nor receives (SPEC 4.6); flies the failsafe and is still a physical body.
    CommLost,
    /// Gone: removed from sensing and communication. Keeps its last position in the record.
    Crashed,
}

impl Status {
    /// The word used in the output files.
    pub fn as_str(self) -> &'static str {
        match self {
            Status::Active => "active",
            Status::CommLost => "comm_lost",
            Status::Crashed => "crashed",
        }
    }

    /// A body that others can sense and collide with.
    pub fn is_physical(self) -> bool {
        self != Status::Crashed
    }
}

impl std::str::FromStr for Status {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        [Status::Active, Status::CommLost, Status::Crashed]
            .into_iter()
            .find(|k| k.as_str() == s)
            .ok_or_else(|| format!("unknown status {s:?}"))
    }
}

/// A no-fly volume (SPEC 1). Plain data: the geometry is in the methods.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Obstacle {
    /// A ball.
    Sphere {
        /// Its centre, map units.
        center: DVec3,
        /// Its radius, map units.
        radius: f64,
    },
    /// Vertical cylinder standing on z = 0.
    Cylinder {
        /// Its axis's foot in x–y, map units.
        base: DVec2,
        /// Its radius, map units.
        radius: f64,
        /// Its height above the ground, map units.
        height: f64,
    },
    /// Axis-aligned box.
    Box {
        /// Its lowest corner, map units.
        min: DVec3,
        /// Its highest corner, map units.
        max: DVec3,
    },
}

impl Obstacle {
    /// The x–y bounding box, (min, max).
    pub fn bounds_xy(&self) -> (DVec2, DVec2) {
        match *self {
            Obstacle::Sphere { center, radius } => (
                center.truncate() - DVec2::splat(radius),
                center.truncate() + DVec2::splat(radius),
            ),
            Obstacle::Cylinder { base, radius, .. } => {
                (base - DVec2::splat(radius), base + DVec2::splat(radius))
            }
            Obstacle::Box { min, max } => (min.truncate(), max.truncate()),
        }
    }

    /// Signed distance from `p` to the surface: positive outside, negative inside.
    pub fn signed_distance(&self, p: DVec3) -> f64 {
        self.inflated_distance(p, 0.0)
    }

    /// Signed distance from `p` to this obstacle grown by a horizontal disk of radius `h`
    /// (the Minkowski sum). Exact outside the grown body, a close bound inside it.
    pub fn inflated_distance(&self, p: DVec3, h: f64) -> f64 {
        match *self {
            Obstacle::Sphere { center, radius } => {
                let d = p - center;
                let rho = d.truncate().length();
                DVec2::new((rho - h).max(0.0), d.z).length() - radius
            }
            // A prism: its grown footprint's distance extruded over its height.
            Obstacle::Cylinder { height, .. } => extrude(
                self.footprint_distance(p, h),
                (p.z - 0.5 * height).abs() - 0.5 * height,
            ),
            Obstacle::Box { min, max } => extrude(
                self.footprint_distance(p, h),
                (p.z - 0.5 * (min.z + max.z)).abs() - 0.5 * (max.z - min.z),
            ),
        }
    }

    /// Whether every point of the segment from `a` to `b` is at least `margin` (> 0) outside
    /// the surface. Samples at most `margin / 2` apart, each held half their spacing further
    /// off: the signed distance is exact, so 1-Lipschitz, and dips by no more between two.
    pub fn segment_keeps(&self, a: DVec3, b: DVec3, margin: f64) -> bool {
        let length = (b - a).length();
        let n = (2.0 * length / margin).ceil().max(1.0);
        let slack = 0.5 * length / n;
        // Not finite (a NaN anywhere, a zero margin): not kept.
        n.is_finite()
            && (0..=n as usize)
                .all(|k| self.signed_distance(a.lerp(b, k as f64 / n)) >= margin + slack)
    }

    /// Outward unit normal of the grown body at `p`, by central differences of
    /// [`Self::inflated_distance`]; the distance is exact and smooth outside, which is where the
    /// virtual leader asks. Falls back to straight up where the gradient vanishes.
    pub fn inflated_normal(&self, p: DVec3, h: f64) -> DVec3 {
        const STEP: f64 = 1e-5;
        let f = |q: DVec3| self.inflated_distance(q, h);
        let g = DVec3::new(
            f(p + DVec3::X * STEP) - f(p - DVec3::X * STEP),
            f(p + DVec3::Y * STEP) - f(p - DVec3::Y * STEP),
            f(p + DVec3::Z * STEP) - f(p - DVec3::Z * STEP),
        );
        g.try_normalize().unwrap_or(DVec3::Z)
    }

    /// Signed distance from `p`'s x–y to the footprint grown by `h`: the shape seen from above
    /// (a sphere's equator, a cylinder's base, a box's rectangle), whatever `p`'s height; a
    /// prism's [`Self::inflated_distance`] extrudes it.
    pub fn footprint_distance(&self, p: DVec3, h: f64) -> f64 {
        let xy = p.truncate();
        match *self {
            Obstacle::Sphere { center, radius } => (xy - center.truncate()).length() - (radius + h),
            Obstacle::Cylinder { base, radius, .. } => (xy - base).length() - (radius + h),
            Obstacle::Box { min, max } => {
                let e = (xy - 0.5 * (min + max).truncate()).abs() - 0.5 * (max - min).truncate();
                e.max(DVec2::ZERO).length() + e.max_element().min(0.0) - h
            }
        }
    }

    /// Outward unit normal of the grown footprint in x–y at `p` (central differences of
    /// [`Self::footprint_distance`]): the way out sideways, for a point that must keep its
    /// height. +x at the footprint's centre, where every way is as short.
    pub fn footprint_normal(&self, p: DVec3, h: f64) -> DVec2 {
        const STEP: f64 = 1e-5;
        let f = |d: DVec3| self.footprint_distance(p + d, h);
        let g = DVec2::new(
            f(DVec3::X * STEP) - f(-DVec3::X * STEP),
            f(DVec3::Y * STEP) - f(-DVec3::Y * STEP),
        );
        g.try_normalize().unwrap_or(DVec2::X)
    }

    /// The point of the surface nearest to `p` (whose signed distance is `sd`), and the outward
    /// unit normal there: from that point to `p` outside, from `p` to it inside; `None` on the
    /// surface itself.
    #[inline]
    pub fn outward(&self, p: DVec3, sd: f64) -> (DVec3, Option<DVec3>) {
        let surface = self.nearest_surface_point(p);
        let out = if sd < 0.0 { surface - p } else { p - surface };
        (surface, out.try_normalize())
    }

    /// The point of the surface nearest to `p` (inside or outside).
    pub fn nearest_surface_point(&self, p: DVec3) -> DVec3 {
        match *self {
            Obstacle::Sphere { center, radius } => {
                let dir = (p - center).try_normalize().unwrap_or(DVec3::Z);
                center + dir * radius
            }
            Obstacle::Cylinder {
                base,
                radius,
                height,
            } => {
                let radial = p.truncate() - base;
                let rho = radial.length();
                let dir = radial.try_normalize().unwrap_or(DVec2::X);
                let on_side = (base + dir * radius).extend(p.z.clamp(0.0, height));
                let on_cap = |z: f64| {
                    let xy = if rho <= radius {
                        p.truncate()
                    } else {
                        base + dir * radius
                    };
                    xy.extend(z)
                };
                let inside = rho <= radius && (0.0..=height).contains(&p.z);
                if inside {
                    // Leave through whichever face is closest.
                    let (side, top, bottom) = (radius - rho, height - p.z, p.z);
                    if side <= top && side <= bottom {
                        on_side
                    } else if top <= bottom {
                        on_cap(height)
                    } else {
                        on_cap(0.0)
                    }
                } else if rho <= radius {
                    on_cap(p.z.clamp(0.0, height))
                } else {
                    on_side
                }
            }
            Obstacle::Box { min, max } => {
                let clamped = p.clamp(min, max);
                if clamped != p {
                    return clamped;
                }
                // Inside: move to the nearest face.
                let to_min = p - min;
                let to_max = max - p;
                let mut best = (f64::INFINITY, p);
                for axis in 0..3 {
                    for (gap, value) in [(to_min[axis], min[axis]), (to_max[axis], max[axis])] {
                        if gap < best.0 {
                            let mut q = p;
                            q[axis] = value;
                            best = (gap, q);
                        }
                    }
                }
                best.1
            }
        }
    }
}

/// Signed distance of a 2-D cross-section extruded vertically, given the cross-section's signed
/// distance and the vertical excess `ez` (standard extrusion formula, exact outside).
fn extrude(across: f64, ez: f64) -> f64 {
    let w = DVec2::new(across, ez);
    w.max_element().min(0.0) + w.max(DVec2::ZERO).length()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn obstacles() -> Vec<Obstacle> {
        vec![
            Obstacle::Sphere {
                center: DVec3::new(1.0, -2.0, 4.0),
                radius: 1.5,
            },
            Obstacle::Cylinder {
                base: DVec2::new(-1.0, 0.5),
                radius: 1.2,
                height: 6.0,
            },
            Obstacle::Box {
                min: DVec3::new(0.0, 1.0, 2.0),
                max: DVec3::new(3.0, 2.5, 7.0),
            },
        ]
    }

    /// Deterministic pseudo-random points in a cube around the obstacles.
    fn probe_points() -> Vec<DVec3> {
        let mut s: u64 = 12345;
        let mut next = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        (0..400)
            .map(|_| {
                DVec3::new(
                    next() * 10.0 - 5.0,
                    next() * 10.0 - 5.0,
                    next() * 10.0 - 1.0,
                )
            })
            .collect()
    }

    /// Dense sample of each obstacle's surface, the brute-force reference.
    fn surface_samples(o: &Obstacle) -> Vec<DVec3> {
        let n = 120;
        let mut pts = Vec::new();
        match *o {
            Obstacle::Sphere { center, radius } => {
                for i in 0..n {
                    for j in 0..n {
                        let th = std::f64::consts::PI * (i as f64 + 0.5) / n as f64;
                        let ph = std::f64::consts::TAU * j as f64 / n as f64;
                        pts.push(
                            center
                                + radius
                                    * DVec3::new(
                                        th.sin() * ph.cos(),
                                        th.sin() * ph.sin(),
                                        th.cos(),
                                    ),
                        );
                    }
                }
            }
            Obstacle::Cylinder {
                base,
                radius,
                height,
            } => {
                for i in 0..n {
                    let ph = std::f64::consts::TAU * i as f64 / n as f64;
                    let rim = DVec2::new(ph.cos(), ph.sin());
                    for j in 0..=n {
                        let t = j as f64 / n as f64;
                        pts.push((base + rim * radius).extend(t * height));
                        pts.push((base + rim * radius * t).extend(0.0));
                        pts.push((base + rim * radius * t).extend(height));
                    }
                }
            }
            Obstacle::Box { min, max } => {
                for i in 0..=n {
                    for j in 0..=n {
                        let (a, b) = (i as f64 / n as f64, j as f64 / n as f64);
                        let lerp = |k: usize, t: f64| min[k] + t * (max[k] - min[k]);
                        for (fixed, u, v) in [(0, 1, 2), (1, 0, 2), (2, 0, 1)] {
                            for side in [min[fixed], max[fixed]] {
                                let mut q = DVec3::ZERO;
                                q[fixed] = side;
                                q[u] = lerp(u, a);
                                q[v] = lerp(v, b);
                                pts.push(q);
                            }
                        }
                    }
                }
            }
        }
        pts
    }

    fn is_inside(o: &Obstacle, p: DVec3) -> bool {
        match *o {
            Obstacle::Sphere { center, radius } => (p - center).length() < radius,
            Obstacle::Cylinder {
                base,
                radius,
                height,
            } => (p.truncate() - base).length() < radius && p.z > 0.0 && p.z < height,
            Obstacle::Box { min, max } => p.cmpgt(min).all() && p.cmplt(max).all(),
        }
    }

    #[test]
    fn signed_distance_matches_brute_force_surface_sampling() {
        for o in obstacles() {
            let samples = surface_samples(&o);
            for p in probe_points() {
                let brute = samples
                    .iter()
                    .map(|q| (*q - p).length())
                    .fold(f64::INFINITY, f64::min);
                let sign = if is_inside(&o, p) { -1.0 } else { 1.0 };
                let sd = o.signed_distance(p);
                assert!(
                    (sd - sign * brute).abs() < 0.08,
                    "{o:?} at {p}: sdf {sd}, brute {}",
                    sign * brute
                );
            }
        }
    }

    #[test]
    fn nearest_point_is_on_surface_at_the_signed_distance() {
        for o in obstacles() {
            for p in probe_points() {
                let q = o.nearest_surface_point(p);
                assert!(
                    o.signed_distance(q).abs() < 1e-9,
                    "{o:?}: {q} not on surface"
                );
                let sd = o.signed_distance(p);
                assert!(
                    ((q - p).length() - sd.abs()).abs() < 1e-9,
                    "{o:?} at {p}: |q-p| = {}, sdf = {sd}",
                    (q - p).length()
                );
            }
        }
    }

    #[test]
    fn inflated_distance_is_distance_to_the_grown_body() {
        // Outside the grown body, its distance is the plain distance minus h along the horizontal.
        let h = 0.7;
        for o in obstacles() {
            let samples = surface_samples(&o);
            for p in probe_points() {
                let grown = o.inflated_distance(p, h);
                if grown <= 0.05 {
                    continue;
                }
                // Brute force: distance from p to the set {q + disk(h)} over surface samples q.
                let brute = samples
                    .iter()
                    .map(|q| {
                        let d = p - *q;
                        DVec2::new((d.truncate().length() - h).max(0.0), d.z).length()
                    })
                    .fold(f64::INFINITY, f64::min);
                assert!(
                    (grown - brute).abs() < 0.08,
                    "{o:?} at {p}: grown {grown}, brute {brute}"
                );
            }
        }
    }

    #[test]
    fn inflated_normal_points_outward() {
        for o in obstacles() {
            for p in probe_points() {
                let d = o.inflated_distance(p, 1.0);
                if d > 0.01 {
                    let n = o.inflated_normal(p, 1.0);
                    assert!(o.inflated_distance(p + n * 1e-3, 1.0) > d);
                }
            }
        }
    }

    #[test]
    fn a_segment_keeps_a_margin_exactly_when_every_point_of_it_does() {
        let obstacles = [
            Obstacle::Cylinder {
                base: DVec2::new(0.0, 0.0),
                radius: 0.5,
                height: 12.0,
            },
            Obstacle::Sphere {
                center: DVec3::new(0.0, 0.0, 5.0),
                radius: 0.7,
            },
            Obstacle::Box {
                min: DVec3::new(-0.5, -0.3, 0.0),
                max: DVec3::new(0.5, 0.3, 8.0),
            },
        ];
        let margin = 0.4;
        for o in &obstacles {
            for k in 0..200 {
                let t = k as f64 * 0.1;
                let a = DVec3::new(-2.0 + 0.3 * t.sin(), -1.5 + 0.2 * t, 5.0);
                let b = DVec3::new(1.5 * t.cos(), 1.2 - 0.1 * t, 5.0);
                let least = (0..=4000)
                    .map(|j| o.signed_distance(a.lerp(b, j as f64 / 4000.0)))
                    .fold(f64::INFINITY, f64::min);
                let kept = o.segment_keeps(a, b, margin);
                // Kept only if every point is at least the margin off; not kept only if some
                // point is within the margin and the samples' slack (a quarter margin).
                if kept {
                    assert!(least >= margin - 1e-9, "{o:?} {a} {b}: {least}");
                } else {
                    assert!(least < 1.25 * margin + 1e-9, "{o:?} {a} {b}: {least}");
                }
            }
        }
        assert!(
            !obstacles[0].segment_keeps(DVec3::ZERO, DVec3::X, 0.0),
            "no margin"
        );
    }

    /// The footprint's distance against brute force (the nearest of many points of the grown
    /// outline, seen from above), and its normal the way out sideways at any height.
    #[test]
    fn the_footprint_is_the_shape_seen_from_above() {
        let h = 0.3;
        for o in obstacles() {
            let (lo, hi) = o.bounds_xy();
            let outline: Vec<DVec2> = (0..4000)
                .map(|k| {
                    let a = k as f64 * std::f64::consts::TAU / 4000.0;
                    let d = DVec2::new(a.cos(), a.sin());
                    // Out from the centre to the grown footprint's edge, by bisection.
                    let c = 0.5 * (lo + hi);
                    let (mut a, mut b) = (0.0, 100.0);
                    for _ in 0..60 {
                        let m = 0.5 * (a + b);
                        if o.footprint_distance((c + d * m).extend(0.0), h) < 0.0 {
                            a = m;
                        } else {
                            b = m;
                        }
                    }
                    c + d * a
                })
                .collect();
            for p in [
                DVec2::new(7.0, 1.0),
                DVec2::new(-3.0, -6.0),
                DVec2::new(0.0, 9.0),
            ] {
                let brute = outline
                    .iter()
                    .map(|q| (p - *q).length())
                    .fold(f64::MAX, f64::min);
                let d = o.footprint_distance(p.extend(123.0), h);
                assert!((d - brute).abs() < 1e-2, "{o:?} at {p}: {d} vs {brute}");
            }
        }
        let column = Obstacle::Cylinder {
            base: DVec2::ZERO,
            radius: 1.0,
            height: 10.0,
        };
        let n = column.footprint_normal(DVec3::new(0.2, 0.1, 0.5), 0.0);
        assert!(
            (n - DVec2::new(2.0, 1.0).normalize()).length() < 1e-6,
            "{n}"
        );
        assert_eq!(
            column.footprint_normal(DVec3::new(0.0, 0.0, 5.0), 0.0),
            DVec2::X
        );
        let slab = Obstacle::Box {
            min: DVec3::new(-5.0, -1.0, 0.0),
            max: DVec3::new(5.0, 1.0, 2.0),
        };
        // Inside, under its top: out through the nearer long side, not up.
        let n = slab.footprint_normal(DVec3::new(1.0, 0.6, 1.9), 0.0);
        assert!((n - DVec2::Y).length() < 1e-6, "{n}");
    }
}
