//! Pull and push functions and their Newton steps (SPEC 4.3, Eqs. 8–21).
//!
//! Two readings of the paper's functions sit behind one trait: [`NewtonPotential`], the
//! well-posed default `F(x) = x − T`, and [`PaperPotential`], the literal Eqs. 13 and 15, whose
//! Jacobian is singular on the line `x₂ = T₂ − 1`. The push magnitude (Eq. 20) is shared.

use glam::{DVec2, DVec3};

/// Where the paper's Jacobian determinant `x₂ − T₂ + 1` is smaller than this, the Newton step is
/// not taken from Eq. 13/15: the caller falls back to the well-posed step and counts the event.
pub const SINGULAR_DETERMINANT: f64 = 1e-6;

/// The Newton step of a pull or push function hit its singularity.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Singular;

/// A reading of the pull (Eq. 13) and push (Eq. 15) functions in the x–y plane.
pub trait Potential: std::fmt::Debug + Send + Sync {
    /// Eq. 18: the Newton step `A = −[∇F]⁻¹ F` of the pull function toward target `t`.
    fn pull_step(&self, x: DVec2, t: DVec2) -> Result<DVec2, Singular>;
    /// Eq. 21: the push vector `R = +[∇F]⁻¹ F` of the push function away from point `o`.
    fn push_vector(&self, x: DVec2, o: DVec2) -> Result<DVec2, Singular>;
    /// The function itself, `F(x)` for target `t` (exposed for finite-difference tests).
    fn function(&self, x: DVec2, t: DVec2) -> DVec2;
}

/// The well-posed reading: `F(x) = x − T`, so `A = T − x` and `R = x − O`.
#[derive(Clone, Copy, Debug, Default)]
pub struct NewtonPotential;

impl Potential for NewtonPotential {
    fn pull_step(&self, x: DVec2, t: DVec2) -> Result<DVec2, Singular> {
        Ok(t - x)
    }
    fn push_vector(&self, x: DVec2, o: DVec2) -> Result<DVec2, Singular> {
        Ok(x - o)
    }
    fn function(&self, x: DVec2, t: DVec2) -> DVec2 {
        x - t
    }
}

/// The paper as printed, Eqs. 13/15: `F = [x₁x₂ − x₁T₂ + x₁ − T₁, x₂ − T₂]`.
/// Its Jacobian `[[x₂ − T₂ + 1, x₁], [0, 1]]` gives `−J⁻¹F = [(T₁ − x₁)/(x₂ − T₂ + 1), T₂ − x₂]`.
#[derive(Clone, Copy, Debug, Default)]
pub struct PaperPotential;

impl PaperPotential {
    fn inverse_jacobian_times_f(x: DVec2, t: DVec2) -> Result<DVec2, Singular> {
        let det = x.y - t.y + 1.0;
        if det.abs() < SINGULAR_DETERMINANT {
            return Err(Singular);
        }
        Ok(DVec2::new((x.x - t.x) / det, x.y - t.y))
    }
}

impl Potential for PaperPotential {
    fn pull_step(&self, x: DVec2, t: DVec2) -> Result<DVec2, Singular> {
        Self::inverse_jacobian_times_f(x, t).map(|v| -v)
    }
    fn push_vector(&self, x: DVec2, o: DVec2) -> Result<DVec2, Singular> {
        Self::inverse_jacobian_times_f(x, o)
    }
    fn function(&self, x: DVec2, t: DVec2) -> DVec2 {
        DVec2::new(x.x * x.y - x.x * t.y + x.x - t.x, x.y - t.y)
    }
}

/// The push profile of Eq. 20 with its coefficients.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PushProfile {
    /// C_r, push coefficient.
    pub c_r: f64,
    /// μ, push exponent.
    pub mu: f64,
    /// ε_r, the sensor radius where the push vanishes.
    pub epsilon_r: f64,
}

