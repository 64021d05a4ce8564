//! Members flown from outside (a learner, a new controller, a script): a caller takes over any
//! members for a step with its own steps, and reads any member's local view as the controller
//! sees it. The members not taken over fly CBVLT as always, so a new controller is compared
//! against CBVLT on the same seeds, in the same swarm.

use glam::{DVec2, DVec3};

use super::Mission;
use super::parallel::Chunk;
use super::sense::{self, Seen};
use crate::control::{Neighbour, Sensed};
use crate::world::{Obstacle, Status};

/// A member's local view, owned (see [`crate::control::LocalView`]).
#[derive(Clone, Debug, PartialEq)]
pub struct View {
    /// Its own position.
    pub position: DVec3,
    /// Its slot's offset from the anchor.
    pub offset: DVec2,
    /// The anchor as it knows it (the virtual leader, or the leader UAV as received).
    pub anchor: DVec3,
    /// Its formation neighbours as received, with their desired distances.
    pub neighbours: Vec<Neighbour>,
    /// The bodies its sensors see within ε_r.
    pub sensed: Vec<Sensed>,
    /// The obstacles whose surface is within ε_r of it.
    pub obstacles: Vec<Obstacle>,
}

impl Mission {
    /// Member i's local view as it stands after the last step: what it received in that step's
    /// exchange, what its sensors see now. `None` for a member that is not an active formation
    /// member, or that cannot place itself (an LT follower that cannot hear its leader).
    pub fn view(&self, i: usize) -> Option<View> {
        if i >= self.swarm.len()
            || self.swarm.status[i] != Status::Active
            || !self.formed.formation.contains(i)
        {
            return None;
        }
        // What everyone knows now, carried by the virtual leader's step since the last sense.
        let by = sense::carried_by(self.leader.as_ref(), &self.scenario.params);
        let mut carry = crate::radio::Carry::default();
        self.radio.carry(by, &mut carry);
        let mut seen = seen!(self);
        if let Some(known) = self.radio.known(&carry) {
            seen = seen.knowing(known);
        }
        let mut chunk = Chunk {
            first: i,
            ..Chunk::default()
        };
        let heard = seen.heard(i);
        chunk.sensed_start.push(0);
        seen.sense(i, &mut chunk.sensed);
        chunk.sensed_start.push(chunk.sensed.len() as u32);
        chunk.trusted_start.push(0);
        if seen.params.resilient {
            super::trust::trust(&seen, i, heard, &mut chunk);
        }
        chunk.trusted_start.push(chunk.trusted.len() as u32);
        let v = sense::view(&seen, heard, i, DVec3::ZERO, &mut chunk, true)?;
        let eps = seen.params.epsilon_r;
        Some(View {
            position: v.position,
            offset: v.offset,
            anchor: v.anchor,
            neighbours: v.neighbours.to_vec(),
            sensed: v.sensed.to_vec(),
            obstacles: (v.obstacles.iter())
                .filter(|o| o.signed_distance(v.position) <= eps)
                .copied()
                .collect(),
        })
    }

    /// One iteration with the members in `commands` taken over: each active one moves by its
    /// own step (clamped to the largest step CBVLT can command, `max_step` + λ) instead of its
    /// control; the rest of the step is the same. A non-finite command is caught by the guard
    /// like any non-finite state (the member is quarantined). Returns as [`Mission::step`].
    pub fn step_with(&mut self, commands: &[(usize, DVec3)]) -> bool {
        self.commands.clear();
        self.commands.extend_from_slice(commands);
        let going = self.step();
        self.commands.clear();
        going
    }

    /// The taken-over members' next positions, over what the control stage computed.
    pub(super) fn take_over(&mut self) {
        let p = &self.scenario.params;
        let most = p.max_step + p.lambda;
        for &(i, u) in &self.commands {
            if i < self.next.len() && self.swarm.status[i] == Status::Active {
                let u = match u.is_finite() {
                    true if u.length_squared().is_finite() => u.clamp_length_max(most),
                    // A step so long that its squared length overflows clamped to nothing:
                    // it is longer than `most` whatever its direction.
                    true => (u / u.abs().max_element()).normalize() * most,
                    false => u,
                };
                self.next[i] = self.swarm.position[i] + u;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use glam::DVec3;

    use crate::mission::fixture::square;

    #[test]
    fn a_member_taken_over_moves_by_its_command_and_the_others_fly_cbvlt() {
        let mut a = square("");
        let mut b = square("");
        a.step();
        b.step();
        let before = a.swarm.position.clone();
        a.step_with(&[(1, DVec3::new(0.0, 0.05, 0.0))]);
        b.step();
        assert_eq!(a.swarm.position[1], before[1] + DVec3::new(0.0, 0.05, 0.0));
        for i in [0, 2, 3] {
            assert_eq!(a.swarm.position[i], b.swarm.position[i], "member {i}");
        }
        // Too long a step is clamped to max_step + λ; a NaN quarantines the member.
        let at = a.swarm.position[2];
        a.step_with(&[(2, DVec3::X * 10.0)]);
        let most = a.params().max_step + a.params().lambda;
        assert!(((a.swarm.position[2] - at).length() - most).abs() < 1e-12);
        // So is a finite step whose squared length overflows (it moved the member by 0).
        let at = a.swarm.position[2];
        a.step_with(&[(2, DVec3::new(-1e200, 1e200, 0.0))]);
        let moved = a.swarm.position[2] - at;
        assert!((moved.length() - most).abs() < 1e-12, "{moved}");
        assert!(
            moved.x < 0.0 && (moved.x + moved.y).abs() < 1e-12,
            "{moved}"
        );
        a.step_with(&[(3, DVec3::NAN)]);
        assert_eq!(a.status(3), crate::world::Status::Crashed);
        assert!(a.swarm.position.iter().all(|p| p.is_finite()));
    }

    #[test]
    fn the_view_is_the_one_the_controller_flies_by() {
        let mut m = square("");
        m.step();
        let v = m.view(0).unwrap();
        // A square in shape: three neighbours at the slots' distances, the anchor at the
        // virtual leader, and the two side neighbours within ε_r = 1.5 sensed.
        assert_eq!(v.neighbours.len(), 3);
        assert_eq!(v.anchor, m.virtual_leader().unwrap());
        for n in &v.neighbours {
            assert!(((n.position - v.position).length() - n.desired).abs() < 1e-9);
        }
        assert_eq!(v.sensed.len(), 2);
        assert!(v.obstacles.is_empty());
        assert!(m.view(9).is_none());
    }
}
