//! Validation: the raw file checked table by table into a [`Scenario`], or the first error.

use glam::{DVec2, DVec3};

use super::comm::validate_comm;
use super::faults::validate_faults;
use super::flocking::validate_flocking;
use super::formation::validate_formation;
use super::geofence::{check_task_points, validate_geofences};
use super::mission::{Field, validate_task};
use super::obstacles::validate_obstacle;
use super::params::validate_params;
use super::plan::{Start, validate_plan};
use super::raw::{RawPlanner, RawScenario, RawSpawnKind};
use super::vehicle::{validate_environment, validate_vehicle};
use super::{Algorithm, MAX_COUNT, Scenario, ScenarioError, Spawn};
use crate::formation::EXACT_MAX;
use crate::params::Coordination;
use crate::planner::PlannerKind;

/// The largest number a scenario may hold, in size (map units, or the unit of its key).
pub(super) const MAX_MAGNITUDE: f64 = 1e9;

/// Collects the context for error messages while validating.
pub(super) struct Check<'a> {
    pub(super) file: &'a str,
}

impl Check<'_> {
    pub(super) fn fail<T>(
        &self,
        key: impl Into<String>,
        reason: impl Into<String>,
    ) -> Result<T, ScenarioError> {
        Err(ScenarioError {
            file: self.file.to_string(),
            key: key.into(),
            reason: reason.into(),
        })
    }

    /// A finite number within [`MAX_MAGNITUDE`]: past that, lengths along a path (the
    /// planner's samples, a scan's lanes) no longer fit in any run, and their squares overflow.
    pub(super) fn finite(&self, key: &str, v: f64) -> Result<f64, ScenarioError> {
        if !v.is_finite() {
            self.fail(key, format!("must be a finite number, got {v}"))
        } else if v.abs() > MAX_MAGNITUDE {
            self.fail(
                key,
                format!("must be at most {MAX_MAGNITUDE:e} in size, got {v:e}"),
            )
        } else {
            Ok(v)
        }
    }

    pub(super) fn positive(&self, key: &str, v: f64) -> Result<f64, ScenarioError> {
        let v = self.finite(key, v)?;
        if v > 0.0 {
            Ok(v)
        } else {
            self.fail(key, format!("must be positive, got {v}"))
        }
    }

    pub(super) fn vec3(&self, key: &str, v: impl Into<[f64; 3]>) -> Result<DVec3, ScenarioError> {
        let v = v.into();
        for (k, x) in v.iter().enumerate() {
            self.finite(&format!("{key}[{k}]"), *x)?;
        }
        Ok(DVec3::from_array(v))
    }

    pub(super) fn vec2(&self, key: &str, v: impl Into<[f64; 2]>) -> Result<DVec2, ScenarioError> {
        let v = v.into();
        for (k, x) in v.iter().enumerate() {
            self.finite(&format!("{key}[{k}]"), *x)?;
        }
        Ok(DVec2::from_array(v))
    }

    pub(super) fn at_least_one(&self, key: &str, v: u64) -> Result<u64, ScenarioError> {
        if v >= 1 {
            Ok(v)
        } else {
            self.fail(key, "must be at least 1")
        }
    }
}

