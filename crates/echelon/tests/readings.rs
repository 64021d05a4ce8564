//! The paper's readings as options (`params.pull`, `params.pull_push`, `params.push_3d`): each
//! changes the flight as the README's ablation says, and a bad value is refused by key.

use echelon::builtin::builtin;
use echelon::{Mission, Run, Scenario};

fn with_params(name: &str, params: &str) -> Result<Scenario, echelon::ScenarioError> {
    let base = builtin(name).unwrap().unwrap();
    Scenario::from_toml_str(&format!("{}\n[params]\n{params}\n", base.source), "r.toml")
}

fn fly(name: &str, params: &str, seed: u64) -> Run {
    let s = with_params(name, params).unwrap().with_seed(seed).unwrap();
    Mission::new(s).unwrap().run()
}

#[test]
fn the_plain_sum_of_unit_steps_never_settles_and_the_per_term_saturation_crawls() {
    for seed in 0..3 {
        let default = fly("paper-5uav", "", seed);
        assert!(default.metrics.success);
        let unit = fly("paper-5uav", "pull = \"unit_sum\"", seed);
        assert!(!unit.metrics.success);
        assert!(
            unit.outcome.reason.contains("gathering stalled"),
            "{}",
            unit.outcome.reason
        );
        let per_term = fly("paper-5uav", "pull = \"per_term\"", seed);
        assert!(per_term.metrics.success);
        let g = |r: &Run| r.metrics.phases.gathering.iterations;
        assert!(
            g(&per_term) > g(&default),
            "seed {seed}: {} vs {}",
            g(&per_term),
            g(&default)
        );
    }
}

#[test]
fn the_switch_and_the_flat_push_fly_the_three_down_mission() {
    for params in ["pull_push = \"switch\"", "push_3d = false"] {
        let run = fly("field-6uav-3down", params, 7);
        assert!(run.metrics.success, "{params}: {}", run.outcome.reason);
        assert_eq!(run.metrics.collisions, 0);
        let default = fly("field-6uav-3down", "", 7);
        assert_ne!(run.frames, default.frames, "{params} changed nothing");
    }
}

#[test]
fn four_survivors_take_the_paper_s_centred_triangle_when_asked() {
    let base = builtin("field-6uav-2down").unwrap().unwrap();
    let text = base.source.replace(
        "shape = \"auto\"",
        "shape = \"auto\"\nfour = \"centred-triangle\"",
    );
    let s = Scenario::from_toml_str(&text, "four.toml").unwrap();
    let run = Mission::new(s).unwrap().run();
    assert!(run.metrics.success, "{}", run.outcome.reason);
    let last_shape = |r: &Run| {
        r.events
            .iter()
            .rev()
            .find(|e| e.kind == echelon::record::EventKind::Reformation)
            .unwrap()
            .detail
            .to_string()
    };
    let last = last_shape(&run);
    assert!(last.starts_with("shape=centred triangle"), "{last}");
    let last = last_shape(&Mission::new(base).unwrap().run());
    assert!(last.starts_with("shape=square"), "the default: {last}");
}

#[test]
fn bad_readings_are_refused_by_key() {
    for (params, key) in [
        ("pull = \"sum\"", "params.pull"),
        ("pull_push = \"either\"", "params.pull_push"),
        ("push_3d = 1", "params.push_3d"),
    ] {
        let e = with_params("paper-5uav", params).unwrap_err();
        assert!(e.key.starts_with(key), "{params}: {e}");
    }
}
