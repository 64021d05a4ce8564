//! One member's controller: its local view in, its step out (SPEC 4.1, 4.3, 4.4).
//!
//! Everything a member uses is in its [`LocalView`]: its own state, the states it received from
//! its formation neighbours, the anchor (virtual leader or leader) and its step this iteration,
//! and what its sensors see within ε_r. Nothing global: the same function can run on a UAV.

use glam::{DVec2, DVec3};

use crate::gathering::follower_altitude_step;
use crate::geofence::Geofence;
use crate::metrics::phi;
use crate::params::{Params, PotentialKind, PullReading};
use crate::potential::{NewtonPotential, PaperPotential, Potential, PushProfile, Singular};
use crate::resilience::Heights;
pub use crate::resilience::w_msr;
use crate::world::Obstacle;

/// A formation neighbour's state as received.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Neighbour {
    /// Where it is, as received (carried forward by the anchor's steps since it was sent).
    pub position: DVec3,
    /// Its slot offset from the anchor (shared formation state).
    pub offset: DVec2,
    /// d_ij (Eq. 4): the distance between its slot and the member's own, map units.
    pub desired: f64,
}

impl Neighbour {
    /// A neighbour at `position` in slot `offset`, seen by a member in slot `own`.
    pub fn new(position: DVec3, offset: DVec2, own: DVec2) -> Neighbour {
        Neighbour {
            position,
            offset,
            desired: (own - offset).length(),
        }
    }
}

/// A body the member's sensors see within ε_r.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sensed {
    /// Where it is (sensed, not received).
    pub position: DVec3,
    /// `Some(d_ij)` for a formation member (it moves with the anchor; pushed only when closer
    /// than d_ij), `None` for any other body (a comm-lost UAV).
    pub desired: Option<f64>,
    /// A formation member that is also one of the view's neighbours: the pull already moves
    /// toward d_ij from it, and its push makes up only the rest of half the gap.
    pub pulled: bool,
    /// A formation member whose state reached the member this step: the collision guard
    /// counts on it to take the formation's step. One not heard (its link lost before anyone
    /// could tell, its message dropped) may be hovering where it was.
    pub paced: bool,
}

/// What member i knows at iteration t.
#[derive(Clone, Copy, Debug)]
pub struct LocalView<'a> {
    /// Its own position.
    pub position: DVec3,
    /// Its own slot offset from the anchor.
    pub offset: DVec2,
    /// The anchor's position at t (virtual leader, or the leader UAV as received).
    pub anchor: DVec3,
    /// The anchor's step this iteration, `Δ_VL(t)` (zero while it holds).
    pub anchor_step: DVec3,
    /// Its formation neighbours' states as received.
    pub neighbours: &'a [Neighbour],
    /// The bodies its sensors see within ε_r.
    pub sensed: &'a [Sensed],
    /// The obstacle map (known in advance, SPEC 4 assumptions); only those within ε_r push.
    pub obstacles: &'a [Obstacle],
    /// The geofences (known in advance too): the collision guard keeps the member off a
    /// keep-out's walls, and inside a keep-in's, as off an obstacle's surface.
    pub fences: &'a [Geofence],
    /// Pushed by an obstacle on the way to its slot, the member turns round it on the side its
    /// slot lies (a large swarm's member, flowing round columns); otherwise always +90°, as two
    /// members that meet do.
    pub round_to_slot: bool,
    /// A large swarm's member needs no push from an obstacle its straight way to its slot
    /// keeps this far from (the push's balance distance, [`PushProfile::balance`]): it stays
    /// in its slot. Zero: every obstacle within ε_r pushes, as SPEC 4.3 says.
    pub clear_by: f64,
    /// How much farther apart than the safety distance the collision guard keeps it from every
    /// sensed body (0 for point masses): under a vehicle model, how far its own reference is from
    /// where its vehicle is believed to be plus the most any sensed body's is, so that the
    /// references kept that much farther apart keep the vehicles apart too.
    pub margin: f64,
    /// Its slot's own move this step, sliding along a ring that yields round an obstacle
    /// (`formation.yield`; zero otherwise): fed forward like the anchor's step. The neighbours'
    /// positions come with their own slides.
    pub slide: DVec2,
}

