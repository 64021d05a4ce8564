//! Every member's vehicle, stepped together once per iteration, with its navigation error and
//! its gusts. Each member draws from its own random stream (the scenario's seed, stream = the
//! member), so the bits are the same at any thread count.

use std::fmt;

use glam::DVec3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::cascade::{Cascade, Setpoint};
use super::point_mass::PointMass;
use super::quadrotor::{Air, Body, rk4};
use super::wind::{Dryden, Gust, normal3, to_world};
use super::{Environment, Model, Vehicle};
use crate::world::Status;

/// A member's vehicle state beyond its position, for `vehicle.csv`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VehicleState {
    /// m/s, world.
    pub velocity: DVec3,
    /// Roll, pitch, yaw (Z-Y-X Euler angles), rad; zero for a double integrator.
    pub attitude: DVec3,
    /// Rotor speeds, rad/s (quadrotor only).
    pub rotors: Option<[f64; 4]>,
    /// The member's navigation error this iteration (believed − true position), m.
    pub nav_error: DVec3,
    /// The reference the vehicle tracks (what the formation controller moves), m.
    pub reference: DVec3,
}

/// Why a vehicle left its envelope.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Broken {
    NonFinite,
    /// Tilt, rad.
    Tilted(f64),
    /// Impact speed, m/s.
    Ground(f64),
    /// Rotor speed over the limit, rad/s.
    Rotor(f64),
    /// On the ground with a stopped motor: it cannot take off again.
    Downed,
}

impl fmt::Display for Broken {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Broken::NonFinite => write!(f, "non-finite vehicle state"),
            Broken::Tilted(a) => write!(f, "tilted {:.1}°, past 90°", a.to_degrees()),
            Broken::Ground(v) => write!(f, "hit the ground at {v:.2} m/s"),
            Broken::Rotor(w) => write!(f, "rotor at {w:.0} rad/s, past its limit"),
            Broken::Downed => write!(f, "on the ground with a stopped motor"),
        }
    }
}

/// Ground contact faster than this (m/s, downward) is a crash.
const IMPACT: f64 = 2.0;

#[derive(Clone, Debug)]
enum Dynamics {
    Kinematic,
    Double(PointMass),
    Quad(Body, Cascade),
}

#[derive(Clone, Debug)]
struct Member {
    /// The navigation error's stream (stream 2i of the seed's).
    rng: ChaCha8Rng,
    /// The gusts' own stream (2i + 1), so that turning turbulence on leaves the navigation
    /// error's draws as they were; none in still air.
    gust_rng: Option<Box<ChaCha8Rng>>,
    dynamics: Dynamics,
    bias: DVec3,
    /// Believed − true position, this iteration.
    error: DVec3,
    gust: Gust,
    broken: Option<Broken>,
}

/// The swarm's vehicles (none is built for the point model in perfect air and navigation).
#[derive(Clone, Debug)]
pub(crate) struct Fleet {
    model: Model,
    env: Environment,
    dryden: Option<Dryden>,
    members: Vec<Member>,
    /// True positions at the start of this iteration.
    truth: Vec<DVec3>,
    /// Each member's reference: the point the formation controller moves (Eq. 1), which the
    /// vehicle tracks, kept within `leash` of where the vehicle believes it is.
    reference: Vec<DVec3>,
    leash: f64,
    substeps: usize,
    dt: f64,
}

