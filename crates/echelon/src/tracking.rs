//! Tracking the target (SPEC 4.5, Eqs. 25–27): the step of whoever leads.
//!
//! In VLT the virtual leader is a computed point, in LT a real UAV; both steer the same way so
//! that the two methods differ only in who leads. The leader sees every obstacle grown by the
//! formation radius r_f horizontally plus ε_r all round, so the members, not just the centre,
//! keep out of the obstacles' push. Near a grown obstacle the part of the goal step that points
//! into it is turned, smoothly, into a step along its surface (a tangent of fixed sense when the
//! obstacle is head-on): a head-on obstacle cannot hold it in a symmetric equilibrium.

use glam::DVec3;

use crate::params::Params;
use crate::spatial::ObstacleIndex;
use crate::world::Obstacle;

/// Up to this many obstacles the leader tests every one each step; beyond, those an index lists
/// near it.
const FEW_OBSTACLES: usize = 16;

/// Clearance of `p` beyond obstacle `o` grown by `radius` horizontally and ε_r all round.
pub fn clearance(o: &Obstacle, p: DVec3, radius: f64, epsilon_r: f64) -> f64 {
    o.inflated_distance(p, radius) - epsilon_r
}

/// The leader's obstacle-avoidance state: for each obstacle whose band it is in, the sense
/// (±1) in which it slides along it. Chosen once on contact and kept until the leader leaves
/// the band: a sense re-chosen every iteration from the goal direction dithers on a flat face.
///
/// Among many obstacles only those that can matter are tested: those an index lists within
/// reach of the leader (everything whose grown clearance could be under the band or under a
/// step), and those it is sliding along.
#[derive(Clone, Debug, Default)]
pub struct Steering {
    senses: Vec<f64>,
    /// The obstacles near, indexed for one formation radius.
    index: Option<(ObstacleIndex, f64)>,
    /// This step's obstacles to test, ascending.
    candidates: Vec<u32>,
    /// Those with a sense, ascending.
    sliding: Vec<u32>,
}

impl Steering {
    /// The obstacles to test at `position` for a formation of `radius`, into `candidates`.
    fn gather(&mut self, position: DVec3, obstacles: &[Obstacle], radius: f64, params: &Params) {
        self.candidates.clear();
        if obstacles.len() <= FEW_OBSTACLES {
            self.candidates.extend(0..obstacles.len() as u32);
            return;
        }
        // Beyond this reach an obstacle's grown clearance exceeds the widest band (ε_r) by
        // two steps: it neither slides the leader nor can be entered by its step.
        let reach = radius + 2.0 * params.epsilon_r + 2.0 * params.lambda + 0.01;
        match &mut self.index {
            Some((index, r)) if *r != radius => {
                index.rebuild(obstacles, reach);
                *r = radius;
            }
            Some(_) => {}
            None => self.index = Some((ObstacleIndex::build(obstacles, reach), radius)),
        }
        let near = self.index.as_ref().expect("built above").0.near(position);
        self.candidates.extend_from_slice(near);
        self.candidates.extend_from_slice(&self.sliding);
        self.candidates.sort_unstable();
        self.candidates.dedup();
    }
}

