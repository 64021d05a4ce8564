//! Scenario files (SPEC 5): a raw layer that mirrors the TOML exactly, then a validated layer.
//!
//! Every rejection names the file, the key and the reason. Nothing is simulated from a
//! half-valid file: [`Scenario::from_toml_str`] either returns a scenario that runs or an error.
//!
//! The code follows that order: `raw` mirrors the file (serde, unknown keys refused);
//! `validate` checks it into a [`Scenario`], `[swarm]` itself and each other table in a module
//! of its own (`params`, `comm`, `obstacles`, `faults`, `formation`, `mission`: `[target]`
//! and `[mission]`);
//! `location` turns a parse error's span into the key path and line it names.

mod comm;
mod faults;
mod flocking;
mod formation;
mod geofence;
mod idle;
mod location;
mod mission;
mod obstacles;
mod params;
mod plan;
mod pursuit;
mod raw;
mod scan;
mod validate;
mod vehicle;

use std::collections::HashMap;
use std::fmt;
use std::path::Path;

use glam::DVec3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;

use crate::faults::FaultSpec;
use crate::formation::{ShapeKind, Split};
use crate::params::Params;
use crate::planner::PlannerKind;
use crate::radio::Comm;
use crate::spatial::ObstacleIndex;
use crate::vehicle::{Environment, Vehicle};
use crate::world::Obstacle;

use location::key_at;
use raw::RawScenario;
use validate::{Check, validate};

/// The most lanes a scan file may need across its area.
pub const MAX_SCAN_LANES: usize = scan::MAX_LANES;

/// A rejected scenario: which file, which key, why (SPEC 5).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{file}: {key}: {reason}")]
pub struct ScenarioError {
    /// The file as the caller named it: a path, a built-in's name, or another label.
    pub file: String,
    /// Where in the file: a dotted key path (`params.lambda`, `faults[2].at`,
    /// `swarm.spawn.min`), a table header with its line (`autopilot (line 48)`), a bare
    /// `line N` for a syntax error outside any key, or `(file)` when it cannot be read.
    pub key: String,
    /// Why, in words: the parser's message or the rule the value breaks.
    pub reason: String,
}

/// The tracking method, `algorithm` in the file (SPEC 4.5); default [`Algorithm::Vlt`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Algorithm {
    /// Consensus-based virtual leader tracking, the paper's algorithm.
    Vlt,
    /// Leader tracking, the baseline.
    Lt,
    /// Olfati-Saber's flocking with a virtual leader, the field's standard baseline
    /// ([`crate::flocking`]).
    Flocking,
}

impl Algorithm {
    /// The name in scenario files and on the command line: `"vlt"`, `"lt"` or `"flocking"`.
    pub fn as_str(self) -> &'static str {
        match self {
            Algorithm::Vlt => "vlt",
            Algorithm::Lt => "lt",
            Algorithm::Flocking => "flocking",
        }
    }
}

impl fmt::Display for Algorithm {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::str::FromStr for Algorithm {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "vlt" => Ok(Algorithm::Vlt),
            "lt" => Ok(Algorithm::Lt),
            "flocking" => Ok(Algorithm::Flocking),
            other => Err(format!(
                "unknown algorithm {other:?}, expected \"vlt\", \"lt\" or \"flocking\""
            )),
        }
    }
}

/// Where the members start: `swarm.spawn` or `swarm.positions` (SPEC 5).
#[derive(Clone, Debug, PartialEq)]
pub enum Spawn {
    /// One position per member, in member order, map units (`swarm.positions`).
    Positions(Vec<DVec3>),
    /// Uniform in the box, drawn from the seed, members at least [`SPAWN_SEPARATION`] apart.
    RandomBox {
        /// The box's lowest corner, map units (`swarm.spawn.min`).
        min: DVec3,
        /// The box's highest corner, map units (`swarm.spawn.max`); at least `min` on every axis.
        max: DVec3,
    },
}

/// The largest `swarm.count` a scenario may ask for. Beyond 64 members the formation graph is
/// sparse and every part of a step is linear in the count.
pub const MAX_COUNT: usize = 1_000_000;

/// Most members an imperfect radio (`[comm]` with loss, delay, noise or partitions) is modelled
/// for: it keeps a mailbox per pair.
pub const LOSSY_MAX: usize = 2_000;