/// A member's control for one iteration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Control {
    /// The full displacement: fed-forward anchor step, clamped push–pull, clamped altitude step.
    pub step: DVec3,
    /// How many pull/push terms hit the paper potential's singularity (and fell back).
    pub singular: u32,
}

/// Eq. 22, scalar reading: `φ_i = (1/|N_i|) Σ_j |d_ij − ‖x_i − x_j‖|` over the neighbours and
/// the anchor, in map units. Divide by ε_r for the error rate `e_i`.
pub fn formation_error(view: &LocalView) -> f64 {
    let neighbours = view.neighbours.iter().map(|n| (n.position, n.desired));
    let anchor = (view.anchor, view.offset.length());
    phi(slid(view.position, view.slide), Some(anchor), neighbours).unwrap_or(0.0)
}

/// `x` moved on by a slide (the same bits without one).
#[inline]
pub(crate) fn slid(x: DVec3, slide: DVec2) -> DVec3 {
    if slide == DVec2::ZERO {
        x
    } else {
        x + slide.extend(0.0)
    }
}

/// Eq. 24: `λ_i = ρ · exp(S_i)` with `S_i = φ_i(t) − φ_i(t−1)` (Eq. 23), clamped to [ρ/2, 2ρ];
/// the fixed λ when the adaptive step is off.
pub fn adaptive_step(phi: f64, phi_previous: f64, params: &Params) -> f64 {
    if params.adaptive_step {
        (params.rho * (phi - phi_previous).exp()).clamp(0.5 * params.rho, 2.0 * params.rho)
    } else {
        params.lambda
    }
}

