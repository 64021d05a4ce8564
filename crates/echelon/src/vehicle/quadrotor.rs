//! The quadrotor as a 6-DoF rigid body with four lagged rotors, integrated by RK4.
//!
//! World frame: x, y horizontal, z up (the map's frame, metres). Body frame: x forward, y left,
//! z along the thrust. The state is position, velocity (world), attitude (unit quaternion, body
//! to world), body rates and the four rotor speeds.

use glam::{DQuat, DVec3};

use super::G;
use super::airframe::Airframe;

/// The body's state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Body {
    /// Position, world, m.
    pub position: DVec3,
    /// Velocity, world, m/s.
    pub velocity: DVec3,
    /// Attitude, body to world.
    pub attitude: DQuat,
    /// Angular velocity, body axes, rad/s.
    pub rates: DVec3,
    /// Rotor speeds, rad/s.
    pub rotors: [f64; 4],
}

impl Body {
    /// At rest and level at `position`, the rotors at hover speed.
    pub fn hovering(position: DVec3, frame: &Airframe) -> Body {
        Body {
            position,
            velocity: DVec3::ZERO,
            attitude: DQuat::IDENTITY,
            rates: DVec3::ZERO,
            rotors: [frame.hover_speed(); 4],
        }
    }

    /// The tilt: the angle between the body's z axis and the vertical, rad.
    pub fn tilt(&self) -> f64 {
        (self.attitude * DVec3::Z).z.clamp(-1.0, 1.0).acos()
    }

    /// Whether every component is finite.
    pub fn is_finite(&self) -> bool {
        self.position.is_finite()
            && self.velocity.is_finite()
            && self.attitude.is_finite()
            && self.rates.is_finite()
            && self.rotors.iter().all(|r| r.is_finite())
    }

    /// Translational and rotational kinetic energy plus potential energy, J.
    pub fn energy(&self, frame: &Airframe) -> f64 {
        let w = self.rates;
        0.5 * frame.mass * self.velocity.length_squared()
            + 0.5 * (frame.inertia * w * w).element_sum()
            + frame.mass * G * self.position.z
    }
}

/// The time derivative of a [`Body`], in the same layout (the attitude's as a quaternion).
#[derive(Clone, Copy, Debug)]
struct Rate {
    position: DVec3,
    velocity: DVec3,
    attitude: DQuat,
    rates: DVec3,
    rotors: [f64; 4],
}

/// What acts on the body besides its rotors.
#[derive(Clone, Copy, Debug, Default)]
pub struct Air {
    /// The air's velocity, world, m/s (wind plus gusts).
    pub wind: DVec3,
    /// Whether drag acts (off only for the conservation tests).
    pub drag: bool,
}

/// Collective thrust (body z) and body torques of rotor speeds `omega`.
pub fn wrench(frame: &Airframe, omega: &[f64; 4]) -> (f64, DVec3) {
    let mut thrust = 0.0;
    let mut torque = DVec3::ZERO;
    for (k, w) in omega.iter().enumerate() {
        let f = frame.kf * w * w;
        let r = frame.rotor(k);
        thrust += f;
        // r × (0, 0, f), plus the rotor's reaction torque about z.
        torque += DVec3::new(r.y * f, -r.x * f, -frame.spin(k) * frame.km * w * w);
    }
    (thrust, torque)
}

fn derivative(b: &Body, command: &[f64; 4], frame: &Airframe, air: Air) -> Rate {
    let (thrust, torque) = wrench(frame, &b.rotors);
    let mut force = DVec3::new(0.0, 0.0, thrust);
    if air.drag {
        // Drag in body axes: rotor-induced (linear in the air-relative velocity, scaled by the
        // total rotor speed, as in gym-pybullet-drones) and the body's quadratic drag.
        let relative = b.attitude.inverse() * (b.velocity - air.wind);
        let spin: f64 = b.rotors.iter().sum();
        let induced = DVec3::new(frame.drag_xy, frame.drag_xy, frame.drag_z) * spin;
        force -= induced * relative + frame.drag_body * relative.length() * relative;
    }
    let j = frame.inertia;
    let w = b.rates;
    let mut rotors = [0.0; 4];
    for k in 0..4 {
        let lag = if command[k] > b.rotors[k] {
            frame.motor_up
        } else {
            frame.motor_down
        };
        rotors[k] = (command[k] - b.rotors[k]) / lag;
    }
    Rate {
        position: b.velocity,
        velocity: b.attitude * force / frame.mass - DVec3::Z * G,
        attitude: b.attitude * DQuat::from_xyzw(w.x, w.y, w.z, 0.0) * 0.5,
        rates: (torque - w.cross(j * w)) / j,
        rotors,
    }
}

fn advance(b: &Body, d: &Rate, h: f64) -> Body {
    let mut rotors = b.rotors;
    for (r, dr) in rotors.iter_mut().zip(d.rotors) {
        *r += h * dr;
    }
    Body {
        position: b.position + d.position * h,
        velocity: b.velocity + d.velocity * h,
        attitude: b.attitude + d.attitude * h,
        rates: b.rates + d.rates * h,
        rotors,
    }
}