/// Default `formation.subswarm` under VLT: the largest subswarm, in members, that a swarm of
/// more than [`EXACT_MAX`](crate::formation::EXACT_MAX) members splits into (LT flies one flat
/// formation).
pub const DEFAULT_SUBSWARM: usize = 16;

/// Smallest distance between two randomly spawned members, in body radii (`params.uav_radius`).
pub const SPAWN_SEPARATION: f64 = 5.0;

/// A validated scenario (SPEC 5): every value checked, every default filled in.
#[derive(Clone, Debug, PartialEq)]
pub struct Scenario {
    /// The scenario's name (`name`), never empty; it names the run in `metrics.json`.
    pub name: String,
    /// Seed of every random draw of a run (`seed`): the spawn box, random faults, the radio,
    /// what Byzantine members say; default 0.
    pub seed: u64,
    /// The tracking method (`algorithm`, SPEC 4.5); default VLT.
    pub algorithm: Algorithm,
    /// The algorithm's constants (`[params]`, SPEC 2); omitted keys take the defaults.
    pub params: Params,
    /// Members of the swarm (`swarm.count`): 1 to [`MAX_COUNT`].
    pub count: usize,
    /// Where the members start (`swarm.spawn` or `swarm.positions`).
    pub spawn: Spawn,
    /// LT only: the leader, a 0-based member (`swarm.leader`); by default the member nearest
    /// the spawn centroid (SPEC 4.1).
    pub leader: Option<usize>,
    /// The formation's shape (`formation.shape`, SPEC 4.2); default auto, the paper's rule.
    pub shape: ShapeKind,
    /// Side length, map units (`formation.spacing`, SPEC 4.2); default ε_r. Above two body radii.
    pub spacing: f64,
    /// How a large swarm (more than [`EXACT_MAX`](crate::formation::EXACT_MAX) members) splits
    /// into subswarms (`formation.subswarm`, `formation.subswarm_min`); size 0 is one flat
    /// formation. Default [`DEFAULT_SUBSWARM`] under VLT, 0 under LT.
    pub subswarms: Split,
    /// Where the mission ends, map units (`target.position`, or the last of
    /// `mission.waypoints`); clear of every obstacle.
    pub target: DVec3,
    /// How near the target (or a waypoint) the (virtual) leader must come to arrive (or pass
    /// it), map units (`target.tolerance` or `mission.tolerance`, SPEC 4); default 0.1.
    pub tolerance: f64,
    /// What the swarm does in flight (`[mission]`): by default `goto` the target.
    pub task: crate::task::Task,
    /// Keep-out and keep-in zones (`[[geofence]]`); default none.
    pub geofences: Vec<crate::geofence::Geofence>,
    /// The obstacles (`[[obstacles]]`, SPEC 1): spheres, vertical cylinders, boxes.
    pub obstacles: Vec<Obstacle>,
    /// The faults to inject (`[[faults]]`, SPEC 4.6), named or drawn at random from the seed;
    /// each UAV fails at most once. Default none.
    pub faults: Vec<FaultSpec>,
    /// Timed orders (`[[plan]]`, see [`crate::task::plan`]), in time order; default none.
    pub plan: Vec<crate::task::plan::Order>,
    /// The flocking baseline's constants (`[flocking]`, for `algorithm = "flocking"` only).
    pub flocking: crate::flocking::Gains,
    /// How members move (`[vehicle]`); default Eq. 1's point.
    pub vehicle: Vehicle,
    /// Wind, turbulence and navigation error (`[environment]`); default none.
    pub environment: Environment,
    /// How the leader finds its way (`[tracking] planner`); default [`PlannerKind::Auto`].
    pub planner: PlannerKind,
    /// The radio (`[comm]`); default perfect links. An imperfect one is modelled for at most
    /// [`LOSSY_MAX`] members.
    pub comm: Comm,
    /// Where it came from (the `file` of [`Scenario::from_toml_str`]), for error messages.
    pub origin: String,
    /// The file's text, copied into a run's directory as `scenario.toml` (with the run's seed
    /// and algorithm in `metrics.json`) so that figures can draw its obstacles.
    pub source: String,
}

/// A `[vehicle]` table's keys on their own (no header), validated as a scenario's would be with
/// time step `dt`: for a scenario built in code (`file` names the keys in errors).
pub fn vehicle_table(text: &str, dt: f64, file: &str) -> Result<Vehicle, ScenarioError> {
    let raw: raw::RawVehicle = toml::from_str(text).map_err(|e| ScenarioError {
        file: file.to_string(),
        key: format!("vehicle.{}", key_at(text, e.span())),
        reason: plain(e.message().trim()),
    })?;
    vehicle::validate_vehicle(&raw, dt, &Check { file })
}

