//! The planner: enormous obstacles stall the straight-line leader and not A*; a gap
//! narrower than the formation is passed squeezed, and so is a leader wedged between two; a
//! target with no way in fails fast; random
//! city layouts are flown without collision; the leader keeps the planned clearance.

use echelon::builtin::builtin;
use echelon::generate::city;
use echelon::planner::PlannerKind;
use echelon::record::EventKind;
use echelon::tracking::clearance;
use echelon::{Mission, Run, Scenario};

fn fly(mut s: Scenario, planner: PlannerKind, seed: u64) -> Run {
    s.planner = planner;
    Mission::new(s.with_seed(seed).unwrap()).unwrap().run()
}

#[test]
fn straight_stalls_on_enormous_obstacles_and_astar_arrives() {
    for name in ["enormous-wall", "urban-canyon"] {
        let s = builtin(name).unwrap().unwrap();
        for seed in 0..5 {
            let straight = fly(s.clone(), PlannerKind::Straight, seed);
            assert!(
                !straight.metrics.success,
                "{name} seed {seed}: the potential field alone got through"
            );
            assert!(
                straight.events.iter().any(|e| e.kind == EventKind::Stall),
                "{name}: {}",
                straight.outcome.reason
            );
            assert_eq!(straight.metrics.planner, "straight");
            let astar = fly(s.clone(), PlannerKind::Astar, seed);
            assert!(
                astar.metrics.success,
                "{name} seed {seed}: {}",
                astar.outcome.reason
            );
            assert_eq!(astar.metrics.planner, "astar");
            assert_eq!(astar.metrics.collisions, 0);
            // Along the planned path the leader flies no more than the path's length.
            let planned = astar.metrics.planned_path_length.unwrap();
            assert!(
                astar.leader_flight_path() <= planned * 1.02 + 0.5,
                "{name}: {} vs {planned}",
                astar.leader_flight_path()
            );
        }
    }
}

#[test]
fn the_leader_keeps_the_formation_clearance_on_its_path() {
    for name in [
        "enormous-wall",
        "urban-canyon",
        "narrow-gap",
        "field-6uav-3down",
    ] {
        let s = builtin(name).unwrap().unwrap();
        let eps = s.params.epsilon_r;
        let r = fly(s.clone(), PlannerKind::Auto, 0);
        // The smallest formation radius of the run (squeezed, or after losses) is a lower bound
        // of the clearance in force at every row.
        let radius = r
            .events
            .iter()
            .filter(|e| e.kind == EventKind::Plan)
            .filter_map(|e| {
                e.detail
                    .to_string()
                    .rsplit("formation radius ")
                    .next()?
                    .parse::<f64>()
                    .ok()
            })
            .fold(f64::INFINITY, f64::min);
        assert!(radius.is_finite(), "{name}: no plan event");
        for f in r
            .frames
            .iter()
            .filter(|f| f.phase == echelon::mission::Phase::Flight)
        {
            let vl = f.virtual_leader.unwrap();
            for o in &s.obstacles {
                let c = clearance(o, vl, radius - 0.01, eps);
                assert!(
                    c >= -1e-6,
                    "{name} row {}: leader {c} inside the grown obstacle",
                    f.iteration
                );
            }
        }
    }
}

#[test]
fn a_gap_narrower_than_the_formation_is_passed_squeezed_and_the_shape_restored() {
    let s = builtin("narrow-gap").unwrap().unwrap();
    for seed in 0..10 {
        let r = fly(s.clone(), PlannerKind::Auto, seed);
        assert!(r.metrics.success, "seed {seed}: {}", r.outcome.reason);
        assert_eq!(r.metrics.collisions, 0);
        let kinds: Vec<EventKind> = r
            .events
            .iter()
            .map(|e| e.kind)
            .filter(|k| matches!(k, EventKind::Squeeze | EventKind::Restore))
            .collect();
        assert_eq!(
            kinds,
            [EventKind::Squeeze, EventKind::Restore],
            "seed {seed}"
        );
        // Restored inside the yard, past the door at x = 20..21.
        let restore = r
            .events
            .iter()
            .find(|e| e.kind == EventKind::Restore)
            .unwrap();
        let vl = r.frames[restore.iteration as usize].virtual_leader.unwrap();
        assert!(vl.x > 21.0, "seed {seed}: restored at {vl}");
        assert!(
            r.metrics
                .formation_error
                .max_flight_pct
                .is_some_and(|e| e < 2.0),
            "seed {seed}"
        );
    }
}

