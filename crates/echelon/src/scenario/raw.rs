//! The raw layer: the file as written, one serde struct per table, unknown keys refused.

use serde::Deserialize;
use serde::de::{Deserializer, Error};

use super::Algorithm;
use crate::faults::{FaultKind, Lie};

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawScenario {
    pub(super) name: String,
    pub(super) seed: Option<u64>,
    pub(super) algorithm: Option<Algorithm>,
    #[serde(default)]
    pub(super) params: RawParams,
    pub(super) swarm: RawSwarm,
    #[serde(default)]
    pub(super) formation: RawFormation,
    pub(super) target: Option<RawTarget>,
    pub(super) mission: Option<super::mission::RawMission>,
    #[serde(default)]
    pub(super) geofence: Vec<super::geofence::RawGeofence>,
    #[serde(default)]
    pub(super) tracking: RawTracking,
    #[serde(default)]
    pub(super) comm: RawComm,
    #[serde(default)]
    pub(super) obstacles: Vec<RawObstacle>,
    #[serde(default)]
    pub(super) faults: Vec<RawFault>,
    #[serde(default)]
    pub(super) vehicle: RawVehicle,
    #[serde(default)]
    pub(super) environment: RawEnvironment,
    #[serde(default)]
    pub(super) flocking: super::flocking::RawFlocking,
    #[serde(default)]
    pub(super) plan: Vec<super::plan::RawPlan>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub(super) struct RawVehicle {
    pub(super) model: Option<RawModel>,
    pub(super) airframe: Option<String>,
    pub(super) inner_rate: Option<f64>,
    pub(super) max_speed: Option<f64>,
    pub(super) max_accel: Option<f64>,
    pub(super) leash: Option<f64>,
}

#[derive(Deserialize, Clone, Copy, PartialEq)]
#[serde(rename_all = "snake_case")]
pub(super) enum RawModel {
    Point,
    DoubleIntegrator,
    Quadrotor,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub(super) struct RawEnvironment {
    pub(super) wind: Option<Exactly<3>>,
    pub(super) turbulence: Option<RawTurbulence>,
    pub(super) turbulence_altitude: Option<f64>,
    pub(super) gps_sigma: Option<f64>,
    pub(super) gps_walk: Option<f64>,
}

/// A named intensity or W₂₀ in m/s.
#[derive(Deserialize)]
#[serde(
    untagged,
    expecting = "an intensity (\"none\", \"light\", \"moderate\", \"severe\") or W20 in m/s"
)]
pub(super) enum RawTurbulence {
    Named(String),
    Speed(f64),
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub(super) struct RawComm {
    pub(super) loss: Option<f64>,
    pub(super) burst_p: Option<f64>,
    pub(super) burst_r: Option<f64>,
    pub(super) burst_loss: Option<f64>,
    pub(super) delay: Option<u64>,
    pub(super) delay_jitter: Option<u64>,
    pub(super) noise: Option<f64>,
    #[serde(default)]
    pub(super) partition: Vec<RawPartition>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawPartition {
    pub(super) from: u64,
    pub(super) until: u64,
    pub(super) groups: Vec<Vec<usize>>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub(super) struct RawTracking {
    pub(super) planner: Option<RawPlanner>,
}

#[derive(Deserialize, Clone, Copy)]
#[serde(rename_all = "lowercase")]
pub(super) enum RawPlanner {
    Straight,
    Astar,
    Auto,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub(super) struct RawParams {
    pub(super) lambda: Option<f64>,
    pub(super) rho: Option<f64>,
    pub(super) c_r: Option<f64>,
    pub(super) mu: Option<f64>,
    pub(super) epsilon_r: Option<f64>,
    pub(super) error_threshold: Option<f64>,
    pub(super) adaptive_step: Option<bool>,
    pub(super) potential: Option<RawPotential>,
    pub(super) pull: Option<RawPull>,
    pub(super) pull_push: Option<RawPullPush>,
    pub(super) push_3d: Option<bool>,
    pub(super) altitude: Option<f64>,
    pub(super) uav_radius: Option<f64>,
    pub(super) comm_range: Option<f64>,
    pub(super) heartbeat_timeout: Option<u64>,
    pub(super) max_iterations: Option<u64>,
    pub(super) max_step: Option<f64>,
    pub(super) feedforward: Option<bool>,
    pub(super) stall_iterations: Option<u64>,
    pub(super) dt: Option<f64>,
    pub(super) recovery_hold: Option<u64>,
    pub(super) failsafe_hold: Option<u64>,
    pub(super) failsafe_descent: Option<f64>,
    pub(super) resilient: Option<bool>,
    pub(super) resilient_f: Option<u64>,
    pub(super) coordination: Option<RawCoordination>,
    pub(super) error_horizon: Option<u64>,
    pub(super) agreement_window: Option<u64>,
}

#[derive(Deserialize, Clone, Copy)]
#[serde(rename_all = "lowercase")]
pub(super) enum RawCoordination {
    Centralised,
    Distributed,
}

#[derive(Deserialize, Clone, Copy)]
#[serde(rename_all = "snake_case")]
pub(super) enum RawPull {
    Saturated,
    PerTerm,
    UnitSum,
}

#[derive(Deserialize, Clone, Copy)]
#[serde(rename_all = "snake_case")]
pub(super) enum RawPullPush {
    Both,
    Switch,
}

#[derive(Deserialize, Clone, Copy)]
#[serde(rename_all = "lowercase")]
pub(super) enum RawPotential {
    Newton,
    Paper,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawSwarm {
    pub(super) count: u64,
    pub(super) spawn: Option<RawSpawn>,
    pub(super) positions: Option<Vec<Exactly<3>>>,
    pub(super) leader: Option<u64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawSpawn {
    pub(super) kind: RawSpawnKind,
    pub(super) min: Exactly<3>,
    pub(super) max: Exactly<3>,
}

#[derive(Deserialize)]
#[serde(rename_all = "snake_case")]
pub(super) enum RawSpawnKind {
    RandomBox,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub(super) struct RawFormation {
    pub(super) shape: Option<RawShape>,
    pub(super) spacing: Option<f64>,
    pub(super) offsets: Option<Vec<Exactly<2>>>,
    pub(super) rows: Option<u64>,
    pub(super) subswarm: Option<u64>,
    pub(super) subswarm_min: Option<u64>,
    #[serde(rename = "yield")]
    pub(super) yields: Option<bool>,
    pub(super) four: Option<RawFour>,
}

#[derive(Deserialize, Clone, Copy, PartialEq)]
pub(super) enum RawFour {
    #[serde(rename = "square")]
    Square,
    #[serde(rename = "centred-triangle")]
    CentredTriangle,
}

#[derive(Deserialize, Clone, Copy, PartialEq)]
#[serde(rename_all = "lowercase")]
pub(super) enum RawShape {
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
pub(super) struct RawTarget {
    pub(super) position: Exactly<3>,
    pub(super) tolerance: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawObstacle {
    pub(super) kind: RawObstacleKind,
    pub(super) center: Option<Exactly<3>>,
    pub(super) radius: Option<f64>,
    pub(super) base: Option<Exactly<2>>,
    pub(super) height: Option<f64>,
    pub(super) min: Option<Exactly<3>>,
    pub(super) max: Option<Exactly<3>>,
}

#[derive(Deserialize, Clone, Copy)]
#[serde(rename_all = "lowercase")]
pub(super) enum RawObstacleKind {
    Sphere,
    Cylinder,
    Box,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawFault {
    pub(super) at: Option<u64>,
    pub(super) uav: Option<u64>,
    pub(super) kind: Option<FaultKindRaw>,
    /// Byzantine only: how it lies (default "pull").
    pub(super) lie: Option<RawLie>,
    pub(super) random: Option<RawRandomFault>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawRandomFault {
    pub(super) count: u64,
    pub(super) kind: FaultKindRaw,
    pub(super) lie: Option<RawLie>,
    pub(super) window: Exactly<2, u64>,
}

#[derive(Deserialize, Clone, Copy)]
#[serde(rename_all = "snake_case")]
pub(super) enum FaultKindRaw {
    Crash,
    CommLoss,
    Byzantine,
    MotorLoss,
}

#[derive(Deserialize, Clone, Copy)]
#[serde(rename_all = "snake_case")]
pub(super) enum RawLie {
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

pub(super) fn fault_kind(k: FaultKindRaw, lie: Option<RawLie>) -> FaultKind {
    match k {
        FaultKindRaw::Crash => FaultKind::Crash,
        FaultKindRaw::CommLoss => FaultKind::CommLoss,
        FaultKindRaw::Byzantine => FaultKind::Byzantine(lie.map_or(Lie::Pull, Lie::from)),
        FaultKindRaw::MotorLoss => FaultKind::MotorLoss,
    }
}

/// N numbers, exactly: serde's own fixed array takes the first N of a longer list and drops
/// the rest without a word (a cylinder's `base = [x, y, z]` lost its z).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Exactly<const N: usize, T = f64>(pub [T; N]);

impl<'de, const N: usize, T: Deserialize<'de> + Copy> Deserialize<'de> for Exactly<N, T> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let v = Vec::<T>::deserialize(d)?;
        let expected = format!("{N} numbers");
        let a = <[T; N]>::try_from(v.as_slice())
            .map_err(|_| D::Error::invalid_length(v.len(), &expected.as_str()))?;
        Ok(Exactly(a))
    }
}

impl<const N: usize> Default for Exactly<N> {
    fn default() -> Self {
        Exactly([0.0; N])
    }
}

impl<const N: usize> From<Exactly<N>> for [f64; N] {
    fn from(e: Exactly<N>) -> [f64; N] {
        e.0
    }
}
