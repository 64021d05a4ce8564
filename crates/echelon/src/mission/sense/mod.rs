//! Stage 4, sense (SPEC 3): each member's view of the step, built once and used for its φ, its
//! control and the record: which formation neighbours it hears (linked, SPEC 3), the bodies its
//! sensors see within ε_r (members that lost their link included), and whether an obstacle is
//! pushing it. A member's [`LocalView`] is then drawn from these and nothing global.

use glam::{DVec2, DVec3};

use super::consensus::{Consensus, Solo};
use super::formed::Formed;
use super::leader::Leader;
use super::parallel::{Chunk, Chunks};
use super::state::SwarmState;
use super::trust::trust;
use crate::control::LocalView;
use crate::distances::Distances;
use crate::formation::EXACT_MAX;
use crate::geofence::Geofence;
use crate::params::Params;
use crate::potential::PushProfile;
use crate::radio::{self, Carry, Known, Radio, Received};
use crate::scenario::Scenario;
use crate::spatial::{CellGrid, GRID_FROM, ObstacleIndex, PARALLEL_POINTS, mapped};
use crate::topology::linked;
use crate::world::{Obstacle, Status};

/// Up to this many obstacles, a view holds them all; beyond, those the index lists near.
const FEW_OBSTACLES: usize = 16;

/// The step's views, and the indexes they are built through.
#[derive(Clone, Debug)]
pub(crate) struct Views {
    /// Bit k of `heard[i]`: member i hears its k-th formation link this step (see
    /// [`crate::formation::Formation::links`]).
    pub heard: Vec<u64>,
    /// Member i is within ε_r of an obstacle (large swarms only: what their 2 % rule leaves
    /// out, and what tells a subswarm it is passing an obstacle).
    pub pushed: Vec<bool>,
    /// The formation epoch the views were built for.
    pub epoch: u64,
    /// What the views are built through.
    pub index: Index,
}

/// What the step's views are built through.
#[derive(Clone, Debug)]
pub(crate) struct Index {
    /// With perfect links everyone knows the same of member j: its state as received, carried
    /// forward (see [`Seen::known`]). Listed once for all below [`PARALLEL_POINTS`] members;
    /// beyond, read from the mailboxes as needed (see [`Known`]), and this is empty.
    pub known: Vec<DVec3>,
    /// Beyond them, each stamp's carry at the sense stage (see [`Radio::carry`]): what the
    /// step's views carry the mailboxes' states by. ([`crate::Mission::view`] between steps
    /// finds its own, for the leader where it is then.)
    pub carry: Carry,
    /// With perfect links in a swarm that flows round obstacles: whether member j, where
    /// everyone knows it to be, is within ε_r of an obstacle (empty otherwise).
    pub known_near: Vec<bool>,
    /// With perfect links, whether every formation member's state arrived this step: no
    /// link need be asked whether it is fresh (see [`crate::control::Sensed::paced`]).
    pub all_fresh: bool,
    /// Every physical body by x–y cell (side ε_r), beyond [`GRID_FROM`] members.
    pub bodies: CellGrid,
    /// Up to [`GRID_FROM`] members, every pair's distance.
    pub pairs: Distances,
    /// The obstacles by cell, out to ε_r: what a member's push can feel.
    pub near: ObstacleIndex,
}

impl Views {
    /// Views for a swarm of `n` among `obstacles`.
    pub fn new(n: usize, obstacles: &[Obstacle], epsilon_r: f64) -> Views {
        Views {
            heard: vec![0; n],
            pushed: vec![false; n],
            epoch: u64::MAX,
            index: Index {
                known: Vec::new(),
                carry: Carry::default(),
                known_near: Vec::new(),
                all_fresh: false,
                bodies: CellGrid::default(),
                pairs: Distances::default(),
                near: ObstacleIndex::build(obstacles, epsilon_r),
            },
        }
    }

    /// Indexes the physical bodies where they are now: by cell beyond [`GRID_FROM`] members,
    /// every pair's distance up to it.
    pub fn index_bodies(&mut self, swarm: &SwarmState, epsilon_r: f64) {
        if swarm.len() > GRID_FROM {
            let status = &swarm.status;
            self.index
                .bodies
                .rebuild(&swarm.position, |j| status[j].is_physical(), epsilon_r);
        } else {
            self.index.pairs.rebuild(&swarm.position);
        }
    }
}

