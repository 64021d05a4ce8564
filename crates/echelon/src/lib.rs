//! # echelon
//!
//! UAV swarm formation control: the consensus-based virtual leader tracking algorithm (CBVLT) of
//! "Consensus-based virtual leader tracking algorithm for flight formation control of swarm UAVs",
//! end to end. Scattered UAVs gather at one altitude by consensus, take a formation shape with
//! push-and-pull potential functions and Newton steps, and fly it to a target through 3-D
//! obstacles, following a virtual leader; when UAVs crash or lose their link, the survivors
//! re-form and finish. Classic leader tracking (LT) is the baseline. `SPEC.md` is the contract;
//! doc comments cite the paper's equation numbers.
//!
//! ## Layout
//! - [`world`]: member status, obstacles (signed distance, nearest surface point).
//! - [`dynamics`]: Eq. 1, behind the [`dynamics::Dynamics`] trait; [`vehicle`]: the double
//!   integrator and the quadrotor (RK4, a PX4-style cascade), wind and navigation error.
//! - [`topology`]: consensus (Eqs. 2–3), links; [`radio`]: perfect or lossy, delayed, noisy links.
//! - [`gathering`]: altitude consensus (Eqs. 5–7).
//! - [`formation`]: shapes, Kuhn–Munkres slot assignment, desired distances (Eq. 4), subswarms.
//! - [`potential`]: pull and push functions and their Newton steps (Eqs. 8–21), two readings.
//! - [`control`]: one member's control from its local view (Eqs. 16, 22–24): the function a
//!   networked member runs too; [`resilience`]: the W-MSR filter of a resilient member.
//! - [`tracking`]: the leader's / virtual leader's step (Eqs. 25–27).
//! - [`planner`]: A* on an occupancy grid for the leader, line-of-sight pruned (SPEC 4.5).
//! - [`faults`]: crash, comm loss, the failsafe, fault reports.
//! - [`spatial`]: cell grids that keep a step linear in the swarm's size.
//! - [`metrics`]: formation error (Eq. 22) and `metrics.json`; [`record`]: phases, rows, events.
//! - [`scenario`]: the TOML file, raw then validated; [`builtin`]: the built-in scenarios;
//!   [`generate`]: generated ones (random cities, the benchmark swarm); [`sweep`]: Monte-Carlo
//!   variants of one.
//! - [`geofence`]: keep-out and keep-in zones the planner respects, breaches counted.
//! - [`task`]: what the swarm does in flight: to a target, through waypoints, on patrol.
//! - [`mission`]: the phases and the one [`mission::Mission::step`], a module per stage;
//!   [`output`]: the data files, written atomically.
//!
//! ## Example
//! ```
//! use echelon::{builtin::builtin, mission::Mission};
//!
//! let scenario = builtin("paper-5uav").unwrap().unwrap();
//! let run = Mission::new(scenario).unwrap().run();
//! assert!(run.metrics.success);
//! assert_eq!(run.metrics.collisions, 0);
//! ```

#![warn(missing_docs)]

pub mod builtin;
pub mod control;
pub mod distances;
pub mod dynamics;
pub mod faults;
pub mod flocking;
pub mod formation;
pub mod gathering;
pub mod generate;
pub mod geofence;
pub mod metrics;
pub mod mission;
pub mod output;
pub mod params;
pub mod planner;
pub mod potential;
pub mod radio;
pub mod record;
pub mod resilience;
pub mod scenario;
pub mod spatial;
pub mod sweep;
pub mod task;
pub mod topology;
pub mod tracking;
pub mod vehicle;
pub mod world;

pub use mission::{Heard, Mission, Role, Run};
pub use params::{Coordination, Params};
pub use scenario::{Algorithm, Scenario, ScenarioError};
