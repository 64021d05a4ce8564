//! Vehicles with inertia, end to end: the double integrator and both quadrotor airframes fly
//! the paper's mission; wind, turbulence and navigation error keep the bits deterministic; a
//! lost motor is a crash that physics decides; bad `[vehicle]` and `[environment]` tables are
//! refused by name.

use echelon::builtin::builtin;
use echelon::faults::FaultKind;
use echelon::record::EventKind;
use echelon::{Mission, Run, Scenario};

/// The 3-down mission with `tables` appended.
fn with(tables: &str) -> Scenario {
    let base = builtin("field-6uav-3down").unwrap().unwrap();
    Scenario::from_toml_str(&format!("{}\n{tables}", base.source), "vehicles.toml").unwrap()
}

fn fly(s: Scenario) -> Run {
    Mission::new(s).unwrap().run()
}

#[test]
fn every_model_flies_the_three_down_mission_to_the_target() {
    for tables in [
        "[vehicle]\nmodel = \"double_integrator\"\n",
        "[vehicle]\nmodel = \"quadrotor\"\n",
        "[vehicle]\nmodel = \"quadrotor\"\nairframe = \"x500\"\n",
    ] {
        let run = fly(with(tables));
        assert!(run.metrics.success, "{tables}: {}", run.outcome.reason);
        assert_eq!(run.metrics.collisions, 0, "{tables}");
        let reports = &run.metrics.faults;
        assert_eq!(reports.len(), 3);
        assert!(reports.iter().all(|r| r.recovered.is_some()), "{tables}");
    }
}

#[test]
fn wind_turbulence_and_navigation_error_are_the_same_bits_at_any_thread_count() {
    let windy = || {
        with(
            "[vehicle]\nmodel = \"quadrotor\"\n\n[environment]\nwind = [1.0, 0.5, 0.0]\n\
             turbulence = \"light\"\ngps_sigma = 0.01\ngps_walk = 0.002\n",
        )
    };
    let fly_on = |threads: usize, s: Scenario| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| fly(s))
    };
    let (one, two) = (fly_on(1, windy()), fly_on(2, windy()));
    assert!(one.metrics.success, "{}", one.outcome.reason);
    assert_eq!(one.frames, two.frames);
    assert_eq!(one.events, two.events);
    let calm = fly(with("[vehicle]\nmodel = \"quadrotor\"\n"));
    assert_ne!(one.frames, calm.frames, "the air changed nothing");
    let other = fly(windy().with_seed(8).unwrap());
    assert_ne!(
        one.frames[1..],
        other.frames[1..],
        "the seed changed nothing"
    );
}

#[test]
fn a_lost_motor_flips_the_quadrotor_and_the_swarm_re_forms_around_it() {
    let base = builtin("field-6uav-3down").unwrap().unwrap();
    let text = base
        .source
        .replace("kind = \"crash\"", "kind = \"motor_loss\"");
    let s = Scenario::from_toml_str(&format!("{text}\n[vehicle]\nmodel = \"quadrotor\"\n"), "m")
        .unwrap();
    let run = fly(s);
    assert!(run.metrics.success, "{}", run.outcome.reason);
    for uav in [1, 3, 5] {
        let q = run
            .events
            .iter()
            .find(|e| e.kind == EventKind::Quarantine && e.uav == Some(uav))
            .unwrap_or_else(|| panic!("member {uav} never left its envelope"));
        assert!(
            q.detail.to_string().contains("past 90°") || q.detail.to_string().contains("ground"),
            "{}",
            q.detail
        );
        let reports: Vec<_> = run.metrics.faults.iter().filter(|r| r.uav == uav).collect();
        assert_eq!(reports.len(), 1, "one report, the motor loss's");
        assert_eq!(reports[0].kind, FaultKind::MotorLoss);
        assert!(q.iteration > reports[0].iteration, "physics took some time");
        assert!(reports[0].detected.is_some_and(|d| d > q.iteration));
    }
}

/// A vehicle that loses a motor on the ground (spawned there, before take-off) is downed: it
/// leaves its envelope and the swarm re-forms without it, instead of waiting for it.
#[test]
fn a_motor_lost_on_the_ground_downs_the_vehicle() {
    let base = builtin("field-6uav-3down").unwrap().unwrap();
    let text = base
        .source
        .split("[[faults]]")
        .next()
        .unwrap()
        .replace("max = [6.0, 6.0, 3.0]", "max = [6.0, 6.0, 0.05]");
    assert!(text.contains("0.05"), "the spawn box is on the ground");
    let tables = "[vehicle]\nmodel = \"quadrotor\"\nairframe = \"x500\"\n\
                  [[faults]]\nat = 1\nuav = 3\nkind = \"motor_loss\"\n";
    let run = fly(Scenario::from_toml_str(&format!("{text}\n{tables}"), "m").unwrap());
    assert!(run.metrics.success, "{}", run.outcome.reason);
    let q = (run.events.iter())
        .find(|e| e.kind == EventKind::Quarantine && e.uav == Some(3))
        .expect("member 3 leaves its envelope");
    assert!(
        q.detail.to_string().contains("stopped motor"),
        "{}",
        q.detail
    );
}

/// The point model's members act on what they believe: the noise reaches the formation (the
/// gathering's 1 mm altitude tolerance caps it well below GPS-like figures, see the README).
#[test]
fn navigation_error_under_the_point_model_reaches_the_formation() {
    let run = fly(with(
        "[environment]\ngps_sigma = 0.0002\ngps_walk = 0.00002\n",
    ));
    assert!(run.metrics.success, "{}", run.outcome.reason);
    let clean = fly(with(""));
    assert_ne!(run.frames, clean.frames, "the noise changed nothing");
}

