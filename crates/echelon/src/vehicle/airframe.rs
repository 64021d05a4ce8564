//! Quadrotor airframes: the physical figures a [`super::quadrotor`] body is built from, in SI
//! units (kg, m, s, rad/s, N).

use glam::DVec3;

/// A quadrotor in the X configuration: rotors at ±45° and ±135° from the body's +x (forward),
/// at `arm` from the centre, spinning alternately (rotor 0 at +45°, counter-clockwise seen from
/// above; rotor 1 at +135°, clockwise; rotor 2 at −135°, counter-clockwise; rotor 3 at −45°,
/// clockwise).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Airframe {
    /// The airframe's name in scenario files (`vehicle.airframe`).
    pub name: &'static str,
    /// Mass, kg.
    pub mass: f64,
    /// Principal moments of inertia about body x, y, z, kg·m².
    pub inertia: DVec3,
    /// Centre to rotor axis, m.
    pub arm: f64,
    /// Thrust per rotor = `kf`·Ω², N/(rad/s)².
    pub kf: f64,
    /// Reaction torque per rotor = `km`·Ω², N·m/(rad/s)².
    pub km: f64,
    /// The fastest a rotor turns, rad/s.
    pub rotor_max: f64,
    /// First-order motor lag while spinning up, s.
    pub motor_up: f64,
    /// First-order motor lag while spinning down, s.
    pub motor_down: f64,
    /// Rotor-induced drag per unit of total rotor speed, in the rotor plane, N/(m/s)/(rad/s)
    /// (force = −`drag_xy`·ΣΩ·v, body axes).
    pub drag_xy: f64,
    /// The same along the body's z axis.
    pub drag_z: f64,
    /// Quadratic body drag ½ρ·C_d·A, kg/m (force = −`drag_body`·|v|·v).
    pub drag_body: f64,
    /// The largest tilt the position controller commands, rad.
    pub tilt_max: f64,
    /// Its tangent (a constant here, so that the inner loop takes no `tan`).
    pub tilt_max_tan: f64,
    /// Rotor 0..3's position in the body frame (see [`Airframe::rotor`]).
    pub rotors: [DVec3; 4],
}

/// The X configuration's rotor positions at `arm` from the centre.
const fn x_rotors(arm: f64) -> [DVec3; 4] {
    let s = arm * std::f64::consts::FRAC_1_SQRT_2;
    [
        DVec3::new(s, s, 0.0),
        DVec3::new(-s, s, 0.0),
        DVec3::new(-s, -s, 0.0),
        DVec3::new(s, -s, 0.0),
    ]
}

/// tan 0.6.
const TAN_0_6: f64 = 0.684_136_808_341_692_3;

/// rpm to rad/s.
const RPM: f64 = std::f64::consts::TAU / 60.0;

impl Airframe {
    /// The Crazyflie 2.x (Bitcraze), with the figures of gym-pybullet-drones' `cf2x.urdf`
    /// (J. Panerati et al., 2021), which are Förster's identification ("System Identification of
    /// the Crazyflie 2.0 Nano Quadrocopter", ETH Zürich, 2015): mass 0.027 kg, arm 0.0397 m,
    /// kf 3.16e-10 N/rpm², km 7.94e-12 N·m/rpm², thrust-to-weight 2.25, inertia
    /// (1.4e-5, 1.4e-5, 2.17e-5) kg·m², rotor drag 9.1785e-7 (xy) and 10.311e-7 (z) kg/rad.
    /// Not from those sources (chosen, and said so): a motor lag of 0.02 s both ways, and a body
    /// drag of ½·1.225·1.0·0.0032 m² (a 9 cm × 3.5 cm frontal area, C_d 1).
    pub const CRAZYFLIE: Airframe = {
        let mass = 0.027;
        let kf = 3.16e-10 / (RPM * RPM);
        Airframe {
            name: "crazyflie",
            mass,
            inertia: DVec3::new(1.4e-5, 1.4e-5, 2.17e-5),
            arm: 0.0397,
            kf,
            km: 7.94e-12 / (RPM * RPM),
            // Thrust-to-weight 2.25: 4·kf·Ω_max² = 2.25·m·g.
            rotor_max: 2_273.854_784_485_301_5,
            motor_up: 0.02,
            motor_down: 0.02,
            drag_xy: 9.1785e-7,
            drag_z: 10.311e-7,
            drag_body: 0.5 * 1.225 * 0.0032,
            tilt_max: 0.6,
            tilt_max_tan: TAN_0_6,
            rotors: x_rotors(0.0397),
        }
    };

