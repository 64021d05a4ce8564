//! The exchange of one process of a networked swarm: its replica of the mission is the
//! simulator's own, but what the other members did comes from the network (see
//! [`crate::Mission::replica`]).

use glam::DVec3;

use super::Mission;
use super::consensus::{Consensus, Saying};
use super::exchange::Exchange;
use super::leader::Leader;
use super::state::SwarmState;
use crate::faults::FaultKind;
use crate::radio::Radio;
use crate::scenario::{Scenario, ScenarioError};
use crate::topology::agreeing_mean;
use crate::world::Status;

/// Whose replica of the mission a process runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// The process of one member: it flies that member. Everyone else's state comes from the
    /// network; it knows nothing of the fault schedule (its faults happen to it for real).
    Member(usize),
    /// The observer, which flies no one: every member's state comes from the network, and the
    /// fault schedule gives the true statuses for the record.
    Observer,
}

/// A state received from the network: a member's position after `iteration`, and its estimate
/// of the virtual leader then (VLT).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Heard {
    /// The iteration the state is of.
    pub iteration: u64,
    /// The member's position then.
    pub position: DVec3,
    /// Its estimate of the virtual leader then; `None` for LT.
    pub leader: Option<DVec3>,
}

/// A replica's exchange.
#[derive(Clone, Debug)]
pub(crate) struct Replica {
    pub role: Role,
    /// A member unheard for more steps than this is silent (not talking, not sensed, out of
    /// E) until heard again: 0 in lock-step, where every live member is heard every step.
    grace: u64,
    /// The newest state heard from each member since the last step.
    pending: Vec<Option<Heard>>,
    /// Observer: whose broadcasts count as received in the coming step (the members' processes
    /// heard exactly these: see [`crate::Mission::talked`]).
    talking: Vec<bool>,
    /// Distributed coordination: every member's estimates are the consensus stage's, from the
    /// states heard, and the replica's own virtual leader is their mean, as in the simulator.
    distributed: bool,
    /// What each member said with its newest state since the last step (distributed
    /// coordination, a member flying only itself and the observer: see
    /// [`Mission::hear_saying`]).
    sayings: Vec<Option<Saying>>,
    /// Sayings that did not fit the swarm (dropped), so far.
    unfit: u64,
    /// Whether this step's states carried its own member's: then every member that heard the
    /// step heard it too (the tick is one for all).
    own_carried: bool,
}

impl Replica {
    /// A replica in `role` for a swarm of `n`.
    pub fn new(role: Role, grace: u64, n: usize, distributed: bool) -> Replica {
        Replica {
            role,
            grace,
            pending: vec![None; n],
            talking: vec![true; n],
            distributed,
            sayings: vec![None; n],
            unfit: 0,
            own_carried: false,
        }
    }

    /// Whether this step's states carried its own member's (see [`Replica::receive`]).
    pub fn own_carried(&self) -> bool {
        self.own_carried
    }

    /// What the members said since the last step becomes what the consensus reads of them
    /// this step (one that does not fit the swarm is dropped, and counted).
    pub fn said(&mut self, consensus: &mut Consensus) {
        for (j, s) in self.sayings.iter_mut().enumerate() {
            if let Some(s) = s.take() {
                self.unfit += u64::from(!consensus.hear(j, &s));
            }
        }
    }

    /// A state for the coming step; the newest per member counts.
    pub fn hear(&mut self, uav: usize, heard: Heard) {
        if let Some(slot) = self.pending.get_mut(uav)
            && slot.is_none_or(|h| h.iteration <= heard.iteration)
        {
            *slot = Some(heard);
        }
    }

    /// Whose broadcasts the members' processes received in the coming step.
    pub fn talked(&mut self, members: &[usize]) {
        self.talking.fill(false);
        for &m in members {
            if let Some(t) = self.talking.get_mut(m) {
                *t = true;
            }
        }
    }

