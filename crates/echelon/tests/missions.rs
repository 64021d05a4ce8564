//! End-to-end missions: every built-in over seeds 0..49, the leader-loss contrast, comm loss,
//! random faults and the paper's literal potential.

use echelon::builtin::{BUILTINS, builtin};
use echelon::mission::Phase;
use echelon::record::EventKind;
use echelon::world::Status;
use echelon::{Algorithm, Mission, Run, Scenario};

const SEEDS: std::ops::Range<u64> = 0..50;

fn run(name: &str, algorithm: Algorithm, seed: u64) -> Run {
    let mut s = builtin(name).expect("built-in").expect("valid");
    s.algorithm = algorithm;
    Mission::new(s.with_seed(seed).unwrap()).unwrap().run()
}

fn scenario(text: &str) -> Scenario {
    Scenario::from_toml_str(text, "inline.toml").unwrap()
}

#[test]
fn every_vlt_builtin_succeeds_over_50_seeds_without_collision_inside_the_2_percent_band() {
    for (name, _, _) in BUILTINS {
        for seed in SEEDS {
            let r = run(name, Algorithm::Vlt, seed);
            let m = &r.metrics;
            assert!(m.success, "{name} seed {seed}: {}", r.outcome.reason);
            assert_eq!(m.collisions, 0, "{name} seed {seed}");
            assert!(
                m.formation_error.max_flight_pct.is_some_and(|e| e < 2.0),
                "{name} seed {seed}: max flight formation error {:?} %",
                m.formation_error.max_flight_pct
            );
            for f in &m.faults {
                assert!(
                    f.recovered.is_some(),
                    "{name} seed {seed}: fault {f:?} never recovered"
                );
            }
        }
    }
}

#[test]
fn lt_fails_on_leader_loss_and_vlt_does_not() {
    for seed in SEEDS {
        let lt = run("leader-loss", Algorithm::Lt, seed);
        assert!(!lt.metrics.success, "seed {seed}: LT survived its leader");
        assert!(
            lt.outcome.reason.contains("leader 0 lost"),
            "seed {seed}: {}",
            lt.outcome.reason
        );
        // It fails when the loss is detected, heartbeat_timeout after the crash, not later.
        let crash = &lt.metrics.faults[0];
        assert_eq!(
            crash.detected,
            Some(crash.iteration + lt.scenario.params.heartbeat_timeout)
        );
        assert!(run("leader-loss", Algorithm::Vlt, seed).metrics.success);
    }
}

#[test]
fn the_lt_baseline_flies_the_paper_3_uav_run() {
    for seed in SEEDS {
        let r = run("field-3uav-lt", Algorithm::Lt, seed);
        assert!(r.metrics.success, "seed {seed}: {}", r.outcome.reason);
        assert_eq!(r.metrics.collisions, 0);
    }
}

#[test]
fn three_of_six_down_re_form_a_triangle() {
    let r = run("field-6uav-3down", Algorithm::Vlt, 7);
    let shapes: Vec<String> = r
        .events
        .iter()
        .filter(|e| e.kind == EventKind::Reformation)
        .map(|e| e.detail.to_string())
        .collect();
    assert!(shapes[0].starts_with("shape=6-gon;"), "{shapes:?}");
    assert!(
        shapes.last().unwrap().starts_with("shape=triangle;"),
        "{shapes:?}"
    );
    for f in &r.metrics.faults {
        let detected = f.detected.unwrap();
        assert_eq!(detected, f.iteration + r.scenario.params.heartbeat_timeout);
        assert_eq!(f.reformed, Some(detected));
        assert!(f.recovered.unwrap() >= detected);
    }
    let last = r.frames.last().unwrap();
    let crashed = last
        .status
        .iter()
        .filter(|s| **s == Status::Crashed)
        .count();
    assert_eq!(crashed, 3);
}

