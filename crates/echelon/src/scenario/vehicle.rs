//! The `[vehicle]` and `[environment]` tables: the motion model, its airframe and limits, the
//! air and the members' navigation error.

use super::ScenarioError;
use super::raw::{RawEnvironment, RawModel, RawTurbulence, RawVehicle};
use super::validate::Check;
use crate::faults::{FaultKind, FaultSpec};
use crate::vehicle::{Airframe, Environment, Gains, Limits, MAX_INNER_STEPS, Model, Vehicle, wind};

/// The quadrotor's lowest inner rate: its rate loop and motor lag need steps well under 10 ms.
const QUADROTOR_MIN_RATE: f64 = 200.0;

/// The highest inner rate: 100 kHz is 10,000 inner steps an iteration at dt = 0.1 s.
const MAX_RATE: f64 = 100_000.0;

pub(super) fn validate_vehicle(
    r: &RawVehicle,
    dt: f64,
    c: &Check,
) -> Result<Vehicle, ScenarioError> {
    let kind = r.model.unwrap_or(RawModel::Point);
    let only = |key: &str, set: bool, model: RawModel, name: &str| {
        if set && kind != model {
            c.fail(
                format!("vehicle.{key}"),
                format!("only for model = \"{name}\""),
            )
        } else {
            Ok(())
        }
    };
    only(
        "airframe",
        r.airframe.is_some(),
        RawModel::Quadrotor,
        "quadrotor",
    )?;
    only(
        "max_accel",
        r.max_accel.is_some(),
        RawModel::DoubleIntegrator,
        "double_integrator",
    )?;
    if kind == RawModel::Point {
        let set = [
            ("inner_rate", r.inner_rate.is_some()),
            ("max_speed", r.max_speed.is_some()),
            ("leash", r.leash.is_some()),
        ];
        for (key, set) in set {
            if set {
                return c.fail(format!("vehicle.{key}"), "not for model = \"point\"");
            }
        }
    }
    let d = Vehicle::default();
    let inner_rate = c.positive("vehicle.inner_rate", r.inner_rate.unwrap_or(d.inner_rate))?;
    if inner_rate > MAX_RATE {
        return c.fail(
            "vehicle.inner_rate",
            format!("{inner_rate} Hz: at most {MAX_RATE} Hz"),
        );
    }
    // A physical model integrates inner_rate·dt steps an iteration, uninterruptibly.
    if kind != RawModel::Point && inner_rate * dt > MAX_INNER_STEPS {
        return c.fail(
            "vehicle.inner_rate",
            format!(
                "{inner_rate} Hz over params.dt = {dt} s is {:.3e} inner steps an iteration: at \
                 most {MAX_INNER_STEPS:.0} (a smaller dt or inner_rate)",
                inner_rate * dt
            ),
        );
    }
    if inner_rate * dt < 1.0 {
        return c.fail(
            "vehicle.inner_rate",
            format!("{inner_rate} Hz is less than one inner step per iteration (dt = {dt} s)"),
        );
    }
    let speed = r
        .max_speed
        .map(|v| c.positive("vehicle.max_speed", v))
        .transpose()?;
    let model = match kind {
        RawModel::Point => Model::Point,
        RawModel::DoubleIntegrator => {
            let d = Limits::default();
            Model::DoubleIntegrator(Limits {
                speed: speed.unwrap_or(d.speed),
                accel: r
                    .max_accel
                    .map_or(Ok(d.accel), |v| c.positive("vehicle.max_accel", v))?,
                ..d
            })
        }
        RawModel::Quadrotor => {
            if inner_rate < QUADROTOR_MIN_RATE {
                return c.fail(
                    "vehicle.inner_rate",
                    format!("a quadrotor needs at least {QUADROTOR_MIN_RATE} Hz, got {inner_rate}"),
                );
            }
            let name = r.airframe.as_deref().unwrap_or("crazyflie");
            let Some(frame) = Airframe::named(name) else {
                let known: Vec<_> = Airframe::ALL
                    .iter()
                    .map(|a| format!("{:?}", a.name))
                    .collect();
                return c.fail(
                    "vehicle.airframe",
                    format!(
                        "unknown airframe {name:?}, expected one of {}",
                        known.join(", ")
                    ),
                );
            };
            let d = Gains::default();
            Model::Quadrotor(
                frame,
                Gains {
                    speed_xy: speed.unwrap_or(d.speed_xy),
                    ..d
                },
            )
        }
    };
    let leash = match r.leash {
        Some(v) if !(v.is_finite() && v >= 0.0) => {
            return c.fail(
                "vehicle.leash",
                format!("must be a finite distance ≥ 0, got {v}"),
            );
        }
        v => v.unwrap_or(d.leash),
    };
    Ok(Vehicle {
        model,
        inner_rate,
        leash,
    })
}

