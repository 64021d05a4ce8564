//! Distributed coordination (`params.coordination = "distributed"`; the README's "Distributed
//! coordination"): every member keeps its own estimate of the three quantities the paper's
//! reading computes once for the swarm, from what its neighbours tell it and nothing else.
//!
//! - **The virtual leader.** Each member averages its estimate with those it received (Eqs.
//!   2–3, equal weights over itself and the formation members it hears), then moves it by the
//!   leader step it computes itself from its own estimate of E.
//! - **E.** Max-consensus with a freshness horizon: a member keeps the largest value among its
//!   own φ_i/ε_r and what its neighbours said, each aged by the iterations since it was measured;
//!   a value older than `error_horizon` is dropped, so the estimate falls again once the swarm
//!   has recovered. The altitude error of the gathering rides along the same way.
//! - **Losses.** Heartbeat gossip: each member keeps, for every member, the last iteration it
//!   knows that member was heard (by itself or, through what its neighbours said, by anyone),
//!   and suspects one silent past `heartbeat_timeout`. The first notice spreads with its
//!   iteration (the earliest wins), and every member re-forms at that iteration plus
//!   `agreement_window`: one deadline, so all who know re-form at once, by the same rule, to the
//!   same slots.
//!
//! What a member sends (its position goes over the radio as in the centralised mode) is its
//! estimate, its two max-consensus values with their ages, and its heartbeat and notice rows.
//! The simulator keeps what every member said at each of the last iterations, so that a
//! receiver reads the message it actually got: the one sent at the iteration its radio says.

use std::collections::VecDeque;

use glam::DVec3;

mod byzantine;
mod course;
mod heartbeat;
mod saying;
mod window;

pub(crate) use self::byzantine::Claims;
pub(crate) use self::course::Route;
pub use self::saying::Saying;

use self::byzantine::Scratch;
use self::heartbeat::{Heartbeats, Keepers, Spreading, Timing};
use self::window::Window;
use super::lead::Patience;
use crate::formation::Formation;
use crate::metrics::Agreement;
use crate::params::Params;
use crate::radio::{Radio, Received};
use crate::topology::linked;
use crate::tracking::Steering;
use crate::world::Status;

/// Iterations of its own steps a member remembers, to carry a late message forward by them.
const TRAVEL_MEMORY: usize = 256;

/// What every member said at the start of one iteration.
#[derive(Clone, Debug, Default)]
struct Said {
    t: u64,
    estimate: Vec<DVec3>,
    travelled: Vec<DVec3>,
    error: Window,
    altitude: Window,
    heartbeats: Heartbeats,
}

/// Every member's estimates, and what they said.
#[derive(Clone, Debug)]
pub(crate) struct Consensus {
    n: usize,
    /// The members hold virtual-leader estimates (VLT; LT follows a UAV).
    pub vlt: bool,
    pub estimate: Vec<DVec3>,
    /// Each member's own leader step this iteration (zero outside lead..integrate).
    pub step: Vec<DVec3>,
    /// The sum of each member's own steps: how far what it received has moved since.
    travelled: Vec<DVec3>,
    /// `travel[(t % TRAVEL_MEMORY) * n + i]`: member i's `travelled` at the start of step t.
    travel: Vec<DVec3>,
    /// The iteration now (the last that spoke).
    now: u64,
    pub error: Window,
    pub altitude: Window,
    /// What each member acts on this step: its estimates of E and of the altitude error as it
    /// heard them (its own of the last step among them), before its own φ_i of this step is
    /// merged in for what it says next. Acting on what was heard, members that heard the same
    /// act alike: in a complete graph every one paces the virtual leader identically.
    pub acts_on: Vec<(f64, f64)>,
    /// Each member's own E and altitude error, as it last measured them.
    own: Vec<(f64, f64)>,
    /// The resilient mode: what is heard is filtered (see [`byzantine`]), and a member's
    /// readiness counts its own errors beside what it acts on.
    resilient: bool,
    heartbeats: Heartbeats,
    said: VecDeque<Said>,
    keep: usize,
    timing: Timing,
    /// `error_horizon` beyond the link's delay: the freshness horizon of E for a member that
    /// hears everyone; one further link's delay for each link further its news comes from.
    horizon: u64,
    /// Each member's course along the planned path: its own steering and next waypoint.
    steering: Vec<Steering>,
    waypoint: Vec<usize>,
    patience: Vec<Patience>,
    route: Vec<DVec3>,
    route_plan: u64,
    spreading: Vec<Spreading>,
    pub agreement: Agreement,
    /// How many rows in a row the estimates of the virtual leader, and of E, have been apart.
    apart: (u64, u64),
    /// A networked member's process flying only itself: it keeps its own estimates alone (and
    /// the leader UAV's E, under LT), and the others' are what they said
    /// ([`Consensus::hear`]). `None`: every member's (the simulator, and a replica).
    pub only: Option<Solo>,
    scratch: Scratch,
}

