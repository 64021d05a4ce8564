//! Each member's own course in distributed coordination: its leader step along the planned
//! path, paced by its own E with its own patience and steering (see [`Consensus::lead`]).

use glam::DVec3;

use super::Consensus;
use crate::formation::Formation;
use crate::mission::lead::Patience;
use crate::params::Params;
use crate::world::{Obstacle, Status, above_ground};

/// What a member's own course needs this step.
pub(crate) struct Route<'a> {
    pub path: &'a [DVec3],
    pub plans: u64,
    pub target: DVec3,
    pub obstacles: &'a [Obstacle],
    pub radius: f64,
    pub band: f64,
    pub flying: bool,
    /// The iteration, and the formation's epoch (a hold's patience is of one formation).
    pub t: u64,
    pub epoch: u64,
}

impl Consensus {
    /// Every active formation member's own leader step (VLT), paced by its own E by the 2 %
    /// rule (`speed` of E) with its own patience ([`Patience`]); returns their mean, the
    /// swarm's step, or `None` if one is non-finite.
    pub fn lead(
        &mut self,
        status: &[Status],
        formation: &Formation,
        course: &Route,
        speed: impl Fn(f64) -> f64,
        params: &Params,
    ) -> Option<DVec3> {
        if course.plans != self.route_plan {
            self.route_plan = course.plans;
            self.route = course.path.to_vec();
            self.waypoint.fill(0);
        }
        let mut sum = DVec3::ZERO;
        let mut count = 0.0;
        for i in self.active(formation, status) {
            let x = self.estimate[i];
            let error = self.acts_on[i].0;
            // Held at a waypoint (or gathering), the patience waits, as the leader's does.
            let pace = match course.flying {
                true => self.patience[i].pace(course.t, error, speed(error), course.epoch),
                false => {
                    self.patience[i] = Patience::default();
                    0.0
                }
            };
            let steering = &mut self.steering[i];
            let step = if !course.flying {
                DVec3::ZERO
            } else if pace > 0.0 {
                let w = &mut self.waypoint[i];
                while *w + 1 < self.route.len() && (self.route[*w] - x).length() <= params.lambda {
                    *w += 1;
                }
                let goal = self.route.get(*w).copied().unwrap_or(course.target);
                let (o, r, band) = (course.obstacles, course.radius, course.band);
                steering.step(x, goal, o, r, params, band) * pace
            } else {
                steering.escape(x, course.obstacles, course.radius, params)
            };
            if !step.is_finite() {
                return None;
            }
            let step = above_ground(x, step, params.flight_floor());
            self.step[i] = step;
            sum += step;
            count += 1.0;
        }
        Some(if count > 0.0 {
            sum / count
        } else {
            DVec3::ZERO
        })
    }
}
