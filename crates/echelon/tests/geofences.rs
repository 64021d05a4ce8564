//! Every member fences its own steps: a swarm sent straight at a keep-out (no planner to lead it
//! round) stops at the fence instead of crossing it, under every algorithm, where without the
//! fence it flies through the zone.

use echelon::{Algorithm, Mission, Run, Scenario};

const STRAIGHT_AT_IT: &str = r#"name = "fenced-straight"
[swarm]
count = 4
positions = [[-0.75, -0.75, 5.0], [0.75, -0.75, 5.0], [0.75, 0.75, 5.0], [-0.75, 0.75, 5.0]]
[formation]
shape = "polygon"
[target]
position = [24.0, 0.0, 5.0]
[tracking]
planner = "straight"
[params]
stall_iterations = 200
"#;

const ZONE: &str = r#"
[[geofence]]
kind = "keep_out"
polygon = [[10.0, -1.0], [14.0, -1.0], [14.0, 6.0], [10.0, 6.0]]
"#;

fn fly(text: &str, algorithm: Algorithm) -> Run {
    let mut s = Scenario::from_toml_str(text, "fence.toml").unwrap();
    s.algorithm = algorithm;
    Mission::new(s).unwrap().run()
}

#[test]
fn members_stop_at_a_keep_out_they_are_flown_straight_at() {
    let fenced_text = format!("{STRAIGHT_AT_IT}{ZONE}");
    let zone = Scenario::from_toml_str(&fenced_text, "fence.toml")
        .unwrap()
        .geofences
        .remove(0);
    for algorithm in [Algorithm::Vlt, Algorithm::Lt, Algorithm::Flocking] {
        let fenced = fly(&fenced_text, algorithm);
        assert_eq!(fenced.metrics.geofence_breaches, Some(0), "{algorithm}");
        let nearest = (fenced.frames.iter())
            .flat_map(|f| f.positions.iter())
            .map(|p| zone.signed_distance_xy(p.truncate()))
            .fold(f64::INFINITY, f64::min);
        // Pressed against it (a body radius off), never in it.
        assert!((0.0..0.15).contains(&nearest), "{algorithm}: {nearest}");
        // The same swarm without the fence flies into the zone.
        let open = fly(STRAIGHT_AT_IT, algorithm);
        let entered = (open.frames.iter())
            .flat_map(|f| f.positions.iter())
            .any(|p| zone.breached(*p));
        assert!(
            entered,
            "{algorithm}: the straight way runs through the zone"
        );
    }
}