impl Scenario {
    /// Reads and validates a scenario file; the error's `file` is the path.
    pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ScenarioError {
            file: file.clone(),
            key: "(file)".into(),
            reason: format!("cannot read: {e}"),
        })?;
        Scenario::from_toml_str(&text, &file)
    }

    /// Parses and validates scenario text (SPEC 5); `file` names it in errors. The spawn is
    /// drawn once here, so a box too small for the swarm is rejected now, not at the start.
    pub fn from_toml_str(text: &str, file: &str) -> Result<Scenario, ScenarioError> {
        let mut scenario = validate(parse(text, file)?, &Check { file })?;
        scenario.source = text.to_string();
        // Drawing the spawn is part of validation: a box that cannot hold the swarm is an error.
        scenario.spawn_positions()?;
        Ok(scenario)
    }

    /// The task in force at row `row` and its target: the last one an order of the timed plan
    /// gave by then, or the file's.
    pub fn task_at(&self, row: u64) -> (&crate::task::Task, DVec3) {
        self.retask_at(row)
            .and_then(|o| o.task.as_ref())
            .map_or((&self.task, self.target), |r| (&r.task, r.target))
    }

    /// The iteration of the order that gave the task in force at row `row` (`None`: the
    /// file's).
    pub fn task_given_at(&self, row: u64) -> Option<u64> {
        self.retask_at(row).map(|o| o.at)
    }

    /// The last order up to row `row` that gave a task.
    fn retask_at(&self, row: u64) -> Option<&crate::task::plan::Order> {
        (self.plan.iter().rev()).find(|o| o.at <= row && o.task.is_some())
    }

    /// The obstacles in force at row `row`, each with its number (see [`crate::task::plan`]).
    pub fn obstacles_at(&self, row: u64) -> Vec<(usize, Obstacle)> {
        crate::task::plan::obstacles_at(&self.obstacles, &self.plan, row)
    }

    /// Every obstacle of the mission and the rows it stands in force (see
    /// [`crate::task::plan::spans`]).
    pub fn obstacle_spans(&self) -> Vec<crate::task::plan::Span> {
        crate::task::plan::spans(&self.obstacles, &self.plan)
    }

    /// The same scenario flown by `algorithm`, refused as its file would be if it said so
    /// (subswarms only under VLT, the flocking baseline's limits, ...): the text is validated
    /// again under that algorithm, once, unless it is the algorithm already set.
    pub fn with_algorithm(mut self, algorithm: Algorithm) -> Result<Scenario, ScenarioError> {
        if algorithm != self.algorithm {
            let mut raw = parse(&self.source, &self.origin)?;
            raw.algorithm = Some(algorithm);
            let file = format!("{} flown as {algorithm}", self.origin);
            validate(raw, &Check { file: &file })?;
            self.algorithm = algorithm;
        }
        Ok(self)
    }

    /// The same scenario with another seed (the spawn and random faults are redrawn).
    pub fn with_seed(mut self, seed: u64) -> Result<Scenario, ScenarioError> {
        self.seed = seed;
        self.spawn_positions()?;
        Ok(self)
    }

    /// The starting positions, when the scenario gives them (`swarm.positions`).
    pub fn given_positions(&self) -> Option<&[DVec3]> {
        match &self.spawn {
            Spawn::Positions(p) => Some(p),
            Spawn::RandomBox { .. } => None,
        }
    }

    /// The members' starting positions: as given, or drawn from the seed in the spawn box, at
    /// least [`SPAWN_SEPARATION`] body radii apart and two body radii clear of every obstacle
    /// and keep-out zone.
    pub fn spawn_positions(&self) -> Result<Vec<DVec3>, ScenarioError> {
        match &self.spawn {
            Spawn::Positions(p) => Ok(p.clone()),
            Spawn::RandomBox { min, max } => {
                let mut rng = ChaCha8Rng::seed_from_u64(self.seed ^ 0x5EED_5BA0_0000_0002);
                let separation = SPAWN_SEPARATION * self.params.uav_radius;
                let clearance = 2.0 * self.params.uav_radius;
                let mut out: Vec<DVec3> = Vec::with_capacity(self.count);
                let mut draw = |lo: f64, hi: f64| {
                    if hi > lo {
                        rng.random_range(lo..hi)
                    } else {
                        lo
                    }
                };
                // Members placed so far by cell of side `separation`: a clash can only be
                // with one in the 27 cells around (linear in the count, not quadratic).
                let mut placed: HashMap<(i64, i64, i64), Vec<DVec3>> = HashMap::new();
                let cell = |p: DVec3| {
                    let q = (p / separation).floor();
                    (q.x as i64, q.y as i64, q.z as i64)
                };
                let near = ObstacleIndex::build(&self.obstacles, clearance);
                // Nor does a member take off in a no-fly zone: spawned there it breached the
                // fence from the first row (a keep-in's band may start above the ground, so
                // only keep-outs are looked at).
                let keep_outs = (self.geofences.iter())
                    .filter(|f| f.kind == crate::geofence::FenceKind::KeepOut);
                // At most 10,000 draws per member, and 100 per member over all: a box that is
                // nearly full is reported, not searched for hours.
                let mut budget = 100 * self.count + 100_000;
                for k in 0..self.count {
                    let found = (0..10_000)
                        .take_while(|_| {
                            budget = budget.saturating_sub(1);
                            budget > 0
                        })
                        .find_map(|_| {
                            let p = DVec3::new(
                                draw(min.x, max.x),
                                draw(min.y, max.y),
                                draw(min.z, max.z),
                            );
                            let (cx, cy, cz) = cell(p);
                            let apart = (-1..=1).all(|dx| {
                                (-1..=1).all(|dy| {
                                    (-1..=1).all(|dz| {
                                        placed.get(&(cx + dx, cy + dy, cz + dz)).is_none_or(|v| {
                                            v.iter().all(|q| (p - *q).length() >= separation)
                                        })
                                    })
                                })
                            });
                            let clear = apart
                                && near.near(p).iter().all(|&i| {
                                    self.obstacles[i as usize].signed_distance(p) >= clearance
                                })
                                && !keep_outs.clone().any(|f| f.blocks(p, clearance));
                            clear.then_some(p)
                        });
                    match found {
                        Some(p) => {
                            placed.entry(cell(p)).or_default().push(p);
                            out.push(p);
                        }
                        None => {
                            return Check { file: &self.origin }.fail(
                                "swarm.spawn",
                                format!(
                                    "cannot place member {k} of {} at least {separation} apart and clear of obstacles and keep-out zones in this box{}",
                                    self.count,
                                    if budget == 0 {
                                        " (gave up after 100 draws per member)"
                                    } else {
                                        ""
                                    }
                                ),
                            );
                        }
                    }
                }
                Ok(out)
            }
        }
    }
}