/// Whose estimates a networked member's process that flies only itself keeps.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Solo {
    /// Its own member.
    pub own: usize,
    /// LT: the leader UAV, whose E paces the leader's step that every follower feeds forward.
    pub leader: Option<usize>,
}

impl Solo {
    /// Whether member i's estimates are kept.
    pub fn keeps(self, i: usize) -> bool {
        i == self.own || self.leader == Some(i)
    }

    /// Whether member i's estimates are kept by a table flying `only` (everyone's: `None`).
    pub fn kept(only: Option<Solo>, i: usize) -> bool {
        only.is_none_or(|o| o.keeps(i))
    }
}

impl Consensus {
    /// Everyone starts from the same estimate (the virtual leader every member computes from
    /// the spawn all heard at iteration 0), `virtual_leader` (`None` for LT); `latency` is the
    /// link's largest delay, iterations.
    pub fn new(n: usize, virtual_leader: Option<DVec3>, params: &Params, latency: u64) -> Self {
        // Both spans count beyond the link's own delay: a message is that much older on arrival.
        let horizon = params.error_horizon + latency;
        let widest = horizon + (n as u64).saturating_sub(1) * (1 + latency);
        let keep = (latency + 2) as usize;
        Consensus {
            n,
            vlt: virtual_leader.is_some(),
            estimate: vec![virtual_leader.unwrap_or_default(); n],
            step: vec![DVec3::ZERO; n],
            travelled: vec![DVec3::ZERO; n],
            travel: vec![DVec3::ZERO; n * TRAVEL_MEMORY],
            now: 0,
            error: Window::new(n, widest),
            altitude: Window::new(n, widest),
            acts_on: vec![(0.0, 0.0); n],
            own: vec![(0.0, 0.0); n],
            resilient: params.resilient,
            heartbeats: Heartbeats::new(n),
            said: VecDeque::with_capacity(keep + 1),
            keep,
            timing: Timing {
                timeout: params.heartbeat_timeout,
                latency,
                window: params.agreement_window,
            },
            horizon,
            steering: vec![Steering::default(); n],
            waypoint: vec![0; n],
            patience: vec![Patience::default(); n],
            route: Vec::new(),
            route_plan: u64::MAX,
            spreading: Vec::new(),
            agreement: Agreement::default(),
            apart: (0, 0),
            only: None,
            scratch: Scratch::default(),
        }
    }

