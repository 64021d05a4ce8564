//! A mission: the phases (SPEC 4) and the one [`Mission::step`].
//!
//! The step reads as the paper's flowchart (its Fig. 3): apply the faults due now, broadcast,
//! detect lost neighbours and re-form, measure the formation error from the members' local views,
//! move the leader (or hold, by the 2 % rule), compute and apply each member's control from its
//! local view, check finiteness, record.

use std::time::Instant;

use glam::{DVec2, DVec3};

use crate::control::{
    LocalView, Neighbour, Sensed, adaptive_step, formation_error, member_control,
};
use crate::dynamics::{Dynamics, SingleIntegrator};
use crate::faults::{Fault, FaultKind, FaultReport, Lie, failsafe_step, schedule};
use crate::formation::{EXACT_MAX, Formation, ShapeKind};
use crate::gathering::{ALTITUDE_TOLERANCE, leader_altitude_step};
use crate::metrics::{
    Frame, Metrics, MetricsAccumulator, isolated_phi, phi, swarm_formation_error,
};
use crate::params::{Params, PotentialKind};
use crate::planner::{Path, PlanError, path_length, plan};
use crate::potential::{NewtonPotential, PaperPotential, Potential};
use crate::radio::Radio;
use crate::scenario::{Algorithm, Scenario, ScenarioError};
use crate::spatial::{CellGrid, ObstacleIndex};
use crate::topology::{agreeing_mean, linked};
use crate::tracking::{Leader, Steering, clearance, place_clear};
use crate::world::{Obstacle, Status};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

/// The phase a step runs in (SPEC 4). Arrival ends the mission; it has no steps of its own.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    Gathering,
    Flight,
}

impl Phase {
    pub fn as_str(self) -> &'static str {
        match self {
            Phase::Gathering => "gathering",
            Phase::Flight => "flight",
        }
    }
}

/// A line of `events.csv`.
#[derive(Clone, Debug, PartialEq)]
pub struct Event {
    pub iteration: u64,
    /// phase, fault, detected, reformation, recovered, arrived, stall, mission_failed,
    /// quarantine, singularity.
    pub kind: &'static str,
    pub uav: Option<usize>,
    pub detail: String,
}

/// How a mission ended.
#[derive(Clone, Debug, PartialEq)]
pub struct Outcome {
    pub success: bool,
    /// "arrived", or why it failed.
    pub reason: String,
    /// The last recorded iteration.
    pub iteration: u64,
}

/// Everything a finished mission produced.
#[derive(Clone, Debug)]
pub struct Run {
    pub scenario: Scenario,
    pub metrics: Metrics,
    /// Row 0 is the start; row t the state after t steps.
    pub frames: Vec<Frame>,
    pub events: Vec<Event>,
    pub outcome: Outcome,
    /// Pull/push terms that hit the paper potential's singularity.
    pub singular: u64,
    /// LT: the leader UAV.
    pub lt_leader: Option<usize>,
    /// See [`Run::leader_flight_path`].
    leader_flight: f64,
}

impl Run {
    /// Distance the leader (virtual or LT) travelled in flight: flight iterations can be no
    /// fewer than this over λ (SPEC 7). Summed online, row by row, so it needs no frames.
    pub fn leader_flight_path(&self) -> f64 {
        self.leader_flight
    }

    /// Flight iterations over the lower bound (leader flight path / λ); NaN without flight.
    pub fn flight_ratio(&self) -> f64 {
        let bound = self.leader_flight_path() / self.scenario.params.lambda;
        if bound > 0.0 {
            self.metrics.phases.flight.iterations as f64 / bound
        } else {
            f64::NAN
        }
    }
}

/// A mission in progress. Owns the state a step works on.
pub struct Mission {
    scenario: Scenario,
    potential: Box<dyn Potential>,
    dynamics: Box<dyn Dynamics>,
    iteration: u64,
    phase: Phase,
    position: Vec<DVec3>,
    status: Vec<Status>,
    /// Iteration a member's link was lost (failsafe clock).
    lost_since: Vec<u64>,
    /// φ_i of the previous iteration, for the adaptive step (Eq. 23).
    phi_previous: Vec<f64>,
    /// The last broadcast of each member: (iteration, position). What everyone received.
    radio: Radio,
    /// Declared lost by silence: may be heard again and rejoin (a fault's UAV never is).
    dropped: Vec<bool>,
    /// Byzantine members and how they lie.
    lies: Vec<Option<Lie>>,
    /// The virtual leader's position after each iteration (VLT): shared state, with which a
    /// member carries a delayed neighbour state forward to now (both fly the leader's steps).
    leader_trail: Vec<DVec3>,
    formation: Formation,
    /// Large swarms in subswarms (issue 6): each subswarm's virtual leader, its step this
    /// iteration (zero outside [`Mission::lead_subswarms`]..[`Mission::move_members`]) and its
    /// φ of the previous iteration (for its adaptive step, Eq. 24). Empty for a flat formation.
    sub_leaders: Vec<DVec3>,
    sub_steps: Vec<DVec3>,
    sub_phi_previous: Vec<f64>,
    /// Every physical body by x–y cell (side ε_r), for sensing: rebuilt each step once the
    /// faults are applied, before any view is built (positions change only at the step's end).
    bodies: CellGrid,
    /// The obstacles by cell, out to ε_r: what a member's push can feel.
    obstacle_index: ObstacleIndex,
    leader: Leader,
    steering: Steering,
    /// The shape and spacing in force: the scenario's, or a squeezed one (a column, or closer
    /// spacing) while the path needs it.
    shape: ShapeKind,
    spacing: f64,
    /// The leader's remaining waypoints (the target last); empty before flight.
    path: Vec<DVec3>,
    plans: PlanLog,
    /// A squeeze or restore re-shaped the formation at this iteration and E has not yet come
    /// back under the threshold: like a fault's recovery window, left out of the flight maximum.
    reshaping: Option<u64>,
    faults: Vec<Fault>,
    next_fault: usize,
    reports: Vec<FaultReport>,
    events: Vec<Event>,
    frames: Vec<Frame>,
    metrics: MetricsAccumulator,
    /// Best progress measure of the phase: distance to the target in flight, remaining error
    /// in gathering; with `last_progress`, the stall clock (SPEC 4.4).
    best_distance: f64,
    last_progress: u64,
    hold_iterations: u64,
    singular: u64,
    outcome: Option<Outcome>,
    started: Instant,
    /// Keep every frame for the output files (off in sweeps and streamed runs: the metrics
    /// are online anyway).
    keep_frames: bool,
    /// The last row recorded when frames are not kept (see [`Mission::latest`]).
    latest: Option<Frame>,
    /// The anchor's flight path so far.
    leader_flight: f64,
    /// Set when this mission is one process's replica in a networked swarm (issue 7).
    replica: Option<Replica>,
}

/// Whose replica of the mission a process runs (issue 7).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// The process of one member: it flies that member. Everyone else's state comes from the
    /// network; it knows nothing of the fault schedule (its faults happen to it for real).
    Member(usize),
    /// The observer, which flies no one: every member's state comes from the network, and the
    /// fault schedule gives the true statuses for the record.
    Observer,
}

/// A state received from the network (issue 7): a member's position after `iteration`, and
/// its estimate of the virtual leader then (VLT).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Heard {
    pub iteration: u64,
    pub position: DVec3,
    pub leader: Option<DVec3>,
}

/// A mission run as a replica (see [`Mission::replica`]).
#[derive(Clone, Debug)]
struct Replica {
    role: Role,
    /// A member unheard for more steps than this is silent (not talking, not sensed, out of
    /// E) until heard again: 0 in lock-step, where every live member is heard every step.
    grace: u64,
    /// The newest state heard from each member since the last step.
    pending: Vec<Option<Heard>>,
    /// Observer: whose broadcasts count as received in the coming step (the members' processes
    /// heard exactly these: see [`Mission::talked`]).
    talking: Vec<bool>,
}

