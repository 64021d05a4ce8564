//! Tasks beyond one target (`[mission]`): waypoints passed in order, in shape and held; a
//! patrol's laps to its time limit; what a task that cannot be done does; and the rejections.

mod common;

use common::{assert_rejects, fly_toml};
use echelon::builtin::builtin;
use echelon::record::EventKind;
use echelon::task::TaskKind;
use echelon::{Algorithm, Mission, Run, Scenario};

fn fly(name: &str, algorithm: Algorithm, seed: u64) -> Run {
    let mut s = builtin(name).unwrap().unwrap();
    s.algorithm = algorithm;
    Mission::new(s.with_seed(seed).unwrap()).unwrap().run()
}

/// Iterations of the `waypoint` events whose detail starts with `word`.
fn waypoint_events(r: &Run, word: &str) -> Vec<u64> {
    r.events
        .iter()
        .filter(|e| e.kind == EventKind::Waypoint && e.detail.to_string().starts_with(word))
        .map(|e| e.iteration)
        .collect()
}

#[test]
fn waypoints_are_passed_in_order_in_shape_within_the_tolerance_and_held() {
    for seed in [7, 1, 2] {
        let r = fly("waypoint-tour", Algorithm::Vlt, seed);
        let s = &r.scenario;
        assert!(r.metrics.success, "seed {seed}: {}", r.outcome.reason);
        let task = r.metrics.task.as_ref().expect("a task block");
        assert_eq!((task.kind, task.waypoints, task.laps), ("waypoints", 3, 1));
        let order: Vec<usize> = task.passes.iter().map(|p| p.waypoint).collect();
        assert_eq!(order, [0, 1, 2], "seed {seed}");
        for p in &task.passes {
            let f = &r.frames[p.iteration as usize];
            let vl = f.virtual_leader.unwrap();
            let w = s.task.waypoints[p.waypoint];
            assert!((vl - w).length() <= s.tolerance, "seed {seed}: {p:?}");
            assert!(f.formation_error < s.params.error_threshold, "{p:?}");
            // The first such row since the leader turned for this waypoint.
            let from = task
                .passes
                .iter()
                .find(|q| q.waypoint + 1 == p.waypoint)
                .map_or(0, |q| q.iteration + s.task.hold + 1);
            let earlier = r.frames[from as usize..p.iteration as usize]
                .iter()
                .find(|f| {
                    f.phase == echelon::mission::Phase::Flight
                        && (f.virtual_leader.unwrap() - w).length() <= s.tolerance
                        && f.formation_error < s.params.error_threshold
                });
            assert!(earlier.is_none(), "seed {seed}: {p:?} passed late");
        }
        // Held `hold` steps at each waypoint but the last, where it arrives.
        let passed = waypoint_events(&r, "passed");
        let turned = waypoint_events(&r, "to");
        assert_eq!(passed.len(), 3);
        for (p, t) in passed.iter().zip(&turned) {
            assert_eq!(*t, p + s.task.hold + 1, "seed {seed}");
            let (a, b) = (
                r.frames[*p as usize].virtual_leader,
                r.frames[*t as usize - 1].virtual_leader,
            );
            assert_eq!(a, b, "seed {seed}: the leader held from {p} to {t}");
        }
        assert_eq!(r.outcome.iteration, passed[2], "arrived at the last");
    }
}

#[test]
fn a_patrol_laps_until_its_time_limit_and_ends_successfully() {
    let r = fly("patrol-route", Algorithm::Vlt, 7);
    assert!(r.metrics.success, "{}", r.outcome.reason);
    let until = r.scenario.task.until.unwrap();
    assert_eq!(r.outcome.iteration, until);
    let task = r.metrics.task.as_ref().unwrap();
    assert!(task.laps >= 2, "{task:?}");
    assert_eq!(r.outcome.reason, format!("patrolled {} laps", task.laps));
    for (k, p) in task.passes.iter().enumerate() {
        assert_eq!(
            (p.waypoint, p.lap),
            (k % 4, k as u64 / 4),
            "round and round"
        );
    }
    assert_eq!(r.metrics.collisions, 0);
    // The crash on the first lap is recovered from, and the patrol goes on.
    assert!(r.metrics.faults[0].recovered.is_some());
}

