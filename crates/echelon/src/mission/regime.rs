//! The swarm-size regimes: the paper's complete graph (up to 64 members), a large swarm's
//! sparse graph (the 8 nearest slots), and a large swarm in subswarms, each round a virtual
//! leader of its own. A regime is chosen with each formation (a swarm that shrinks to 64
//! becomes a complete graph again); the stages ask it, never which one it is.

use glam::{DVec2, DVec3};

use crate::control::{LocalView, Neighbour, adaptive_step, control_for};
use crate::formation::Formation;
use crate::params::Params;
use crate::record::{Reformation, Scope, Slot};

/// The quantile of φ_i a large swarm's 2 % rule reads (see [`Regime::hold`]).
const LARGE_SWARM_QUANTILE: f64 = 0.95;

/// A large swarm holds when its E (as the 2 % rule reads it) is over this many thresholds.
const LARGE_SWARM_HOLD: f64 = 5.0;
/// The least pace of a leader that must move on though its formation is not in shape: a large
/// swarm's under local disturbances, a subswarm's that fell behind, and a released hold's
/// (`lead::Patience`).
pub(crate) const CREEP: f64 = 0.25;

/// What the 2 % rule reads this step (SPEC 4.4).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Hold {
    /// E for the phase changes: over the members and, in subswarms, over their leaders.
    pub error: f64,
    /// E the swarm's leader paces itself by.
    pub pace: f64,
    /// Every subswarm leader in place (true without subswarms): arrival waits for it.
    pub settled: bool,
    /// The largest error arrival waits on: `error`, and in subswarms the worst subswarm
    /// leader's too (the stall rule's measure of progress at the goal).
    pub worst: f64,
    /// The altitude error the gathering waits on, as the members estimate it (distributed
    /// coordination); `None`: the worst member's, measured.
    pub altitude: Option<f64>,
    /// In a swarm that flows round obstacles, the largest φ / ε_r of the members `error`
    /// leaves out because a wall holds them: arrival waits for them too (0 otherwise).
    pub held: f64,
}

/// The anchor a member of a subswarm measures its slot from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct SubAnchor {
    /// The subswarm leader's position.
    pub position: DVec3,
    /// Its step this iteration (zero outside the lead stage..integration).
    pub step: DVec3,
    /// Its slot in the leaders' formation: member offsets are taken from it.
    pub origin: DVec2,
}

/// How a formation's size shapes the rules.
pub(crate) trait Regime: std::fmt::Debug + Send + Sync {
    /// A large swarm flows round obstacles (see `Formation::clearance_radius`): a member an
    /// obstacle is pushing does not hold the whole swarm back.
    fn flows(&self) -> bool {
        false
    }
    /// Member i's anchor when it is not the swarm's own (in subswarms: its subswarm leader).
    fn anchor_of(&self, _formation: &Formation, _i: usize) -> Option<SubAnchor> {
        None
    }
    /// E as the 2 % rule reads it from the members' φ_i (`phis`, 0 for non-members), ε_r and
    /// the virtual leader; `scratch` is a buffer to use.
    fn hold(
        &mut self,
        formation: &Formation,
        phis: &[f64],
        virtual_leader: Option<DVec3>,
        epsilon_r: f64,
        threshold: f64,
        scratch: &mut Vec<f64>,
    ) -> Hold;
    /// The fraction of λ the leader flies at formation error E (SPEC 4.4), 0 to hold: full
    /// speed below half the threshold, slowing to zero at it (a full step taken at E just under
    /// the threshold, a formation still settling, carries E over it).
    fn speed(&self, error: f64, threshold: f64) -> f64 {
        (2.0 * (1.0 - error / threshold)).clamp(0.0, 1.0)
    }
    /// The subswarm leaders' φ of this step (empty without subswarms).
    fn leader_phis(&self) -> &[f64] {
        &[]
    }
    /// The subswarm leaders' steps, from the swarm leader's step of this iteration.
    fn lead(&mut self, _: &Formation, _: LeadInputs) {}
    /// The subswarm leaders take their steps (when the swarm moved), and the steps end.
    fn advance(&mut self, _moved: bool) {}
    /// A loss repaired in place, every other member keeping its slot (a large swarm; the
    /// formation's members are all still in it). `None`: it needs a whole new formation.
    fn repair(
        &mut self,
        _formation: &mut Formation,
        _positions: &[DVec3],
        _lost: &[usize],
    ) -> Option<Vec<Reformation>> {
        None
    }
    /// The subswarm leaders, where they are, and the swarm's heading over the ground: what a
    /// yielding ring is placed by ([`Formation::yield_subswarms`]). `None` without subswarms.
    fn subswarm_leaders(&self) -> Option<(&[DVec3], DVec2)> {
        None
    }
}

