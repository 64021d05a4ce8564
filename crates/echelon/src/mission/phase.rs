//! Stage 6, phase (SPEC 4): the phase changes, checked on the state before the step. Gathering
//! ends when every member is at z* and the formation error is under the threshold; flight ends
//! at the target. Gathering stalls too (a member trapped behind an obstacle, say).

use super::course::{Course, Reshape};
use super::regime::Hold;
use crate::gathering::ALTITUDE_TOLERANCE;
use crate::record::{EventKind, Phase};

/// Phase changes before step t. Returns false when the mission ends here (arrival, a stall in
/// gathering, no way to the target at all): step t is not taken.
pub(crate) fn advance(
    t: u64,
    phase: &mut Phase,
    hold: &Hold,
    course: &mut Course,
    r: &mut Reshape,
) -> bool {
    let p = &r.scenario.params;
    let threshold = p.error_threshold;
    let error = hold.error;
    match *phase {
        Phase::Gathering => {
            let z = p.altitude;
            let altitude_error = r
                .formed
                .formation
                .members()
                .iter()
                .map(|&m| (r.positions[m].z - z).abs())
                .fold(0.0, f64::max);
            if altitude_error < ALTITUDE_TOLERANCE && error < threshold {
                *phase = Phase::Flight;
                r.log.event(t, EventKind::Phase, None, "flight".into());
                if let Err(reason) = course.replan(t, true, r) {
                    // No way to the target at all: fail now, not at max_iterations.
                    r.log.fail(t - 1, reason);
                    return false;
                }
                course.best_distance =
                    course.remaining(r.leader.anchor(r.positions), r.scenario.target);
                course.last_progress = t;
                return true;
            }
            // No new best of the remaining error for `stall_iterations` ends it with the reason.
            let residual = error + altitude_error / p.epsilon_r;
            if residual < course.best_distance - 1e-9 {
                course.best_distance = residual;
                course.last_progress = t;
            } else if t - course.last_progress >= p.stall_iterations {
                let stall = p.stall_iterations;
                let detail = format!("gathering made no progress for {stall} iterations");
                r.log.event(t - 1, EventKind::Stall, None, detail);
                let reason = format!(
                    "gathering stalled at formation error {:.2} %",
                    100.0 * error
                );
                r.log.fail(t - 1, reason);
                return false;
            }
            true
        }
        Phase::Flight => {
            let distance = (r.scenario.target - r.leader.anchor(r.positions)).length();
            if distance <= r.scenario.tolerance && error < threshold && hold.settled {
                r.log.arrive(t - 1);
                return false;
            }
            true
        }
    }
}
