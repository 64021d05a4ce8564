//! Scenario files (SPEC 5): a raw layer that mirrors the TOML exactly, then a validated layer.
//!
//! Every rejection names the file, the key and the reason. Nothing is simulated from a
//! half-valid file: [`Scenario::from_toml_str`] either returns a scenario that runs or an error.

mod comm;
mod faults;
mod formation;
mod location;
mod obstacles;
mod params;
mod raw;
mod validate;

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
use crate::world::Obstacle;

use location::key_at;
use raw::RawScenario;
use validate::{Check, validate};

/// A rejected scenario: which file, which key, why.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{file}: {key}: {reason}")]
pub struct ScenarioError {
    pub file: String,
    pub key: String,
    pub reason: String,
}

/// The tracking method (SPEC 4.5).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Algorithm {
    /// Consensus-based virtual leader tracking, the paper's algorithm.
    Vlt,
    /// Leader tracking, the baseline.
    Lt,
}

impl Algorithm {
    pub fn as_str(self) -> &'static str {
        match self {
            Algorithm::Vlt => "vlt",
            Algorithm::Lt => "lt",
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
            other => Err(format!(
                "unknown algorithm {other:?}, expected \"vlt\" or \"lt\""
            )),
        }
    }
}

/// Where the members start.
#[derive(Clone, Debug, PartialEq)]
pub enum Spawn {
    Positions(Vec<DVec3>),
    /// Uniform in the box, drawn from the seed, members at least [`SPAWN_SEPARATION`] apart.
    RandomBox {
        min: DVec3,
        max: DVec3,
    },
}

/// The largest swarm a scenario may ask for (issue 6: beyond 64 members the formation graph is
/// sparse and every part of a step is linear in the count).
pub const MAX_COUNT: usize = 1_000_000;

/// Most members an imperfect radio (`[comm]` with loss, delay, noise or partitions) is modelled
/// for: it keeps a mailbox per pair.
pub const LOSSY_MAX: usize = 2_000;

/// Largest subswarm of a large swarm by default (issue 6: "at most M, default 16").
pub const DEFAULT_SUBSWARM: usize = 16;

/// Smallest distance between two randomly spawned members, in body radii.
pub const SPAWN_SEPARATION: f64 = 5.0;

/// A validated scenario.
#[derive(Clone, Debug, PartialEq)]
pub struct Scenario {
    pub name: String,
    pub seed: u64,
    pub algorithm: Algorithm,
    pub params: Params,
    pub count: usize,
    pub spawn: Spawn,
    /// LT only: the leader; by default the member nearest the spawn centroid.
    pub leader: Option<usize>,
    pub shape: ShapeKind,
    /// Side length, map units; default ε_r.
    pub spacing: f64,
    /// How a large swarm (more than [`EXACT_MAX`](crate::formation::EXACT_MAX) members) splits into subswarms
    /// (`formation.subswarm`, `formation.subswarm_min`); size 0 is one flat formation.
    pub subswarms: Split,
    pub target: DVec3,
    pub tolerance: f64,
    pub obstacles: Vec<Obstacle>,
    pub faults: Vec<FaultSpec>,
    /// How the leader finds its way (`[tracking] planner`); default [`PlannerKind::Auto`].
    pub planner: PlannerKind,
    /// The radio (`[comm]`); default perfect links.
    pub comm: Comm,
    /// Where it came from, for error messages.
    pub origin: String,
    /// The file's text, copied into a run's directory as `scenario.toml` (with the run's seed
    /// and algorithm in `metrics.json`) so that figures can draw its obstacles.
    pub source: String,
}

impl Scenario {
    /// Reads and validates a scenario file.
    pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ScenarioError {
            file: file.clone(),
            key: "(file)".into(),
            reason: format!("cannot read: {e}"),
        })?;
        Scenario::from_toml_str(&text, &file)
    }

    /// Parses and validates scenario text; `file` names it in errors.
    pub fn from_toml_str(text: &str, file: &str) -> Result<Scenario, ScenarioError> {
        let raw: RawScenario = toml::from_str(text).map_err(|e| ScenarioError {
            file: file.to_string(),
            key: key_at(text, e.span()),
            reason: e.message().trim().to_string(),
        })?;
        let mut scenario = validate(raw, &Check { file })?;
        scenario.source = text.to_string();
        // Drawing the spawn is part of validation: a box that cannot hold the swarm is an error.
        scenario.spawn_positions()?;
        Ok(scenario)
    }

    /// The same scenario with another seed (the spawn and random faults are redrawn).
    pub fn with_seed(mut self, seed: u64) -> Result<Scenario, ScenarioError> {
        self.seed = seed;
        self.spawn_positions()?;
        Ok(self)
    }

    /// The members' starting positions: as given, or drawn from the seed in the spawn box, at
    /// least [`SPAWN_SEPARATION`] body radii apart and two body radii clear of every obstacle.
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
                                });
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
                                    "cannot place member {k} of {} at least {separation} apart and clear of obstacles in this box{}",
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