#[test]
fn a_leader_wedged_between_two_obstacles_on_a_path_that_fits_squeezes_through() {
    // The 3-down field with one crash at 166: the five survivors' formation (radius 3) has a
    // path between the sphere and the cylinder, but the virtual leader sits in the margins of
    // both, and every step goes deeper into one. It used to hold there until the stall rule.
    let base = builtin("paper-6uav-3down").unwrap().unwrap();
    let text = base.source.split("[[faults]]").next().unwrap().to_string()
        + "[[faults]]\nat = 166\nuav = 5\nkind = \"crash\"\n";
    let s = Scenario::from_toml_str(&text, "wedged.toml").unwrap();
    let r = fly(s, PlannerKind::Auto, 13777130355046671489);
    assert!(r.metrics.success, "{}", r.outcome.reason);
    assert_eq!(r.metrics.collisions, 0);
    let squeeze = r
        .events
        .iter()
        .find(|e| e.kind == EventKind::Squeeze)
        .unwrap();
    assert!(
        squeeze.detail.to_string().starts_with("no progress for"),
        "{}",
        squeeze.detail
    );
    assert!(r.events.iter().any(|e| e.kind == EventKind::Restore));
}

#[test]
fn a_target_with_no_way_in_fails_fast_with_its_reason() {
    // The narrow-gap yard with its door shut.
    let text = builtin("narrow-gap")
        .unwrap()
        .unwrap()
        .source
        .replace("max = [21.0, 0.5, 10.0]", "max = [21.0, 6.0, 10.0]");
    let s = Scenario::from_toml_str(&text, "closed-yard.toml").unwrap();
    let r = Mission::new(s).unwrap().run();
    assert!(!r.metrics.success);
    assert!(
        r.outcome.reason.starts_with("no path to the target"),
        "{}",
        r.outcome.reason
    );
    // It failed when flight was to begin, not later: the record ends with gathering's last
    // row, and no flight is in the events.
    assert!(
        !r.events.iter().any(|e| e.detail == "flight"),
        "no flight began"
    );
    let last = r.frames.last().unwrap();
    assert_eq!(last.iteration, r.outcome.iteration);
    assert_eq!(last.phase, echelon::record::Phase::Gathering);
}

#[test]
fn one_hundred_random_cities_are_flown_without_collision() {
    let mut arrived = 0;
    for seed in 0..100 {
        let r = Mission::new(city(seed).unwrap()).unwrap().run();
        assert_eq!(r.metrics.collisions, 0, "city {seed}");
        arrived += usize::from(r.metrics.success);
    }
    assert!(arrived >= 99, "{arrived} of 100 cities");
}

#[test]
fn a_leader_circling_a_target_it_cannot_reach_stalls_within_the_stall_rule() {
    // The target sits inside the margin the formation keeps round a sphere, so the straight
    // line's leader slides round the sphere. Each lap brought it 0.00025 nearer, and each lap
    // had restarted the stall clock: three laps (2,622 flight iterations) before the stall.
    let text = "name = \"orbit\"\nseed = 5\n[swarm]\ncount = 5\n\
        spawn = { kind = \"random_box\", min = [0.0, 0.0, 0.0], max = [6.0, 6.0, 3.0] }\n\
        [formation]\nshape = \"auto\"\n\
        [target]\nposition = [30.0, 24.0, 5.0]\ntolerance = 0.1\n\
        [tracking]\nplanner = \"straight\"\n\
        [[obstacles]]\nkind = \"sphere\"\ncenter = [31.5, 24.0, 5.0]\nradius = 1.2\n";
    let s = Scenario::from_toml_str(text, "orbit.toml").unwrap();
    let stall = s.params.stall_iterations;
    let r = Mission::new(s).unwrap().run();
    assert!(!r.metrics.success);
    assert!(
        r.outcome.reason.starts_with("stalled"),
        "{}",
        r.outcome.reason
    );
    let flight = r.metrics.phases.flight.iterations;
    // About 35 units to fly (350 iterations), a lap round the sphere, then the stall window.
    assert!(flight < 3 * stall, "{flight} flight iterations");
}
