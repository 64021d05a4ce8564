//! Replicas: a swarm of per-member replicas and an observer, exchanging states in
//! lock-step the way the networked processes do, take the simulator's every decision. The
//! network only carries these same states, so this pins the networked swarm's behaviour
//! without a network.

use echelon::builtin::builtin;
use echelon::faults::{FaultKind, schedule};
use echelon::mission::{Heard, Role, Saying};
use echelon::record::EventKind;
use echelon::world::Status;
use echelon::{Algorithm, Coordination, Mission, Run, Scenario};

/// Member i's state as its process sends it after a step.
fn state(m: &Mission, i: usize) -> Heard {
    Heard {
        iteration: m.iteration(),
        position: m.position(i),
        leader: m.virtual_leader(),
    }
}

/// What member i's process sends after a step: its state, and (distributed coordination) what
/// it says beside it.
fn sent(m: &Mission, i: usize) -> (Heard, Option<Saying>) {
    (state(m, i), m.saying(i))
}

/// One real-time step of the members' processes: each hears the states (and sayings) of those
/// in `carried`, then steps; `states` becomes what each sent.
fn members_step(
    members: &mut [Mission],
    states: &mut [(Heard, Option<Saying>)],
    carried: &[usize],
) {
    for m in members.iter_mut() {
        for &j in carried {
            m.hear(j, states[j].0);
            if let Some(saying) = &states[j].1 {
                m.hear_saying(j, saying.clone());
            }
        }
    }
    for (i, m) in members.iter_mut().enumerate() {
        m.step();
        states[i] = sent(m, i);
    }
}

/// Flies `scenario` as one replica per member plus an observer, in lock-step: before step t
/// every member whose fault is due at t is gone (killed just after it reported iteration
/// t − 1, as `echelon swarm` does), and the live members hear each other's states of t − 1.
fn lock_step(scenario: &Scenario) -> Run {
    let every_saying_held = |t: u64, apart: &[usize]| {
        assert!(apart.is_empty(), "t {t}: {apart:?} said otherwise");
    };
    lock_step_with(scenario, 0, |_, _| false, every_saying_held).0
}

/// As `lock_step`, with `grace`, where the process of member i misses the tick of t when
/// `deaf(t, i)` (it hears no one then, while the observer is told it heard everyone);
/// `check(t, apart)` is called after each observer step with the members whose sayings were
/// not what the observer's replica of them held. Returns the observer's run and the members
/// still flying.
fn lock_step_with(
    scenario: &Scenario,
    grace: u64,
    deaf: impl Fn(u64, usize) -> bool,
    mut check: impl FnMut(u64, &[usize]),
) -> (Run, Vec<Option<Mission>>) {
    let n = scenario.count;
    let faults = schedule(&scenario.faults, n, scenario.seed);
    let replica = |role| Mission::replica(scenario.clone(), role, grace).unwrap();
    let mut members: Vec<Option<Mission>> =
        (0..n).map(|i| Some(replica(Role::Member(i)))).collect();
    let mut observer = replica(Role::Observer);
    let mut states: Vec<Option<(Heard, Option<Saying>)>> = members
        .iter()
        .enumerate()
        .map(|(i, m)| m.as_ref().map(|m| sent(m, i)))
        .collect();
    for t in 1.. {
        for f in faults.iter().filter(|f| f.at == t) {
            members[f.uav] = None;
            states[f.uav] = None;
        }
        for (i, m) in members.iter_mut().enumerate() {
            let Some(m) = m.as_mut().filter(|_| !deaf(t, i)) else {
                continue;
            };
            // Every live member's state of the last step, its own among them (the tick's),
            // and what it said beside it.
            for (j, s) in states.iter().enumerate() {
                if let Some((s, saying)) = s {
                    m.hear(j, *s);
                    if let Some(saying) = saying {
                        m.hear_saying(j, saying.clone());
                    }
                }
            }
        }
        for (i, slot) in members.iter_mut().enumerate() {
            states[i] = slot.as_mut().map(|m| {
                m.step();
                sent(m, i)
            });
        }
        // What the members heard this step (everyone alive at t), then where they ended.
        let heard: Vec<usize> = (0..n).filter(|&j| members[j].is_some()).collect();
        observer.talked(&heard);
        let live = states.iter().enumerate();
        let (going, apart) = observe_apart(
            &mut observer,
            live.filter_map(|(j, s)| Some((j, s.as_ref()?))),
        );
        check(t, &apart);
        if !going {
            break;
        }
    }
    (observer.finish(), members)
}

