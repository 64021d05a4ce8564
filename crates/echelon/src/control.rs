//! One member's controller: its local view in, its step out (SPEC 4.1, 4.3, 4.4).
//!
//! Everything a member uses is in its [`LocalView`]: its own state, the states it received from
//! its formation neighbours, the anchor (virtual leader or leader) and its step this iteration,
//! and what its sensors see within ε_r. Nothing global: the same function can run on a UAV.

use glam::{DVec2, DVec3};

use crate::gathering::follower_altitude_step;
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
    /// Pushed by an obstacle on the way to its slot, the member turns round it on the side its
    /// slot lies (a large swarm's member, flowing round columns); otherwise always +90°, as two
    /// members that meet do.
    pub round_to_slot: bool,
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
    phi(view.position, Some(anchor), neighbours).unwrap_or(0.0)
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
    let me = view.position + shift;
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
    let mut pull = match params.pull {
        PullReading::Saturated => {
            let mean = summed!(|a| a) / terms;
            mean / mean.length().max(lambda_i)
        }
        // Each term is a fraction of λ_i already: the mean.
        PullReading::PerTerm => summed!(|a: DVec2| a / a.length().max(lambda_i)) / terms,
        // Eq. 16 multiplies the plain sum by λ_i.
        PullReading::UnitSum => summed!(|a: DVec2| a.try_normalize().unwrap_or(DVec2::ZERO)),
    };

    // Push (Eqs. 19–21) from every sensed body and obstacle surface within ε_r.
    let profile = PushProfile {
        c_r: params.c_r,
        mu: params.mu,
        epsilon_r: params.epsilon_r,
    };
    let mut push = DVec3::ZERO;
    let mut add_push = |profile: PushProfile, o: DVec3, away: DVec3, r: f64| {
        let (p, s) = profile.push(potential, me, o, away, r);
        push += p;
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
        add_push(
            desired.map_or(profile, |d| profile.within(d)),
            other,
            away,
            r,
        );
    }
    let mut by_obstacle = false;
    for o in view.obstacles {
        let sd = o.signed_distance(me);
        if sd > params.epsilon_r {
            continue;
        }
        by_obstacle = true;
        let surface = o.nearest_surface_point(me);
        let outward = (me - surface).try_normalize().unwrap_or(DVec3::Z);
        // Inside (a collision already): push out along the surface normal, at full strength.
        let (away, r) = if sd < 0.0 {
            (-outward, 0.0)
        } else {
            (outward, sd)
        };
        add_push(profile, surface, away, r);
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
    let mut step = shift + formation_step;
    let limit = params.max_step.max(shift.z.abs());
    step.z = (step.z + altitude).clamp(-limit, limit);
    Control {
        step: keep_apart(view, step, shift, params),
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

/// The last guard against collisions: a member closes in on a sensed body by at most half the
/// gap left above a safety distance (2.5 body radii) per iteration, and on a body that does not
/// fly with the formation (no feed-forward, maybe no avoidance) by at most the whole gap. Two
/// members doing the same can never meet, whatever push and pull say; it changes nothing
/// unless a step would eat that gap (the first steps of gathering, from a close spawn).
fn keep_apart(view: &LocalView, mut step: DVec3, shift: DVec3, params: &Params) -> DVec3 {
    let safe = 2.5 * params.uav_radius;
    for s in view.sensed {
        let gap = view.position - s.position;
        let r = gap.length();
        let Some(away) = gap.try_normalize() else {
            continue;
        };
        // A formation neighbour takes the same feed-forward step: only our own part closes in.
        let (own, share) = if s.desired.is_some() {
            (step - shift, 0.5)
        } else {
            (step, 1.0)
        };
        let allowed = ((r - safe) * share).max(0.0);
        let closing = -own.dot(away);
        if closing > allowed {
            step += (closing - allowed) * away;
        }
    }
    step
}

#[cfg(test)]
mod tests {
    use super::*;

    fn view<'a>(position: DVec3, offset: DVec2, neighbours: &'a [Neighbour]) -> LocalView<'a> {
        LocalView {
            position,
            offset,
            anchor: DVec3::new(0.0, 0.0, 5.0),
            anchor_step: DVec3::ZERO,
            round_to_slot: false,
            neighbours,
            sensed: &[],
            obstacles: &[],
        }
    }

    #[test]
    fn a_member_in_its_slot_does_not_move_and_has_zero_error() {
        let offsets = [
            DVec2::new(1.0, 0.0),
            DVec2::new(-0.5, 0.8),
            DVec2::new(-0.5, -0.8),
        ];
        let neighbours: Vec<Neighbour> = offsets[1..]
            .iter()
            .map(|o| Neighbour::new(o.extend(5.0), *o, offsets[0]))
            .collect();
        let v = view(offsets[0].extend(5.0), offsets[0], &neighbours);
        assert!(formation_error(&v) < 1e-15);
        let c = member_control(&v, 0.1, &Params::default(), &NewtonPotential);
        assert!(c.step.length() < 1e-12, "{}", c.step);
    }

    #[test]
    fn feedforward_carries_a_formed_member_with_the_anchor() {
        let mut v = view(DVec3::new(1.0, 0.0, 5.0), DVec2::new(1.0, 0.0), &[]);
        v.anchor_step = DVec3::new(0.25, 0.0, 0.0);
        let c = member_control(&v, 0.1, &Params::default(), &NewtonPotential);
        assert!(
            (c.step - v.anchor_step).length() < 1e-12,
            "carried rigidly: {}",
            c.step
        );
        let off = Params {
            feedforward: false,
            ..Params::default()
        };
        let c = member_control(&v, 0.1, &off, &NewtonPotential);
        // Without feed-forward the member chases its slot 0.25 ahead at the pull's λ_i.
        assert!(
            (c.step - DVec3::new(0.1, 0.0, 0.0)).length() < 1e-12,
            "chases: {}",
            c.step
        );
    }

    #[test]
    fn a_far_member_moves_at_most_lambda_toward_its_slot_and_climbs_to_the_anchor() {
        let v = view(DVec3::new(10.0, 0.0, 2.0), DVec2::new(1.0, 0.0), &[]);
        let c = member_control(&v, 0.1, &Params::default(), &NewtonPotential);
        assert!((c.step.truncate() - DVec2::new(-0.1, 0.0)).length() < 1e-12);
        assert!(
            (c.step.z - 0.3).abs() < 1e-12,
            "altitude step clamped to max_step"
        );
    }

    #[test]
    fn two_members_rushing_together_stop_short_of_each_other() {
        // Offsets that want them swapped, 0.3 apart: without the guard both would step 0.3 at
        // each other and pass through.
        let me = DVec3::new(0.0, 0.0, 5.0);
        let other = DVec3::new(0.3, 0.0, 5.0);
        let sensed = [Sensed {
            position: other,
            desired: Some(1.5),
        }];
        let neighbours = [Neighbour::new(
            other,
            DVec2::new(-0.75, 0.0),
            DVec2::new(0.75, 0.0),
        )];
        let mut v = view(me, DVec2::new(0.75, 0.0), &neighbours);
        v.sensed = &sensed;
        let c = member_control(&v, 0.1, &Params::default(), &NewtonPotential);
        assert!(
            c.step.x <= (0.3 - 0.25) / 2.0 + 1e-12,
            "closes by at most half the gap: {}",
            c.step
        );
    }

    #[test]
    fn close_bodies_and_obstacles_push() {
        let sensed = [Sensed {
            position: DVec3::new(0.7, 0.0, 5.0),
            desired: None,
        }];
        let obstacles = [Obstacle::Sphere {
            center: DVec3::new(1.0, 2.0, 5.0),
            radius: 1.0,
        }];
        let mut v = view(DVec3::new(1.0, 0.0, 5.0), DVec2::new(1.0, 0.0), &[]);
        v.sensed = &sensed;
        let c = member_control(&v, 0.1, &Params::default(), &NewtonPotential);
        assert!(c.step.x > 0.0, "pushed away from the UAV at -x");
        v.sensed = &[];
        v.obstacles = &obstacles;
        let c = member_control(&v, 0.1, &Params::default(), &NewtonPotential);
        assert!(c.step.y < 0.0, "pushed away from the sphere at +y");
        assert!(c.step.length() <= Params::default().max_step + 1e-12);
    }

    /// A member 10 units west of its slot beside one neighbour: the three readings of Eq. 17.
    #[test]
    fn the_pull_readings_combine_the_newton_steps_as_documented() {
        let me = DVec3::new(-10.0, 0.0, 5.0);
        let own = DVec2::new(1.0, 0.0);
        // The neighbour sits in its own slot, 1.5 north of the member's slot.
        let n = [Neighbour::new(
            DVec3::new(1.0, 1.5, 5.0),
            DVec2::new(1.0, 1.5),
            own,
        )];
        let v = view(me, own, &n);
        let with = |pull| Params {
            pull,
            max_step: 10.0,
            ..Params::default()
        };
        let lambda = 0.1;
        let step = |pull| {
            member_control(&v, lambda, &with(pull), &NewtonPotential)
                .step
                .truncate()
        };
        let a_anchor = DVec2::new(1.0, 0.0) - me.truncate();
        let other = DVec2::new(1.0, 1.5);
        let a_n = other + (me.truncate() - other).normalize() * 1.5 - me.truncate();
        // Saturated once: λ along the mean.
        let once = ((a_anchor + a_n) / 2.0).normalize() * lambda;
        assert!((step(PullReading::Saturated) - once).length() < 1e-12);
        // Per term: the mean of the two unit steps, times λ.
        let per_term = (a_anchor.normalize() + a_n.normalize()) / 2.0 * lambda;
        assert!((step(PullReading::PerTerm) - per_term).length() < 1e-12);
        // Eq. 17 as printed: the plain sum of unit vectors, times λ (nearly 2λ here).
        let sum = (a_anchor.normalize() + a_n.normalize()) * lambda;
        assert!((step(PullReading::UnitSum) - sum).length() < 1e-12);
        assert!(sum.length() > 1.9 * lambda);
    }

    #[test]
    fn under_the_switch_a_near_neighbour_only_pushes_and_the_push_can_stay_in_x_y() {
        let me = DVec3::new(1.0, 0.0, 5.0);
        let own = DVec2::new(1.0, 0.0);
        // A neighbour 0.6 away and 0.3 below, slot 1.5 away: it pulls and pushes by default.
        let there = DVec3::new(1.0, 0.52, 4.7);
        let n = [Neighbour::new(there, DVec2::new(1.0, 1.5), own)];
        let sensed = [Sensed {
            position: there,
            desired: Some(1.5),
        }];
        let v = LocalView {
            sensed: &sensed,
            ..view(me, own, &n)
        };
        let switch = Params {
            pull_push_switch: true,
            ..Params::default()
        };
        // Under the switch the only pull is the anchor's, and the member is in its slot: what
        // moves it is the push, straight away from the neighbour.
        let c = member_control(&v, 0.1, &switch, &NewtonPotential).step;
        // Away from the neighbour (which is north): south, and nothing east or west.
        assert!(
            c.y < 0.0 && c.x.abs() < 1e-12,
            "pushed away, not pulled: {c}"
        );
        let default = member_control(&v, 0.1, &Params::default(), &NewtonPotential).step;
        assert!(
            default.y < c.y - 0.05,
            "by default the pull toward d_ij adds to the push: {default} vs {c}"
        );
        // The push in x–y only: the same member, but the push's z part dropped (the altitude
        // consensus still moves it toward the neighbour's and the anchor's heights).
        let flat = Params {
            push_3d: false,
            ..switch
        };
        let f = member_control(&v, 0.1, &flat, &NewtonPotential).step;
        assert!((f.truncate() - c.truncate()).length() < 1e-12);
        let consensus = ((there.z + 5.0) / 2.0 - me.z).clamp(-0.3, 0.3);
        assert!((f.z - consensus).abs() < 1e-12, "{f} vs {consensus}");
        assert!(
            (c.z - f.z) > 0.0,
            "3-D push lifts it away from the lower neighbour"
        );
    }

    #[test]
    fn a_large_swarms_member_goes_round_a_column_on_its_slots_side() {
        // A column straight ahead between the member and its slot, 3 units on and a little to
        // one side: pushed back, the member turns round it.
        let column = [Obstacle::Cylinder {
            base: DVec2::new(1.2, 0.0),
            radius: 0.5,
            height: 12.0,
        }];
        let me = DVec3::new(0.0, 0.0, 5.0);
        let turn = |side: f64, round: bool| {
            let v = LocalView {
                anchor: me,
                obstacles: &column,
                round_to_slot: round,
                ..view(me, DVec2::new(3.0, 0.3 * side), &[])
            };
            member_control(&v, 0.1, &Params::default(), &NewtonPotential)
                .step
                .y
        };
        // The fixed turn, +90° from the push (here −y): the same way whichever side the slot
        // is on, beyond the slot's own pull sideways.
        assert!(turn(1.0, false) < 0.0 && turn(-1.0, false) < 0.0);
        // Round to the slot: toward its side, so the one on the right goes right.
        assert!(turn(1.0, true) > 0.0 && turn(-1.0, true) < 0.0);
        // No column, no turn to choose: the pull alone, alike either way.
        let open = |round: bool| {
            let v = LocalView {
                anchor: me,
                round_to_slot: round,
                ..view(me, DVec2::new(3.0, -0.3), &[])
            };
            member_control(&v, 0.1, &Params::default(), &NewtonPotential).step
        };
        assert_eq!(open(true), open(false));
    }
}
