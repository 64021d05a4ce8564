//! Property: any scenario the validator accepts runs to a result (success or a reported
//! failure) without a panic, and nothing non-finite reaches an output file.

use echelon::output::{write_events, write_metrics, write_trajectory};
use echelon::{Mission, Scenario};
use proptest::prelude::*;

fn obstacle() -> impl Strategy<Value = String> {
    prop_oneof![
        (4.0f64..30.0, -5.0f64..20.0, 0.0f64..9.0, 0.3f64..4.0).prop_map(|(x, y, z, r)| format!(
            "kind = \"sphere\"\ncenter = [{x}, {y}, {z}]\nradius = {r}"
        )),
        (4.0f64..30.0, -5.0f64..20.0, 0.3f64..4.0, 0.5f64..15.0).prop_map(|(x, y, r, h)| format!(
            "kind = \"cylinder\"\nbase = [{x}, {y}]\nradius = {r}\nheight = {h}"
        )),
        (
            4.0f64..30.0,
            -5.0f64..20.0,
            0.0f64..4.0,
            0.5f64..8.0,
            0.5f64..8.0,
            0.5f64..12.0
        )
            .prop_map(|(x, y, z, w, d, h)| format!(
                "kind = \"box\"\nmin = [{x}, {y}, {z}]\nmax = [{}, {}, {}]",
                x + w,
                y + d,
                z + h
            )),
    ]
}

prop_compose! {
    fn scenario_text()(
        count in 1usize..9,
        algorithm in prop::sample::select(vec!["vlt", "lt"]),
        shape in prop::sample::select(vec!["auto", "polygon", "line", "wedge", "grid"]),
        lambda in 0.05f64..0.3,
        epsilon_r in 0.8f64..2.5,
        comm_range in prop::option::of(1.0f64..20.0),
        potential in prop::sample::select(vec!["newton", "paper"]),
        planner in prop::sample::select(vec!["straight", "astar", "auto"]),
        target in (10.0f64..40.0, -10.0f64..25.0, 1.0f64..9.0),
        obstacles in prop::collection::vec(obstacle(), 0..4),
        faults in prop::collection::vec((1u64..400, 0usize..9, prop::bool::ANY), 0..3),
        seed in 0u64..1000,
    ) -> String {
        let mut t = format!(
            "name = \"prop\"\nseed = {seed}\nalgorithm = \"{algorithm}\"\n[params]\nlambda = {lambda}\nepsilon_r = {epsilon_r}\n\
             potential = \"{potential}\"\nmax_iterations = 2500\nstall_iterations = 300\n"
        );
        if let Some(r) = comm_range {
            t.push_str(&format!("comm_range = {r}\n"));
        }
        t.push_str(&format!(
            "[tracking]\nplanner = \"{planner}\"\n[swarm]\ncount = {count}\n\
             spawn = {{ kind = \"random_box\", min = [0.0, 0.0, 0.0], max = [6.0, 6.0, 3.0] }}\n\
             [formation]\nshape = \"{shape}\"\n[target]\nposition = [{}, {}, {}]\n",
            target.0, target.1, target.2
        ));
        for o in obstacles {
            t.push_str(&format!("[[obstacles]]\n{o}\n"));
        }
        for (at, uav, crash) in faults {
            let kind = if crash { "crash" } else { "comm_loss" };
            t.push_str(&format!("[[faults]]\nat = {at}\nuav = {uav}\nkind = \"{kind}\"\n"));
        }
        t
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn any_accepted_scenario_runs_to_a_result_with_finite_outputs(text in scenario_text()) {
        // Many draws are rejected (a spawn or target inside an obstacle, a fault on a missing
        // UAV): that is the validator's job, and fine.
        let Ok(scenario) = Scenario::from_toml_str(&text, "prop.toml") else { return Ok(()) };
        let run = Mission::new(scenario).unwrap().run();
        prop_assert!(run.outcome.success || !run.outcome.reason.is_empty());
        let mut bytes = Vec::new();
        write_trajectory(&run, &mut bytes).unwrap();
        write_events(&run, &mut bytes).unwrap();
        write_metrics(&run, &mut bytes).unwrap();
        let text = String::from_utf8(bytes).unwrap();
        let non_finite = text
            .split(|c: char| c == ',' || c == '\n' || c.is_whitespace())
            .any(|token| matches!(token, "NaN" | "inf" | "-inf"));
        prop_assert!(!non_finite, "a non-finite number in the outputs");
    }
}
