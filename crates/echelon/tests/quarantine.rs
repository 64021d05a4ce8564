//! A member whose own state goes bad (a NaN from its model, a step no controller commands) is
//! quarantined: taken out like a crash, reported, and never written to an output as NaN.

use std::sync::Mutex;

use echelon::builtin::builtin;
use echelon::dynamics::{Dynamics, SingleIntegrator};
use echelon::faults::FaultKind;
use echelon::output::{write_events, write_metrics, write_trajectory};
use echelon::record::EventKind;
use echelon::world::Status;
use echelon::{Mission, Run};
use glam::DVec3;

/// A motion model that breaks once: on call number `at` it returns what `broken` makes of the
/// proper next position; every other call is the single integrator.
#[derive(Debug)]
struct BreaksOnce {
    calls: Mutex<u64>,
    at: u64,
    broken: fn(DVec3) -> DVec3,
}

impl Dynamics for BreaksOnce {
    fn integrate(&self, x: DVec3, u: DVec3) -> DVec3 {
        let mut calls = self.calls.lock().unwrap();
        *calls += 1;
        let next = SingleIntegrator.integrate(x, u);
        if *calls == self.at {
            (self.broken)(next)
        } else {
            next
        }
    }
}

fn run_broken(at: u64, broken: fn(DVec3) -> DVec3) -> Run {
    let scenario = builtin("paper-5uav").unwrap().unwrap();
    let dynamics = BreaksOnce {
        calls: Mutex::new(0),
        at,
        broken,
    };
    Mission::new(scenario)
        .unwrap()
        .with_dynamics(Box::new(dynamics))
        .run()
}

fn check_quarantined(r: &Run, why: &str) {
    let events: Vec<_> = r
        .events
        .iter()
        .filter(|e| e.kind == EventKind::Quarantine)
        .collect();
    assert_eq!(events.len(), 1, "{:?}", r.events);
    let e = events[0];
    assert!(e.detail.to_string().contains(why), "{}", e.detail);
    let uav = e.uav.expect("names the member");
    let report = r
        .metrics
        .faults
        .iter()
        .find(|f| f.kind == FaultKind::Quarantine)
        .expect("reported as a fault");
    assert_eq!((report.uav, report.iteration), (uav, e.iteration));
    // Detected by silence and re-formed around, like a crash.
    assert!(report.detected.is_some() && report.reformed.is_some());
    let last = r.frames.last().unwrap();
    assert_eq!(last.status[uav], Status::Crashed);
    assert!(
        r.metrics.success,
        "the survivors finish: {}",
        r.outcome.reason
    );
    let mut out = Vec::new();
    write_trajectory(r, &mut out).unwrap();
    write_events(r, &mut out).unwrap();
    write_metrics(r, &mut out).unwrap();
    let text = String::from_utf8(out).unwrap().to_lowercase();
    assert!(
        !text.contains("nan") && !text.contains("inf"),
        "no NaN in any output"
    );
    assert!(
        r.frames
            .iter()
            .all(|f| f.positions.iter().all(|p| p.is_finite()))
    );
}

#[test]
fn a_non_finite_position_is_quarantined_and_the_survivors_finish() {
    // Call 300 falls in gathering (5 members per iteration, ~43 iterations of gathering).
    let r = run_broken(300, |_| DVec3::NAN);
    check_quarantined(&r, "non-finite");
}

#[test]
fn an_absurd_step_is_quarantined_too() {
    let r = run_broken(800, |p| p + DVec3::new(1.0e6, 0.0, 0.0));
    check_quarantined(&r, "over the limit");
}
