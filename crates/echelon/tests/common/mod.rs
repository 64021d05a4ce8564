//! What the core's integration tests share: asserting a rejection, flying a scenario text.

// Each test file compiles this module on its own and uses only part of it.
#![allow(dead_code)]

use echelon::{Algorithm, Mission, Run, Scenario, ScenarioError};

/// A valid reference file, which the rejection tests each break in one place.
pub const GOOD: &str = r#"
name = "good"
seed = 1
algorithm = "vlt"

[params]
lambda = 0.1

[swarm]
count = 3
spawn = { kind = "random_box", min = [0.0, 0.0, 0.0], max = [6.0, 6.0, 3.0] }

[formation]
shape = "auto"
spacing = 1.5

[target]
position = [24.0, 20.0, 5.0]
tolerance = 0.1

[[obstacles]]
kind = "cylinder"
base = [10.0, 9.0]
radius = 2.0
height = 12.0

[[obstacles]]
kind = "sphere"
center = [18.0, 14.0, 5.0]
radius = 1.0

[[faults]]
at = 600
uav = 2
kind = "crash"
"#;

/// The error for `text`, which must be rejected.
pub fn reject(text: &str) -> ScenarioError {
    match Scenario::from_toml_str(text, "bad.toml") {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e,
    }
}

/// The error names the file, the key, and a reason containing `why`.
pub fn assert_rejects(text: &str, key: &str, why: &str) {
    let e = reject(text);
    assert_eq!(e.file, "bad.toml");
    assert_eq!(e.key, key, "{e}");
    assert!(
        e.reason.contains(why),
        "reason {:?} lacks {why:?}",
        e.reason
    );
    let shown = e.to_string();
    assert!(
        shown.starts_with("bad.toml: ") && shown.contains(key),
        "{shown}"
    );
}

/// Flies the scenario `text` (which must be valid; `file` names it) to its end.
pub fn fly_toml(text: &str, file: &str) -> Run {
    let s = Scenario::from_toml_str(text, file).unwrap_or_else(|e| panic!("{e}"));
    Mission::new(s).unwrap().run()
}

/// Flies the scenario `text` under `algorithm` to its end.
pub fn fly_as(text: &str, file: &str, algorithm: Algorithm) -> Run {
    let mut s = Scenario::from_toml_str(text, file).unwrap_or_else(|e| panic!("{e}"));
    s.algorithm = algorithm;
    Mission::new(s).unwrap().run()
}

/// Four UAVs already in shape at z* over (0, 0), flying for (24, 0) across an open field, with
/// `extra` appended.
pub fn open_field(extra: &str) -> String {
    format!(
        r#"name = "open-field"
[swarm]
count = 4
positions = [[-0.75, -0.75, 5.0], [0.75, -0.75, 5.0], [0.75, 0.75, 5.0], [-0.75, 0.75, 5.0]]
[formation]
shape = "polygon"
[target]
position = [24.0, 0.0, 5.0]
{extra}"#
    )
}
