//! Stage 6, phase (SPEC 4): the phase changes, checked on the state before the step. Gathering
//! ends when every member is at z* and the formation error is under the threshold; flight ends
//! at the target, or at the task's last waypoint (passed as the target is reached), or at a
//! patrol's time limit. Gathering stalls too (a member trapped behind an obstacle, say).

use super::course::{Course, Reshape};
use super::flock;
use super::regime::Hold;
use super::task::Passed;
use crate::control::SAFE_RADII;
use crate::gathering::ALTITUDE_TOLERANCE;
use crate::record::{EventKind, Phase};
use crate::scenario::Algorithm;
use crate::world::Status;

/// How close to z* every member must be for the gathering to end: [`ALTITUDE_TOLERANCE`], or
/// over a radio with Gaussian `noise` on each received coordinate three of its standard
/// deviations. A member steps to the mean of the altitudes it hears, each that far off, so no
/// consensus holds the members closer (noise 0.02 stalled 17 gatherings of 20).
fn altitude_tolerance(noise: f64) -> f64 {
    ALTITUDE_TOLERANCE.max(3.0 * noise)
}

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
    // The flocking baseline's flock has settled, and is centred on its γ-agent, instead.
    let flocking = r.scenario.algorithm == Algorithm::Flocking;
    let row = t - 1;
    course.task.tick(t);
    match *phase {
        Phase::Gathering if course.task.over(row) => {
            let reason = format!("mission.until ({row}) reached in gathering");
            r.log.fail(row, reason);
            false
        }
        Phase::Gathering => {
            let z = p.altitude;
            let altitude_error = hold.altitude.unwrap_or_else(|| {
                r.formed
                    .formation
                    .members()
                    .iter()
                    .map(|&m| (r.positions[m].z - z).abs())
                    .fold(0.0, f64::max)
            });
            let formed = if flocking {
                hold.settled
            } else {
                error < threshold
            };
            if altitude_error < altitude_tolerance(r.scenario.comm.noise) && formed {
                *phase = Phase::Flight;
                let before = r.log.events.len();
                r.log.event(t, EventKind::Phase, None, "flight");
                // No way to the target (or along the task) at all: fail now, not at
                // max_iterations.
                course.relane(t, r);
                let planned = course.replan_or_skip(t, true, r);
                if let Err(reason) = planned.and_then(|()| course.check_legs(r)) {
                    // Step t is not taken, so its flight never began: the record ends with
                    // row t − 1 in gathering, and so do the events.
                    r.log.events.truncate(before);
                    *phase = Phase::Gathering;
                    r.log.fail(t - 1, reason);
                    return false;
                }
                course.best_distance = course.remaining(r.leader.anchor(r.positions));
                course.last_progress = t;
                course.task.start(t);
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
                // Say which of the two gathering waits on: a swarm held under an obstacle is
                // in shape, short of z*.
                let reason = format!(
                    "gathering stalled at formation error {} %, {} from z*{}",
                    figure(100.0 * error),
                    figure(altitude_error),
                    held_open(r).unwrap_or_default()
                );
                r.log.fail(t - 1, reason);
                return false;
            }
            true
        }
        Phase::Flight if course.task.moving() => {
            let escort = course.task.escort_at(row).expect("a pursuit");
            let anchor = r.arriving_at();
            let formed = in_shape(r, escort, flocking, error < threshold) && hold.settled;
            if course.task.chase(row, anchor, formed, r.scenario.tolerance) {
                r.log.event(row, EventKind::Waypoint, None, "intercepted");
            }
            if course.task.over(row) {
                match course.task.intercepted() {
                    Some(at) => r
                        .log
                        .complete(row, format!("escorted the target from {at}")),
                    None => r.log.fail(
                        row,
                        format!("mission.until ({row}) reached before the target was intercepted"),
                    ),
                }
                return false;
            }
            true
        }
        Phase::Flight if course.task.over(row) => {
            let laps = course.task.laps();
            r.log.complete(row, format!("patrolled {laps} laps"));
            false
        }
        Phase::Flight => {
            if !course.task.holding() {
                let goal = course.task.goal();
                let distance = (goal - r.arriving_at()).length();
                // Every member in its place, those a wall holds too (a large swarm flies on
                // past them, but does not arrive without them).
                let formed =
                    in_shape(r, goal, flocking, error < threshold) && hold.held < threshold;
                if distance <= r.scenario.tolerance && formed && hold.settled {
                    let (k, lap) = (course.task.index(), course.task.lap());
                    if !course.task.is_goto() {
                        let detail = format!("passed {k} lap {lap}");
                        r.log.event(row, EventKind::Waypoint, None, detail);
                    }
                    if course.task.pass(row) == Passed::Done && !course.repair(row, r) {
                        r.log.arrive(row);
                        return false;
                    }
                }
            }
            // The hold at the waypoint passed is over (at once without one): the next.
            if course.task.go_on(row) {
                let detail = format!("to {}", course.task.index());
                r.log.event(t, EventKind::Waypoint, None, detail);
                if let Err(reason) = course.replan_or_skip(t, true, r) {
                    r.log.fail(row, reason);
                    return false;
                }
            }
            true
        }
    }
}

/// Whether the formation is in shape for passing `goal`: E under the threshold, or the flocking
/// baseline's flock centred within the tolerance of it in x–y, at its altitude within the
/// tolerance too (a flock pulled down by liars was taken as arrived 3.3 below the target).
fn in_shape(r: &Reshape, goal: glam::DVec3, flocking: bool, under: bool) -> bool {
    if flocking {
        let tolerance = r.scenario.tolerance;
        flock::centre(r.positions, r.status).is_some_and(|c| {
            (c - goal).truncate().length() <= tolerance && (c.z - goal.z).abs() <= tolerance
        })
    } else {
        under
    }
}