/// Member i's step (Eq. 16 with the anchor's step fed forward, SPEC 4.3):
/// `x_i(t+1) = x_i(t) + Δ_VL + clamp(λ_i (pull_i + push_i)) + clamp(altitude step)`.
///
/// The pull targets and the altitude consensus are taken against the anchor's new position and
/// the neighbours' positions after their own feed-forward; pull acts in x–y (the altitude comes
/// from the consensus of Eqs. 5–6), push in 3-D.
pub fn member_control<P: Potential + ?Sized>(
    view: &LocalView,
    lambda_i: f64,
    params: &Params,
    potential: &P,
) -> Control {
    let shift = if params.feedforward {
        view.anchor_step
    } else {
        DVec3::ZERO
    };
    let me = slid(view.position + shift, view.slide);
    let anchor = view.anchor + view.anchor_step;
    let me_xy = me.truncate();
    let mut singular = 0;
    let mut newton = |target: DVec2| match potential.pull_step(me_xy, target) {
        Ok(a) => a,
        Err(Singular) => {
            singular += 1;
            NewtonPotential
                .pull_step(me_xy, target)
                .unwrap_or(DVec2::ZERO)
        }
    };

    // Pull (Eqs. 8, 17–18, 27): the mean of the Newton steps saturated once at λ_i (SPEC 4.3
    // and the README), or as `params.pull` reads Eq. 17 otherwise. Each reading and the switch
    // get a loop of their own (`pull_terms` is generic; `summed!` picks the switch's), so the
    // default's loop is as it always was.
    let (eps, terms) = (params.epsilon_r, (view.neighbours.len() + 1) as f64);
    let near = |p: DVec3| (me - p).length() < eps;
    let at = (anchor, shift, me_xy);
    macro_rules! summed {
        ($term:expr) => {
            if params.pull_push_switch {
                pull_terms(view, at, &mut newton, $term, near)
            } else {
                pull_terms(view, at, &mut newton, $term, |_| false)
            }
        };
    }
    // `opens`: the part of a neighbour's gap its own pull term makes up this step (Eq. 8's
    // target is d_ij from it; the mean's weight on the term, after the saturation), for the
    // push's cap below; the other readings' share is left uncounted.
    let (mut pull, opens) = match params.pull {
        PullReading::Saturated => {
            let mean = summed!(|a| a) / terms;
            let saturated = mean.length().max(lambda_i);
            // Only the Newton potential's term is the whole way to Eq. 8's target.
            let newton = params.potential == PotentialKind::Newton;
            let opens = if newton {
                lambda_i / saturated / terms
            } else {
                0.0
            };
            (mean / saturated, opens)
        }
        // Each term is a fraction of λ_i already: the mean.
        PullReading::PerTerm => (
            summed!(|a: DVec2| a / a.length().max(lambda_i)) / terms,
            0.0,
        ),
        // Eq. 16 multiplies the plain sum by λ_i.
        PullReading::UnitSum => (
            summed!(|a: DVec2| a.try_normalize().unwrap_or(DVec2::ZERO)),
            0.0,
        ),
    };

    // Push (Eqs. 19–21) from every sensed body and obstacle surface within ε_r.
    let profile = PushProfile::of(params);
    let mut push = DVec3::ZERO;
    // `most`: the longest the push may be (a formation neighbour's cap, below).
    let mut add_push = |profile: PushProfile, o: DVec3, away: DVec3, r: f64, most: Option<f64>| {
        let (p, s) = profile.push(potential, me, o, away, r);
        push += match most {
            Some(most) if p.length() > most => p * (most / p.length()),
            _ => p,
        };
        singular += u32::from(s);
    };
    for s in view.sensed {
        let other = s.position
            + if s.desired.is_some() {
                shift
            } else {
                DVec3::ZERO
            };
        let r = (me - other).length();
        // A formation member pushes within min(d_ij, ε_r), its push vanishing there; under the
        // paper's switch it is in the obstacle set like any body, pushed within ε_r.
        let desired = s.desired.filter(|_| !params.pull_push_switch);
        if r > params.epsilon_r || desired.is_some_and(|d| r >= d) {
            continue;
        }
        let away = (me - other).try_normalize().unwrap_or(DVec3::X);
        match desired {
            None => add_push(profile, other, away, r, None),
            // Both members of a pair push apart at once: each makes up at most half of what
            // the pair lacks of d_ij, its pull's share from the other counted in, or a push
            // stiff at a tight spacing overshoots and the pair swings about d_ij (a line of
            // three at spacing 0.3 with body radius 0.1; of five at 0.4, the pull uncounted).
            Some(d) => {
                let half = 0.5 - if s.pulled { opens } else { 0.0 };
                let most = half.max(0.0) * (d - r) / lambda_i;
                add_push(profile.within(d), other, away, r, Some(most))
            }
        }
    }
    let mut by_obstacle = false;
    // `nearest`: the least distance from `me` to an obstacle's surface, for the guard (which
    // then measures no wall again unless a step could reach one).
    let mut nearest = f64::INFINITY;
    for o in view.obstacles {
        let sd = o.signed_distance(me);
        nearest = nearest.min(sd);
        if sd > params.epsilon_r {
            continue;
        }
        if view.clear_by > 0.0 && sd > 0.0 {
            let slot = (anchor.truncate() + view.offset).extend(me.z);
            if o.segment_keeps(me, slot, view.clear_by) {
                continue;
            }
        }
        by_obstacle = true;
        let (surface, out) = o.outward(me, sd);
        // Inside (a collision already): pushed out through the nearest face at full strength.
        // The push points from its source to the member, so the source is the surface point
        // mirrored through the member: from the surface point itself it would point inward,
        // and drive the member deeper in (to a column's axis, where it stayed).
        let (source, away, r) = if sd < 0.0 {
            (2.0 * me - surface, out.unwrap_or(-DVec3::Z), 0.0)
        } else {
            (surface, out.unwrap_or(DVec3::Z), sd)
        };
        add_push(profile, source, away, r, None);
    }

    if !params.push_3d {
        push.z = 0.0;
    }

    // Where the pull drives a member into what pushes it (a body between it and its slot),
    // the part of the pull that the push cancels is turned sideways, +90° from the push:
    // otherwise pull and push meet in a symmetric equilibrium. Every member turns the same way,
    // so two members meeting head-on pass each other on the same side. Zero without push. A
    // large swarm's member pushed by an obstacle turns toward its slot's side instead, so that
    // it flows round a column the short way and rejoins its neighbours beyond it.
    let push_xy = push.truncate();
    if let Some(away) = push_xy.try_normalize() {
        let cancelled = (-pull.dot(away)).min(push_xy.length());
        if cancelled > 0.0 {
            let to_slot = anchor.truncate() + view.offset - me_xy;
            let other_side = view.round_to_slot && by_obstacle && to_slot.dot(away.perp()) < 0.0;
            pull += cancelled
                * if other_side {
                    -away.perp()
                } else {
                    away.perp()
                };
        }
    }
    let formation_step = (lambda_i * (pull.extend(0.0) + push)).clamp_length_max(params.max_step);
    let heights = view.neighbours.iter().map(|n| n.position.z + shift.z);
    // The leader's altitude is shared state (VLT) or the leader's own word (LT): always kept.
    let altitude = if params.resilient {
        let mut buffer = Heights::default();
        let kept = buffer.filter(me.z, heights, params.resilient_f as usize);
        follower_altitude_step(
            me.z,
            kept.iter().copied().chain([anchor.z]),
            params.max_step,
        )
    } else {
        follower_altitude_step(me.z, heights.chain([anchor.z]), params.max_step)
    };
    // The vertical total is limited too: a climbing LT leader's fed-forward step plus a full
    // consensus step would otherwise lift a follower by twice max_step (SPEC 4.1).
    let mut step = slid(shift + formation_step, view.slide);
    let limit = params.max_step.max(shift.z.abs());
    step.z = (step.z + altitude).clamp(-limit, limit);
    Control {
        step: keep_apart(view, step, shift, params, nearest),
        singular,
    }
}