/// What every member's view is drawn from this step.
#[derive(Clone, Copy)]
pub(crate) struct Seen<'a> {
    pub swarm: &'a SwarmState,
    pub formed: &'a Formed,
    pub leader: &'a dyn Leader,
    pub radio: &'a Radio,
    pub params: &'a Params,
    pub obstacles: &'a [Obstacle],
    pub fences: &'a [Geofence],
    pub near: &'a ObstacleIndex,
    pub bodies: &'a CellGrid,
    /// Up to [`GRID_FROM`] members: every pair's distance, if measured where they are now
    /// (not if a position changed since the last record without the index rebuilt).
    pairs: Option<&'a Distances>,
    /// The virtual leader, when received states are carried forward by its steps.
    carried_by: Option<DVec3>,
    /// The leader UAV (LT).
    uav: Option<usize>,
    /// What everyone knows of each member, with perfect links.
    known_all: Option<Known<'a>>,
    /// With them, whether every formation member was heard this step.
    all_fresh: bool,
    /// With it, in a swarm that flows round obstacles, which of them are near one.
    known_near: Option<&'a [bool]>,
    /// Distributed VLT: each member's own estimate of the virtual leader, and its own steps.
    own: Option<&'a Consensus>,
    /// A networked member's process that flies only itself: whom it keeps.
    solo: Option<Solo>,
    /// A yielding ring's slides this step, by member (see [`Formed::slid`]).
    slid: Option<&'a [DVec2]>,
    /// Beyond [`EXACT_MAX`] members, the push's balance distance (see
    /// [`LocalView::clear_by`]), found once for every view; zero otherwise.
    clear_by: f64,
    /// The anchor every member holds alike, found once for every view: the virtual leader,
    /// in a swarm not flown in subswarms nor by each member's own estimate (see
    /// [`Seen::anchor_of`]).
    shared_anchor: Option<DVec3>,
}