/// The observer's step: it hears the states the members' step ended in, steps, and then takes
/// what each member said beside its state, for the next step to start from (as the swarm's
/// observer does). Returns whether its mission goes on, and the members whose sayings were not
/// what the observer's replica of them held, bit for bit.
fn observe_apart<'a>(
    observer: &mut Mission,
    states: impl Iterator<Item = (usize, &'a (Heard, Option<Saying>))> + Clone,
) -> (bool, Vec<usize>) {
    for (j, (s, _)) in states.clone() {
        observer.hear(j, *s);
    }
    let going = observer.step();
    let mut apart = Vec::new();
    for (j, (_, saying)) in states {
        if let Some(saying) = saying {
            if observer.saying(j).as_ref() != Some(saying) {
                apart.push(j);
            }
            observer.hear_saying(j, saying.clone());
        }
    }
    (going, apart)
}

/// As `observe_apart`, where every member's process heard what the observer's replica of it
/// heard: each says what the replica holds.
fn observe<'a>(
    observer: &mut Mission,
    states: impl Iterator<Item = (usize, &'a (Heard, Option<Saying>))> + Clone,
) -> bool {
    let (going, apart) = observe_apart(observer, states);
    let t = observer.iteration();
    assert!(apart.is_empty(), "t {t}: {apart:?} said otherwise");
    going
}

fn same_as_simulator(scenario: Scenario) {
    let expected = Mission::new(scenario.clone()).unwrap().run();
    let got = lock_step(&scenario);
    let name = &scenario.name;
    assert_eq!(got.outcome, expected.outcome, "{name}");
    assert_eq!(got.events, expected.events, "{name}");
    assert_eq!(got.frames.len(), expected.frames.len(), "{name}");
    for (g, e) in got.frames.iter().zip(&expected.frames) {
        assert_eq!(g.positions, e.positions, "{name} row {}", e.iteration);
        assert_eq!(g.status, e.status, "{name} row {}", e.iteration);
        assert_eq!(
            g.virtual_leader, e.virtual_leader,
            "{name} row {}",
            e.iteration
        );
        assert_eq!(
            g.formation_error.to_bits(),
            e.formation_error.to_bits(),
            "{name} row {}",
            e.iteration
        );
    }
    let (mut g, mut e) = (got.metrics, expected.metrics);
    g.wall_time_s = 0.0;
    e.wall_time_s = 0.0;
    g.planning_time_s = 0.0;
    e.planning_time_s = 0.0;
    assert_eq!(g, e, "{name}");
}

#[test]
fn lock_step_replicas_with_real_crashes_fly_the_simulators_mission_bit_for_bit() {
    let s = builtin("field-6uav-3down").unwrap().unwrap();
    assert_eq!(schedule(&s.faults, s.count, s.seed).len(), 3);
    same_as_simulator(s.clone());
    same_as_simulator(s.with_seed(11).unwrap());
}

/// A member's process in distributed coordination (VLT) flies only itself: after a step the
/// others are where they last said they were, and its own move is its own.
fn flies_only_itself(scenario: &Scenario) {
    let n = scenario.count;
    let mut members: Vec<Mission> = (0..n)
        .map(|i| Mission::replica(scenario.clone(), Role::Member(i), 0).unwrap())
        .collect();
    let states: Vec<_> = (0..n).map(|i| state(&members[i], i)).collect();
    for (i, m) in members.iter_mut().enumerate() {
        assert_eq!(m.solo(), Some(i));
        for (j, s) in states.iter().enumerate() {
            m.hear(j, *s);
            m.hear_saying(j, m.saying(j).unwrap());
        }
        m.step();
        assert_ne!(m.position(i), states[i].position, "member {i} moved");
        for (j, s) in states.iter().enumerate().filter(|(j, _)| *j != i) {
            assert_eq!(m.position(j), s.position, "member {i}'s process moved {j}");
        }
    }
}

