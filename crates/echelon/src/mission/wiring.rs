//! The stages wired to [`Mission`]'s state: each method hands one stage the parts of the state
//! it takes, borrowed field by field, and nothing else.

use glam::DVec3;

use super::control::{self, Command};
use super::course::{Course, Reshape};
use super::record::{self, Recording};
use super::regime::{self, LeadInputs};
use super::sense::{self, Seen, Views};
use super::state::SwarmState;
use super::{Mission, errors, flock, integrate, lead, membership, phase};

impl Mission {
    pub(super) fn exchange(&mut self, t: u64) {
        let (seed, eps) = (self.scenario.seed, self.scenario.params.epsilon_r);
        let leader = self.leader.as_mut();
        self.exchange
            .run(t, &mut self.radio, &mut self.swarm, leader, seed, eps);
        if let (Some(c), super::exchange::Exchange::Replica(r)) =
            (&mut self.consensus, &mut self.exchange)
        {
            r.said(c);
            // Dropped, its member follows the formation's anchor as the members said it, so
            // that it re-forms with them in one frame when they take it back.
            let (s, f) = (&self.swarm, &self.formed.formation);
            if let Some(anchor) = c.said_anchor(&s.status, f) {
                leader.agree(anchor);
            }
        }
        if let Some(c) = &mut self.consensus {
            let s = &self.swarm;
            let f = &self.formed.formation;
            let claims = (self.exchange.claimed()).map(|positions| super::consensus::Claims {
                lies: &s.lies,
                positions,
            });
            c.receive(
                t,
                &self.radio,
                &s.status,
                &s.position,
                claims,
                f,
                &self.scenario.params,
            );
            // Its own state was in the tick, which every member heard: they have fresh news of
            // it now (what it reads when they take it back after dropping it).
            if let super::exchange::Exchange::Replica(r) = &self.exchange
                && let Some(own) = c.only.map(|o| o.own)
                && r.own_carried()
            {
                c.heard_by_all(own, t);
            }
        }
    }

    pub(super) fn membership(&mut self, t: u64) {
        let Mission {
            scenario,
            swarm,
            formed,
            leader,
            radio,
            course,
            log,
            phase,
            consensus,
            fleet,
            ..
        } = self;
        let SwarmState {
            position,
            status,
            dropped,
            ..
        } = swarm;
        let mut r = Reshape {
            scenario,
            positions: position,
            status,
            leader: leader.as_ref(),
            formed,
            log,
            fleet: fleet.as_ref(),
        };
        let consensus = consensus.as_mut();
        membership::update(t, *phase, radio, consensus, dropped, course, &mut r);
        if scenario.subswarms.yields && log.running() {
            membership::yield_round(t, formed, scenario, log);
        }
    }

    /// Each member's view of this step (and the bodies indexed again if anything moved since
    /// the last record).
    pub(super) fn sense(&mut self) {
        let eps = self.scenario.params.epsilon_r;
        if self.swarm.touched {
            self.views.index_bodies(&self.swarm, eps);
            self.swarm.touched = false;
            // Someone's state changed since the record: its φ are not the views'.
            self.recorder.phis_seen = None;
        }
        let Views {
            heard,
            pushed,
            epoch,
            index,
        } = &mut self.views;
        let params = &self.scenario.params;
        let members = self.formed.formation.members();
        sense::know(index, &self.radio, self.leader.as_ref(), params, members);
        let flows = self.formed.regime.flows();
        sense::know_near(index, &self.radio, flows, &self.scenario.obstacles, eps);
        let seen = Seen::new(
            &self.swarm,
            &self.formed,
            self.leader.as_ref(),
            &self.radio,
            &self.scenario,
            index,
            self.consensus.as_ref(),
        );
        sense::build(heard, pushed, &mut self.chunks, &seen);
        *epoch = self.formed.epoch;
    }

