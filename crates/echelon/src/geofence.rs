//! Geofences (`[[geofence]]`): keep-out and keep-in zones, each a vertical prism over a simple
//! polygon between a floor and a ceiling. The leader's planner keeps the formation's clearance
//! from them as from an obstacle (a keep-in's outside is the obstacle), so the members, in
//! their slots round it, stay where they may be. Each member also fences its own steps, as an
//! autopilot does (see [`keep`]): a step that would cross into a zone it may not enter ends at
//! the fence instead, sliding along it. Before that, the collision guard holds it off a fence's
//! walls as off an obstacle's (see [`Geofence::wall`]), kept off its neighbours in the same
//! passes, so the fencing rarely has to act. A member in a zone anyway (it started there, or was
//! pushed) is a breach, counted row by row in `metrics.json`. A fence is not a body: nothing
//! collides with it.

use glam::{DVec2, DVec3};

use crate::task::scan::{inside, polygon_bounds};
use crate::world::Obstacle;

/// Which side of the fence is allowed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FenceKind {
    /// Members must stay out of the prism.
    KeepOut,
    /// Members must stay in it.
    KeepIn,
}

/// One zone.
#[derive(Clone, Debug, PartialEq)]
pub struct Geofence {
    /// Keep out or keep in.
    pub kind: FenceKind,
    /// The footprint, x–y, a simple polygon.
    pub polygon: Vec<DVec2>,
    /// The prism's bottom and top, map units (`ceiling` may be infinite).
    pub floor: f64,
    /// See `floor`.
    pub ceiling: f64,
}

impl Geofence {
    /// Distance in x–y from the footprint's boundary, negative inside it.
    pub fn signed_distance_xy(&self, q: DVec2) -> f64 {
        let d = (self.closest_on_boundary(q).0 - q).length();
        if inside(&self.polygon, q) { -d } else { d }
    }

    /// The footprint's boundary point nearest `q`, and the edge (b − a) it lies on.
    fn closest_on_boundary(&self, q: DVec2) -> (DVec2, DVec2) {
        let p = &self.polygon;
        let (mut wall, mut edge, mut best) = (p[0], DVec2::X, f64::INFINITY);
        for k in 0..p.len() {
            let (a, b) = (p[k], p[(k + 1) % p.len()]);
            let t = ((q - a).dot(b - a) / (b - a).length_squared()).clamp(0.0, 1.0);
            let c = a + (b - a) * t;
            if (c - q).length() < best {
                (wall, edge, best) = (c, b - a, (c - q).length());
            }
        }
        (wall, edge)
    }

    fn in_band(&self, z: f64) -> bool {
        (self.floor..=self.ceiling).contains(&z)
    }

    /// Whether a member at `p` breaches the fence.
    pub fn breached(&self, p: DVec3) -> bool {
        let within = self.in_band(p.z) && self.signed_distance_xy(p.truncate()) < 0.0;
        match self.kind {
            FenceKind::KeepOut => within,
            FenceKind::KeepIn => !within,
        }
    }

    /// The fence's wall as a member at `p` keeps off it (the collision guard's, see
    /// `control::guard`): the x–y distance to it, negative past it, and the unit normal to
    /// the side it may be on; `None` outside the band (a keep-out's walls stand only in it; a
    /// keep-in's floor and ceiling are not walls in x–y).
    pub fn wall(&self, p: DVec3) -> Option<(f64, DVec2)> {
        if !self.in_band(p.z) {
            return None;
        }
        let q = p.truncate();
        let (wall, out, within) = self.boundary(q);
        let d = (q - wall).length();
        // `out` points out of the footprint: the way a keep-out's member may go.
        Some(match self.kind {
            FenceKind::KeepOut => (if within { -d } else { d }, out),
            FenceKind::KeepIn => (if within { d } else { -d }, -out),
        })
    }

    /// Whether a formation of clearance `grow` round `p` (flying level at `p.z`) would not
    /// keep it: within `grow` of a keep-out's footprint in its band, or not `grow` inside a
    /// keep-in's (or outside its band).
    pub fn blocks(&self, p: DVec3, grow: f64) -> bool {
        let d = self.signed_distance_xy(p.truncate());
        match self.kind {
            FenceKind::KeepOut => self.in_band(p.z) && d < grow,
            FenceKind::KeepIn => !self.in_band(p.z) || d > -grow,
        }
    }