#[test]
fn lock_step_replicas_fly_the_simulators_distributed_coordination_bit_for_bit() {
    // Every replica keeps every member's estimates from the states the tick carries, as the
    // simulator does from its radio: the losses, the notices and the re-formation agree.
    for name in ["field-6uav-3down", "paper-5uav"] {
        let mut s = builtin(name).unwrap().unwrap();
        s.params.coordination = Coordination::Distributed;
        flies_only_itself(&s);
        same_as_simulator(s.clone());
        same_as_simulator(s.with_seed(11).unwrap());
    }
    let mut lt = builtin("field-3uav-lt").unwrap().unwrap();
    lt.algorithm = Algorithm::Lt;
    lt.params.coordination = Coordination::Distributed;
    flies_only_itself(&lt);
    same_as_simulator(lt.clone());
    // LT with a crash among the followers: they detect and re-form by their own notices.
    let leader = Mission::new(lt.clone()).unwrap().run().lt_leader.unwrap();
    let text = format!(
        "{}\n[[faults]]\nat = 150\nuav = {}\nkind = \"crash\"\n",
        lt.source,
        (leader + 1) % lt.count
    );
    let mut crash = Scenario::from_toml_str(&text, "lt-crash.toml").unwrap();
    crash.algorithm = Algorithm::Lt;
    crash.params.coordination = Coordination::Distributed;
    assert_eq!(crash.faults.len(), 1);
    same_as_simulator(crash);
}

#[test]
fn lock_step_replicas_match_the_simulator_for_lt_and_for_comm_loss() {
    let mut lt = builtin("field-3uav-lt").unwrap().unwrap();
    lt.algorithm = Algorithm::Lt;
    same_as_simulator(lt);
    // A comm-lost member stops (its process is stopped): the observer records it frozen with
    // its true status, where the simulator flies its failsafe, so only the survivors' decisions
    // are compared here.
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/field-6uav-3down.toml"
    ))
    .unwrap();
    let text = text.replacen(
        "uav = 3\nkind = \"crash\"",
        "uav = 3\nkind = \"comm_loss\"",
        1,
    );
    let s = Scenario::from_toml_str(&text, "comm-loss.toml").unwrap();
    assert!(
        schedule(&s.faults, s.count, s.seed)
            .iter()
            .any(|f| f.kind == FaultKind::CommLoss)
    );
    let run = lock_step(&s);
    assert!(run.metrics.success, "{}", run.outcome.reason);
    assert_eq!(run.metrics.collisions, 0);
    assert!(run.metrics.faults.iter().all(|f| f.recovered.is_some()));
    let last = run.frames.last().unwrap();
    for f in schedule(&s.faults, s.count, s.seed) {
        let expected = match f.kind {
            FaultKind::CommLoss => Status::CommLost,
            _ => Status::Crashed,
        };
        assert_eq!(last.status[f.uav], expected);
    }
}

/// As `lock_step` but in real time, without faults: the tick of t does not carry the states of
/// t − 1 that `late(t, j)` says missed its deadline, so no member hears them; the observer
/// records every state of t, late or not (it waits for late ones). After every step every
/// member's replica holds the same φ_i of every member, and the same virtual leader, bit for
/// bit, as the observer: each predicts a late member's move exactly as it made it. A member
/// that flies only itself (distributed coordination) predicts no one: its own φ and its own
/// estimate of the virtual leader are the observer's of it, bit for bit.
fn with_deadlines(scenario: &Scenario, grace: u64, late: impl Fn(u64, usize) -> bool) -> Run {
    let n = scenario.count;
    let replica = |role| Mission::replica(scenario.clone(), role, grace).unwrap();
    let mut members: Vec<Mission> = (0..n).map(|i| replica(Role::Member(i))).collect();
    let mut observer = replica(Role::Observer);
    let mut states: Vec<(Heard, Option<Saying>)> = (0..n).map(|i| sent(&members[i], i)).collect();
    for t in 1.. {
        let carried: Vec<usize> = (0..n).filter(|&j| !late(t, j)).collect();
        members_step(&mut members, &mut states, &carried);
        observer.talked(&carried);
        let going = observe(&mut observer, states.iter().enumerate());
        for (k, m) in members.iter().enumerate() {
            if m.solo() == Some(k) {
                let (got, want) = (m.local_phi(k), observer.local_phi(k));
                assert_eq!(got.to_bits(), want.to_bits(), "t {t}: member {k}'s φ");
                assert_eq!(m.estimate(k), observer.estimate(k), "t {t}: member {k}");
                continue;
            }
            assert_eq!(
                m.virtual_leader(),
                observer.virtual_leader(),
                "t {t}: replica {k}"
            );
            for j in 0..n {
                assert_eq!(m.status(j), Status::Active, "t {t}: replica {k} lost {j}");
                let (got, want) = (m.local_phi(j), observer.local_phi(j));
                assert_eq!(
                    got.to_bits(),
                    want.to_bits(),
                    "t {t}: replica {k}, φ of {j}"
                );
            }
        }
        if !going {
            break;
        }
    }
    observer.finish()
}

