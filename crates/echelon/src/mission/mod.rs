//! A mission: the phases (SPEC 4) and the one [`Mission::step`].
//!
//! The step reads as the paper's flowchart (its Fig. 3), one module per stage, in order:
//! [`faults`] strike → [`exchange`] of states (radio, or network) → [`membership`]: detect the
//! lost, re-form → [`sense`]: each member's view → [`errors`]: φ_i and E → [`phase`] changes →
//! [`lead`]: the leader's step by the 2 % rule → [`control`]: each member's step from its view →
//! [`integrate`] and guard → [`record`] the row. A stage takes the parts of the state it needs
//! and nothing else; the per-member state is kept in columns ([`state::SwarmState`]), and every
//! buffer a step needs lives from step to step, so a steady step allocates nothing.
//!
//! Who leads ([`leader`]: the virtual leader or a leader UAV) and the size regime ([`regime`]:
//! complete graph, sparse graph, subswarms) are chosen once, with the formation.

mod control;
mod course;
mod errors;
mod exchange;
mod faults;
mod formed;
mod integrate;
mod lead;
mod leader;
mod log;
mod membership;
mod parallel;
mod phase;
mod record;
mod regime;
mod replica;
mod sense;
mod state;

use std::time::Instant;

use glam::DVec3;

pub use self::log::Outcome;
pub use self::replica::{Heard, Role};
pub use crate::record::{Event, Frame, Phase, Row};

use self::control::{Command, Motion};
use self::course::{Course, Reshape};
use self::errors::Errors;
use self::exchange::{Broadcast, Exchange};
use self::faults::Schedule;
use self::formed::{Formed, assign_for};
use self::leader::{Leader, LeaderUav, VirtualLeader};
use self::log::Log;
use self::parallel::Chunks;
use self::record::{Recorder, Recording};
use self::regime::LeadInputs;
use self::replica::Replica;
use self::sense::{Seen, Views};
use self::state::SwarmState;
use crate::dynamics::Dynamics;
use crate::faults::{FaultKind, schedule};
use crate::formation::Formation;
use crate::metrics::Metrics;
use crate::params::Params;
use crate::radio::Radio;
use crate::record::EventKind;
use crate::scenario::{Algorithm, Scenario, ScenarioError};
use crate::tracking::place_clear;
use crate::world::Status;

/// Everything a finished mission produced.
#[derive(Clone, Debug)]
pub struct Run {
    /// The scenario flown.
    pub scenario: Scenario,
    /// `metrics.json`.
    pub metrics: Metrics,
    /// Row 0 is the start; row t the state after t steps (row 0 alone with frames off).
    pub frames: Vec<Frame>,
    /// `events.csv`.
    pub events: Vec<Event>,
    /// How it ended.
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

/// What every member's view is drawn from, borrowed field by field (so that a stage can write
/// its own buffers meanwhile).
macro_rules! seen {
    ($m:ident) => {
        Seen::new(
            &$m.swarm,
            &$m.formed,
            $m.leader.as_ref(),
            &$m.radio,
            &$m.scenario.params,
            &$m.scenario.obstacles,
            &$m.views.near,
            &$m.views.bodies,
            &$m.views.known,
        )
    };
}

/// A mission in progress. Owns the state a step works on.
pub struct Mission {
    scenario: Scenario,
    iteration: u64,
    phase: Phase,
    swarm: SwarmState,
    formed: Formed,
    leader: Box<dyn Leader>,
    radio: Radio,
    exchange: Exchange,
    schedule: Schedule,
    course: Course,
    views: Views,
    chunks: Chunks,
    errors: Errors,
    /// Every member's next position, computed by the control stage.
    next: Vec<DVec3>,
    motion: Motion,
    log: Log,
    recorder: Recorder,
    started: Instant,
}

impl Mission {
    /// Sets up a mission: spawn, leader, first formation and slot assignment, fault schedule.
    pub fn new(scenario: Scenario) -> Result<Mission, ScenarioError> {
        let position = scenario.spawn_positions()?;
        let n = scenario.count;
        let (leader, formation) = first_formation(&scenario, &position);
        let anchor = leader.anchor(&position);
        let params = &scenario.params;
        let radio = Radio::new(
            scenario.comm.clone(),
            scenario.seed,
            &position,
            leader.virtual_leader().unwrap_or_default(),
        );
        let mut mission = Mission {
            iteration: 0,
            phase: Phase::Gathering,
            formed: Formed::new(formation, anchor, None),
            leader,
            radio,
            exchange: Exchange::Broadcast(Broadcast::default()),
            schedule: Schedule::new(schedule(&scenario.faults, n, scenario.seed)),
            course: Course::new(&scenario),
            views: Views::new(n, &scenario.obstacles, params.epsilon_r),
            chunks: Chunks::new(n),
            errors: Errors::new(n),
            next: vec![DVec3::ZERO; n],
            motion: Motion::SingleIntegrator,
            log: Log::default(),
            recorder: Recorder::new(n, params),
            started: Instant::now(),
            swarm: SwarmState::new(position),
            scenario,
        };
        mission
            .log
            .event(0, EventKind::Phase, None, "gathering".into());
        let formation = mission.formed.record().to_string();
        mission
            .log
            .event(0, EventKind::Reformation, None, formation);
        // The start's φ_i, for the first adaptive step (Eq. 23).
        mission.sense();
        mission.measure_phis();
        mission
            .swarm
            .phi_previous
            .copy_from_slice(&mission.errors.phis);
        mission.record(0);
        Ok(mission)
    }

