//! The `[[plan]]` array: timed orders (see [`crate::task::plan`]). Each entry is checked as the
//! tables it stands for are (`mission` or `target` as `[mission]` and `[target]`, `formation`
//! as `[formation]`, `obstacles` as `[[obstacles]]`), against the world in force at its
//! iteration, and its errors name it: `plan[2].mission.waypoints[0]`.

use serde::Deserialize;

use super::formation::validate_formation;
use super::geofence::check_task_points;
use super::mission::{Field, RawMission, validate_task};
use super::obstacles::validate_obstacle;
use super::pursuit::segment_blocked;
use super::raw::{RawFormation, RawObstacle, RawTarget};
use super::validate::Check;
use super::{Algorithm, ScenarioError};
use crate::formation::ShapeKind;
use crate::geofence::Geofence;
use crate::params::Params;
use crate::task::plan::{Order, Retask, obstacles_at};
use crate::task::{Task, TaskKind};
use crate::world::Obstacle;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawPlan {
    pub(super) at: u64,
    pub(super) target: Option<RawTarget>,
    pub(super) mission: Option<RawMission>,
    pub(super) formation: Option<RawFormation>,
    #[serde(default)]
    pub(super) obstacles: Vec<RawObstacle>,
    #[serde(default)]
    pub(super) remove_obstacles: Vec<usize>,
}

/// What the plan starts from: the rest of the validated scenario.
pub(super) struct Start<'a> {
    pub(super) obstacles: &'a [Obstacle],
    pub(super) fences: &'a [Geofence],
    pub(super) params: &'a Params,
    pub(super) algorithm: Algorithm,
    pub(super) count: usize,
    pub(super) shape: &'a ShapeKind,
    pub(super) spacing: f64,
    pub(super) task: &'a Task,
}

/// An error of a table checked on its own, named inside entry `prefix`.
fn within<T>(prefix: &str, r: Result<T, ScenarioError>) -> Result<T, ScenarioError> {
    r.map_err(|mut e| {
        e.key = format!("{prefix}.{}", e.key);
        e
    })
}