/// What a subswarm leader's step is made from.
#[derive(Clone, Copy, Debug)]
pub(crate) struct LeadInputs<'a> {
    pub step: DVec3,
    pub phis: &'a [f64],
    pub pushed: &'a [bool],
    pub virtual_leader: DVec3,
    pub params: &'a Params,
}

/// The regime of a formation, with its subswarm leaders (if any) on their slots round `anchor`.
/// A formation that replaces another in the middle of a step (a squeeze, a restore) keeps the
/// `previous` regime's subswarm leader errors of this step for their adaptive steps.
pub(crate) fn regime_for(
    formation: &Formation,
    anchor: DVec3,
    previous: Option<&dyn Regime>,
) -> Box<dyn Regime> {
    match formation.subswarms() {
        Some(sub) => {
            let count = sub.count();
            let phis = match previous.map(|r| r.leader_phis()) {
                Some(p) if p.len() == count => p.to_vec(),
                _ => vec![0.0; count],
            };
            Box::new(Subswarms {
                leaders: (0..count)
                    .map(|s| anchor + sub.leaders.offset(s).unwrap_or_default().extend(0.0))
                    .collect(),
                steps: vec![DVec3::ZERO; count],
                heading: DVec2::ZERO,
                phis,
                phi_previous: vec![0.0; count],
                neighbours: Vec::new(),
            })
        }
        None if formation.is_sparse() => Box::new(Sparse),
        None => Box::new(Complete),
    }
}

/// The paper's complete graph: E is the worst member's φ.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Complete;

impl Regime for Complete {
    fn hold(
        &mut self,
        _: &Formation,
        phis: &[f64],
        _: Option<DVec3>,
        epsilon_r: f64,
        _: f64,
        _: &mut Vec<f64>,
    ) -> Hold {
        let error = phis.iter().copied().fold(0.0, f64::max) / epsilon_r;
        Hold {
            error,
            pace: error,
            settled: true,
            worst: error,
            altitude: None,
            held: 0.0,
        }
    }
}

/// A large swarm's flat formation (beyond 64 members, the 8 nearest slots as neighbours).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Sparse;

/// E of a large swarm: among thousands, a few members are always settling somewhere (round an
/// obstacle, into a hole), and the maximum would hold the whole swarm for each of them; it reads
/// the 95th percentile instead.
fn large_hold(formation: &Formation, phis: &[f64], epsilon_r: f64, scratch: &mut Vec<f64>) -> f64 {
    scratch.clear();
    scratch.extend(formation.members().iter().map(|&m| phis[m]));
    quantile(scratch) / epsilon_r
}

/// A large swarm never slows below a quarter for local disturbances (members flowing round an
/// obstacle, whose slots must move on past it for them to get round); it holds only when E is
/// over [`LARGE_SWARM_HOLD`] thresholds, a formation broken at large.
fn large_speed(error: f64, threshold: f64) -> f64 {
    let ramp = 2.0 * (1.0 - error / threshold);
    if error < LARGE_SWARM_HOLD * threshold {
        ramp.clamp(CREEP, 1.0)
    } else {
        0.0
    }
}

impl Regime for Sparse {
    fn flows(&self) -> bool {
        true
    }
    fn hold(
        &mut self,
        formation: &Formation,
        phis: &[f64],
        _: Option<DVec3>,
        epsilon_r: f64,
        _: f64,
        scratch: &mut Vec<f64>,
    ) -> Hold {
        let error = large_hold(formation, phis, epsilon_r, scratch);
        Hold {
            error,
            pace: error,
            settled: true,
            worst: error,
            altitude: None,
            held: 0.0,
        }
    }
    fn speed(&self, error: f64, threshold: f64) -> f64 {
        large_speed(error, threshold)
    }
    /// Re-shaping ten thousand members for each of hundreds of losses would shake the whole
    /// swarm: everyone keeps its slot, the lost member's neighbours drop it, and its slot stays
    /// empty.
    fn repair(
        &mut self,
        formation: &mut Formation,
        _: &[DVec3],
        lost: &[usize],
    ) -> Option<Vec<Reformation>> {
        Some(vec![Reformation {
            shape: formation.shape.clone(),
            scope: Scope::Kept {
                without: lost.to_vec(),
            },
            slots: Vec::new(),
        }])
    }
}