    pub(super) fn measure_phis(&mut self) {
        let v = &self.views;
        let seen = seen!(self);
        if self.recorder.phis_seen != Some(self.formed.epoch) {
            errors::measure(
                &mut self.errors,
                &v.heard,
                &v.pushed,
                &mut self.chunks,
                &seen,
                self.flock.as_ref().map(|f| &f.lattice),
            );
            return;
        }
        // Every view holds the truth the record measured (see `Recording::views_are_true`).
        if self.recorder.phis_apart {
            // The record left them in the spare buffer, which takes the last step's in turn.
            let errors::Errors {
                phis,
                held,
                scratch,
                ..
            } = &mut self.errors;
            std::mem::swap(phis, scratch);
            for ((phi, held), &pushed) in phis.iter_mut().zip(held.iter_mut()).zip(&v.pushed) {
                (*phi, *held) = errors::parted(*phi, pushed);
            }
        } else if self.formed.regime.flows() {
            let errors::Errors { phis, held, .. } = &mut self.errors;
            let phis = phis
                .iter_mut()
                .zip(held.iter_mut())
                .zip(&self.recorder.phis);
            for (((phi, held), &recorded), &pushed) in phis.zip(&v.pushed) {
                (*phi, *held) = errors::parted(recorded, pushed);
            }
        } else {
            // No member is pushed (see `sense::build`).
            self.errors.phis.copy_from_slice(&self.recorder.phis);
        }
        // Tests run with debug assertions: each step holds it to the views' own φ.
        #[cfg(debug_assertions)]
        {
            // The spare buffer, not a clone: the allocation test runs with debug assertions.
            let mut reused = std::mem::take(&mut self.errors.spare);
            reused.clone_from(&self.errors.phis);
            errors::measure(
                &mut self.errors,
                &v.heard,
                &v.pushed,
                &mut self.chunks,
                &seen,
                self.flock.as_ref().map(|f| &f.lattice),
            );
            let same = reused
                .iter()
                .zip(&self.errors.phis)
                .all(|(a, b)| a.to_bits() == b.to_bits());
            assert!(same, "recorded φ are not the views'");
            self.errors.spare = reused;
        }
    }

    /// Distributed coordination: each member's own E and altitude error from its φ_i.
    pub(super) fn own_errors(&mut self) {
        if let Some(c) = &mut self.consensus {
            let s = &self.swarm;
            let f = &self.formed.formation;
            c.measure(
                &self.errors.phis,
                &s.status,
                &s.position,
                f,
                &self.scenario.params,
            );
        }
    }

    pub(super) fn hold(&mut self) -> regime::Hold {
        self.own_errors();
        let vl = self.leader.virtual_leader();
        let mut hold = errors::hold(
            &mut self.errors,
            &mut self.formed,
            vl,
            &self.scenario.params,
        );
        if let Some(c) = &self.consensus {
            // The phase changes when the last member's own estimates say so; the leader UAV
            // paces itself by its own.
            let f = &self.formed.formation;
            let (error, altitude) = c.readiness(&self.swarm.status, f);
            hold.error = error;
            hold.worst = error;
            hold.altitude = Some(altitude);
            hold.pace = match self.leader.uav() {
                Some(l) => c.acts_on[l].0,
                None => error,
            };
        }
        if let Some(flock) = &mut self.flock {
            // The γ-agent flies on regardless (no 2 % rule), and the phases wait for the flock
            // to settle instead of for E under the threshold.
            hold.pace = 0.0;
            let (s, f) = (&self.swarm, &self.formed.formation);
            let one = flock::connected(&s.position, &s.status, f.members(), &flock.lattice);
            hold.settled = flock.settle(hold.error, self.scenario.params.error_threshold, one);
        }
        hold
    }

    pub(super) fn reshape(&mut self) -> (&mut Course, Reshape<'_>) {
        let Mission {
            scenario,
            swarm,
            formed,
            leader,
            course,
            log,
            fleet,
            ..
        } = self;
        let r = Reshape {
            scenario,
            positions: &swarm.position,
            status: &swarm.status,
            leader: &**leader,
            formed,
            log,
            fleet: fleet.as_ref(),
        };
        (course, r)
    }

    pub(super) fn advance_phase(&mut self, t: u64, hold: &regime::Hold) -> bool {
        let mut phase = self.phase;
        let (course, mut r) = self.reshape();
        let going = phase::advance(t, &mut phase, hold, course, &mut r);
        self.phase = phase;
        going
    }

    pub(super) fn lead(&mut self, t: u64, hold: &regime::Hold) -> Option<DVec3> {
        let phase = self.phase;
        let vl = self.leader.virtual_leader();
        let (course, mut r) = self.reshape();
        let step = lead::leader_step(t, phase, hold, course, &mut r)?;
        if let Some(c) = self.consensus.as_mut().filter(|c| c.vlt) {
            let own = lead::Own {
                t,
                status: &self.swarm.status,
                formed: &self.formed,
                course: &self.course,
                scenario: &self.scenario,
            };
            let step = lead::own_steps(phase, c, &own);
            if step.is_none() {
                self.log.fail(t - 1, "non-finite leader step".into());
            }
            return step;
        }
        if let Some(vl) = vl {
            let inputs = LeadInputs {
                step,
                phis: &self.errors.phis,
                pushed: &self.views.pushed,
                virtual_leader: vl,
                params: &self.scenario.params,
            };
            lead::subswarm_steps(&mut self.formed, inputs);
        }
        Some(step)
    }