impl PushProfile {
    /// The profile `params` set (C_r, μ, ε_r).
    pub fn of(params: &crate::params::Params) -> PushProfile {
        PushProfile {
            c_r: params.c_r,
            mu: params.mu,
            epsilon_r: params.epsilon_r,
        }
    }

    /// `g(r) = 1 / ((1 + (r/C_r)^μ) · r²)`.
    pub fn g(&self, r: f64) -> f64 {
        // x^1 is x exactly: the default μ skips `powf`, a few per cent of a large swarm's step.
        let scaled = r / self.c_r;
        let power = if self.mu == 1.0 {
            scaled
        } else {
            scaled.powf(self.mu)
        };
        1.0 / ((1.0 + power) * r * r)
    }

    /// Eq. 20, SPEC reading: the push magnitude `g(r) − g(ε_r)`, zero at and beyond the sensor
    /// radius, steep as r → 0. `r` is floored at a micro-unit so a touching pair stays finite.
    pub fn magnitude(&self, r: f64) -> f64 {
        if r >= self.epsilon_r {
            return 0.0;
        }
        (self.g(r.max(1e-6)) - self.g(self.epsilon_r)).max(0.0)
    }

    /// The distance at which the push equals a full pull (magnitude 1): nearer, it overpowers
    /// any pull. Zero if it never gets that strong within ε_r. By bisection: the magnitude
    /// falls with r.
    pub fn balance(&self) -> f64 {
        let (mut lo, mut hi) = (0.0, self.epsilon_r);
        let strongest = self.magnitude(1e-6);
        if strongest.is_nan() || strongest < 1.0 {
            return 0.0;
        }
        for _ in 0..64 {
            let mid = 0.5 * (lo + hi);
            if self.magnitude(mid) >= 1.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        lo
    }

    /// The same profile vanishing at `cutoff` instead (when closer than ε_r): a formation
    /// neighbour is pushed only inside its desired distance d_ij, and for a push that does not
    /// jump there, from zero at d_ij (the same as SPEC 4.3 whenever d_ij ≥ ε_r).
    pub fn within(&self, cutoff: f64) -> PushProfile {
        PushProfile {
            epsilon_r: self.epsilon_r.min(cutoff),
            ..*self
        }
    }

    /// The 3-D push (Eqs. 19–21) on a member at `x` from a sensed point `o` (a UAV, or an
    /// obstacle's nearest surface point) at distance `r`, with geometric outward unit direction
    /// `away`. The x–y direction is the potential's push vector (the paper's reading bends it);
    /// the vertical share is geometric. Returns the push and whether the potential was singular.
    pub fn push<P: Potential + ?Sized>(
        &self,
        potential: &P,
        x: DVec3,
        o: DVec3,
        away: DVec3,
        r: f64,
    ) -> (DVec3, bool) {
        let magnitude = self.magnitude(r);
        if magnitude == 0.0 {
            return (DVec3::ZERO, false);
        }
        let (xy, singular) = match potential.push_vector(x.truncate(), o.truncate()) {
            Ok(v) => (v, false),
            Err(Singular) => (away.truncate(), true),
        };
        let dir = xy
            .try_normalize()
            .map(|d| (d * away.truncate().length()).extend(away.z))
            .unwrap_or(away);
        (dir.normalize_or(away) * magnitude, singular)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TABLE_1: PushProfile = PushProfile {
        c_r: 0.1,
        mu: 1.0,
        epsilon_r: 1.5,
    };

    /// Newton step from a central-difference Jacobian of F: the independent reference.
    fn finite_difference_newton(p: &dyn Potential, x: DVec2, t: DVec2) -> DVec2 {
        let h = 1e-6;
        let col = |e: DVec2| (p.function(x + e * h, t) - p.function(x - e * h, t)) / (2.0 * h);
        let (c0, c1) = (col(DVec2::X), col(DVec2::Y));
        let det = c0.x * c1.y - c1.x * c0.y;
        let f = p.function(x, t);
        // −J⁻¹F with J = [c0 c1].
        -DVec2::new(c1.y * f.x - c1.x * f.y, -c0.y * f.x + c0.x * f.y) / det
    }

    #[test]
    fn newton_step_equals_finite_difference_newton_step() {
        let mut s: u64 = 5;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64 * 8.0 - 4.0
        };
        for _ in 0..500 {
            let (x, t) = (DVec2::new(rnd(), rnd()), DVec2::new(rnd(), rnd()));
            for p in [&NewtonPotential as &dyn Potential, &PaperPotential] {
                let Ok(a) = p.pull_step(x, t) else { continue };
                if (x.y - t.y + 1.0).abs() < 0.05 {
                    continue; // too near the paper's singular line for a finite difference
                }
                let reference = finite_difference_newton(p, x, t);
                assert!(
                    (a - reference).length() < 1e-5 * (1.0 + a.length()),
                    "{p:?} {x} {t}: {a} vs {reference}"
                );
                // And the push vector is its negative (Eq. 21 has the opposite sign).
                assert!((p.push_vector(x, t).unwrap() + a).length() < 1e-12);
            }
        }
    }

    #[test]
    fn paper_potential_is_singular_on_its_line() {
        let t = DVec2::new(1.0, 2.0);
        assert_eq!(
            PaperPotential.pull_step(DVec2::new(0.3, 1.0), t),
            Err(Singular)
        );
        assert!(PaperPotential.pull_step(DVec2::new(0.3, 1.5), t).is_ok());
    }

    #[test]
    fn push_profile_matches_table_1_values() {
        // SPEC 4.3: with C_r = 0.1, μ = 1, ε_r = 1.5: 0.063 at r = 1.0, 0.64 at 0.5, 8.3 at 0.2.
        let profile = TABLE_1;
        for (r, expected) in [(1.0, 0.063), (0.5, 0.64), (0.2, 8.3)] {
            let got = profile.magnitude(r);
            assert!((got - expected).abs() <= 0.01 * expected, "r = {r}: {got}");
        }
        assert_eq!(profile.magnitude(1.5), 0.0);
        assert_eq!(profile.magnitude(2.0), 0.0);
        // Cut off at a desired distance under ε_r, it still starts from zero there.
        let close = profile.within(0.5);
        assert_eq!(close.magnitude(0.5), 0.0);
        assert!(close.magnitude(0.49) < 0.05 && close.magnitude(0.2) > 5.0);
        assert_eq!(profile.within(3.0), profile);
    }

    #[test]
    fn push_points_away_from_the_source() {
        let x = DVec3::new(1.0, 1.0, 5.0);
        let o = DVec3::new(0.5, 1.0, 5.0);
        let (v, singular) = TABLE_1.push(&NewtonPotential, x, o, DVec3::X, 0.5);
        assert!(!singular);
        assert!(v.x > 0.0 && v.y.abs() < 1e-12 && v.z.abs() < 1e-12);
        assert!((v.length() - TABLE_1.magnitude(0.5)).abs() < 1e-12);
    }

    #[test]
    fn the_balance_distance_is_where_the_push_equals_a_full_pull() {
        for profile in [TABLE_1, PushProfile { mu: 2.0, ..TABLE_1 }] {
            let b = profile.balance();
            assert!(b > 0.0 && b < profile.epsilon_r);
            assert!((profile.magnitude(b) - 1.0).abs() < 1e-9, "{b}");
            assert!(profile.magnitude(0.99 * b) > 1.0 && profile.magnitude(1.01 * b) < 1.0);
        }
        // A push that never gets that strong within ε_r has none.
        let weak = PushProfile {
            c_r: 1e-20,
            mu: 1.0,
            epsilon_r: 1.5,
        };
        assert!(weak.magnitude(1e-6) < 1.0);
        assert_eq!(weak.balance(), 0.0);
    }
}