impl<'a> Seen<'a> {
    /// The views of `swarm` in `formed` led by `leader`, received over `radio`, in `scenario`'s
    /// world, through `index`; in distributed coordination, each from its member's own
    /// estimates (`consensus`).
    pub fn new(
        swarm: &'a SwarmState,
        formed: &'a Formed,
        leader: &'a dyn Leader,
        radio: &'a Radio,
        scenario: &'a Scenario,
        index: &'a Index,
        consensus: Option<&'a Consensus>,
    ) -> Seen<'a> {
        let params = &scenario.params;
        let own = consensus.filter(|c| c.vlt);
        Seen {
            swarm,
            formed,
            leader,
            radio,
            params,
            obstacles: &scenario.obstacles,
            fences: &scenario.geofences,
            near: &index.near,
            bodies: &index.bodies,
            pairs: (!swarm.touched).then_some(&index.pairs),
            carried_by: carried_by(leader, params),
            uav: leader.uav(),
            // Each member carries what it received by its own steps: no one knowledge for all.
            known_all: known(&index.known, &index.carry, radio).filter(|_| own.is_none()),
            all_fresh: index.all_fresh,
            known_near: (radio.is_perfect() && own.is_none() && !index.known_near.is_empty())
                .then_some(&index.known_near[..]),
            own,
            solo: consensus.and_then(|c| c.only),
            slid: (!formed.sliding.is_empty()).then_some(&formed.slid[..]),
            clear_by: if swarm.len() > EXACT_MAX {
                PushProfile::of(params).balance()
            } else {
                0.0
            },
            shared_anchor: leader
                .virtual_leader()
                .filter(|_| own.is_none() && formed.formation.subswarms().is_none()),
        }
    }

    /// The same views, with what everyone knows (perfect links) taken from `known` instead
    /// (a view between steps: carried by the anchor's steps since the last sense stage).
    pub fn knowing(mut self, known: Known<'a>) -> Seen<'a> {
        if self.known_all.is_some() {
            self.known_all = Some(known);
            self.known_near = None;
        }
        self
    }

    /// Whether member i's view is built at all: a networked member's process that flies only
    /// itself builds its own alone (see [`crate::Mission::solo`]).
    #[inline]
    pub fn keeps(&self, i: usize) -> bool {
        self.solo.is_none_or(|o| o.own == i)
    }

    /// The member a networked process that flies only itself flies (see [`Seen::keeps`]).
    #[inline]
    pub fn solo_own(&self) -> Option<usize> {
        self.solo.map(|o| o.own)
    }

    /// Whether member i's φ is measured: a process that flies only itself measures its own,
    /// and under LT the leader UAV's too (its E paces the leader's step every follower feeds
    /// forward).
    #[inline]
    pub fn measures(&self, i: usize) -> bool {
        Solo::kept(self.solo, i)
    }

    /// Whether member `i` is the leader UAV.
    #[inline]
    pub fn flies(&self, i: usize) -> bool {
        self.uav == Some(i)
    }

    /// What member i knows of member j now: its last received state, carried forward by the
    /// virtual leader's steps since (formation members feed them forward); `None` if never
    /// heard.
    #[inline]
    pub fn known(&self, i: usize, j: usize) -> Option<DVec3> {
        match self.known_all {
            Some(known) => Some(known.at(j)),
            None => self.radio.heard(i, j).map(|m| self.carry(i, m)),
        }
    }

    /// What member i knows of a sender now from state `m` it received.
    #[inline]
    fn carry(&self, i: usize, m: Received) -> DVec3 {
        match self.own {
            None => carried(m, self.carried_by),
            Some(own) => own.carried(i, m, self.params.feedforward),
        }
    }

    /// Whether members at `a` and `b` are linked (SPEC 3).
    fn linked(&self, a: DVec3, b: DVec3) -> bool {
        // Positions are always finite (the guard sees to it): within an infinite range.
        self.params.comm_range == f64::INFINITY || linked((a - b).length(), self.params.comm_range)
    }

    /// Which of member i's formation links it hears: received, linked, and not the leader UAV
    /// (it is the anchor, not a neighbour).
    pub fn heard(&self, i: usize) -> u64 {
        if self.known_all.is_some() && self.uav.is_none() && self.params.comm_range == f64::INFINITY
        {
            // Perfect links in an infinite range, no leader UAV among the links: all of them.
            return u64::MAX;
        }
        let x = self.swarm.position[i];
        let mut mask = 0;
        self.formed.formation.each_link(i, |l| {
            if self.flies(l.member) {
                return;
            }
            if let Some(p) = self.known(i, l.member)
                && self.linked(x, p)
            {
                // A complete graph has at most 64 links (one more only in the step a member
                // rejoins a 64-member swarm, which re-forms it at once).
                mask |= 1u64.checked_shl(l.entry).unwrap_or(0);
            }
        });
        mask
    }

    /// Every physical body member i senses (within ε_r): by a scan in member order for a small
    /// swarm, through the cell grid for a large one (in cell order).
    pub fn sense(&self, i: usize, out: &mut Vec<u32>) {
        let position = &self.swarm.position;
        let status = &self.swarm.status;
        let x = position[i];
        let r = self.params.epsilon_r;
        if let Some(pairs) = self.pairs.filter(|p| p.len() == position.len()) {
            // Measured where the members are: at the record after the integration, or again in
            // the sense stage after a position changed outside it.
            let d = pairs.row(i);
            for (j, (d, s)) in d.iter().zip(status).enumerate() {
                debug_assert!(!s.is_physical() || *d == (x - position[j]).length());
                if j != i && s.is_physical() && *d <= r {
                    out.push(j as u32);
                }
            }
        } else if position.len() <= GRID_FROM {
            for (j, (p, s)) in position.iter().zip(status).enumerate() {
                if j != i && s.is_physical() && (x - *p).length() <= r {
                    out.push(j as u32);
                }
            }
        } else {
            self.bodies.near(x, r, |j| {
                if j != i && status[j].is_physical() && (x - position[j]).length() <= r {
                    out.push(j as u32);
                }
            });
        }
    }

    /// Whether an obstacle is pushing member i (its surface within ε_r).
    pub fn near_obstacle(&self, i: usize) -> bool {
        self.near_obstacle_at(self.swarm.position[i])
    }

    /// Whether an obstacle is pushing member i, found once for all where the swarm knows the
    /// members to be if it does: with perfect links an active member is known where it is.
    fn pushed(&self, i: usize) -> bool {
        match self.known_near {
            Some(near) if self.swarm.status[i] == Status::Active => {
                debug_assert_eq!(
                    self.known_all.map(|k| k.at(i)),
                    Some(self.swarm.position[i])
                );
                near[i]
            }
            _ => self.near_obstacle(i),
        }
    }

    /// Whether a wall holds member i: an obstacle pushes it, or a fence's boundary is within
    /// ε_r of it (or it is outside a keep-in's band). What a large swarm flows round.
    fn walled(&self, i: usize) -> bool {
        let x = self.swarm.position[i];
        self.pushed(i) || (self.fences.iter()).any(|f| f.blocks(x, self.params.epsilon_r))
    }

    /// Whether an obstacle's surface is within ε_r of x.
    pub fn near_obstacle_at(&self, x: DVec3) -> bool {
        near_obstacle(x, self.obstacles, self.near, self.params.epsilon_r)
    }

    /// Member i's anchor (position and step this iteration) and the offset its slot is
    /// measured from; `None` if it does not know where the anchor is (an LT follower that never
    /// heard its leader, or is out of its range).
    #[inline]
    pub fn anchor_of(&self, i: usize, leader_step: DVec3) -> Option<(DVec3, DVec3, DVec2)> {
        // Every member's, without subswarms, distribution or a leader UAV: what the regime and
        // the leader below would say for each member.
        if let Some(anchor) = self.shared_anchor {
            return Some((anchor, leader_step, DVec2::ZERO));
        }
        let f = &self.formed.formation;
        match self.formed.regime.anchor_of(f, i) {
            // A member of a subswarm follows the subswarm's leader, with its step.
            Some(sub) => Some((sub.position, sub.step, sub.origin)),
            // Distributed: its own estimate of the virtual leader, and its own step.
            None if let Some(own) = self.own => Some((own.estimate[i], own.step[i], DVec2::ZERO)),
            None => {
                let x = self.swarm.position[i];
                let a = self
                    .leader
                    .seen_by(i, x, self.radio, self.params.comm_range)?;
                Some((a, leader_step, DVec2::ZERO))
            }
        }
    }

    /// The obstacles a view at `x` holds: all of a few, or those the index lists near.
    pub fn obstacles_near<'o>(&self, x: DVec3, out: &'o mut Vec<Obstacle>) -> &'o [Obstacle]
    where
        'a: 'o,
    {
        if self.obstacles.len() > FEW_OBSTACLES {
            out.clear();
            out.extend(
                self.near
                    .near(x)
                    .iter()
                    .map(|&k| self.obstacles[k as usize]),
            );
            out
        } else {
            self.obstacles
        }
    }

    /// Whether member i gets a control this step: an active formation member other than the
    /// leader UAV (which flies the leader's step), or a comm-lost one (its failsafe senses).
    fn senses(&self, i: usize) -> bool {
        match self.swarm.status[i] {
            Status::CommLost => true,
            Status::Active => self.formed.formation.contains(i) && !self.flies(i),
            Status::Crashed => false,
        }
    }
}

