//! A mission: the phases (SPEC 4) and the one [`Mission::step`].
//!
//! The step reads as the paper's flowchart (its Fig. 3), one module per stage, in order:
//! `faults` strike → `exchange` of states (radio, or network) → `membership`: detect the
//! lost, re-form → `orders` of the timed plan → `sense`: each member's view → `errors`: φ_i and E → `phase` changes →
//! `lead`: the leader's step by the 2 % rule → `control`: each member's step from its view →
//! `integrate` and guard → `record` the row. A stage takes the parts of the state it needs
//! and nothing else; the per-member state is kept in columns (`state::SwarmState`), and every
//! buffer a step needs lives from step to step, so a steady step allocates nothing.
//!
//! Who leads (`leader`: the virtual leader or a leader UAV) and the size regime (`regime`:
//! complete graph, sparse graph, subswarms) are chosen once, with the formation.

/// What every member's view is drawn from, borrowed field by field (so that a stage can write
/// its own buffers meanwhile).
macro_rules! seen {
    ($m:ident) => {
        Seen::new(
            &$m.swarm,
            &$m.formed,
            $m.leader.as_ref(),
            &$m.radio,
            &$m.scenario,
            &$m.views.index,
            $m.consensus.as_ref(),
        )
    };
}

mod consensus;
mod control;
mod course;
mod errors;
mod exchange;
mod faults;
#[cfg(test)]
pub(crate) mod fixture;
mod flock;
mod formed;
mod integrate;
mod lead;
mod leader;
mod log;
mod membership;
mod orders;
mod parallel;
mod phase;
mod record;
mod regime;
mod replica;
mod scale;
mod sense;
mod state;
mod takeover;
mod task;
mod trust;
mod wiring;

use std::time::Instant;

use glam::DVec3;

pub use self::consensus::Saying;
pub use self::log::Outcome;
pub use self::replica::{Heard, Role};
pub use self::takeover::View;
pub use crate::record::{Event, Frame, Phase, Row};

use self::consensus::Consensus;
use self::control::{Command, Motion};
use self::course::Course;
use self::errors::Errors;
use self::exchange::{Broadcast, Exchange};
use self::faults::Schedule;
use self::flock::Flock;
use self::formed::{Formed, assign_for};
use self::leader::{Leader, LeaderUav, VirtualLeader};
use self::log::Log;
use self::parallel::Chunks;
use self::record::Recorder;
use self::sense::Views;
use self::state::SwarmState;
use crate::dynamics::Dynamics;
use crate::faults::schedule;
use crate::formation::Formation;
use crate::metrics::Metrics;
use crate::metrics::scale::summarise;
use crate::params::{Coordination, Params};
use crate::radio::Radio;
use crate::record::EventKind;
use crate::scenario::{Algorithm, Scenario, ScenarioError};
use crate::tracking::place_clear;
use crate::vehicle::VehicleState;
use crate::vehicle::fleet::Fleet;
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
    /// Beyond 64 members, each row's figures at scale (`formation.csv`; empty otherwise).
    pub scale_rows: Vec<crate::metrics::scale::ScaleRow>,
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
    /// The scenario in force: the file's, with the timed plan's orders so far applied.
    scenario: Scenario,
    /// The file's scenario, kept while it has a timed plan (`None` without one).
    original: Option<Box<Scenario>>,
    /// The next order of the plan to take effect.
    next_order: usize,
    iteration: u64,
    phase: Phase,
    swarm: SwarmState,
    formed: Formed,
    leader: Box<dyn Leader>,
    radio: Radio,
    exchange: Exchange,
    /// Distributed coordination: every member's own estimates (`None`: the paper's reading).
    consensus: Option<Consensus>,
    schedule: Schedule,
    course: Course,
    views: Views,
    chunks: Chunks,
    errors: Errors,
    /// Every member's next position, computed by the control stage.
    next: Vec<DVec3>,
    /// Members taken over this step, with their steps (see [`Mission::step_with`]).
    commands: Vec<(usize, DVec3)>,
    motion: Motion,
    /// Vehicles with inertia, wind and navigation error (`None`: Eq. 1 with perfect navigation).
    fleet: Option<Fleet>,
    /// The flocking baseline's lattice and velocities (`None` under VLT and LT).
    flock: Option<Flock>,
    log: Log,
    recorder: Recorder,
    started: Instant,
}

