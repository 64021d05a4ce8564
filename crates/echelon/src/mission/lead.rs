//! Stage 7, lead (SPEC 4.4–4.5): the leader's step this iteration, taken by the 2 % rule, and
//! in subswarms each subswarm leader's. In flight the leader steps toward the target while E is
//! under the threshold, else holds (but steps out of any grown obstacle it finds itself in after
//! a re-formation); in gathering the leader UAV climbs to z*. No progress for long enough ends
//! the mission (the stall rule); half that long, the path may be wrong and is planned again.

use glam::DVec3;

use super::consensus::{self, Consensus};
use super::course::{CHASE_REPLAN, Course, PLAN_MARGIN, Reshape};
use super::formed::Formed;
use super::regime::{CREEP, Hold, LeadInputs};
use crate::params::Coordination;
use crate::record::{EventKind, Phase};
use crate::scenario::Scenario;
use crate::world::{Obstacle, Status, above_ground};

/// How often a squeezed formation tries its own spacing again, iterations.
const RESTORE_EVERY: u64 = 25;
/// The least gain on the best distance left that counts as progress for the stall rule, as a
/// share of the step λ. A leader circling a target it cannot reach (inside an obstacle's
/// margin) came 0.00025 nearer each lap, and each lap had restarted the stall clock.
const PROGRESS_SHARE: f64 = 0.01;

/// Iterations the 2 % rule holds with E no better than its best of the hold (see [`better`])
/// before it lets the leader go on: a hold that does not bring E down holds for nothing.
const HOLD_PATIENCE: u64 = 50;

/// Whether an error is a new best, by a thousandth of the best: the hold's patience and the
/// stall rule at the goal read the shape's progress alike.
fn better(error: f64, best: f64) -> bool {
    error < best * (1.0 - 1e-3)
}
/// A released hold holds again once E has grown this many times its value at the release, and
/// is let go again only after a new hold of [`HOLD_PATIENCE`] that does not help either: the
/// leader does not drag a formation that comes apart, but a swarm held behind a body on its
/// way still gets past (a ceiling kept from the first release made three of six such swarms
/// wait the body out again). Released, it creeps ([`CREEP`], a large swarm's least pace under
/// local disturbances): at full speed E grew further in generated runs (a noisy radio's 45
/// members: 12.3 % against 4.3 %).
const RELEASE_GROWTH: f64 = 2.0;

/// The 2 % rule's patience (SPEC 4.4, departing from it): the rule holds the leader so that the
/// formation can close up, and a formation held open by something that does not move (a
/// comm-lost member hovering on a slot's way, which no plan knew of) never does. Held that way
/// for 1,000 iterations, the swarm had waited out the member's failsafe, or stalled.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Patience {
    /// The least E of the hold so far, and since when it stands.
    best: f64,
    since: u64,
    /// E when the hold was let go, while it is.
    released: Option<f64>,
    /// The formation's epoch the hold is of: a new formation starts a new one.
    epoch: u64,
}

impl Default for Patience {
    fn default() -> Self {
        Patience {
            best: f64::INFINITY,
            since: 0,
            released: None,
            epoch: 0,
        }
    }
}

impl Patience {
    /// The leader's pace at step t: `speed` of the 2 % rule for E = `error`, or, where the
    /// rule has held for [`HOLD_PATIENCE`] iterations without E improving, [`CREEP`] until E
    /// falls under the threshold or grows [`RELEASE_GROWTH`] times, when a new hold begins. A
    /// hold is of one formation (`epoch`): a re-formation's E starts high and falls, and starts
    /// a new one.
    pub fn pace(&mut self, t: u64, error: f64, speed: f64, epoch: u64) -> f64 {
        if !error.is_finite() {
            return speed;
        }
        let fresh = Patience {
            epoch,
            ..Patience::default()
        };
        if speed > 0.0 || epoch != self.epoch {
            *self = fresh;
        }
        if speed > 0.0 {
            return speed;
        }
        if let Some(at) = self.released {
            if error <= RELEASE_GROWTH * at {
                return CREEP;
            }
            *self = fresh;
        }
        if better(error, self.best) {
            (self.best, self.since) = (error, t);
        } else if t - self.since >= HOLD_PATIENCE {
            self.released = Some(error);
            return CREEP;
        }
        0.0
    }
}