    /// Returns how many pull/push terms hit the paper potential's singularity.
    pub(super) fn control(&mut self, t: u64, command: Command) -> u32 {
        // A squeeze or a restore in the lead stage re-shaped the formation: new views.
        if self.views.epoch != self.formed.epoch {
            self.sense();
        }
        // A flock with inertia agrees on its members' velocities.
        if let Some(flock) = &mut self.flock
            && self.scenario.vehicle.physical()
        {
            flock.track(&self.swarm.position, self.scenario.params.dt);
        }
        let seen = seen!(self);
        let singular = control::run(
            t,
            command,
            &mut self.next,
            &self.errors.phis,
            &self.views.heard,
            &mut self.chunks,
            &seen,
            &self.motion,
            self.flock.as_ref(),
        );
        if !self.commands.is_empty() {
            self.take_over();
        }
        singular
    }

    pub(super) fn integrate(&mut self, t: u64, command: Command, singular: u32) {
        let step = match command {
            Command::Fly(step) => step,
            Command::Hold => DVec3::ZERO,
        };
        self.leader.advance(step);
        if let Some(c) = &mut self.consensus {
            let f = &self.formed.formation;
            c.advance(&self.swarm.status, f, &self.scenario.params);
            if let Some(mean) = c.vlt.then(|| c.mean(&self.swarm.status, f)).flatten() {
                self.leader.agree(mean);
            }
        }
        self.exchange
            .settle(&mut self.next, &self.swarm, self.leader.as_mut());
        self.formed
            .regime
            .advance(matches!(command, Command::Fly(_)));
        self.fence_steps();
        let broken = match &mut self.fleet {
            Some(f) => f.fly(
                &mut self.next,
                &mut self.swarm.position,
                &self.swarm.status,
                &self.swarm.motor_lost,
            ),
            None => Vec::new(),
        };
        let p = &self.scenario.params;
        let moved = integrate::Moved {
            next: &self.next,
            singular,
            broken: &broken,
            limit: integrate::step_limit(p, self.scenario.vehicle.physical()),
        };
        integrate::guard(t, moved, &mut self.swarm, &mut self.log);
        if let Command::Fly(_) = command {
            self.swarm.phi_previous.copy_from_slice(&self.errors.phis);
        }
    }

    /// Each flying member fences its own step, as its autopilot would (see
    /// [`crate::geofence::keep`]), a body radius clear.
    fn fence_steps(&mut self) {
        let fences = &self.scenario.geofences;
        if fences.is_empty() {
            return;
        }
        let margin = self.scenario.params.uav_radius;
        let (s, obstacles) = (&self.swarm, &self.scenario.obstacles);
        for (i, next) in self.next.iter_mut().enumerate() {
            if s.status[i] == crate::world::Status::Crashed {
                continue;
            }
            *next = crate::geofence::keep_clear(fences, obstacles, s.position[i], *next, margin);
        }
    }

    /// The start of a step: under a vehicle model or with navigation error, each member's
    /// position becomes its reference (the integration puts the truth back).
    pub(super) fn navigate(&mut self) {
        if let Some(f) = &mut self.fleet {
            f.observe(&mut self.swarm.position, &self.swarm.status);
            self.swarm.touched |= f.hides_truth();
            if f.hides_truth() {
                f.lags(&mut self.swarm.lag);
            }
        }
    }

    pub(super) fn record(&mut self, t: u64) {
        let p = &self.scenario.params;
        let views_are_true = self.leader.virtual_leader().is_some()
            && self.radio.is_perfect()
            && p.comm_range == f64::INFINITY
            && !p.resilient
            && self.consensus.is_none()
            && self.fleet.as_ref().is_none_or(|f| !f.hides_truth())
            && self.swarm.lies.iter().all(Option::is_none)
            && self.flock.is_none();
        let r = Recording {
            t,
            phase: self.phase,
            swarm: &self.swarm,
            formed: &self.formed,
            virtual_leader: self.leader.virtual_leader(),
            anchor: self.leader.anchor(&self.swarm.position),
            params: &self.scenario.params,
            obstacles: &self.scenario.obstacles,
            fences: &self.scenario.geofences,
            views_are_true,
            lattice: self.flock.as_ref().map(|f| &f.lattice),
            spawn: self.scenario.given_positions(),
        };
        if self.phase == crate::record::Phase::Flight {
            self.course
                .task
                .observe(&self.swarm.position, &self.swarm.status);
        }
        record::row(
            &mut self.recorder,
            &mut self.log,
            &mut self.views,
            &mut self.chunks,
            &mut self.errors.scratch,
            &r,
        );
        self.swarm.touched = false;
    }
}