impl Mission {
    /// Sets up a mission: spawn, leader, first formation and slot assignment, fault schedule.
    pub fn new(scenario: Scenario) -> Result<Mission, ScenarioError> {
        let position = scenario.spawn_positions()?;
        if scenario.params.coordination == Coordination::Distributed
            && scenario.count > crate::formation::EXACT_MAX
        {
            // Checked at load; a scenario built in code is checked here (each member keeps a
            // row of every other's heartbeats: n² of them).
            return Err(ScenarioError {
                file: scenario.origin.clone(),
                key: "params.coordination".into(),
                reason: format!(
                    "\"distributed\" is built for swarms of up to {}, got {}",
                    crate::formation::EXACT_MAX,
                    scenario.count
                ),
            });
        }
        scenario.check_flocking()?;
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
        let consensus = (params.coordination == Coordination::Distributed).then(|| {
            let keep = scenario.comm.delay + scenario.comm.delay_jitter;
            Consensus::new(n, leader.virtual_leader(), params, keep)
        });
        let mut mission = Mission {
            consensus,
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
            commands: Vec::new(),
            motion: Motion::SingleIntegrator,
            fleet: Fleet::new(
                &scenario.vehicle,
                &scenario.environment,
                params.altitude,
                params.dt,
                scenario.seed,
                &position,
            ),
            flock: (scenario.algorithm == Algorithm::Flocking)
                .then(|| Flock::new(scenario.lattice())),
            log: Log::new(scenario.params.recovery_hold),
            recorder: Recorder::new(
                n,
                params,
                integrate::step_limit(params, scenario.vehicle.physical()),
            ),
            started: Instant::now(),
            swarm: SwarmState::new(position),
            original: (!scenario.plan.is_empty()).then(|| Box::new(scenario.clone())),
            next_order: 0,
            scenario,
        };
        mission.log.event(0, EventKind::Phase, None, "gathering");
        let formation = mission.formed.record();
        mission
            .log
            .event(0, EventKind::Reformation, None, formation);
        // The start's φ_i, for the first adaptive step (Eq. 23).
        mission.sense();
        mission.measure_phis();
        mission.own_errors();
        mission
            .swarm
            .phi_previous
            .copy_from_slice(&mission.errors.phis);
        mission.record(0);
        Ok(mission)
    }

    /// One iteration: the stages in the flowchart's order. Returns false once the mission has
    /// ended (and does nothing then).
    pub fn step(&mut self) -> bool {
        if self.log.running() {
            let t = self.iteration + 1;
            faults::apply(t, &mut self.schedule, &mut self.swarm, &mut self.log);
            self.navigate();
            self.exchange(t);
            self.membership(t);
            if self.log.running() {
                self.orders(t);
            }
            self.sense();
            // The membership stage may have ended the mission (the LT leader lost, everyone
            // lost): the step then shows the swarm holding, so that the detection is recorded.
            let command = if self.log.running() {
                self.measure_phis();
                let hold = self.hold();
                self.advance_phase(t, &hold)
                    .then(|| self.lead(t, &hold))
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
    pub fn finish(mut self) -> Run {
        if let Some(spawn) = self.scenario.given_positions() {
            self.recorder.return_row0(spawn);
        }
        let last = self.iteration;
        self.recorder.close_at_end(&mut self.log, last);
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
            agreement: self.consensus.as_ref().map(|c| c.agreement),
            geofence_breaches: (!self.scenario.geofences.is_empty())
                .then_some(self.recorder.breaches),
            task: self.course.task.metrics(self.recorder.leader_flight),
            scale: self.recorder.scale.as_ref().map(|s| {
                let eps = self.scenario.params.epsilon_r;
                summarise(&s.rows, s.subswarm_metrics(&self.log, eps))
            }),
        };
        // In iteration order, each iteration's as they came: a stage logs for the row before
        // the step (a waypoint passed) after an earlier stage logged for the step (a fault).
        let mut events = self.log.events;
        events.sort_by_key(|e| e.iteration);
        Run {
            scenario: self.original.map_or(self.scenario, |s| *s),
            metrics,
            frames: self.recorder.frames,
            events,
            outcome,
            singular: self.log.singular,
            leader_flight: self.recorder.leader_flight,
            lt_leader,
            scale_rows: self.recorder.scale.map(|s| s.rows).unwrap_or_default(),
        }
    }
}

/// The first leader and formation (SPEC 4.2): VLT puts the virtual leader over the spawn's
/// centroid at z* (moved out of any obstacle grown by the formation's clearance), and so does
/// flocking its γ-agent; LT takes the scenario's leader, or the member nearest the centroid.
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
        Algorithm::Vlt | Algorithm::Flocking => {
            let start = centroid.truncate().extend(params.altitude);
            // A large swarm's clearance is nil whatever its slots: no trial assignment (at a
            // million members it took half the setup).
            let radius = if Formation::sparse_for(n) {
                0.0
            } else {
                assign(start, None).clearance_radius()
            };
            let mut vl = place_clear(start, &scenario.obstacles, radius, params, 100_000);
            // Clear of the fences too, as the planner keeps it, then of the obstacles again
            // should that have moved it into one: a few rounds, each a no-op once clear.
            let (fences, grow) = (&scenario.geofences, radius + params.epsilon_r);
            if !fences.is_empty() {
                for _ in 0..4 {
                    vl = crate::geofence::place_clear_of(fences, vl, grow, params.lambda, 100_000);
                    vl = place_clear(vl, &scenario.obstacles, radius, params, 100_000);
                }
            }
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

    /// Where the leader flies for now: the task's waypoint in force (a moving target where it
    /// is; the task a timed plan's order gave once it has).
    pub fn goal(&self) -> DVec3 {
        self.course.task.goal()
    }

    /// Whether the goal in force moves on its own (a pursued target's escort point).
    pub fn goal_moves(&self) -> bool {
        self.course.task.moving()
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

    /// The events logged so far (see [`Run::events`]).
    pub fn events(&self) -> &[Event] {
        &self.log.events
    }

    /// Member i's vehicle beyond its position (velocity, attitude, rotors, navigation error);
    /// `None` under the point model with perfect navigation.
    pub fn vehicle(&self, i: usize) -> Option<VehicleState> {
        self.fleet.as_ref().map(|f| f.state(i))
    }

    /// How it ended, once it has.
    pub fn outcome(&self) -> Option<&Outcome> {
        self.log.outcome.as_ref()
    }
}
