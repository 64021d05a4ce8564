//! `[[geofence]]`: keep-out and keep-in zones, each a simple polygon between a floor and a
//! ceiling, checked; and what may not be in them: the target, the task's waypoints and path.

use serde::Deserialize;

use super::raw::Exactly;

use super::ScenarioError;
use super::validate::Check;
use crate::geofence::{FenceKind, Geofence};
use crate::task::scan::{crossing_edges, doubled_area};
use crate::task::{Task, TaskKind};

#[derive(Deserialize, Clone, Copy)]
#[serde(rename_all = "snake_case")]
pub(super) enum RawFenceKind {
    KeepOut,
    KeepIn,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawGeofence {
    kind: RawFenceKind,
    polygon: Vec<Exactly<2>>,
    floor: Option<f64>,
    ceiling: Option<f64>,
}

/// Every fence checked: at least three vertices, finite, simple, with an area; floor below
/// ceiling (default 0 and no ceiling).
pub(super) fn validate_geofences(
    raw: &[RawGeofence],
    c: &Check,
) -> Result<Vec<Geofence>, ScenarioError> {
    let mut out = Vec::with_capacity(raw.len());
    for (k, f) in raw.iter().enumerate() {
        let key = |part: &str| format!("geofence[{k}].{part}");
        if f.polygon.len() < 3 {
            return c.fail(
                key("polygon"),
                format!(
                    "lists {} vertices, a polygon needs at least 3",
                    f.polygon.len()
                ),
            );
        }
        let mut polygon = Vec::with_capacity(f.polygon.len());
        for (i, &v) in f.polygon.iter().enumerate() {
            polygon.push(c.vec2(&format!("{}[{i}]", key("polygon")), v)?);
        }
        if let Some((i, j)) = crossing_edges(&polygon) {
            return c.fail(
                key("polygon"),
                format!("intersects itself: edges {i} and {j} meet"),
            );
        }
        if doubled_area(&polygon).abs() <= 1e-12 {
            return c.fail(key("polygon"), "has no area (its vertices are on one line)");
        }
        let floor = c.finite(&key("floor"), f.floor.unwrap_or(0.0))?;
        let ceiling = f.ceiling.unwrap_or(f64::INFINITY);
        if ceiling.is_nan() || ceiling <= floor {
            return c.fail(
                key("ceiling"),
                format!("must be above the floor ({floor}), got {ceiling}"),
            );
        }
        out.push(Geofence {
            kind: match f.kind {
                RawFenceKind::KeepOut => FenceKind::KeepOut,
                RawFenceKind::KeepIn => FenceKind::KeepIn,
            },
            polygon,
            floor,
            ceiling,
        });
    }
    Ok(out)
}

/// The points the swarm must reach (the target, the waypoints, a pursuit's path) must not
/// breach a fence. A scan's lanes are planned round the fences instead (and its points the
/// planner cannot reach are skipped in flight), unless there is no lane point the formation
/// can reach (see `validate_scan`).
pub(super) fn check_task_points(
    fences: &[Geofence],
    task: &Task,
    c: &Check,
) -> Result<(), ScenarioError> {
    // (A scan's lane points are checked against the fences where its lanes are laid.)
    if task.kind == TaskKind::Scan {
        return Ok(());
    }
    let key = |k: usize| match task.kind {
        TaskKind::Goto => "target.position".to_string(),
        TaskKind::Pursue => format!("mission.path[{k}]"),
        _ => format!("mission.waypoints[{k}]"),
    };
    for (k, &p) in task.waypoints.iter().enumerate() {
        if let Some(i) = fences.iter().position(|f| f.breached(p)) {
            let f = &fences[i];
            let message = match f.kind {
                FenceKind::KeepOut => format!("is inside keep-out geofence[{i}]"),
                FenceKind::KeepIn => {
                    // Its footprint may hold the point while its band does not: say which.
                    let why = if p.z < f.floor {
                        format!("below its floor, {}", f.floor)
                    } else if p.z > f.ceiling {
                        format!("above its ceiling, {}", f.ceiling)
                    } else {
                        "outside its polygon".to_string()
                    };
                    format!("is outside keep-in geofence[{i}] ({why})")
                }
            };
            return c.fail(key(k), message);
        }
    }
    Ok(())
}