impl Mission {
    /// Sets up a mission: spawn, leader, first formation and slot assignment, fault schedule.
    pub fn new(scenario: Scenario) -> Result<Mission, ScenarioError> {
        let position = scenario.spawn_positions()?;
        let params = scenario.params.clone();
        let n = scenario.count;
        let potential: Box<dyn Potential> = match params.potential {
            PotentialKind::Newton => Box::new(NewtonPotential),
            PotentialKind::Paper => Box::new(PaperPotential),
        };
        let centroid = position.iter().sum::<DVec3>() / n as f64;
        let all: Vec<usize> = (0..n).collect();
        let (leader, formation) = match scenario.algorithm {
            Algorithm::Vlt => {
                let start = centroid.truncate().extend(params.altitude);
                let provisional = assign_for(
                    &scenario,
                    &scenario.shape,
                    scenario.spacing,
                    &all,
                    &position,
                    start,
                    None,
                );
                let vl = place_clear(
                    start,
                    &scenario.obstacles,
                    provisional.clearance_radius(),
                    &params,
                    100_000,
                );
                let formation = assign_for(
                    &scenario,
                    &scenario.shape,
                    scenario.spacing,
                    &all,
                    &position,
                    vl,
                    None,
                );
                (Leader::Virtual(vl), formation)
            }
            Algorithm::Lt => {
                let l = scenario.leader.unwrap_or_else(|| {
                    (0..n)
                        .min_by(|&a, &b| {
                            (position[a] - centroid)
                                .length()
                                .total_cmp(&(position[b] - centroid).length())
                        })
                        .expect("count ≥ 1")
                });
                let formation = assign_for(
                    &scenario,
                    &scenario.shape,
                    scenario.spacing,
                    &all,
                    &position,
                    position[l],
                    Some(l),
                );
                (Leader::Member(l), formation)
            }
        };
        let faults = schedule(&scenario.faults, n, scenario.seed);
        let metrics = MetricsAccumulator::new(n, params.uav_radius);
        let mut mission = Mission {
            potential,
            dynamics: Box::new(SingleIntegrator),
            iteration: 0,
            phase: Phase::Gathering,
            status: vec![Status::Active; n],
            lost_since: vec![0; n],
            phi_previous: vec![0.0; n],
            radio: Radio::new(scenario.comm.clone(), scenario.seed, &position),
            dropped: vec![false; n],
            lies: vec![None; n],
            leader_trail: Vec::new(),
            bodies: CellGrid::build([], 1.0),
            obstacle_index: ObstacleIndex::build(&scenario.obstacles, params.epsilon_r),
            position,
            formation,
            sub_leaders: Vec::new(),
            sub_steps: Vec::new(),
            sub_phi_previous: Vec::new(),
            leader,
            steering: Steering::default(),
            shape: scenario.shape.clone(),
            spacing: scenario.spacing,
            path: Vec::new(),
            reshaping: None,
            plans: PlanLog {
                planner: "straight",
                ..PlanLog::default()
            },
            faults,
            next_fault: 0,
            reports: Vec::new(),
            events: Vec::new(),
            frames: Vec::new(),
            metrics,
            best_distance: f64::INFINITY,
            last_progress: 0,
            hold_iterations: 0,
            singular: 0,
            outcome: None,
            started: Instant::now(),
            keep_frames: true,
            latest: None,
            leader_flight: 0.0,
            replica: None,
            scenario,
        };
        mission.place_subswarm_leaders();
        mission.event(0, "phase", None, "gathering".into());
        mission.event_reformation(0);
        mission.index_bodies();
        mission.phi_previous = mission.local_errors().0;
        mission.record(0);
        Ok(mission)
    }