/// The leader's step for step t, paced by E as the 2 % rule reads it (`hold.pace`; at the goal
/// the stall rule reads `hold.worst`, the largest error arrival waits on). `None` when the
/// mission ended (a stall, a non-finite step, no path).
pub(crate) fn leader_step(
    t: u64,
    phase: Phase,
    hold: &Hold,
    course: &mut Course,
    r: &mut Reshape,
) -> Option<DVec3> {
    let (pace, shape) = (hold.pace, hold.worst);
    let scenario = r.scenario;
    let params = &scenario.params;
    if phase == Phase::Flight && course.is_squeezed(scenario) && t.is_multiple_of(RESTORE_EVERY) {
        course.try_restore(t, r);
    }
    if phase == Phase::Flight && course.task.moving() {
        // An escort point inside an obstacle grown by the formation's clearance: the nearest
        // place outside it instead.
        let radius = r.formed.formation.clearance_radius() + PLAN_MARGIN;
        let goal = project_out(course.task.goal(), &scenario.obstacles, radius, params);
        // Out of the fences too: chasing a point in a keep-out, the leader wedged itself in
        // the zone's margin and never moved again.
        let fences = &scenario.geofences;
        let grow = radius + params.epsilon_r;
        let goal = crate::geofence::place_clear_of(fences, goal, grow, params.lambda, 100_000);
        course.task.reach_for(goal);
        if t.is_multiple_of(CHASE_REPLAN) {
            // Never fails: a moving goal without a plan is steered for straight.
            let _ = course.replan(t, false, r);
        }
    }
    let anchor = r.leader.anchor(r.positions);
    let obstacles = &scenario.obstacles;
    let radius = r.formed.formation.clearance_radius();
    let speed = r.formed.regime.speed(pace, params.error_threshold);
    // Distributed VLT: each member's own pace, with its own patience, moves its estimate;
    // this step is the stall rule's and the hold count's only.
    let own = params.coordination == Coordination::Distributed && r.leader.uav().is_none();
    // At a waypoint passed, the formation holds for the task's hold time (out of any grown
    // obstacle, as under the 2 % rule); the stall clock waits, and so does the patience.
    let holding = phase == Phase::Flight && course.task.holding();
    let speed = match phase {
        Phase::Flight if holding => {
            course.patience = Patience::default();
            speed
        }
        Phase::Flight if !own => course.patience.pace(t, pace, speed, r.formed.epoch),
        _ => speed,
    };
    let step = match phase {
        Phase::Gathering => {
            let climb = r.leader.gathering_step(anchor, params);
            // A leader UAV climbs straight for z*, with nothing to push it aside: it stops
            // short of an obstacle in its way instead of climbing into it.
            let margin = 2.0 * params.uav_radius;
            let into = |o: &Obstacle| {
                !o.segment_keeps(anchor, anchor + climb, margin)
                    && o.signed_distance(anchor + climb) < o.signed_distance(anchor)
            };
            match r.leader.uav() {
                Some(_) if climb != DVec3::ZERO && obstacles.iter().any(into) => DVec3::ZERO,
                _ => climb,
            }
        }
        Phase::Flight if holding => course.steering.escape(anchor, obstacles, radius, params),
        Phase::Flight if speed > 0.0 => {
            let goal = course.next_waypoint(anchor, params.lambda);
            let band = course.band(params);
            course
                .steering
                .step(anchor, goal, obstacles, radius, params, band)
                * speed
        }
        Phase::Flight => {
            course.hold_iterations += 1;
            course.steering.escape(anchor, obstacles, radius, params)
        }
    };
    if !step.is_finite() {
        r.log.fail(t - 1, "non-finite leader step".into());
        return None;
    }
    let step = above_ground(anchor, step, params.flight_floor());
    // A moving target's distance is no measure of progress: the pursuit's time limit ends it.
    if phase == Phase::Flight && !holding && !course.task.moving() {
        let distance = course.remaining(anchor + step);
        let stall = params.stall_iterations;
        // At the goal, what is left to do is to take the shape: a new best of it is progress
        // too (a large swarm's far subswarms still coming in had been stopped by the rule).
        let shape_best = match course.shape_best {
            (best, since) if since == course.last_progress => best,
            _ => f64::INFINITY,
        };
        if distance < course.best_distance - PROGRESS_SHARE * params.lambda {
            course.best_distance = distance;
            course.last_progress = t;
            course.squeezed_blocked = false;
        } else if distance <= scenario.tolerance && better(shape, shape_best) {
            course.last_progress = t;
            course.shape_best = (shape, t);
        } else if t - course.last_progress == stall / 2
            && distance <= scenario.tolerance
            && shape >= params.error_threshold
        {
            // At the goal, out of shape half the stall time: no path is wrong, the slots may
            // be (members holding each other off them).
            course.reassign(t, r);
        } else if t - course.last_progress == stall / 2 {
            // Blocked half the stall time: the path may be wrong (SPEC 4.5, replan when the
            // path is found blocked).
            if let Err(reason) = course.replan_or_skip(t, false, r) {
                r.log.fail(t - 1, reason);
                return None;
            }
        } else if t - course.last_progress == stall / 2 + stall / 4 {
            // Still blocked on a path that fits: wedged in the obstacles' margins. Closer
            // spacing (restored once past) or, at the floor, the stall rule.
            course.squeeze_blocked(t, r);
        } else if t - course.last_progress >= stall {
            let goal = course.goal_name();
            let detail = format!("no progress toward {goal} for {stall} iterations");
            r.log.event(t - 1, EventKind::Stall, None, detail);
            let held = super::phase::held_open(r).unwrap_or_default();
            // The flocking baseline's anchor is its γ-agent: say where the flock itself is.
            let flocking = r.scenario.algorithm == crate::scenario::Algorithm::Flocking;
            let flock = match super::flock::centre(r.positions, r.status) {
                Some(c) if flocking => {
                    let off = (c - course.task.goal()).length();
                    format!("; the flock's centre is {off:.3} from it")
                }
                _ => String::new(),
            };
            // At the goal already, what waits is the shape: say so, with the error arrival
            // waits on.
            let threshold = params.error_threshold;
            let waits = if distance <= scenario.tolerance && shape >= threshold {
                format!(
                    ", the formation error at {:.2} % (over the {:.2} % threshold)",
                    100.0 * shape,
                    100.0 * threshold
                )
            } else {
                String::new()
            };
            r.log.fail(
                t - 1,
                format!("stalled {distance:.3} from {goal}{waits}{flock}{held}"),
            );
            return None;
        }
    }
    Some(step)
}

