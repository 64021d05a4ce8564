//! Distributed coordination end to end: every member its own virtual leader, its own E and its
//! own detection of losses, from what its neighbours tell it. It ends as the centralised
//! reading does on the built-ins, agrees exactly where every member hears the same, stays
//! deterministic at any thread count, refutes a false suspicion, and refuses what it does not
//! model.

use echelon::builtin::{BUILTINS, builtin};
use echelon::record::EventKind;
use echelon::{Coordination, Mission, Run, Scenario};

fn distributed(mut s: Scenario) -> Scenario {
    s.params.coordination = Coordination::Distributed;
    s
}

fn fly(s: Scenario) -> Run {
    Mission::new(s).unwrap().run()
}

fn scenario(text: &str) -> Scenario {
    Scenario::from_toml_str(text, "inline.toml").unwrap()
}

#[test]
fn the_small_builtins_end_as_in_the_centralised_mode_without_collision() {
    for (name, _, _) in BUILTINS {
        let s = builtin(name).unwrap().unwrap();
        let seeds = 0..50;
        for seed in seeds {
            let s = s.clone().with_seed(seed).unwrap();
            let (c, d) = (fly(s.clone()), fly(distributed(s)));
            let m = &d.metrics;
            assert_eq!(
                m.success, c.metrics.success,
                "{name} seed {seed}: {} against {}",
                d.outcome.reason, c.outcome.reason
            );
            assert_eq!(m.collisions, 0, "{name} seed {seed}");
            if m.success {
                for f in &m.faults {
                    assert!(f.recovered.is_some(), "{name} seed {seed}: {f:?}");
                }
            }
            let a = m
                .agreement
                .expect("distributed runs report their agreement");
            assert_eq!(a.late_members, 0, "{name} seed {seed}: perfect links");
            assert!(
                c.metrics.agreement.is_none(),
                "centralised: no such figures"
            );
        }
    }
}

#[test]
fn members_that_hear_the_same_hold_the_same_estimates() {
    // Perfect links in a complete graph: every member receives the same states, so every
    // estimate of the virtual leader and of E is the same, at every row.
    for name in ["field-6uav-3down", "paper-5uav", "narrow-gap"] {
        let d = fly(distributed(builtin(name).unwrap().unwrap()));
        let a = d.metrics.agreement.unwrap();
        assert!(a.virtual_leader_spread_max < 1e-9, "{name}: {a:?}");
        assert_eq!(a.error_spread_max, 0.0, "{name}: {a:?}");
        assert_eq!(a.virtual_leader_disagree_iterations_max, 0, "{name}");
        assert!(d.metrics.success, "{name}: {}", d.outcome.reason);
    }
}

/// The 3-down mission over a lossy, delayed radio with a partition, in distributed mode.
fn lossy() -> Scenario {
    let base = builtin("field-6uav-3down").unwrap().unwrap();
    let text = format!(
        "{}\n[params]\ncoordination = \"distributed\"\n\n[comm]\nloss = 0.3\ndelay = 1\n\
         delay_jitter = 1\n\n[[comm.partition]]\nfrom = 120\nuntil = 140\n\
         groups = [[0, 1, 2], [3, 4, 5]]\n",
        base.source
    );
    scenario(&text)
}

#[test]
fn a_lossy_distributed_run_is_the_same_bits_on_one_thread_and_on_two() {
    let fly_on = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| fly(lossy()))
    };
    let (one, two, again) = (fly_on(1), fly_on(2), fly_on(2));
    assert!(one.frames.len() > 100);
    assert_eq!(one.frames, two.frames);
    assert_eq!(one.events, two.events);
    assert_eq!(two.frames, again.frames, "the same seed twice");
    let other = fly(lossy().with_seed(8).unwrap());
    assert_ne!(one.frames, other.frames, "the seed changed nothing");
}