impl Fleet {
    /// The fleet for these members, or `None` when Eq. 1 alone describes them.
    pub fn new(
        vehicle: &Vehicle,
        env: &Environment,
        altitude: f64,
        dt: f64,
        seed: u64,
        start: &[DVec3],
    ) -> Option<Fleet> {
        if !vehicle.physical() && !env.noisy() {
            return None;
        }
        let dryden = (env.turbulence > 0.0).then(|| {
            let h = env.turbulence_altitude.unwrap_or(altitude);
            Dryden::new(env.turbulence, h, env.wind.length())
        });
        let members = start
            .iter()
            .enumerate()
            .map(|(i, &p)| {
                let stream = |k: u64| {
                    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x7E41_C1E5_0000_0003);
                    rng.set_stream(2 * i as u64 + k);
                    rng
                };
                let mut gust_rng = dryden.as_ref().map(|_| Box::new(stream(1)));
                let gust = match (&dryden, &mut gust_rng) {
                    (Some(d), Some(rng)) => Gust::start(d, rng.as_mut()),
                    _ => Gust::default(),
                };
                let rng = stream(0);
                let dynamics = match &vehicle.model {
                    Model::Point => Dynamics::Kinematic,
                    Model::DoubleIntegrator(_) => Dynamics::Double(PointMass {
                        position: p,
                        velocity: DVec3::ZERO,
                    }),
                    Model::Quadrotor(frame, _) => {
                        Dynamics::Quad(Body::hovering(p, frame), Cascade::default())
                    }
                };
                Member {
                    rng,
                    gust_rng,
                    dynamics,
                    bias: DVec3::ZERO,
                    error: DVec3::ZERO,
                    gust,
                    broken: None,
                }
            })
            .collect();
        Some(Fleet {
            model: vehicle.model.clone(),
            env: env.clone(),
            dryden,
            members,
            truth: start.to_vec(),
            reference: start.to_vec(),
            // A point goes where it is told: its reference is what it believes, no leash.
            leash: if vehicle.physical() {
                vehicle.leash
            } else {
                0.0
            },
            // ceil: an inner step never longer than 1/inner_rate.
            substeps: ((vehicle.inner_rate * dt).ceil() as usize).max(1),
            dt,
        })
    }

    /// Whether members believe anything but the truth about themselves.
    fn noisy(&self) -> bool {
        self.env.noisy()
    }

    /// Whether the formation sees anything but the members' true positions.
    pub fn hides_truth(&self) -> bool {
        self.noisy() || self.leash > 0.0
    }

    /// The start of an iteration: `position` holds the truth; each flying member draws its
    /// navigation error, and `position` then holds its reference, brought within the leash of
    /// where it believes it is (the crashed keep the truth).
    pub fn observe(&mut self, position: &mut [DVec3], status: &[Status]) {
        self.truth.copy_from_slice(position);
        let walk = self.env.gps_walk * self.dt.sqrt();
        let sigma = self.env.gps_sigma;
        let (noisy, hides) = (self.noisy(), self.hides_truth());
        let members = self.members.iter_mut().zip(&mut self.reference);
        for (((m, r), p), s) in members.zip(position).zip(status) {
            if *s == Status::Crashed {
                continue;
            }
            if noisy {
                m.bias += normal3(&mut m.rng) * walk;
                m.error = m.bias + normal3(&mut m.rng) * sigma;
            }
            let believed = *p + m.error;
            *r = believed + (*r - believed).clamp_length_max(self.leash);
            if hides {
                *p = *r;
            }
        }
    }

    /// Flies one iteration: `next` holds each member's commanded position (its reference,
    /// `position`, plus its step), which becomes its new reference; `next` then becomes where
    /// its vehicle truly ends, and `position` is put back to the truth at the start, so that
    /// the guard measures true steps. A crashed member's vehicle stays where it fell. Returns
    /// the members whose vehicle left its envelope.
    pub fn fly(
        &mut self,
        next: &mut [DVec3],
        position: &mut [DVec3],
        status: &[Status],
        motor_lost: &[bool],
    ) -> Vec<(usize, Broken)> {
        let (model, env, dryden) = (&self.model, &self.env, self.dryden.as_ref());
        let (n, dt) = (self.substeps, self.dt);
        self.members
            .par_iter_mut()
            .with_min_len(32)
            .zip(next.par_iter_mut())
            .zip(self.reference.par_iter_mut())
            .zip(self.truth.par_iter())
            .zip(status.par_iter().zip(motor_lost.par_iter()))
            .for_each(|((((m, next), reference), truth), (s, lost))| {
                if *s == Status::Crashed {
                    *next = *truth;
                    *reference = *truth;
                    return;
                }
                let from = *reference;
                // A non-finite command (a member taken over with one) leaves the reference; the
                // guard takes the member out.
                if next.is_finite() {
                    *reference = *next;
                }
                *next = m.fly(
                    model,
                    env,
                    dryden,
                    (from, *next - from),
                    *truth,
                    *lost,
                    n,
                    dt,
                );
            });
        position.copy_from_slice(&self.truth);
        let mut broken = Vec::new();
        for (i, m) in self.members.iter_mut().enumerate() {
            if let Some(b) = m.broken.take() {
                broken.push((i, b));
            }
        }
        broken
    }

    /// How far each member's reference is from where it believes its vehicle to be, this
    /// iteration (after [`Fleet::observe`]), into `out`.
    pub fn lags(&self, out: &mut Vec<f64>) {
        out.clear();
        let believed = (0..self.truth.len()).map(|i| self.believed(i));
        out.extend(
            self.reference
                .iter()
                .zip(believed)
                .map(|(r, b)| (*r - b).length()),
        );
    }

    /// Where member i believes its vehicle is this iteration (after [`Fleet::observe`]): the
    /// truth plus its navigation error, where its reference may run up to the leash ahead.
    pub fn believed(&self, i: usize) -> DVec3 {
        self.truth[i] + self.members[i].error
    }

    /// Member i's vehicle state, for `vehicle.csv`.
    pub fn state(&self, i: usize) -> VehicleState {
        let m = &self.members[i];
        let (velocity, attitude, rotors) = match &m.dynamics {
            Dynamics::Kinematic => (DVec3::ZERO, DVec3::ZERO, None),
            Dynamics::Double(p) => (p.velocity, DVec3::ZERO, None),
            Dynamics::Quad(b, _) => {
                let (yaw, pitch, roll) = b.attitude.to_euler(glam::EulerRot::ZYX);
                (b.velocity, DVec3::new(roll, pitch, yaw), Some(b.rotors))
            }
        };
        VehicleState {
            velocity,
            attitude,
            rotors,
            nav_error: m.error,
            reference: self.reference[i],
        }
    }
}

