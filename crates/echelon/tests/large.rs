//! Large swarms (issue 6): the swarm-10k built-in end to end, and the same bits on one thread
//! as on two.

use echelon::builtin::builtin;
use echelon::faults::FaultKind;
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
    // 100 units at λ = 0.1: no fewer than 1,000 flight iterations; the passage through the
    // field slows the leader, but not to a crawl.
    let flight = m.phases.flight.iterations;
    assert!((1000..3000).contains(&flight), "{flight} flight iterations");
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
    let fly = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut m = Mission::new(strip(800)).unwrap();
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
    assert_eq!(one.frames, two.frames);
    assert_eq!(one.events, two.events);
}
