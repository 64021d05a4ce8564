//! Who leads the formation (SPEC 4.5): the virtual leader (VLT, Eq. 27) or a leader UAV (LT,
//! Eqs. 25–26). The two tracking methods differ only here; the mission picks one at
//! construction and every stage asks it, never which one it is.

use glam::DVec3;

use crate::gathering::leader_altitude_step;
use crate::params::Params;
use crate::radio::Radio;
use crate::topology::linked;

/// The formation's anchor and how it moves.
pub(crate) trait Leader: std::fmt::Debug + Send + Sync {
    /// Where the anchor is now.
    fn anchor(&self, position: &[DVec3]) -> DVec3;
    /// The virtual leader's position (VLT); `None` for LT.
    fn virtual_leader(&self) -> Option<DVec3>;
    /// The leader UAV (LT), which flies the leader's step, not the formation's; `None` for VLT.
    fn uav(&self) -> Option<usize>;
    /// The leader's step while the swarm gathers (Eq. 7): the leader UAV climbs to z*; the
    /// virtual leader is at z* already.
    fn gathering_step(&self, anchor: DVec3, params: &Params) -> DVec3;
    /// The anchor takes its step (the leader UAV takes it as a member, in the control).
    fn advance(&mut self, step: DVec3);
    /// A replica's agreed estimate of the virtual leader (Eqs. 2–3); nothing for LT.
    fn agree(&mut self, estimate: DVec3);
    /// Whether what a member received is carried forward by the anchor's steps since: the
    /// virtual leader's steps are shared state, which formation members fly (feed-forward).
    fn carries(&self, params: &Params) -> bool;
    /// The anchor as member `i` at `x` knows it: the virtual leader, or the leader UAV's state
    /// as received, if linked (out of range a follower has no one to follow).
    fn seen_by(&self, i: usize, x: DVec3, radio: &Radio, comm_range: f64) -> Option<DVec3>;
}

/// VLT: a computed point every member holds, not a UAV (Eq. 27).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct VirtualLeader {
    pub position: DVec3,
}

impl Leader for VirtualLeader {
    fn anchor(&self, _: &[DVec3]) -> DVec3 {
        self.position
    }
    fn virtual_leader(&self) -> Option<DVec3> {
        Some(self.position)
    }
    fn uav(&self) -> Option<usize> {
        None
    }
    fn gathering_step(&self, _: DVec3, _: &Params) -> DVec3 {
        DVec3::ZERO
    }
    fn advance(&mut self, step: DVec3) {
        self.position += step;
    }
    fn agree(&mut self, estimate: DVec3) {
        self.position = estimate;
    }
    fn carries(&self, params: &Params) -> bool {
        params.feedforward
    }
    fn seen_by(&self, _: usize, _: DVec3, _: &Radio, _: f64) -> Option<DVec3> {
        Some(self.position)
    }
}

/// LT: member `uav` leads; the followers keep the formation relative to it (Eqs. 25–26).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct LeaderUav {
    pub uav: usize,
}

impl Leader for LeaderUav {
    fn anchor(&self, position: &[DVec3]) -> DVec3 {
        position[self.uav]
    }
    fn virtual_leader(&self) -> Option<DVec3> {
        None
    }
    fn uav(&self) -> Option<usize> {
        Some(self.uav)
    }
    fn gathering_step(&self, anchor: DVec3, params: &Params) -> DVec3 {
        DVec3::Z * leader_altitude_step(anchor.z, params.altitude, params.max_step)
    }
    fn advance(&mut self, _: DVec3) {}
    fn agree(&mut self, _: DVec3) {}
    fn carries(&self, _: &Params) -> bool {
        false
    }
    fn seen_by(&self, i: usize, x: DVec3, radio: &Radio, comm_range: f64) -> Option<DVec3> {
        let p = radio.heard(i, self.uav)?.position;
        linked((x - p).length(), comm_range).then_some(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::radio::Comm;

    #[test]
    fn the_virtual_leader_moves_and_the_leader_uav_is_a_member() {
        let params = Params::default();
        let mut vl = VirtualLeader {
            position: DVec3::new(1.0, 2.0, 5.0),
        };
        vl.advance(DVec3::X * 0.1);
        assert_eq!(vl.anchor(&[]), DVec3::new(1.1, 2.0, 5.0));
        assert_eq!(vl.gathering_step(vl.position, &params), DVec3::ZERO);
        assert!(vl.uav().is_none() && vl.carries(&params));

        let positions = [DVec3::new(0.0, 0.0, 1.0), DVec3::new(3.0, 0.0, 1.0)];
        let lt = LeaderUav { uav: 1 };
        assert_eq!(lt.anchor(&positions), positions[1]);
        assert!(lt.uav() == Some(1) && !lt.carries(&params));
        // It climbs to z* at most max_step an iteration (Eq. 7).
        assert_eq!(
            lt.gathering_step(positions[1], &params),
            DVec3::Z * params.max_step
        );
        let radio = Radio::new(Comm::default(), 1, &positions, DVec3::ZERO);
        assert_eq!(
            lt.seen_by(0, positions[0], &radio, 10.0),
            Some(positions[1])
        );
        assert_eq!(
            lt.seen_by(0, positions[0], &radio, 2.0),
            None,
            "out of range"
        );
    }
}
