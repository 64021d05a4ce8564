//! The flocking baseline: the default gains settle a lattice as `Gains` says; end to end it
//! flies the paper's missions and the leader-loss one to the target under every model, its E is the α-lattice deviation recomputed here from the
//! rows, its bits do not depend on the thread count, and what it is not built for is refused
//! by name.

use echelon::builtin::builtin;
use echelon::flocking::{FlockView, Gains, Lattice, Mate, lattice_phi, member_step};
use echelon::record::Phase;
use echelon::world::Status;
use echelon::{Algorithm, Coordination, Mission, Run, Scenario};
use glam::DVec3;

fn flocking(name: &str, tables: &str) -> Scenario {
    let base = builtin(name).unwrap().unwrap();
    let mut s =
        Scenario::from_toml_str(&format!("{}\n{tables}", base.source), "flock.toml").unwrap();
    s.algorithm = Algorithm::Flocking;
    s
}

fn fly(s: Scenario) -> Run {
    Mission::new(s).unwrap().run()
}

#[test]
fn the_flock_flies_every_paper_mission_and_the_leader_loss_to_the_target() {
    for name in [
        "field-3uav-lt",
        "field-6uav-3down",
        "field-6uav-2down",
        "paper-5uav",
        "leader-loss",
    ] {
        let run = fly(flocking(name, ""));
        assert!(run.metrics.success, "{name}: {}", run.outcome.reason);
        assert_eq!(run.metrics.collisions, 0, "{name}");
        assert_eq!(run.metrics.algorithm, "flocking");
        // The γ-agent is never held: no flight iteration spent holding.
        assert_eq!(run.metrics.phases.flight.hold_iterations, 0, "{name}");
        // Arrived: the γ-agent at the target, the flock's centroid within the tolerance.
        let last = run.frames.last().unwrap();
        let active: Vec<_> = (last.positions.iter().zip(&last.status))
            .filter(|(_, s)| **s == Status::Active)
            .map(|(p, _)| p.truncate())
            .collect();
        let centroid = active.iter().sum::<glam::DVec2>() / active.len() as f64;
        let target = run.scenario.target;
        assert!(
            (centroid - target.truncate()).length() <= run.scenario.tolerance,
            "{name}: centroid {centroid}"
        );
        assert!((last.virtual_leader.unwrap() - target).length() <= run.scenario.tolerance);
    }
}

#[test]
fn where_leader_tracking_loses_its_leader_the_flock_flies_on() {
    let lt = {
        let mut s = builtin("leader-loss").unwrap().unwrap();
        s.algorithm = Algorithm::Lt;
        fly(s)
    };
    assert!(!lt.metrics.success);
    let flock = fly(flocking("leader-loss", ""));
    assert!(flock.metrics.success, "{}", flock.outcome.reason);
    assert!(flock.metrics.faults.iter().all(|f| f.detected.is_some()));
}

#[test]
fn members_with_inertia_flock_too() {
    for model in ["double_integrator", "quadrotor"] {
        let run = fly(flocking(
            "field-6uav-2down",
            &format!("[vehicle]\nmodel = \"{model}\"\n"),
        ));
        assert!(run.metrics.success, "{model}: {}", run.outcome.reason);
        assert_eq!(run.metrics.collisions, 0, "{model}");
    }
}

/// E at one frame, written here from the α-lattice's definition: the worst active member's mean
/// |d − ‖x_i − x_j‖| over the other active members within r = 1.2 d, over ε_r.
fn lattice_error(positions: &[glam::DVec3], status: &[Status], d: f64, eps: f64) -> f64 {
    let active: Vec<usize> = (0..positions.len())
        .filter(|&i| status[i] == Status::Active)
        .collect();
    let mut worst = 0.0f64;
    for &i in &active {
        let near: Vec<f64> = (active.iter())
            .filter(|&&j| j != i)
            .map(|&j| (positions[i] - positions[j]).length())
            .filter(|&r| r < 1.2 * d)
            .collect();
        let phi = if near.is_empty() {
            eps
        } else {
            near.iter().map(|r| (d - r).abs()).sum::<f64>() / near.len() as f64
        };
        worst = worst.max(phi);
    }
    worst / eps
}

#[test]
fn the_recorded_error_is_the_lattice_deviation_and_the_flock_ends_in_a_lattice() {
    let run = fly(flocking("field-6uav-2down", ""));
    let (d, eps) = (run.scenario.spacing, run.scenario.params.epsilon_r);
    for f in &run.frames {
        let want = lattice_error(&f.positions, &f.status, d, eps);
        assert!(
            (f.formation_error - want).abs() < 1e-12,
            "row {}: {} vs {want}",
            f.iteration,
            f.formation_error
        );
    }
    let flight: Vec<_> = run
        .frames
        .iter()
        .filter(|f| f.phase == Phase::Flight)
        .collect();
    let mean = flight.iter().map(|f| f.formation_error).sum::<f64>() / flight.len() as f64;
    assert!(
        (100.0 * mean - run.metrics.formation_error.mean_flight_pct.unwrap()).abs() < 1e-9,
        "mean E"
    );
    // The four survivors end as a quasi-lattice: every member within r of another, E small.
    let last = run.frames.last().unwrap();
    assert!(last.formation_error < 0.03, "{}", last.formation_error);
}