    /// What the network brought is what was received.
    ///
    /// A member's process takes in the states heard since the last step, its own member's
    /// among them (a tick carries every state that met its deadline): each sets that
    /// member's position and arrives now; a member unheard for more than the grace is silent
    /// (like a crashed one to the simulator: not talking, not sensed, out of E). Centralised,
    /// its own estimate of the virtual leader moves to the mean of its own and those heard, the
    /// consensus of Eqs. 2–3 with the members it heard as neighbours (then the step moves it);
    /// distributed, the consensus stage keeps every member's estimate instead.
    ///
    /// The observer's members broadcast the states the last step ended in, those of them the
    /// members' processes heard (their true statuses come from the fault schedule).
    pub fn receive(
        &mut self,
        t: u64,
        radio: &mut Radio,
        swarm: &mut SwarmState,
        leader: &mut dyn Leader,
    ) {
        swarm.touched = true;
        let own = match self.role {
            Role::Member(own) => own,
            Role::Observer => {
                let anchor = leader.virtual_leader().unwrap_or_default();
                for j in 0..swarm.len() {
                    if self.talking[j] && swarm.status[j] == Status::Active {
                        radio.deliver(j, t, t, swarm.position[j], anchor);
                    }
                }
                return;
            }
        };
        // Distributed, the consensus stage keeps every member's estimate, and the replica's
        // virtual leader is their mean: nothing heard moves it here.
        if !self.distributed
            && let Some(vl) = leader.virtual_leader()
        {
            // The others' estimates: its own is `vl`, which its own state carried.
            let others = self.pending.iter().enumerate().filter(|(j, _)| *j != own);
            let estimates = others.filter_map(|(_, h)| h.and_then(|h| h.leader));
            if let Some(mean) = agreeing_mean(std::iter::once(vl).chain(estimates)) {
                leader.agree(mean);
            }
        }
        let anchor = leader.virtual_leader().unwrap_or_default();
        self.own_carried = self.pending[own].is_some();
        for (j, slot) in self.pending.iter_mut().enumerate() {
            match slot.take() {
                Some(h) => {
                    // Its own member is where its own state says already (the same bits).
                    if j != own {
                        swarm.position[j] = h.position;
                        swarm.status[j] = Status::Active;
                    }
                    // Its state after iteration k was broadcast at k + 1, when the virtual
                    // leader was where it said (this process's own estimate, for the state of
                    // the last iteration: the one it agreed on just now).
                    let then = if h.iteration + 1 >= t {
                        anchor
                    } else {
                        h.leader.unwrap_or(anchor)
                    };
                    radio.deliver(j, h.iteration + 1, t, h.position, then);
                }
                // Its own state missed the tick: no one received it, and the views of its own
                // replica do not either (they are everyone's). It knows it is alive, though:
                // it does not take its own silence for a loss.
                None if j == own => {
                    // Distributed, the consensus would take a message arriving now as heard by
                    // everyone now (other replicas heard nothing); its own heartbeat keeps it
                    // alive there.
                    if let Some(m) = radio.heard(own, own).filter(|_| !self.distributed) {
                        radio.deliver(own, m.sent, t, m.position, m.anchor);
                    }
                }
                None if radio.last_arrival(j).is_none_or(|at| t - at > self.grace) => {
                    swarm.status[j] = Status::Crashed;
                }
                None => {}
            }
        }
    }

    /// The observer's step ends where the members reported they are; a member that reported
    /// nothing stays where it was. Its virtual leader is the members' mean estimate.
    pub fn settle(&mut self, next: &mut [DVec3], swarm: &SwarmState, leader: &mut dyn Leader) {
        if self.role != Role::Observer {
            return;
        }
        for (j, heard) in self.pending.iter().enumerate() {
            next[j] = heard.map_or(swarm.position[j], |h| h.position);
        }
        let estimates = self.pending.iter().flatten().filter_map(|h| h.leader);
        if !self.distributed
            && leader.virtual_leader().is_some()
            && let Some(mean) = agreeing_mean(estimates)
        {
            leader.agree(mean);
        }
        self.pending.fill(None);
    }
}

