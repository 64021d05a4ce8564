//! Missions small enough to check a stage by hand.

use super::Mission;
use crate::scenario::Scenario;

/// Four UAVs on their square's slots round the virtual leader at (10, 10, 5) (side 1.5, a
/// vertex toward the target 20 units east), no obstacles; `extra` is appended to the file.
pub fn square(extra: &str) -> Mission {
    let slots = crate::formation::ShapeKind::Auto.slots(4, 1.5).offsets;
    let at: Vec<String> = slots
        .iter()
        .map(|o| format!("[{}, {}, 5.0]", 10.0 + o.x, 10.0 + o.y))
        .collect();
    let text = format!(
        "name = \"square\"\nseed = 1\n[swarm]\ncount = 4\npositions = [{}]\n\
         [formation]\nshape = \"auto\"\n[target]\nposition = [30.0, 10.0, 5.0]\n\
         tolerance = 0.1\n{extra}",
        at.join(", ")
    );
    Mission::new(Scenario::from_toml_str(&text, "square.toml").unwrap()).unwrap()
}