/// A large swarm in subswarms: each subswarm's virtual leader, its step this iteration and its
/// φ (this step's and the last, for its adaptive step, Eq. 24).
#[derive(Clone, Debug)]
pub(crate) struct Subswarms {
    leaders: Vec<DVec3>,
    steps: Vec<DVec3>,
    /// The swarm's heading over the ground: its leader's last step that moved it, as a unit.
    heading: DVec2,
    phis: Vec<f64>,
    phi_previous: Vec<f64>,
    neighbours: Vec<Neighbour>,
}

impl Regime for Subswarms {
    fn flows(&self) -> bool {
        true
    }

    fn leader_phis(&self) -> &[f64] {
        &self.phis
    }

    fn anchor_of(&self, formation: &Formation, i: usize) -> Option<SubAnchor> {
        let sub = formation.subswarms()?;
        let s = sub.of(i)?;
        Some(SubAnchor {
            position: self.leaders[s],
            step: self.steps[s],
            origin: sub.leaders.offset(s).unwrap_or_default(),
        })
    }

    /// In subswarms the swarm's leader paces itself by its own formation, the subswarms'
    /// leaders (by the large-swarm rule too, however few subswarms: one subswarm held up by an
    /// obstacle or a loss must not hold all the others); each of those paces itself by its
    /// members (see [`Regime::lead`]). At the target the swarm waits for every subswarm leader
    /// to be in place (the largest φ under the threshold), where in flight it leaves a few
    /// behind to catch up.
    fn hold(
        &mut self,
        formation: &Formation,
        phis: &[f64],
        virtual_leader: Option<DVec3>,
        epsilon_r: f64,
        threshold: f64,
        scratch: &mut Vec<f64>,
    ) -> Hold {
        let members = large_hold(formation, phis, epsilon_r, scratch);
        let Some(sub) = formation.subswarms() else {
            return Hold {
                error: members,
                pace: members,
                settled: true,
                worst: members,
                altitude: None,
                held: 0.0,
            };
        };
        let leaders = &sub.leaders;
        // φ (Eq. 22) of each subswarm's leader in the leaders' formation round the swarm's
        // (0 for a subswarm merged away).
        for s in 0..sub.count() {
            self.phis[s] = match (leaders.offset(s), virtual_leader) {
                (Some(offset), Some(vl)) => {
                    let others = leaders
                        .links(s)
                        .map(|l| (self.leaders[l.member], l.desired));
                    crate::metrics::phi(self.leaders[s], Some((vl, offset.length())), others)
                        .unwrap_or(0.0)
                }
                _ => 0.0,
            };
        }
        scratch.clear();
        scratch.extend(leaders.members().iter().map(|&s| self.phis[s]));
        let pace = quantile(scratch) / epsilon_r;
        let worst = self.phis.iter().copied().fold(0.0, f64::max);
        Hold {
            error: members.max(pace),
            pace,
            settled: worst / epsilon_r < threshold,
            worst: members.max(pace).max(worst / epsilon_r),
            altitude: None,
            held: 0.0,
        }
    }

    fn speed(&self, error: f64, threshold: f64) -> f64 {
        large_speed(error, threshold)
    }