#[test]
fn comm_lost_members_fly_the_failsafe_and_are_avoided() {
    let s = scenario(
        r#"
name = "comm-loss"
seed = 4
[swarm]
count = 6
spawn = { kind = "random_box", min = [0.0, 0.0, 0.0], max = [6.0, 6.0, 3.0] }
[target]
position = [24.0, 20.0, 5.0]
[[obstacles]]
kind = "cylinder"
base = [12.0, 10.0]
radius = 1.5
height = 12.0
[[faults]]
at = 150
uav = 2
kind = "comm_loss"
[[faults]]
at = 200
uav = 5
kind = "comm_loss"
"#,
    );
    let hold = s.params.failsafe_hold;
    let r = Mission::new(s).unwrap().run();
    assert!(r.metrics.success, "{}", r.outcome.reason);
    assert_eq!(r.metrics.collisions, 0);
    let at = |t: u64| &r.frames[t as usize];
    assert_eq!(at(149).status[2], Status::Active);
    assert_eq!(at(150).status[2], Status::CommLost);
    // Hover, then descend; the others keep flying.
    assert_eq!(at(150 + hold - 1).positions[2], at(149).positions[2]);
    assert!(at(150 + hold + 10).positions[2].z < at(149).positions[2].z - 0.4);
    assert_eq!(r.frames.last().unwrap().status[2], Status::CommLost);
    let shapes: Vec<String> = r
        .events
        .iter()
        .filter(|e| e.kind == EventKind::Reformation)
        .map(|e| e.detail.to_string())
        .collect();
    assert!(
        shapes.last().unwrap().starts_with("shape=square;"),
        "{shapes:?}"
    );
}

#[test]
fn random_faults_are_drawn_from_the_seed_and_survived() {
    let text = r#"
name = "random-faults"
seed = 1
[swarm]
count = 8
spawn = { kind = "random_box", min = [0.0, 0.0, 0.0], max = [7.0, 7.0, 3.0] }
[target]
position = [28.0, 4.0, 5.0]
[[obstacles]]
kind = "sphere"
center = [15.0, 4.0, 5.0]
radius = 1.5
[[faults]]
random = { count = 3, kind = "crash", window = [120, 260] }
"#;
    let mut schedules = Vec::new();
    for seed in 0..20 {
        let r = Mission::new(scenario(text).with_seed(seed).unwrap())
            .unwrap()
            .run();
        assert!(r.metrics.success, "seed {seed}: {}", r.outcome.reason);
        assert_eq!(r.metrics.collisions, 0, "seed {seed}");
        assert_eq!(r.metrics.faults.len(), 3);
        for f in &r.metrics.faults {
            assert!((120..=260).contains(&f.iteration));
            // Each loss is detected by its own heartbeat, even when two come close together.
            let timeout = r.scenario.params.heartbeat_timeout;
            assert_eq!(
                f.detected,
                Some(f.iteration + timeout),
                "seed {seed}: {f:?}"
            );
            assert_eq!(f.reformed, f.detected, "seed {seed}: {f:?}");
            assert!(f.recovered.is_some(), "seed {seed}: {f:?}");
        }
        schedules.push(
            r.metrics
                .faults
                .iter()
                .map(|f| (f.iteration, f.uav))
                .collect::<Vec<_>>(),
        );
    }
    schedules.dedup();
    assert!(schedules.len() > 1, "the schedule depends on the seed");
}

#[test]
fn two_losses_inside_one_heartbeat_are_each_detected_and_re_formed() {
    // Regression: the first detection used to drop the second, undetected, loss silently.
    let text = |algorithm: &str| {
        format!(
            r#"
name = "close"
seed = 2
algorithm = "{algorithm}"
[swarm]
count = 6
leader = 2
spawn = {{ kind = "random_box", min = [0.0, 0.0, 0.0], max = [6.0, 6.0, 3.0] }}
[target]
position = [26.0, 18.0, 5.0]
[[faults]]
at = 100
uav = 1
kind = "crash"
[[faults]]
at = 101
uav = 2
kind = "crash"
"#
        )
    };
    let vlt = Mission::new(scenario(&text("vlt"))).unwrap().run();
    assert!(vlt.metrics.success, "{}", vlt.outcome.reason);
    let detected: Vec<Option<u64>> = vlt.metrics.faults.iter().map(|f| f.detected).collect();
    assert_eq!(detected, vec![Some(103), Some(104)]);
    assert!(vlt.metrics.faults.iter().all(|f| f.recovered.is_some()));
    let reformations = vlt
        .events
        .iter()
        .filter(|e| e.kind == EventKind::Reformation)
        .count();
    assert_eq!(reformations, 3, "the start, and one per detection");
    // LT: the leader (UAV 2) is the second loss; the mission fails for that reason when its own
    // heartbeat runs out, and that step is the last row.
    let lt = Mission::new(scenario(&text("lt"))).unwrap().run();
    assert!(!lt.metrics.success);
    assert!(
        lt.outcome.reason.contains("leader 2 lost"),
        "{}",
        lt.outcome.reason
    );
    assert_eq!(lt.outcome.iteration, 104);
    assert_eq!(lt.frames.last().unwrap().iteration, 104);
}

