//! The `[target]` and `[mission]` tables: where the swarm flies. A lone `[target]` is the
//! paper's `goto`; `[mission]` gives waypoints to pass in order or to patrol, or an area to
//! scan (SPEC 5).

use glam::DVec3;
use serde::Deserialize;

use super::raw::Exactly;

use super::ScenarioError;
use super::raw::RawTarget;
use super::validate::Check;
use crate::formation::ShapeKind;
use crate::params::Params;
use crate::task::{Task, TaskKind};
use crate::world::Obstacle;

#[derive(Deserialize, Clone, Copy, PartialEq)]
#[serde(rename_all = "snake_case")]
pub(super) enum RawTaskKind {
    Goto,
    Waypoints,
    Patrol,
    Scan,
    Pursue,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawMission {
    pub(super) task: RawTaskKind,
    pub(super) waypoints: Option<Vec<Exactly<3>>>,
    pub(super) tolerance: Option<f64>,
    pub(super) hold: Option<u64>,
    pub(super) until: Option<u64>,
    pub(super) area: Option<Vec<Exactly<2>>>,
    pub(super) footprint: Option<f64>,
    pub(super) overlap: Option<f64>,
    pub(super) cell: Option<f64>,
    pub(super) path: Option<Vec<Exactly<3>>>,
    pub(super) speed: Option<f64>,
    pub(super) offset: Option<Exactly<3>>,
    #[serde(rename = "loop")]
    pub(super) looped: Option<bool>,
}

impl RawMission {
    /// The keys given, and the tasks that read each.
    fn given(&self) -> [(&'static str, bool, &'static [RawTaskKind]); 12] {
        use RawTaskKind::*;
        [
            ("waypoints", self.waypoints.is_some(), &[Waypoints, Patrol]),
            (
                "tolerance",
                self.tolerance.is_some(),
                &[Waypoints, Patrol, Scan, Pursue],
            ),
            ("hold", self.hold.is_some(), &[Waypoints, Patrol, Scan]),
            ("until", self.until.is_some(), &[Patrol, Pursue]),
            ("area", self.area.is_some(), &[Scan]),
            ("footprint", self.footprint.is_some(), &[Scan]),
            ("overlap", self.overlap.is_some(), &[Scan]),
            ("cell", self.cell.is_some(), &[Scan]),
            ("path", self.path.is_some(), &[Pursue]),
            ("speed", self.speed.is_some(), &[Pursue]),
            ("offset", self.offset.is_some(), &[Pursue]),
            ("loop", self.looped.is_some(), &[Pursue]),
        ]
    }

    /// The first key given that the task does not read, refused with the tasks that do.
    fn refuse_unread(&self, c: &Check) -> Result<(), ScenarioError> {
        let name = |k: &RawTaskKind| match k {
            RawTaskKind::Goto => "goto",
            RawTaskKind::Waypoints => "waypoints",
            RawTaskKind::Patrol => "patrol",
            RawTaskKind::Scan => "scan",
            RawTaskKind::Pursue => "pursue",
        };
        match self
            .given()
            .into_iter()
            .find(|(_, given, readers)| *given && !readers.contains(&self.task))
        {
            Some((key, _, readers)) => {
                let by: Vec<String> = readers.iter().map(|r| format!("\"{}\"", name(r))).collect();
                c.fail(
                    format!("mission.{key}"),
                    format!(
                        "is not read by task \"{}\" (only by {})",
                        name(&self.task),
                        by.join(", ")
                    ),
                )
            }
            None => Ok(()),
        }
    }
}

/// What a task is checked against: the rest of the validated scenario.
pub(super) struct Field<'a> {
    pub(super) obstacles: &'a [Obstacle],
    pub(super) fences: &'a [crate::geofence::Geofence],
    pub(super) params: &'a Params,
    pub(super) shape: &'a ShapeKind,
    pub(super) spacing: f64,
    pub(super) count: usize,
}

