//! Monte-Carlo variants of a scenario: each fully determined by (scenario, run index), so that
//! a sweep's results do not depend on how many threads run it.

mod row;
mod summary;

pub use self::row::{HEADER, RunRow};
pub use self::summary::{Plan, quantile, summary};

use glam::DVec3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::faults::{FaultKind, FaultSpec};
use crate::scenario::{Scenario, ScenarioError};
use crate::world::Obstacle;

/// What a sweep varies besides the seed (which always redraws the spawn).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Vary {
    /// Replace the scenario's faults by a random schedule: 0 to N/2 faults, 70 % crashes and
    /// 30 % comm losses, at random members and iterations of the expected flight.
    pub faults: bool,
    /// Move every obstacle by up to ±0.5 in x and y (kept only where the scenario stays valid).
    pub obstacles: bool,
}

/// SplitMix64: a well-mixed seed for run `index` of a sweep seeded with `seed`.
pub fn run_seed(seed: u64, index: u64) -> u64 {
    let mut z = seed
        ^ index
            .wrapping_mul(0x9E37_79B9_7F4A_7C15)
            .wrapping_add(0x6A09_E667_F3BC_C909);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Run `index` of a sweep over `base`.
pub fn variant(base: &Scenario, index: u64, vary: Vary) -> Result<Scenario, ScenarioError> {
    let seed = run_seed(base.seed, index);
    let mut s = base.clone();
    s.seed = seed;
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5EE9_0000_0000_0004);
    if vary.obstacles {
        for k in 0..s.obstacles.len() {
            let before = s.obstacles[k];
            let d = DVec3::new(
                rng.random_range(-0.5..0.5),
                rng.random_range(-0.5..0.5),
                0.0,
            );
            s.obstacles[k] = shifted(before, d);
            let (o, body) = (s.obstacles[k], s.params.uav_radius);
            let clear = s
                .task
                .waypoints
                .iter()
                .all(|&w| o.signed_distance(w) > body);
            if !clear || s.spawn_positions().is_err() {
                s.obstacles[k] = before;
            }
        }
    }
    if vary.faults {
        let n = s.count;
        let spawn = s.spawn_positions()?;
        let centroid = spawn.iter().sum::<DVec3>() / n as f64;
        // Faults fall in the expected flight: after a typical gathering, over 80 % of the way.
        let flight = (s.task.straight_length(centroid) / s.params.lambda).max(50.0);
        let (from, to) = (100, 100 + (0.8 * flight) as u64);
        let count = rng.random_range(0..=n / 2);
        s.faults = (0..count)
            .map(|_| FaultSpec::Random {
                count: 1,
                kind: if rng.random_range(0.0..1.0) < 0.7 {
                    FaultKind::Crash
                } else {
                    FaultKind::CommLoss
                },
                window: (from, to),
            })
            .collect();
    }
    s.spawn_positions()?;
    Ok(s)
}

fn shifted(o: Obstacle, d: DVec3) -> Obstacle {
    match o {
        Obstacle::Sphere { center, radius } => Obstacle::Sphere {
            center: center + d,
            radius,
        },
        Obstacle::Cylinder {
            base,
            radius,
            height,
        } => Obstacle::Cylinder {
            base: base + d.truncate(),
            radius,
            height,
        },
        Obstacle::Box { min, max } => Obstacle::Box {
            min: min + d,
            max: max + d,
        },
    }
}

/// The 95 % Wilson score interval of `successes` out of `n`.
pub fn wilson_95(successes: u64, n: u64) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let (z, n) = (1.959_963_984_540_054, n as f64);
    let p = successes as f64 / n;
    let denominator = 1.0 + z * z / n;
    let centre = (p + z * z / (2.0 * n)) / denominator;
    let half = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt() / denominator;
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::builtin::builtin;

    #[test]
    fn wilson_interval_matches_known_values() {
        // 95 of 100: the textbook interval is [0.8883, 0.9785].
        let (lo, hi) = wilson_95(95, 100);
        assert!(
            (lo - 0.8883).abs() < 1e-4 && (hi - 0.9785).abs() < 1e-4,
            "{lo} {hi}"
        );
        let (lo, hi) = wilson_95(10, 10);
        assert!(
            (lo - 0.7225).abs() < 1e-4 && (hi - 1.0).abs() < 1e-12,
            "{lo} {hi}"
        );
        assert_eq!(wilson_95(0, 0), (0.0, 1.0));
    }

    #[test]
    fn variants_depend_on_the_index_only() {
        let base = builtin("field-6uav-3down").unwrap().unwrap();
        let vary = Vary {
            faults: true,
            obstacles: true,
        };
        let a = variant(&base, 7, vary).unwrap();
        assert_eq!(a, variant(&base, 7, vary).unwrap());
        assert_ne!(a.seed, variant(&base, 8, vary).unwrap().seed);
        let counts: Vec<usize> = (0..40)
            .map(|i| variant(&base, i, vary).unwrap().faults.len())
            .collect();
        assert!(counts.contains(&0) && counts.contains(&3), "{counts:?}");
        let moved = (0..10)
            .filter(|&i| variant(&base, i, vary).unwrap().obstacles != base.obstacles)
            .count();
        assert!(moved >= 9);
    }
}
