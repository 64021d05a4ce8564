//! The `[params]` table: the algorithm's constants, each defaulting to [`Params::default`].

use super::ScenarioError;
use super::raw::{RawCoordination, RawParams, RawPotential, RawPull, RawPullPush};
use super::validate::Check;
use crate::params::{Coordination, Params, PotentialKind, PullReading};

/// The longest `heartbeat_timeout`, `error_horizon` and `agreement_window`, iterations (about
/// three hours at the default rate of 10 Hz).
const MOST_SPAN: u64 = 100_000;

pub(super) fn validate_params(r: &RawParams, c: &Check) -> Result<Params, ScenarioError> {
    let d = Params::default();
    let pos = |key: &str, v: Option<f64>, default: f64| match v {
        Some(v) => c.positive(&format!("params.{key}"), v),
        None => Ok(default),
    };
    let count = |key: &str, v: Option<u64>, default: u64| match v {
        Some(v) => c.at_least_one(&format!("params.{key}"), v),
        None => Ok(default),
    };
    // The spans the consensus keeps a value for each iteration of (its windows), or adds to
    // one another and to the link's delay: bounded, so that neither memory nor a sum runs out.
    let span = |key: &str, v: Option<u64>, default: u64| {
        let v = count(key, v, default)?;
        if v > MOST_SPAN {
            return c.fail(
                format!("params.{key}"),
                format!("must be at most {MOST_SPAN} iterations, got {v}"),
            );
        }
        Ok(v)
    };
    let lambda = pos("lambda", r.lambda, d.lambda)?;
    let error_threshold = pos("error_threshold", r.error_threshold, d.error_threshold)?;
    if error_threshold >= 1.0 {
        return c.fail(
            "params.error_threshold",
            "is a fraction and must be below 1 (0.02 is 2 %)",
        );
    }
    let comm_range = match r.comm_range {
        Some(v) if v.is_nan() || v <= 0.0 => {
            return c.fail(
                "params.comm_range",
                format!("must be positive (inf for unlimited), got {v}"),
            );
        }
        Some(v) => v,
        None => d.comm_range,
    };
    let altitude = pos("altitude", r.altitude, d.altitude)?;
    let uav_radius = pos("uav_radius", r.uav_radius, d.uav_radius)?;
    if altitude <= 2.0 * uav_radius {
        return c.fail(
            "params.altitude",
            format!(
                "must be above two body radii ({}), got {altitude}",
                2.0 * uav_radius
            ),
        );
    }
    let max_iterations = count("max_iterations", r.max_iterations, d.max_iterations)?;
    let recovery_hold = count("recovery_hold", r.recovery_hold, d.recovery_hold)?;
    if recovery_hold > max_iterations {
        // A hold past the mission's end could never close a window (and each row's pending
        // record is sized by it).
        return c.fail(
            "params.recovery_hold",
            format!(
                "must be at most params.max_iterations ({max_iterations}), got {recovery_hold}"
            ),
        );
    }
    let params = Params {
        lambda,
        rho: pos("rho", r.rho, d.rho)?,
        c_r: pos("c_r", r.c_r, d.c_r)?,
        mu: pos("mu", r.mu, d.mu)?,
        epsilon_r: pos("epsilon_r", r.epsilon_r, d.epsilon_r)?,
        error_threshold,
        adaptive_step: r.adaptive_step.unwrap_or(d.adaptive_step),
        potential: match r.potential {
            None | Some(RawPotential::Newton) => PotentialKind::Newton,
            Some(RawPotential::Paper) => PotentialKind::Paper,
        },
        pull: match r.pull {
            None | Some(RawPull::Saturated) => PullReading::Saturated,
            Some(RawPull::PerTerm) => PullReading::PerTerm,
            Some(RawPull::UnitSum) => PullReading::UnitSum,
        },
        pull_push_switch: matches!(r.pull_push, Some(RawPullPush::Switch)),
        push_3d: r.push_3d.unwrap_or(d.push_3d),
        altitude,
        uav_radius,
        comm_range,
        heartbeat_timeout: span(
            "heartbeat_timeout",
            r.heartbeat_timeout,
            d.heartbeat_timeout,
        )?,
        max_iterations,
        max_step: pos("max_step", r.max_step, 3.0 * lambda)?,
        feedforward: r.feedforward.unwrap_or(d.feedforward),
        stall_iterations: count("stall_iterations", r.stall_iterations, d.stall_iterations)?,
        dt: pos("dt", r.dt, d.dt)?,
        recovery_hold,
        failsafe_hold: r.failsafe_hold.unwrap_or(d.failsafe_hold),
        failsafe_descent: pos("failsafe_descent", r.failsafe_descent, d.failsafe_descent)?,
        resilient: r.resilient.unwrap_or(d.resilient),
        resilient_f: r.resilient_f.unwrap_or(d.resilient_f),
        coordination: match r.coordination {
            None | Some(RawCoordination::Centralised) => Coordination::Centralised,
            Some(RawCoordination::Distributed) => Coordination::Distributed,
        },
        error_horizon: span("error_horizon", r.error_horizon, d.error_horizon)?,
        agreement_window: span("agreement_window", r.agreement_window, d.agreement_window)?,
    };
    if let Some((key, step)) = params.step_past_sensing() {
        let what = match key {
            "lambda" => "the leader's step",
            _ => "a member's largest step (3λ unless given)",
        };
        return c.fail(
            format!("params.{key}"),
            format!(
                "{what} is {step}, beyond the sensing range ε_r = {}: a member would move past \
                 what it senses in one iteration",
                params.epsilon_r
            ),
        );
    }
    Ok(params)
}