    /// Each subswarm's virtual leader takes its step: it is a member of the leaders' formation
    /// round the swarm's virtual leader, and steps by the same controller as a member (Eq. 16,
    /// the swarm leader's step fed forward); and it is the anchor of its own subswarm, so it
    /// flies that step at the speed its subswarm's formation error allows (the ramp of SPEC 4.4
    /// inside the subswarm, floored at a quarter). A subswarm settling after a loss slows while
    /// the others fly on, then catches up.
    fn lead(&mut self, formation: &Formation, inputs: LeadInputs) {
        let Some(sub) = formation.subswarms() else {
            return;
        };
        let p = inputs.params;
        if let Some(unit) = inputs.step.truncate().try_normalize() {
            self.heading = unit;
        }
        let leaders = &sub.leaders;
        for s in 0..sub.count() {
            let Some(offset) = leaders.offset(s) else {
                self.steps[s] = DVec3::ZERO;
                continue;
            };
            let members = sub.members(s);
            let error = members.iter().map(|&m| inputs.phis[m]).fold(0.0, f64::max) / p.epsilon_r;
            // The large-swarm rule inside the subswarm: it slows while its members settle, but
            // never below a quarter: a subswarm that fell behind and now crowds the one behind
            // it must still be able to move up to its slot, or both would hold each other for
            // ever. One flowing round an obstacle keeps full speed: its slots must move on past
            // the obstacle for the members pushed behind it to get round.
            let passing = sub.yielding(s) || members.iter().any(|&m| inputs.pushed[m]);
            let floor = if passing { 1.0 } else { CREEP };
            let speed = (2.0 * (1.0 - error / p.error_threshold)).clamp(floor, 1.0);
            self.neighbours.clear();
            self.neighbours.extend(leaders.links(s).map(|l| Neighbour {
                position: self.leaders[l.member],
                offset: leaders.offset(l.member).unwrap_or_default(),
                desired: l.desired,
            }));
            let view = LocalView {
                position: self.leaders[s],
                offset,
                anchor: inputs.virtual_leader,
                anchor_step: inputs.step,
                neighbours: &self.neighbours,
                sensed: &[],
                obstacles: &[],
                fences: &[],
                round_to_slot: false,
                clear_by: 0.0,
                margin: 0.0,
                slide: DVec2::ZERO,
            };
            let lambda = adaptive_step(self.phis[s], self.phi_previous[s], p);
            self.steps[s] = control_for(p.potential, &view, lambda, p).step * speed;
        }
        self.phi_previous.copy_from_slice(&self.phis);
    }

    fn advance(&mut self, moved: bool) {
        for (l, s) in self.leaders.iter_mut().zip(&mut self.steps) {
            if moved {
                *l += *s;
            }
            *s = DVec3::ZERO;
        }
    }

    fn subswarm_leaders(&self) -> Option<(&[DVec3], DVec2)> {
        Some((&self.leaders, self.heading))
    }

    /// A loss is repaired inside its subswarm: its survivors take a new polygon round their
    /// leader (or merge into the nearest subswarm when too few are left); every other member
    /// keeps its slot.
    fn repair(
        &mut self,
        formation: &mut Formation,
        positions: &[DVec3],
        lost: &[usize],
    ) -> Option<Vec<Reformation>> {
        let repairs = formation.repair_subswarms(positions, &self.leaders);
        let records = repairs
            .into_iter()
            .map(|r| Reformation {
                shape: formation.shape.clone(),
                scope: Scope::Subswarm {
                    subswarm: r.subswarm,
                    merged: r.merged,
                    without: lost.to_vec(),
                },
                slots: r
                    .slots
                    .iter()
                    .map(|&(member, offset)| {
                        Slot::new(member as u32, offset, Some(r.subswarm as u32))
                    })
                    .collect(),
            })
            .collect();
        Some(records)
    }
}

/// The [`LARGE_SWARM_QUANTILE`] of a large swarm's φ values (0 for none).
fn quantile(values: &mut [f64]) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    crate::metrics::scale::percentile(values, LARGE_SWARM_QUANTILE)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_quantile_is_the_95th_percentile_by_rank() {
        let mut v: Vec<f64> = (1..=100).map(f64::from).rev().collect();
        assert_eq!(quantile(&mut v), 95.0);
        assert_eq!(quantile(&mut [3.0]), 3.0);
        assert_eq!(quantile(&mut []), 0.0);
    }

    #[test]
    fn a_small_swarm_slows_to_a_halt_and_a_large_one_to_a_quarter() {
        assert_eq!(Complete.speed(0.005, 0.02), 1.0);
        assert_eq!(Complete.speed(0.015, 0.02), 0.5);
        assert_eq!(Complete.speed(0.03, 0.02), 0.0);
        assert_eq!(Sparse.speed(0.015, 0.02), 0.5);
        assert_eq!(Sparse.speed(0.05, 0.02), 0.25, "a local disturbance");
        assert_eq!(Sparse.speed(0.2, 0.02), 0.0, "broken at large");
    }
}