    /// One process's replica of the mission in a networked swarm (issue 7): the same mission
    /// and the same [`Mission::step`], but what the others did comes from the network (see
    /// [`Mission::hear`]) instead of being computed. Every replica fed the same states takes the
    /// same decisions (phases, detection, re-formation, slots) as the simulator would.
    ///
    /// The network is the radio, so the scenario's links must be perfect; and only faults a
    /// process can suffer for real (crash, comm loss) can be in its schedule.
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
        if let Role::Member(own) = role
            && own >= scenario.count
        {
            return refuse(
                "count",
                format!("member {own} is not in a swarm of {}", scenario.count),
            );
        }
        let n = scenario.count;
        let mut mission = Mission::new(scenario)?;
        if let Some(f) = mission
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
            mission.faults.clear();
            mission = mission.without_frames();
        }
        mission.replica = Some(Replica {
            role,
            grace,
            pending: vec![None; n],
            talking: vec![true; n],
        });
        Ok(mission)
    }

    /// A state received for the coming step (a replica's input; the newest per member counts).
    /// A member's process hears the others' states of the last iteration; the observer hears
    /// the states the coming step ends in.
    pub fn hear(&mut self, uav: usize, heard: Heard) {
        if let Some(r) = &mut self.replica
            && let Some(slot) = r.pending.get_mut(uav)
            && slot.is_none_or(|h| h.iteration <= heard.iteration)
        {
            *slot = Some(heard);
        }
    }

    /// The observer's coming step: whose broadcasts the members' processes received (the
    /// swarm's clock lists them with each tick; by default everyone's).
    pub fn talked(&mut self, members: &[usize]) {
        if let Some(r) = &mut self.replica {
            r.talking.fill(false);
            for &m in members {
                if let Some(t) = r.talking.get_mut(m) {
                    *t = true;
                }
            }
        }
    }

    /// Where member i is (in a member's replica: where it last heard it was).
    pub fn position(&self, i: usize) -> DVec3 {
        self.position[i]
    }

    pub fn status(&self, i: usize) -> Status {
        self.status[i]
    }

    /// The virtual leader (in a replica: this process's estimate); `None` for LT.
    pub fn virtual_leader(&self) -> Option<DVec3> {
        match self.leader {
            Leader::Virtual(p) => Some(p),
            Leader::Member(_) => None,
        }
    }

    /// φ_i (Eq. 22) member i measured in the last step.
    pub fn local_phi(&self, i: usize) -> f64 {
        self.phi_previous[i]
    }

    /// Flies the members with another motion model (the default is Eq. 1's single integrator).
    pub fn with_dynamics(mut self, dynamics: Box<dyn Dynamics>) -> Mission {
        self.dynamics = dynamics;
        self
    }

    /// Keeps only the first frame from now on: for sweeps, where only the metrics are needed
    /// (`Run::frames` then holds row 0 alone; the metrics are unaffected).
    pub fn without_frames(mut self) -> Mission {
        self.keep_frames = false;
        self
    }

    /// The last row recorded (row 0 before the first step): what a streaming writer takes
    /// after each step, whether or not frames are kept.
    pub fn latest(&self) -> &Frame {
        self.latest
            .as_ref()
            .or(self.frames.last())
            .expect("row 0 is recorded at construction")
    }

    fn lt_leader(&self) -> Option<usize> {
        match self.leader {
            Leader::Member(l) => Some(l),
            Leader::Virtual(_) => None,
        }
    }

    /// The formation in force: slots, neighbours and, in a large swarm, its subswarms.
    pub fn formation(&self) -> &Formation {
        &self.formation
    }

    pub fn params(&self) -> &Params {
        &self.scenario.params
    }

    pub fn iteration(&self) -> u64 {
        self.iteration
    }

    pub fn phase(&self) -> Phase {
        self.phase
    }

    pub fn outcome(&self) -> Option<&Outcome> {
        self.outcome.as_ref()
    }

    /// One iteration. Returns false once the mission has ended (and does nothing then).
    pub fn step(&mut self) -> bool {
        if self.outcome.is_some() {
            return false;
        }
        let t = self.iteration + 1;
        self.apply_faults(t);
        self.broadcast(t);
        self.detect_lost(t);
        self.index_bodies();
        if self.outcome.is_some() {
            // Lost the LT leader, or everyone: this step's row shows the swarm holding (comm-lost
            // members still fly their failsafe), so that the detection is inside the record.
            self.move_members(t, DVec3::ZERO, &vec![0.0; self.position.len()], false);
            self.iteration = t;
            self.record(t);
            return false;
        }
        let (phis, pushed) = self.local_errors();
        let leader_phis = self.subswarm_leader_errors();
        let (members, leaders) = self.hold_error(&phis, &leader_phis);
        let settled = self.subswarms_in_place(&leader_phis);
        if !self.advance_phase(t, members.max(leaders), settled) {
            return false;
        }
        // In subswarms the swarm's leader paces itself by its own formation, the subswarms'
        // leaders; each of those paces itself by its members (see `lead_subswarms`).
        let pace = if self.formation.subswarms().is_some() {
            leaders
        } else {
            members
        };
        let Some(leader_step) = self.leader_step(t, pace) else {
            return false;
        };
        self.lead_subswarms(leader_step, &phis, &pushed, leader_phis);
        self.move_members(t, leader_step, &phis, true);
        self.phi_previous = phis;
        self.iteration = t;
        self.record(t);
        if self.outcome.is_none() && t >= self.params().max_iterations {
            self.fail(t, format!("max_iterations ({t}) reached before arrival"));
        }
        self.outcome.is_none()
    }

    /// Runs to the end and returns what the mission produced.
    pub fn run(mut self) -> Run {
        while self.step() {}
        self.finish()
    }

    /// What the mission produced (call once it has ended; a mission still running reports
    /// "not finished").
    pub fn finish(self) -> Run {
        let lt_leader = self.lt_leader();
        let outcome = self.outcome.clone().unwrap_or(Outcome {
            success: false,
            reason: "not finished".into(),
            iteration: self.iteration,
        });
        let p = &self.scenario.params;
        let metrics = Metrics {
            scenario: self.scenario.name.clone(),
            algorithm: self.scenario.algorithm.as_str().into(),
            seed: self.scenario.seed,
            success: outcome.success,
            phases: self.metrics.phases(p.dt, self.hold_iterations),
            formation_error: self.metrics.formation_error(),
            min_separation: self.metrics.min_separation(),
            min_obstacle_clearance: self.metrics.min_obstacle_clearance(),
            collisions: self.metrics.collisions(),
            faults: self.reports.clone(),
            planner: self.plans.planner.into(),
            planned_path_length: self.plans.first_length,
            planning_time_s: self.plans.time_s,
            replans: self.plans.count.saturating_sub(1),
            wall_time_s: self.started.elapsed().as_secs_f64(),
        };
        Run {
            scenario: self.scenario,
            metrics,
            frames: self.frames,
            events: self.events,
            outcome,
            singular: self.singular,
            leader_flight: self.leader_flight,
            lt_leader,
        }
    }

    // ---- the stages of a step ------------------------------------------------------------

    /// Faults due at step t (SPEC 4.6): the UAV is down from this step on.
    fn apply_faults(&mut self, t: u64) {
        while let Some(f) = self
            .faults
            .get(self.next_fault)
            .copied()
            .filter(|f| f.at <= t)
        {
            self.next_fault += 1;
            if self.status[f.uav] != Status::Active {
                continue;
            }
            self.status[f.uav] = match f.kind {
                FaultKind::Crash | FaultKind::Quarantine => Status::Crashed,
                FaultKind::CommLoss => Status::CommLost,
                FaultKind::Byzantine(lie) => {
                    self.lies[f.uav] = Some(lie);
                    Status::Active
                }
            };
            self.lost_since[f.uav] = t;
            self.event(t, "fault", Some(f.uav), f.kind.as_str().into());
            self.reports.push(FaultReport {
                iteration: t,
                uav: f.uav,
                kind: f.kind,
                detected: None,
                reformed: None,
                recovered: None,
            });
        }
    }

    /// Every communicating member broadcasts its state; what reaches whom is the radio's.
    fn broadcast(&mut self, t: u64) {
        if self.replica.is_some() {
            self.receive(t);
            return;
        }
        let status = &self.status;
        let talking = |i: usize| status[i] == Status::Active;
        if self.lies.iter().all(Option::is_none) {
            self.radio.transmit(t, &self.position, talking, talking);
            return;
        }
        // Byzantine members say something else (issue 5); they fly honestly.
        let eps = self.scenario.params.epsilon_r;
        let mut rng =
            ChaCha8Rng::seed_from_u64(self.scenario.seed ^ t.wrapping_mul(0x2545_F491_4F6C_DD1D));
        let said: Vec<DVec3> = self
            .position
            .iter()
            .zip(&self.lies)
            .map(|(p, lie)| {
                let noise = DVec3::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                );
                match lie {
                    None => *p,
                    Some(Lie::Offset) => *p + DVec3::new(eps, 0.0, -2.0),
                    Some(Lie::Random) => *p + noise * eps,
                    Some(Lie::Pull) => DVec3::new(p.x, p.y, 0.0),
                }
            })
            .collect();
        self.radio.transmit(t, &said, talking, talking);
    }

    /// A replica's broadcast (issue 7): what the network brought is what was received.
    ///
    /// A member's process takes in the states heard since the last step: each sets that
    /// member's position and arrives now; a member unheard for more than the grace is silent
    /// (like a crashed one to the simulator: not talking, not sensed, out of E). Its own
    /// estimate of the virtual leader moves to the mean of its own and those heard, the
    /// consensus of Eqs. 2–3 with the members it heard as neighbours (then the step moves it).
    ///
    /// The observer's members broadcast the states the last step ended in, those of them the
    /// members' processes heard (see [`Mission::talked`]; their true statuses come from the
    /// fault schedule).
    fn receive(&mut self, t: u64) {
        let Some(r) = &mut self.replica else {
            return;
        };
        let own = match r.role {
            Role::Member(own) => own,
            Role::Observer => {
                for j in 0..self.position.len() {
                    if r.talking[j] && self.status[j] == Status::Active {
                        self.radio.deliver(j, t, t, self.position[j]);
                    }
                }
                return;
            }
        };
        let pending = std::mem::replace(&mut r.pending, vec![None; self.position.len()]);
        let grace = r.grace;
        if let Leader::Virtual(vl) = &mut self.leader {
            let estimates = pending.iter().flatten().filter_map(|h| h.leader);
            if let Some(mean) = agreeing_mean(std::iter::once(*vl).chain(estimates)) {
                *vl = mean;
                if let Some(last) = self.leader_trail.last_mut() {
                    *last = mean;
                }
            }
        }
        for (j, heard) in pending.into_iter().enumerate() {
            if j == own {
                if self.status[own] == Status::Active {
                    self.radio.deliver(own, t, t, self.position[own]);
                }
                continue;
            }
            match heard {
                Some(h) => {
                    self.position[j] = h.position;
                    self.status[j] = Status::Active;
                    // Its state after iteration k was broadcast at k + 1.
                    self.radio.deliver(j, h.iteration + 1, t, h.position);
                }
                None if self.radio.last_arrival(j).is_none_or(|at| t - at > grace) => {
                    self.status[j] = Status::Crashed;
                }
                None => {}
            }
        }
    }

    /// The observer's step ends where the members reported they are (issue 7); a member that
    /// reported nothing stays where it was. Its virtual leader is the members' mean estimate.
    fn observed(&mut self, next: &mut [DVec3]) {
        let Some(r) = &mut self.replica else {
            return;
        };
        if r.role != Role::Observer {
            return;
        }
        let pending = std::mem::replace(&mut r.pending, vec![None; next.len()]);
        for (j, heard) in pending.iter().enumerate() {
            next[j] = heard.map_or(self.position[j], |h| h.position);
        }
        let estimates = pending.iter().flatten().filter_map(|h| h.leader);
        if let (Leader::Virtual(vl), Some(mean)) = (&mut self.leader, agreeing_mean(estimates)) {
            *vl = mean;
        }
    }

    /// What member i knows of member j now: its last received state, carried forward by the
    /// virtual leader's steps since (formation members feed them forward); `None` if never heard.
    fn known_position(&self, i: usize, j: usize) -> Option<DVec3> {
        let m = self.radio.heard(i, j)?;
        let now = self.iteration as usize;
        let then = (m.sent as usize).saturating_sub(1).min(now);
        let carried = match (
            self.leader,
            self.leader_trail.get(now),
            self.leader_trail.get(then),
        ) {
            (Leader::Virtual(_), Some(a), Some(b)) if self.scenario.params.feedforward => *a - *b,
            _ => DVec3::ZERO,
        };
        Some(m.position + carried)
    }

    /// A formation member silent for more than `heartbeat_timeout` iterations is lost; the
    /// survivors re-form (SPEC 4.6). LT without its leader has no one to follow: it fails.
    fn detect_lost(&mut self, t: u64) {
        let timeout = self.params().heartbeat_timeout;
        let lost: Vec<usize> = self
            .formation
            .members()
            .iter()
            .copied()
            .filter(|&j| self.radio.last_arrival(j).is_none_or(|at| t - at > timeout))
            .collect();
        // Members declared lost that are heard again (a long burst of loss, not a fault).
        let returning: Vec<usize> = (0..self.position.len())
            .filter(|&j| {
                self.status[j] == Status::Active && !self.formation.contains(j) && self.dropped[j]
            })
            .filter(|&j| {
                self.radio
                    .last_arrival(j)
                    .is_some_and(|at| t - at <= timeout)
            })
            .collect();
        if lost.is_empty() && returning.is_empty() {
            return;
        }
        // Losing a member to silence (no fault behind it) or taking one back is a
        // re-formation like a fault's: its recovery window is left out of the flight maximum.
        self.reshaping = Some(t);
        for &j in &returning {
            self.dropped[j] = false;
            self.formation.add(j);
            self.event(t, "rejoined", Some(j), "heard again".into());
        }
        for &j in &lost {
            self.dropped[j] = true;
            self.formation.remove(j);
            self.event(
                t,
                "detected",
                Some(j),
                format!("silent for more than {timeout} iterations"),
            );
            if let Some(r) = self
                .reports
                .iter_mut()
                .find(|r| r.uav == j && r.detected.is_none())
            {
                r.detected = Some(t);
            }
        }
        if let Leader::Member(l) = self.leader
            && lost.contains(&l)
        {
            self.fail(
                t,
                format!("leader {l} lost: the followers have no one to follow"),
            );
            return;
        }
        self.reform(t, &lost);
    }

    /// New shape for the new count, new slots, new desired distances (SPEC 4.2, 4.6).
    fn reform(&mut self, t: u64, lost: &[usize]) {
        // Everyone the survivors still count as a member: one that failed but is not yet
        // detected keeps a slot until its own heartbeat runs out (then another re-formation).
        let members: Vec<usize> = self.formation.members().to_vec();
        if members.is_empty() {
            self.fail(t, "no members left".into());
            return;
        }
        let in_place =
            members.len() > EXACT_MAX && members.iter().all(|&m| self.formation.contains(m));
        if in_place && self.formation.subswarms().is_some() {
            // A loss is repaired inside its subswarm (issue 6): its survivors take a new
            // polygon round their leader (or merge into the nearest subswarm when too few are
            // left); every other member keeps its slot.
            let repairs = self
                .formation
                .repair_subswarms(&self.position, &self.sub_leaders);
            let gone: Vec<String> = lost.iter().map(usize::to_string).collect();
            for r in repairs {
                let merged = r
                    .merged
                    .map(|g| format!(", subswarm {g} merged into it"))
                    .unwrap_or_default();
                let slots: Vec<String> = r
                    .slots
                    .iter()
                    .map(|(m, o)| format!("{m}:{}:{}:{}", o.x, o.y, r.subswarm))
                    .collect();
                let detail = format!(
                    "shape={}; subswarm {}{merged}, without {}; slots={}",
                    self.formation.shape,
                    r.subswarm,
                    gone.join(" "),
                    slots.join(" ")
                );
                self.event(t, "reformation", None, detail);
            }
            self.mark_reformed(t);
            return;
        }
        if self.formation.is_sparse() && in_place {
            // A large swarm repairs a loss where it happened (issue 6): everyone keeps its
            // slot, the lost member's neighbours drop it, and its slot stays empty. Re-shaping
            // ten thousand members for each of hundreds of losses would shake the whole swarm.
            let gone: Vec<String> = lost.iter().map(usize::to_string).collect();
            let detail = format!(
                "shape={}; kept slots, without {}",
                self.formation.shape,
                gone.join(" ")
            );
            self.event(t, "reformation", None, detail);
            self.mark_reformed(t);
            return;
        }
        self.formation = self.formation_with(&self.shape.clone(), self.spacing, &members);
        self.place_subswarm_leaders();
        self.event_reformation(t);
        if self.phase == Phase::Flight
            && let Err(reason) = self.replan(t, true)
        {
            // A new size needs a new path (SPEC 4.5); none fits even squeezed.
            self.fail(t, reason);
        }
        self.mark_reformed(t);
        self.last_progress = t;
    }

    /// Every detected loss not yet re-formed around is, as of t.
    fn mark_reformed(&mut self, t: u64) {
        for r in self
            .reports
            .iter_mut()
            .filter(|r| r.detected.is_some() && r.reformed.is_none())
        {
            r.reformed = Some(t);
        }
    }

    /// φ_i (Eq. 22) of every active formation member from its local view; 0 for the others.
    /// With it, for a large swarm, whether an obstacle is pushing each formation member (what
    /// the 2 % rule leaves out, and what tells a subswarm it is passing an obstacle).
    fn local_errors(&self) -> (Vec<f64>, Vec<bool>) {
        let isolated = isolated_phi(self.formation.members().len(), self.params().epsilon_r);
        let sparse = self.formation.is_sparse();
        let both = per_member(self.position.len(), |i, scratch| {
            let pushed = sparse && self.formation.contains(i) && self.near_obstacle(i);
            (self.local_error(i, isolated, pushed, scratch), pushed)
        });
        both.into_iter().unzip()
    }

    /// Member i's φ_i for [`Self::local_errors`].
    fn local_error(&self, i: usize, isolated: f64, pushed: bool, scratch: &mut Scratch) -> f64 {
        if self.status[i] != Status::Active || !self.formation.contains(i) {
            return 0.0;
        }
        if self.leader == Leader::Member(i) {
            self.collect_view(i, scratch, false);
            let list = scratch.neighbours.iter().map(|n| (n.position, n.offset));
            return phi(self.position[i], DVec2::ZERO, None, list).unwrap_or(isolated);
        }
        // φ_i needs no sensing (Eq. 22: neighbours and anchor), unless the resilient
        // cross-check corrects the neighbours by it.
        match self.view(i, DVec3::ZERO, scratch, self.params().resilient) {
            // A large swarm flows round obstacles (see `Formation::clearance_radius`): a
            // member an obstacle is pushing does not hold the whole swarm back.
            Some(_) if pushed => 0.0,
            Some(view) => formation_error(&view),
            // An LT follower that cannot hear its leader cannot place itself.
            None => isolated,
        }
    }

    /// E as the 2 % rule reads it (SPEC 4.4): the largest φ_i over ε_r. A large swarm (sparse
    /// formation) reads its 95th percentile instead: among thousands, a few members are always
    /// settling somewhere (round an obstacle, into a hole), and the maximum would hold the whole
    /// swarm for each of them.
    ///
    /// Returned with the same rule over the subswarms' leaders (`leader_phis`; 0 for a flat
    /// formation): phase changes need both under the threshold.
    fn hold_error(&self, phis: &[f64], leader_phis: &[f64]) -> (f64, f64) {
        let eps = self.params().epsilon_r;
        if !self.formation.is_sparse() {
            return (phis.iter().copied().fold(0.0, f64::max) / eps, 0.0);
        }
        let members = self.formation.members().iter().map(|&m| phis[m]).collect();
        // The leaders' formation by the large-swarm rule too, however few subswarms: one
        // subswarm held up by an obstacle or a loss must not hold all the others.
        let leaders = match self.formation.subswarms() {
            Some(sub) => quantile(
                sub.leaders
                    .members()
                    .iter()
                    .map(|&s| leader_phis[s])
                    .collect(),
            ),
            None => 0.0,
        };
        (quantile(members) / eps, leaders / eps)
    }

    /// φ (Eq. 22) of each subswarm's virtual leader in the leaders' formation round the swarm's
    /// (0 for a subswarm merged away); empty for a flat formation.
    fn subswarm_leader_errors(&self) -> Vec<f64> {
        let (Some(sub), Leader::Virtual(vl)) = (self.formation.subswarms(), self.leader) else {
            return Vec::new();
        };
        let leaders = &sub.leaders;
        per_member(sub.count(), |s, _| {
            let Some(offset) = leaders.offset(s) else {
                return 0.0;
            };
            let others = leaders
                .neighbours(s)
                .filter_map(|t| Some((self.sub_leaders[t], leaders.offset(t)?)));
            phi(self.sub_leaders[s], offset, Some(vl), others).unwrap_or(0.0)
        })
    }

    /// Every subswarm's leader on its slot of the leaders' formation (by the small-swarm rule,
    /// the largest φ under the threshold): at the target the swarm waits for the last
    /// subswarm, where in flight it leaves a few behind to catch up. True for a flat formation.
    fn subswarms_in_place(&self, leader_phis: &[f64]) -> bool {
        let worst = leader_phis.iter().copied().fold(0.0, f64::max);
        worst / self.params().epsilon_r < self.params().error_threshold
    }

    /// Each subswarm's virtual leader takes its step (issue 6): it is a member of the leaders'
    /// formation round the swarm's virtual leader, and steps by the same controller as a member
    /// (Eq. 16, the swarm leader's step fed forward); and it is the anchor of its own subswarm,
    /// so it flies that step at the speed its subswarm's formation error allows (the ramp of
    /// SPEC 4.4 inside the subswarm, floored at a quarter). A subswarm settling after a loss
    /// slows while the others fly on, then catches up.
    fn lead_subswarms(
        &mut self,
        leader_step: DVec3,
        phis: &[f64],
        pushed: &[bool],
        leader_phis: Vec<f64>,
    ) {
        let (Some(sub), Leader::Virtual(vl)) = (self.formation.subswarms(), self.leader) else {
            return;
        };
        let params = &self.scenario.params;
        let leaders = &sub.leaders;
        let steps = per_member(sub.count(), |s, scratch| {
            let Some(offset) = leaders.offset(s) else {
                return DVec3::ZERO;
            };
            let error =
                sub.members(s).iter().map(|&m| phis[m]).fold(0.0, f64::max) / params.epsilon_r;
            // The large-swarm rule inside the subswarm: it slows while its members settle, but
            // never below a quarter: a subswarm that fell behind and now crowds the one behind
            // it must still be able to move up to its slot, or both would hold each other for
            // ever. One flowing round an obstacle keeps full speed: its slots must move on past
            // the obstacle for the members pushed behind it to get round.
            let passing = sub.members(s).iter().any(|&m| pushed[m]);
            let floor = if passing { 1.0 } else { 0.25 };
            let speed = (2.0 * (1.0 - error / params.error_threshold)).clamp(floor, 1.0);
            scratch.neighbours.clear();
            scratch
                .neighbours
                .extend(leaders.neighbours(s).filter_map(|t| {
                    Some(Neighbour {
                        position: self.sub_leaders[t],
                        offset: leaders.offset(t)?,
                    })
                }));
            let view = LocalView {
                position: self.sub_leaders[s],
                offset,
                anchor: vl,
                anchor_step: leader_step,
                neighbours: &scratch.neighbours,
                sensed: &[],
                obstacles: &[],
            };
            let lambda = adaptive_step(leader_phis[s], self.sub_phi_previous[s], params);
            member_control(&view, lambda, params, self.potential.as_ref()).step * speed
        });
        self.sub_steps = steps;
        self.sub_phi_previous = leader_phis;
    }

    /// The fraction of λ the leader flies at formation error E (SPEC 4.4), 0 to hold: full speed
    /// below half the threshold, slowing to zero at it (a full step taken at E just under the
    /// threshold, a formation still settling, carries E over it). A large swarm never slows
    /// below a quarter for local disturbances (members flowing round an obstacle, whose slots
    /// must move on past it for them to get round); it holds only when E is over
    /// [`LARGE_SWARM_HOLD`] thresholds, a formation broken at large.
    fn speed(&self, error: f64) -> f64 {
        let threshold = self.params().error_threshold;
        let ramp = 2.0 * (1.0 - error / threshold);
        if !self.formation.is_sparse() {
            return ramp.clamp(0.0, 1.0);
        }
        if error < LARGE_SWARM_HOLD * threshold {
            ramp.clamp(0.25, 1.0)
        } else {
            0.0
        }
    }

    /// Phase changes checked on the state before step t (SPEC 4). Returns false at arrival.
    fn advance_phase(&mut self, t: u64, error: f64, subswarms_in_place: bool) -> bool {
        let threshold = self.params().error_threshold;
        match self.phase {
            Phase::Gathering => {
                let z = self.params().altitude;
                let altitude_error = self
                    .formation
                    .members()
                    .iter()
                    .map(|&m| (self.position[m].z - z).abs())
                    .fold(0.0, f64::max);
                if altitude_error < ALTITUDE_TOLERANCE && error < threshold {
                    self.phase = Phase::Flight;
                    self.event(t, "phase", None, "flight".into());
                    if let Err(reason) = self.replan(t, true) {
                        // No way to the target at all: fail now, not at max_iterations.
                        self.fail(t - 1, reason);
                        return false;
                    }
                    self.best_distance = self.remaining(self.anchor_position());
                    self.last_progress = t;
                    return true;
                }
                // Gathering stalls too (a member trapped behind an obstacle, say): no new best
                // of the remaining error for `stall_iterations` ends it with the reason.
                let residual = error + altitude_error / self.params().epsilon_r;
                if residual < self.best_distance - 1e-9 {
                    self.best_distance = residual;
                    self.last_progress = t;
                } else if t - self.last_progress >= self.params().stall_iterations {
                    let stall = self.params().stall_iterations;
                    self.event(
                        t - 1,
                        "stall",
                        None,
                        format!("gathering made no progress for {stall} iterations"),
                    );
                    self.fail(
                        t - 1,
                        format!(
                            "gathering stalled at formation error {:.2} %",
                            100.0 * error
                        ),
                    );
                    return false;
                }
                true
            }
            Phase::Flight => {
                let distance = (self.scenario.target - self.anchor_position()).length();
                if distance <= self.scenario.tolerance && error < threshold && subswarms_in_place {
                    self.event(t - 1, "phase", None, "arrived".into());
                    self.outcome = Some(Outcome {
                        success: true,
                        reason: "arrived".into(),
                        iteration: t - 1,
                    });
                    return false;
                }
                true
            }
        }
    }

    /// The leader's step this iteration (SPEC 4.4–4.5): in flight one step toward the target
    /// while E is under the threshold, else hold (but step out of any grown obstacle it finds
    /// itself in after a re-formation); in gathering the LT leader climbs to z*.
    /// `None` when the mission ended (stall, non-finite step).
    fn leader_step(&mut self, t: u64, error: f64) -> Option<DVec3> {
        let params = self.scenario.params.clone();
        if self.phase == Phase::Flight && self.is_squeezed() && t.is_multiple_of(25) {
            self.try_restore(t);
        }
        let anchor = self.anchor_position();
        let step = match self.phase {
            Phase::Gathering => match self.leader {
                Leader::Virtual(_) => DVec3::ZERO,
                Leader::Member(_) => {
                    DVec3::Z * leader_altitude_step(anchor.z, params.altitude, params.max_step)
                }
            },
            Phase::Flight if self.speed(error) > 0.0 => {
                let speed = self.speed(error);
                let radius = self.formation.clearance_radius();
                let goal = self.next_waypoint(anchor, params.lambda);
                let obstacles = &self.scenario.obstacles;
                // A planned path keeps the clearance already: no slide band along it.
                let band = if self.plans.planner == "astar" {
                    0.0
                } else {
                    params.epsilon_r
                };
                let step = self
                    .steering
                    .step(anchor, goal, obstacles, radius, &params, band);
                step * speed
            }
            Phase::Flight => {
                self.hold_iterations += 1;
                self.steering.escape(
                    anchor,
                    &self.scenario.obstacles,
                    self.formation.clearance_radius(),
                    &params,
                )
            }
        };
        if !step.is_finite() {
            self.fail(t - 1, "non-finite leader step".into());
            return None;
        }
        if self.phase == Phase::Flight {
            let distance = self.remaining(anchor + step);
            if distance < self.best_distance - 1e-9 {
                self.best_distance = distance;
                self.last_progress = t;
            } else if t - self.last_progress == params.stall_iterations / 2 {
                // Blocked half the stall time: the path may be wrong (SPEC 4.5, replan when
                // the path is found blocked).
                if let Err(reason) = self.replan(t, false) {
                    self.fail(t - 1, reason);
                    return None;
                }
            } else if t - self.last_progress >= params.stall_iterations {
                self.event(
                    t - 1,
                    "stall",
                    None,
                    format!(
                        "no progress toward the target for {} iterations",
                        params.stall_iterations
                    ),
                );
                self.fail(t - 1, format!("stalled {distance:.3} from the target"));
                return None;
            }
        }
        Some(step)
    }

    /// Every member moves: its control from its local view (Eq. 16), the LT leader by the
    /// leader step, comm-lost members by the failsafe; with `control` false the active members
    /// hold. Non-finite results are quarantined.
    fn move_members(&mut self, t: u64, leader_step: DVec3, phis: &[f64], control: bool) {
        let params = &self.scenario.params;
        // Each member's next position depends only on the state before the step: computed in
        // parallel, each writing its own entry, so the result is the same on any thread count.
        let moves: Vec<(DVec3, u32)> = per_member(self.position.len(), |i, scratch| {
            let here = self.position[i];
            match self.status[i] {
                Status::Crashed => (here, 0),
                Status::CommLost => {
                    let mut others = Vec::new();
                    self.for_each_sensed(i, |j| others.push(self.position[j]));
                    let step = failsafe_step(
                        here,
                        t - self.lost_since[i],
                        params,
                        &self.scenario.obstacles,
                        others,
                    );
                    (here + step, 0)
                }
                Status::Active if !control => (here, 0),
                Status::Active if self.leader == Leader::Member(i) => (here + leader_step, 0),
                Status::Active => {
                    let lambda_i = adaptive_step(phis[i], self.phi_previous[i], params);
                    match self.view(i, leader_step, scratch, true) {
                        Some(view) => {
                            let c =
                                member_control(&view, lambda_i, params, self.potential.as_ref());
                            (self.dynamics.integrate(here, c.step), c.singular)
                        }
                        None => (here, 0),
                    }
                }
            }
        });
        let singular: u32 = moves.iter().map(|m| m.1).sum();
        let mut next: Vec<DVec3> = moves.into_iter().map(|m| m.0).collect();
        let params = self.scenario.params.clone();
        if let Leader::Virtual(vl) = &mut self.leader {
            *vl += leader_step;
        }
        self.observed(&mut next);
        for (l, s) in self.sub_leaders.iter_mut().zip(&mut self.sub_steps) {
            if control {
                *l += *s;
            }
            *s = DVec3::ZERO;
        }
        // The largest step the controller can command: the leader's step fed forward plus a
        // clamped formation step, with the collision guard's correction on top. Anything far
        // past it is a broken model or a broken sensor, not a manoeuvre.
        let absurd = 2.0 * (params.max_step + params.lambda);
        for (i, p) in next.iter().enumerate() {
            let moved = (*p - self.position[i]).length();
            if p.is_finite() && moved <= absurd {
                self.position[i] = *p;
                continue;
            }
            if self.status[i] == Status::Crashed {
                continue;
            }
            // Quarantine: the member keeps its last sound state, stops talking and is treated
            // as crashed; the survivors detect the silence and re-form as after any crash.
            let why = if p.is_finite() {
                format!("step of {moved:.3} units, over the limit {absurd:.3}")
            } else {
                "non-finite state".to_string()
            };
            self.status[i] = Status::Crashed;
            self.lost_since[i] = t;
            self.event(
                t,
                "quarantine",
                Some(i),
                format!("{why}: member taken out of the swarm"),
            );
            self.reports.push(FaultReport {
                iteration: t,
                uav: i,
                kind: FaultKind::Quarantine,
                detected: None,
                reformed: None,
                recovered: None,
            });
        }
        if singular > 0 {
            self.singular += u64::from(singular);
            self.event(
                t,
                "singularity",
                None,
                format!(
                    "{singular} pull/push terms at x2 = T2 - 1 fell back to the Newton reading"
                ),
            );
        }
    }

    /// Records row t: positions, statuses, E from true positions; closes recovery windows.
    fn record(&mut self, t: u64) {
        let vl = match self.leader {
            Leader::Virtual(p) => Some(p),
            Leader::Member(_) => None,
        };
        if let Some(v) = vl {
            self.leader_trail.push(v);
        }
        let p = &self.scenario.params;
        let error = swarm_formation_error(
            &self.formation,
            &self.position,
            &self.status,
            vl,
            p.epsilon_r,
            p.comm_range,
        );
        let threshold = p.error_threshold;
        let mut recovered = Vec::new();
        for r in self.reports.iter_mut() {
            if r.recovered.is_none() && r.reformed.is_some_and(|at| t >= at) && error < threshold {
                r.recovered = Some(t);
                recovered.push(r.uav);
            }
        }
        for uav in recovered {
            self.event(
                t,
                "recovered",
                Some(uav),
                format!("formation error {:.3} % after the loss", 100.0 * error),
            );
        }
        if self.reshaping.is_some_and(|from| t > from)
            && error < self.scenario.params.error_threshold
        {
            self.reshaping = None;
        }
        let frame = Frame {
            iteration: t,
            phase: self.phase,
            positions: self.position.clone(),
            status: self.status.clone(),
            virtual_leader: vl,
            formation_error: error,
            // A Byzantine member is never detected nor re-formed around: no window of its own.
            in_recovery: self
                .reports
                .iter()
                .any(|r| r.recovered.is_none() && !matches!(r.kind, FaultKind::Byzantine(_)))
                || self.reshaping.is_some(),
        };
        self.metrics.observe(&frame, &self.scenario.obstacles);
        if self.phase == Phase::Flight {
            let last = self.latest();
            let last = last
                .virtual_leader
                .unwrap_or_else(|| last.positions[self.lt_leader().unwrap_or_default()]);
            self.leader_flight += (self.anchor_position() - last).length();
        }
        if self.keep_frames || self.frames.is_empty() {
            self.frames.push(frame);
        } else {
            self.latest = Some(frame);
        }
    }

    // ---- the leader's path (SPEC 4.5) ----------------------------------------------------

    /// The waypoint to steer for: the first one not yet reached (within λ), the target last.
    fn next_waypoint(&mut self, anchor: DVec3, lambda: f64) -> DVec3 {
        while self.path.len() > 1 && (self.path[0] - anchor).length() <= lambda {
            self.path.remove(0);
        }
        self.path.first().copied().unwrap_or(self.scenario.target)
    }

    /// Distance left along the path from `from`: the progress measure of the stall rule.
    fn remaining(&self, from: DVec3) -> f64 {
        match self.path.first() {
            Some(_) => path_length(from, &self.path),
            None => (self.scenario.target - from).length(),
        }
    }

    fn is_squeezed(&self) -> bool {
        self.spacing != self.scenario.spacing
    }

    /// Plans the leader's path for the formation in force; where none fits it, squeezes the
    /// formation (closer spacing) until one does. `Err` with the reason when nothing fits.
    fn replan(&mut self, t: u64, fresh: bool) -> Result<(), String> {
        let anchor = self.anchor_position();
        let radius = self.formation.clearance_radius();
        match self.plan_for(anchor, radius) {
            Ok(path) => {
                self.take_path(t, path, fresh);
                Ok(())
            }
            Err(why) => self.squeeze(t, why),
        }
    }

    fn plan_for(&mut self, from: DVec3, radius: f64) -> Result<Path, PlanError> {
        let p = &self.scenario.params;
        // A margin over the steering's clearance: a path that only grazes the grown obstacles
        // would have the leader refuse its own steps at the corners.
        let (result, seconds) = plan(
            self.scenario.planner,
            from,
            self.scenario.target,
            &self.scenario.obstacles,
            radius + PLAN_MARGIN,
            p.epsilon_r,
            PLAN_CELL,
        );
        self.plans.time_s += seconds;
        self.plans.count += 1;
        result
    }

    fn take_path(&mut self, t: u64, path: Path, fresh: bool) {
        if self.plans.first_length.is_none() {
            self.plans.first_length = Some(path.length);
        }
        self.plans.planner = path.planner;
        let detail = format!(
            "{} path of {:.2} units, {} waypoints, formation radius {:.2}",
            path.planner,
            path.length,
            path.waypoints.len(),
            self.formation.radius
        );
        self.event(t, "plan", None, detail);
        self.path = path.waypoints;
        if fresh {
            // A new formation or a first path: a new progress measure and a new stall clock.
            self.best_distance = self.remaining(self.anchor_position());
            self.last_progress = t;
        }
        // A replan because the leader is blocked keeps both: it must beat the best distance
        // left so far, or the stall rule ends the mission (a way round that is no way).
    }

    /// The formation with `shape` at `spacing` for `members`, around the anchor.
    fn formation_with(&self, shape: &ShapeKind, spacing: f64, members: &[usize]) -> Formation {
        assign_for(
            &self.scenario,
            shape,
            spacing,
            members,
            &self.position,
            self.anchor_position(),
            self.lt_leader(),
        )
    }

    /// Every subswarm's virtual leader on its slot round the swarm's (after an assignment).
    fn place_subswarm_leaders(&mut self) {
        let anchor = self.anchor_position();
        let (leaders, count) = match self.formation.subswarms() {
            Some(sub) => (
                (0..sub.count())
                    .map(|s| anchor + sub.leaders.offset(s).unwrap_or_default().extend(0.0))
                    .collect(),
                sub.count(),
            ),
            None => (Vec::new(), 0),
        };
        self.sub_leaders = leaders;
        self.sub_steps = vec![DVec3::ZERO; count];
        self.sub_phi_previous = vec![0.0; count];
    }

    /// The paper's "flexibility": where no path fits the formation, fly it with closer spacing
    /// (down to a safe minimum) and restore the shape once past (see [`Self::try_restore`]).
    fn squeeze(&mut self, t: u64, why: PlanError) -> Result<(), String> {
        let floor = SQUEEZE_FLOOR * self.scenario.params.uav_radius;
        let shape = self.shape.clone();
        for scale in SQUEEZE_SCALES {
            let spacing = self.scenario.spacing * scale;
            if spacing < floor || spacing >= self.spacing {
                continue;
            }
            let f = self.formation_with(&shape, spacing, self.formation.members());
            let anchor = self.anchor_position();
            if let Ok(path) = self.plan_for(anchor, f.clearance_radius()) {
                self.spacing = spacing;
                self.formation = f;
                self.place_subswarm_leaders();
                self.reshaping = Some(t);
                self.event(
                    t,
                    "squeeze",
                    None,
                    format!(
                        "{why}: spacing {spacing:.2} (radius {:.2})",
                        self.formation.radius
                    ),
                );
                self.event_reformation(t);
                self.take_path(t, path, true);
                return Ok(());
            }
        }
        Err(format!(
            "no path to the target: {why}, nor with the spacing down to {floor:.2}"
        ))
    }

    /// Back to the scenario's spacing once the full-size formation fits here and has a path.
    fn try_restore(&mut self, t: u64) {
        let f = self.formation_with(
            &self.shape.clone(),
            self.scenario.spacing,
            self.formation.members(),
        );
        let anchor = self.anchor_position();
        let eps = self.scenario.params.epsilon_r;
        if self
            .scenario
            .obstacles
            .iter()
            .any(|o| clearance(o, anchor, f.clearance_radius(), eps) < 0.0)
        {
            return;
        }
        if let Ok(path) = self.plan_for(anchor, f.clearance_radius()) {
            self.spacing = self.scenario.spacing;
            self.formation = f;
            self.place_subswarm_leaders();
            self.reshaping = Some(t);
            self.event(
                t,
                "restore",
                None,
                format!(
                    "spacing {:.2} again (radius {:.2})",
                    self.spacing, self.formation.radius
                ),
            );
            self.event_reformation(t);
            self.take_path(t, path, true);
        }
    }

    // ---- local views -------------------------------------------------------------------

    /// Where the formation's anchor is: the virtual leader, or the LT leader UAV.
    fn anchor_position(&self) -> DVec3 {
        match self.leader {
            Leader::Virtual(p) => p,
            Leader::Member(l) => self.position[l],
        }
    }

    fn index_bodies(&mut self) {
        if self.position.len() <= GRID_FROM {
            return;
        }
        let status = &self.status;
        self.bodies = CellGrid::build(
            self.position
                .iter()
                .copied()
                .enumerate()
                .filter(|(j, _)| status[*j].is_physical()),
            self.scenario.params.epsilon_r,
        );
    }

    /// Calls `f` with every physical body member i senses (within ε_r): by a scan in index
    /// order for a small swarm, through the cell grid for a large one (in cell order).
    fn for_each_sensed(&self, i: usize, mut f: impl FnMut(usize)) {
        let x = self.position[i];
        let r = self.scenario.params.epsilon_r;
        let visit = |j: usize| {
            if j != i && self.status[j].is_physical() && (x - self.position[j]).length() <= r {
                f(j);
            }
        };
        if self.position.len() <= GRID_FROM {
            (0..self.position.len()).for_each(visit);
        } else {
            self.bodies.near(x, r, visit);
        }
    }

    /// Fills member i's received neighbour states and sensed bodies.
    fn collect_view(&self, i: usize, scratch: &mut Scratch, sensing: bool) {
        let Scratch {
            neighbours, sensed, ..
        } = scratch;
        let p = &self.scenario.params;
        let x = self.position[i];
        neighbours.clear();
        sensed.clear();
        let (_, origin) = self.slot_frame(i);
        for j in self.formation.neighbours(i) {
            if self.leader == Leader::Member(j) {
                continue;
            }
            if let (Some(position), Some(offset)) =
                (self.known_position(i, j), self.formation.offset(j))
                && linked((x - position).length(), p.comm_range)
            {
                neighbours.push(Neighbour {
                    position,
                    offset: offset - origin,
                });
            }
        }
        if sensing {
            self.for_each_sensed(i, |j| {
                sensed.push(Sensed {
                    position: self.position[j],
                    desired: self.formation.desired_distance(i, j),
                })
            });
        }
        if p.resilient {
            self.distrust(i, neighbours, sensed);
        }
    }

    /// Resilient mode (issue 5): a received position that disagrees with what the member's own
    /// sensors see of that member (within ε_r) is replaced by the sensed one; a member claimed
    /// to be within sensing range where nothing is sensed is dropped; then the `resilient_f`
    /// neighbours least consistent with the formation (largest |d_ij − ‖x_i − x_j‖|) are left out.
    fn distrust(&self, i: usize, neighbours: &mut Vec<Neighbour>, sensed: &[Sensed]) {
        let p = &self.scenario.params;
        let x = self.position[i];
        let offset = self.formation.offset(i).unwrap_or_default() - self.slot_frame(i).1;
        let tolerance = 0.25 * p.epsilon_r;
        neighbours.retain_mut(|n| {
            // Sensed formation members (those with a desired distance).
            let sensed = sensed
                .iter()
                .filter(|s| s.desired.is_some())
                .map(|s| s.position)
                .min_by(|a, b| {
                    (*a - n.position)
                        .length()
                        .total_cmp(&(*b - n.position).length())
                });
            match sensed {
                Some(y) if (y - n.position).length() <= tolerance => true,
                Some(y)
                    if (x - n.position).length() > p.epsilon_r
                        && (x - y).length() > 0.8 * p.epsilon_r =>
                {
                    true
                }
                Some(y) => {
                    n.position = y;
                    true
                }
                // Claimed close, but nothing there.
                None => (x - n.position).length() > 0.8 * p.epsilon_r,
            }
        });
        let f = p.resilient_f as usize;
        if neighbours.len() > f + 1 {
            let misfit =
                |n: &Neighbour| ((offset - n.offset).length() - (x - n.position).length()).abs();
            neighbours.sort_by(|a, b| misfit(a).total_cmp(&misfit(b)));
            neighbours.truncate(neighbours.len() - f);
        }
    }

    /// Whether an obstacle is pushing member i (its surface within ε_r).
    fn near_obstacle(&self, i: usize) -> bool {
        let x = self.position[i];
        let eps = self.scenario.params.epsilon_r;
        let near = |o: &Obstacle| o.signed_distance(x) <= eps;
        if self.scenario.obstacles.len() > FEW_OBSTACLES {
            self.obstacle_index
                .near(x)
                .iter()
                .any(|&k| near(&self.scenario.obstacles[k as usize]))
        } else {
            self.scenario.obstacles.iter().any(near)
        }
    }

    /// Where member i's slot is measured from: in a subswarm, its subswarm (number and virtual
    /// leader's position) and that leader's slot, which its own offset and its neighbours' are
    /// taken relative to; else nothing and zero (the swarm's anchor).
    fn slot_frame(&self, i: usize) -> (Option<(usize, DVec3)>, DVec2) {
        match self
            .formation
            .subswarms()
            .and_then(|sub| Some((sub, sub.of(i)?)))
        {
            Some((sub, s)) => {
                let origin = sub.leaders.offset(s).unwrap_or_default();
                (Some((s, self.sub_leaders[s])), origin)
            }
            None => (None, DVec2::ZERO),
        }
    }

    /// Member i's local view with the leader's step of this iteration (its subswarm leader's,
    /// in a subswarm: zero outside the move); `None` if it does not
    /// know where the anchor is (an LT follower that never heard its leader). Without `sensing`
    /// its sensed list is left empty (what only the local error needs).
    fn view<'a>(
        &'a self,
        i: usize,
        anchor_step: DVec3,
        scratch: &'a mut Scratch,
        sensing: bool,
    ) -> Option<LocalView<'a>> {
        self.collect_view(i, scratch, sensing);
        let (sub_anchor, origin) = self.slot_frame(i);
        let (anchor, anchor_step) = match (self.leader, sub_anchor) {
            // A member of a subswarm follows the subswarm's leader, with its step.
            (Leader::Virtual(_), Some((s, at))) => (at, self.sub_steps[s]),
            (Leader::Virtual(p), None) => (p, anchor_step),
            // An LT follower needs a link to its leader: out of range it has no one to follow.
            (Leader::Member(l), _) => (
                self.known_position(i, l).filter(|p| {
                    linked(
                        (self.position[i] - *p).length(),
                        self.scenario.params.comm_range,
                    )
                })?,
                anchor_step,
            ),
        };
        // A few obstacles are all tested; many, only those the index lists near.
        let obstacles: &[Obstacle] = if self.scenario.obstacles.len() > FEW_OBSTACLES {
            scratch.obstacles.clear();
            scratch.obstacles.extend(
                self.obstacle_index
                    .near(self.position[i])
                    .iter()
                    .map(|&k| self.scenario.obstacles[k as usize]),
            );
            &scratch.obstacles
        } else {
            &self.scenario.obstacles
        };
        Some(LocalView {
            position: self.position[i],
            offset: self.formation.offset(i)? - origin,
            anchor,
            anchor_step,
            neighbours: &scratch.neighbours,
            sensed: &scratch.sensed,
            obstacles,
        })
    }

    // ---- events ------------------------------------------------------------------------

    fn event(&mut self, iteration: u64, kind: &'static str, uav: Option<usize>, detail: String) {
        self.events.push(Event {
            iteration,
            kind,
            uav,
            detail,
        });
    }

    /// The formation now in force, with every slot, so that E can be recomputed from the files.
    /// In subswarms each slot also names its member's subswarm (`m:dx:dy:s`), which with the
    /// slots gives every member's formation neighbours (the 8 nearest slots of its subswarm).
    fn event_reformation(&mut self, t: u64) {
        let sub = self.formation.subswarms();
        let slots: Vec<String> = self
            .formation
            .members()
            .iter()
            .filter_map(|&m| {
                let o = self.formation.offset(m)?;
                Some(match sub.and_then(|sub| sub.of(m)) {
                    Some(s) => format!("{m}:{}:{}:{s}", o.x, o.y),
                    None => format!("{m}:{}:{}", o.x, o.y),
                })
            })
            .collect();
        let detail = format!("shape={}; slots={}", self.formation.shape, slots.join(" "));
        self.event(t, "reformation", None, detail);
    }

    fn fail(&mut self, iteration: u64, reason: String) {
        self.event(iteration, "mission_failed", None, reason.clone());
        self.outcome = Some(Outcome {
            success: false,
            reason,
            iteration,
        });
    }
}