    /// Whether a formation of clearance `grow` round `p` is blocked in a way a move in x–y
    /// can mend: by a keep-out in its band, or a keep-in whose band holds `p.z`.
    fn blocks_sideways(&self, p: DVec3, grow: f64) -> bool {
        (self.kind == FenceKind::KeepOut || self.in_band(p.z)) && self.blocks(p, grow)
    }

    /// The footprint's bounding box.
    pub fn bounds_xy(&self) -> (DVec2, DVec2) {
        polygon_bounds(&self.polygon)
    }

    /// The allowed point nearest `p` (which breaches the fence), `margin` clear of it: out
    /// through the nearest wall, or over the ceiling or under the floor, for a keep-out; back
    /// inside the walls and into the band for a keep-in.
    fn nearest_allowed(&self, p: DVec3, margin: f64) -> DVec3 {
        let q = p.truncate();
        // The nearest boundary point, and the unit normal pointing out of the footprint there.
        let (wall, out) = self.nearest_wall(q);
        match self.kind {
            FenceKind::KeepOut => {
                let sideways = (wall + out * margin).extend(p.z);
                let over = q.extend(self.ceiling + margin);
                let under = q.extend(self.floor - margin);
                let mut best = sideways;
                for c in [over, under] {
                    if c.z.is_finite() && c.z >= 0.0 && (c - p).length() < (best - p).length() {
                        best = c;
                    }
                }
                best
            }
            FenceKind::KeepIn => {
                let xy = if self.signed_distance_xy(q) > -margin {
                    wall - out * margin
                } else {
                    q
                };
                let z =
                    p.z.clamp(self.floor + margin, (self.ceiling - margin).max(self.floor));
                xy.extend(z)
            }
        }
    }

    /// The footprint's boundary point nearest `q`, and the outward unit normal there.
    fn nearest_wall(&self, q: DVec2) -> (DVec2, DVec2) {
        let (wall, outward, _) = self.boundary(q);
        (wall, outward)
    }

    /// [`Geofence::nearest_wall`], and whether `q` is inside the footprint.
    fn boundary(&self, q: DVec2) -> (DVec2, DVec2, bool) {
        let p = &self.polygon;
        let (wall, edge) = self.closest_on_boundary(q);
        let within = inside(p, q);
        // Outward: away from q if q is inside, toward it if outside; along the edge's normal
        // when q is on the wall itself.
        let normal = edge.perp().normalize_or(DVec2::X);
        let outward = match (q - wall).try_normalize() {
            Some(d) if within => -d,
            Some(d) => d,
            None if inside(p, wall + normal * 1e-6) => -normal,
            None => normal,
        };
        (wall, outward, within)
    }
}

/// `p` moved in x–y, `step` at a time (at most `max_moves`), until no fence blocks a formation
/// of clearance `grow` round it: out through a keep-out's nearest wall, in through a keep-in's.
/// The virtual leader's start: placed clear of the obstacles only, a line's end slot lay in a
/// keep-out zone beside the spawn and the gathering stalled.
pub fn place_clear_of(
    fences: &[Geofence],
    mut p: DVec3,
    grow: f64,
    step: f64,
    max_moves: usize,
) -> DVec3 {
    for _ in 0..max_moves {
        let Some(f) = fences.iter().find(|f| f.blocks_sideways(p, grow)) else {
            break;
        };
        let (_, out) = f.nearest_wall(p.truncate());
        let way = match f.kind {
            FenceKind::KeepOut => out,
            FenceKind::KeepIn => -out,
        };
        p += way.extend(0.0) * step;
    }
    p
}

/// A member's step from `from` to `to`, fenced: `to` when it breaches no fence that `from`
/// keeps, else the allowed point nearest `to`, `margin` clear of the fence (so the member slides
/// along it); `from` itself when no such point keeps every fence. Fences `from` already breaches
/// do not hold it back: it may leave them.
pub fn keep(fences: &[Geofence], from: DVec3, to: DVec3, margin: f64) -> DVec3 {
    let binding = |p: DVec3| fences.iter().find(|f| f.breached(p) && !f.breached(from));
    let mut at = to;
    // Overlapping fences: each projection may land in the next; a few rounds settle it.
    for _ in 0..4 {
        match binding(at) {
            Some(f) => at = f.nearest_allowed(at, margin),
            None => return at,
        }
    }
    if binding(at).is_some() { from } else { at }
}