impl Steering {
    /// The leader's step toward `goal`, at most λ long (SPEC 4.5): the goal direction
    /// `λ (x* − x)/max(‖x* − x‖, λ)`; within `band` (ε_r for the straight planner; 0 on a
    /// planned path, which already keeps the clearance) outside each grown obstacle, a step
    /// that points into it is blended (weight rising from 0 at the band's edge to 1 on the grown
    /// surface) into a slide along the surface at the same speed; inside a grown obstacle it is
    /// pushed out. Clamped to λ; a step that would go deeper into a grown obstacle, or into an
    /// obstacle itself, is not taken.
    pub fn step(
        &mut self,
        position: DVec3,
        goal: DVec3,
        obstacles: &[Obstacle],
        radius: f64,
        params: &Params,
        band: f64,
    ) -> DVec3 {
        let lambda = params.lambda;
        self.senses.resize(obstacles.len(), 0.0);
        self.gather(position, obstacles, radius, params);
        let to_goal = goal - position;
        let mut v = to_goal / to_goal.length().max(lambda) * lambda;
        for &k in &self.candidates {
            let (o, sense) = (&obstacles[k as usize], &mut self.senses[k as usize]);
            let c = clearance(o, position, radius, params.epsilon_r);
            if c >= band {
                *sense = 0.0;
                continue;
            }
            let n = o.inflated_normal(position, radius);
            let w = if band > 0.0 {
                (1.0 - c / band).clamp(0.0, 1.0)
            } else {
                1.0
            };
            let inward = v.dot(n);
            if inward < 0.0 {
                match DVec3::new(-n.y, n.x, 0.0).try_normalize() {
                    Some(tangent) => {
                        if *sense == 0.0 {
                            // Go round on the goal's side; a fixed +90° when it is head-on.
                            let side = v.dot(tangent);
                            *sense = if side.abs() > 0.05 * lambda {
                                side.signum()
                            } else {
                                1.0
                            };
                        }
                        v = (1.0 - w) * v + w * v.length() * *sense * tangent;
                    }
                    // Straight above or below: just stop closing in.
                    None => v -= w * inward * n,
                }
            }
            if c < 0.0 {
                v += n * lambda * (-c / params.epsilon_r).min(1.0);
            }
        }
        let v = v.clamp_length_max(lambda);
        let near = &self.candidates;
        let step = if is_allowed(position, v, obstacles, near, radius, params.epsilon_r) {
            v
        } else {
            // Drop whatever points into the grown obstacles (every one of them: a far one's
            // normal can still point against the step); hold if even that is not allowed.
            let mut slide = v;
            for o in obstacles {
                let n = o.inflated_normal(position, radius);
                slide -= n * slide.dot(n).min(0.0);
            }
            if is_allowed(position, slide, obstacles, near, radius, params.epsilon_r) {
                slide
            } else {
                DVec3::ZERO
            }
        };
        // Wedged between two grown obstacles (sliding along one runs into the other): go round
        // the other way next time. A pocket with no way out still ends as a stall.
        if step.length() < 0.25 * lambda && to_goal.length() > lambda {
            for &k in near {
                let s = &mut self.senses[k as usize];
                *s = -*s;
            }
        }
        let senses = &self.senses;
        self.sliding.clear();
        self.sliding
            .extend(near.iter().copied().filter(|&k| senses[k as usize] != 0.0));
        step
    }
}

impl Steering {
    /// The step out of the grown obstacles the leader is inside (zero when it is inside none):
    /// taken even while the 2 % rule holds the leader, because a formation that has grown around
    /// a leader near an obstacle (after a re-formation) is pushed out of shape by the obstacle
    /// until the leader moves away, so holding would hold forever.
    pub fn escape(
        &mut self,
        position: DVec3,
        obstacles: &[Obstacle],
        radius: f64,
        params: &Params,
    ) -> DVec3 {
        self.gather(position, obstacles, radius, params);
        let near = &self.candidates;
        let mut v = DVec3::ZERO;
        for o in near.iter().map(|&k| &obstacles[k as usize]) {
            let c = clearance(o, position, radius, params.epsilon_r);
            if c < 0.0 {
                v += o.inflated_normal(position, radius)
                    * params.lambda
                    * (-c / params.epsilon_r).min(1.0);
            }
        }
        let v = v.clamp_length_max(params.lambda);
        if is_allowed(position, v, obstacles, near, radius, params.epsilon_r) {
            v
        } else {
            DVec3::ZERO
        }
    }
}

/// A step is allowed if it enters no obstacle and goes no deeper into any grown obstacle (of
/// those listed in `near`: the others are too far for a step to matter).
fn is_allowed(
    position: DVec3,
    v: DVec3,
    obstacles: &[Obstacle],
    near: &[u32],
    radius: f64,
    epsilon_r: f64,
) -> bool {
    let next = position + v;
    near.iter().map(|&k| &obstacles[k as usize]).all(|o| {
        let after = clearance(o, next, radius, epsilon_r);
        o.signed_distance(next) > 0.0
            && (after >= 0.0 || after >= clearance(o, position, radius, epsilon_r))
    })
}