/// Why a formation under a vehicle model cannot close up, if its collision guard is what
/// holds it open: the guard keeps each member its safety distance plus its own and its
/// neighbours' lag behind their references from every body it senses (see
/// `control::keep_apart`), so slots closer than that cannot be taken. Said after a stall's
/// reason; `None` when no vehicle model flies or the guard leaves room for the slots.
pub(crate) fn held_open(r: &Reshape) -> Option<String> {
    let fleet = r.fleet?;
    let mut lags = Vec::new();
    fleet.lags(&mut lags);
    let f = &r.formed.formation;
    let active = |i: usize| r.status.get(i) == Some(&Status::Active);
    let (mut largest, mut next) = (0.0f64, 0.0f64);
    let mut closest = f64::INFINITY;
    for &m in f.members().iter().filter(|&&m| active(m)) {
        let lag = lags.get(m).copied().unwrap_or(0.0);
        if lag > largest {
            (largest, next) = (lag, largest);
        } else if lag > next {
            next = lag;
        }
        f.each_link(m, |l| {
            if active(l.member) {
                closest = closest.min(l.desired);
            }
        });
    }
    let safe = SAFE_RADII * r.scenario.params.uav_radius;
    let apart = safe + largest + next;
    (apart > closest).then(|| {
        format!(
            "; the collision guard keeps members up to {} apart (its safety distance {} and \
             the vehicles' lags behind their references, the largest {} and {}), and the \
             formation's closest slots are {} apart",
            figure(apart),
            figure(safe),
            figure(largest),
            figure(next),
            figure(closest)
        )
    })
}

/// `x` to two decimals, or to two significant figures when smaller (a reason must not print
/// 0.00 for an unmet 0.002, which reads as met).
fn figure(x: f64) -> String {
    let digits = if x == 0.0 || !x.is_finite() || x.abs() >= 0.01 {
        2
    } else {
        (1.0 - x.abs().log10().floor()) as usize
    };
    format!("{x:.digits$}")
}

#[cfg(test)]
mod tests {
    use super::{advance, figure};
    use crate::mission::fixture::square;
    use crate::mission::regime::Hold;
    use crate::record::{EventKind, Phase};

    #[test]
    fn a_swarm_in_shape_at_altitude_flies_at_once_and_arrives_at_the_target() {
        let mut m = square("");
        assert!(m.step());
        // In shape at z*: the first step is already flight.
        assert_eq!(m.phase(), Phase::Flight);
        assert_eq!(m.log.events[2].kind, EventKind::Phase);
        assert_eq!(m.log.events[2].detail, "flight");
        while m.step() {}
        let o = m.outcome().unwrap();
        assert!(o.success, "{}", o.reason);
        // 20 units at λ = 0.1: within the tolerance after 199 steps, at most a few to settle.
        assert!(
            (199..215).contains(&o.iteration),
            "arrived at {}",
            o.iteration
        );
        let last = m.log.events.last().unwrap();
        assert_eq!(
            (last.kind, last.detail.to_string()),
            (EventKind::Phase, "arrived".to_string())
        );
    }

    #[test]
    fn no_way_to_the_target_fails_in_gathering_with_no_flight_in_the_events() {
        // The target 0.5 from a column: inside it once grown by the formation's clearance.
        let column = "[[obstacles]]\nkind = \"cylinder\"\nbase = [31.5, 10.0]\nradius = 1.0\n\
                      height = 12.0\n";
        let mut m = square(column);
        assert!(!m.step(), "in shape at z*: flight would begin at step 1");
        let o = m.outcome().unwrap();
        assert!(!o.success && o.reason.contains("no path"), "{}", o.reason);
        assert_eq!(
            (o.iteration, m.iteration(), m.phase()),
            (0, 0, Phase::Gathering)
        );
        let last = m.log.events.last().unwrap();
        assert_eq!((last.iteration, last.kind), (0, EventKind::MissionFailed));
        assert!(
            m.log
                .events
                .iter()
                .all(|e| e.kind != EventKind::Phase || e.detail != "flight")
        );
    }

    #[test]
    fn gathering_that_makes_no_progress_stalls() {
        let mut m = square("[params]\nstall_iterations = 5\n");
        // The stage alone, fed an error that never falls.
        let hold = Hold {
            error: 0.5,
            pace: 0.5,
            settled: true,
            worst: 0.5,
            altitude: None,
            held: 0.0,
        };
        let mut phase = Phase::Gathering;
        let mut going = Vec::new();
        for t in 1.. {
            let (course, mut r) = m.reshape();
            going.push(advance(t, &mut phase, &hold, course, &mut r));
            if !going[going.len() - 1] {
                break;
            }
        }
        // A first best at 1, none after: the fifth step without one (6) ends it.
        assert_eq!(going, [true, true, true, true, true, false]);
        assert_eq!(phase, Phase::Gathering);
        let o = m.outcome().unwrap();
        assert!(
            !o.success && o.reason.contains("gathering stalled"),
            "{}",
            o.reason
        );
        assert_eq!(o.iteration, 5, "the last row taken");
        assert!(m.log.events.iter().any(|e| e.kind == EventKind::Stall));
    }

    #[test]
    fn a_figure_under_a_hundredth_keeps_two_significant_digits() {
        assert_eq!(figure(1.234), "1.23");
        assert_eq!(figure(0.0), "0.00");
        assert_eq!(figure(0.002), "0.0020");
        assert_eq!(figure(0.0123), "0.01");
        assert_eq!(figure(-0.00047), "-0.00047");
        assert_eq!(figure(f64::NAN), "NaN");
    }
}