/// [`keep`], and the slide along a fence knows nothing of obstacles: one that would take the
/// member into one (within `margin`, and nearer than it was) is not taken, the member stays.
pub fn keep_clear(
    fences: &[Geofence],
    obstacles: &[Obstacle],
    from: DVec3,
    to: DVec3,
    margin: f64,
) -> DVec3 {
    let fenced = keep(fences, from, to, margin);
    let into = |o: &Obstacle| {
        let d = o.signed_distance(fenced);
        d < margin && d < o.signed_distance(from)
    };
    if fenced != to && obstacles.iter().any(into) {
        from
    } else {
        fenced
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(kind: FenceKind) -> Geofence {
        Geofence {
            kind,
            polygon: vec![
                DVec2::ZERO,
                DVec2::new(4.0, 0.0),
                DVec2::new(4.0, 4.0),
                DVec2::new(0.0, 4.0),
            ],
            floor: 0.0,
            ceiling: 10.0,
        }
    }

    #[test]
    fn the_distance_is_the_nearest_edges_and_negative_inside() {
        let f = square(FenceKind::KeepOut);
        assert_eq!(f.signed_distance_xy(DVec2::new(1.0, 2.0)), -1.0);
        assert_eq!(
            f.signed_distance_xy(DVec2::new(7.0, 8.0)),
            5.0,
            "to the corner (4, 4)"
        );
        assert_eq!(f.signed_distance_xy(DVec2::new(2.0, -0.5)), 0.5);
        // Against brute force over the boundary, sampled finely.
        for (x, y) in [(0.3, 3.1), (-2.0, 1.0), (5.5, 5.5), (2.0, 2.0)] {
            let q = DVec2::new(x, y);
            let brute = (0..4000)
                .map(|k| {
                    let s = k as f64 / 1000.0;
                    let e = match k / 1000 {
                        0 => DVec2::new(4.0 * (s - 0.0), 0.0),
                        1 => DVec2::new(4.0, 4.0 * (s - 1.0)),
                        2 => DVec2::new(4.0 - 4.0 * (s - 2.0), 4.0),
                        _ => DVec2::new(0.0, 4.0 - 4.0 * (s - 3.0)),
                    };
                    (e - q).length()
                })
                .fold(f64::INFINITY, f64::min);
            assert!((f.signed_distance_xy(q).abs() - brute).abs() < 5e-3, "{q}");
        }
    }

    #[test]
    fn a_breach_is_inside_a_keep_out_or_outside_a_keep_in_in_its_band() {
        let out = square(FenceKind::KeepOut);
        let keep = square(FenceKind::KeepIn);
        let (mid, high, away) = (
            DVec3::new(2.0, 2.0, 5.0),
            DVec3::new(2.0, 2.0, 11.0),
            DVec3::new(6.0, 2.0, 5.0),
        );
        assert!(out.breached(mid) && !out.breached(high) && !out.breached(away));
        assert!(!keep.breached(mid) && keep.breached(high) && keep.breached(away));
        // A formation of clearance 1 may be 1.5 from the keep-out but not 0.5; and only 1.5
        // inside the keep-in's edge, not 0.5.
        assert!(!out.blocks(DVec3::new(5.5, 2.0, 5.0), 1.0));
        assert!(out.blocks(DVec3::new(4.5, 2.0, 5.0), 1.0));
        assert!(!keep.blocks(DVec3::new(2.5, 2.0, 5.0), 1.0));
        assert!(keep.blocks(DVec3::new(3.5, 2.0, 5.0), 1.0));
    }

    #[test]
    fn a_slide_along_a_fence_into_an_obstacle_is_not_taken() {
        // Found by flying generated scenarios: a member sliding along a keep-out wall was put
        // inside a sphere standing against it.
        let f = [square(FenceKind::KeepOut)];
        let from = DVec3::new(-1.0, 1.0, 5.0);
        let to = DVec3::new(0.5, 1.5, 5.0);
        let slid = keep(&f, from, to, 0.1);
        let sphere = Obstacle::Sphere {
            center: slid,
            radius: 0.3,
        };
        assert_eq!(keep_clear(&f, &[sphere], from, to, 0.1), from);
        // An obstacle clear of the slide, or a step the fence leaves alone: as `keep`.
        let far = Obstacle::Sphere {
            center: DVec3::new(-3.0, 1.0, 5.0),
            radius: 0.3,
        };
        assert_eq!(keep_clear(&f, &[far], from, to, 0.1), slid);
        let clear = DVec3::new(-0.5, 1.0, 5.0);
        let near = Obstacle::Sphere {
            center: clear,
            radius: 0.3,
        };
        assert_eq!(keep_clear(&f, &[near], from, clear, 0.1), clear);
    }

    #[test]
    fn a_fenced_step_ends_outside_a_keep_out_and_slides_along_its_wall() {
        let f = [square(FenceKind::KeepOut)];
        let from = DVec3::new(-1.0, 1.0, 5.0);
        // Straight into the west wall, and a little north: it stops a margin short, keeping
        // the northward part of the step.
        let kept = keep(&f, from, DVec3::new(0.5, 1.5, 5.0), 0.1);
        assert!(
            (kept - DVec3::new(-0.1, 1.5, 5.0)).length() < 1e-12,
            "{kept}"
        );
        // Clear of it, or over it from above the ceiling: untouched.
        let clear = DVec3::new(-0.5, 1.0, 5.0);
        assert_eq!(keep(&f, from, clear, 0.1), clear);
        let over = DVec3::new(2.0, 2.0, 10.5);
        assert_eq!(keep(&f, DVec3::new(-1.0, 2.0, 10.5), over, 0.1), over);
        // Dropping onto the roof: stopped a margin over the ceiling, the nearest way out.
        let roof = keep(
            &f,
            DVec3::new(2.0, 2.0, 10.2),
            DVec3::new(2.0, 2.0, 9.9),
            0.1,
        );
        assert!(
            (roof - DVec3::new(2.0, 2.0, 10.1)).length() < 1e-12,
            "{roof}"
        );
        // A member already inside may move: the fence does not trap it.
        let inner = DVec3::new(2.0, 2.0, 5.0);
        assert_eq!(keep(&f, inner, inner + DVec3::X, 0.1), inner + DVec3::X);
    }

    #[test]
    fn a_fenced_step_stays_inside_a_keep_in_and_its_band() {
        let f = [square(FenceKind::KeepIn)];
        let from = DVec3::new(3.5, 2.0, 5.0);
        let kept = keep(&f, from, DVec3::new(4.5, 2.5, 10.5), 0.1);
        assert!(
            (kept - DVec3::new(3.9, 2.5, 9.9)).length() < 1e-12,
            "{kept}"
        );
        assert!(!f[0].breached(kept));
        // Two overlapping keep-outs: out of one into the other is no way out; a way that keeps
        // both is found, or the member stays where it was.
        let mut east = square(FenceKind::KeepOut);
        for p in &mut east.polygon {
            p.x += 3.0;
        }
        let both = [square(FenceKind::KeepOut), east];
        let from = DVec3::new(3.5, -0.5, 5.0);
        let kept = keep(&both, from, DVec3::new(3.5, 0.5, 5.0), 0.1);
        assert!(both.iter().all(|f| !f.breached(kept)), "{kept}");
    }

    #[test]
    fn a_wall_is_the_distance_to_the_boundary_and_the_way_to_the_allowed_side() {
        for kind in [FenceKind::KeepOut, FenceKind::KeepIn] {
            let f = square(kind);
            for (x, y) in [
                (-0.7, 1.0),
                (1.0, 2.5),
                (3.9, 3.2),
                (5.0, 5.5),
                (2.0, -0.05),
            ] {
                let p = DVec3::new(x, y, 5.0);
                let (d, way) = f.wall(p).expect("in the band");
                let sd = f.signed_distance_xy(p.truncate());
                // Positive on the allowed side, by the distance to the boundary.
                let allowed = !f.breached(p);
                assert_eq!(d.abs(), sd.abs(), "{kind:?} {p}");
                assert_eq!(d > 0.0, allowed, "{kind:?} {p}");
                // Along `way` the wall's distance grows at unit rate (finite difference).
                let h = 1e-6;
                let (ahead, _) = f.wall(p + (way * h).extend(0.0)).unwrap();
                assert!(((ahead - d) / h - 1.0).abs() < 1e-4, "{kind:?} {p}");
            }
            // Over a keep-out, or out of a keep-in's band: no wall in x–y.
            assert_eq!(f.wall(DVec3::new(1.0, 1.0, 11.0)), None);
        }
    }
}
