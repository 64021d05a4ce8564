//! Stage 8, control (SPEC 4.3, Eq. 16): every member's next position. An active member flies
//! its control from its local view ([`crate::control::member_control`], the one controller a
//! networked member runs too), the leader UAV the leader's step, a comm-lost member its
//! failsafe; a crashed one stays where it fell.

use glam::DVec3;

use super::flock::{self, Flock};
use super::parallel::{Chunk, Chunks};
use super::sense::{Seen, view};
use crate::control::{adaptive_step, control_for};
use crate::dynamics::Dynamics;
use crate::faults::failsafe_step;
use crate::world::{Status, above_ground};

/// What the members do this step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Command {
    /// Fly: the leader takes this step and every member its control.
    Fly(DVec3),
    /// The mission ended in the membership stage: active members hold (comm-lost ones still
    /// fly their failsafe), so that the detection is inside the record.
    Hold,
}

/// The motion model: Eq. 1's single integrator, or another one.
#[derive(Debug)]
pub(crate) enum Motion {
    /// `x(t+1) = x(t) + u(t)`, inline.
    SingleIntegrator,
    Model(Box<dyn Dynamics>),
}

impl Motion {
    fn integrate(&self, x: DVec3, u: DVec3) -> DVec3 {
        match self {
            Motion::SingleIntegrator => x + u,
            Motion::Model(m) => m.integrate(x, u),
        }
    }
}

/// Every member's next position into `next` (`phis`: this step's φ_i, for the adaptive step);
/// a networked member's process that flies only itself steps its own member alone, the others
/// staying where they are ([`Seen::solo_own`]; a loop of its own, so that the simulator's
/// loop is as it was). Returns how many pull/push terms hit the paper potential's singularity.
#[allow(clippy::too_many_arguments)]
pub(crate) fn run(
    t: u64,
    command: Command,
    next: &mut [DVec3],
    phis: &[f64],
    heard: &[u64],
    chunks: &mut Chunks,
    seen: &Seen,
    motion: &Motion,
    flocking: Option<&Flock>,
) -> u32 {
    let p = seen.params;
    let swarm = seen.swarm;
    let fly = |chunk: &mut Chunk, members: std::ops::Range<usize>, out: &mut [DVec3]| {
        let mut singular = 0;
        for (k, i) in members.enumerate() {
            let here = swarm.position[i];
            out[k] = match (swarm.status[i], command) {
                (Status::Crashed, _) => here,
                (Status::CommLost, _) => {
                    let others = chunk
                        .sensed_of(i)
                        .iter()
                        .map(|&j| swarm.position[j as usize]);
                    let lost_for = t - swarm.lost_since[i];
                    here + failsafe_step(here, lost_for, p, seen.obstacles, others)
                }
                (Status::Active, Command::Hold) => here,
                (Status::Active, Command::Fly(step)) if seen.flies(i) => here + step,
                (Status::Active, Command::Fly(step)) if let Some(f) = flocking => {
                    match flock::step(seen, i, heard[i], step, chunk, f) {
                        Some(s) => motion.integrate(here, above_ground(here, s, p.flight_floor())),
                        None => here,
                    }
                }
                (Status::Active, Command::Fly(step)) => {
                    let lambda = adaptive_step(phis[i], swarm.phi_previous[i], p);
                    match view(seen, heard[i], i, step, chunk, true) {
                        Some(view) => {
                            let c = control_for(p.potential, &view, lambda, p);
                            singular += c.singular;
                            motion.integrate(here, above_ground(here, c.step, p.flight_floor()))
                        }
                        None => here,
                    }
                }
            };
        }
        chunk.count += singular;
    };
    match seen.solo_own() {
        // Only its own member flies; the others stay where they last said they were.
        Some(own) => {
            next.copy_from_slice(&swarm.position);
            chunks.run_one(own, next, fly);
        }
        None => chunks.run(next, fly),
    }
    chunks.take_count()
}

#[cfg(test)]
mod tests {
    use crate::mission::fixture::square;
    use crate::world::Status;

    #[test]
    fn members_in_shape_ride_the_leaders_step_and_a_comm_lost_one_hovers() {
        let mut m = square("[[faults]]\nat = 2\nuav = 3\nkind = \"comm_loss\"\n");
        m.step();
        let before: Vec<_> = m.swarm.position.clone();
        m.step();
        assert_eq!(m.status(3), Status::CommLost);
        for (i, (now, then)) in m.swarm.position.iter().zip(&before).take(3).enumerate() {
            let moved = *now - *then;
            assert!(
                (moved.x - 0.1).abs() < 1e-9 && moved.y.abs() < 1e-9,
                "member {i}: {moved}"
            );
        }
        assert_eq!(m.swarm.position[3], before[3], "the failsafe hovers first");
    }
}
