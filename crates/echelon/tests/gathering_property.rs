//! Property: from any random spawn of 3–12 UAVs in a box, gathering converges to z* and the
//! formation shape forms, with no collision on the way.

use echelon::mission::Phase;
use echelon::{Mission, Scenario};
use proptest::prelude::*;

fn spawn_scenario(points: &[(f64, f64, f64)], shape: &str) -> Option<Scenario> {
    // Explicit positions: skip draws with two members closer than the spawn rule allows.
    for (a, p) in points.iter().enumerate() {
        for q in &points[a + 1..] {
            let d = ((p.0 - q.0).powi(2) + (p.1 - q.1).powi(2) + (p.2 - q.2).powi(2)).sqrt();
            if d < 0.5 {
                return None;
            }
        }
    }
    let positions: Vec<String> = points
        .iter()
        .map(|p| format!("[{}, {}, {}]", p.0, p.1, p.2))
        .collect();
    let text = format!(
        "name = \"prop\"\n[swarm]\ncount = {}\npositions = [{}]\n[formation]\nshape = \"{shape}\"\n[target]\nposition = [40.0, 30.0, 5.0]\n",
        points.len(),
        positions.join(", ")
    );
    Some(Scenario::from_toml_str(&text, "prop.toml").expect("valid"))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn gathering_converges_to_the_altitude_and_forms_the_shape_without_collision(
        points in prop::collection::vec((0.0f64..8.0, 0.0f64..8.0, 0.0f64..4.0), 3..=12),
        shape in prop::sample::select(vec!["auto", "polygon", "line", "wedge", "grid"]),
    ) {
        let Some(scenario) = spawn_scenario(&points, shape) else { return Ok(()) };
        let params = scenario.params.clone();
        let mut mission = Mission::new(scenario).unwrap();
        while mission.phase() == Phase::Gathering && mission.step() {}
        prop_assert_eq!(mission.phase(), Phase::Flight, "gathering ended: {:?}", mission.outcome());
        // The first flight step starts from the gathered state: run it out and inspect row t-1.
        let run = mission.run();
        let start = run.frames.iter().position(|f| f.phase == Phase::Flight).unwrap();
        let gathered = &run.frames[start - 1];
        for p in &gathered.positions {
            prop_assert!((p.z - params.altitude).abs() < 1e-3, "altitude {}", p.z);
        }
        prop_assert!(gathered.formation_error < params.error_threshold);
        let gathering_collisions = {
            let mut n = 0;
            for f in &run.frames[..start] {
                for (a, p) in f.positions.iter().enumerate() {
                    for q in &f.positions[a + 1..] {
                        n += usize::from((*p - *q).length() < 2.0 * params.uav_radius);
                    }
                }
            }
            n
        };
        prop_assert_eq!(gathering_collisions, 0);
        prop_assert_eq!(run.metrics.collisions, 0);
    }
}