    /// The formation's active members whose estimates this table keeps, ascending (see
    /// [`Consensus::only`]).
    fn active<'a>(
        &self,
        formation: &'a Formation,
        status: &'a [Status],
    ) -> impl Iterator<Item = usize> + Clone + 'a {
        let keepers = Keepers {
            status,
            formation,
            only: self.only,
        };
        keepers.each()
    }

    /// What every member says at the start of step t (its state after step t − 1).
    fn speak(&mut self, t: u64) {
        let mut said = if self.said.len() >= self.keep {
            self.said.pop_back().expect("kept")
        } else {
            Said::default()
        };
        said.t = t;
        let n = self.n;
        let at = (t as usize % TRAVEL_MEMORY) * n;
        self.travel[at..at + n].copy_from_slice(&self.travelled);
        self.now = t;
        said.estimate.clone_from(&self.estimate);
        said.travelled.clone_from(&self.travelled);
        said.error.clone_from(&self.error);
        said.altitude.clone_from(&self.altitude);
        said.heartbeats.clone_from(&self.heartbeats);
        said.heartbeats.said();
        self.said.push_front(said);
    }

    /// Step t's receipt: every active member takes in what reached it this step (fresh,
    /// linked): heartbeats and notices, the estimates of E, and the formation members'
    /// virtual-leader estimates, averaged with its own (a formation member) or without it (one
    /// dropped from the formation, which follows and does not pull). `claims`: where the
    /// members said they were, when one lies (its estimates lie too, see [`byzantine`]); the
    /// resilient mode filters what is heard.
    #[allow(clippy::too_many_arguments)]
    pub fn receive(
        &mut self,
        t: u64,
        radio: &Radio,
        status: &[Status],
        position: &[DVec3],
        claims: Option<Claims>,
        formation: &Formation,
        params: &Params,
    ) {
        self.speak(t);
        if let (Some(c), Some(said)) = (claims, self.said.front_mut()) {
            said.lie(c, position, params.epsilon_r, params.altitude);
        }
        let (resilient, f) = (params.resilient, params.resilient_f as usize);
        let n = self.n;
        let only = self.only;
        let keeps = |i: usize| status[i] == Status::Active && Solo::kept(only, i);
        for i in (0..n).filter(|&i| keeps(i)) {
            let x = position[i];
            self.heartbeats.itself(i, t);
            // Its own values age by one.
            self.error.age(i);
            self.altitude.age(i);
            let (own, moved) = (self.estimate[i], self.travelled[i]);
            // Summed in member order, its own in its place: members that heard the same hold
            // the same, bit for bit, even where what they heard differed (one late state had
            // parted them for good in the last digits, and each re-forms round its own). One
            // dropped from the formation follows the formation's estimate and does not pull
            // it (its own counts for no one while it hears a member): taken back, it holds
            // the estimate the others hold.
            let member = formation.contains(i);
            let (mut sum, mut count) = (DVec3::ZERO, 0.0);
            for j in 0..n {
                if j == i {
                    if member {
                        sum += own;
                        count += 1.0;
                    }
                    continue;
                }
                let Some(m) = radio.heard(i, j) else { continue };
                if m.arrived != t || !hears(x, m.position, params.comm_range) {
                    continue;
                }
                self.heartbeats.heard(i, j, t);
                let Some(k) = self.said.iter().position(|s| s.t == m.sent) else {
                    continue;
                };
                let said = &self.said[k];
                let older = (t - m.sent + 1) as usize;
                if resilient {
                    self.scratch.heard.push((k, j, older));
                } else {
                    self.error.merge(i, said.error.of(j), older);
                    self.altitude.merge(i, said.altitude.of(j), older);
                }
                self.heartbeats.relay(i, j, &said.heartbeats, &self.timing);
                if self.vlt && formation.contains(j) {
                    // Carried forward by the receiver's own steps since it was sent.
                    let e = said.estimate[j] + (moved - said.travelled[i]);
                    if resilient {
                        self.scratch.theirs.push(e);
                    } else {
                        sum += e;
                        count += 1.0;
                    }
                }
            }
            if resilient {
                self.take_trimmed(i, own, member, f);
            } else if self.vlt && count > 0.0 {
                self.estimate[i] = sum / count;
            }
            self.heartbeats.settle(i, t, &self.timing);
            let further = self.heartbeats.eccentricity(i, t, &self.timing) - 1;
            let horizon = self.horizon + further * (1 + self.timing.latency);
            self.acts_on[i] = (
                self.error.estimate(i, horizon),
                self.altitude.estimate(i, horizon),
            );
        }
    }

    /// Step t's membership changes as the members decide them: the members lost (a notice
    /// whose deadline is t) and those heard again after they were dropped (`dropped`), each
    /// ascending (see [`heartbeat`]).
    ///
    /// A notice is refuted, for a member that learns it, by news of the member heard since
    /// the silence it claims began: a false suspicion (a run of lost messages) dies out as the
    /// heartbeats spread. At the deadline each member that still holds the notice drops the
    /// member. The simulator flies one formation, so it takes the majority's decision and
    /// counts those who decided otherwise (`Agreement::late_members`).
    pub fn membership(
        &mut self,
        t: u64,
        status: &[Status],
        formation: &Formation,
        dropped: &[bool],
    ) -> (Vec<usize>, Vec<usize>) {
        let timing = &self.timing;
        let keepers = Keepers {
            status,
            formation,
            only: self.only,
        };
        let lost =
            self.heartbeats
                .decide(t, keepers, timing, &mut self.agreement, &mut self.spreading);
        let returning = (self.heartbeats).returning(t, keepers, dropped, timing);
        (lost, returning)
    }

    /// Each active formation member's own E and altitude error, after the errors stage
    /// (`phis`: φ_i of this step).
    pub fn measure(
        &mut self,
        phis: &[f64],
        status: &[Status],
        position: &[DVec3],
        formation: &Formation,
        params: &Params,
    ) {
        for i in self.active(formation, status) {
            let (e, dz) = (
                phis[i] / params.epsilon_r,
                (position[i].z - params.altitude).abs(),
            );
            self.error.measure(i, e);
            self.altitude.measure(i, dz);
            self.own[i] = (e, dz);
        }
    }

    /// The members E and the altitude error as the phase rule reads them: the last member to
    /// see the formation ready decides (the largest estimates). In the resilient mode a member
    /// is not ready while its own errors are over the thresholds either: its trimmed estimates
    /// leave out an error that it alone measures, and a swarm had left gathering with one
    /// member a third of ε_r off its place.
    pub fn readiness(&self, status: &[Status], formation: &Formation) -> (f64, f64) {
        self.active(formation, status)
            .fold((0.0, 0.0), |(e, a), i| {
                let (mut error, mut altitude) = self.acts_on[i];
                if self.resilient {
                    (error, altitude) = (error.max(self.own[i].0), altitude.max(self.own[i].1));
                }
                (f64::max(e, error), f64::max(a, altitude))
            })
    }

    /// The active formation members' mean estimate: the agreed anchor, which the record and
    /// the mission's end use.
    pub fn mean(&self, status: &[Status], formation: &Formation) -> Option<DVec3> {
        self.mean_of(self.active(formation, status))
    }

    /// A networked process whose own member is out of the formation (dropped): the mean of
    /// the formation members' estimates as they last said them (this step's, for those the
    /// tick carried). Where those agree bit for bit it is the very anchor each of them re-forms
    /// round if they take it back now. `None` while its member is in the formation, or for a
    /// table that keeps everyone's.
    pub fn said_anchor(&self, status: &[Status], formation: &Formation) -> Option<DVec3> {
        let own = self.only?.own;
        if !self.vlt || formation.contains(own) {
            return None;
        }
        self.mean_of(active(formation, status))
    }

    fn mean_of(&self, mut members: impl Iterator<Item = usize> + Clone) -> Option<DVec3> {
        let first = self.estimate[members.next()?];
        // Estimates that agree bit for bit are their own mean: a member flying only itself
        // takes its own as the swarm's, and so must the simulator (n·x/n may not be x).
        if members.clone().all(|i| self.estimate[i] == first) {
            return Some(first);
        }
        let (mut sum, mut count) = (DVec3::ZERO + first, 1.0);
        for i in members {
            sum += self.estimate[i];
            count += 1.0;
        }
        Some(sum / count)
    }
}

