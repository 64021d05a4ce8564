//! The `[[obstacles]]` array: spheres, cylinders and boxes, each with exactly its own keys.

use super::ScenarioError;
use super::raw::{RawObstacle, RawObstacleKind};
use super::validate::Check;
use crate::world::Obstacle;

pub(super) fn validate_obstacle(
    o: &RawObstacle,
    key: &str,
    c: &Check,
) -> Result<Obstacle, ScenarioError> {
    let need = |field: &str, v: Option<f64>, kind: &str| match v {
        Some(v) => c.positive(&format!("{key}.{field}"), v),
        None => c.fail(format!("{key}.{field}"), format!("missing for a {kind}")),
    };
    let refuse = |fields: &[(&str, bool)], kind: &str| -> Result<(), ScenarioError> {
        match fields.iter().find(|(_, present)| *present) {
            Some((f, _)) => c.fail(format!("{key}.{f}"), format!("is not a key of a {kind}")),
            None => Ok(()),
        }
    };
    match o.kind {
        RawObstacleKind::Sphere => {
            refuse(
                &[
                    ("base", o.base.is_some()),
                    ("height", o.height.is_some()),
                    ("min", o.min.is_some()),
                    ("max", o.max.is_some()),
                ],
                "sphere",
            )?;
            let Some(center) = o.center else {
                return c.fail(format!("{key}.center"), "missing for a sphere");
            };
            Ok(Obstacle::Sphere {
                center: c.vec3(&format!("{key}.center"), center)?,
                radius: need("radius", o.radius, "sphere")?,
            })
        }
        RawObstacleKind::Cylinder => {
            refuse(
                &[
                    ("center", o.center.is_some()),
                    ("min", o.min.is_some()),
                    ("max", o.max.is_some()),
                ],
                "cylinder",
            )?;
            let Some(base) = o.base else {
                return c.fail(format!("{key}.base"), "missing for a cylinder");
            };
            Ok(Obstacle::Cylinder {
                base: c.vec2(&format!("{key}.base"), base)?,
                radius: need("radius", o.radius, "cylinder")?,
                height: need("height", o.height, "cylinder")?,
            })
        }
        RawObstacleKind::Box => {
            refuse(
                &[
                    ("center", o.center.is_some()),
                    ("radius", o.radius.is_some()),
                    ("base", o.base.is_some()),
                    ("height", o.height.is_some()),
                ],
                "box",
            )?;
            let (Some(min), Some(max)) = (o.min, o.max) else {
                return c.fail(key, "a box needs min and max");
            };
            let (min, max) = (
                c.vec3(&format!("{key}.min"), min)?,
                c.vec3(&format!("{key}.max"), max)?,
            );
            if !min.cmplt(max).all() {
                return c.fail(
                    format!("{key}.max"),
                    "must exceed min on every axis (a box needs a positive size)",
                );
            }
            Ok(Obstacle::Box { min, max })
        }
    }
}