/// Finest planning grid cell, map units.
const PLAN_CELL: f64 = 0.25;
/// Extra clearance of planned paths over the steering's, map units.
const PLAN_MARGIN: f64 = 0.25;
/// Spacing factors tried, in order, when no path fits the formation.
const SQUEEZE_SCALES: [f64; 4] = [0.75, 0.5, 0.35, 0.25];
/// Smallest squeezed spacing, in body radii.
const SQUEEZE_FLOOR: f64 = 4.0;

/// What planning did over the mission, for the metrics.
#[derive(Clone, Debug, Default)]
struct PlanLog {
    planner: &'static str,
    first_length: Option<f64>,
    time_s: f64,
    count: u64,
}

/// The quantile of φ_i a large swarm's 2 % rule reads (see [`Mission::hold_error`]).
const LARGE_SWARM_QUANTILE: f64 = 0.95;

/// A large swarm holds when its E (as read by [`Mission::hold_error`]) is over this many
/// thresholds.
const LARGE_SWARM_HOLD: f64 = 5.0;

/// Up to this many members, sensing scans every body (in index order, as the paper's small
/// swarms always did); beyond, it goes through the cell grid.
pub(crate) const GRID_FROM: usize = 64;

/// Up to this many obstacles, a view holds them all; beyond, those the index lists near.
const FEW_OBSTACLES: usize = 16;

