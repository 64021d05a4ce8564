//! Large swarms: the swarm-10k built-in end to end, the same bits on one thread as on two, and
//! row 0 and the first formation's slots kept lean with frames off.

use echelon::builtin::builtin;
use echelon::faults::FaultKind;
use echelon::record::EventKind;
use echelon::{Mission, Scenario};

#[test]
fn swarm_10k_gathers_flies_through_the_field_loses_500_and_arrives_in_formation() {
    let s = builtin("swarm-10k").unwrap().unwrap();
    assert_eq!(s.count, 10_000);
    let r = Mission::new(s).unwrap().without_frames().run();
    let m = &r.metrics;
    assert!(m.success, "{}", r.outcome.reason);
    assert_eq!(m.collisions, 0);
    assert_eq!(m.faults.len(), 500);
    assert!(m.faults.iter().all(|f| f.kind == FaultKind::Crash));
    assert!(
        m.faults
            .iter()
            .all(|f| f.detected.is_some() && f.reformed.is_some())
    );
    // In shape at the end: E under the 2 % threshold, recorded from true positions.
    assert!(
        m.formation_error.final_pct < 2.0,
        "final E {} %",
        m.formation_error.final_pct
    );
    // 150 units at λ = 0.1: no fewer than 1,500 flight iterations; the passage through the
    // field slows the leader, but not to a crawl.
    let flight = m.phases.flight.iterations;
    assert!((1500..4500).contains(&flight), "{flight} flight iterations");
    // In subswarms: every loss repaired inside one (or by a merge), never by re-shaping all.
    let repairs = r
        .events
        .iter()
        .filter(|e| e.kind == EventKind::Reformation && e.iteration > 0);
    assert!(repairs.clone().count() > 0);
    assert!(
        repairs
            .clone()
            .all(|e| e.detail.to_string().contains("; subswarm "))
    );
    let lost = r.frames[0].status.len() - 500;
    assert_eq!(lost, 9_500);
}

/// swarm-10k cut down to `n` members on a strip of proportional width.
fn strip(n: usize) -> Scenario {
    let text = builtin("swarm-10k").unwrap().unwrap().source;
    let width = n as f64 * 0.076;
    let text = text
        .replace("count = 10000", &format!("count = {n}"))
        .replace(
            "max = [40.0, 760.0, 3.0]",
            &format!("max = [40.0, {width}, 3.0]"),
        )
        .replace("count = 500,", &format!("count = {},", n / 20))
        .replace("rows = 20", "rows = 5");
    Scenario::from_toml_str(&text, "strip.toml").unwrap()
}

#[test]
fn a_large_swarm_steps_to_the_same_bits_on_one_thread_and_on_two() {
    // In subswarms (the default) and as one flat formation.
    for subswarm in [16, 0] {
        let fly = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let mut s = strip(800);
                s.subswarms.size = subswarm;
                let mut m = Mission::new(s).unwrap();
                assert_eq!(m.formation().subswarms().is_some(), subswarm > 0);
                for _ in 0..250 {
                    if !m.step() {
                        break;
                    }
                }
                m.finish()
            })
        };
        let (one, two) = (fly(1), fly(2));
        assert!(one.frames.len() > 200);
        assert_eq!(one.frames, two.frames, "subswarm = {subswarm}");
        assert_eq!(one.events, two.events, "subswarm = {subswarm}");
    }
}

/// 320 UAVs (20 subswarms of 16) gather and fly 30 units east past two columns, with `faults`.
fn subswarm_scenario(faults: &str) -> Scenario {
    let text = format!("{}\n{faults}", include_str!("data/subswarms-320.toml"));
    Scenario::from_toml_str(&text, "subswarms.toml").unwrap()
}