#[test]
fn lt_followers_out_of_range_of_their_leader_do_not_count_as_formed() {
    let s = scenario(
        r#"
name = "deaf"
algorithm = "lt"
[params]
comm_range = 0.5
stall_iterations = 200
[swarm]
count = 4
spawn = { kind = "random_box", min = [0.0, 0.0, 0.0], max = [6.0, 6.0, 3.0] }
[target]
position = [26.0, 18.0, 5.0]
"#,
    );
    let r = Mission::new(s).unwrap().run();
    assert!(
        !r.metrics.success,
        "a formation nobody can hear cannot form"
    );
    assert!(
        r.events.iter().any(|e| e.kind == EventKind::Stall),
        "{}",
        r.outcome.reason
    );
}

#[test]
fn the_paper_potential_is_guarded_clamped_and_counted() {
    let mut s = builtin("field-6uav-3down").unwrap().unwrap();
    s.params.potential = echelon::params::PotentialKind::Paper;
    let p = s.params.clone();
    for seed in 0..5 {
        let r = Mission::new(s.clone().with_seed(seed).unwrap())
            .unwrap()
            .run();
        assert!(
            !r.events.iter().any(|e| e.kind == EventKind::Quarantine),
            "seed {seed}: a non-finite state"
        );
        // Every step stays within the clamps however wild the literal Newton steps get: the
        // fed-forward leader step, the push-pull step and the altitude step.
        for w in r.frames.windows(2) {
            for (a, b) in w[0].positions.iter().zip(&w[1].positions) {
                assert!(
                    (*b - *a).length() <= p.lambda + 2.0 * p.max_step + 1e-9,
                    "seed {seed}"
                );
            }
        }
        // The run's singularity count is the sum over its events.
        let counted: u64 = r
            .events
            .iter()
            .filter(|e| e.kind == EventKind::Singularity)
            .map(|e| {
                e.detail
                    .to_string()
                    .split_whitespace()
                    .next()
                    .unwrap()
                    .parse::<u64>()
                    .unwrap()
            })
            .sum();
        assert_eq!(counted, r.singular);
        assert!(!r.outcome.reason.is_empty());
    }
}

#[test]
fn gathering_reaches_the_altitude_before_flight_starts() {
    let r = run("paper-5uav", Algorithm::Vlt, 3);
    let first_flight = r
        .frames
        .iter()
        .position(|f| f.phase == Phase::Flight)
        .unwrap();
    let before = &r.frames[first_flight - 1];
    for p in &before.positions {
        assert!((p.z - r.scenario.params.altitude).abs() < 1e-3);
    }
    assert!(before.formation_error < r.scenario.params.error_threshold);
    // Flight within 1.5x its lower bound (SPEC 7).
    assert!(r.flight_ratio() < 1.5, "{}", r.flight_ratio());
}