/// Moves a starting point out of every grown obstacle (at most `max_moves` steps of λ), so that
/// the virtual leader never starts inside one. Returns the point unchanged when it is clear.
pub fn place_clear(
    mut p: DVec3,
    obstacles: &[Obstacle],
    radius: f64,
    params: &Params,
    max_moves: usize,
) -> DVec3 {
    for _ in 0..max_moves {
        let Some(worst) = obstacles
            .iter()
            .map(|o| (o, clearance(o, p, radius, params.epsilon_r)))
            .filter(|(_, c)| *c < 0.0)
            .min_by(|a, b| a.1.total_cmp(&b.1))
        else {
            break;
        };
        let n = worst.0.inflated_normal(p, radius);
        // Stay at the flight altitude: sideways, out of the footprint where the way out of the
        // grown body is straight up or down (it went above z*, or under the ground, and the
        // gathering could never end).
        let flat =
            (n.truncate().try_normalize()).unwrap_or_else(|| worst.0.footprint_normal(p, radius));
        p += flat.extend(0.0) * params.lambda;
    }
    p
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec2;

    fn fly(start: DVec3, goal: DVec3, obstacles: &[Obstacle], radius: f64) -> (Vec<DVec3>, bool) {
        let params = Params::default();
        let mut steering = Steering::default();
        let mut p = start;
        let mut path = vec![p];
        for _ in 0..5000 {
            if (goal - p).length() < 1e-9 {
                return (path, true);
            }
            let v = steering.step(p, goal, obstacles, radius, &params, params.epsilon_r);
            assert!(v.length() <= params.lambda + 1e-12);
            p += v;
            path.push(p);
        }
        (path, false)
    }

    #[test]
    fn free_flight_is_a_straight_line_at_lambda() {
        let (path, arrived) = fly(
            DVec3::new(0.0, 0.0, 5.0),
            DVec3::new(3.05, 0.0, 5.0),
            &[],
            1.0,
        );
        assert!(arrived);
        assert_eq!(path.len(), 32, "30 full steps and one of 0.05");
    }

    #[test]
    fn head_on_cylinder_is_passed_with_clearance_of_the_formation() {
        let radius = 0.87;
        let obstacles = [Obstacle::Cylinder {
            base: DVec2::new(10.0, 0.0),
            radius: 2.0,
            height: 12.0,
        }];
        let (path, arrived) = fly(
            DVec3::new(0.0, 0.0, 5.0),
            DVec3::new(20.0, 0.0, 5.0),
            &obstacles,
            radius,
        );
        assert!(arrived, "not trapped by the symmetric equilibrium");
        let worst = path
            .iter()
            .map(|p| clearance(&obstacles[0], *p, radius, 1.5))
            .fold(f64::INFINITY, f64::min);
        assert!(worst > -1e-9, "entered the grown obstacle: {worst}");
        let length: f64 = path.windows(2).map(|w| (w[1] - w[0]).length()).sum();
        assert!(length < 20.0 * 1.6, "detour {length}");
    }

    #[test]
    fn boxes_and_spheres_are_passed_too() {
        let obstacles = [
            Obstacle::Box {
                min: DVec3::new(5.0, -3.0, 0.0),
                max: DVec3::new(7.0, 2.0, 9.0),
            },
            Obstacle::Sphere {
                center: DVec3::new(13.0, 1.0, 5.0),
                radius: 1.5,
            },
        ];
        let (path, arrived) = fly(
            DVec3::new(0.0, 0.0, 5.0),
            DVec3::new(20.0, 0.0, 5.0),
            &obstacles,
            1.0,
        );
        assert!(arrived);
        for o in &obstacles {
            assert!(path.iter().all(|p| clearance(o, *p, 1.0, 1.5) > -1e-9));
        }
    }

    #[test]
    fn place_clear_moves_out_of_a_grown_obstacle() {
        let params = Params::default();
        let o = [Obstacle::Cylinder {
            base: DVec2::ZERO,
            radius: 1.0,
            height: 10.0,
        }];
        let p = place_clear(DVec3::new(2.0, 0.0, 5.0), &o, 1.0, &params, 1000);
        assert!(clearance(&o[0], p, 1.0, 1.5) >= 0.0);
        assert!((p.z - 5.0).abs() < 1e-12 && p.y.abs() < 1e-9);
    }
}