/// One RK4 step of `h` seconds with the rotor commands and the air held over it. The attitude
/// is renormalised after the step.
pub fn rk4(b: &Body, command: &[f64; 4], frame: &Airframe, air: Air, h: f64) -> Body {
    let k1 = derivative(b, command, frame, air);
    let k2 = derivative(&advance(b, &k1, h / 2.0), command, frame, air);
    let k3 = derivative(&advance(b, &k2, h / 2.0), command, frame, air);
    let k4 = derivative(&advance(b, &k3, h), command, frame, air);
    let sum = |a: DVec3, b: DVec3, c: DVec3, d: DVec3| (a + 2.0 * b + 2.0 * c + d) * (h / 6.0);
    let mut rotors = b.rotors;
    for (k, r) in rotors.iter_mut().enumerate() {
        *r += (k1.rotors[k] + 2.0 * k2.rotors[k] + 2.0 * k3.rotors[k] + k4.rotors[k]) * (h / 6.0);
    }
    let q = (k1.attitude + k2.attitude * 2.0 + k3.attitude * 2.0 + k4.attitude) * (h / 6.0);
    Body {
        position: b.position + sum(k1.position, k2.position, k3.position, k4.position),
        velocity: b.velocity + sum(k1.velocity, k2.velocity, k3.velocity, k4.velocity),
        attitude: (b.attitude + q).normalize(),
        rates: b.rates + sum(k1.rates, k2.rates, k3.rates, k4.rates),
        rotors,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const STILL: Air = Air {
        wind: DVec3::ZERO,
        drag: false,
    };

    #[test]
    fn hover_speed_holds_the_weight_with_no_torque() {
        let f = Airframe::CRAZYFLIE;
        let (thrust, torque) = wrench(&f, &[f.hover_speed(); 4]);
        assert!((thrust - f.mass * G).abs() < 1e-12);
        assert!(torque.length() < 1e-15, "{torque}");
        let b = Body::hovering(DVec3::new(1.0, 2.0, 3.0), &f);
        let after = (0..500).fold(b, |b, _| rk4(&b, &b.rotors.clone(), &f, STILL, 0.002));
        assert!((after.position - b.position).length() < 1e-9, "{after:?}");
    }

    #[test]
    fn free_fall_matches_the_closed_form() {
        let f = Airframe::X500;
        let mut b = Body::hovering(DVec3::new(0.0, 0.0, 50.0), &f);
        b.rotors = [0.0; 4];
        b.velocity = DVec3::new(1.0, -2.0, 3.0);
        let (h, n) = (0.002, 1000);
        let after = (0..n).fold(b, |b, _| rk4(&b, &[0.0; 4], &f, STILL, h));
        let t = h * n as f64;
        let expect = b.position + b.velocity * t - DVec3::Z * (0.5 * G * t * t);
        assert!((after.position - expect).length() < 1e-9, "{after:?}");
        assert!((after.velocity - (b.velocity - DVec3::Z * G * t)).length() < 1e-9);
    }

    #[test]
    fn energy_is_conserved_with_drag_and_rotors_off() {
        let f = Airframe::CRAZYFLIE;
        let mut b = Body::hovering(DVec3::new(0.0, 0.0, 10.0), &f);
        b.rotors = [0.0; 4];
        b.velocity = DVec3::new(0.5, 0.2, 1.0);
        // A tumble about an axis off every principal one: the rotational part is not trivial.
        b.rates = DVec3::new(3.0, -2.0, 5.0);
        let e0 = b.energy(&f);
        let after = (0..2000).fold(b, |b, _| rk4(&b, &[0.0; 4], &f, STILL, 0.001));
        let drift = (after.energy(&f) - e0).abs() / e0;
        assert!(drift < 1e-9, "relative energy drift {drift:e}");
        // The angular momentum in the world frame is conserved too.
        let l = |b: &Body| b.attitude * (f.inertia * b.rates);
        assert!((l(&after) - l(&b)).length() < 1e-9 * l(&b).length());
    }

    /// Spin-up from rest with level rotors: Ω(t) = Ωc + (Ω0 − Ωc)·e^(−t/τ), so the climb has a
    /// closed form. RK4's error falls by 2⁴ for every halving of the step.
    #[test]
    fn rk4_converges_at_fourth_order_on_a_spin_up() {
        let f = Airframe::CRAZYFLIE;
        let (w0, wc, tau) = (1000.0, 2200.0, f.motor_up);
        let k = 4.0 * f.kf / f.mass;
        let a = wc;
        let c = w0 - wc;
        // z''(t) = k·(a + c·e^(−t/τ))² − g, integrated twice from rest.
        let z = |t: f64| {
            let e1 = (-t / tau).exp();
            let e2 = (-2.0 * t / tau).exp();
            k * (a * a * t * t / 2.0
                + 2.0 * a * c * tau * tau * (e1 - 1.0 + t / tau)
                + c * c * (tau / 2.0) * (tau / 2.0) * (e2 - 1.0 + 2.0 * t / tau))
                - G * t * t / 2.0
        };
        let error = |h: f64| {
            let mut b = Body::hovering(DVec3::ZERO, &f);
            b.rotors = [w0; 4];
            let n = (0.1 / h).round() as usize;
            let end = (0..n).fold(b, |b, _| rk4(&b, &[wc; 4], &f, STILL, h));
            (end.position.z - z(0.1)).abs()
        };
        let (e1, e2, e3) = (error(0.004), error(0.002), error(0.001));
        for (coarse, fine) in [(e1, e2), (e2, e3)] {
            let order = (coarse / fine).log2();
            assert!(
                (3.7..4.3).contains(&order),
                "order {order}: {e1:e} {e2:e} {e3:e}"
            );
        }
    }
}