/// `p` moved out of every obstacle grown by `radius` and ε_r (with a hair to spare), along
/// the grown surface's normal, a few rounds for obstacles that overlap.
fn project_out(
    p: DVec3,
    obstacles: &[crate::world::Obstacle],
    radius: f64,
    params: &crate::params::Params,
) -> DVec3 {
    let spare = 0.05;
    let mut q = p;
    for _ in 0..8 {
        let mut moved = false;
        for o in obstacles {
            let c = crate::tracking::clearance(o, q, radius, params.epsilon_r);
            if c < spare {
                let out = q + o.inflated_normal(q, radius) * (spare - c);
                // Not under the ground (down through a grown bottom): sideways, out of the
                // footprint, instead. The swarm followed a pursued target's point to z < 0.
                q = if out.z >= 0.0 {
                    out
                } else {
                    let c = o.footprint_distance(q, radius) - params.epsilon_r;
                    q + (o.footprint_normal(q, radius) * (spare - c)).extend(0.0)
                };
                moved = true;
            }
        }
        if !moved {
            break;
        }
    }
    q
}

/// What the members' own steps are taken in.
pub(crate) struct Own<'a> {
    pub t: u64,
    pub status: &'a [Status],
    pub formed: &'a Formed,
    pub course: &'a Course,
    pub scenario: &'a Scenario,
}