#[test]
fn every_algorithm_flies_the_waypoint_patrol_and_pursuit_tasks() {
    for name in ["waypoint-tour", "patrol-route", "pursue-target"] {
        for algorithm in [Algorithm::Vlt, Algorithm::Lt, Algorithm::Flocking] {
            let r = fly(name, algorithm, 7);
            assert!(
                r.metrics.success,
                "{name} {algorithm:?}: {}",
                r.outcome.reason
            );
            assert_eq!(r.metrics.collisions, 0, "{name} {algorithm:?}");
            let task = r.metrics.task.as_ref().unwrap();
            let chased = task
                .pursuit
                .as_ref()
                .is_some_and(|p| p.intercepted_at.is_some());
            assert!(!task.passes.is_empty() || chased, "{name} {algorithm:?}");
        }
    }
}

#[test]
fn goto_is_the_paper_mission_and_reports_no_task_block() {
    let r = fly("paper-5uav", Algorithm::Vlt, 7);
    assert_eq!(r.scenario.task.kind, TaskKind::Goto);
    assert_eq!(r.scenario.task.waypoints, [r.scenario.target]);
    assert!(r.metrics.task.is_none());
    assert!(waypoint_events(&r, "").is_empty());
    let json = serde_json::to_string(&r.metrics).unwrap();
    assert!(!json.contains("\"task\""), "{json}");
}

const TOUR: &str = r#"
name = "tour"
[swarm]
count = 6
spawn = { kind = "random_box", min = [0.0, 0.0, 0.0], max = [6.0, 6.0, 3.0] }
[mission]
task = "waypoints"
waypoints = [[10.0, 3.0, 5.0], [20.0, 3.0, 5.0]]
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
"#;

#[test]
fn a_waypoint_nothing_can_reach_fails_the_task_when_flight_starts_naming_the_leg() {
    // The second waypoint sits in a dead end between three boxes, too narrow even for the
    // squeezed formation: the task fails when flight begins, not when the swarm gets there.
    let s = Scenario::from_toml_str(TOUR, "tour.toml").unwrap();
    let r = Mission::new(s).unwrap().run();
    assert!(!r.metrics.success);
    assert!(
        r.outcome
            .reason
            .starts_with("no path from waypoint 0 to waypoint 1"),
        "{}",
        r.outcome.reason
    );
    // When flight was to begin: the record ends with gathering's last row, no flight begun.
    let flight = |e: &echelon::record::Event| e.kind == EventKind::Phase && e.detail == "flight";
    assert!(!r.events.iter().any(flight));
    let last = r.frames.last().unwrap();
    assert_eq!(last.iteration, r.outcome.iteration);
    assert_eq!(last.phase, echelon::record::Phase::Gathering);
    // Without the dead end the same tour is flown.
    let open = TOUR.split("[[obstacles]]").next().unwrap();
    let r = fly_toml(open, "tour.toml");
    assert!(r.metrics.success, "{}", r.outcome.reason);
}