impl Mission {
    /// One process's replica of the mission in a networked swarm: the same mission and the
    /// same [`Mission::step`], but what the others did comes from the network (see
    /// [`Mission::hear`]) instead of being computed. Every replica fed the same states takes the
    /// same decisions (phases, detection, re-formation, slots) as the simulator would.
    ///
    /// The network is the radio, so the scenario's links must be perfect; and only faults a
    /// process can suffer for real (crash, comm loss) can be in its schedule. In distributed
    /// coordination every replica keeps every member's estimates from the states it hears, as
    /// the simulator does from its radio.
    pub fn replica(scenario: Scenario, role: Role, grace: u64) -> Result<Mission, ScenarioError> {
        let origin = scenario.origin.clone();
        let refuse = |key: &str, reason: String| {
            Err(ScenarioError {
                file: origin.clone(),
                key: key.into(),
                reason,
            })
        };
        if !scenario.comm.is_perfect() {
            return refuse(
                "comm",
                "a networked swarm's radio is the real network: the [comm] model must be perfect"
                    .into(),
            );
        }
        if scenario.vehicle.physical() || scenario.environment.noisy() {
            return refuse(
                "vehicle.model",
                "a networked swarm's processes fly the point model with perfect navigation: \
                 vehicle models and navigation noise run in the simulator only"
                    .into(),
            );
        }
        if let Role::Member(own) = role
            && own >= scenario.count
        {
            return refuse(
                "count",
                format!("member {own} is not in a swarm of {}", scenario.count),
            );
        }
        let n = scenario.count;
        let distributed = scenario.params.coordination == crate::params::Coordination::Distributed;
        let mut mission = Mission::new(scenario)?;
        if let Some(f) = mission
            .schedule
            .faults
            .iter()
            .find(|f| !matches!(f.kind, FaultKind::Crash | FaultKind::CommLoss))
        {
            return refuse(
                "faults",
                format!(
                    "a {} fault cannot be made real over the network (only crash and comm_loss)",
                    f.kind.as_str()
                ),
            );
        }
        if let Role::Member(_) = role {
            // A member's process records nothing (the observer does).
            mission.schedule.faults.clear();
            mission = mission.without_frames();
        }
        mission.exchange = Exchange::Replica(Replica::new(role, grace, n, distributed));
        if let (Role::Member(own), Some(c)) = (role, mission.consensus.as_mut()) {
            let leader = mission.leader.uav();
            c.only = Some(super::consensus::Solo { own, leader });
        }
        Ok(mission)
    }

    /// A state received for the coming step (a replica's input; the newest per member counts).
    /// A member's process hears the states of the last iteration the tick carries, its own
    /// member's among them (unheard, its own broadcast reached no one: see
    /// [`Replica::receive`]); the observer hears the states the coming step ends in.
    pub fn hear(&mut self, uav: usize, heard: Heard) {
        if let Exchange::Replica(r) = &mut self.exchange {
            r.hear(uav, heard);
        }
    }

    /// What member `uav` said with its state of the last iteration (distributed coordination),
    /// read at the start of the coming step (see [`Mission::saying`]). A member's process that
    /// flies only itself reads the others' estimates from it. The observer, told it after the
    /// step that ended in that state, keeps what the member holds instead of its own replica of
    /// it: in real time a member's process can step otherwise than the tick's list says (a
    /// tick it missed, so it heard no one), and a replica it no longer matches stays apart from it
    /// (and draws the other replicas apart) until what differed ages out. Ignored by any other
    /// mission.
    pub fn hear_saying(&mut self, uav: usize, saying: Saying) {
        // Under distributed coordination every replica is one of the two: a member's process
        // flies only itself (see `Mission::replica`), or it is the observer.
        if let Exchange::Replica(r) = &mut self.exchange
            && self.consensus.is_some()
            && let Some(slot) = r.sayings.get_mut(uav)
        {
            *slot = Some(saying);
        }
    }

    /// What member i says after the last step, beside its position (distributed coordination;
    /// `None` otherwise): its estimates and its heartbeat rows.
    pub fn saying(&self, i: usize) -> Option<Saying> {
        let c = self.consensus.as_ref()?;
        (i < self.swarm.len()).then(|| c.saying(i))
    }

    /// Member i's own estimate of the virtual leader (distributed coordination under VLT;
    /// `None` otherwise). In a member's process that flies only itself, the others' are what
    /// they last said.
    pub fn estimate(&self, i: usize) -> Option<DVec3> {
        let c = self.consensus.as_ref().filter(|c| c.vlt)?;
        c.estimate.get(i).copied()
    }

    /// How many sayings did not fit this swarm (a wrong length, a non-finite value): dropped.
    pub fn unfit_sayings(&self) -> u64 {
        match &self.exchange {
            Exchange::Replica(r) => r.unfit,
            Exchange::Broadcast(_) => 0,
        }
    }

    /// The member this process flies alone, if it flies only itself: a member's process in
    /// distributed coordination keeps only its own estimates (and, under LT, the leader UAV's
    /// E, which paces the step every follower feeds forward), decides by them, and computes
    /// only its own step.
    pub fn solo(&self) -> Option<usize> {
        Some(self.consensus.as_ref()?.only?.own)
    }

    /// The observer's coming step: whose broadcasts the members' processes received (the
    /// swarm's clock lists them with each tick; by default everyone's).
    pub fn talked(&mut self, members: &[usize]) {
        if let Exchange::Replica(r) = &mut self.exchange {
            r.talked(members);
        }
    }
}