#[test]
fn the_flock_is_the_same_bits_at_any_thread_count_and_another_seed_flies_another() {
    let fly_on = |threads: usize, s: Scenario| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| fly(s))
    };
    let s = flocking(
        "field-6uav-3down",
        "[vehicle]\nmodel = \"double_integrator\"\n",
    );
    let (one, two) = (fly_on(1, s.clone()), fly_on(2, s.clone()));
    assert_eq!(one.frames, two.frames);
    assert_eq!(one.events, two.events);
    let other = fly(s.with_seed(8).unwrap());
    assert_ne!(one.frames[0].positions, other.frames[0].positions);
}

#[test]
fn the_gains_come_from_the_flocking_table_and_change_the_flight() {
    let soft = flocking("paper-5uav", "[flocking]\nc1_gamma = 0.02\n");
    assert_eq!(soft.flocking.c1_gamma, 0.02);
    assert!(
        (soft.flocking.c2_gamma - 2.0 * 0.02f64.sqrt()).abs() < 1e-15,
        "2√c1"
    );
    let (a, b) = (fly(soft), fly(flocking("paper-5uav", "")));
    assert!(a.metrics.success && b.metrics.success);
    assert_ne!(a.frames, b.frames);
    // A weaker pull to the γ-agent compresses the flock less.
    let last = |r: &Run| r.frames.last().unwrap().formation_error;
    assert!(last(&a) < last(&b), "{} vs {}", last(&a), last(&b));
}

fn rejected(tables: &str, algorithm: &str) -> echelon::ScenarioError {
    let base = builtin("paper-5uav").unwrap().unwrap();
    let text = base.source.replace(
        "algorithm = \"vlt\"",
        &format!("algorithm = \"{algorithm}\""),
    );
    Scenario::from_toml_str(&format!("{text}\n{tables}"), "bad.toml").unwrap_err()
}

#[test]
fn bad_flocking_tables_and_what_the_flock_is_not_built_for_are_refused_by_name() {
    let cases = [
        (
            "[flocking]\na = 6.0\n",
            "flocking",
            "flocking.a",
            "at most b",
        ),
        (
            "[flocking]\nkappa = 1.0\n",
            "flocking",
            "flocking.kappa",
            "above 1",
        ),
        (
            "[flocking]\nh_alpha = 1.0\n",
            "flocking",
            "flocking.h_alpha",
            "[0, 1)",
        ),
        (
            "[flocking]\nc1_gamma = -0.1\n",
            "flocking",
            "flocking.c1_gamma",
            "positive",
        ),
        (
            "[flocking]\nepsilon = nan\n",
            "flocking",
            "flocking.epsilon",
            "finite",
        ),
        (
            "[flocking]\nc3_alpha = 1.0\n",
            "vlt",
            "flocking",
            "unknown field",
        ),
        (
            "[params]\ncoordination = \"distributed\"\n",
            "flocking",
            "params.coordination",
            "not for algorithm = \"flocking\"",
        ),
    ];
    for (tables, algorithm, key, reason) in cases {
        let e = rejected(tables, algorithm);
        assert_eq!(e.file, "bad.toml");
        assert!(e.key.starts_with(key), "{tables}: key {}", e.key);
        assert!(e.reason.contains(reason), "{tables}: {}", e.reason);
    }
    // A table a VLT file carries is read only by the flock: one file flies every algorithm.
    let base = builtin("paper-5uav").unwrap().unwrap();
    let s = Scenario::from_toml_str(
        &format!("{}\n[flocking]\nc1_alpha = 0.4\n", base.source),
        "f",
    )
    .unwrap();
    assert_eq!(s.algorithm, Algorithm::Vlt);
    // Changed in code after loading: the mission checks again.
    let mut s = flocking("paper-5uav", "");
    s.params.coordination = Coordination::Distributed;
    let e = Mission::new(s).err().unwrap();
    assert_eq!(e.key, "params.coordination");
    let mut s = flocking("paper-5uav", "");
    s.count = 65;
    assert!(Mission::new(s).err().unwrap().reason.contains("up to 64"));
}

/// Flies point members at `q` by the first-order flow (no obstacles, the γ-agent at the
/// origin) for 3,000 steps of 0.1 s; returns the largest step of the last sweep.
fn flow(q: &mut [DVec3], l: &Lattice) -> f64 {
    let n = q.len();
    let mut last = 0.0f64;
    for _ in 0..3000 {
        let now = q.to_vec();
        last = 0.0;
        for i in 0..n {
            let mates: Vec<Mate> = (0..n)
                .filter(|&j| j != i && l.neighbours((now[j] - now[i]).length()))
                .map(|j| Mate {
                    position: now[j],
                    velocity: DVec3::ZERO,
                })
                .collect();
            let view = FlockView {
                position: now[i],
                velocity: None,
                mates: &mates,
                obstacles: &[],
                bodies: &[],
                gamma: DVec3::ZERO,
                gamma_step: DVec3::ZERO,
                climb: 0.0,
            };
            let step = member_step(&view, l, 0.1, 0.3);
            last = last.max(step.length());
            q[i] += step;
        }
    }
    last
}