    /// One process's replica of the mission in a networked swarm: the same mission and the
    /// same [`Mission::step`], but what the others did comes from the network (see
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
        mission.exchange = Exchange::Replica(Replica::new(role, grace, n));
        Ok(mission)
    }

    /// One iteration: the stages in the flowchart's order. Returns false once the mission has
    /// ended (and does nothing then).
    pub fn step(&mut self) -> bool {
        if self.log.running() {
            let t = self.iteration + 1;
            faults::apply(t, &mut self.schedule, &mut self.swarm, &mut self.log);
            self.exchange(t);
            self.membership(t);
            self.sense();
            // The membership stage may have ended the mission (the LT leader lost, everyone
            // lost): the step then shows the swarm holding, so that the detection is recorded.
            let command = if self.log.running() {
                self.measure_phis();
                let hold = self.hold();
                self.advance_phase(t, &hold)
                    .then(|| self.lead(t, hold.pace))
                    .flatten()
                    .map(Command::Fly)
            } else {
                Some(Command::Hold)
            };
            if let Some(command) = command {
                let singular = self.control(t, command);
                self.integrate(t, command, singular);
                self.iteration = t;
                self.record(t);
                if self.log.running() && t >= self.params().max_iterations {
                    self.log
                        .fail(t, format!("max_iterations ({t}) reached before arrival"));
                }
            }
        }
        self.log.running()
    }

    /// Runs to the end and returns what the mission produced.
    pub fn run(mut self) -> Run {
        while self.step() {}
        self.finish()
    }

    /// What the mission produced (call once it has ended; a mission still running reports
    /// "not finished").
    pub fn finish(self) -> Run {
        let lt_leader = self.leader.uav();
        let outcome = self.log.outcome.clone().unwrap_or(Outcome {
            success: false,
            reason: "not finished".into(),
            iteration: self.iteration,
        });
        let p = &self.scenario.params;
        let m = &self.recorder.metrics;
        let plans = &self.course.plans;
        let metrics = Metrics {
            scenario: self.scenario.name.clone(),
            algorithm: self.scenario.algorithm.as_str().into(),
            seed: self.scenario.seed,
            success: outcome.success,
            phases: m.phases(p.dt, self.course.hold_iterations),
            formation_error: m.formation_error(),
            min_separation: m.min_separation(),
            min_obstacle_clearance: m.min_obstacle_clearance(),
            collisions: m.collisions(),
            faults: self.log.reports.clone(),
            planner: plans.planner.into(),
            planned_path_length: plans.first_length,
            planning_time_s: plans.time_s,
            replans: plans.count.saturating_sub(1),
            wall_time_s: self.started.elapsed().as_secs_f64(),
        };
        Run {
            scenario: self.scenario,
            metrics,
            frames: self.recorder.frames,
            events: self.log.events,
            outcome,
            singular: self.log.singular,
            leader_flight: self.recorder.leader_flight,
            lt_leader,
        }
    }