/// Below this many members a step runs on one thread: the work is too small to share.
pub(crate) const PARALLEL_FROM: usize = 256;

/// `f(i, scratch)` for every member i, in parallel for a large swarm; results in member order
/// (the same on any number of threads). `scratch` is per thread.
fn per_member<T: Send>(n: usize, f: impl Fn(usize, &mut Scratch) -> T + Sync + Send) -> Vec<T> {
    if n < PARALLEL_FROM {
        let mut scratch = Scratch::default();
        return (0..n).map(|i| f(i, &mut scratch)).collect();
    }
    (0..n)
        .into_par_iter()
        .map_init(Scratch::default, |scratch, i| f(i, scratch))
        .collect()
}

/// The buffers a member's local view is built in, reused from member to member.
#[derive(Default)]
struct Scratch {
    neighbours: Vec<Neighbour>,
    sensed: Vec<Sensed>,
    /// The obstacles near the member (the index's candidates), in scenario order.
    obstacles: Vec<Obstacle>,
}

/// The formation for `members` with `shape` at `spacing` round `anchor`, facing the target: in
/// subswarms for a large VLT swarm (the scenario's `formation.subswarm`), flat otherwise.
fn assign_for(
    scenario: &Scenario,
    shape: &ShapeKind,
    spacing: f64,
    members: &[usize],
    positions: &[DVec3],
    anchor: DVec3,
    lt_leader: Option<usize>,
) -> Formation {
    let toward = heading(anchor, scenario.target);
    match lt_leader {
        Some(l) => Formation::assign(shape, spacing, members, positions, anchor, toward, Some(l)),
        None => Formation::assign_subswarms(
            shape,
            spacing,
            scenario.subswarms,
            members,
            positions,
            anchor,
            toward,
        ),
    }
}

/// The [`LARGE_SWARM_QUANTILE`] of a large swarm's φ values (0 for none).
fn quantile(mut values: Vec<f64>) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    let k =
        ((values.len() as f64 * LARGE_SWARM_QUANTILE).ceil() as usize).clamp(1, values.len()) - 1;
    *values.select_nth_unstable_by(k, f64::total_cmp).1
}

/// Unit x–y direction from `from` toward `to` (+x when they coincide).
fn heading(from: DVec3, to: DVec3) -> DVec2 {
    (to - from).truncate().try_normalize().unwrap_or(DVec2::X)
}