/// The orders, in time order, each against the world its predecessors leave.
pub(super) fn validate_plan(
    raw: &[RawPlan],
    s: &Start,
    c: &Check,
) -> Result<Vec<Order>, ScenarioError> {
    let mut plan: Vec<Order> = Vec::with_capacity(raw.len());
    let (mut shape, mut spacing) = (s.shape.clone(), s.spacing);
    let mut task = s.task.clone();
    let mut defined = s.obstacles.len();
    for (k, r) in raw.iter().enumerate() {
        let prefix = format!("plan[{k}]");
        let max = s.params.max_iterations;
        match plan.last() {
            _ if r.at == 0 || r.at >= max => {
                return c.fail(
                    format!("{prefix}.at"),
                    format!(
                        "must be from 1 to params.max_iterations − 1 ({max}), got {}",
                        r.at
                    ),
                );
            }
            Some(before) if r.at <= before.at => {
                return c.fail(
                    format!("{prefix}.at"),
                    format!(
                        "{} is not later than plan[{}].at ({}): list the orders in time order",
                        r.at,
                        k - 1,
                        before.at
                    ),
                );
            }
            _ => {}
        }
        let changes = r.target.is_some()
            || r.mission.is_some()
            || r.formation.is_some()
            || !r.obstacles.is_empty()
            || !r.remove_obstacles.is_empty();
        if !changes {
            return c.fail(
                prefix,
                "changes nothing: give mission (or target), formation, obstacles or \
                 remove_obstacles",
            );
        }
        let formation = match &r.formation {
            Some(f) if f.subswarm.is_some() || f.subswarm_min.is_some() || f.yields.is_some() => {
                let key = if f.subswarm.is_some() {
                    "subswarm"
                } else if f.subswarm_min.is_some() {
                    "subswarm_min"
                } else {
                    "yield"
                };
                return c.fail(
                    format!("{prefix}.formation.{key}"),
                    "a swarm's split into subswarms is fixed for the mission",
                );
            }
            Some(f) => {
                let (sp, sh, _) = within(
                    &prefix,
                    validate_formation(f, s.algorithm, s.count, s.params, c),
                )?;
                if f.shape.is_some() {
                    shape = sh;
                }
                if f.spacing.is_some() {
                    spacing = sp;
                }
                Some((shape.clone(), spacing))
            }
            None => None,
        };
        let in_force: Vec<usize> = obstacles_at(s.obstacles, &plan, r.at)
            .iter()
            .map(|(n, _)| *n)
            .collect();
        for (j, &n) in r.remove_obstacles.iter().enumerate() {
            if !in_force.contains(&n) || r.remove_obstacles[..j].contains(&n) {
                let why = if n >= defined {
                    format!("obstacle {n} is not defined before this order ({defined} are)")
                } else {
                    format!(
                        "obstacle {n} is not in force at iteration {} (cleared before)",
                        r.at
                    )
                };
                return c.fail(format!("{prefix}.remove_obstacles[{j}]"), why);
            }
        }
        let mut add = Vec::with_capacity(r.obstacles.len());
        for (j, o) in r.obstacles.iter().enumerate() {
            add.push(validate_obstacle(
                o,
                &format!("{prefix}.obstacles[{j}]"),
                c,
            )?);
        }
        defined += add.len();
        plan.push(Order {
            at: r.at,
            task: None,
            formation,
            add,
            remove: r.remove_obstacles.clone(),
        });
        let world: Vec<Obstacle> = obstacles_at(s.obstacles, &plan, r.at)
            .into_iter()
            .map(|(_, o)| o)
            .collect();
        if r.target.is_some() || r.mission.is_some() {
            let field = Field {
                obstacles: &world,
                fences: s.fences,
                params: s.params,
                shape: &shape,
                spacing,
                count: s.count,
            };
            let (t, target, tolerance) = within(
                &prefix,
                validate_task(r.target.as_ref(), r.mission.as_ref(), &field, c),
            )?;
            within(&prefix, check_task_points(s.fences, &t, c))?;
            // A patrol's or a pursuit's `until` is a row of the mission: one an order gives
            // must come after the order (the task would have ended before it began).
            if let Some(until) = t.until.filter(|&u| u <= r.at) {
                return c.fail(
                    format!("{prefix}.mission.until"),
                    format!("must be after {prefix}.at ({}), got {until}", r.at),
                );
            }
            task = t.clone();
            plan.last_mut().expect("pushed").task = Some(Retask {
                task: t,
                target,
                tolerance,
            });
        }
        // A pop-up may not cover a point the task in force still has to reach.
        let order = plan.last().expect("pushed");
        if task.kind != TaskKind::Scan {
            let body = s.params.uav_radius;
            for (j, o) in order.add.iter().enumerate() {
                if let Some(p) = task
                    .waypoints
                    .iter()
                    .position(|&w| o.signed_distance(w) <= body)
                {
                    return c.fail(
                        format!("{prefix}.obstacles[{j}]"),
                        format!(
                            "covers point {p} of the {} task in force (or comes within a body \
                             radius of it)",
                            task.kind.as_str()
                        ),
                    );
                }
            }
        }
        // Nor the path of a target the task in force pursues.
        if let Some(pursuit) = &task.pursuit {
            let body = s.params.uav_radius;
            for (j, o) in order.add.iter().enumerate() {
                let one = std::slice::from_ref(o);
                let on_a_point = pursuit.path.iter().any(|&p| o.signed_distance(p) <= body);
                let on_a_leg = segment_blocked(&pursuit.path, pursuit.looped, one, body);
                if on_a_point || on_a_leg.is_some() {
                    return c.fail(
                        format!("{prefix}.obstacles[{j}]"),
                        "covers the path of the target the task in force pursues (or comes \
                         within a body radius of it)",
                    );
                }
            }
        }
    }
    Ok(plan)
}