#[test]
fn a_target_in_a_pocket_too_narrow_fails_fast_with_its_reason() {
    // The target sits in a dead-end between three boxes, too narrow even for the squeezed
    // formation: the planner says so when flight starts; the straight-line leader stalls.
    let s = scenario(
        r#"
name = "pocket"
[swarm]
count = 6
spawn = { kind = "random_box", min = [0.0, 0.0, 0.0], max = [6.0, 6.0, 3.0] }
[target]
position = [20.0, 3.0, 5.0]
[[obstacles]]
kind = "box"
min = [18.0, 5.0, 0.0]
max = [23.0, 6.0, 10.0]
[[obstacles]]
kind = "box"
min = [18.0, 0.0, 0.0]
max = [23.0, 1.0, 10.0]
[[obstacles]]
kind = "box"
min = [22.0, 0.0, 0.0]
max = [23.0, 6.0, 10.0]
"#,
    );
    let r = Mission::new(s.clone()).unwrap().run();
    assert!(!r.metrics.success);
    assert!(
        r.outcome.reason.starts_with("no path to the target"),
        "{}",
        r.outcome.reason
    );
    // The closest spacing tried is the last of the squeeze's scales above the floor (0.4):
    // 0.35 of the spacing, not the floor the scales jump past.
    let tried = format!("down to {:.2}", 0.35 * s.spacing);
    assert!(r.outcome.reason.ends_with(&tried), "{}", r.outcome.reason);
    // It fails as flight would begin: the record ends with gathering's last row, and no
    // flight is in the events.
    let flight = |e: &echelon::record::Event| e.kind == EventKind::Phase && e.detail == "flight";
    assert!(!r.events.iter().any(flight), "no flight began");
    let last = r.frames.last().unwrap();
    assert_eq!(last.iteration, r.outcome.iteration);
    assert_eq!(last.phase, echelon::record::Phase::Gathering);
    let mut straight = s;
    straight.planner = echelon::planner::PlannerKind::Straight;
    let r = Mission::new(straight).unwrap().run();
    assert!(!r.metrics.success);
    assert!(
        r.events.iter().any(|e| e.kind == EventKind::Stall),
        "{}",
        r.outcome.reason
    );
    assert!(r.outcome.iteration < 5000);
}

#[test]
fn a_leader_uav_under_an_obstacle_stops_short_of_it_instead_of_climbing_in() {
    // Found by flying generated scenarios: LT's leader climbed straight for z* into the sphere
    // above it (630 contacts); the followers, pushed aside by what they sense, did not.
    let s = scenario(
        r#"
name = "lt-under-sphere"
algorithm = "lt"
[swarm]
count = 3
positions = [[0.0, 0.0, 1.0], [3.0, 0.0, 1.0], [0.0, 3.0, 1.0]]
leader = 0
[target]
position = [20.0, 0.0, 5.0]
[[obstacles]]
kind = "sphere"
center = [0.0, 0.0, 5.0]
radius = 1.5
"#,
    );
    let r = Mission::new(s).unwrap().without_frames().run();
    assert_eq!(r.metrics.collisions, 0);
    let clearance = r.metrics.min_obstacle_clearance.unwrap();
    assert!(clearance >= 0.2 - 1e-9, "{clearance}");
    // Held under it, the swarm is in shape and short of z*: the reason says which.
    assert!(!r.metrics.success);
    assert!(r.outcome.reason.contains("from z*"), "{}", r.outcome.reason);
}

/// A mission stopped in gathering has no flight row to take E's max or mean over: both are
/// null in `metrics.json`, not a 0 that reads as a perfect formation.
#[test]
fn e_over_no_flight_row_is_null_not_zero() {
    let mut s = builtin("field-6uav-3down").unwrap().unwrap();
    s.params.max_iterations = 5;
    let r = Mission::new(s).unwrap().run();
    assert!(!r.metrics.success);
    assert_eq!(r.metrics.phases.flight.iterations, 0);
    let e = &r.metrics.formation_error;
    assert_eq!((e.max_flight_pct, e.mean_flight_pct), (None, None));
    let json = serde_json::to_value(&r.metrics).unwrap();
    assert!(
        json["formation_error"]["max_flight_pct"].is_null(),
        "{json}"
    );
    assert!(
        json["formation_error"]["mean_flight_pct"].is_null(),
        "{json}"
    );
    assert!(json["formation_error"]["final_pct"].as_f64().unwrap() > 0.0);
}