    // ---- the stages, wired to the parts of the state each takes ---------------------------

    fn exchange(&mut self, t: u64) {
        let (seed, eps) = (self.scenario.seed, self.scenario.params.epsilon_r);
        let leader = self.leader.as_mut();
        self.exchange
            .run(t, &mut self.radio, &mut self.swarm, leader, seed, eps);
    }

    fn membership(&mut self, t: u64) {
        let Mission {
            scenario,
            swarm,
            formed,
            leader,
            radio,
            course,
            log,
            phase,
            ..
        } = self;
        let SwarmState {
            position,
            status,
            dropped,
            ..
        } = swarm;
        let mut r = Reshape {
            scenario,
            positions: position,
            status,
            leader: leader.as_ref(),
            formed,
            log,
        };
        membership::update(t, *phase, radio, dropped, course, &mut r);
    }

    /// Each member's view of this step (and the bodies indexed again if anything moved since
    /// the last record).
    fn sense(&mut self) {
        let eps = self.scenario.params.epsilon_r;
        if self.swarm.touched {
            self.views.index_bodies(&self.swarm, eps);
            self.swarm.touched = false;
            // Someone's state changed since the record: its φ are not the views'.
            self.recorder.phis_seen = None;
        }
        let Views {
            heard,
            pushed,
            known,
            near,
            bodies,
            epoch,
        } = &mut self.views;
        let params = &self.scenario.params;
        sense::know(known, &self.radio, self.leader.as_ref(), params);
        let (near, bodies, known) = (&*near, &*bodies, &*known);
        let seen = Seen::new(
            &self.swarm,
            &self.formed,
            self.leader.as_ref(),
            &self.radio,
            params,
            &self.scenario.obstacles,
            near,
            bodies,
            known,
        );
        sense::build(heard, pushed, &mut self.chunks, &seen);
        *epoch = self.formed.epoch;
    }

    fn measure_phis(&mut self) {
        let v = &self.views;
        let seen = seen!(self);
        if self.recorder.phis_seen == Some(self.formed.epoch) {
            // Every view holds the truth the record measured (see `Recording::views_are_true`).
            let phis = self.errors.phis.iter_mut().zip(&self.recorder.phis);
            for ((phi, &recorded), &pushed) in phis.zip(&v.pushed) {
                *phi = if pushed { 0.0 } else { recorded };
            }
            // Tests run with debug assertions: each step holds it to the views' own φ.
            #[cfg(debug_assertions)]
            {
                let mut reused = std::mem::take(&mut self.errors.spare);
                reused.clear();
                reused.extend_from_slice(&self.errors.phis);
                errors::measure(
                    &mut self.errors,
                    &v.heard,
                    &v.pushed,
                    &mut self.chunks,
                    &seen,
                );
                let same = reused
                    .iter()
                    .zip(&self.errors.phis)
                    .all(|(a, b)| a.to_bits() == b.to_bits());
                assert!(same, "recorded φ are not the views'");
                self.errors.spare = reused;
            }
            return;
        }
        errors::measure(
            &mut self.errors,
            &v.heard,
            &v.pushed,
            &mut self.chunks,
            &seen,
        );
    }

    fn hold(&mut self) -> regime::Hold {
        let vl = self.leader.virtual_leader();
        errors::hold(
            &mut self.errors,
            &mut self.formed,
            vl,
            &self.scenario.params,
        )
    }

    fn reshape(&mut self) -> (&mut Course, Reshape<'_>) {
        let Mission {
            scenario,
            swarm,
            formed,
            leader,
            course,
            log,
            ..
        } = self;
        let r = Reshape {
            scenario,
            positions: &swarm.position,
            status: &swarm.status,
            leader: &**leader,
            formed,
            log,
        };
        (course, r)
    }

