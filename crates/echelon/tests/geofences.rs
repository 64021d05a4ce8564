//! Every member fences its own steps: a swarm sent straight at a keep-out (no planner to lead it
//! round) stops at the fence instead of crossing it, under every algorithm, where without the
//! fence it flies through the zone. The virtual leader starts clear of the fences, as of the
//! obstacles.

mod common;

use common::fly_as;
use echelon::{Algorithm, Mission, Scenario};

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

/// A line gathering beside a fence: the virtual leader's start is moved clear of it, as the
/// planner keeps the formation, so that no slot lies in a keep-out zone (or out of a keep-in).
/// Placed clear of the obstacles only, a line's end slot lay at x = −2.31 in the zone and the
/// gathering stalled on 7 of 10 seeds, where a box on the same footprint moved it.
#[test]
fn a_line_gathering_beside_a_fence_starts_clear_of_it() {
    let swarm = "seed = 1\n[swarm]\ncount = 6\n\
        spawn = { kind = \"random_box\", min = [0.0, 0.0, 0.0], max = [4.0, 4.0, 0.0] }\n\
        [formation]\nshape = \"line\"\nspacing = 1.5\n[target]\nposition = [30.0, 2.0, 5.0]\n";
    for (kind, polygon) in [
        (
            "keep_out",
            "[[-3.0, -10.0], [-1.0, -10.0], [-1.0, 20.0], [-3.0, 20.0]]",
        ),
        (
            "keep_in",
            "[[-1.0, -2.0], [40.0, -2.0], [40.0, 40.0], [-1.0, 40.0]]",
        ),
    ] {
        let text = format!(
            "name = \"beside\"\n{swarm}[[geofence]]\nkind = \"{kind}\"\npolygon = {polygon}\n"
        );
        let s = Scenario::from_toml_str(&text, "beside.toml").unwrap();
        for seed in 0..6 {
            let r = Mission::new(s.clone().with_seed(seed).unwrap())
                .unwrap()
                .run();
            assert!(
                r.metrics.success,
                "{kind} seed {seed}: {}",
                r.outcome.reason
            );
            assert_eq!(r.metrics.geofence_breaches, Some(0), "{kind} seed {seed}");
        }
    }
}

/// A pursued target whose escort point crosses a keep-out: the point the leader chases is moved
/// clear of the fence as of the obstacles. Chasing it into the zone, the leader wedged itself in
/// the zone's margin and never moved again (0 of 6 seeds intercepted).
#[test]
fn an_escort_point_crossing_a_keep_out_is_chased_round_it() {
    let text = "name = \"pursue-keepout\"\nseed = 1\n[swarm]\ncount = 6\n\
        spawn = { kind = \"random_box\", min = [0.0, 0.0, 0.0], max = [6.0, 6.0, 2.0] }\n\
        [mission]\ntask = \"pursue\"\npath = [[10.0, 10.0, 5.0], [30.0, 10.0, 5.0]]\n\
        speed = 0.04\noffset = [0.0, 4.0, 0.0]\nloop = false\nuntil = 1500\ntolerance = 0.25\n\
        [[geofence]]\nkind = \"keep_out\"\n\
        polygon = [[15.0, 12.0], [25.0, 12.0], [25.0, 16.0], [15.0, 16.0]]\n";
    let s = Scenario::from_toml_str(text, "pursue-keepout.toml").unwrap();
    for seed in 0..3 {
        let r = Mission::new(s.clone().with_seed(seed).unwrap())
            .unwrap()
            .run();
        assert!(r.metrics.success, "seed {seed}: {}", r.outcome.reason);
        assert_eq!(r.metrics.geofence_breaches, Some(0), "seed {seed}");
    }
}

/// A spawn box across a keep-out zone: no member takes off in it (each had breached the fence
/// from the first row, 3,365 breaches in one generated run of 190 UAVs). A keep-in's band may
/// start above the ground, so only keep-outs are looked at.
#[test]
fn no_member_is_spawned_in_a_keep_out_zone() {
    let text = "name = \"spawn-across\"\nseed = 3\n[swarm]\ncount = 60\n\
        spawn = { kind = \"random_box\", min = [0.0, 0.0, 0.0], max = [12.0, 12.0, 3.0] }\n\
        [target]\nposition = [30.0, 30.0, 5.0]\n\
        [[geofence]]\nkind = \"keep_out\"\npolygon = [[4.0, 4.0], [8.0, 4.0], [8.0, 8.0], [4.0, 8.0]]\n";
    let s = Scenario::from_toml_str(text, "spawn-across.toml").unwrap();
    let zone = &s.geofences[0];
    let spawn = s.spawn_positions().unwrap();
    assert_eq!(spawn.len(), 60);
    for p in &spawn {
        assert!(zone.signed_distance_xy(p.truncate()) >= 0.2, "{p}");
    }
    // A ninth of the box is the zone: without the fence some of the 60 land in it.
    let fence = text.find("[[geofence]]").unwrap();
    let open = Scenario::from_toml_str(&text[..fence], "open.toml").unwrap();
    let inside = (open.spawn_positions().unwrap().iter())
        .filter(|p| zone.signed_distance_xy(p.truncate()) < 0.0)
        .count();
    assert!(
        inside > 0,
        "the same draws without the fence land in the square"
    );
}

/// `tests/data/fence-slide-100.toml` flown on `seed`, without frames.
fn fence_slide(seed: u64) -> echelon::Run {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/fence-slide-100.toml"
    );
    let s = Scenario::load(std::path::Path::new(path)).unwrap();
    Mission::new(s.with_seed(seed).unwrap())
        .unwrap()
        .without_frames()
        .run()
}

/// A large swarm flown straight at a keep-out across the top of its formation: members slide
/// along the zone's walls in the collision guard, kept off each other as they go. Slid by the
/// fencing of their steps after the guard, 4 of these 6 seeds touched (6–13 contacts).
#[test]
fn members_sliding_along_a_fence_keep_off_each_other() {
    for seed in [1, 2, 4, 5] {
        let r = fence_slide(seed);
        assert_eq!(r.metrics.geofence_breaches, Some(0), "seed {seed}");
        assert_eq!(r.metrics.collisions, 0, "seed {seed}");
        let closest = r.metrics.min_separation.unwrap();
        assert!(closest >= 0.25 - 1e-9, "seed {seed}: {closest}");
    }
}

/// A large swarm flies on past the members a wall holds (left out of E, so that they do not
/// hold it back), but does not arrive without them: flown straight at a keep-out across the
/// top of its formation, the swarm had "arrived" with members still pinned on the zone's
/// walls far behind (final E 866.8 % on this seed). The stall rule now ends it at the target,
/// naming the error that waits.
#[test]
fn a_large_swarm_does_not_arrive_without_the_members_a_wall_holds() {
    let r = fence_slide(5);
    let threshold = r.scenario.params.error_threshold;
    assert!(!r.metrics.success);
    let stall = "stalled 0.000 from the target, the formation error at";
    assert!(r.outcome.reason.starts_with(stall), "{}", r.outcome.reason);
    let last = r.metrics.formation_error.final_pct;
    assert!(last > 100.0 * threshold, "{last}");
}
