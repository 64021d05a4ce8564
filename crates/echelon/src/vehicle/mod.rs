//! Vehicles with inertia (the scenario's `[vehicle]` and `[environment]` tables).
//!
//! The formation controller (SPEC 4.3) still computes one displacement u per iteration. Under
//! the default `point` model the member moves by exactly u (Eq. 1). Under a physical model the
//! controller moves a *reference* point by u (Eq. 1 again), and the vehicle tracks the
//! reference for `dt` seconds at its inner rate: the position set-point ramps from the old
//! reference to the new one, with u/dt fed forward as velocity, and the vehicle ends wherever
//! its dynamics take it. The reference is what the member broadcasts and senses itself at, but
//! it never runs more than `leash` ahead of where the vehicle believes it is: a vehicle that
//! cannot follow (a gust, a lost motor, saturation) drags its reference, and the swarm sees
//! where it is. Why a reference: the paper's steps are deadbeat for Eq. 1 (the altitude
//! consensus moves a member all the way to its neighbours' mean in one iteration), and closing
//! them on a lagging vehicle's measured position makes a limit cycle (`leash = 0` shows it).
//!
//! - [`point_mass`]: the double integrator, a PD loop on acceleration.
//! - [`quadrotor`] and [`cascade`]: a 6-DoF rigid body integrated by RK4, flown by a PX4-style
//!   cascade; [`airframe`]: the Crazyflie 2.x and an X500.
//! - [`wind`]: a mean wind plus Dryden turbulence.
//! - `fleet` (crate-private): every member's vehicle, its navigation error (GPS-like noise and
//!   a bias random walk) and its gusts, stepped together.
//!
//! **Units.** With a physical model, map units are metres and `dt` is in seconds: λ = 0.1 is a
//! leader speed of λ/dt = 1 m/s, `max_step` 0.3 a member's 3 m/s, ε_r = 1.5 m the formation
//! distance and sensor radius, and the default 1.5 m spacing suits the Crazyflie (0.092 m
//! across) and the X500 (0.5 m across) alike.

pub mod airframe;
pub mod cascade;
pub(crate) mod fleet;
pub mod point_mass;
pub mod quadrotor;
pub mod wind;

use glam::DVec3;

pub use self::airframe::Airframe;
pub use self::cascade::Gains;
pub use self::fleet::VehicleState;
pub use self::point_mass::Limits;

/// Standard gravity, m/s².
pub const G: f64 = 9.81;

/// How members move (`vehicle.model`).
// One per scenario and per fleet, never in a per-member collection: the airframe inline.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug, PartialEq)]
pub enum Model {
    /// Eq. 1's kinematic point, the default: every result without a `[vehicle]` table stands.
    Point,
    /// A double integrator with its loop gains and limits.
    DoubleIntegrator(Limits),
    /// A quadrotor airframe flown by the cascade.
    Quadrotor(Airframe, Gains),
}

impl Model {
    /// The name in scenario files.
    pub fn as_str(&self) -> &'static str {
        match self {
            Model::Point => "point",
            Model::DoubleIntegrator(_) => "double_integrator",
            Model::Quadrotor(..) => "quadrotor",
        }
    }
}

/// The `[vehicle]` table.
#[derive(Clone, Debug, PartialEq)]
pub struct Vehicle {
    /// The motion model; default [`Model::Point`].
    pub model: Model,
    /// The physical models' integration rate, Hz (`vehicle.inner_rate`); default 500. The
    /// formation controller runs every `dt`; each iteration is split into
    /// round(inner_rate·dt) inner steps.
    pub inner_rate: f64,
    /// How far a physical model's reference may run ahead of where the vehicle believes it is,
    /// m (`vehicle.leash`); default 0.3. 0 closes the formation loop on the measured position.
    pub leash: f64,
}

/// The most inner steps a physical model takes in one iteration (`inner_rate · dt`): more would
/// hold one step for minutes, out of reach of an interrupt.
pub const MAX_INNER_STEPS: f64 = 1_000_000.0;

impl Vehicle {
    /// Whether the members have bodies (anything but Eq. 1's point).
    pub fn physical(&self) -> bool {
        self.model != Model::Point
    }

    /// A physical model's inner steps an iteration at step `dt`, if more than
    /// [`MAX_INNER_STEPS`] (the point model has none).
    pub fn too_many_inner_steps(&self, dt: f64) -> Option<f64> {
        let steps = self.inner_rate * dt;
        (self.physical() && steps > MAX_INNER_STEPS).then_some(steps)
    }
}

impl Default for Vehicle {
    fn default() -> Self {
        Vehicle {
            model: Model::Point,
            inner_rate: 500.0,
            leash: 0.3,
        }
    }
}

/// The `[environment]` table: what the air and the sensors do. Default: still air, perfect
/// navigation.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Environment {
    /// Mean wind, world, m/s (`environment.wind`); quadrotor only.
    pub wind: DVec3,
    /// Dryden turbulence's W₂₀, m/s (`environment.turbulence`: "none", "light", "moderate",
    /// "severe" or a speed); 0 for none; quadrotor only.
    pub turbulence: f64,
    /// The altitude the turbulence's scales are taken at, m (`environment.turbulence_altitude`);
    /// default the flight altitude z*.
    pub turbulence_altitude: Option<f64>,
    /// Standard deviation of the white part of each member's position error, per axis, m
    /// (`environment.gps_sigma`).
    pub gps_sigma: f64,
    /// The bias random walk's intensity, m/√s per axis (`environment.gps_walk`): the bias
    /// moves by a normal draw of σ = gps_walk·√dt every iteration, from zero.
    pub gps_walk: f64,
}

impl Environment {
    /// Whether anything moves the air.
    pub fn windy(&self) -> bool {
        self.wind != DVec3::ZERO || self.turbulence > 0.0
    }

    /// Whether members' knowledge of their own position is imperfect.
    pub fn noisy(&self) -> bool {
        self.gps_sigma > 0.0 || self.gps_walk > 0.0
    }
}