/// The formation's active members, ascending: those whose estimates count.
fn active<'a>(
    formation: &'a Formation,
    status: &'a [Status],
) -> impl Iterator<Item = usize> + Clone + 'a {
    let members = formation.members().iter().copied();
    members.filter(move |&i| status[i] == Status::Active)
}

impl Consensus {
    /// The members take their own steps; the agreement figures of the row.
    pub fn advance(&mut self, status: &[Status], formation: &Formation, params: &Params) {
        let moves = self.estimate.iter_mut().zip(&mut self.travelled);
        for ((x, travelled), s) in moves.zip(&mut self.step) {
            *x += *s;
            *travelled += *s;
            *s = DVec3::ZERO;
        }
        let active = self.active(formation, status);
        if self.vlt
            && let Some(mean) = self.mean(status, formation)
        {
            let spread = (active.clone())
                .map(|i| (self.estimate[i] - mean).length())
                .fold(0.0, f64::max);
            let a = &mut self.agreement;
            a.virtual_leader_spread_max = a.virtual_leader_spread_max.max(spread);
            let apart = spread > 0.01 * params.epsilon_r;
            self.apart.0 = if apart { self.apart.0 + 1 } else { 0 };
            a.virtual_leader_disagree_iterations_max =
                a.virtual_leader_disagree_iterations_max.max(self.apart.0);
        }
        let (lo, hi) = active.fold((f64::INFINITY, 0.0), |(lo, hi), i| {
            let e = self.acts_on[i].0;
            (f64::min(lo, e), f64::max(hi, e))
        });
        if hi >= lo {
            let a = &mut self.agreement;
            a.error_spread_max = a.error_spread_max.max(hi - lo);
            let apart = hi - lo > params.error_threshold;
            self.apart.1 = if apart { self.apart.1 + 1 } else { 0 };
            a.error_disagree_iterations_max = a.error_disagree_iterations_max.max(self.apart.1);
        }
    }