#[test]
fn after_a_missed_deadline_every_replica_predicts_the_late_move_and_all_hold_one_swarm() {
    // Member 2 misses every ninth deadline; member 4 two in a row, within the grace.
    let late = |t: u64, j: usize| (j == 2 && t % 9 == 4) || (j == 4 && (300..302).contains(&t));
    let paper = builtin("paper-5uav").unwrap().unwrap();
    // A scan too: its coverage, which decides its repair passes, is made of every move.
    let mut scan = builtin("scan-field").unwrap().unwrap();
    scan.faults.clear();
    // And with distributed coordination: every replica keeps everyone's estimates alike.
    let mut own = builtin("paper-5uav").unwrap().unwrap();
    own.params.coordination = Coordination::Distributed;
    for s in [paper, scan, own] {
        assert!(s.faults.is_empty());
        let run = with_deadlines(&s, 2, late);
        assert!(run.metrics.success, "{}: {}", s.name, run.outcome.reason);
        assert_eq!(run.metrics.collisions, 0, "{}", s.name);
        // Nobody was taken for lost, and the late member's move of 12, which missed the tick
        // of 13, stands in the record.
        assert!(!run.events.iter().any(|e| e.kind == EventKind::Detected));
        let row = |t: u64| {
            &run.frames
                .iter()
                .find(|f| f.iteration == t)
                .unwrap()
                .positions
        };
        assert_ne!(row(11)[2], row(12)[2], "{}", s.name);
    }
}

#[test]
fn replicas_refuse_what_the_network_cannot_make_real() {
    let text = |extra: &str| {
        format!(
            "name = \"x\"\n[swarm]\ncount = 4\nspawn = {{ kind = \"random_box\", min = [0.0, 0.0, 0.0], max = [4.0, 4.0, 2.0] }}\n[target]\nposition = [10.0, 0.0, 5.0]\n{extra}"
        )
    };
    let lossy = Scenario::from_toml_str(&text("[comm]\nloss = 0.1\n"), "lossy.toml").unwrap();
    let e = Mission::replica(lossy, Role::Observer, 0).err().unwrap();
    assert_eq!((e.file.as_str(), e.key.as_str()), ("lossy.toml", "comm"));
    let liar = Scenario::from_toml_str(
        &text("[[faults]]\nat = 5\nuav = 1\nkind = \"byzantine\"\n"),
        "liar.toml",
    )
    .unwrap();
    let e = Mission::replica(liar, Role::Member(0), 0).err().unwrap();
    assert_eq!(e.key, "faults");
    let ok = Scenario::from_toml_str(&text(""), "ok.toml").unwrap();
    let e = Mission::replica(ok, Role::Member(4), 0).err().unwrap();
    assert_eq!(e.key, "count");
}

/// Flies `scenario` as members that fly only themselves, in real time without faults, for 600
/// steps: the tick of t does not carry the states `late(t, j)` says missed it. Returns each
/// member's process's membership changes (iteration, kind, member), its formation at the end
/// (its members and their slots) and its virtual leader after each step.
#[allow(clippy::type_complexity)]
fn solo_runs(
    scenario: &Scenario,
    late: impl Fn(u64, usize) -> bool,
) -> Vec<(
    Vec<(u64, EventKind, Option<usize>)>,
    Vec<(usize, Option<glam::DVec2>)>,
    Vec<Option<glam::DVec3>>,
)> {
    let n = scenario.count;
    let replica = |role| Mission::replica(scenario.clone(), role, 2).unwrap();
    let mut members: Vec<Mission> = (0..n).map(|i| replica(Role::Member(i))).collect();
    let mut states: Vec<(Heard, Option<Saying>)> = (0..n).map(|i| sent(&members[i], i)).collect();
    let mut leaders = vec![Vec::new(); n];
    for t in 1..=600 {
        let carried: Vec<usize> = (0..n).filter(|&j| !late(t, j)).collect();
        members_step(&mut members, &mut states, &carried);
        for (seen, m) in leaders.iter_mut().zip(&members) {
            seen.push(m.virtual_leader());
        }
    }
    let changes = [EventKind::Detected, EventKind::Rejoined];
    members
        .iter()
        .zip(leaders)
        .map(|(m, leaders)| {
            let events = (m.events().iter())
                .filter(|e| changes.contains(&e.kind))
                .map(|e| (e.iteration, e.kind, e.uav))
                .collect();
            let f = m.formation();
            (
                events,
                f.members().iter().map(|&j| (j, f.offset(j))).collect(),
                leaders,
            )
        })
        .collect()
}

