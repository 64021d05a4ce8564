//! The timed plan (`[[plan]]`): pop-up obstacles the swarm plans round and keeps clear of,
//! obstacles cleared, a new formation shape and spacing, a new task in flight or in gathering,
//! each change an `order` event; and the rejections.

mod common;

use common::{assert_rejects, fly_as, fly_toml, open_field as field};
use echelon::record::{EventKind, Reformation};
use echelon::world::Status;
use echelon::{Algorithm, Run};

fn orders(r: &Run) -> Vec<(u64, String)> {
    (r.events.iter())
        .filter(|e| e.kind == EventKind::Order)
        .map(|e| (e.iteration, e.detail.to_string()))
        .collect()
}

fn plans_at(r: &Run) -> Vec<u64> {
    (r.events.iter())
        .filter(|e| e.kind == EventKind::Plan)
        .map(|e| e.iteration)
        .collect()
}

const POP_UP: &str = r#"
[[plan]]
at = 40
[[plan.obstacles]]
kind = "cylinder"
base = [12.0, 0.0]
radius = 2.0
height = 20.0
"#;

#[test]
fn a_pop_up_obstacle_is_planned_round_and_kept_clear_of_from_its_iteration_on() {
    let r = fly_toml(&field(POP_UP), "pop-up.toml");
    assert!(r.metrics.success, "{}", r.outcome.reason);
    assert_eq!(
        orders(&r),
        [(
            40,
            "obstacle 0 appears: cylinder at 12:0 radius 2 height 20".into()
        )]
    );
    assert!(plans_at(&r).contains(&40), "a new path at the order");
    let radius = r.scenario.params.uav_radius;
    let distance = |p: glam::DVec3| (p.truncate() - glam::DVec2::new(12.0, 0.0)).length() - 2.0;
    for f in &r.frames[40..] {
        for (p, s) in f.positions.iter().zip(&f.status) {
            assert!(
                *s != Status::Active || distance(*p) > radius,
                "row {}",
                f.iteration
            );
        }
    }
    // The run's scenario is the file's: the pop-up is in its plan, not among its obstacles.
    assert!(r.scenario.obstacles.is_empty());
    assert_eq!(r.scenario.plan[0].add.len(), 1);
    assert_eq!(r.metrics.collisions, 0);
    // Without the order the swarm flies straight through where the column would stand.
    let straight = fly_toml(&field(""), "open.toml");
    let through = straight
        .frames
        .iter()
        .any(|f| distance(f.positions[0]) < 0.0);
    assert!(
        through && r.metrics.phases.flight.iterations > straight.metrics.phases.flight.iterations
    );
}

#[test]
fn a_cleared_obstacle_opens_the_straight_way() {
    let wall = r#"
[[obstacles]]
kind = "box"
min = [10.0, -8.0, 0.0]
max = [12.0, 8.0, 20.0]
[[plan]]
at = 30
remove_obstacles = [0]
"#;
    let r = fly_toml(&field(wall), "wall.toml");
    assert!(r.metrics.success, "{}", r.outcome.reason);
    assert_eq!(orders(&r), [(30, "obstacle 0 cleared".into())]);
    let at_30 = (r.events.iter())
        .find(|e| e.kind == EventKind::Plan && e.iteration == 30)
        .expect("planned again at the order");
    assert!(
        at_30.detail.to_string().starts_with("straight path"),
        "{}",
        at_30.detail
    );
    // Through where the wall stood, not round its ends.
    assert!(r.frames[30..].iter().any(|f| {
        let vl = f.virtual_leader.unwrap();
        (10.0..12.0).contains(&vl.x) && vl.y.abs() < 8.0
    }));
}

#[test]
fn a_formation_order_re_forms_the_swarm_with_its_shape_and_spacing() {
    let order = "[[plan]]\nat = 60\nformation = { shape = \"line\", spacing = 0.8 }\n";
    let r = fly_toml(&field(order), "line.toml");
    assert!(r.metrics.success, "{}", r.outcome.reason);
    assert_eq!(orders(&r), [(60, "formation line spacing 0.8".into())]);
    let record = (r.events.iter())
        .find(|e| e.kind == EventKind::Reformation && e.iteration == 60)
        .expect("re-formed at the order");
    let f: Reformation = record.detail.to_string().parse().unwrap();
    assert_eq!(f.shape, "line");
    // Four on a line, 0.8 apart, centred on the virtual leader.
    let mut along: Vec<f64> = f.slots.iter().map(|s| s.offset.length()).collect();
    along.sort_by(f64::total_cmp);
    for (got, want) in along.iter().zip([0.4, 0.4, 1.2, 1.2]) {
        assert!((got - want).abs() < 1e-9, "{along:?}");
    }
    // The change opens a recovery window, which closes once E holds under the threshold (at
    // the first row of the hold); outside it (past the start's own transient) E stays under.
    let (threshold, hold) = (
        r.scenario.params.error_threshold,
        r.scenario.params.recovery_hold,
    );
    let back = (61..r.frames.len())
        .find(|&k| {
            let upto = (k + hold as usize).min(r.frames.len());
            r.frames[k..upto]
                .iter()
                .all(|f| f.formation_error < threshold)
        })
        .map(|k| r.frames[k].iteration)
        .expect("back in shape");
    for f in &r.frames[10..] {
        let window = (60..back).contains(&f.iteration);
        assert_eq!(f.in_recovery, window, "row {}", f.iteration);
        assert!(
            window || f.formation_error < threshold,
            "row {}",
            f.iteration
        );
    }
}