    fn advance_phase(&mut self, t: u64, hold: &regime::Hold) -> bool {
        let mut phase = self.phase;
        let (course, mut r) = self.reshape();
        let going = phase::advance(t, &mut phase, hold, course, &mut r);
        self.phase = phase;
        going
    }

    fn lead(&mut self, t: u64, pace: f64) -> Option<DVec3> {
        let phase = self.phase;
        let vl = self.leader.virtual_leader();
        let (course, mut r) = self.reshape();
        let step = lead::leader_step(t, phase, pace, course, &mut r)?;
        if let Some(vl) = vl {
            let inputs = LeadInputs {
                step,
                phis: &self.errors.phis,
                pushed: &self.views.pushed,
                virtual_leader: vl,
                params: &self.scenario.params,
            };
            lead::subswarm_steps(&mut self.formed, inputs);
        }
        Some(step)
    }

    /// Returns how many pull/push terms hit the paper potential's singularity.
    fn control(&mut self, t: u64, command: Command) -> u32 {
        // A squeeze or a restore in the lead stage re-shaped the formation: new views.
        if self.views.epoch != self.formed.epoch {
            self.sense();
        }
        let seen = seen!(self);
        control::run(
            t,
            command,
            &mut self.next,
            &self.errors.phis,
            &self.views.heard,
            &mut self.chunks,
            &seen,
            &self.motion,
        )
    }

    fn integrate(&mut self, t: u64, command: Command, singular: u32) {
        let step = match command {
            Command::Fly(step) => step,
            Command::Hold => DVec3::ZERO,
        };
        self.leader.advance(step);
        self.exchange
            .settle(&mut self.next, &self.swarm, self.leader.as_mut());
        self.formed
            .regime
            .advance(matches!(command, Command::Fly(_)));
        let p = &self.scenario.params;
        integrate::guard(t, &self.next, singular, &mut self.swarm, p, &mut self.log);
        if let Command::Fly(_) = command {
            self.swarm.phi_previous.copy_from_slice(&self.errors.phis);
        }
    }

    fn record(&mut self, t: u64) {
        let p = &self.scenario.params;
        let views_are_true = self.leader.virtual_leader().is_some()
            && self.formed.formation.subswarms().is_none()
            && self.radio.perfect().is_some()
            && p.comm_range == f64::INFINITY
            && !p.resilient
            && self.swarm.lies.iter().all(Option::is_none);
        let r = Recording {
            t,
            phase: self.phase,
            swarm: &self.swarm,
            formed: &self.formed,
            virtual_leader: self.leader.virtual_leader(),
            anchor: self.leader.anchor(&self.swarm.position),
            params: &self.scenario.params,
            obstacles: &self.scenario.obstacles,
            views_are_true,
        };
        record::row(
            &mut self.recorder,
            &mut self.log,
            &mut self.views,
            &mut self.chunks,
            &r,
        );
        self.swarm.touched = false;
    }
}

/// The first leader and formation (SPEC 4.2): VLT puts the virtual leader over the spawn's
/// centroid at z* (moved out of any obstacle grown by the formation's clearance); LT takes the
/// scenario's leader, or the member nearest the centroid.
fn first_formation(scenario: &Scenario, position: &[DVec3]) -> (Box<dyn Leader>, Formation) {
    let n = scenario.count;
    let params = &scenario.params;
    let centroid = position.iter().sum::<DVec3>() / n as f64;
    let all: Vec<usize> = (0..n).collect();
    let assign = |anchor, lt| {
        assign_for(
            scenario,
            &scenario.shape,
            scenario.spacing,
            &all,
            position,
            anchor,
            lt,
        )
    };
    match scenario.algorithm {
        Algorithm::Vlt => {
            let start = centroid.truncate().extend(params.altitude);
            let radius = assign(start, None).clearance_radius();
            let vl = place_clear(start, &scenario.obstacles, radius, params, 100_000);
            (Box::new(VirtualLeader { position: vl }), assign(vl, None))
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
            (Box::new(LeaderUav { uav: l }), assign(position[l], Some(l)))
        }
    }
}

