//! Every member fences its own steps: a swarm sent straight at a keep-out (no planner to lead it
//! round) stops at the fence instead of crossing it, under every algorithm, where without the
//! fence it flies through the zone.

mod common;

use common::fly_as;
use echelon::{Algorithm, Scenario};

/// The open field, sent straight for its target: no planner leads the swarm round anything.
fn straight_at_it() -> String {
    common::open_field("[tracking]\nplanner = \"straight\"\n[params]\nstall_iterations = 200\n")
}

const ZONE: &str = r#"
[[geofence]]
kind = "keep_out"
polygon = [[10.0, -1.0], [14.0, -1.0], [14.0, 6.0], [10.0, 6.0]]
"#;

#[test]
fn members_stop_at_a_keep_out_they_are_flown_straight_at() {
    let fenced_text = format!("{}{ZONE}", straight_at_it());
    let zone = Scenario::from_toml_str(&fenced_text, "fence.toml")
        .unwrap()
        .geofences
        .remove(0);
    for algorithm in [Algorithm::Vlt, Algorithm::Lt, Algorithm::Flocking] {
        let fenced = fly_as(&fenced_text, "fence.toml", algorithm);
        assert_eq!(fenced.metrics.geofence_breaches, Some(0), "{algorithm}");
        let nearest = (fenced.frames.iter())
            .flat_map(|f| f.positions.iter())
            .map(|p| zone.signed_distance_xy(p.truncate()))
            .fold(f64::INFINITY, f64::min);
        // Pressed against it (a body radius off), never in it.
        assert!((0.0..0.15).contains(&nearest), "{algorithm}: {nearest}");
        // The same swarm without the fence flies into the zone.
        let open = fly_as(&straight_at_it(), "fence.toml", algorithm);
        let entered = (open.frames.iter())
            .flat_map(|f| f.positions.iter())
            .any(|p| zone.breached(*p));
        assert!(
            entered,
            "{algorithm}: the straight way runs through the zone"
        );
    }
}