/// The virtual leader, when received states are carried forward by its steps (VLT with
/// feed-forward).
pub(crate) fn carried_by(leader: &dyn Leader, params: &Params) -> Option<DVec3> {
    leader
        .carries(params)
        .then(|| leader.virtual_leader())
        .flatten()
}

/// What a receiver knows of a sender now from state `m`: carried forward by the virtual
/// leader's steps since it was sent (`carried_by` the virtual leader now).
#[inline]
fn carried(m: Received, carried_by: Option<DVec3>) -> DVec3 {
    m.position + radio::carry(carried_by, m.anchor)
}

/// Whether an obstacle's surface is within `eps` of x (`near` indexes `obstacles`).
fn near_obstacle(x: DVec3, obstacles: &[Obstacle], near: &ObstacleIndex, eps: f64) -> bool {
    let close = |o: &Obstacle| o.signed_distance(x) <= eps;
    if obstacles.len() > FEW_OBSTACLES {
        near.near(x).iter().any(|&k| close(&obstacles[k as usize]))
    } else {
        obstacles.iter().any(close)
    }
}

/// In a swarm that `flows` round obstacles, with perfect links: which members, where everyone
/// knows them to be, are within ε_r of an obstacle, once for all (into `index.known_near`).
pub(crate) fn know_near(
    index: &mut Index,
    radio: &Radio,
    flows: bool,
    obstacles: &[Obstacle],
    eps: f64,
) {
    let Index {
        known: list,
        carry,
        known_near,
        near,
        ..
    } = index;
    known_near.clear();
    if let Some(known) = known(list, carry, radio).filter(|_| flows) {
        let near = |j: usize| near_obstacle(known.at(j), obstacles, near, eps);
        mapped(known.len(), known_near, near);
    }
}