/// A member whose own states miss the tick for longer than the heartbeat, while it still hears
/// everyone, is dropped by the others and taken back when they hear it again. It holds no
/// notice against itself (it knows it is alive), so it follows the notices the others say they
/// hold against it, and their news of it: its process drops and takes back its own member at the
/// same iterations as theirs do (before, it never dropped itself, and flew on in a formation the
/// others had left).
#[test]
fn a_member_the_others_drop_for_silence_drops_itself_and_rejoins_with_them() {
    let mut s = builtin("paper-5uav").unwrap().unwrap();
    s.params.coordination = Coordination::Distributed;
    let runs = solo_runs(&s, |t, j| j == 2 && (100..125).contains(&t));
    let (events, _, _) = &runs[0];
    assert!(
        events
            .iter()
            .any(|e| e.1 == EventKind::Detected && e.2 == Some(2))
    );
    assert!(
        events
            .iter()
            .any(|e| e.1 == EventKind::Rejoined && e.2 == Some(2))
    );
    for (k, (e, _, _)) in runs.iter().enumerate() {
        assert_eq!(e, events, "member {k}'s process");
    }
}

/// Taken back, it re-forms with the others in one frame: each re-forms round its own anchor
/// (and plans from it), so while dropped the member's process follows the formation's
/// estimate as the members say it, instead of flying on with its own (before, its estimate and
/// theirs had parted while its states were lost, and the slots they settled on differed in
/// the third digit); it holds no estimate of its own then, so it pulls no one's once back.
/// Every process ends with the same slots, and from the step that takes it back on holds the
/// same virtual leader, bit for bit.
#[test]
fn a_member_the_others_drop_for_silence_takes_their_slots_when_it_rejoins() {
    let mut s = builtin("paper-5uav").unwrap().unwrap();
    s.params.coordination = Coordination::Distributed;
    let runs = solo_runs(&s, |t, j| j == 2 && (100..125).contains(&t));
    let rejoined = (runs[0].0.iter())
        .find(|e| e.1 == EventKind::Rejoined)
        .map(|e| e.0 as usize)
        .expect("taken back");
    for (k, (_, f, leaders)) in runs.iter().enumerate() {
        assert_eq!(
            f, &runs[0].1,
            "member {k}'s process flies another formation"
        );
        // Rows are steps 1, 2, ...: from the step that took it back on.
        let (mine, theirs) = (&leaders[rejoined - 1..], &runs[0].2[rejoined - 1..]);
        if let Some(t) = (0..mine.len()).find(|&t| mine[t] != theirs[t]) {
            panic!(
                "member {k}'s virtual leader after step {}: {:?} against {:?}",
                rejoined + t,
                mine[t],
                theirs[t]
            );
        }
    }
}

/// In real time a member's process can miss ticks (it steps hearing no one, not even its own
/// state) while the ticks' lists say it heard everyone. Then what it holds is not what the
/// observer's replica of it holds (its E window lacks the others' values of that step, its
/// news is a step older), and a replica would stay apart from it until the window aged out.
/// The observer takes what it said instead: from the step after the ticks it missed, its replica
/// holds what the member holds, bit for bit, and every member's own mission ends where the
/// observer's does.
#[test]
fn the_observer_holds_what_a_member_that_missed_ticks_holds() {
    let mut s = builtin("field-6uav-3down").unwrap().unwrap();
    s.params.coordination = Coordination::Distributed;
    // Member 3's process misses the two ticks before the first loss's deadline (188).
    let deaf = |t: u64, i: usize| i == 3 && (186..188).contains(&t);
    let only_while_deaf = |t: u64, apart: &[usize]| {
        let expected: &[usize] = if deaf(t, 3) { &[3] } else { &[] };
        assert_eq!(apart, expected, "t {t}");
    };
    let (run, members) = lock_step_with(&s, 2, deaf, only_while_deaf);
    let o = &run.outcome;
    assert!(o.success, "{}", o.reason);
    for (k, m) in members.iter().enumerate() {
        let Some(m) = m else { continue };
        let got = m.outcome().map(|g| (g.iteration, g.success));
        assert_eq!(got, Some((o.iteration, true)), "member {k}");
    }
}