#[test]
fn bad_vehicle_and_environment_tables_are_refused_by_key() {
    let base = builtin("field-6uav-3down").unwrap().unwrap();
    let cases = [
        ("[vehicle]\nmodel = \"jet\"\n", "vehicle.model"),
        (
            "[vehicle]\nmodel = \"quadrotor\"\nairframe = \"x4\"\n",
            "vehicle.airframe",
        ),
        (
            "[vehicle]\nmodel = \"double_integrator\"\nairframe = \"x500\"\n",
            "vehicle.airframe",
        ),
        (
            "[vehicle]\nmodel = \"quadrotor\"\ninner_rate = 100\n",
            "vehicle.inner_rate",
        ),
        (
            "[vehicle]\nmodel = \"quadrotor\"\nleash = -1.0\n",
            "vehicle.leash",
        ),
        ("[vehicle]\nleash = 0.1\n", "vehicle.leash"),
        (
            "[environment]\nwind = [1.0, 0.0, 0.0]\n",
            "environment.wind",
        ),
        (
            "[vehicle]\nmodel = \"quadrotor\"\n[environment]\nturbulence = \"gale\"\n",
            "environment.turbulence",
        ),
        ("[environment]\ngps_sigma = -0.1\n", "environment.gps_sigma"),
        // A billion-second step: 5e11 inner steps, one iteration for weeks.
        (
            "[params]\ndt = 1e9\n[vehicle]\nmodel = \"double_integrator\"\n",
            "vehicle.inner_rate",
        ),
        (
            "[environment]\nturbulence_altitude = 50.0\n",
            "environment.turbulence_altitude",
        ),
        (
            "[vehicle]\nmodel = \"quadrotor\"\n[environment]\nturbulence = true\n",
            "environment.turbulence",
        ),
    ];
    for (tables, key) in cases {
        let e = Scenario::from_toml_str(&format!("{}\n{tables}", base.source), "bad.toml")
            .expect_err(tables);
        assert_eq!(e.file, "bad.toml");
        assert!(e.key.starts_with(key), "{tables}: {e}");
        assert!(!e.reason.contains("Raw"), "no type names: {e}");
    }
    let motor = base
        .source
        .replacen("kind = \"crash\"", "kind = \"motor_loss\"", 1);
    let e = Scenario::from_toml_str(&motor, "bad.toml").unwrap_err();
    assert_eq!(e.key, "faults[0].kind", "{e}");
}

/// An LT leader flown by a quadrotor in wind arrives where its vehicle is, not where its
/// reference is: the reference runs up to the leash ahead, and arriving on it left the leader
/// 0.106–0.329 from the target with a tolerance of 0.1 on these four seeds.
#[test]
fn an_lt_leader_in_wind_arrives_on_its_vehicle_not_on_its_reference() {
    let base = builtin("field-3uav-lt").unwrap().unwrap();
    let text = format!(
        "{}\n[vehicle]\nmodel = \"quadrotor\"\n\n\
         [environment]\nwind = [2.0, 0.0, 0.0]\nturbulence = \"moderate\"\n",
        base.source
    );
    let windy = Scenario::from_toml_str(&text, "wind.toml").unwrap();
    let (target, tolerance) = (windy.target, windy.tolerance);
    for seed in [1, 2, 3, 4] {
        let s = windy.clone().with_seed(seed).unwrap();
        let run = fly(s);
        assert!(run.outcome.success, "seed {seed}: {}", run.outcome.reason);
        let leader = run.lt_leader.expect("LT");
        let last = run.frames.last().unwrap();
        assert_eq!(last.iteration, run.outcome.iteration);
        let off = (last.positions[leader] - target).length();
        assert!(
            off <= tolerance,
            "seed {seed}: the leader {off} from the target"
        );
    }
}

#[test]
fn a_formation_the_vehicles_lag_holds_open_says_so_when_it_stalls() {
    // The 5-UAV mission at spacing 0.4 (the guard's safety distance is 0.25) on quadrotors in
    // a 2 m/s wind and moderate turbulence: the vehicles lag up to the leash (0.3) behind
    // their references, the guard keeps the references that much farther apart, and the
    // gathering stalls. The reason says so; in still air the same formation arrives.
    let base = builtin("paper-5uav").unwrap().unwrap();
    let tight = base
        .source
        .replace("shape = \"auto\"", "shape = \"auto\"\nspacing = 0.4");
    assert_ne!(tight, base.source);
    let still = format!("{tight}\n[vehicle]\nmodel = \"quadrotor\"\n");
    let windy =
        format!("{still}\n[environment]\nwind = [2.0, 0.0, 0.0]\nturbulence = \"moderate\"\n");
    for seed in [1, 2] {
        let s = Scenario::from_toml_str(&windy, "tight.toml").unwrap();
        let run = fly(s.with_seed(seed).unwrap());
        let reason = &run.outcome.reason;
        assert!(!run.outcome.success, "seed {seed}");
        assert!(
            reason.starts_with("gathering stalled")
                && reason.contains("the collision guard keeps members up to")
                && reason.ends_with("the formation's closest slots are 0.40 apart"),
            "seed {seed}: {reason}"
        );
        let s = Scenario::from_toml_str(&still, "tight.toml").unwrap();
        let run = fly(s.with_seed(seed).unwrap());
        assert!(run.outcome.success, "seed {seed}: {}", run.outcome.reason);
    }
}