/// With perfect links, what everyone knows of each member (see [`know`]): from `list` below
/// [`PARALLEL_POINTS`] members, else from the mailboxes by each stamp's `carry`.
fn known<'a>(list: &'a [DVec3], carry: &'a Carry, radio: &'a Radio) -> Option<Known<'a>> {
    match radio.is_perfect() && listed(radio) {
        true => Some(Known::listed(list)),
        false => radio.known(carry),
    }
}

/// Whether what everyone knows is listed (below [`PARALLEL_POINTS`] members) rather than
/// read from the mailboxes.
fn listed(radio: &Radio) -> bool {
    radio.len() < PARALLEL_POINTS
}

/// With perfect links, what everyone knows of each member now: below [`PARALLEL_POINTS`]
/// members its position carried, listed (a small swarm's list costs little memory and saves
/// each read two loads); beyond, each stamp's carry, and the list is empty.
pub(crate) fn know(
    index: &mut Index,
    radio: &Radio,
    leader: &dyn Leader,
    params: &Params,
    members: &[usize],
) {
    index.known.clear();
    index.all_fresh = radio.all_fresh(members);
    let by = carried_by(leader, params);
    if let Some(last) = radio.perfect() {
        match listed(radio) {
            true => index.known.extend(last.map(|m| carried(m, by))),
            false => radio.carry(by, &mut index.carry),
        }
    }
}

/// Builds every member's view of the step into `heard`, `pushed` and the chunks' lists.
pub(crate) fn build(heard: &mut [u64], pushed: &mut [bool], chunks: &mut Chunks, seen: &Seen) {
    let flows = seen.formed.regime.flows();
    let resilient = seen.params.resilient;
    chunks.run2(heard, pushed, |chunk, members, heard, pushed| {
        chunk.sensed_start.clear();
        chunk.sensed.clear();
        chunk.trusted_start.clear();
        chunk.trusted.clear();
        chunk.sensed_start.push(0);
        chunk.trusted_start.push(0);
        for (k, i) in members.enumerate() {
            let member =
                seen.swarm.status[i] == Status::Active && seen.formed.formation.contains(i);
            heard[k] = if member { seen.heard(i) } else { 0 };
            pushed[k] = flows && seen.formed.formation.contains(i) && seen.walled(i);
            if seen.senses(i) && seen.keeps(i) {
                seen.sense(i, &mut chunk.sensed);
            }
            chunk.sensed_start.push(chunk.sensed.len() as u32);
            if resilient && member {
                trust(seen, i, heard[k], chunk);
            }
            chunk.trusted_start.push(chunk.trusted.len() as u32);
        }
    });
}

/// Member i's local view, drawn from the step's views into the chunk's buffers, with the
/// leader's step of this iteration; without `sensing` its sensed bodies are left out (what the
/// formation error alone needs). `None` if it cannot place itself (see [`Seen::anchor_of`]).
// Always inlined: out of line, its view was copied out to the caller (a `memcpy` a member).
#[inline(always)]
pub(crate) fn view<'c>(
    seen: &Seen<'c>,
    heard: u64,
    i: usize,
    leader_step: DVec3,
    chunk: &'c mut Chunk,
    sensing: bool,
) -> Option<LocalView<'c>> {
    let (anchor, anchor_step, origin) = seen.anchor_of(i, leader_step)?;
    let offset = seen.formed.formation.offset(i)? - origin;
    let Chunk {
        neighbours,
        bodies,
        obstacles,
        sensed,
        sensed_start,
        trusted,
        trusted_start,
        first,
        ..
    } = chunk;
    let k = i - *first;
    if seen.params.resilient {
        neighbours.clear();
        neighbours
            .extend_from_slice(&trusted[trusted_start[k] as usize..trusted_start[k + 1] as usize]);
    } else {
        seen.pull_neighbours(i, heard, origin, neighbours);
    }
    bodies.clear();
    let mut margin = 0.0;
    if sensing {
        let ids = &sensed[sensed_start[k] as usize..sensed_start[k + 1] as usize];
        seen.bodies_of(i, heard, ids, bodies);
        margin = seen.margin(i, ids);
    }
    let x = seen.swarm.position[i];
    Some(LocalView {
        position: x,
        offset,
        anchor,
        anchor_step,
        neighbours,
        sensed: bodies,
        obstacles: seen.obstacles_near(x, obstacles),
        fences: seen.fences,
        round_to_slot: seen.swarm.len() > EXACT_MAX,
        clear_by: seen.clear_by,
        margin,
        slide: seen.slide(i),
    })
}

mod lists;
#[cfg(test)]
mod tests;