/// A hexagon round a centre, perturbed, flown by the first-order flow for 3,000 steps of
/// 0.1 s with `gains`: its E (worst φ over ε_r = 1.5) and its largest last step.
fn hexagon(gains: Gains) -> (f64, f64) {
    let l = Lattice::new(1.5, gains);
    let mut q: Vec<DVec3> = (0..7)
        .map(|k| match k {
            0 => DVec3::ZERO,
            _ => {
                let a = 1.147 * k as f64;
                DVec3::new(1.3 * a.cos(), 1.3 * a.sin(), 0.0)
            }
        })
        .collect();
    let last = flow(&mut q, &l);
    let error = (0..7)
        .map(|i| lattice_phi(q[i], (0..7).filter(|&j| j != i).map(|j| q[j]), &l).unwrap())
        .fold(0.0, f64::max)
        / 1.5;
    (error, last)
}

#[test]
fn the_default_gains_settle_a_hexagon_within_the_2_percent_band_with_margin_to_spare() {
    // What `Gains`' documentation says of its choices.
    let d = Gains::default();
    let (error, last) = hexagon(d);
    assert!(
        last < 1e-6 && (0.015..0.02).contains(&error),
        "{error} {last}"
    );
    let stiffer = |c1_alpha| hexagon(Gains { c1_alpha, ..d });
    assert!(stiffer(1.0).1 < 1e-6, "settles at c1α = 1");
    assert!(stiffer(2.0).1 > 0.05, "oscillates at c1α = 2");
    let pulled = hexagon(Gains { c1_gamma: 0.1, ..d });
    assert!((0.028..0.032).contains(&pulled.0), "{}", pulled.0);
}

#[test]
fn three_point_members_settle_into_a_triangle_of_the_spacing() {
    // The first-order flow from a bent line: the α-lattice of three is the equilateral
    // triangle of side d, compressed a little by the γ-agent's pull.
    let l = Lattice::new(1.5, Gains::default());
    let mut q = [
        DVec3::new(-1.0, 0.0, 0.0),
        DVec3::new(0.0, 0.3, 0.0),
        DVec3::new(1.0, 0.0, 0.0),
    ];
    flow(&mut q, &l);
    for (i, j) in [(0, 1), (1, 2), (0, 2)] {
        let r = (q[i] - q[j]).length();
        assert!((r - 1.5).abs() < 0.03, "{i}–{j}: {r}");
    }
    let phi = lattice_phi(q[0], [q[1], q[2]], &l).unwrap();
    assert!(phi < 0.03, "{phi}");
    // The α-terms cancel in the sum: the centroid closes on the γ-agent as e^(−c1γ t).
    assert!(
        (q.iter().sum::<DVec3>() / 3.0).length() < 1e-6,
        "centred on the γ-agent"
    );
}

#[test]
fn a_flock_pulled_below_the_target_has_not_arrived() {
    // Found by flying generated scenarios: two liars pulling the flock down held it 3.3 below
    // the target, centred over it in x–y, and the mission "arrived". Its altitude counts too,
    // and the stall says where the flock is, not only its γ-agent.
    let text = "name = \"flock-byz\"\nseed = 7\nalgorithm = \"flocking\"\n\
        [params]\nmax_iterations = 3000\n\
        [swarm]\ncount = 6\n\
        spawn = { kind = \"random_box\", min = [0.0, 0.0, 0.0], max = [6.0, 6.0, 3.0] }\n\
        [target]\nposition = [24.0, 20.0, 5.0]\ntolerance = 0.5\n\
        [[faults]]\nat = 100\nuav = 1\nkind = \"byzantine\"\nlie = \"pull\"\n\
        [[faults]]\nat = 120\nuav = 2\nkind = \"byzantine\"\nlie = \"pull\"\n";
    let s = Scenario::from_toml_str(text, "flock-byz.toml").unwrap();
    let run = fly(s.with_seed(2).unwrap());
    let last = run.frames.last().unwrap();
    let active = (last.positions.iter().zip(&last.status))
        .filter(|(_, s)| **s == Status::Active)
        .map(|(p, _)| p.z);
    let (sum, n) = active.fold((0.0, 0.0), |(s, n), z| (s + z, n + 1.0));
    assert!(5.0 - sum / n > 0.5, "the flock at z = {}", sum / n);
    assert!(!run.outcome.success, "{}", run.outcome.reason);
    assert!(
        run.outcome.reason.contains("the flock's centre is 3."),
        "{}",
        run.outcome.reason
    );
}
