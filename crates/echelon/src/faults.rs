//! Faults and the failsafe (SPEC 4.6): crash, comm loss, Byzantine lies and motor loss, at
//! given iterations or drawn from the scenario seed; what a comm-lost member does; the
//! per-fault report.

use glam::DVec3;
use rand::seq::SliceRandom;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::params::Params;
use crate::world::Obstacle;

/// What goes wrong with a UAV (SPEC 4.6).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FaultKind {
    /// The UAV is gone: removed from sensing and communication.
    Crash,
    /// The UAV neither sends nor receives; it flies the failsafe and is still a body.
    CommLoss,
    /// The UAV flies normally but broadcasts false states.
    Byzantine(Lie),
    /// A quadrotor's rotor 0 stops: the vehicle flies on (and says so) until its physics take
    /// it out of its envelope, which is then a crash.
    MotorLoss,
    /// Not a scenario fault: the UAV's own state went non-finite or absurd (a step far beyond
    /// what the controller can command), so the swarm takes it out as if it had crashed.
    Quarantine,
}

/// How a Byzantine member lies about its state.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Lie {
    /// A constant offset: ε_r sideways and 2 units down.
    Offset,
    /// Uniform noise of ±ε_r on every axis, new every iteration.
    Random,
    /// Adversarial: its true x–y, but always at z = 0, pulling the altitude consensus down.
    Pull,
}

impl FaultKind {
    /// The word in the files (`crash`, `comm_loss`, `byzantine_offset`, …).
    pub fn as_str(self) -> &'static str {
        match self {
            FaultKind::Crash => "crash",
            FaultKind::CommLoss => "comm_loss",
            FaultKind::Byzantine(Lie::Offset) => "byzantine_offset",
            FaultKind::Byzantine(Lie::Random) => "byzantine_random",
            FaultKind::Byzantine(Lie::Pull) => "byzantine_pull",
            FaultKind::MotorLoss => "motor_loss",
            FaultKind::Quarantine => "quarantine",
        }
    }
}

impl Serialize for FaultKind {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.as_str())
    }
}

/// A fault at a fixed iteration (step `at` is the first one the UAV is down in).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Fault {
    /// The first iteration the UAV is down in.
    pub at: u64,
    /// The UAV, 0-based.
    pub uav: usize,
    /// What goes wrong.
    pub kind: FaultKind,
}

/// A scenario's fault entry: fixed, or `count` faults drawn from the seed.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum FaultSpec {
    /// A fault as written.
    At(Fault),
    /// `count` faults of `kind` at members and iterations drawn from the seed.
    Random {
        /// How many.
        count: usize,
        /// Of what kind.
        kind: FaultKind,
        /// Inclusive range of iterations.
        window: (u64, u64),
    },
}

/// The concrete fault schedule: fixed faults as given, random ones drawn (deterministically from
/// `seed`) over members that no other entry names, each UAV failing at most once. Sorted by
/// iteration, then UAV. The validator has checked that enough members are left to draw from.
pub fn schedule(specs: &[FaultSpec], members: usize, seed: u64) -> Vec<Fault> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xFA17_5EED_0000_0001);
    let mut faults: Vec<Fault> = specs
        .iter()
        .filter_map(|s| match s {
            FaultSpec::At(f) => Some(*f),
            FaultSpec::Random { .. } => None,
        })
        .collect();
    let mut free: Vec<usize> = (0..members)
        .filter(|m| faults.iter().all(|f| f.uav != *m))
        .collect();
    for spec in specs {
        if let FaultSpec::Random {
            count,
            kind,
            window,
        } = *spec
        {
            free.shuffle(&mut rng);
            for uav in free.drain(..count.min(free.len())) {
                let at = rng.random_range(window.0..=window.1);
                faults.push(Fault { at, uav, kind });
            }
            free.sort_unstable();
        }
    }
    faults.sort_by_key(|f| (f.at, f.uav));
    faults
}

/// What happened to one fault, as reported in `metrics.json` (iterations; `null` if never).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FaultReport {
    /// When it struck.
    pub iteration: u64,
    /// The UAV.
    pub uav: usize,
    /// What it was.
    pub kind: FaultKind,
    /// When the survivors declared it lost (after `heartbeat_timeout` silent iterations).
    pub detected: Option<u64>,
    /// When the survivors took the new shape and slots.
    pub reformed: Option<u64>,
    /// The first iteration, from re-formation on, from which the formation error holds under
    /// the threshold for `params.recovery_hold` rows (for a comm loss, with no active member
    /// having the lost one within ε_r); see `mission::log`.
    pub recovered: Option<u64>,
    /// In subswarms, a loss repaired in one: that subswarm (absent otherwise).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub subswarm: Option<usize>,
    /// In subswarms: the first iteration from the repair on with that subswarm's own E under
    /// the threshold (see [`crate::metrics::scale`]); absent without a repair in a subswarm.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub subswarm_recovered: Option<u64>,
}

