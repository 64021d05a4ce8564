//! The quadrotor's flight controller: a cascade position → velocity → attitude → body rate →
//! motors, in the style of PX4's multicopter controllers (`mc_pos_control`, `mc_att_control`,
//! `mc_rate_control` and the control allocator), run at the inner rate.
//!
//! - **Position**, P: v_sp = v_ff + k_pos·(p_sp − p̂), the horizontal part limited to
//!   `speed_xy` and the vertical to `speed_z`.
//! - **Velocity**, PI: a_sp = k_vel·(v_sp − v) + k_vel_i·∫(v_sp − v), the integral limited to
//!   0.3 g. The thrust vector m·(a_sp + g·ẑ) keeps at least 10 % of the weight upward, its tilt
//!   within the airframe's `tilt_max` and its length within full thrust, vertical first (as PX4
//!   does).
//! - **Attitude**, P on the quaternion error (zero yaw set-point): ω_sp = 2·k_att·sgn(q_e.w)·q_e.xyz,
//!   each axis limited to `rate_max`.
//! - **Rate**, P with the gyroscopic term: τ = J·k_rate·(ω_sp − ω) + ω × Jω.
//! - **Allocation**: the X mixer's inverse, in PX4's order of priority: roll and pitch first
//!   (scaled down when they need more spread than the rotors have), then the collective
//!   (shifted to fit), then yaw within what every rotor has left. Rotor commands are √(f/kf),
//!   within [0, rotor_max].
//!
//! Gains are in 1/s (rates of the loops), the same for every airframe because each loop is
//! normalised by the mass or the inertia; each loop is about three times slower than the one
//! inside it, and the rate loop sits below the motors' lag.

use glam::{DMat3, DQuat, DVec3};

use super::G;
use super::airframe::Airframe;
use super::quadrotor::Body;

/// The cascade's gains and limits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gains {
    /// Position P, 1/s.
    pub position: f64,
    /// Velocity P, 1/s.
    pub velocity: f64,
    /// Velocity I, 1/s².
    pub velocity_i: f64,
    /// Attitude P, 1/s.
    pub attitude: f64,
    /// Body-rate P, 1/s.
    pub rate: f64,
    /// Largest commanded horizontal speed, m/s.
    pub speed_xy: f64,
    /// Largest commanded vertical speed, m/s.
    pub speed_z: f64,
    /// Largest commanded body rate, rad/s (PX4's default 220°/s).
    pub rate_max: f64,
}

impl Default for Gains {
    fn default() -> Self {
        Gains {
            position: 1.5,
            velocity: 3.5,
            velocity_i: 1.0,
            attitude: 9.0,
            rate: 28.0,
            speed_xy: 5.0,
            speed_z: 3.0,
            rate_max: 3.84,
        }
    }
}

/// Where the formation wants the vehicle now: a position and a velocity to feed forward.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Setpoint {
    /// m, world.
    pub position: DVec3,
    /// m/s, world.
    pub velocity: DVec3,
}

/// The cascade's memory: the velocity integral.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Cascade {
    integral: DVec3,
}

fn limit_xy(v: DVec3, max: f64) -> DVec3 {
    let xy = v.truncate();
    let n = xy.length();
    if n > max {
        (xy * (max / n)).extend(v.z)
    } else {
        v
    }
}

impl Cascade {
    /// The rotor commands for this inner step. `estimate` is where the vehicle believes it is
    /// (its true position plus its navigation error); the rest of the state is measured.
    pub fn command(
        &mut self,
        frame: &Airframe,
        gains: &Gains,
        target: Setpoint,
        estimate: DVec3,
        body: &Body,
        h: f64,
    ) -> [f64; 4] {
        let g = gains;
        let mut v_sp = limit_xy(
            target.velocity + (target.position - estimate) * g.position,
            g.speed_xy,
        );
        v_sp.z = v_sp.z.clamp(-g.speed_z, g.speed_z);
        let error = v_sp - body.velocity;
        let cap = 0.3 * G / g.velocity_i;
        self.integral = (self.integral + error * h)
            .max(DVec3::splat(-cap))
            .min(DVec3::splat(cap));
        let a_sp = error * g.velocity + self.integral * g.velocity_i;
        let m = frame.mass;
        let full = 4.0 * frame.kf * frame.rotor_max * frame.rotor_max;
        let mut force = (a_sp + DVec3::Z * G) * m;
        // Below, b1 = ŷ × b3 needs b3 off the horizontal: the 10 % floor on force.z sees to it.
        force.z = force.z.min(full).max(0.1 * m * G);
        let room = (full * full - force.z * force.z).max(0.0).sqrt();
        let force = limit_xy(force, (force.z * frame.tilt_max_tan).min(room));
        // The attitude whose z axis is the thrust's, at zero yaw (PX4's construction: the body
        // x axis in the plane of b3 and world x).
        let b3 = force.normalize();
        let b1 = DVec3::Y.cross(b3).normalize();
        let wanted = DQuat::from_mat3(&DMat3::from_cols(b1, b3.cross(b1), b3));
        let e = body.attitude.inverse() * wanted;
        let sign = if e.w < 0.0 { -1.0 } else { 1.0 };
        let rates = (DVec3::new(e.x, e.y, e.z) * (2.0 * g.attitude * sign))
            .max(DVec3::splat(-g.rate_max))
            .min(DVec3::splat(g.rate_max));
        let j = frame.inertia;
        let w = body.rates;
        let torque = j * ((rates - w) * g.rate) + w.cross(j * w);
        let thrust = force.dot(body.attitude * DVec3::Z).max(0.0);
        mix(frame, thrust, torque)
    }
}

