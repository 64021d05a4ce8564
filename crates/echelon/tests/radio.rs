//! Missions over an imperfect radio (`[comm]`): lossy and delayed links still fly the mission;
//! a member silenced by a burst of loss is declared lost, then heard again and re-formed in.

use echelon::builtin::builtin;
use echelon::record::EventKind;
use echelon::{Mission, Scenario};

/// A scenario's text with `tables` inserted before its `[swarm]` table.
fn before_swarm(text: &str, tables: &str) -> String {
    text.replacen("[swarm]", &format!("{tables}\n\n[swarm]"), 1)
}

fn with_comm(name: &str, comm: &str) -> Scenario {
    let text = before_swarm(
        &builtin(name).unwrap().unwrap().source,
        &format!("[comm]\n{comm}"),
    );
    Scenario::from_toml_str(&text, "comm.toml").unwrap()
}

/// Flies `s` at `seed`; it must arrive without a collision.
fn fly_ok(s: &Scenario, seed: u64) -> echelon::Run {
    let r = Mission::new(s.clone().with_seed(seed).unwrap())
        .unwrap()
        .run();
    assert!(r.metrics.success, "seed {seed}: {}", r.outcome.reason);
    assert_eq!(r.metrics.collisions, 0, "seed {seed}");
    r
}

#[test]
fn thirty_percent_loss_and_three_iterations_of_delay_still_fly_the_mission() {
    let s = with_comm("field-6uav-3down", "loss = 0.3\ndelay = 3");
    assert!(s.comm.loss == 0.3 && s.comm.delay == 3);
    for seed in 0..20 {
        let r = fly_ok(&s, seed);
        // The crashes are still detected from silence, heartbeat_timeout after the last arrival.
        for f in &r.metrics.faults {
            let detected = f.detected.unwrap();
            assert!(
                detected >= f.iteration + 3 && detected <= f.iteration + 3 + 3,
                "seed {seed}: {f:?}"
            );
        }
    }
}

#[test]
fn a_member_lost_to_a_burst_rejoins_when_heard_again() {
    let s = with_comm(
        "field-3uav-lt",
        "burst_p = 0.05\nburst_r = 0.15\nburst_loss = 1.0",
    );
    let mut s = s;
    s.algorithm = echelon::Algorithm::Vlt;
    let mut rejoined = 0;
    for seed in 0..10 {
        let r = Mission::new(s.clone().with_seed(seed).unwrap())
            .unwrap()
            .run();
        assert_eq!(r.metrics.collisions, 0, "seed {seed}");
        for e in r.events.iter().filter(|e| e.kind == EventKind::Rejoined) {
            rejoined += 1;
            // It was declared lost before, and a re-formation follows at once.
            let uav = e.uav.unwrap();
            assert!(r.events.iter().any(|d| d.kind == EventKind::Detected
                && d.uav == Some(uav)
                && d.iteration < e.iteration));
            assert!(
                r.events
                    .iter()
                    .any(|f| f.kind == EventKind::Reformation && f.iteration == e.iteration)
            );
        }
    }
    assert!(
        rejoined > 0,
        "bursts this long silence a member now and then"
    );
}

#[test]
fn perfect_links_are_the_default_and_comm_values_are_checked() {
    assert!(builtin("paper-5uav").unwrap().unwrap().comm.is_perfect());
    let bad = builtin("paper-5uav").unwrap().unwrap().source.replacen(
        "[swarm]",
        "[comm]\nloss = 1.5\n\n[swarm]",
        1,
    );
    let e = Scenario::from_toml_str(&bad, "bad.toml").unwrap_err();
    assert_eq!(e.key, "comm.loss");
    let bad = builtin("paper-5uav").unwrap().unwrap().source.replacen(
        "[swarm]",
        "[comm]\nburst_p = 0.1\n\n[swarm]",
        1,
    );
    assert_eq!(
        Scenario::from_toml_str(&bad, "bad.toml").unwrap_err().key,
        "comm.burst_r"
    );
}