const RETASK: &str = r#"
[[plan]]
at = 80
[plan.mission]
task = "waypoints"
waypoints = [[8.0, 10.0, 5.0], [0.0, 12.0, 5.0]]
"#;

#[test]
fn a_task_given_in_flight_replaces_the_target_and_counts_from_its_order() {
    let r = fly_toml(&field(RETASK), "retask.toml");
    assert!(r.metrics.success, "{}", r.outcome.reason);
    assert_eq!(orders(&r), [(80, "task waypoints of 2 points".into())]);
    let task = r.metrics.task.as_ref().expect("the new task's block");
    assert_eq!((task.kind, task.given_at), ("waypoints", Some(80)));
    let last = task.passes.last().unwrap();
    assert_eq!(last.waypoint, 1);
    assert_eq!(task.first_lap_iterations, Some(last.iteration - 80 + 1));
    let end = r.frames.last().unwrap().virtual_leader.unwrap();
    assert!((end - glam::DVec3::new(0.0, 12.0, 5.0)).length() <= r.scenario.tolerance);
    // It had been flying for (24, 0): at the order the leader was well on its way there.
    assert!(r.frames[80].virtual_leader.unwrap().x > 5.0);
}

#[test]
fn a_task_given_in_gathering_is_the_one_flown() {
    let spread = field(RETASK)
        .replace("at = 80", "at = 2")
        .replace("[-0.75, -0.75, 5.0]", "[-0.75, -0.75, 1.0]");
    let r = fly_toml(&spread, "early.toml");
    assert!(r.metrics.success, "{}", r.outcome.reason);
    let flight = r.metrics.phases.gathering.iterations + 1;
    let task = r.metrics.task.as_ref().unwrap();
    assert_eq!(task.given_at, Some(2));
    let last = task.passes.last().unwrap().iteration;
    assert_eq!(task.first_lap_iterations, Some(last - flight + 1));
    // The target (24, 0) never was flown for.
    assert!(r.frames.iter().all(|f| f.virtual_leader.unwrap().x < 9.0));
}

#[test]
fn every_algorithm_carries_out_the_orders_and_the_same_seed_gives_the_same_bits() {
    let text = field(&format!(
        "{POP_UP}{RETASK}\n[[plan]]\nat = 120\nformation = {{ spacing = 1.2 }}\n"
    ));
    for algorithm in [Algorithm::Vlt, Algorithm::Lt, Algorithm::Flocking] {
        let a = fly_as(&text, "all.toml", algorithm);
        assert!(a.metrics.success, "{algorithm}: {}", a.outcome.reason);
        assert_eq!(a.metrics.collisions, 0, "{algorithm}");
        assert_eq!(orders(&a).len(), 3, "{algorithm}");
        let b = fly_as(&text, "all.toml", algorithm);
        let bits = |r: &Run| -> Vec<u64> {
            (r.frames.iter())
                .flat_map(|f| f.positions.iter().flat_map(|p| p.to_array()))
                .map(f64::to_bits)
                .collect()
        };
        assert_eq!(bits(&a), bits(&b), "{algorithm}");
    }
}

#[test]
fn an_order_after_the_end_is_never_carried_out() {
    let late = field("[[plan]]\nat = 5000\nformation = { spacing = 1.2 }\n");
    let r = fly_toml(&late, "late.toml");
    assert!(r.metrics.success && orders(&r).is_empty());
}

