//! The `[formation]` table: spacing, shape and the split of a large swarm into subswarms.

use std::collections::HashMap;

use glam::DVec2;

use super::raw::{RawFormation, RawFour, RawShape};
use super::validate::Check;
use super::{Algorithm, DEFAULT_SUBSWARM, ScenarioError};
use crate::control::SAFE_RADII;
use crate::formation::{EXACT_MAX, ShapeKind, Split, uses_subswarms};
use crate::params::Params;

/// The spacing (default ε_r), the shape and the subswarm split; `algorithm` decides whether
/// subswarms are allowed and their default size.
pub(super) fn validate_formation(
    raw: &RawFormation,
    algorithm: Algorithm,
    count: usize,
    params: &Params,
    c: &Check,
) -> Result<(f64, ShapeKind, Split), ScenarioError> {
    // Closer than the collision guard's safety distance, the guard holds members off their
    // slots, and in gathering they touched (0.21 with radius 0.1: 28 contacts). Closer than
    // contact (two body radii) and a step, a member that stops unforeseen (held by a
    // neighbour lost ahead of it) is run into within the step by the one behind, which
    // steered by the formation's step: 0.251 with radius and λ 0.1 came to 0.151 when a
    // member ahead went silent.
    let safe = SAFE_RADII * params.uav_radius;
    let (contact, step) = (2.0 * params.uav_radius, params.lambda);
    // Rounded to nine digits, so that 0.2 + 0.1 is 0.3 (a spacing of 0.3 is not refused).
    let least = (safe.max(contact + step) * 1e9).round() / 1e9;
    let spacing = match raw.spacing {
        Some(s) if c.positive("formation.spacing", s)? < least => {
            return c.fail(
                "formation.spacing",
                format!(
                    "{s} is below {least}, the larger of the collision guard's safety \
                     distance ({SAFE_RADII} body radii, {safe}), under which neighbours could \
                     not reach their slots, and contact plus a step (2 body radii + λ, \
                     {contact} + {step}), under which a member that stops unforeseen is run \
                     into within one step by the one behind it"
                ),
            );
        }
        Some(s) => s,
        None => params.epsilon_r,
    };
    let shape = match (raw.shape.unwrap_or(RawShape::Auto), &raw.offsets) {
        (RawShape::Custom, None) => {
            return c.fail("formation.offsets", "required for shape = \"custom\"");
        }
        (RawShape::Custom, Some(list)) => {
            if list.len() != count {
                return c.fail(
                    "formation.offsets",
                    format!("has {} offsets for count = {count}", list.len()),
                );
            }
            let mut offsets: Vec<DVec2> = Vec::with_capacity(list.len());
            // Offsets so far by cell of side the least spacing: a clash is with one of the 9
            // around.
            let side = least;
            let cell = |o: DVec2| ((o.x / side).floor() as i64, (o.y / side).floor() as i64);
            let mut seen: HashMap<(i64, i64), Vec<usize>> = HashMap::new();
            for (k, o) in list.iter().enumerate() {
                let key = format!("formation.offsets[{k}]");
                let o = c.vec2(&key, *o)?;
                let (cx, cy) = cell(o);
                let clash = (-1..=1)
                    .flat_map(|dx| (-1..=1).map(move |dy| (cx + dx, cy + dy)))
                    .filter_map(|at| seen.get(&at))
                    .flatten()
                    .copied()
                    .filter(|&j| (o - offsets[j]).length() < side)
                    .min();
                if let Some(j) = clash {
                    return c.fail(
                        key,
                        format!(
                            "is closer to formation.offsets[{j}] than {least}, the larger of \
                             the collision guard's safety distance ({SAFE_RADII} body radii, \
                             {safe}) and contact plus a step (2 body radii + λ)"
                        ),
                    );
                }
                seen.entry(cell(o)).or_default().push(k);
                offsets.push(o);
            }
            ShapeKind::Custom(offsets)
        }
        (_, Some(_)) => return c.fail("formation.offsets", "only for shape = \"custom\""),
        (RawShape::Rows, None) => match raw.rows {
            Some(r) if r >= 1 => ShapeKind::Rows(r as usize),
            Some(_) => return c.fail("formation.rows", "must be at least 1"),
            None => return c.fail("formation.rows", "required for shape = \"rows\""),
        },
        (RawShape::Auto, None) => match raw.four {
            Some(RawFour::CentredTriangle) => ShapeKind::AutoCentred,
            None | Some(RawFour::Square) => ShapeKind::Auto,
        },
        (RawShape::Polygon, None) => ShapeKind::Polygon,
        (RawShape::Line, None) => ShapeKind::Line,
        (RawShape::Wedge, None) => ShapeKind::Wedge,
        (RawShape::Grid, None) => ShapeKind::Grid,
        (RawShape::Rings, None) => ShapeKind::Rings,
        (RawShape::Filled, None) => ShapeKind::Filled,
    };

    if raw.four.is_some() && !matches!(shape, ShapeKind::Auto | ShapeKind::AutoCentred) {
        return c.fail("formation.four", "only for shape = \"auto\"");
    }
    if raw.rows.is_some() && !matches!(shape, ShapeKind::Rows(_)) {
        return c.fail("formation.rows", "only for shape = \"rows\"");
    }
    let subswarms = match (raw.subswarm, algorithm) {
        (Some(m), _) if m == 1 || m > EXACT_MAX as u64 => {
            return c.fail(
                "formation.subswarm",
                format!("{m}: must be 0 (one flat formation) or 2 to {EXACT_MAX}"),
            );
        }
        (Some(m), Algorithm::Lt | Algorithm::Flocking) if m > 0 => {
            return c.fail(
                "formation.subswarm",
                "only for algorithm = \"vlt\" (a subswarm follows a virtual leader)",
            );
        }
        (Some(m), _) => m as usize,
        (None, Algorithm::Lt | Algorithm::Flocking) => 0,
        (None, Algorithm::Vlt) => DEFAULT_SUBSWARM,
    };
    let subswarm_min = match raw.subswarm_min {
        Some(k) if k == 0 || k as usize > subswarms.max(1) => {
            return c.fail(
                "formation.subswarm_min",
                format!("{k}: must be 1 to formation.subswarm ({subswarms})"),
            );
        }
        Some(k) => k as usize,
        None => (subswarms / 4).max(1),
    };
    let split = Split {
        size: subswarms,
        min: subswarm_min,
        yields: false,
    };
    let yields = match raw.yields {
        Some(true) if !uses_subswarms(&shape, split, count) => {
            return c.fail(
                "formation.yield",
                "only for a swarm flown in subswarms (more than 64 members under VLT, formation.subswarm of 2 or more, a shape other than custom)",
            );
        }
        Some(y) => y,
        None => false,
    };
    Ok((spacing, shape, Split { yields, ..split }))
}
