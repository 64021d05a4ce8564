//! Close formations (spacings 0.3-0.4, the least allowed 0.3, the collision guard's safety
//! distance 0.25) flown end to end through comm losses: the guard keeps every pair apart, and
//! a shape the guard holds out of its slots at the goal takes them again.

use echelon::record::EventKind;
use echelon::{Mission, Scenario};

/// `tests/data/close-comm-loss.toml` (six UAVs, two comm losses drawn in iterations 60-200) at
/// `spacing`, on `seed`.
fn close_comm_loss(spacing: f64, seed: u64) -> Scenario {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/close-comm-loss.toml"
    );
    let text = std::fs::read_to_string(path).unwrap();
    let text = text.replace("spacing = 0.3\n", &format!("spacing = {spacing}\n"));
    Scenario::from_toml_str(&text, "close-comm-loss.toml")
        .unwrap()
        .with_seed(seed)
        .unwrap()
}

#[test]
fn a_close_formation_does_not_ride_into_a_member_that_just_lost_its_link() {
    // The lost member hovers from its first silent step, but the others cannot tell it from a
    // dropped message until its heartbeat times out. Their guard had counted on every sensed
    // formation member taking the formation's step: at spacings of 0.3-0.4 (safety distance
    // 0.25) the member behind flew on into it, in 21 of 200 runs at 0.35. A member not heard
    // this step is now guarded as one that may not move.
    for spacing in [0.3, 0.35, 0.4] {
        for seed in 0..8 {
            let s = close_comm_loss(spacing, seed);
            let touch = 2.0 * s.params.uav_radius;
            let m = Mission::new(s).unwrap().run().metrics;
            assert!(m.success, "spacing {spacing}, seed {seed}");
            assert_eq!(m.collisions, 0, "spacing {spacing}, seed {seed}");
            let closest = m.min_separation.expect("members flew together");
            assert!(
                closest >= touch,
                "spacing {spacing}, seed {seed}: {closest}"
            );
        }
    }
}

#[test]
fn a_member_stopped_by_its_silent_neighbour_is_not_run_into_at_the_least_spacing() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/silent-ahead.toml");
    let text = std::fs::read_to_string(path).unwrap();
    // Closer than contact plus a step the members behind could not help running into the
    // stopped ones: such a spacing is refused, with the key.
    let tight = text.replace("spacing = 0.3\n", "spacing = 0.251\n");
    let e = Scenario::from_toml_str(&tight, "silent-ahead.toml").unwrap_err();
    assert_eq!(e.key, "formation.spacing", "{e}");
    // At the least spacing allowed a full step into a stopped member ends at contact, not
    // inside it.
    for seed in 0..8 {
        let s = Scenario::from_toml_str(&text, "silent-ahead.toml")
            .unwrap()
            .with_seed(seed)
            .unwrap();
        let touch = 2.0 * s.params.uav_radius;
        let m = Mission::new(s).unwrap().without_frames().run().metrics;
        assert!(m.success, "seed {seed}");
        assert_eq!(m.collisions, 0, "seed {seed}");
        let closest = m.min_separation.expect("members flew together");
        assert!(closest >= touch, "seed {seed}: {closest}");
    }
}

#[test]
fn a_tight_formation_keeps_the_safety_distance_where_the_guards_passes_do_not_settle() {
    // In a square of side 0.3 (safety distance 0.25) eight passes over a member's bounds did
    // not always settle, and the step they left closed in on a neighbour: over these 50 seeds
    // the closest pair came to 0.213. Such a step is now taken back to one that breaks none.
    for seed in 0..50 {
        let s = close_comm_loss(0.3, seed);
        let safe = 2.5 * s.params.uav_radius;
        let m = Mission::new(s).unwrap().without_frames().run().metrics;
        assert!(m.success, "seed {seed}");
        let closest = m.min_separation.expect("members flew together");
        assert!(closest >= safe - 1e-9, "seed {seed}: {closest}");
    }
}

#[test]
fn a_formation_out_of_shape_at_the_goal_takes_its_slots_again_from_where_its_members_are() {
    // After two losses the four survivors' square (side 0.3) flew with two members each on
    // the other's side, held off their slots by the guard: at the target E stayed at 2.68 %
    // and the mission stalled. Half the stall time out of shape there, the slots are assigned
    // again from where the members are, and it arrives.
    let r = Mission::new(close_comm_loss(0.3, 4)).unwrap().run();
    assert!(r.metrics.success, "{}", r.outcome.reason);
    let kinds: Vec<EventKind> = r.events.iter().map(|e| e.kind).collect();
    let at = kinds.iter().position(|&k| k == EventKind::Reassign);
    let at = at.expect("a reassignment");
    assert_eq!(kinds[at + 1], EventKind::Reformation);
    // One is enough, and it comes at the goal, half the stall time after the last progress.
    assert_eq!(
        kinds.iter().filter(|&&k| k == EventKind::Reassign).count(),
        1
    );
    let stall = r.scenario.params.stall_iterations;
    assert!(
        r.events[at]
            .detail
            .to_string()
            .contains(&format!("for {} iterations", stall / 2))
    );
}