    /// What member i knows of a sender now from state `m`: carried forward by i's own steps
    /// since it was sent (with feed-forward; by those it remembers, for a very old one).
    #[inline]
    pub fn carried(&self, i: usize, m: Received, feedforward: bool) -> DVec3 {
        if !feedforward {
            return m.position;
        }
        let sent = m
            .sent
            .max(self.now.saturating_sub(TRAVEL_MEMORY as u64 - 1));
        let then = self.travel[(sent as usize % TRAVEL_MEMORY) * self.n + i];
        m.position + (self.travelled[i] - then)
    }
}

/// Whether a member at `x` hears one at `p` (SPEC 3).
fn hears(x: DVec3, p: DVec3, range: f64) -> bool {
    range == f64::INFINITY || linked((x - p).length(), range)
}

#[cfg(test)]
mod tests {
    use glam::DVec3;

    use crate::mission::fixture::square;

    const DISTRIBUTED: &str = "[params]\ncoordination = \"distributed\"\n";

    #[test]
    fn estimates_that_differ_agree_on_their_mean_when_everyone_hears_everyone() {
        let mut m = square(DISTRIBUTED);
        m.step();
        let c = m.consensus.as_mut().unwrap();
        // Member 2's estimate is off by 0.4 in x: one exchange in a complete graph averages
        // it with the three others (Eqs. 2–3, equal weights), so every member holds the mean.
        c.estimate[2].x += 0.4;
        let mean = c.estimate.iter().sum::<DVec3>() / 4.0;
        m.step();
        let c = m.consensus.as_ref().unwrap();
        for (i, e) in c.estimate.iter().enumerate() {
            // The mean, and then the same leader step of λ east every member took.
            let moved = *e - mean;
            assert!(
                (moved.x - 0.1).abs() < 1e-9 && moved.y.abs() < 1e-12,
                "member {i}: {moved}"
            );
        }
        // The virtual leader the record shows is their mean.
        assert!((m.virtual_leader().unwrap() - c.estimate[0]).length() < 1e-12);
    }

    #[test]
    fn members_that_hear_the_same_estimates_hold_the_same_mean_bit_for_bit() {
        let mut m = square(DISTRIBUTED);
        m.step();
        // Four estimates whose sum depends on the order it is taken in: summing each
        // member's own first gave member 3 another last digit than the others.
        let c = m.consensus.as_mut().unwrap();
        for (e, x) in c.estimate.iter_mut().zip([0.7, 1.6, 1.1, 1.8]) {
            e.x = x;
        }
        m.step();
        let e = &m.consensus.as_ref().unwrap().estimate;
        assert!(e.iter().all(|x| x == &e[0]), "{e:?}");
    }

    #[test]
    fn a_member_out_of_the_formation_follows_its_estimate_and_does_not_pull_it() {
        // Two swarms alike but for member 2, dropped from the formation in both (it still
        // hears everyone): in one its estimate is off by 0.4 in x.
        let dropped = || {
            let mut m = square(DISTRIBUTED);
            m.step();
            m.formed.formation.remove(2);
            m.swarm.dropped[2] = true;
            m
        };
        let (mut off, mut alike) = (dropped(), dropped());
        off.consensus.as_mut().unwrap().estimate[2].x += 0.4;
        off.step();
        alike.step();
        let (a, b) = (
            &off.consensus.as_ref().unwrap().estimate,
            &alike.consensus.as_ref().unwrap().estimate,
        );
        // It counted for no one, not even itself: every estimate is the same, bit for bit,
        // and it holds the members' own.
        assert_eq!(a, b);
        assert_eq!(a[2], a[0]);
    }

    #[test]
    fn a_spike_in_one_members_error_reaches_everyone_and_falls_after_the_horizon() {
        let mut m = square(DISTRIBUTED);
        m.step();
        // Member 3 measured φ = 0.3 ε_r last step (its own, age 0, now said to the others).
        let eps = m.params().epsilon_r;
        m.consensus.as_mut().unwrap().error.measure(3, 0.3);
        let horizon = m.params().error_horizon;
        let mut seen = Vec::new();
        for _ in 0..=horizon + 1 {
            m.step();
            let c = m.consensus.as_ref().unwrap();
            seen.push(c.acts_on.iter().map(|a| a.0).fold(f64::INFINITY, f64::min));
        }
        // Everyone acts on it for `horizon` steps (one older each step), then it is gone.
        for (k, e) in seen.iter().enumerate() {
            let fresh = (k as u64) < horizon;
            assert_eq!(*e >= 0.3, fresh, "step {k}: {e} (ε_r {eps})");
        }
    }
}