/// Scenario text read into its raw tables, unchecked; a syntax or type error names `file` and
/// the key (or line) it is at.
fn parse(text: &str, file: &str) -> Result<RawScenario, ScenarioError> {
    toml::from_str(text).map_err(|e| {
        let reason = plain(e.message().trim());
        ScenarioError {
            file: file.to_string(),
            key: match missing_field(&reason) {
                Some(field) => missing_key(text, e.span(), field),
                None => key_at(text, e.span()),
            },
            reason,
        }
    })
}

/// A parser's reason in the file's words: a table is "a table", not the reader's own type
/// (`expected struct RawParams`; an array given for one, `invalid length 2, expected struct
/// RawComm with 8 elements`).
fn plain(reason: &str) -> String {
    let Some(at) = reason.find("expected struct Raw") else {
        return reason.to_string();
    };
    let given = match reason[..at].strip_prefix("invalid length ") {
        Some(_) => "invalid type: an array, ",
        None => &reason[..at],
    };
    format!("{given}expected a table")
}

/// The field a "missing field `x`" error lacks.
fn missing_field(reason: &str) -> Option<&str> {
    reason.strip_prefix("missing field `")?.split('`').next()
}

/// The key a missing field would have had: in the table the error points at (its header, with
/// the header's line, or the inline table), or at the top level, where the error points at the
/// document's start (the key there is the file's first, not the one missing).
fn missing_key(text: &str, span: Option<std::ops::Range<usize>>, field: &str) -> String {
    match span.filter(|s| s.end > 0) {
        None => field.to_string(),
        Some(span) => {
            let at = key_at(text, Some(span));
            // A header's key ends with its line, ` (line N)`: the field goes before that.
            match at.find(" (line ") {
                Some(k) => format!("{}.{field}{}", &at[..k], &at[k..]),
                None => format!("{at}.{field}"),
            }
        }
    }
}