#[test]
fn a_loss_is_repaired_inside_its_subswarm_and_a_depleted_subswarm_merges() {
    // A clean run first: the subswarms (the same with or without faults, which do not touch the
    // spawn) and when flight begins.
    let clean = Mission::new(subswarm_scenario("")).unwrap();
    let start = clean.formation().clone();
    let sub = start.subswarms().expect("320 UAVs fly in subswarms");
    assert_eq!(sub.count(), 20);
    let clean = clean.without_frames().run();
    assert!(clean.metrics.success, "{}", clean.outcome.reason);
    let flight = clean
        .events
        .iter()
        .find(|e| e.kind == EventKind::Phase && e.detail == "flight")
        .unwrap()
        .iteration;
    // One crash in subswarm 5; thirteen in subswarm 7, which leaves it three (below 4).
    let (five, seven) = (sub.members(5).to_vec(), sub.members(7).to_vec());
    let mut faults = format!(
        "[[faults]]\nat = {}\nuav = {}\nkind = \"crash\"\n",
        flight + 20,
        five[0]
    );
    for &m in &seven[..13] {
        faults += &format!(
            "[[faults]]\nat = {}\nuav = {m}\nkind = \"crash\"\n",
            flight + 80
        );
    }
    let mut mission = Mission::new(subswarm_scenario(&faults)).unwrap();
    assert_eq!(mission.formation(), &start);
    while mission.step() {}
    let end = mission.formation().clone();
    let r = mission.finish();
    let m = &r.metrics;
    assert!(m.success, "{}", r.outcome.reason);
    assert_eq!(m.collisions, 0);
    assert!(
        m.faults.iter().all(|f| f.recovered.is_some()),
        "{:?}",
        m.faults
    );
    assert!(
        m.formation_error.final_pct < 2.0,
        "{}",
        m.formation_error.final_pct
    );
    let repairs: Vec<_> = r
        .events
        .iter()
        .filter(|e| e.kind == EventKind::Reformation && e.iteration > 0)
        .collect();
    assert_eq!(repairs.len(), 2, "{repairs:?}");
    assert!(
        repairs[0]
            .detail
            .to_string()
            .contains("subswarm 5, without"),
        "{}",
        repairs[0].detail
    );
    // The slots listed are subswarm 5's fifteen survivors, in a 15-gon.
    let text = repairs[0].detail.to_string();
    let listed = text.split("slots=").nth(1).unwrap();
    assert_eq!(listed.split_whitespace().count(), 15);
    // Each names its subswarm (m:dx:dy:s), so the neighbours can be rebuilt from the files.
    assert!(
        listed.split_whitespace().all(|t| t.ends_with(":5")),
        "{listed}"
    );
    assert!(
        repairs[1]
            .detail
            .to_string()
            .contains("subswarm 7 merged into it"),
        "{}",
        repairs[1].detail
    );
    let after = end.subswarms().unwrap();
    assert!(!after.leaders.contains(7) && after.members(7).is_empty());
    let into = after.of(seven[13]).unwrap();
    assert!(seven[13..].iter().all(|&j| after.of(j) == Some(into)));
    let survivors = sub.members(into).iter().filter(|&&j| j != five[0]).count();
    assert_eq!(after.members(into).len(), survivors + 3);
    // Everyone else kept the slot it started with.
    for i in 0..320 {
        let s = sub.of(i).unwrap();
        if s != 5 && s != 7 && s != into {
            assert_eq!(end.offset(i), start.offset(i), "member {i}");
        }
    }
}

/// A member an obstacle is pushing lags its slot; in a large swarm its neighbours' pull leaves
/// it out, so that the lag does not spread to members the obstacle is not bending.
#[test]
fn a_large_swarms_pull_leaves_out_the_neighbours_an_obstacle_is_pushing() {
    let s = subswarm_scenario("");
    let (obstacles, eps) = (s.obstacles.clone(), s.params.epsilon_r);
    let near = |p: glam::DVec3| obstacles.iter().any(|o| o.signed_distance(p) <= eps);
    let mut m = Mission::new(s).unwrap().without_frames();
    let mut checked = 0;
    while m.step() && checked < 20 {
        let pushed = (0..320).filter(|&i| near(m.position(i))).count();
        if pushed == 0 {
            continue;
        }
        checked += 1;
        let views: Vec<_> = (0..320).filter_map(|i| m.view(i)).collect();
        for v in &views {
            assert!(v.neighbours.iter().all(|n| !near(n.position)), "{v:?}");
        }
        // Those away from the columns still pull toward their neighbours.
        assert!(views.iter().filter(|v| !v.neighbours.is_empty()).count() > 250);
    }
    assert_eq!(checked, 20, "the swarm met the columns");
}