#[test]
fn a_byzantine_member_corrupts_the_default_mode_and_not_the_resilient_one() {
    let text = builtin("field-6uav-3down").unwrap().unwrap().source;
    let i = text.find("[[faults]]").unwrap();
    let base = format!(
        "{}[[faults]]\nat = 60\nuav = 2\nkind = \"byzantine\"\nlie = \"pull\"\n",
        &text[..i]
    );
    let default = Scenario::from_toml_str(&base, "byzantine.toml").unwrap();
    let resilient = Scenario::from_toml_str(
        &base.replacen("[swarm]", "[params]\nresilient = true\n\n[swarm]", 1),
        "resilient.toml",
    )
    .unwrap();
    assert!(resilient.params.resilient);
    for seed in 0..5 {
        let d = Mission::new(default.clone().with_seed(seed).unwrap())
            .unwrap()
            .run();
        assert!(
            !d.metrics.success,
            "seed {seed}: one liar pulling the altitude down should stop the default mode"
        );
        let r = Mission::new(resilient.clone().with_seed(seed).unwrap())
            .unwrap()
            .run();
        assert!(r.metrics.success, "seed {seed}: {}", r.outcome.reason);
        assert_eq!(r.metrics.collisions, 0);
        assert!(
            r.metrics
                .formation_error
                .max_flight_pct
                .is_some_and(|e| e < 2.0),
            "seed {seed}: honest members in the 2 % band"
        );
        assert_eq!(r.metrics.faults[0].kind.as_str(), "byzantine_pull");
    }
}

/// A liar that offsets its position (ε_r sideways, 2 down) from the first iterations of
/// gathering: its neighbours bend to fit the lie before the resilient filter can tell it from
/// them by distances alone, and gathering stalled so (seeds a fault sweep drew, each once
/// failing). Each honest member checks its neighbours against the shared anchor too, where the
/// liar stays far off its slot: the swarm gathers and arrives.
#[test]
fn a_resilient_swarm_leaves_out_an_offset_liar_that_lies_from_the_start_of_gathering() {
    let text = builtin("field-6uav-3down").unwrap().unwrap().source;
    let i = text.find("[[faults]]").unwrap();
    for (seed, uav, at) in [
        (275268158265434144u64, 2, 1),
        (581432309927388244, 1, 20),
        (1441736998105198187, 1, 5),
        (4807529012860410719, 3, 1),
        (5670725149015635371, 3, 4),
    ] {
        let text = format!(
            "{}[[faults]]\nat = {at}\nuav = {uav}\nkind = \"byzantine\"\nlie = \"offset\"\n",
            &text[..i]
        )
        .replacen("[swarm]", "[params]\nresilient = true\n\n[swarm]", 1);
        let s = Scenario::from_toml_str(&text, "offset.toml").unwrap();
        let r = fly_ok(&s, seed);
        assert!(
            r.metrics
                .formation_error
                .max_flight_pct
                .is_some_and(|e| e < 2.0),
            "seed {seed}: {:?}",
            r.metrics.formation_error
        );
        assert_eq!(r.metrics.faults[0].kind.as_str(), "byzantine_offset");
    }
}

/// field-6uav-3down without its crashes, cut into `groups` for iterations `from..until`.
fn partitioned(from: u64, until: u64, groups: &str) -> Scenario {
    let text = builtin("field-6uav-3down").unwrap().unwrap().source;
    let text = before_swarm(
        &text[..text.find("[[faults]]").unwrap()],
        &format!("[[comm.partition]]\nfrom = {from}\nuntil = {until}\ngroups = {groups}"),
    );
    Scenario::from_toml_str(&text, "partition.toml").unwrap()
}

#[test]
fn two_groups_cut_apart_in_flight_keep_the_formation_by_dead_reckoning() {
    let s = partitioned(80, 200, "[[0, 1, 2]]");
    assert_eq!(s.comm.partitions[0].groups, vec![vec![0, 1, 2]]);
    for seed in 0..20 {
        let r = fly_ok(&s, seed);
        // Each group still hears its own members: no one is declared lost, and each member
        // carries the other group forward along the virtual leader's steps, which they all fly.
        assert!(
            r.events.iter().all(|e| e.kind != EventKind::Detected),
            "seed {seed}: {:?}",
            r.events
        );
        let partition = r.frames.iter().filter(|f| (80..200).contains(&f.iteration));
        let worst = partition.map(|f| f.formation_error).fold(0.0, f64::max);
        assert!(worst < 0.02, "seed {seed}: E {worst} during the partition");
    }
}