#[test]
fn bad_tasks_are_rejected_naming_the_key() {
    let open = TOUR.split("[[obstacles]]").next().unwrap().to_string();
    let with = |from: &str, to: &str| open.replace(from, to);
    assert_rejects(
        &with(
            "[mission]",
            "[target]\nposition = [1.0, 1.0, 5.0]\n[mission]",
        ),
        "target",
        "leave [target] out",
    );
    assert_rejects(
        &with("task = \"waypoints\"", "task = \"patrol\""),
        "mission.until",
        "missing",
    );
    assert_rejects(
        &with("task = \"waypoints\"", "task = \"patrol\"\nuntil = 20000"),
        "mission.until",
        "must be from 1 to params.max_iterations",
    );
    // A hold the mission cannot outlast (a huge one wrapped the clock: no hold at all).
    for hold in ["20000", "18446744073709551615"] {
        assert_rejects(
            &with(
                "task = \"waypoints\"",
                &format!("task = \"waypoints\"\nhold = {hold}"),
            ),
            "mission.hold",
            "must be below params.max_iterations",
        );
    }
    assert_rejects(
        &with("task = \"waypoints\"", "task = \"waypoints\"\nuntil = 200"),
        "mission.until",
        "patrol",
    );
    assert_rejects(
        &with(
            "waypoints = [[10.0, 3.0, 5.0], [20.0, 3.0, 5.0]]",
            "waypoints = []",
        ),
        "mission.waypoints",
        "at least 1",
    );
    assert_rejects(
        &with(
            "task = \"waypoints\"\nwaypoints = [[10.0, 3.0, 5.0], [20.0, 3.0, 5.0]]",
            "task = \"patrol\"\nuntil = 900\nwaypoints = [[10.0, 3.0, 5.0]]",
        ),
        "mission.waypoints",
        "at least 2",
    );
    assert_rejects(
        &with("task = \"waypoints\"", "task = \"goto\""),
        "mission.waypoints",
        "not read by task \"goto\"",
    );
    assert_rejects(
        &with("task = \"waypoints\"\n", ""),
        "mission.task (line 6)",
        "missing field `task`",
    );
    assert_rejects(
        &with("task = \"waypoints\"", "task = \"survey\""),
        "mission.task",
        "unknown variant",
    );
    assert_rejects(
        &with("[20.0, 3.0, 5.0]", "[20.0, 3.0, 5.0]]\ntolerance = -1.0\n#"),
        "mission.tolerance",
        "must be positive",
    );
    let inside = TOUR.replace("[20.0, 3.0, 5.0]", "[20.0, 5.5, 5.0]");
    assert_rejects(&inside, "mission.waypoints[1]", "is inside obstacles[0]");
    let nan = open.replace("[10.0, 3.0, 5.0]", "[10.0, nan, 5.0]");
    assert_rejects(&nan, "mission.waypoints[0][1]", "finite");
    assert_rejects(
        &open.replace(
            "[mission]\ntask = \"waypoints\"\nwaypoints = [[10.0, 3.0, 5.0], [20.0, 3.0, 5.0]]\n",
            "",
        ),
        "target",
        "missing: give [target]",
    );
}

#[test]
fn a_pursuit_intercepts_its_target_and_escorts_it_at_the_offset() {
    for seed in [7, 2] {
        let r = fly("pursue-target", Algorithm::Vlt, seed);
        let s = &r.scenario;
        assert!(r.metrics.success, "seed {seed}: {}", r.outcome.reason);
        assert_eq!(r.outcome.iteration, s.task.until.unwrap());
        let p = s.task.pursuit.as_ref().unwrap();
        let m = r.metrics.task.as_ref().unwrap().pursuit.as_ref().unwrap();
        let at = m.intercepted_at.expect("intercepted");
        // The interception row: the leader within the tolerance of the escort point, in shape;
        // no earlier flight row was.
        let near = |t: u64| {
            let f = &r.frames[t as usize];
            f.phase == echelon::mission::Phase::Flight
                && (f.virtual_leader.unwrap() - p.escort_at(t)).length() <= s.tolerance
                && f.formation_error < s.params.error_threshold
        };
        assert!(near(at) && !(0..at).any(near), "seed {seed}");
        // From then on, the recorded tracking error is the leader's distance from the escort.
        let errors: Vec<f64> = (at..=r.outcome.iteration)
            .map(|t| (r.frames[t as usize].virtual_leader.unwrap() - p.escort_at(t)).length())
            .collect();
        assert_eq!(m.escort_rows, errors.len());
        let mean = errors.iter().sum::<f64>() / errors.len() as f64;
        assert!((m.tracking_error_mean - mean).abs() < 1e-9);
        assert_eq!(
            m.tracking_error_max,
            errors.iter().copied().fold(0.0, f64::max)
        );
        // Escorted closely: a target at half the leader's speed is tracked to a few cm.
        assert!(m.tracking_error_p95 < 0.1, "seed {seed}: {m:?}");
        assert_eq!(r.metrics.collisions, 0);
    }
}