/// Rotor speed commands for a collective thrust and body torques (see the module's
/// allocation).
pub fn mix(frame: &Airframe, thrust: f64, torque: DVec3) -> [f64; 4] {
    let s2 = frame.arm * frame.arm / 2.0;
    let c = frame.km / frame.kf;
    let f_max = frame.kf * frame.rotor_max * frame.rotor_max;
    let (mut roll_pitch, mut yaw) = ([0.0; 4], [0.0; 4]);
    for k in 0..4 {
        let r = frame.rotor(k);
        roll_pitch[k] = (torque.x * r.y - torque.y * r.x) / (4.0 * s2);
        yaw[k] = -torque.z * frame.spin(k) / (4.0 * c);
    }
    // Roll and pitch first: scaled down if the rotors cannot spread that far, then the
    // collective shifted to fit (max after min, not clamp: rounding may leave −lo a hair
    // above f_max − hi).
    let lo = roll_pitch.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = roll_pitch.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let scale = if hi - lo > f_max {
        f_max / (hi - lo)
    } else {
        1.0
    };
    let (lo, hi) = (lo * scale, hi * scale);
    let each = (thrust / 4.0).min(f_max - hi).max(-lo);
    let base = roll_pitch.map(|f| each + f * scale);
    // Yaw last, within what every rotor has left (yaw authority is small: an X500's rotors
    // saturate on yaw alone at under 2° of heading error).
    let room = (0..4)
        .map(|k| match yaw[k] {
            y if y > 0.0 => (f_max - base[k]) / y,
            y if y < 0.0 => base[k] / -y,
            _ => f64::INFINITY,
        })
        .fold(1.0, f64::min)
        .max(0.0);
    std::array::from_fn(|k| {
        ((base[k] + yaw[k] * room).max(0.0) / frame.kf)
            .sqrt()
            .min(frame.rotor_max)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::quadrotor::{Air, rk4, wrench};

    #[test]
    fn the_mixer_inverts_the_wrench_within_the_limits() {
        for frame in Airframe::ALL {
            let thrust = frame.mass * G;
            let torque = DVec3::new(1e-3, -2e-3, 5e-4) * frame.mass;
            let w = mix(&frame, thrust, torque);
            let (t, tau) = wrench(&frame, &w);
            assert!((t - thrust).abs() < 1e-9 * thrust, "{}", frame.name);
            assert!(
                (tau - torque).length() < 1e-9,
                "{}: {tau} {torque}",
                frame.name
            );
        }
    }

    #[test]
    fn yaw_gives_way_to_roll_pitch_and_thrust() {
        let frame = Airframe::X500;
        let thrust = frame.mass * G;
        let roll = DVec3::new(0.5, 0.0, 0.0);
        let alone = wrench(&frame, &mix(&frame, thrust, roll));
        // A yaw demand far past the rotors' authority changes neither roll nor thrust.
        let both = wrench(&frame, &mix(&frame, thrust, roll + DVec3::Z * 50.0));
        assert!(
            (both.0 - alone.0).abs() < 1e-9 * thrust,
            "{both:?} {alone:?}"
        );
        assert!((both.1.x - alone.1.x).abs() < 1e-9, "{both:?} {alone:?}");
        assert!(both.1.z > 0.0, "what is left goes to yaw: {both:?}");
    }

    #[test]
    fn rotors_saturate_and_attitude_wins_over_thrust() {
        let frame = Airframe::CRAZYFLIE;
        let w = mix(&frame, 100.0, DVec3::new(1.0, 0.0, 0.0));
        assert!(
            w.iter().all(|&r| (0.0..=frame.rotor_max).contains(&r)),
            "{w:?}"
        );
        let (_, tau) = wrench(&frame, &w);
        assert!(tau.x > 0.0, "the roll torque keeps its sign: {tau}");
        // A command past every limit still gives rotor speeds within them.
        let mut body = Body::hovering(DVec3::new(0.0, 0.0, 5.0), &frame);
        let mut c = Cascade::default();
        let far = Setpoint {
            position: DVec3::new(0.0, 0.0, 500.0),
            velocity: DVec3::new(0.0, 0.0, 50.0),
        };
        let air = Air {
            wind: DVec3::ZERO,
            drag: true,
        };
        for _ in 0..1000 {
            let cmd = c.command(&frame, &Gains::default(), far, body.position, &body, 0.002);
            assert!(cmd.iter().all(|&r| (0.0..=frame.rotor_max).contains(&r)));
            body = rk4(&body, &cmd, &frame, air, 0.002);
            assert!(
                body.rotors
                    .iter()
                    .all(|&r| r <= frame.rotor_max * (1.0 + 1e-12))
            );
        }
        assert!(
            body.velocity.z > 2.9,
            "climbs at the vertical limit: {body:?}"
        );
    }

    /// Flies `seconds` from hover at (0, 0, 5) toward `target`, returning every inner state.
    fn fly(frame: &Airframe, target: Setpoint, lost: bool, seconds: f64) -> Vec<Body> {
        let h = 0.002;
        let mut body = Body::hovering(DVec3::new(0.0, 0.0, 5.0), frame);
        let mut c = Cascade::default();
        let air = Air {
            wind: DVec3::ZERO,
            drag: true,
        };
        (0..(seconds / h) as usize)
            .map(|_| {
                let mut cmd = c.command(frame, &Gains::default(), target, body.position, &body, h);
                if lost {
                    cmd[0] = 0.0;
                }
                body = rk4(&body, &cmd, frame, air, h);
                body
            })
            .collect()
    }

    #[test]
    fn a_one_metre_step_settles_within_one_and_a_half_seconds_with_under_five_percent_overshoot() {
        let target = Setpoint {
            position: DVec3::new(1.0, 0.0, 5.0),
            velocity: DVec3::ZERO,
        };
        let diagonal = Setpoint {
            position: DVec3::new(1.0, 1.0, 5.0),
            velocity: DVec3::ZERO,
        };
        for frame in Airframe::ALL {
            // A diagonal step keeps the heading and the altitude too (yaw is not let take the
            // rotors' authority).
            let path = fly(&frame, diagonal, false, 8.0);
            let sag = path
                .iter()
                .map(|b| (b.position.z - 5.0).abs())
                .fold(0.0, f64::max);
            assert!(
                sag < 0.05,
                "{}: altitude held on the diagonal: {sag}",
                frame.name
            );
            let yaw = path
                .iter()
                .map(|b| b.attitude.to_euler(glam::EulerRot::ZYX).0.abs())
                .fold(0.0, f64::max);
            assert!(yaw < 0.05, "{}: heading held: {yaw}", frame.name);
            let path = fly(&frame, target, false, 8.0);
            let overshoot = path.iter().map(|b| b.position.x).fold(0.0, f64::max) - 1.0;
            let settled = path
                .iter()
                .rposition(|b| (b.position - target.position).length() > 0.05)
                .map_or(0.0, |k| (k + 1) as f64 * 0.002);
            let sag = path
                .iter()
                .map(|b| (b.position.z - 5.0).abs())
                .fold(0.0, f64::max);
            assert!(overshoot < 0.05, "{}: overshoot {overshoot}", frame.name);
            assert!(
                settled < 1.5,
                "{}: 5 cm settling time {settled} s",
                frame.name
            );
            assert!(
                sag < 0.05,
                "{}: altitude held within 5 cm: {sag}",
                frame.name
            );
        }
    }

    #[test]
    fn hover_needs_thrust_m_g() {
        for frame in Airframe::ALL {
            let hold = Setpoint {
                position: DVec3::new(0.0, 0.0, 5.0),
                velocity: DVec3::ZERO,
            };
            let end = *fly(&frame, hold, false, 3.0).last().unwrap();
            let (thrust, _) = wrench(&frame, &end.rotors);
            let weight = frame.mass * G;
            assert!(
                (thrust - weight).abs() < 1e-6 * weight,
                "{}: {thrust} vs {weight}",
                frame.name
            );
        }
    }

    #[test]
    fn with_one_motor_lost_the_vehicle_falls() {
        let hold = Setpoint {
            position: DVec3::new(0.0, 0.0, 5.0),
            velocity: DVec3::ZERO,
        };
        for frame in Airframe::ALL {
            let path = fly(&frame, hold, true, 1.0);
            let fell = path
                .iter()
                .position(|b| b.position.z < 4.0 || b.tilt() > std::f64::consts::FRAC_PI_2);
            assert!(fell.is_some(), "{}: still up after 1 s", frame.name);
        }
    }
}