/// The task, the target (its last waypoint) and the tolerance, checked: every waypoint clear
/// of every obstacle by more than a body radius, a patrol's time limit before `max_iterations`;
/// a scan's area by [`super::scan::validate_scan`].
pub(super) fn validate_task(
    target: Option<&RawTarget>,
    mission: Option<&RawMission>,
    field: &Field,
    c: &Check,
) -> Result<(Task, DVec3, f64), ScenarioError> {
    let (obstacles, body) = (field.obstacles, field.params.uav_radius);
    let max_iterations = field.params.max_iterations;
    let clear =
        |key: &str, p: DVec3| match obstacles.iter().position(|o| o.signed_distance(p) <= body) {
            Some(i) => c.fail(
                key,
                format!("is inside obstacles[{i}] (or within a body radius of it)"),
            ),
            // The ground is z = 0: obstacles stand on it, and a vehicle that reaches it lands.
            None if p.z < 0.0 => c.fail(key, format!("is below the ground (z = {} < 0)", p.z)),
            None => Ok(p),
        };
    let goto = mission.is_none_or(|m| m.task == RawTaskKind::Goto);
    if let Some(m) = mission {
        m.refuse_unread(c)?;
        // A hold the mission cannot outlast never ends (and a huge one wrapped the clock).
        if let Some(h) = m.hold.filter(|&h| h >= max_iterations) {
            return c.fail(
                "mission.hold",
                format!("must be below params.max_iterations ({max_iterations}), got {h}"),
            );
        }
    }
    let (target, tolerance) = match (target, goto) {
        (Some(t), true) => (t.position, t.tolerance),
        (None, true) => {
            return c.fail(
                "target",
                "missing: give [target] (or [mission] with waypoints)",
            );
        }
        (Some(_), false) => {
            return c.fail(
                "target",
                "[mission] gives the waypoints (or the area), the last of which is the target: \
                 leave [target] out",
            );
        }
        (None, false) => {
            let m = mission.expect("not goto");
            let last = m.waypoints.as_ref().and_then(|w| w.last().copied());
            (last.unwrap_or_default(), m.tolerance)
        }
    };
    let Some(m) = mission.filter(|_| !goto) else {
        let target = clear("target.position", c.vec3("target.position", target)?)?;
        let tolerance = c.positive("target.tolerance", tolerance.unwrap_or(0.1))?;
        return Ok((Task::goto(target), target, tolerance));
    };
    let kind = match m.task {
        RawTaskKind::Waypoints => TaskKind::Waypoints,
        RawTaskKind::Scan => return super::scan::validate_scan(m, field, c),
        RawTaskKind::Pursue => return super::pursuit::validate_pursuit(m, field, c),
        _ => TaskKind::Patrol,
    };
    let Some(raw) = m.waypoints.as_ref() else {
        return c.fail("mission.waypoints", "missing: the points to pass, in order");
    };
    let fewest = if kind == TaskKind::Patrol { 2 } else { 1 };
    if raw.len() < fewest {
        return c.fail(
            "mission.waypoints",
            format!(
                "lists {}, but task \"{}\" needs at least {fewest}",
                raw.len(),
                kind.as_str()
            ),
        );
    }
    let mut waypoints = Vec::with_capacity(raw.len());
    for (k, &w) in raw.iter().enumerate() {
        let key = format!("mission.waypoints[{k}]");
        waypoints.push(clear(&key, c.vec3(&key, w)?)?);
    }
    let tolerance = c.positive("mission.tolerance", m.tolerance.unwrap_or(0.1))?;
    let until = match (kind, m.until) {
        (TaskKind::Patrol, None) => {
            return c.fail("mission.until", "missing: the iteration a patrol ends at");
        }
        (TaskKind::Patrol, Some(u)) if u == 0 || u >= max_iterations => {
            return c.fail(
                "mission.until",
                format!("must be from 1 to params.max_iterations − 1 ({max_iterations}), got {u}"),
            );
        }
        (_, until) => until,
    };
    let task = Task {
        kind,
        waypoints,
        hold: m.hold.unwrap_or(0),
        until,
        scan: None,
        pursuit: None,
    };
    Ok((task, DVec3::from_array(target.into()), tolerance))
}