/// The failsafe of a comm-lost member (SPEC 4.6): hover for `failsafe_hold` iterations, then
/// descend by `failsafe_descent` per iteration, stopping two body radii above the ground or
/// above whatever obstacle is below. It still senses: while another UAV is right beneath it
/// (within ε_r, less than 4 body radii aside, and nearer after the step) it hovers rather than
/// descend onto it. A UAV level with it, a hair lower, is not beneath: the step takes it away
/// (it had hovered 900 rows over an active member 8 µm lower and 0.58 aside, each holding the
/// other).
pub fn failsafe_step(
    position: DVec3,
    lost_for: u64,
    params: &Params,
    obstacles: &[Obstacle],
    others: impl IntoIterator<Item = DVec3>,
) -> DVec3 {
    if lost_for < params.failsafe_hold {
        return DVec3::ZERO;
    }
    let floor = params.flight_floor();
    let down = params.failsafe_descent.min(position.z - floor).max(0.0);
    let next = position - DVec3::Z * down;
    let beneath = |q: DVec3| {
        q.z < position.z
            && (q - position).truncate().length() < 4.0 * params.uav_radius
            && (q - next).length() < (q - position).length()
    };
    if others
        .into_iter()
        .any(|q| (q - position).length() <= params.epsilon_r && beneath(q))
    {
        return DVec3::ZERO;
    }
    let clear = obstacles.iter().all(|o| o.signed_distance(next) >= floor);
    if clear {
        DVec3::NEG_Z * down
    } else {
        DVec3::ZERO
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn random_faults_are_deterministic_distinct_and_in_window() {
        let specs = [
            FaultSpec::At(Fault {
                at: 10,
                uav: 2,
                kind: FaultKind::Crash,
            }),
            FaultSpec::Random {
                count: 3,
                kind: FaultKind::CommLoss,
                window: (100, 200),
            },
        ];
        let a = schedule(&specs, 6, 42);
        assert_eq!(a, schedule(&specs, 6, 42));
        assert_eq!(a.len(), 4);
        let mut uavs: Vec<usize> = a.iter().map(|f| f.uav).collect();
        uavs.sort_unstable();
        uavs.dedup();
        assert_eq!(uavs.len(), 4, "each UAV fails once");
        assert!(
            a.iter()
                .filter(|f| f.kind == FaultKind::CommLoss)
                .all(|f| (100..=200).contains(&f.at))
        );
        assert!(a.windows(2).all(|w| w[0].at <= w[1].at));
        let other_seeds: Vec<_> = (0..10).map(|s| schedule(&specs, 6, s)).collect();
        assert!(other_seeds.iter().any(|s| *s != a), "the seed matters");
    }

    #[test]
    fn failsafe_hovers_then_descends_and_lands_above_obstacles() {
        let params = Params::default();
        let p = DVec3::new(0.0, 0.0, 5.0);
        assert_eq!(failsafe_step(p, 0, &params, &[], []), DVec3::ZERO);
        assert_eq!(
            failsafe_step(p, params.failsafe_hold, &params, &[], []),
            DVec3::new(0.0, 0.0, -0.05)
        );
        let below = p - DVec3::Z * 0.5;
        let after_hold = failsafe_step(p, 100, &params, &[], [below]);
        assert_eq!(
            after_hold,
            DVec3::ZERO,
            "does not descend onto a UAV beneath"
        );
        // Level with it, a hair lower and 0.58 aside (under 4 radii of 0.15): the descent
        // takes it away from that UAV, so it descends. A body 0.3 lower still holds it.
        let params = Params {
            uav_radius: 0.15,
            ..Params::default()
        };
        let level = p + DVec3::new(0.58, 0.0, -8e-6);
        assert_eq!(
            failsafe_step(p, 100, &params, &[], [level]),
            DVec3::new(0.0, 0.0, -0.05),
            "a UAV level with it is not beneath"
        );
        let lower = p + DVec3::new(0.58, 0.0, -0.3);
        assert_eq!(failsafe_step(p, 100, &params, &[], [lower]), DVec3::ZERO);
        let low = DVec3::new(0.0, 0.0, 0.21);
        assert!((low + failsafe_step(low, 100, &params, &[], [])).z >= 0.2 - 1e-12);
        let roof = [Obstacle::Box {
            min: DVec3::new(-1.0, -1.0, 0.0),
            max: DVec3::new(1.0, 1.0, 4.8),
        }];
        let above = DVec3::new(0.0, 0.0, 5.0);
        assert_eq!(
            failsafe_step(above, 100, &params, &roof, []),
            DVec3::ZERO,
            "stays above the roof"
        );
    }
}