#[test]
fn a_target_never_caught_fails_at_the_time_limit_and_bad_pursuits_are_rejected() {
    let text = builtin("pursue-target").unwrap().unwrap().source;
    // The escort ends before the swarm could get there.
    let short = text.replace("until = 3000", "until = 200");
    let r = fly_toml(&short, "short.toml");
    assert!(!r.metrics.success);
    assert!(
        r.outcome
            .reason
            .contains("before the target was intercepted"),
        "{}",
        r.outcome.reason
    );
    assert_eq!(r.outcome.iteration, 200);
    let with = |from: &str, to: &str| {
        assert!(text.contains(from), "{from}");
        text.replace(from, to)
    };
    assert_rejects(
        &with("speed = 0.05", "speed = 0.1"),
        "mission.speed",
        "not below params.lambda",
    );
    assert_rejects(&with("speed = 0.05\n", ""), "mission.speed", "missing");
    assert_rejects(&with("until = 3000\n", ""), "mission.until", "missing");
    assert_rejects(
        &with("[36.0, 8.0, 5.0]", "[44.0, 17.0, 5.0]"),
        "mission.path[1]",
        "is inside obstacles[1]",
    );
    // The segment from (36, 26) back to (16, 26) is clear; one across the column is not.
    assert_rejects(
        &with("[16.0, 26.0, 5.0]", "[20.0, 12.0, 5.0]"),
        "mission.path[2]",
        "runs through obstacles[0]",
    );
    assert_rejects(
        &with("loop = true", "loop = true\nhold = 5"),
        "mission.hold",
        "not read by task \"pursue\"",
    );
    assert_rejects(
        &with("task = \"pursue\"", "task = \"patrol\""),
        "mission.path",
        "only by \"pursue\"",
    );
}

#[test]
fn the_planner_keeps_the_formation_out_of_a_keep_out_and_inside_a_keep_in() {
    // The city's no-fly zone: no member in it, on any seed, and the path is not urban-canyon's.
    for seed in [31, 0, 1] {
        let fenced = fly("geofenced-city", Algorithm::Vlt, seed);
        assert!(
            fenced.metrics.success,
            "seed {seed}: {}",
            fenced.outcome.reason
        );
        assert_eq!(fenced.metrics.geofence_breaches, Some(0), "seed {seed}");
        assert_eq!(fenced.metrics.collisions, 0);
        let zone = &fenced.scenario.geofences[0];
        assert!(
            fenced
                .frames
                .iter()
                .all(|f| f.positions.iter().all(|p| !zone.breached(*p)))
        );
        let open = fly("urban-canyon", Algorithm::Vlt, seed);
        assert!(
            open.metrics.geofence_breaches.is_none(),
            "no fences, no count"
        );
        let entered = open
            .frames
            .iter()
            .any(|f| f.positions.iter().any(|p| zone.breached(*p)));
        assert!(
            entered,
            "seed {seed}: without the fence the swarm flies through the zone"
        );
    }
    // A keep-in corridor round the straight line, narrower on the side the free path goes
    // round the column: the path goes round the other side.
    let text = r#"
name = "corridor"
[swarm]
count = 3
spawn = { kind = "random_box", min = [0.0, 0.0, 0.0], max = [3.0, 3.0, 2.0] }
[target]
position = [30.0, 1.5, 5.0]
[[obstacles]]
kind = "cylinder"
base = [15.0, 1.5]
radius = 1.0
height = 12.0
[[geofence]]
kind = "keep_in"
polygon = [[-4.0, -1.5], [36.0, -1.5], [36.0, 10.0], [-4.0, 10.0]]
"#;
    let r = fly_toml(text, "corridor.toml");
    assert!(r.metrics.success, "{}", r.outcome.reason);
    assert_eq!(r.metrics.geofence_breaches, Some(0));
    // Without the fence, the same swarm leaves the corridor.
    let zone = &r.scenario.geofences[0];
    let free = text.split("[[geofence]]").next().unwrap();
    let r = fly_toml(free, "corridor.toml");
    let left = (r.frames.iter()).any(|f| f.positions.iter().any(|p| zone.breached(*p)));
    assert!(r.metrics.success && left, "the corridor must matter");
}