/// Distributed coordination: each member's own leader step, from its own estimates, along the
/// planned path (every member plans the same from the same agreed start); their mean, or
/// `None` if one is non-finite. In gathering the virtual leader stays where it is.
pub(crate) fn own_steps(phase: Phase, consensus: &mut Consensus, own: &Own) -> Option<DVec3> {
    let scenario = own.scenario;
    let params = &scenario.params;
    let f = &own.formed.formation;
    let course = own.course;
    let view = consensus::Route {
        path: &course.path,
        plans: course.plans.count,
        target: course.task.goal(),
        obstacles: &scenario.obstacles,
        radius: f.clearance_radius(),
        band: course.band(params),
        flying: phase == Phase::Flight && !course.task.holding(),
        t: own.t,
        epoch: own.formed.epoch,
    };
    let regime = &own.formed.regime;
    let speed = |error| regime.speed(error, params.error_threshold);
    consensus.lead(own.status, f, &view, speed, params)
}

/// The subswarm leaders' steps from the swarm leader's (nothing without subswarms).
pub(crate) fn subswarm_steps(formed: &mut Formed, inputs: LeadInputs) {
    formed.regime.lead(&formed.formation, inputs);
}

#[cfg(test)]
mod tests {
    use super::{CREEP, HOLD_PATIENCE, Patience, RELEASE_GROWTH};
    use crate::mission::fixture::square;

    #[test]
    fn a_hold_that_does_not_bring_e_down_lets_the_leader_creep_until_e_grows() {
        let mut p = Patience::default();
        // The rule's own pace while E is under the threshold.
        assert_eq!(p.pace(1, 0.01, 0.6, 0), 0.6);
        // Held with E falling: held all along, however long.
        for t in 2..200 {
            assert_eq!(p.pace(t, 1.0 / t as f64, 0.0, 0), 0.0, "step {t}");
        }
        // E stays at its best (within a thousandth): held for the patience, then let go.
        let stuck = 1.0 / 199.0;
        for t in 200..199 + HOLD_PATIENCE {
            assert_eq!(p.pace(t, stuck, 0.0, 0), 0.0, "step {t}");
        }
        let released = stuck * 0.9995;
        assert_eq!(p.pace(199 + HOLD_PATIENCE, released, 0.0, 0), CREEP);
        // Let go, it creeps while E stays under twice its value then.
        assert_eq!(p.pace(300, released * RELEASE_GROWTH, 0.0, 0), CREEP);
        // Past that, held again: a new hold from there, let go in its turn.
        let grown = released * RELEASE_GROWTH * 1.01;
        for t in 301..301 + HOLD_PATIENCE {
            assert_eq!(p.pace(t, grown, 0.0, 0), 0.0, "step {t}");
        }
        assert_eq!(p.pace(301 + HOLD_PATIENCE, grown, 0.0, 0), CREEP);
        // A new formation starts a new hold: its high E is no worse than a best of its own.
        let mut p = Patience::default();
        for t in 0..=HOLD_PATIENCE {
            p.pace(t, 0.05, 0.0, 0);
        }
        assert_eq!(p.pace(HOLD_PATIENCE + 1, 0.05, 0.0, 0), CREEP, "let go");
        assert_eq!(
            p.pace(HOLD_PATIENCE + 2, 0.5, 0.0, 1),
            0.0,
            "re-formed: held"
        );
        assert_eq!(p.pace(HOLD_PATIENCE + 3, 0.4, 0.0, 1), 0.0);
    }

    #[test]
    fn the_virtual_leader_steps_lambda_toward_the_target_and_holds_when_the_error_is_high() {
        let mut m = square("");
        m.step();
        let before = m.virtual_leader().unwrap();
        m.step();
        let step = m.virtual_leader().unwrap() - before;
        assert!(
            (step.x - 0.1).abs() < 1e-12 && step.y.abs() < 1e-12,
            "{step}"
        );
        // Knock a member far off its slot: E over the threshold, the leader holds.
        m.swarm.position[2].x -= 1.0;
        m.swarm.touched = true;
        let held = m.course.hold_iterations;
        let at = m.virtual_leader().unwrap();
        m.step();
        assert_eq!(m.virtual_leader().unwrap(), at, "held");
        assert_eq!(m.course.hold_iterations, held + 1);
    }
}
