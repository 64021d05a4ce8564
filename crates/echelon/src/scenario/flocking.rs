//! The `[flocking]` table: the flocking baseline's constants (read by `algorithm = "flocking"`
//! alone, so that one file can fly every algorithm), and what the baseline is not built for.

use serde::Deserialize;

use super::validate::Check;
use super::{Algorithm, Scenario, ScenarioError};
use crate::flocking::Gains;
use crate::formation::EXACT_MAX;
use crate::params::Coordination;

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub(super) struct RawFlocking {
    a: Option<f64>,
    b: Option<f64>,
    h_alpha: Option<f64>,
    h_beta: Option<f64>,
    epsilon: Option<f64>,
    kappa: Option<f64>,
    obstacle_ratio: Option<f64>,
    c1_alpha: Option<f64>,
    c2_alpha: Option<f64>,
    c1_beta: Option<f64>,
    c2_beta: Option<f64>,
    c1_gamma: Option<f64>,
    c2_gamma: Option<f64>,
}

/// The gains, every key checked; a c2 left out is 2√c1 of its (possibly given) c1.
pub(super) fn validate_flocking(r: &RawFlocking, c: &Check) -> Result<Gains, ScenarioError> {
    let d = Gains::default();
    let positive = |key: &str, v: Option<f64>, default: f64| {
        c.positive(&format!("flocking.{key}"), v.unwrap_or(default))
    };
    let fraction = |key: &str, v: Option<f64>, default: f64| {
        let v = c.finite(&format!("flocking.{key}"), v.unwrap_or(default))?;
        if (0.0..1.0).contains(&v) {
            Ok(v)
        } else {
            c.fail(format!("flocking.{key}"), format!("{v}: must be in [0, 1)"))
        }
    };
    let (a, b) = (positive("a", r.a, d.a)?, positive("b", r.b, d.b)?);
    if a > b {
        return c.fail(
            "flocking.a",
            format!("{a}: must be at most b ({b}), 0 < a ≤ b"),
        );
    }
    let kappa = positive("kappa", r.kappa, d.kappa)?;
    if kappa <= 1.0 {
        return c.fail(
            "flocking.kappa",
            format!("{kappa}: must be above 1 (the range r = κ d beyond the spacing)"),
        );
    }
    let c1_alpha = positive("c1_alpha", r.c1_alpha, d.c1_alpha)?;
    let c1_beta = positive("c1_beta", r.c1_beta, d.c1_beta)?;
    let c1_gamma = positive("c1_gamma", r.c1_gamma, d.c1_gamma)?;
    Ok(Gains {
        a,
        b,
        h_alpha: fraction("h_alpha", r.h_alpha, d.h_alpha)?,
        h_beta: fraction("h_beta", r.h_beta, d.h_beta)?,
        epsilon: positive("epsilon", r.epsilon, d.epsilon)?,
        kappa,
        obstacle_ratio: positive("obstacle_ratio", r.obstacle_ratio, d.obstacle_ratio)?,
        c1_alpha,
        c2_alpha: positive("c2_alpha", r.c2_alpha, 2.0 * c1_alpha.sqrt())?,
        c1_beta,
        c2_beta: positive("c2_beta", r.c2_beta, 2.0 * c1_beta.sqrt())?,
        c1_gamma,
        c2_gamma: positive("c2_gamma", r.c2_gamma, 2.0 * c1_gamma.sqrt())?,
    })
}

impl Scenario {
    /// The lattice its flock keeps: the formation's spacing with the `[flocking]` constants.
    pub fn lattice(&self) -> crate::flocking::Lattice {
        crate::flocking::Lattice::new(self.spacing, self.flocking)
    }

    /// Under `algorithm = "flocking"`, what the baseline is not built for: coordination or trust
    /// beyond its own (each member acts on what it hears, with no shared E or estimates to
    /// agree on), and more members than one complete graph (its α-neighbours are drawn from
    /// every member heard). Checked at load, and again for a scenario changed in code.
    pub fn check_flocking(&self) -> Result<(), ScenarioError> {
        if self.algorithm != Algorithm::Flocking {
            return Ok(());
        }
        let c = Check { file: &self.origin };
        let not = "not for algorithm = \"flocking\"";
        if self.params.coordination == Coordination::Distributed {
            return c.fail("params.coordination", not);
        }
        if self.params.resilient {
            return c.fail("params.resilient", not);
        }
        if self.count > EXACT_MAX {
            return c.fail(
                "swarm.count",
                format!(
                    "\"flocking\" is built for swarms of up to {EXACT_MAX}, got {}",
                    self.count
                ),
            );
        }
        Ok(())
    }
}