#[test]
fn a_silence_shorter_than_the_agreement_is_refuted_and_a_longer_one_drops_and_rejoins() {
    // Member 5 cut off for `cut` iterations in flight, then heard again (the 3-down mission
    // without its crashes, which come last in the file).
    let cut_off = |cut: u64, coordination: &str| {
        let base = builtin("field-6uav-3down").unwrap().unwrap();
        let no_faults = base.source.split("[[faults]]").next().unwrap();
        let text = format!(
            "{}\n[params]\ncoordination = \"{coordination}\"\n\n[comm]\n\
             [[comm.partition]]\nfrom = 100\nuntil = {}\ngroups = [[0, 1, 2, 3, 4], [5]]\n",
            no_faults,
            100 + cut
        );
        let r = fly(scenario(&text));
        assert!(r.metrics.success, "{}", r.outcome.reason);
        let of = |kind| {
            r.events
                .iter()
                .filter(|e| e.kind == kind && e.uav == Some(5))
                .count()
        };
        (of(EventKind::Detected), of(EventKind::Rejoined))
    };
    // Silent past the heartbeat (3) but heard again before the deadline (notice + 5): the
    // news refutes the notice, and no one re-forms.
    assert_eq!(cut_off(5, "distributed"), (0, 0));
    assert_eq!(
        cut_off(5, "centralised"),
        (1, 1),
        "the centralised rule re-forms twice"
    );
    // Silent past the deadline: dropped, then taken back once heard by a majority.
    assert_eq!(cut_off(30, "distributed"), (1, 1));
}

/// A Byzantine member under distributed coordination lies in what it says of the swarm too
/// (its estimate off as its position is, its E as large as its lie): believed, its E alone
/// holds every member's virtual leader. The resilient mode keeps its estimates out as it keeps
/// its position out: the swarm arrives in the 2 % band, and the estimates agree.
#[test]
fn the_resilient_mode_keeps_a_liars_estimates_out_of_a_distributed_swarm() {
    let text = builtin("field-6uav-3down").unwrap().unwrap().source;
    let cut = &text[..text.find("[[faults]]").unwrap()];
    for lie in ["offset", "random", "pull"] {
        let text =
            format!("{cut}[[faults]]\nat = 60\nuav = 2\nkind = \"byzantine\"\nlie = \"{lie}\"\n")
                .replacen("[swarm]", "[params]\nresilient = true\n\n[swarm]", 1);
        let s = distributed(scenario(&text));
        for seed in 0..3 {
            let r = fly(s.clone().with_seed(seed).unwrap());
            let m = &r.metrics;
            assert!(m.success, "{lie} seed {seed}: {}", r.outcome.reason);
            assert_eq!(m.collisions, 0, "{lie} seed {seed}");
            let e = m.formation_error.max_flight_pct.unwrap();
            assert!(e < 2.0, "{lie} seed {seed}: E {e} %");
            let a = m.agreement.unwrap();
            assert!(
                a.virtual_leader_spread_max < 1e-9,
                "{lie} seed {seed}: {a:?}"
            );
        }
    }
}

#[test]
fn leader_tracking_without_its_leader_fails_in_distributed_mode_too() {
    let d = fly(distributed(builtin("leader-loss").unwrap().unwrap()));
    assert!(!d.metrics.success);
    assert!(d.outcome.reason.contains("lost"), "{}", d.outcome.reason);
}

#[test]
fn what_distributed_mode_does_not_model_is_refused_naming_the_key() {
    let base = builtin("paper-5uav").unwrap().unwrap();
    let big = base.source.replace("count = 5", "count = 65").replace(
        "[swarm]",
        "[params]\ncoordination = \"distributed\"\n\n[swarm]",
    );
    let e = Scenario::from_toml_str(&big, "big.toml").unwrap_err();
    assert_eq!(
        (e.file.as_str(), e.key.as_str()),
        ("big.toml", "params.coordination")
    );
    assert!(e.reason.contains("up to 64"), "{}", e.reason);
    // Built in code past the loader, refused by the mission.
    let mut s = builtin("field-6uav-3down").unwrap().unwrap();
    s.count = 65;
    s = distributed(s);
    assert!(Mission::new(s).is_err_and(|e| e.key == "params.coordination"));
}
