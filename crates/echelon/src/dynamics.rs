//! Member dynamics (SPEC 1, Eq. 1).
//!
//! The controller produces a displacement per iteration; a dynamics model turns it into the next
//! position. The single integrator is the paper's reference and the default; richer models
//! (double integrator, rate-limited quadrotor) go behind the same trait.

use glam::DVec3;

/// A discrete-time motion model.
pub trait Dynamics: std::fmt::Debug + Send + Sync {
    /// The position after one iteration under control input `u`.
    fn integrate(&self, x: DVec3, u: DVec3) -> DVec3;
}

/// Eq. 1: `x_i(t+1) = x_i(t) + u_i(t)`.
#[derive(Clone, Copy, Debug, Default)]
pub struct SingleIntegrator;

impl Dynamics for SingleIntegrator {
    fn integrate(&self, x: DVec3, u: DVec3) -> DVec3 {
        x + u
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn single_integrator_adds_the_input() {
        let x = DVec3::new(1.0, 2.0, 3.0);
        let u = DVec3::new(0.1, -0.2, 0.05);
        assert_eq!(SingleIntegrator.integrate(x, u), x + u);
    }
}