impl Mission {
    /// A state received for the coming step (a replica's input; the newest per member counts).
    /// A member's process hears the others' states of the last iteration; the observer hears
    /// the states the coming step ends in.
    pub fn hear(&mut self, uav: usize, heard: Heard) {
        if let Exchange::Replica(r) = &mut self.exchange {
            r.hear(uav, heard);
        }
    }

    /// The observer's coming step: whose broadcasts the members' processes received (the
    /// swarm's clock lists them with each tick; by default everyone's).
    pub fn talked(&mut self, members: &[usize]) {
        if let Exchange::Replica(r) = &mut self.exchange {
            r.talked(members);
        }
    }

    /// Where member i is (in a member's replica: where it last heard it was).
    pub fn position(&self, i: usize) -> DVec3 {
        self.swarm.position[i]
    }

    /// Member i's status.
    pub fn status(&self, i: usize) -> Status {
        self.swarm.status[i]
    }

    /// The virtual leader (in a replica: this process's estimate); `None` for LT.
    pub fn virtual_leader(&self) -> Option<DVec3> {
        self.leader.virtual_leader()
    }

    /// φ_i (Eq. 22) member i measured in the last step.
    pub fn local_phi(&self, i: usize) -> f64 {
        self.swarm.phi_previous[i]
    }

    /// Flies the members with another motion model (the default is Eq. 1's single integrator).
    pub fn with_dynamics(mut self, dynamics: Box<dyn Dynamics>) -> Mission {
        self.motion = Motion::Model(dynamics);
        self
    }

    /// Keeps only the first frame from now on: for sweeps, where only the metrics are needed
    /// (`Run::frames` then holds row 0 alone; the metrics are unaffected).
    pub fn without_frames(mut self) -> Mission {
        self.recorder.keep_frames = false;
        self
    }

    /// The last row recorded (row 0 before the first step): what a streaming writer takes
    /// after each step, whether or not frames are kept.
    pub fn latest(&self) -> Row<'_> {
        self.recorder.latest()
    }

    /// The formation in force: slots, neighbours and, in a large swarm, its subswarms.
    pub fn formation(&self) -> &Formation {
        &self.formed.formation
    }

    /// The mission's parameters.
    pub fn params(&self) -> &Params {
        &self.scenario.params
    }

    /// The last iteration run (0 before the first step).
    pub fn iteration(&self) -> u64 {
        self.iteration
    }

    /// The phase the last step ran in.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// How many events the mission has logged so far (see [`Run::events`]).
    pub fn events_logged(&self) -> usize {
        self.log.events.len()
    }

    /// How it ended, once it has.
    pub fn outcome(&self) -> Option<&Outcome> {
        self.log.outcome.as_ref()
    }
}

/// Missions small enough to check a stage by hand.
#[cfg(test)]
pub(crate) mod fixture {
    use super::Mission;
    use crate::scenario::Scenario;

    /// Four UAVs on their square's slots round the virtual leader at (10, 10, 5) (side 1.5, a
    /// vertex toward the target 20 units east), no obstacles; `extra` is appended to the file.
    pub fn square(extra: &str) -> Mission {
        let slots = crate::formation::ShapeKind::Auto.slots(4, 1.5).offsets;
        let at: Vec<String> = slots
            .iter()
            .map(|o| format!("[{}, {}, 5.0]", 10.0 + o.x, 10.0 + o.y))
            .collect();
        let text = format!(
            "name = \"square\"\nseed = 1\n[swarm]\ncount = 4\npositions = [{}]\n\
             [formation]\nshape = \"auto\"\n[target]\nposition = [30.0, 10.0, 5.0]\n\
             tolerance = 0.1\n{extra}",
            at.join(", ")
        );
        Mission::new(Scenario::from_toml_str(&text, "square.toml").unwrap()).unwrap()
    }
}
