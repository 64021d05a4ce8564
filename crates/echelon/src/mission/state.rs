//! The swarm's per-member state, as columns (one structure of arrays): a stage that reads
//! positions touches only positions.

use glam::DVec3;

use crate::faults::Lie;
use crate::world::Status;

/// Every member's state that lives from step to step, member order.
#[derive(Clone, Debug)]
pub(crate) struct SwarmState {
    /// Where each member is (in a member's replica: where it last heard the others were).
    pub position: Vec<DVec3>,
    /// Active, comm-lost or crashed.
    pub status: Vec<Status>,
    /// The iteration a member's link was lost (the failsafe's clock).
    pub lost_since: Vec<u64>,
    /// φ_i of the previous step, for the adaptive step (Eq. 23).
    pub phi_previous: Vec<f64>,
    /// Declared lost by silence: may be heard again and rejoin (a fault's UAV never is).
    pub dropped: Vec<bool>,
    /// Byzantine members and how they lie.
    pub lies: Vec<Option<Lie>>,
    /// Quadrotors whose rotor 0 has stopped.
    pub motor_lost: Vec<bool>,
    /// Under a vehicle model that hides the truth, how far each member's reference is from
    /// where it believes its vehicle to be this iteration (empty otherwise): the collision
    /// guard keeps references apart by that much more (see [`crate::control::LocalView::margin`]).
    pub lag: Vec<f64>,
    /// Set when a status or a position changed outside the integration (faults, the network):
    /// what was indexed for sensing at the last record is stale.
    pub touched: bool,
}

impl SwarmState {
    /// Every member active where it starts.
    pub fn new(position: Vec<DVec3>) -> SwarmState {
        let n = position.len();
        SwarmState {
            position,
            status: vec![Status::Active; n],
            lost_since: vec![0; n],
            phi_previous: vec![0.0; n],
            dropped: vec![false; n],
            lies: vec![None; n],
            motor_lost: vec![false; n],
            lag: Vec::new(),
            touched: true,
        }
    }

    /// How many members the scenario has (crashed ones included).
    pub fn len(&self) -> usize {
        self.position.len()
    }
}