#[test]
fn row_0_ends_as_flown_with_frames_or_without_and_its_slots_typed() {
    // Given positions (the bench swarm's): row 0 copies none of them while the mission flies,
    // with frames or without, and has them back at the end.
    let s = echelon::generate::bench_swarm(200, 16).unwrap();
    let spawn = s.given_positions().expect("given positions").to_vec();
    let fly = |m: Mission| {
        let mut m = m;
        for _ in 0..5 {
            assert!(m.step());
        }
        m.finish()
    };
    let full = fly(Mission::new(s.clone()).unwrap());
    let lean = fly(Mission::new(s).unwrap().without_frames());
    assert_eq!((full.frames.len(), lean.frames.len()), (6, 1));
    assert_eq!(full.frames[0].positions, spawn);
    assert_eq!(lean.frames[0], full.frames[0]);
    assert_eq!(lean.events, full.events);
    // The first formation's event lists every slot, typed, and reads back from its text.
    let first = &lean.events[1];
    assert_eq!(first.kind, EventKind::Reformation);
    let slots = first.detail.slots().expect("typed slots");
    assert_eq!(slots.slots.len(), 200);
    let text = first.detail.to_string();
    let back = echelon::record::Detail::parse(EventKind::Reformation, &text).unwrap();
    assert_eq!(back, first.detail);
}

/// A subswarm left below `subswarm_min` merged into its nearest even when the merged ring was
/// far wider than the layout leaves room for (eights at spacing 3 with `subswarm_min = 8`: a
/// 15-gon beside 8-gons), and its slots came down on the next subswarm's: 1,108 contacts in a
/// run that still "arrived" (found by flying generated scenarios). A merge now keeps half a
/// spacing from every other ring, or the subswarm re-forms where it is.
#[test]
fn a_merged_subswarm_keeps_clear_of_the_next_ring() {
    let text = "name = \"merge\"\nseed = 56\n[params]\nmax_iterations = 4000\n\
        [swarm]\ncount = 194\n\
        spawn = { kind = \"random_box\", min = [0.0, 0.0, 0.0], max = [20.89, 20.89, 3.0] }\n\
        [formation]\nshape = \"grid\"\nspacing = 3.0\nsubswarm = 8\nsubswarm_min = 8\n\
        [target]\nposition = [31.28, 29.61, 5.0]\ntolerance = 0.25\n\
        [[faults]]\nrandom = { count = 10, kind = \"comm_loss\", window = [78, 318] }\n";
    let s = Scenario::from_toml_str(text, "merge.toml").unwrap();
    let r = Mission::new(s).unwrap().run();
    assert!(r.metrics.success, "{}", r.outcome.reason);
    assert_eq!(r.metrics.collisions, 0);
    let separation = r.metrics.min_separation.unwrap();
    assert!(separation > 0.3, "closest pair {separation}");
}

/// Flat large swarms (`subswarm = 0`) found by flying generated scenarios: a dense formation
/// pressed its members into a cylinder (952 contacts, a member inside it for 950 rows; 4,582
/// over 8 seeds), and a small box across its way jammed the swarm. Both arrive without a
/// contact: the collision guard holds members off walls.
#[test]
fn flat_large_swarms_pass_obstacles_without_contact() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data");
    for name in ["flat-member-into-cylinder", "flat-box-jam"] {
        let s = Scenario::load(std::path::Path::new(&format!("{dir}/{name}.toml"))).unwrap();
        let r = Mission::new(s).unwrap().run();
        assert!(r.metrics.success, "{name}: {}", r.outcome.reason);
        assert_eq!(r.metrics.collisions, 0, "{name}");
    }
}

/// The open problem of flat large swarms: an obstacle in the footprint at the target stalls
/// the swarm there, its members away from the obstacle never settling. What it should do:
/// arrive without a contact. Run with `cargo test -p echelon --test large -- --ignored`.
#[test]
#[ignore = "open: a flat large swarm with an obstacle in its footprint at the target (README)"]
fn a_flat_large_swarm_settles_round_an_obstacle_at_the_target() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/open/flat-stall-at-target.toml"
    );
    let s = Scenario::load(std::path::Path::new(path)).unwrap();
    let r = Mission::new(s).unwrap().run();
    assert!(r.metrics.success, "{}", r.outcome.reason);
    assert_eq!(r.metrics.collisions, 0);
}