    /// An X500-class quadrotor (Holybro X500 frame), with the figures of PX4's Gazebo model
    /// `x500` (PX4-Autopilot `Tools/simulation/gz/models/x500*/model.sdf`): mass 2.0 kg,
    /// inertia (0.0217, 0.0217, 0.040) kg·m², rotors at (±0.174, ±0.174) m (arm 0.246 m),
    /// motorConstant 8.54858e-6 N/(rad/s)², momentConstant 0.016 m (km = 0.016·kf),
    /// maxRotVelocity 1000 rad/s (thrust-to-weight 1.74), timeConstantUp 0.0125 s,
    /// timeConstantDown 0.025 s, rotorDragCoefficient 8.06428e-5 (in the rotor plane only).
    /// PX4's model weighs 2.0 kg, more than the "about 1.5 kg" of a bare X500 V2 with a small
    /// battery; we keep the published model whole rather than scale one figure of it. Not from
    /// it: a body drag of ½·1.225·1.0·0.06 m².
    pub const X500: Airframe = {
        let kf = 8.54858e-6;
        let arm = 0.246_073_159_852_918_53;
        Airframe {
            name: "x500",
            mass: 2.0,
            inertia: DVec3::new(0.021_666_666_666_666_67, 0.021_666_666_666_666_67, 0.04),
            arm,
            kf,
            km: 0.016 * kf,
            rotor_max: 1000.0,
            motor_up: 0.0125,
            motor_down: 0.025,
            drag_xy: 8.06428e-5,
            drag_z: 0.0,
            drag_body: 0.5 * 1.225 * 0.06,
            tilt_max: 0.6,
            tilt_max_tan: TAN_0_6,
            rotors: x_rotors(arm),
        }
    };

    /// Every airframe, by name.
    pub const ALL: [Airframe; 2] = [Airframe::CRAZYFLIE, Airframe::X500];

    /// An airframe by its name in scenario files.
    pub fn named(name: &str) -> Option<Airframe> {
        Airframe::ALL.into_iter().find(|a| a.name == name)
    }

    /// Rotor 0..3's position in the body frame.
    pub fn rotor(&self, k: usize) -> DVec3 {
        self.rotors[k]
    }

    /// +1 for a counter-clockwise rotor (seen from above), −1 for a clockwise one.
    pub fn spin(&self, k: usize) -> f64 {
        if k.is_multiple_of(2) { 1.0 } else { -1.0 }
    }

    /// The rotor speed at which four rotors hold the weight.
    pub fn hover_speed(&self) -> f64 {
        (self.mass * super::G / (4.0 * self.kf)).sqrt()
    }

    /// Thrust-to-weight ratio at full rotor speed.
    pub fn thrust_to_weight(&self) -> f64 {
        4.0 * self.kf * self.rotor_max * self.rotor_max / (self.mass * super::G)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_published_figures_hold() {
        let cf = Airframe::CRAZYFLIE;
        assert!(
            (cf.thrust_to_weight() - 2.25).abs() < 1e-3,
            "{}",
            cf.thrust_to_weight()
        );
        // gym-pybullet-drones' hover: 14,468 rpm at g = 9.8, 14,476 at 9.81.
        assert!(
            (cf.hover_speed() / RPM - 14_475.8).abs() < 1.0,
            "{}",
            cf.hover_speed() / RPM
        );
        for a in Airframe::ALL {
            assert!((a.tilt_max.tan() - a.tilt_max_tan).abs() < 1e-15);
        }
        let x = Airframe::X500;
        assert!((x.thrust_to_weight() - 1.743).abs() < 1e-2);
        assert!((x.rotor(0).truncate().length() - x.arm).abs() < 1e-12);
        assert!((x.rotor(0).x - 0.174).abs() < 1e-4);
        assert_eq!(Airframe::named("x500"), Some(x));
        assert_eq!(Airframe::named("nope"), None);
    }
}
