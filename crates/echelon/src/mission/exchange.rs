//! Stage 2, exchange (SPEC 3): what each member receives of the others' states this step. In
//! the simulator every communicating member broadcasts over the radio model; in one process of
//! a networked swarm the states come from the real network instead (see [`super::replica`]).

use glam::DVec3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::leader::Leader;
use super::replica::Replica;
use super::state::SwarmState;
use crate::faults::Lie;
use crate::radio::Radio;
use crate::world::Status;

/// Where the states a step works on come from.
#[derive(Clone, Debug)]
pub(crate) enum Exchange {
    /// The simulator's radio: every active member broadcasts (a Byzantine one lies).
    Broadcast(Broadcast),
    /// A networked swarm's process: the network brought them.
    Replica(Replica),
}

/// The simulator's broadcast, with a buffer for what liars say.
#[derive(Clone, Debug, Default)]
pub(crate) struct Broadcast {
    said: Vec<DVec3>,
}

impl Exchange {
    /// Step t's exchange: fills the radio with what was received.
    pub fn run(
        &mut self,
        t: u64,
        radio: &mut Radio,
        swarm: &mut SwarmState,
        leader: &mut dyn Leader,
        seed: u64,
        epsilon_r: f64,
    ) {
        match self {
            Exchange::Broadcast(b) => b.run(t, radio, swarm, leader, seed, epsilon_r),
            Exchange::Replica(r) => r.receive(t, radio, swarm, leader),
        }
    }

    /// Where the members said they were this step, when one of them lies (the simulator's
    /// broadcast; a networked swarm refuses liars).
    pub fn claimed(&self) -> Option<&[DVec3]> {
        match self {
            Exchange::Broadcast(b) if !b.said.is_empty() => Some(&b.said),
            _ => None,
        }
    }

    /// Where the step ends: a networked observer takes where the members said they are.
    pub fn settle(&mut self, next: &mut [DVec3], swarm: &SwarmState, leader: &mut dyn Leader) {
        if let Exchange::Replica(r) = self {
            r.settle(next, swarm, leader);
        }
    }
}

impl Broadcast {
    /// Every active member broadcasts its state; what reaches whom is the radio's.
    fn run(
        &mut self,
        t: u64,
        radio: &mut Radio,
        swarm: &SwarmState,
        leader: &dyn Leader,
        seed: u64,
        epsilon_r: f64,
    ) {
        let status = &swarm.status;
        let talking = |i: usize| status[i] == Status::Active;
        let anchor = leader.virtual_leader().unwrap_or_default();
        if swarm.lies.iter().all(Option::is_none) {
            self.said.clear();
            radio.transmit(t, &swarm.position, anchor, talking, talking);
            return;
        }
        // Byzantine members say something else; they fly honestly. Every member draws its
        // noise, so the stream does not depend on who lies.
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ t.wrapping_mul(0x2545_F491_4F6C_DD1D));
        self.said.clear();
        self.said
            .extend(swarm.position.iter().zip(&swarm.lies).map(|(p, lie)| {
                let noise = DVec3::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                );
                match lie {
                    None => *p,
                    Some(Lie::Offset) => *p + DVec3::new(epsilon_r, 0.0, -2.0),
                    Some(Lie::Random) => *p + noise * epsilon_r,
                    Some(Lie::Pull) => DVec3::new(p.x, p.y, 0.0),
                }
            }));
        radio.transmit(t, &self.said, anchor, talking, talking);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mission::leader::VirtualLeader;
    use crate::radio::Comm;

    #[test]
    fn active_members_broadcast_and_liars_lie() {
        let start = vec![
            DVec3::new(0.0, 0.0, 5.0),
            DVec3::new(2.0, 0.0, 5.0),
            DVec3::X,
        ];
        let mut swarm = SwarmState::new(start.clone());
        let mut leader = VirtualLeader {
            position: DVec3::new(1.0, 0.0, 5.0),
        };
        let mut radio = Radio::new(Comm::default(), 3, &start, leader.position);
        swarm.position[0].x = 0.5;
        swarm.position[2].x = 9.0;
        swarm.status[2] = Status::Crashed;
        swarm.lies[1] = Some(Lie::Pull);
        let mut exchange = Exchange::Broadcast(Broadcast::default());
        exchange.run(1, &mut radio, &mut swarm, &mut leader, 3, 1.5);
        let heard = |j| radio.heard(1, j).unwrap();
        assert_eq!((heard(0).sent, heard(0).position), (1, swarm.position[0]));
        assert_eq!(heard(0).anchor, leader.position, "stamped with the anchor");
        assert_eq!(
            heard(1).position,
            DVec3::new(2.0, 0.0, 0.0),
            "says it is at z = 0"
        );
        assert_eq!(heard(2).sent, 0, "a crashed member is silent");
        assert_eq!(heard(2).position, start[2]);
    }
}