/// Until flat swarms settle round an obstacle in their footprint at the target (the ignored
/// test above), the stall there says what waits: the shape, not the way ("stalled 0.000 from
/// the target" had been all it said).
#[test]
fn a_stall_at_the_target_names_the_formation_error_that_holds_it() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/open");
    let path = format!("{dir}/flat-stall-at-target.toml");
    let s = Scenario::load(std::path::Path::new(&path)).unwrap();
    let r = Mission::new(s).unwrap().without_frames().run();
    assert!(!r.metrics.success);
    let reason = &r.outcome.reason;
    assert!(
        reason.starts_with("stalled 0.000 from the target, the formation error at "),
        "{reason}"
    );
    assert!(reason.ends_with("(over the 2.00 % threshold)"), "{reason}");
}

/// A large wedge whose far subswarms are still coming in when its virtual leader is at the
/// target: taking the shape there is progress too, so the stall rule waits while it improves.
/// The rule had counted only the leader's way, still since it reached the target, and stopped
/// this run 500 iterations later, some subswarms still 10–20 units off their slots. (Since
/// members stopped pushing those of other subswarms from their whole d_ij, the wedge takes its
/// shape at the target in about 60 iterations: the stall time is cut to 30 to keep the case.)
#[test]
fn a_large_swarm_still_taking_its_shape_at_the_target_is_not_stopped_by_the_stall_rule() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/wedge-297.toml");
    let mut s = Scenario::load(std::path::Path::new(path)).unwrap();
    s.params.stall_iterations = 30;
    let (target, tolerance) = (s.target, s.tolerance);
    let stall = s.params.stall_iterations;
    let s = s.with_seed(1).unwrap();
    let r = Mission::new(s).unwrap().run();
    assert!(r.metrics.success, "{}", r.outcome.reason);
    assert_eq!(r.metrics.collisions, 0);
    let there = (r.frames.iter())
        .find(|f| {
            f.virtual_leader
                .is_some_and(|v| (v - target).length() <= tolerance)
        })
        .expect("the virtual leader reaches the target")
        .iteration;
    assert!(
        r.outcome.iteration > there + stall,
        "at the target from {there}, arrived at {}",
        r.outcome.iteration
    );
}

/// A large swarm flows round obstacles, its members pushed off its slots' way where an obstacle
/// is near. Where a sphere overlaps a box's corner, the pushes of the two in the fold between
/// them had driven members into both (7,183 contacts), and one inside was pushed further in:
/// now it is pushed out, and the collision guard holds every member at least half its safety
/// distance from every wall.
#[test]
fn a_large_swarm_flowing_between_a_box_and_a_sphere_enters_neither() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/between-box-and-sphere-166.toml"
    );
    let s = Scenario::load(std::path::Path::new(path)).unwrap();
    let clear = 0.5 * 2.5 * s.params.uav_radius;
    let r = Mission::new(s).unwrap().run();
    let m = &r.metrics;
    // It does not arrive: a few members held behind the sphere never reach their slots, and
    // arrival waits for the members a wall holds (it had "arrived" at E 567 % without them).
    let stall = "stalled 0.000 from the target, the formation error at";
    assert!(r.outcome.reason.starts_with(stall), "{}", r.outcome.reason);
    assert_eq!(m.collisions, 0);
    assert!(
        m.min_obstacle_clearance.is_some_and(|c| c >= clear - 1e-9),
        "{:?} against {clear}",
        m.min_obstacle_clearance
    );
}

/// Members on their way to their slots pass those of other subswarms already in theirs: a
/// member pushes one it is not linked with only within its own nearest link's d_ij, not
/// within their whole d_ij (up to ε_r), which had made every member in place a disc the others
/// could not pass. This wedge stalled in gathering at 3.71 %, one member held 1.6 units off its
/// slot in a fold of the next subswarm's ring.
#[test]
fn a_large_wedge_gathers_past_the_subswarms_already_in_their_slots() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/wedge-297.toml");
    let s = Scenario::load(std::path::Path::new(path)).unwrap();
    let r = Mission::new(s).unwrap().run();
    assert!(r.metrics.success, "{}", r.outcome.reason);
    assert_eq!(r.metrics.collisions, 0);
}
