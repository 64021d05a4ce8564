//! The built-in scenarios (`scenarios/*.toml`), runnable by name.

use crate::scenario::{Scenario, ScenarioError};

/// (name, one-line description, TOML text).
pub const BUILTINS: &[(&str, &str, &str)] = &[
    (
        "paper-3uav-lt",
        "3 UAVs, leader tracking, through obstacles to a target 13 units away (Fig. 4, Table 2)",
        include_str!("../../../scenarios/paper-3uav-lt.toml"),
    ),
    (
        "paper-6uav-3down",
        "6 UAVs, VLT; UAVs 4-6 (1-based) crash after 8.5 units, the survivors re-form a triangle (Fig. 5a, Table 2)",
        include_str!("../../../scenarios/paper-6uav-3down.toml"),
    ),
    (
        "paper-6uav-2down",
        "6 UAVs, VLT; UAVs 4 and 6 crash after 10 units, the survivors re-form a centred triangle (Fig. 5b, Table 2)",
        include_str!("../../../scenarios/paper-6uav-2down.toml"),
    ),
    (
        "field-3uav-lt",
        "paper-3uav-lt across the whole field (27 units): the first reading, kept for its measurements",
        include_str!("../../../scenarios/field-3uav-lt.toml"),
    ),
    (
        "field-6uav-3down",
        "6 UAVs, VLT, 3 crash in flight across the whole field; the survivors re-form a triangle",
        include_str!("../../../scenarios/field-6uav-3down.toml"),
    ),
    (
        "field-6uav-2down",
        "6 UAVs, VLT, 2 crash in flight across the whole field; the survivors re-form a square",
        include_str!("../../../scenarios/field-6uav-2down.toml"),
    ),
    (
        "paper-5uav",
        "5 UAVs, VLT, the abstract's swarm",
        include_str!("../../../scenarios/paper-5uav.toml"),
    ),
    (
        "enormous-wall",
        "a wall 160 units long with one gap: the straight-line leader stalls, A* finds the gap",
        include_str!("../../../scenarios/enormous-wall.toml"),
    ),
    (
        "urban-canyon",
        "a grid of city blocks with built-over streets; the target across the city",
        include_str!("../../../scenarios/urban-canyon.toml"),
    ),
    (
        "narrow-gap",
        "a yard whose door is narrower than the formation: squeeze the spacing, restore inside",
        include_str!("../../../scenarios/narrow-gap.toml"),
    ),
    (
        "leader-loss",
        "6 UAVs; the LT leader crashes in flight: LT fails, VLT re-forms and arrives",
        include_str!("../../../scenarios/leader-loss.toml"),
    ),
    (
        "geofenced-city",
        "urban-canyon with a keep-out geofence over the street A* flew: the planner finds another way",
        include_str!("../../../scenarios/geofenced-city.toml"),
    ),
    (
        "waypoint-tour",
        "6 UAVs, VLT, through the paper's field by way of three waypoints; one crashes on the way",
        include_str!("../../../scenarios/waypoint-tour.toml"),
    ),
    (
        "scan-field",
        "6 UAVs scan a 60 x 40 field with obstacles in boustrophedon lanes; one crashes midway, the lanes close up",
        include_str!("../../../scenarios/scan-field.toml"),
    ),
    (
        "pursue-target",
        "6 UAVs intercept a target flying a loop at half their speed and escort it until iteration 3,000; one crashes",
        include_str!("../../../scenarios/pursue-target.toml"),
    ),
    (
        "patrol-route",
        "6 UAVs patrol a square route round a compound until iteration 2,400; one crashes",
        include_str!("../../../scenarios/patrol-route.toml"),
    ),
    (
        "timed-plan",
        "6 UAVs under a timed plan: a pop-up obstacle, a new shape and spacing, a new task; one crashes",
        include_str!("../../../scenarios/timed-plan.toml"),
    ),
];

/// Built-ins too large to fly fifty times in a test suite: each has its own test.
pub const LARGE_BUILTINS: &[(&str, &str, &str)] = &[(
    "swarm-10k",
    "10,000 UAVs in 625 subswarms gather, fly 150 units through 150 columns, lose 500",
    include_str!("../../../scenarios/swarm-10k.toml"),
)];

/// A built-in by name, validated.
pub fn builtin(name: &str) -> Option<Result<Scenario, ScenarioError>> {
    BUILTINS
        .iter()
        .chain(LARGE_BUILTINS)
        .find(|(n, _, _)| *n == name)
        .map(|(n, _, text)| Scenario::from_toml_str(text, &format!("scenarios/{n}.toml")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_builtin_validates_and_is_named_after_its_file() {
        for (name, _, _) in BUILTINS.iter().chain(LARGE_BUILTINS) {
            let s = builtin(name).unwrap().unwrap();
            assert_eq!(s.name, *name);
        }
        assert!(builtin("nope").is_none());
    }
}