#[test]
fn a_member_cut_off_alone_is_dropped_hovers_and_rejoins_when_the_partition_heals() {
    let s = partitioned(80, 200, "[[5]]");
    let timeout = s.params.heartbeat_timeout;
    for seed in 0..20 {
        let r = fly_ok(&s, seed);
        let at = |kind: EventKind| {
            r.events
                .iter()
                .find(|e| e.kind == kind && e.uav == Some(5))
                .map(|e| e.iteration)
        };
        // Last heard at 79: lost once silent for more than the heartbeat timeout.
        assert_eq!(
            at(EventKind::Detected),
            Some(79 + timeout + 1),
            "seed {seed}"
        );
        assert_eq!(at(EventKind::Rejoined), Some(200), "seed {seed}");
        // Dropped, it holds where it was: it does not chase a formation it cannot hear.
        let held: Vec<_> = r
            .frames
            .iter()
            .filter(|f| (84..200).contains(&f.iteration))
            .map(|f| f.positions[5])
            .collect();
        assert!(held.windows(2).all(|w| w[0] == w[1]), "seed {seed}");
        let last = r.frames.last().unwrap();
        assert!(last.formation_error < 0.02, "arrives with all six in shape");
    }
}

#[test]
fn partitions_are_checked() {
    let base = builtin("paper-5uav").unwrap().unwrap().source;
    for (table, key, why) in [
        (
            "from = 50\nuntil = 50\ngroups = [[0]]",
            "comm.partition[0].until",
            "after from",
        ),
        (
            "from = 5\nuntil = 50\ngroups = [[0, 9]]",
            "comm.partition[0].groups",
            "does not exist",
        ),
        (
            "from = 5\nuntil = 50\ngroups = [[0], [1, 0]]",
            "comm.partition[0].groups",
            "two groups",
        ),
        (
            "from = 5\nuntil = 50\ngroups = []",
            "comm.partition[0].groups",
            "at least one",
        ),
        (
            "from = 5\nuntil = 50\ngroup = [[0]]",
            "comm.partition[0]",
            "unknown field",
        ),
    ] {
        let text = before_swarm(&base, &format!("[[comm.partition]]\n{table}"));
        let e = Scenario::from_toml_str(&text, "bad.toml").unwrap_err();
        assert!(e.key.starts_with(key), "{table}: {e}");
        assert!(e.reason.contains(why), "{table}: {e}");
        assert_eq!(e.file, "bad.toml");
    }
}

/// Over an imperfect radio a member flying with no other active member had no one to hear it,
/// so its silence dropped it and the mission failed with no members left: a one-UAV swarm at
/// iteration 1, the last survivor of crashes a heartbeat after the last crash (found by flying
/// generated scenarios). It flies on; the crashed are still detected.
#[test]
fn a_member_flying_alone_is_not_lost_to_its_own_silence() {
    let alone = "name = \"one\"\nseed = 1\n[swarm]\ncount = 1\npositions = [[0.0, 0.0, 1.0]]\n\
                 [target]\nposition = [10.0, 0.0, 5.0]\n[comm]\nnoise = 0.01\n";
    fly_ok(&Scenario::from_toml_str(alone, "one.toml").unwrap(), 1);
    let survivor = "name = \"survivor\"\nseed = 1\n[swarm]\ncount = 3\n\
        positions = [[0.0, 0.0, 1.0], [1.5, 0.0, 1.0], [0.0, 1.5, 1.0]]\n\
        [target]\nposition = [20.0, 0.0, 5.0]\n[comm]\nloss = 0.05\n\
        [[faults]]\nat = 100\nuav = 1\nkind = \"crash\"\n\
        [[faults]]\nat = 120\nuav = 2\nkind = \"crash\"\n";
    let r = fly_ok(
        &Scenario::from_toml_str(survivor, "survivor.toml").unwrap(),
        1,
    );
    let detected: Vec<_> = (r.events.iter())
        .filter(|e| e.kind == EventKind::Detected)
        .map(|e| e.uav)
        .collect();
    assert_eq!(detected, [Some(1), Some(2)]);
}