#[test]
fn every_row_of_every_active_member_in_a_fence_is_a_breach() {
    // A keep-out over the members' given starting positions (a spawn box's draws keep out of
    // it): they gather inside it (the planner leads only the flight), and each such (row,
    // member) is counted.
    let text = r#"
name = "spawned-inside"
[swarm]
count = 3
positions = [[0.5, 0.5, 0.0], [2.5, 1.0, 1.0], [1.5, 2.5, 2.0]]
[target]
position = [20.0, 1.5, 5.0]
[[geofence]]
kind = "keep_out"
polygon = [[-1.0, -1.0], [4.0, -1.0], [4.0, 4.0], [-1.0, 4.0]]
ceiling = 4.0
"#;
    let r = fly_toml(text, "inside.toml");
    let zone = &r.scenario.geofences[0];
    let brute: u64 = (r.frames.iter())
        .map(|f| {
            (f.positions.iter().zip(&f.status))
                .filter(|(p, s)| **s == echelon::world::Status::Active && zone.breached(**p))
                .count() as u64
        })
        .sum();
    assert!(brute > 0, "they start inside, below its ceiling");
    assert_eq!(r.metrics.geofence_breaches, Some(brute));
}

#[test]
fn bad_geofences_and_points_in_them_are_rejected() {
    let city = builtin("geofenced-city").unwrap().unwrap().source;
    let square = "polygon = [[16.0, 21.5], [21.5, 21.5], [21.5, 34.0], [16.0, 34.0]]";
    let with = |from: &str, to: &str| {
        assert!(city.contains(from), "{from}");
        city.replace(from, to)
    };
    assert_rejects(
        &with(
            square,
            "polygon = [[16.0, 21.5], [21.5, 34.0], [21.5, 21.5], [16.0, 34.0]]",
        ),
        "geofence[0].polygon",
        "intersects itself",
    );
    assert_rejects(
        &with(square, "polygon = [[1.0, 1.0], [2.0, 2.0]]"),
        "geofence[0].polygon",
        "at least 3",
    );
    assert_rejects(
        &with("ceiling = 30.0", "ceiling = -1.0"),
        "geofence[0].ceiling",
        "above the floor",
    );
    assert_rejects(
        &with("kind = \"keep_out\"", "kind = \"keep_away\""),
        "geofence[0].kind",
        "unknown variant",
    );
    // The target inside the zone, or outside a keep-in.
    let over_target = "polygon = [[55.0, 30.0], [65.0, 30.0], [65.0, 40.0], [55.0, 40.0]]";
    assert_rejects(
        &with(square, over_target),
        "target.position",
        "inside keep-out geofence[0]",
    );
    let elsewhere = with("kind = \"keep_out\"", "kind = \"keep_in\"");
    assert_rejects(
        &elsewhere,
        "target.position",
        "outside keep-in geofence[0] (outside its polygon)",
    );
    // Within a keep-in's footprint but not its band: the reason says which side.
    let everywhere = "\n[[geofence]]\nkind = \"keep_in\"\n\
        polygon = [[-100.0, -100.0], [200.0, -100.0], [200.0, 200.0], [-100.0, 200.0]]\n";
    for (band, why) in [
        ("floor = 6.0", "(below its floor, 6)"),
        ("ceiling = 4.0", "(above its ceiling, 4)"),
    ] {
        let text = format!("{city}{everywhere}{band}\n");
        assert_rejects(&text, "target.position", why);
    }
    // A waypoint inside one.
    let tour = builtin("waypoint-tour").unwrap().unwrap().source
        + "\n[[geofence]]\nkind = \"keep_out\"\npolygon = [[20.0, 11.0], [23.0, 11.0], [23.0, 13.0], [20.0, 13.0]]\n";
    assert_rejects(&tour, "mission.waypoints[1]", "inside keep-out geofence[0]");
}

#[test]
fn events_are_in_iteration_order_when_a_waypoint_and_a_fault_meet() {
    // Found by flying generated scenarios, and in patrol-route under flocking: a waypoint
    // passed at row t - 1 was logged by the phase stage after the faults stage logged a crash
    // at t (`400,fault` came before `399,waypoint`).
    let mut s = echelon::builtin::builtin("patrol-route").unwrap().unwrap();
    s.algorithm = Algorithm::Flocking;
    let s = s.with_seed(3).unwrap();
    let r = Mission::new(s).unwrap().without_frames().run();
    let at = |k: EventKind| {
        r.events
            .iter()
            .filter(move |e| e.kind == k)
            .map(|e| e.iteration)
    };
    assert!(at(EventKind::Fault).any(|t| at(EventKind::Waypoint).any(|w| w + 1 == t)));
    assert!(
        r.events
            .windows(2)
            .all(|w| w[0].iteration <= w[1].iteration)
    );
}
