//! Geofences (`[[geofence]]`): keep-out and keep-in zones, each a vertical prism over a simple
//! polygon between a floor and a ceiling. The leader's planner keeps the formation's clearance
//! from them as from an obstacle (a keep-in's outside is the obstacle), so the members, in
//! their slots round it, stay where they may be; a member that is not anyway is a breach,
//! counted row by row in `metrics.json`. A fence is not a body: nothing collides with it.

use glam::{DVec2, DVec3};

use crate::task::scan::{inside, polygon_bounds};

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
        let p = &self.polygon;
        let d = (0..p.len())
            .map(|k| {
                let (a, b) = (p[k], p[(k + 1) % p.len()]);
                let t = ((q - a).dot(b - a) / (b - a).length_squared()).clamp(0.0, 1.0);
                (a + (b - a) * t - q).length()
            })
            .fold(f64::INFINITY, f64::min);
        if inside(p, q) { -d } else { d }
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

    /// The footprint's bounding box.
    pub fn bounds_xy(&self) -> (DVec2, DVec2) {
        polygon_bounds(&self.polygon)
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
}