/// The resilient mode in a formation tighter than ε_r (spacing 1.2 against 1.5): a neighbour
/// claimed beyond sensing range was "corrected" to the nearest body the member sensed, an honest
/// neighbour of its own, so the pull chased the wrong members and gathering never settled (0 of
/// 5 seeds arrived; found by flying generated scenarios). Only a sensed body that no
/// neighbour's claim is at can stand in for a claim now.
#[test]
fn a_resilient_formation_tighter_than_the_sensing_range_settles() {
    let text = "name = \"tight\"\nseed = 2\n[params]\nmax_iterations = 2000\nresilient = true\n\
        [swarm]\ncount = 6\n\
        spawn = { kind = \"random_box\", min = [0.0, 0.0, 0.0], max = [6.0, 6.0, 3.0] }\n\
        [formation]\nspacing = 1.2\n[target]\nposition = [28.0, 12.0, 5.0]\n";
    let s = Scenario::from_toml_str(text, "tight.toml").unwrap();
    for seed in 0..5 {
        let r = fly_ok(&s, seed);
        assert!(
            r.metrics
                .formation_error
                .max_flight_pct
                .is_some_and(|e| e < 2.0),
            "seed {seed}"
        );
    }
}

/// Radio noise of 0.02 (the README's own example value) held every member's altitude a few
/// hundredths off z*, never within the gathering's 1 mm: 3 of 20 seeds of field-6uav-3down
/// gathered (found by flying generated scenarios). Over a noisy radio the gathering ends within
/// three standard deviations of the noise.
#[test]
fn a_noisy_radio_still_gathers_and_arrives() {
    let s = with_comm("field-6uav-3down", "noise = 0.02");
    for seed in 0..5 {
        let r = fly_ok(&s, seed);
        assert!(r.metrics.phases.gathering.iterations < 100, "seed {seed}");
    }
}

/// LT over bursts of total loss: the leader UAV, silent but flying, is not lost (its
/// followers keep its last state and follow on when it is heard again). It was declared lost,
/// and the mission failed on "leader lost" with no fault (0 of 10 seeds; VLT 10 of 10). A
/// leader that does fail still ends the mission (`leader-loss`).
#[test]
fn an_lt_leader_silenced_by_a_burst_is_not_lost() {
    let s = with_comm(
        "field-3uav-lt",
        "burst_p = 0.05\nburst_r = 0.1\nburst_loss = 1.0",
    );
    for seed in 0..3 {
        let r = fly_ok(&s, seed);
        assert!(r.metrics.faults.is_empty());
        let leader = r.lt_leader;
        assert!(leader.is_some());
        let lost = |e: &&echelon::record::Event| e.kind == EventKind::Detected && e.uav == leader;
        assert!(
            !r.events.iter().any(|e| lost(&e)),
            "seed {seed}: the leader declared lost"
        );
    }
    let mut ll = builtin("leader-loss").unwrap().unwrap();
    ll.algorithm = echelon::Algorithm::Lt;
    let r = Mission::new(ll).unwrap().run();
    assert!(
        !r.metrics.success && r.outcome.reason.contains("leader 0 lost"),
        "{}",
        r.outcome.reason
    );
}

/// Two members silenced at once by one burst: no one is left who has not heard, so no one is
/// lost. Both were declared lost, and the mission ended on "no members left" while both flew
/// (9 of 10 seeds).
#[test]
fn two_members_silent_to_each_other_are_not_both_lost() {
    let text = "name = \"two-burst\"\nseed = 1\n[swarm]\ncount = 2\n\
        spawn = { kind = \"random_box\", min = [0.0, 0.0, 0.0], max = [4.0, 4.0, 0.0] }\n\
        [target]\nposition = [20.0, 20.0, 5.0]\n\
        [comm]\nburst_p = 0.2\nburst_r = 0.2\nburst_loss = 1.0\n";
    let s = Scenario::from_toml_str(text, "two-burst.toml").unwrap();
    for seed in 0..3 {
        fly_ok(&s, seed);
    }
}