#[test]
fn bad_orders_are_rejected_naming_the_entry_and_key() {
    let bad = |plan: &str, key: &str, why: &str| assert_rejects(&field(plan), key, why);
    bad(
        "[[plan]]\nat = 0\nformation = { spacing = 1.2 }\n",
        "plan[0].at",
        "from 1",
    );
    bad(
        "[[plan]]\nat = 20\nformation = { spacing = 1.2 }\n[[plan]]\nat = 20\nformation = { spacing = 1.0 }\n",
        "plan[1].at",
        "not later than plan[0].at",
    );
    bad("[[plan]]\nat = 20\n", "plan[0]", "changes nothing");
    bad(
        "[[plan]]\nat = 20\nremove_obstacles = [0]\n",
        "plan[0].remove_obstacles[0]",
        "not defined",
    );
    bad(
        &format!(
            "{POP_UP}[[plan]]\nat = 50\nremove_obstacles = [0]\n[[plan]]\nat = 60\nremove_obstacles = [0]\n"
        ),
        "plan[2].remove_obstacles[0]",
        "not in force",
    );
    bad(
        "[[plan]]\nat = 20\nformation = { spacing = 0.1 }\n",
        "plan[0].formation.spacing",
        "safety distance",
    );
    bad(
        "[[plan]]\nat = 20\nformation = { subswarm = 4 }\n",
        "plan[0].formation.subswarm",
        "fixed",
    );
    bad(
        "[[plan]]\nat = 20\nspeed = 2.0\n",
        "plan[0].speed",
        "unknown field",
    );
    // A pop-up on the path of the target pursued (found by flying generated scenarios: two
    // members were trapped in one, and the mission still arrived).
    let pursue = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/pursue-target.toml"
    ))
    .unwrap();
    // Between the path's points 1 and 2, (36, 8) and (36, 26): on a leg, on no point.
    let on_the_leg = "\n[[plan]]\nat = 50\n[[plan.obstacles]]\nkind = \"cylinder\"\n\
                      base = [36.5, 17.0]\nradius = 1.0\nheight = 12.0\n";
    assert_rejects(
        &format!("{pursue}{on_the_leg}"),
        "plan[0].obstacles[0]",
        "covers the path of the target",
    );
    // A pop-up on the target in force; a new waypoint inside one in force.
    bad(
        "[[plan]]\nat = 20\n[[plan.obstacles]]\nkind = \"sphere\"\ncenter = [24.0, 0.0, 5.0]\nradius = 1.0\n",
        "plan[0].obstacles[0]",
        "covers point 0 of the goto task",
    );
    bad(
        &format!("{POP_UP}[[plan]]\nat = 50\n[plan.target]\nposition = [12.0, 0.0, 5.0]\n"),
        "plan[1].target.position",
        "inside obstacles[0]",
    );
    bad(
        "[[plan]]\nat = 20\n[plan.mission]\ntask = \"patrol\"\nwaypoints = [[1.0, 1.0, 5.0]]\nuntil = 50\n",
        "plan[0].mission.waypoints",
        "at least 2",
    );
    // A patrol given at 300 to end at 200 validated, and the mission "succeeded" at row 299
    // with no lap flown (found by flying generated scenarios).
    bad(
        "[[plan]]\nat = 300\n[plan.mission]\ntask = \"patrol\"\nwaypoints = [[10.0, 5.0, 5.0], [14.0, 5.0, 5.0]]\nuntil = 200\n",
        "plan[0].mission.until",
        "must be after plan[0].at (300)",
    );
}

/// A spacing order re-forms a large swarm in subswarms into fewer of them (24 of 145 crashed
/// just before: 8 subswarms of 16 where there were 10), while the crashes' reports still name
/// subswarms of the layout before: the figures at scale indexed the new layout with them and
/// panicked (found by flying generated scenarios). They now leave such reports out, and the
/// run ends with its files.
#[test]
fn an_order_that_leaves_fewer_subswarms_keeps_the_figures_at_scale_whole() {
    let text = "name = \"fewer-subswarms\"\nseed = 1\n[params]\nmax_iterations = 1500\n\
        [swarm]\ncount = 145\n\
        spawn = { kind = \"random_box\", min = [0.0, 0.0, 0.0], max = [19.267, 19.267, 3.0] }\n\
        [formation]\nshape = \"filled\"\n\
        [target]\nposition = [28.92, 12.99, 5.0]\n\
        [[faults]]\nrandom = { count = 24, kind = \"crash\", window = [100, 120] }\n\
        [[plan]]\nat = 123\nformation = { spacing = 1.2 }\n";
    let run = fly_toml(text, "fewer-subswarms.toml");
    assert!(run.metrics.success, "{}", run.outcome.reason);
    let scale = run.metrics.scale.as_ref().expect("figures at scale");
    let subswarms = scale.subswarms.as_ref().expect("flown in subswarms");
    assert!(
        subswarms.count < 10,
        "the order left {} subswarms",
        subswarms.count
    );
    assert_eq!(run.metrics.faults.len(), 24);
}
