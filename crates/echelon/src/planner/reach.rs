//! Where an obstacle can fail the clearance: a bound in the x–y plane that lets the grid and the
//! segment test skip the exact test far from the obstacle, and only there.
//!
//! `clearance(o, p, h, ε) = inflated_distance(p, h) − ε`. For every shape the grown distance
//! is at least the cross-section's own: the box's and the cylinder's are extruded (the
//! extrusion is never below its cross-section term) and the sphere's is the length of a vector
//! with `max(ρ − h, 0)` in it. So `clearance < 0` needs the point's horizontal signed distance
//! to the footprint (rectangle or disc) below `h + ε`: the point lies in the footprint grown by
//! `h + ε`, a rectangle with rounded corners (a disc for a disc). That holds at any altitude.
//!
//! Both the clearance and the distance to that region are 1-Lipschitz (each composes
//! distances), which is what lets the segment test skip samples near one it has measured.

use glam::DVec2;

use crate::world::Obstacle;

/// Numbers below this in size square without overflow: the bounds are only used with them.
pub(super) const MODEST: f64 = 1e100;

/// Whether `v` is finite and below [`MODEST`] in size.
pub(super) fn modest(v: f64) -> bool {
    v.abs() < MODEST
}

/// A rounded rectangle in the x–y plane: the points within `round` of the rectangle `centre ±
/// half` (a disc when `half` is zero).
#[derive(Clone, Copy, Debug)]
pub(super) struct Reach {
    pub centre: DVec2,
    pub half: DVec2,
    pub round: f64,
    /// The sum of the sizes of every number that went into it and into the clearance.
    size: f64,
}

impl Reach {
    /// The region outside which `clearance(o, ·, radius, epsilon_r)` is not negative (nor NaN),
    /// for `grow = radius + epsilon_r`. `None` when a number of the obstacle or the region is
    /// not [`modest`] (the clearance may then be NaN anywhere): the caller tests everywhere, as
    /// the brute force did.
    pub fn new(o: &Obstacle, grow: f64) -> Option<Reach> {
        let (centre, half, round, z) = match *o {
            Obstacle::Sphere { center, radius } => {
                (center.truncate(), DVec2::ZERO, radius, center.z)
            }
            Obstacle::Cylinder {
                base,
                radius,
                height,
            } => (base, DVec2::ZERO, radius, height),
            Obstacle::Box { min, max } => (
                0.5 * (min + max).truncate(),
                0.5 * (max - min).truncate(),
                0.0,
                min.z.abs() + max.z.abs(),
            ),
        };
        // A sum, not a maximum: a NaN anywhere makes it NaN.
        let size = centre.abs().element_sum()
            + half.abs().element_sum()
            + round.abs()
            + grow.abs()
            + z.abs();
        modest(size).then_some(Reach {
            centre,
            half,
            round: round + grow,
            size,
        })
    }

    /// A relative 1e-6 of every number in the region and of `scale` (the size of the
    /// coordinates it is compared with): far more than any rounding in the bound, in the
    /// clearance or in the points it is asked about.
    pub fn rounding(&self, scale: f64) -> f64 {
        1e-6 * (1.0 + scale + self.size)
    }

    /// The region grown by `slack` all round.
    pub fn grown(self, slack: f64) -> Reach {
        Reach {
            round: self.round + slack,
            ..self
        }
    }

    /// The x–y box round the region, (min, max).
    pub fn bounds(&self) -> (DVec2, DVec2) {
        let extent = self.half + DVec2::splat(self.round);
        (self.centre - extent, self.centre + extent)
    }

    /// On the row at `y`, how far from the centre in x the region reaches (`None`: not at all).
    pub fn half_width(&self, y: f64) -> Option<f64> {
        let ey = (y - self.centre.y).abs() - self.half.y;
        if ey.is_nan() || ey >= self.round {
            None
        } else if ey <= 0.0 {
            Some(self.half.x + self.round)
        } else {
            Some(self.half.x + (self.round * self.round - ey * ey).sqrt())
        }
    }

    /// The signed distance from `p` to the region: positive outside, and then every point
    /// nearer to `p` than that is outside too.
    pub fn distance(&self, p: DVec2) -> f64 {
        let e = (p - self.centre).abs() - self.half;
        e.max(DVec2::ZERO).length() + e.max_element().min(0.0) - self.round
    }
}
