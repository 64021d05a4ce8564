//! The double integrator: a mass-less point whose input is its acceleration, within a speed
//! and an acceleration limit, tracking the formation's set-point by a PD loop:
//! a = k_v·(v_ff + k_p·(p_sp − p̂) − v), |a| ≤ `accel`, |v| ≤ `speed`.
//!
//! With k_p = 2/s and k_v = 8/s the loop's error obeys ë + k_v·ė + k_v·k_p·e = 0: ω_n = 4 rad/s,
//! damping 1 (critically damped, no overshoot), a 2 % settling time of about 1.5 s.

use glam::DVec3;

use super::cascade::Setpoint;

/// The loop's gains and the vehicle's limits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// Position gain k_p, 1/s.
    pub position: f64,
    /// Velocity gain k_v, 1/s.
    pub velocity: f64,
    /// Largest speed, m/s.
    pub speed: f64,
    /// Largest acceleration, m/s².
    pub accel: f64,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            position: 2.0,
            velocity: 8.0,
            speed: 5.0,
            accel: 5.0,
        }
    }
}

/// A double integrator's state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointMass {
    /// m, world.
    pub position: DVec3,
    /// m/s, world.
    pub velocity: DVec3,
}

impl PointMass {
    /// One inner step of `h` seconds: the acceleration is held over it and the speed limited,
    /// the position moved by the mean of the old and new velocities (exact for a constant
    /// acceleration, and never past the speed limit). `estimate` is where it believes it is.
    pub fn step(&mut self, target: Setpoint, estimate: DVec3, limits: &Limits, h: f64) {
        let want = target.velocity + (target.position - estimate) * limits.position;
        let a = ((want - self.velocity) * limits.velocity).clamp_length_max(limits.accel);
        let velocity = (self.velocity + a * h).clamp_length_max(limits.speed);
        self.position += (self.velocity + velocity) * (0.5 * h);
        self.velocity = velocity;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn response(limits: &Limits, h: f64, seconds: f64) -> Vec<PointMass> {
        let mut m = PointMass {
            position: DVec3::ZERO,
            velocity: DVec3::ZERO,
        };
        let target = Setpoint {
            position: DVec3::X,
            velocity: DVec3::ZERO,
        };
        (0..(seconds / h) as usize)
            .map(|_| {
                m.step(target, m.position, limits, h);
                m
            })
            .collect()
    }

    #[test]
    fn a_step_settles_within_one_and_a_half_seconds_without_overshoot() {
        let h = 0.002;
        let limits = Limits {
            accel: 100.0,
            ..Limits::default()
        };
        let path = response(&limits, h, 4.0);
        let overshoot = path.iter().map(|m| m.position.x).fold(0.0, f64::max) - 1.0;
        assert!(overshoot < 1e-6, "critically damped: overshoot {overshoot}");
        let settled = path
            .iter()
            .rposition(|m| (m.position.x - 1.0).abs() > 0.02)
            .map_or(0.0, |k| (k + 1) as f64 * h);
        assert!(
            (1.3..1.6).contains(&settled),
            "2 % settling time {settled} s"
        );
    }

    #[test]
    fn speed_and_acceleration_stay_within_their_limits() {
        let limits = Limits::default();
        let far = Setpoint {
            position: DVec3::new(100.0, 50.0, 0.0),
            velocity: DVec3::ZERO,
        };
        let mut m = PointMass {
            position: DVec3::ZERO,
            velocity: DVec3::ZERO,
        };
        let h = 0.01;
        for _ in 0..1000 {
            let before = m.velocity;
            m.step(far, m.position, &limits, h);
            assert!(m.velocity.length() <= limits.speed + 1e-12);
            assert!((m.velocity - before).length() <= limits.accel * h + 1e-12);
        }
        assert!(
            (m.velocity.length() - limits.speed).abs() < 1e-9,
            "cruises at the limit"
        );
    }
}