pub(super) fn validate_environment(
    r: &RawEnvironment,
    vehicle: &Vehicle,
    faults: &[FaultSpec],
    c: &Check,
) -> Result<Environment, ScenarioError> {
    let quadrotor = matches!(vehicle.model, Model::Quadrotor(..));
    let deviation = |key: &str, v: Option<f64>| match v {
        Some(v) if !(v.is_finite() && v >= 0.0) => c.fail(
            format!("environment.{key}"),
            format!("must be a finite standard deviation ≥ 0, got {v}"),
        ),
        v => Ok(v.unwrap_or(0.0)),
    };
    let turbulence = match &r.turbulence {
        None => 0.0,
        Some(RawTurbulence::Named(n)) => match n.as_str() {
            "none" => 0.0,
            "light" => wind::LIGHT,
            "moderate" => wind::MODERATE,
            "severe" => wind::SEVERE,
            other => {
                return c.fail(
                    "environment.turbulence",
                    format!(
                        "unknown intensity {other:?}, expected \"none\", \"light\", \
                         \"moderate\", \"severe\" or W20 in m/s"
                    ),
                );
            }
        },
        Some(RawTurbulence::Speed(v)) => deviation("turbulence", Some(*v))?,
    };
    let env = Environment {
        wind: match r.wind {
            Some(w) => c.vec3("environment.wind", w)?,
            None => glam::DVec3::ZERO,
        },
        turbulence,
        turbulence_altitude: r
            .turbulence_altitude
            .map(|h| c.positive("environment.turbulence_altitude", h))
            .transpose()?,
        gps_sigma: deviation("gps_sigma", r.gps_sigma)?,
        gps_walk: deviation("gps_walk", r.gps_walk)?,
    };
    if r.turbulence_altitude.is_some() && !quadrotor {
        return c.fail(
            "environment.turbulence_altitude",
            format!(
                "sets where turbulence is felt: needs vehicle.model = \"quadrotor\", not {:?}",
                vehicle.model.as_str()
            ),
        );
    }
    if env.windy() && !quadrotor {
        // Name what moves the air: a zero wind beside turbulence is not the culprit.
        let key = if env.wind != glam::DVec3::ZERO {
            "wind"
        } else {
            "turbulence"
        };
        return c.fail(
            format!("environment.{key}"),
            format!(
                "the air acts on a body with drag: needs vehicle.model = \"quadrotor\", not \
                 {:?}",
                vehicle.model.as_str()
            ),
        );
    }
    let motor_loss = faults.iter().enumerate().find_map(|(k, f)| match f {
        FaultSpec::At(f) if f.kind == FaultKind::MotorLoss => Some(format!("faults[{k}].kind")),
        FaultSpec::Random { kind, .. } if *kind == FaultKind::MotorLoss => {
            Some(format!("faults[{k}].random.kind"))
        }
        _ => None,
    });
    if let Some(key) = motor_loss.filter(|_| !quadrotor) {
        return c.fail(key, "\"motor_loss\" needs vehicle.model = \"quadrotor\"");
    }
    Ok(env)
}
