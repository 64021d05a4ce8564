//! Scenario files (SPEC 5): a raw layer that mirrors the TOML exactly, then a validated layer.
//!
//! Every rejection names the file, the key and the reason. Nothing is simulated from a
//! half-valid file: [`Scenario::from_toml_str`] either returns a scenario that runs or an error.

use std::collections::HashMap;
use std::fmt;
use std::path::Path;

use glam::{DVec2, DVec3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;

use crate::faults::{Fault, FaultKind, FaultSpec, Lie};
use crate::formation::{EXACT_MAX, ShapeKind, Split};
use crate::params::{Params, PotentialKind};
use crate::planner::PlannerKind;
use crate::radio::{Comm, Partition};
use crate::spatial::ObstacleIndex;
use crate::world::Obstacle;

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
    /// How a large swarm (more than [`EXACT_MAX`] members) splits into subswarms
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

// ---- raw layer: the file as written -------------------------------------------------------

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    name: String,
    seed: Option<u64>,
    algorithm: Option<Algorithm>,
    #[serde(default)]
    params: RawParams,
    swarm: RawSwarm,
    #[serde(default)]
    formation: RawFormation,
    target: RawTarget,
    #[serde(default)]
    tracking: RawTracking,
    #[serde(default)]
    comm: RawComm,
    #[serde(default)]
    obstacles: Vec<RawObstacle>,
    #[serde(default)]
    faults: Vec<RawFault>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawComm {
    loss: Option<f64>,
    burst_p: Option<f64>,
    burst_r: Option<f64>,
    burst_loss: Option<f64>,
    delay: Option<u64>,
    delay_jitter: Option<u64>,
    noise: Option<f64>,
    #[serde(default)]
    partition: Vec<RawPartition>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPartition {
    from: u64,
    until: u64,
    groups: Vec<Vec<usize>>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawTracking {
    planner: Option<RawPlanner>,
}

#[derive(Deserialize, Clone, Copy)]
#[serde(rename_all = "lowercase")]
enum RawPlanner {
    Straight,
    Astar,
    Auto,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawParams {
    lambda: Option<f64>,
    rho: Option<f64>,
    c_r: Option<f64>,
    mu: Option<f64>,
    epsilon_r: Option<f64>,
    error_threshold: Option<f64>,
    adaptive_step: Option<bool>,
    potential: Option<RawPotential>,
    altitude: Option<f64>,
    uav_radius: Option<f64>,
    comm_range: Option<f64>,
    heartbeat_timeout: Option<u64>,
    max_iterations: Option<u64>,
    max_step: Option<f64>,
    feedforward: Option<bool>,
    stall_iterations: Option<u64>,
    dt: Option<f64>,
    failsafe_hold: Option<u64>,
    failsafe_descent: Option<f64>,
    resilient: Option<bool>,
    resilient_f: Option<u64>,
}

#[derive(Deserialize, Clone, Copy)]
#[serde(rename_all = "lowercase")]
enum RawPotential {
    Newton,
    Paper,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSwarm {
    count: u64,
    spawn: Option<RawSpawn>,
    positions: Option<Vec<[f64; 3]>>,
    leader: Option<u64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSpawn {
    kind: RawSpawnKind,
    min: [f64; 3],
    max: [f64; 3],
}

#[derive(Deserialize)]
#[serde(rename_all = "snake_case")]
enum RawSpawnKind {
    RandomBox,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawFormation {
    shape: Option<RawShape>,
    spacing: Option<f64>,
    offsets: Option<Vec<[f64; 2]>>,
    rows: Option<u64>,
    subswarm: Option<u64>,
    subswarm_min: Option<u64>,
}

#[derive(Deserialize, Clone, Copy, PartialEq)]
#[serde(rename_all = "lowercase")]
enum RawShape {
    Auto,
    Polygon,
    Line,
    Wedge,
    Grid,
    Rows,
    Rings,
    Filled,
    Custom,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTarget {
    position: [f64; 3],
    tolerance: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawObstacle {
    kind: RawObstacleKind,
    center: Option<[f64; 3]>,
    radius: Option<f64>,
    base: Option<[f64; 2]>,
    height: Option<f64>,
    min: Option<[f64; 3]>,
    max: Option<[f64; 3]>,
}

#[derive(Deserialize, Clone, Copy)]
#[serde(rename_all = "lowercase")]
enum RawObstacleKind {
    Sphere,
    Cylinder,
    Box,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFault {
    at: Option<u64>,
    uav: Option<u64>,
    kind: Option<FaultKindRaw>,
    /// Byzantine only: how it lies (default "pull").
    lie: Option<RawLie>,
    random: Option<RawRandomFault>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRandomFault {
    count: u64,
    kind: FaultKindRaw,
    lie: Option<RawLie>,
    window: [u64; 2],
}

#[derive(Deserialize, Clone, Copy)]
#[serde(rename_all = "snake_case")]
enum FaultKindRaw {
    Crash,
    CommLoss,
    Byzantine,
}

#[derive(Deserialize, Clone, Copy)]
#[serde(rename_all = "snake_case")]
enum RawLie {
    Offset,
    Random,
    Pull,
}

impl From<RawLie> for Lie {
    fn from(l: RawLie) -> Self {
        match l {
            RawLie::Offset => Lie::Offset,
            RawLie::Random => Lie::Random,
            RawLie::Pull => Lie::Pull,
        }
    }
}

fn fault_kind(k: FaultKindRaw, lie: Option<RawLie>) -> FaultKind {
    match k {
        FaultKindRaw::Crash => FaultKind::Crash,
        FaultKindRaw::CommLoss => FaultKind::CommLoss,
        FaultKindRaw::Byzantine => FaultKind::Byzantine(lie.map_or(Lie::Pull, Lie::from)),
    }
}

// ---- validation ---------------------------------------------------------------------------

/// Collects the context for error messages while validating.
struct Check<'a> {
    file: &'a str,
}

impl Check<'_> {
    fn fail<T>(
        &self,
        key: impl Into<String>,
        reason: impl Into<String>,
    ) -> Result<T, ScenarioError> {
        Err(ScenarioError {
            file: self.file.to_string(),
            key: key.into(),
            reason: reason.into(),
        })
    }

    fn finite(&self, key: &str, v: f64) -> Result<f64, ScenarioError> {
        if v.is_finite() {
            Ok(v)
        } else {
            self.fail(key, format!("must be a finite number, got {v}"))
        }
    }

    fn positive(&self, key: &str, v: f64) -> Result<f64, ScenarioError> {
        let v = self.finite(key, v)?;
        if v > 0.0 {
            Ok(v)
        } else {
            self.fail(key, format!("must be positive, got {v}"))
        }
    }

    fn vec3(&self, key: &str, v: [f64; 3]) -> Result<DVec3, ScenarioError> {
        for (k, x) in v.iter().enumerate() {
            self.finite(&format!("{key}[{k}]"), *x)?;
        }
        Ok(DVec3::from_array(v))
    }

    fn vec2(&self, key: &str, v: [f64; 2]) -> Result<DVec2, ScenarioError> {
        for (k, x) in v.iter().enumerate() {
            self.finite(&format!("{key}[{k}]"), *x)?;
        }
        Ok(DVec2::from_array(v))
    }

    fn at_least_one(&self, key: &str, v: u64) -> Result<u64, ScenarioError> {
        if v >= 1 {
            Ok(v)
        } else {
            self.fail(key, "must be at least 1")
        }
    }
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

/// The dotted key at a parse error's position: the table header above it and the key on its line.
fn key_at(text: &str, span: Option<std::ops::Range<usize>>) -> String {
    let Some(span) = span else {
        return "(document)".into();
    };
    let before = &text[..span.start.min(text.len())];
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let line_end = text[line_start..]
        .find('\n')
        .map_or(text.len(), |i| line_start + i);
    let line = &text[line_start..line_end];
    let headers: Vec<&str> = before[..line_start]
        .lines()
        .map(str::trim)
        .filter(|l| l.starts_with('['))
        .collect();
    // `[[faults]]` is an array of tables: name the entry, `faults[k]`.
    let table = headers.last().map(|h| {
        let name = h.trim_matches(|c| c == '[' || c == ']').trim();
        if h.starts_with("[[") {
            format!("{name}[{}]", headers.iter().filter(|g| *g == h).count() - 1)
        } else {
            name.to_string()
        }
    });
    let key = line
        .split_once('=')
        .map(|(k, _)| k.trim().to_string())
        .filter(|k| !k.is_empty());
    // A line with no key to name (a syntax error, say) is named by its number.
    let number = before.matches('\n').count() + 1;
    match (table, key) {
        (Some(t), Some(k)) => format!("{t}.{k}"),
        (None, Some(k)) => k,
        (Some(t), None) => format!("{t} (line {number})"),
        (None, None) => format!("line {number}"),
    }
}

fn validate(raw: RawScenario, c: &Check) -> Result<Scenario, ScenarioError> {
    if raw.name.trim().is_empty() {
        return c.fail("name", "must not be empty");
    }
    let params = validate_params(&raw.params, c)?;

    let mut obstacles = Vec::with_capacity(raw.obstacles.len());
    for (k, o) in raw.obstacles.iter().enumerate() {
        obstacles.push(validate_obstacle(o, &format!("obstacles[{k}]"), c)?);
    }

    let count = c.at_least_one("swarm.count", raw.swarm.count)? as usize;
    if count > MAX_COUNT {
        return c.fail(
            "swarm.count",
            format!("{count} members: at most {MAX_COUNT} are supported"),
        );
    }
    let spawn = match (&raw.swarm.spawn, &raw.swarm.positions) {
        (Some(_), Some(_)) => return c.fail("swarm", "give either spawn or positions, not both"),
        (None, None) => return c.fail("swarm", "needs spawn or positions"),
        (Some(s), None) => {
            let min = c.vec3("swarm.spawn.min", s.min)?;
            let max = c.vec3("swarm.spawn.max", s.max)?;
            if !min.cmple(max).all() {
                return c.fail("swarm.spawn", "min must not exceed max on any axis");
            }
            match s.kind {
                RawSpawnKind::RandomBox => Spawn::RandomBox { min, max },
            }
        }
        (None, Some(list)) => {
            if list.len() != count {
                return c.fail(
                    "swarm.positions",
                    format!("has {} positions for count = {count}", list.len()),
                );
            }
            let mut pts = Vec::with_capacity(count);
            for (k, p) in list.iter().enumerate() {
                let key = format!("swarm.positions[{k}]");
                let p = c.vec3(&key, *p)?;
                if let Some(i) = obstacles
                    .iter()
                    .position(|o| o.signed_distance(p) < params.uav_radius)
                {
                    return c.fail(
                        key,
                        format!("is inside obstacles[{i}] (or within a body radius of it)"),
                    );
                }
                if let Some(j) = pts
                    .iter()
                    .position(|q: &DVec3| (p - *q).length() < 2.0 * params.uav_radius)
                {
                    return c.fail(
                        key,
                        format!("collides with swarm.positions[{j}] at the start"),
                    );
                }
                pts.push(p);
            }
            Spawn::Positions(pts)
        }
    };
    let leader = match raw.swarm.leader {
        Some(l) if l as usize >= count => {
            return c.fail(
                "swarm.leader",
                format!("names UAV {l}, but there are {count} (0-based)"),
            );
        }
        l => l.map(|l| l as usize),
    };

    let spacing = match raw.formation.spacing {
        Some(s) if c.positive("formation.spacing", s)? <= 2.0 * params.uav_radius => {
            return c.fail(
                "formation.spacing",
                format!(
                    "{s} would put neighbours inside each other (two body radii are {})",
                    2.0 * params.uav_radius
                ),
            );
        }
        Some(s) => s,
        None => params.epsilon_r,
    };
    let shape = match (
        raw.formation.shape.unwrap_or(RawShape::Auto),
        &raw.formation.offsets,
    ) {
        (RawShape::Custom, None) => {
            return c.fail("formation.offsets", "required for shape = \"custom\"");
        }
        (RawShape::Custom, Some(list)) => {
            if list.len() != count {
                return c.fail(
                    "formation.offsets",
                    format!("has {} offsets for count = {count}", list.len()),
                );
            }
            let mut offsets: Vec<DVec2> = Vec::with_capacity(list.len());
            // Offsets so far by cell of side 2 body radii: a clash is with one of the 9 around.
            let side = 2.0 * params.uav_radius;
            let cell = |o: DVec2| ((o.x / side).floor() as i64, (o.y / side).floor() as i64);
            let mut seen: HashMap<(i64, i64), Vec<usize>> = HashMap::new();
            for (k, o) in list.iter().enumerate() {
                let key = format!("formation.offsets[{k}]");
                let o = c.vec2(&key, *o)?;
                let (cx, cy) = cell(o);
                let clash = (-1..=1)
                    .flat_map(|dx| (-1..=1).map(move |dy| (cx + dx, cy + dy)))
                    .filter_map(|at| seen.get(&at))
                    .flatten()
                    .copied()
                    .filter(|&j| (o - offsets[j]).length() < side)
                    .min();
                if let Some(j) = clash {
                    return c.fail(
                        key,
                        format!("puts two members in one place with formation.offsets[{j}]"),
                    );
                }
                seen.entry(cell(o)).or_default().push(k);
                offsets.push(o);
            }
            ShapeKind::Custom(offsets)
        }
        (_, Some(_)) => return c.fail("formation.offsets", "only for shape = \"custom\""),
        (RawShape::Rows, None) => match raw.formation.rows {
            Some(r) if r >= 1 => ShapeKind::Rows(r as usize),
            Some(_) => return c.fail("formation.rows", "must be at least 1"),
            None => return c.fail("formation.rows", "required for shape = \"rows\""),
        },
        (RawShape::Auto, None) => ShapeKind::Auto,
        (RawShape::Polygon, None) => ShapeKind::Polygon,
        (RawShape::Line, None) => ShapeKind::Line,
        (RawShape::Wedge, None) => ShapeKind::Wedge,
        (RawShape::Grid, None) => ShapeKind::Grid,
        (RawShape::Rings, None) => ShapeKind::Rings,
        (RawShape::Filled, None) => ShapeKind::Filled,
    };

    if raw.formation.rows.is_some() && !matches!(shape, ShapeKind::Rows(_)) {
        return c.fail("formation.rows", "only for shape = \"rows\"");
    }
    let algorithm = raw.algorithm.unwrap_or(Algorithm::Vlt);
    let subswarms = match (raw.formation.subswarm, algorithm) {
        (Some(m), _) if m == 1 || m > EXACT_MAX as u64 => {
            return c.fail(
                "formation.subswarm",
                format!("{m}: must be 0 (one flat formation) or 2 to {EXACT_MAX}"),
            );
        }
        (Some(m), Algorithm::Lt) if m > 0 => {
            return c.fail(
                "formation.subswarm",
                "only for algorithm = \"vlt\" (a subswarm follows a virtual leader)",
            );
        }
        (Some(m), _) => m as usize,
        (None, Algorithm::Lt) => 0,
        (None, Algorithm::Vlt) => DEFAULT_SUBSWARM,
    };
    let subswarm_min = match raw.formation.subswarm_min {
        Some(k) if k == 0 || k as usize > subswarms.max(1) => {
            return c.fail(
                "formation.subswarm_min",
                format!("{k}: must be 1 to formation.subswarm ({subswarms})"),
            );
        }
        Some(k) => k as usize,
        None => (subswarms / 4).max(1),
    };

    let target = c.vec3("target.position", raw.target.position)?;
    if let Some(i) = obstacles
        .iter()
        .position(|o| o.signed_distance(target) <= params.uav_radius)
    {
        return c.fail(
            "target.position",
            format!("is inside obstacles[{i}] (or within a body radius of it)"),
        );
    }
    let tolerance = c.positive("target.tolerance", raw.target.tolerance.unwrap_or(0.1))?;

    let mut faults = Vec::with_capacity(raw.faults.len());
    let mut named: Vec<usize> = Vec::new();
    let mut drawn = 0usize;
    for (k, f) in raw.faults.iter().enumerate() {
        let key = format!("faults[{k}]");
        let lie_without_byzantine = f.lie.is_some()
            && !matches!(f.kind, Some(FaultKindRaw::Byzantine))
            || f.random
                .as_ref()
                .is_some_and(|r| r.lie.is_some() && !matches!(r.kind, FaultKindRaw::Byzantine));
        if lie_without_byzantine {
            return c.fail(format!("{key}.lie"), "only for kind = \"byzantine\"");
        }
        let spec = match (f.at, f.uav, f.kind, &f.random) {
            (None, None, None, Some(r)) => {
                let n = c.at_least_one(&format!("{key}.random.count"), r.count)? as usize;
                if r.window[0] > r.window[1] || r.window[0] == 0 {
                    return c.fail(
                        format!("{key}.random.window"),
                        "must be [from, to] with 1 ≤ from ≤ to",
                    );
                }
                drawn += n;
                FaultSpec::Random {
                    count: n,
                    kind: fault_kind(r.kind, r.lie),
                    window: (r.window[0], r.window[1]),
                }
            }
            (Some(at), Some(uav), Some(kind), None) => {
                let uav = uav as usize;
                if uav >= count {
                    return c.fail(
                        format!("{key}.uav"),
                        format!("names UAV {uav}, but there are {count} (0-based)"),
                    );
                }
                if named.contains(&uav) {
                    return c.fail(
                        format!("{key}.uav"),
                        format!("UAV {uav} already has a fault"),
                    );
                }
                named.push(uav);
                FaultSpec::At(Fault {
                    at: c.at_least_one(&format!("{key}.at"), at)?,
                    uav,
                    kind: fault_kind(kind, f.lie),
                })
            }
            (_, _, _, Some(_)) => {
                return c.fail(key, "a random fault takes no at, uav or kind beside random");
            }
            _ => {
                return c.fail(
                    key,
                    "needs at, uav and kind (or random = { count, kind, window })",
                );
            }
        };
        faults.push(spec);
    }
    if named.len() + drawn > count {
        return c.fail(
            "faults",
            format!(
                "{} faults for {count} UAVs: each UAV fails at most once",
                named.len() + drawn
            ),
        );
    }

    Ok(Scenario {
        name: raw.name,
        seed: raw.seed.unwrap_or(0),
        algorithm,
        params,
        count,
        spawn,
        leader,
        shape,
        spacing,
        subswarms: Split {
            size: subswarms,
            min: subswarm_min,
        },
        target,
        tolerance,
        obstacles,
        faults,
        comm: validate_comm(&raw.comm, count, c)?,
        planner: match raw.tracking.planner {
            Some(RawPlanner::Straight) => PlannerKind::Straight,
            Some(RawPlanner::Astar) => PlannerKind::Astar,
            None | Some(RawPlanner::Auto) => PlannerKind::Auto,
        },
        origin: c.file.to_string(),
        source: String::new(),
    })
}

fn validate_comm(r: &RawComm, count: usize, c: &Check) -> Result<Comm, ScenarioError> {
    let probability = |key: &str, v: Option<f64>| match v {
        Some(v) if !(0.0..=1.0).contains(&v) => c.fail(
            format!("comm.{key}"),
            format!("is a probability, from 0 to 1, got {v}"),
        ),
        Some(v) => Ok(v),
        None => Ok(0.0),
    };
    let comm = Comm {
        loss: probability("loss", r.loss)?,
        burst_p: probability("burst_p", r.burst_p)?,
        burst_r: probability("burst_r", r.burst_r)?,
        burst_loss: probability("burst_loss", r.burst_loss)?,
        delay: r.delay.unwrap_or(0),
        delay_jitter: r.delay_jitter.unwrap_or(0),
        noise: match r.noise {
            Some(v) if !(v.is_finite() && v >= 0.0) => {
                return c.fail(
                    "comm.noise",
                    format!("must be a finite standard deviation ≥ 0, got {v}"),
                );
            }
            Some(v) => v,
            None => 0.0,
        },
        partitions: r
            .partition
            .iter()
            .enumerate()
            .map(|(k, p)| validate_partition(p, k, count, c))
            .collect::<Result<_, _>>()?,
    };
    if comm.burst_p > 0.0 && comm.burst_r == 0.0 {
        return c.fail(
            "comm.burst_r",
            "must be positive with burst_p: a link that turns bad would stay bad for ever",
        );
    }
    if comm.delay + comm.delay_jitter > 1000 {
        return c.fail("comm.delay", "delay + delay_jitter above 1000 iterations");
    }
    if !comm.is_perfect() && count > LOSSY_MAX {
        // Each receiver keeps a mailbox per sender and each link draws its loss every
        // iteration: n² of each. Ten thousand members would need 10⁸ mailboxes.
        return c.fail(
            "comm",
            format!(
                "an imperfect radio models every pair of members: at most {LOSSY_MAX} members \
                 with loss, delay, noise or partitions, not {count}"
            ),
        );
    }
    Ok(comm)
}

fn validate_partition(
    p: &RawPartition,
    k: usize,
    count: usize,
    c: &Check,
) -> Result<Partition, ScenarioError> {
    let key = |name: &str| format!("comm.partition[{k}].{name}");
    if p.until <= p.from {
        return c.fail(
            key("until"),
            format!("must be after from ({}), got {}", p.from, p.until),
        );
    }
    if p.groups.is_empty() || p.groups.iter().any(Vec::is_empty) {
        return c.fail(
            key("groups"),
            "needs at least one group, none of them empty",
        );
    }
    let mut seen = vec![false; count];
    for &m in p.groups.iter().flatten() {
        if m >= count {
            return c.fail(
                key("groups"),
                format!("member {m} does not exist (swarm.count = {count})"),
            );
        }
        if std::mem::replace(&mut seen[m], true) {
            return c.fail(key("groups"), format!("member {m} is in two groups"));
        }
    }
    Ok(Partition {
        from: p.from,
        until: p.until,
        groups: p.groups.clone(),
    })
}

fn validate_params(r: &RawParams, c: &Check) -> Result<Params, ScenarioError> {
    let d = Params::default();
    let pos = |key: &str, v: Option<f64>, default: f64| match v {
        Some(v) => c.positive(&format!("params.{key}"), v),
        None => Ok(default),
    };
    let count = |key: &str, v: Option<u64>, default: u64| match v {
        Some(v) => c.at_least_one(&format!("params.{key}"), v),
        None => Ok(default),
    };
    let lambda = pos("lambda", r.lambda, d.lambda)?;
    let error_threshold = pos("error_threshold", r.error_threshold, d.error_threshold)?;
    if error_threshold >= 1.0 {
        return c.fail(
            "params.error_threshold",
            "is a fraction and must be below 1 (0.02 is 2 %)",
        );
    }
    let comm_range = match r.comm_range {
        Some(v) if v.is_nan() || v <= 0.0 => {
            return c.fail(
                "params.comm_range",
                format!("must be positive (inf for unlimited), got {v}"),
            );
        }
        Some(v) => v,
        None => d.comm_range,
    };
    let altitude = pos("altitude", r.altitude, d.altitude)?;
    let uav_radius = pos("uav_radius", r.uav_radius, d.uav_radius)?;
    if altitude <= 2.0 * uav_radius {
        return c.fail(
            "params.altitude",
            format!(
                "must be above two body radii ({}), got {altitude}",
                2.0 * uav_radius
            ),
        );
    }
    Ok(Params {
        lambda,
        rho: pos("rho", r.rho, d.rho)?,
        c_r: pos("c_r", r.c_r, d.c_r)?,
        mu: pos("mu", r.mu, d.mu)?,
        epsilon_r: pos("epsilon_r", r.epsilon_r, d.epsilon_r)?,
        error_threshold,
        adaptive_step: r.adaptive_step.unwrap_or(d.adaptive_step),
        potential: match r.potential {
            None | Some(RawPotential::Newton) => PotentialKind::Newton,
            Some(RawPotential::Paper) => PotentialKind::Paper,
        },
        altitude,
        uav_radius,
        comm_range,
        heartbeat_timeout: count(
            "heartbeat_timeout",
            r.heartbeat_timeout,
            d.heartbeat_timeout,
        )?,
        max_iterations: count("max_iterations", r.max_iterations, d.max_iterations)?,
        max_step: pos("max_step", r.max_step, 3.0 * lambda)?,
        feedforward: r.feedforward.unwrap_or(d.feedforward),
        stall_iterations: count("stall_iterations", r.stall_iterations, d.stall_iterations)?,
        dt: pos("dt", r.dt, d.dt)?,
        failsafe_hold: r.failsafe_hold.unwrap_or(d.failsafe_hold),
        failsafe_descent: pos("failsafe_descent", r.failsafe_descent, d.failsafe_descent)?,
        resilient: r.resilient.unwrap_or(d.resilient),
        resilient_f: r.resilient_f.unwrap_or(d.resilient_f),
    })
}

fn validate_obstacle(o: &RawObstacle, key: &str, c: &Check) -> Result<Obstacle, ScenarioError> {
    let need = |field: &str, v: Option<f64>, kind: &str| match v {
        Some(v) => c.positive(&format!("{key}.{field}"), v),
        None => c.fail(format!("{key}.{field}"), format!("missing for a {kind}")),
    };
    let refuse = |fields: &[(&str, bool)], kind: &str| -> Result<(), ScenarioError> {
        match fields.iter().find(|(_, present)| *present) {
            Some((f, _)) => c.fail(format!("{key}.{f}"), format!("is not a key of a {kind}")),
            None => Ok(()),
        }
    };
    match o.kind {
        RawObstacleKind::Sphere => {
            refuse(
                &[
                    ("base", o.base.is_some()),
                    ("height", o.height.is_some()),
                    ("min", o.min.is_some()),
                    ("max", o.max.is_some()),
                ],
                "sphere",
            )?;
            let Some(center) = o.center else {
                return c.fail(format!("{key}.center"), "missing for a sphere");
            };
            Ok(Obstacle::Sphere {
                center: c.vec3(&format!("{key}.center"), center)?,
                radius: need("radius", o.radius, "sphere")?,
            })
        }
        RawObstacleKind::Cylinder => {
            refuse(
                &[
                    ("center", o.center.is_some()),
                    ("min", o.min.is_some()),
                    ("max", o.max.is_some()),
                ],
                "cylinder",
            )?;
            let Some(base) = o.base else {
                return c.fail(format!("{key}.base"), "missing for a cylinder");
            };
            Ok(Obstacle::Cylinder {
                base: c.vec2(&format!("{key}.base"), base)?,
                radius: need("radius", o.radius, "cylinder")?,
                height: need("height", o.height, "cylinder")?,
            })
        }
        RawObstacleKind::Box => {
            refuse(
                &[
                    ("center", o.center.is_some()),
                    ("radius", o.radius.is_some()),
                    ("base", o.base.is_some()),
                    ("height", o.height.is_some()),
                ],
                "box",
            )?;
            let (Some(min), Some(max)) = (o.min, o.max) else {
                return c.fail(key, "a box needs min and max");
            };
            let (min, max) = (
                c.vec3(&format!("{key}.min"), min)?,
                c.vec3(&format!("{key}.max"), max)?,
            );
            if !min.cmplt(max).all() {
                return c.fail(
                    format!("{key}.max"),
                    "must exceed min on every axis (a box needs a positive size)",
                );
            }
            Ok(Obstacle::Box { min, max })
        }
    }
}