/// Lines at tight spacings (body radius 0.1) arrive: each member's push from a neighbour inside
/// d_ij makes up at most half of the gap, its own pull toward d_ij counted in. Eq. 20's push
/// alone is stiff there, and a line of three at 0.3 swung between two shapes every iteration
/// until the stall rule ended it (0 of 8 seeds arrived); with the pull's share uncounted a line
/// of five at 0.4 still swung in open air ("stalled 9.710 from the target" on seed 7; four at
/// 0.4 on 2 of 10 seeds).
#[test]
fn tight_lines_settle_and_arrive() {
    // A line of `count` at `spacing` from the 3-down field's spawn box to its target, with
    // `more` after it.
    let line = |count: usize, spacing: f64, more: &str| {
        format!(
            "name = \"tight-line\"\n[swarm]\ncount = {count}\n\
             spawn = {{ kind = \"random_box\", min = [0.0, 0.0, 0.0], max = [6.0, 6.0, 3.0] }}\n\
             [formation]\nshape = \"line\"\nspacing = {spacing}\n\
             [target]\nposition = [24.0, 20.0, 5.0]\ntolerance = 0.1\n{more}"
        )
    };
    let fly = |text: &str, seed: u64| {
        Mission::new(scenario(text).with_seed(seed).unwrap())
            .unwrap()
            .run()
            .metrics
    };
    for (count, seeds) in [(5, [7, 3, 9]), (4, [7, 9, 1])] {
        for seed in seeds {
            let m = fly(&line(count, 0.4, ""), seed);
            assert!(m.success, "{count} seed {seed}");
            assert_eq!(m.collisions, 0, "{count} seed {seed}");
            // Flown at the leader's pace: hardly a hold (the swinging line held for hundreds).
            let flight = &m.phases.flight;
            assert!(
                flight.hold_iterations < 20,
                "{count} seed {seed}: {flight:?}"
            );
        }
    }
    let column =
        "[[obstacles]]\nkind = \"cylinder\"\nbase = [10.0, 9.0]\nradius = 1.5\nheight = 12.0\n";
    for seed in 0..8 {
        let m = fly(&line(3, 0.3, column), seed);
        assert!(m.success, "seed {seed}");
        assert_eq!(m.collisions, 0, "seed {seed}");
        assert!(m.min_separation.unwrap() > 0.25, "seed {seed}");
    }
}

#[test]
fn a_comm_lost_member_hovering_on_the_formations_way_does_not_hold_the_swarm() {
    // field-6uav-3down with one comm loss instead of its crashes, the member hovering for
    // 1,000 iterations before its failsafe descends. It hovered among its old neighbours,
    // who could not take their new slots, so the 2 % rule held the swarm for 906 iterations
    // and the mission stalled. Now a hold that does not bring E down lets the leader creep on.
    let base = builtin("field-6uav-3down").unwrap().unwrap().source;
    let text = base.split("[[faults]]").next().unwrap().to_string()
        + "[params]\nfailsafe_hold = 1000\n\n[[faults]]\nat = 150\nuav = 1\nkind = \"comm_loss\"\n";
    for coordination in ["centralised", "distributed"] {
        let text = text.replace(
            "[params]\n",
            &format!("[params]\ncoordination = \"{coordination}\"\n"),
        );
        let r = Mission::new(scenario(&text)).unwrap().run();
        let m = &r.metrics;
        assert!(m.success, "{coordination}: {}", r.outcome.reason);
        assert_eq!(m.collisions, 0, "{coordination}");
        // Arrived while the member still hovered: it did not wait the failsafe out, and
        // flew within twice the leader's path at λ a step.
        assert!(
            r.outcome.iteration < 150 + 1000,
            "{coordination}: arrived at {}",
            r.outcome.iteration
        );
        let bound = r.leader_flight_path() / r.scenario.params.lambda;
        let flight = m.phases.flight.iterations as f64;
        assert!(
            flight < 2.0 * bound,
            "{coordination}: {flight} flight iterations, lower bound {bound:.0}"
        );
    }
}