/// The sum of `term(A_ij)` over the anchor's slot and the neighbours (Eqs. 8, 17–18, 27),
/// leaving out a neighbour the paper's switch puts in the obstacle set (`skip` of its position
/// after feed-forward). `at` is the anchor after its step, the feed-forward shift and the
/// member's own x–y after it.
#[inline(always)]
fn pull_terms(
    view: &LocalView,
    (anchor, shift, me_xy): (DVec3, DVec3, DVec2),
    newton: &mut impl FnMut(DVec2) -> DVec2,
    term: impl Fn(DVec2) -> DVec2,
    skip: impl Fn(DVec3) -> bool,
) -> DVec2 {
    let mut pull = term(newton(anchor.truncate() + view.offset));
    for n in view.neighbours {
        if skip(n.position + shift) {
            continue;
        }
        let other = (n.position + shift).truncate();
        let d_ij = n.desired;
        // Eq. 8: the point at d_ij from j along the current line; the slot line if coincident.
        let along = (me_xy - other)
            .try_normalize()
            .or_else(|| (view.offset - n.offset).try_normalize())
            .unwrap_or(DVec2::X);
        pull += term(newton(other + along * d_ij));
    }
    pull
}

/// [`member_control`] with the reading of the pull and push functions `kind` names, each
/// statically dispatched.
pub fn control_for(
    kind: PotentialKind,
    view: &LocalView,
    lambda_i: f64,
    params: &Params,
) -> Control {
    match kind {
        PotentialKind::Newton => member_control(view, lambda_i, params, &NewtonPotential),
        PotentialKind::Paper => member_control(view, lambda_i, params, &PaperPotential),
    }
}

mod guard;

pub(crate) use guard::SAFE_RADII;
use guard::keep_apart;

#[cfg(test)]
mod tests;
