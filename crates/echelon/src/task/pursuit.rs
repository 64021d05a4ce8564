//! A moving target (`task = "pursue"`): it flies a scripted path of straight segments at a
//! constant speed from iteration 0 (and round again if the path loops, or waits at its end).
//! The swarm intercepts it (the leader within the tolerance of the escort point, the target
//! plus an offset, with the formation in shape) and then escorts it there until the time
//! limit. The leader steers straight for where the escort point will be at the end of each step,
//! round obstacles by its own avoidance: a plan would be stale a step later.

use glam::DVec3;
use serde::Serialize;

/// The target and the escort.
#[derive(Clone, Debug, PartialEq)]
pub struct Pursuit {
    /// The target's path, in order (at least one point; one is a target that hovers).
    pub path: Vec<DVec3>,
    /// The target's speed, map units per iteration (below λ, the leader's).
    pub speed: f64,
    /// Where the leader escorts it from: the target plus this, map units.
    pub offset: DVec3,
    /// Round the path again, its last point back to its first; otherwise it waits at the end.
    pub looped: bool,
}

impl Pursuit {
    /// Where the target is at row `t`.
    pub fn target_at(&self, t: u64) -> DVec3 {
        let p = &self.path;
        let closing = if self.looped && p.len() > 1 { 1 } else { 0 };
        let legs: Vec<(DVec3, DVec3)> = (0..p.len() - 1 + closing)
            .map(|k| (p[k], p[(k + 1) % p.len()]))
            .collect();
        let total: f64 = legs.iter().map(|(a, b)| (*b - *a).length()).sum();
        if total == 0.0 {
            return p[0];
        }
        let mut s = self.speed * t as f64;
        if self.looped {
            s %= total;
        } else if s >= total {
            return p[p.len() - 1];
        }
        for (a, b) in legs {
            let l = (b - a).length();
            if s <= l {
                return a + (b - a) * (s / l.max(f64::MIN_POSITIVE));
            }
            s -= l;
        }
        p[p.len() - 1]
    }

    /// The escort point at row `t`.
    pub fn escort_at(&self, t: u64) -> DVec3 {
        self.target_at(t) + self.offset
    }
}

/// How the pursuit went, in `metrics.json`'s task block.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PursuitMetrics {
    /// The target's speed, map units per iteration.
    pub target_speed: f64,
    /// The row of the interception; `null` if it never came.
    pub intercepted_at: Option<u64>,
    /// Flight iterations up to the interception, its row included.
    pub intercept_iterations: Option<u64>,
    /// Rows escorted: from the interception to the end.
    pub escort_rows: usize,
    /// The leader's distance from the escort point over those rows, map units: mean, 95th
    /// percentile (nearest rank) and max.
    pub tracking_error_mean: f64,
    /// See `tracking_error_mean`.
    pub tracking_error_p95: f64,
    /// See `tracking_error_mean`.
    pub tracking_error_max: f64,
}

/// The pursuit as it goes.
#[derive(Clone, Debug)]
pub struct Chase {
    /// The task's target.
    pub pursuit: Pursuit,
    intercepted: Option<u64>,
    errors: Vec<f64>,
}

impl Chase {
    /// Not intercepted yet.
    pub fn new(pursuit: &Pursuit) -> Chase {
        Chase {
            pursuit: pursuit.clone(),
            intercepted: None,
            errors: Vec::new(),
        }
    }

    /// Row `row` with the leader at `anchor`, the formation in shape or not: `true` when this
    /// row intercepts the target (the leader within `tolerance` of the escort point, in shape);
    /// from then on every row's distance counts.
    pub fn observe(&mut self, row: u64, anchor: DVec3, formed: bool, tolerance: f64) -> bool {
        let distance = (anchor - self.pursuit.escort_at(row)).length();
        let now = self.intercepted.is_none() && formed && distance <= tolerance;
        if now {
            self.intercepted = Some(row);
        }
        if self.intercepted.is_some() {
            self.errors.push(distance);
        }
        now
    }

    /// Whether the target has been intercepted.
    pub fn intercepted(&self) -> Option<u64> {
        self.intercepted
    }

    /// The figures, with flight from row `flight_from`.
    pub fn metrics(&self, flight_from: Option<u64>) -> PursuitMetrics {
        let n = self.errors.len();
        PursuitMetrics {
            target_speed: self.pursuit.speed,
            intercepted_at: self.intercepted,
            intercept_iterations: self.intercepted.zip(flight_from).map(|(i, f)| i - f + 1),
            escort_rows: n,
            tracking_error_mean: if n == 0 {
                0.0
            } else {
                self.errors.iter().sum::<f64>() / n as f64
            },
            tracking_error_p95: if n == 0 {
                0.0
            } else {
                crate::metrics::scale::percentile(&mut self.errors.clone(), 0.95)
            },
            tracking_error_max: self.errors.iter().copied().fold(0.0, f64::max),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_target_flies_its_path_at_its_speed_and_waits_or_loops_at_the_end() {
        let mut p = Pursuit {
            path: vec![
                DVec3::ZERO,
                DVec3::new(3.0, 0.0, 0.0),
                DVec3::new(3.0, 4.0, 0.0),
            ],
            speed: 0.5,
            offset: DVec3::new(0.0, -1.0, 0.0),
            looped: false,
        };
        assert_eq!(p.target_at(0), DVec3::ZERO);
        assert_eq!(p.target_at(4), DVec3::new(2.0, 0.0, 0.0));
        assert_eq!(
            p.target_at(8),
            DVec3::new(3.0, 1.0, 0.0),
            "round the corner"
        );
        assert_eq!(
            p.target_at(100),
            DVec3::new(3.0, 4.0, 0.0),
            "waits at the end"
        );
        assert_eq!(p.escort_at(4), DVec3::new(2.0, -1.0, 0.0));
        // Looped: 3 + 4 + 5 = 12 units round, 24 rows a lap.
        p.looped = true;
        assert_eq!(p.target_at(24), DVec3::ZERO);
        let back = p.target_at(20); // 10 units: 3 along the hypotenuse's 5, from (3, 4)
        assert!(
            (back - DVec3::new(1.2, 1.6, 0.0)).length() < 1e-12,
            "{back}"
        );
    }

    #[test]
    fn interception_waits_for_the_shape_and_the_error_counts_from_then() {
        let p = Pursuit {
            path: vec![DVec3::ZERO],
            speed: 0.1,
            offset: DVec3::ZERO,
            looped: false,
        };
        let mut c = Chase::new(&p);
        assert!(
            !c.observe(10, DVec3::new(0.05, 0.0, 0.0), false, 0.1),
            "not in shape"
        );
        assert!(c.observe(11, DVec3::new(0.05, 0.0, 0.0), true, 0.1));
        assert!(!c.observe(12, DVec3::new(0.3, 0.0, 0.0), true, 0.1), "once");
        for (row, x) in (13..=30).zip(1..) {
            c.observe(row, DVec3::new(0.01 * x as f64, 0.0, 0.0), true, 0.1);
        }
        // Flight rows 5 to 11: seven flight iterations to the interception.
        let m = c.metrics(Some(5));
        assert_eq!(
            (m.intercepted_at, m.intercept_iterations, m.escort_rows),
            (Some(11), Some(7), 20)
        );
        assert!((m.tracking_error_max - 0.3).abs() < 1e-12);
        // 20 errors: the 95th percentile by nearest rank is the 19th smallest, 0.18.
        assert!(
            (m.tracking_error_p95 - 0.18).abs() < 1e-12,
            "{}",
            m.tracking_error_p95
        );
    }
}
