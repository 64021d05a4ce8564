//! `[mission] task = "pursue"`: the target's path (each point and each segment clear of every
//! obstacle by more than a body radius), its speed (below λ: the leader must be able to catch
//! it), the escort's offset, whether the path loops, and the time limit.

use glam::DVec3;

use super::ScenarioError;
use super::mission::{Field, RawMission};
use super::validate::Check;
use crate::task::{Pursuit, Task, TaskKind};
use crate::world::Obstacle;

pub(super) fn validate_pursuit(
    m: &RawMission,
    field: &Field,
    c: &Check,
) -> Result<(Task, DVec3, f64), ScenarioError> {
    let Some(raw) = m.path.as_ref().filter(|p| !p.is_empty()) else {
        return c.fail("mission.path", "missing: the target's path, [[x, y, z], …]");
    };
    let (body, obstacles) = (field.params.uav_radius, field.obstacles);
    let blocked = |p: DVec3| obstacles.iter().position(|o| o.signed_distance(p) <= body);
    let mut path = Vec::with_capacity(raw.len());
    for (k, &p) in raw.iter().enumerate() {
        let key = format!("mission.path[{k}]");
        let p = c.vec3(&key, p)?;
        if let Some(i) = blocked(p) {
            return c.fail(
                key,
                format!("is inside obstacles[{i}] (or within a body radius of it)"),
            );
        }
        if p.z < 0.0 {
            return c.fail(key, format!("is below the ground (z = {} < 0)", p.z));
        }
        path.push(p);
    }
    let looped = m.looped.unwrap_or(false);
    if let Some((k, i, p)) = segment_blocked(&path, looped, obstacles, body) {
        return c.fail(
            format!("mission.path[{k}]"),
            format!(
                "its segment to point {} runs through obstacles[{i}] (at {:.2}, {:.2}, {:.2})",
                (k + 1) % path.len(),
                p.x,
                p.y,
                p.z
            ),
        );
    }
    let Some(speed) = m.speed else {
        return c.fail(
            "mission.speed",
            "missing: the target's speed, map units per iteration",
        );
    };
    let speed = c.positive("mission.speed", speed)?;
    let lambda = field.params.lambda;
    if speed >= lambda {
        return c.fail(
            "mission.speed",
            format!(
                "{speed} is not below params.lambda ({lambda}), the fastest the leader flies: it \
                 could not catch the target"
            ),
        );
    }
    let offset = c.vec3("mission.offset", m.offset.unwrap_or_default())?;
    // The swarm escorts the target's point plus the offset: that point flies the path too.
    if let Some((k, p)) = path.iter().enumerate().find(|(_, p)| p.z + offset.z < 0.0) {
        return c.fail(
            "mission.offset",
            format!(
                "puts the escort point below the ground at mission.path[{k}] (z = {} < 0)",
                p.z + offset.z
            ),
        );
    }
    let max_iterations = field.params.max_iterations;
    let until = match m.until {
        None => return c.fail("mission.until", "missing: the iteration the escort ends at"),
        Some(u) if u == 0 || u >= max_iterations => {
            return c.fail(
                "mission.until",
                format!("must be from 1 to params.max_iterations − 1 ({max_iterations}), got {u}"),
            );
        }
        Some(u) => u,
    };
    let tolerance = c.positive("mission.tolerance", m.tolerance.unwrap_or(0.25))?;
    let target = *path.last().expect("not empty");
    let task = Task {
        kind: TaskKind::Pursue,
        waypoints: path.clone(),
        hold: 0,
        until: Some(until),
        scan: None,
        pursuit: Some(Pursuit {
            path,
            speed,
            offset,
            looped,
        }),
    };
    Ok((task, target, tolerance))
}

/// The first segment of a target's `path` (closed if `looped`) that comes within `body` of one
/// of `obstacles`: the segment's first point, the obstacle and where. Sampled a tenth of a body
/// radius apart: the target flies through nothing.
pub(super) fn segment_blocked(
    path: &[DVec3],
    looped: bool,
    obstacles: &[Obstacle],
    body: f64,
) -> Option<(usize, usize, DVec3)> {
    let blocked = |p: DVec3| obstacles.iter().position(|o| o.signed_distance(p) <= body);
    let closing = usize::from(looped && path.len() > 1);
    (0..(path.len() + closing).saturating_sub(1)).find_map(|k| {
        let (a, b) = (path[k], path[(k + 1) % path.len()]);
        let samples = ((b - a).length() / (0.1 * body)).ceil().max(1.0) as usize;
        (0..=samples)
            .map(|s| a + (b - a) * (s as f64 / samples as f64))
            .find_map(|p| blocked(p).map(|i| (k, i, p)))
    })
}