pub(super) fn validate(raw: RawScenario, c: &Check) -> Result<Scenario, ScenarioError> {
    if raw.name.trim().is_empty() {
        return c.fail("name", "must not be empty");
    }
    let params = validate_params(&raw.params, c)?;

    let mut obstacles = Vec::with_capacity(raw.obstacles.len());
    for (k, o) in raw.obstacles.iter().enumerate() {
        obstacles.push(validate_obstacle(o, &format!("obstacles[{k}]"), c)?);
    }

    let count = c.at_least_one("swarm.count", raw.swarm.count)? as usize;
    if count > MAX_COUNT {
        return c.fail(
            "swarm.count",
            format!("{count} members: at most {MAX_COUNT} are supported"),
        );
    }
    let spawn = match (&raw.swarm.spawn, &raw.swarm.positions) {
        (Some(_), Some(_)) => return c.fail("swarm", "give either spawn or positions, not both"),
        (None, None) => return c.fail("swarm", "needs spawn or positions"),
        (Some(s), None) => {
            let min = c.vec3("swarm.spawn.min", s.min)?;
            let max = c.vec3("swarm.spawn.max", s.max)?;
            if !min.cmple(max).all() {
                return c.fail("swarm.spawn", "min must not exceed max on any axis");
            }
            // The ground is z = 0: a UAV starts on it or above it.
            if min.z < 0.0 {
                return c.fail(
                    "swarm.spawn.min",
                    format!("is below the ground (z = {} < 0)", min.z),
                );
            }
            match s.kind {
                RawSpawnKind::RandomBox => Spawn::RandomBox { min, max },
            }
        }
        (None, Some(list)) => {
            if list.len() != count {
                return c.fail(
                    "swarm.positions",
                    format!("has {} positions for count = {count}", list.len()),
                );
            }
            let mut pts = Vec::with_capacity(count);
            for (k, p) in list.iter().enumerate() {
                let key = format!("swarm.positions[{k}]");
                let p = c.vec3(&key, *p)?;
                if p.z < 0.0 {
                    return c.fail(key, format!("is below the ground (z = {} < 0)", p.z));
                }
                if let Some(i) = obstacles
                    .iter()
                    .position(|o| o.signed_distance(p) < params.uav_radius)
                {
                    return c.fail(
                        key,
                        format!("is inside obstacles[{i}] (or within a body radius of it)"),
                    );
                }
                if let Some(j) = pts
                    .iter()
                    .position(|q: &DVec3| (p - *q).length() < 2.0 * params.uav_radius)
                {
                    return c.fail(
                        key,
                        format!("collides with swarm.positions[{j}] at the start"),
                    );
                }
                pts.push(p);
            }
            Spawn::Positions(pts)
        }
    };
    let leader = match raw.swarm.leader {
        Some(l) if l as usize >= count => {
            return c.fail(
                "swarm.leader",
                format!("names UAV {l}, but there are {count} (0-based)"),
            );
        }
        l => l.map(|l| l as usize),
    };

    if params.coordination == Coordination::Distributed && count > EXACT_MAX {
        return c.fail(
            "params.coordination",
            format!(
                "\"distributed\" is built for swarms of up to {EXACT_MAX} (one formation, a \
                 complete graph of slots), got {count}"
            ),
        );
    }

    // W-MSR needs n ≥ 3f + 1 to bound f Byzantine members in a complete graph (its
    // (f+1, f+1)-robustness, LeBlanc et al. 2013); fewer, and the liars can outvote.
    let f = params.resilient_f as usize;
    if params.resilient && 3 * f + 1 > count {
        return c.fail(
            "params.resilient_f",
            format!(
                "tolerating {f} Byzantine members takes at least {} UAVs (3f + 1), but \
                 swarm.count is {count}: at most {} here",
                3 * f + 1,
                (count - 1) / 3
            ),
        );
    }

    let algorithm = raw.algorithm.unwrap_or(Algorithm::Vlt);
    let flocking = validate_flocking(&raw.flocking, c)?;
    let (spacing, shape, subswarms) =
        validate_formation(&raw.formation, algorithm, count, &params, c)?;

    let geofences = validate_geofences(&raw.geofence, c)?;
    let field = Field {
        obstacles: &obstacles,
        fences: &geofences,
        params: &params,
        shape: &shape,
        spacing,
        count,
    };
    let (task, target, tolerance) =
        validate_task(raw.target.as_ref(), raw.mission.as_ref(), &field, c)?;
    check_task_points(&geofences, &task, c)?;
    let start = Start {
        obstacles: &obstacles,
        fences: &geofences,
        params: &params,
        algorithm,
        count,
        shape: &shape,
        spacing,
        task: &task,
    };
    let plan = validate_plan(&raw.plan, &start, c)?;

    let faults = validate_faults(&raw.faults, count, c)?;
    let vehicle = validate_vehicle(&raw.vehicle, params.dt, c)?;
    let environment = validate_environment(&raw.environment, &vehicle, &faults, c)?;

    let scenario = Scenario {
        name: raw.name,
        seed: raw.seed.unwrap_or(0),
        algorithm,
        params,
        count,
        spawn,
        leader,
        shape,
        spacing,
        subswarms,
        target,
        tolerance,
        task,
        geofences,
        obstacles,
        faults,
        plan,
        flocking,
        vehicle,
        environment,
        comm: validate_comm(&raw.comm, count, c)?,
        planner: match raw.tracking.planner {
            Some(RawPlanner::Straight) => PlannerKind::Straight,
            Some(RawPlanner::Astar) => PlannerKind::Astar,
            None | Some(RawPlanner::Auto) => PlannerKind::Auto,
        },
        origin: c.file.to_string(),
        source: String::new(),
    };
    scenario.check_flocking()?;
    Ok(scenario)
}