impl Member {
    /// Flies `dt`: the set-point ramps from `from` to `from + u`, u/dt fed forward. Returns the
    /// true position.
    #[allow(clippy::too_many_arguments)]
    fn fly(
        &mut self,
        model: &Model,
        env: &Environment,
        dryden: Option<&Dryden>,
        (from, u): (DVec3, DVec3),
        truth: DVec3,
        motor_lost: bool,
        n: usize,
        dt: f64,
    ) -> DVec3 {
        let h = dt / n as f64;
        let velocity = u / dt;
        let target = |k: usize| Setpoint {
            position: from + u * ((k + 1) as f64 / n as f64),
            velocity,
        };
        match (&mut self.dynamics, model) {
            (Dynamics::Kinematic, _) => truth + u,
            (Dynamics::Double(p), Model::DoubleIntegrator(limits)) => {
                for k in 0..n {
                    let before = *p;
                    p.step(target(k), p.position + self.error, limits, h);
                    if !p.position.is_finite() || !p.velocity.is_finite() {
                        *p = before;
                        self.broken = Some(Broken::NonFinite);
                        break;
                    }
                    if p.position.z < 0.0 {
                        p.position.z = 0.0;
                        p.velocity.z = p.velocity.z.max(0.0);
                    }
                }
                p.position
            }
            (Dynamics::Quad(body, cascade), Model::Quadrotor(frame, gains)) => {
                for k in 0..n {
                    let mut wind = env.wind;
                    if let (Some(d), Some(rng)) = (dryden, &mut self.gust_rng) {
                        let gust = self.gust.step(d, normal3(rng.as_mut()), h);
                        wind += to_world(env.wind, gust);
                    }
                    let mut cmd = cascade.command(
                        frame,
                        gains,
                        target(k),
                        body.position + self.error,
                        body,
                        h,
                    );
                    if motor_lost {
                        cmd[0] = 0.0;
                    }
                    let before = *body;
                    *body = rk4(body, &cmd, frame, Air { wind, drag: true }, h);
                    if !body.is_finite() {
                        // Kept at its last finite state: vehicle.csv never shows a NaN.
                        *body = before;
                        self.broken = Some(Broken::NonFinite);
                        break;
                    }
                    if body.position.z < 0.0 {
                        let impact = -body.velocity.z;
                        *body = Body {
                            position: body.position.with_z(0.0),
                            velocity: DVec3::ZERO,
                            rates: DVec3::ZERO,
                            ..*body
                        };
                        if impact > IMPACT {
                            self.broken = Some(Broken::Ground(impact));
                            break;
                        }
                        // Softly, on three rotors (a large airframe rests level instead of
                        // flipping): it never flies again, and the swarm must not wait for it.
                        if motor_lost {
                            self.broken = Some(Broken::Downed);
                            break;
                        }
                    }
                    let fastest = body.rotors.iter().copied().fold(0.0, f64::max);
                    self.broken = if (body.attitude * DVec3::Z).z < 0.0 {
                        // Tilted past 90°: the body's z axis points below the horizon.
                        Some(Broken::Tilted(body.tilt()))
                    } else if fastest > frame.rotor_max * (1.0 + 1e-9) {
                        Some(Broken::Rotor(fastest))
                    } else {
                        None
                    };
                    if self.broken.is_some() {
                        break;
                    }
                }
                body.position
            }
            _ => unreachable!("a member's dynamics follow the fleet's model"),
        }
    }
}
