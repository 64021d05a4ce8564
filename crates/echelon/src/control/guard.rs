//! The collision guard, the last word on a member's step: whatever push and pull say, a member
//! never closes in on a sensed body or an obstacle faster than the gap left allows.

use glam::{DVec2, DVec3};

use super::{LocalView, Sensed, slid};
use crate::params::Params;

/// The collision guard's safety distance in body radii: a formation must keep its members at
/// least this far apart, or the guard holds them off their slots.
pub(crate) const SAFE_RADII: f64 = 2.5;

/// How many more passes over every bound a step a wall moved gets, before it is given up for
/// a hover.
const ROUNDS: usize = 8;

/// What a pass may leave of a bound's excess and still count it kept (map units): a step moved
/// onto a bound sits on it only to rounding.
const KEPT: f64 = 1e-9;

/// The last guard against collisions. A member closes in on a sensed body by at most half the
/// gap left above a safety distance (2.5 body radii) per iteration, on a body that does not fly
/// with the formation (no feed-forward, maybe no avoidance) by at most the whole gap, and on an
/// obstacle's surface by at most the whole gap above half the safety distance. Two members
/// doing the same can never meet, nor a member enter a wall, whatever push and pull say; it
/// changes nothing unless a step would eat a gap (the first steps of gathering, from a close
/// spawn; a member squeezed against a wall).
///
/// Each bound is a half-space of steps. A step a wall moved is passed over every bound again,
/// until all hold (the passes reach a step in their intersection, if there is one); if none
/// does within [`ROUNDS`] (a member wedged between two walls), it hovers, which closes in on no
/// wall.
///
/// `nearest` is the least signed distance to an obstacle the controller measured, from the
/// member after its feed-forward step: distances are 1-Lipschitz, so no wall is measured again
/// unless a step could reach its bound.
pub(super) fn keep_apart(
    view: &LocalView,
    step: DVec3,
    shift: DVec3,
    params: &Params,
    nearest: f64,
) -> DVec3 {
    // A loop of its own without fences: the common case's is as it was before there were any.
    match view.fences.is_empty() {
        true => keep_apart_in::<false>(view, step, shift, params, nearest),
        false => keep_apart_in::<true>(view, step, shift, params, nearest),
    }
}

/// [`keep_apart`], `FENCED` when the view holds geofences.
#[inline(always)]
fn keep_apart_in<const FENCED: bool>(
    view: &LocalView,
    step: DVec3,
    shift: DVec3,
    params: &Params,
    nearest: f64,
) -> DVec3 {
    let safe = SAFE_RADII * params.uav_radius + view.margin;
    let clear = 0.5 * safe;
    let me = slid(view.position + shift, view.slide);
    // The fences' walls are walls too, measured from the same point.
    let nearest = match FENCED {
        false => nearest,
        true => (view.fences.iter())
            .filter_map(|f| f.wall(me))
            .fold(nearest, |n, (sd, _)| n.min(sd)),
    };
    // The way from where `nearest` was measured: every wall is at least `nearest - d` away.
    let d = (me - view.position).length();
    // A formation neighbour a wall may hold: within `clear` and the formation's step of one.
    // It cannot be counted on to take that step, whichever way the wall's bound turns its own
    // (a neighbour sensed is within ε_r, so none is near a wall unless the member is too).
    let held_within = clear + shift.length();
    let walls_near = nearest - d < params.epsilon_r + held_within;
    let held = |p: DVec3| {
        walls_near
            && ((view.obstacles.iter()).any(|o| o.signed_distance(p) < held_within)
                || (FENCED
                    && (view.fences.iter())
                        .any(|f| f.wall(p).is_some_and(|(sd, _)| sd < held_within))))
    };
    // A step moved onto one body's bound may cross another's (a member among three
    // neighbours of a tight square): passed again until all hold, as for walls below.
    let (mut step, mut moved) = bodies(view, step, shift, safe, &held);
    for _ in 0..ROUNDS {
        if !moved {
            break;
        }
        (step, moved) = bodies(view, step, shift, safe, &held);
    }
    if moved {
        step = settle(view, step, shift, safe, &held);
    }
    if nearest - d - clear >= step.length() {
        return step;
    }
    let (mut step, walled) = walls::<FENCED>(view, step, clear);
    if !walled {
        return step;
    }
    for _ in 0..ROUNDS {
        let (s, by_body) = bodies(view, step, shift, safe, &held);
        let (s, by_wall) = walls::<FENCED>(view, s, clear);
        step = s;
        if !by_body && !by_wall {
            return step;
        }
    }
    DVec3::ZERO
}

/// The step kept from closing in on the sensed bodies faster than their bounds allow, and
/// whether a bound was broken by more than [`KEPT`].
fn bodies(
    view: &LocalView,
    mut step: DVec3,
    shift: DVec3,
    safe: f64,
    held: &impl Fn(DVec3) -> bool,
) -> (DVec3, bool) {
    // A formation neighbour takes the same feed-forward step, and is sensed where its slot
    // slides it: only our own part closes in, from where ours slides us.
    let (sliding, slid_from) = (view.slide != DVec2::ZERO, slid(view.position, view.slide));
    let mut broken = false;
    for s in view.sensed {
        let (from, [k, l], share) = bound(view, s, shift, (sliding, slid_from), held);
        // The member's own part of the step, what closes in.
        let own = step - k - l;
        let gap = from - s.position;
        let r = gap.length();
        let allowed = ((r - safe) * share).max(0.0);
        // A step shorter than the allowance cannot close in by more, whatever its direction
        // (the margin covers the dot product's rounding): the bound holds as the step is.
        if own.length_squared() * (1.0 + 1e-9) < allowed * allowed {
            continue;
        }
        let Some(away) = gap.try_normalize() else {
            continue;
        };
        let closing = -own.dot(away);
        if closing > allowed {
            broken |= closing > allowed + KEPT;
            step += (closing - allowed) * away;
        }
    }
    (step, broken)
}

/// How a sensed body bounds the member's step: where the gap to it is measured from, what of
/// the step is the member's own (the step less the two parts the body is counted on to take
/// too) and the member's share of the gap above the safety distance.
#[inline(always)]
fn bound(
    view: &LocalView,
    s: &Sensed,
    shift: DVec3,
    (sliding, slid_from): (bool, DVec3),
    held: &impl Fn(DVec3) -> bool,
) -> (DVec3, [DVec3; 2], f64) {
    let slide = view.slide.extend(0.0);
    match (s.desired, sliding) {
        // One a wall holds, or one not heard this step, may not take the formation's step:
        // the member's own whole step closes in, by at most its half of the gap.
        (Some(_), _) if !s.paced || held(s.position) => (view.position, [DVec3::ZERO; 2], 0.5),
        (Some(_), false) => (view.position, [shift, DVec3::ZERO], 0.5),
        (Some(_), true) => (slid_from, [shift, slide], 0.5),
        (None, _) => (view.position, [DVec3::ZERO; 2], 1.0),
    }
}

/// A step the passes over the bodies did not settle (bounds nearly opposed, or none that holds
/// them all; 8 passes left a member of a tight square closing on its neighbours by a few
/// thousandths, and a pair came to 0.224 of the 0.25 kept): taken back toward a step that
/// breaks no bound, riding the formation's step or else hovering, as far as every bound
/// allows. Every bound is a half-space of steps, so along that line each allows a fraction
/// of the way; hovering, if neither breaks none.
fn settle(
    view: &LocalView,
    step: DVec3,
    shift: DVec3,
    safe: f64,
    held: &impl Fn(DVec3) -> bool,
) -> DVec3 {
    let slid_from = (view.slide != DVec2::ZERO, slid(view.position, view.slide));
    let Some(base) = [shift, DVec3::ZERO]
        .into_iter()
        .find(|&b| !bodies(view, b, shift, safe, held).1)
    else {
        return DVec3::ZERO;
    };
    let way = step - base;
    let mut most = 1.0_f64;
    for s in view.sensed {
        let (from, [k, l], share) = bound(view, s, shift, slid_from, held);
        let gap = from - s.position;
        let Some(away) = gap.try_normalize() else {
            continue;
        };
        let allowed = ((gap.length() - safe) * share).max(0.0);
        // closing(α) = closing(base) + α · (−way · away), and closing(base) ≤ allowed.
        let (at_base, rate) = (-(base - k - l).dot(away), -way.dot(away));
        if rate > 0.0 {
            most = most.min(((allowed - at_base) / rate).max(0.0));
        }
    }
    base + most * way
}

/// The step kept from closing in on an obstacle's surface by more than the gap above `clear`
/// (an obstacle does not move), and whether a bound was broken by more than [`KEPT`]. The
/// distance to a convex body grows along a step at least as fast as its gradient says, so a
/// member kept to its bound never comes nearer than `clear`; one already nearer (or inside)
/// does not close in at all.
fn walls<const FENCED: bool>(view: &LocalView, mut step: DVec3, clear: f64) -> (DVec3, bool) {
    let reach = step.length();
    let mut broken = false;
    for o in view.obstacles {
        let sd = o.signed_distance(view.position);
        if sd - clear >= reach {
            continue;
        }
        let (_, Some(out)) = o.outward(view.position, sd) else {
            continue;
        };
        let allowed = (sd - clear).max(0.0);
        let closing = -step.dot(out);
        if closing > allowed {
            broken |= closing > allowed + KEPT;
            step += (closing - allowed) * out;
        }
    }
    // A fence's wall as an obstacle's surface, in x–y: a member kept off it slides along it
    // inside the guard, kept off its neighbours too, where the fencing of its step after the
    // controller (`geofence::keep`) would have slid it into them.
    for f in view.fences.iter().filter(|_| FENCED) {
        let Some((sd, out)) = f.wall(view.position) else {
            continue;
        };
        if sd - clear >= reach {
            continue;
        }
        let allowed = (sd - clear).max(0.0);
        let closing = -step.truncate().dot(out);
        if closing > allowed {
            broken |= closing > allowed + KEPT;
            step += ((closing - allowed) * out).extend(0.0);
        }
    }
    (step, broken)
}

#[cfg(test)]
mod tests {
    use glam::{DVec2, DVec3};
    use proptest::prelude::*;

    use super::*;
    use crate::control::Sensed;
    use crate::world::Obstacle;

    fn view<'a>(position: DVec3, obstacles: &'a [Obstacle]) -> LocalView<'a> {
        LocalView {
            position,
            offset: DVec2::ZERO,
            anchor: position,
            anchor_step: DVec3::ZERO,
            neighbours: &[],
            sensed: &[],
            obstacles,
            fences: &[],
            round_to_slot: false,
            clear_by: 0.0,
            margin: 0.0,
            slide: DVec2::ZERO,
        }
    }

    /// A body sensed at `position`: a formation member at d_ij `desired` (pulled too), heard
    /// this step if `paced`; or, with no `desired`, one flying on its own.
    fn body(position: DVec3, desired: Option<f64>, paced: bool) -> Sensed {
        Sensed {
            position,
            desired,
            pulled: desired.is_some(),
            paced,
        }
    }

    /// Where the controller measured nothing: every wall is measured again.
    const UNKNOWN: f64 = f64::NEG_INFINITY;

    fn column(x: f64, y: f64, radius: f64) -> Obstacle {
        Obstacle::Cylinder {
            base: DVec2::new(x, y),
            radius,
            height: 10.0,
        }
    }

    #[test]
    fn a_step_into_a_wall_stops_at_half_the_safety_distance_and_keeps_its_way_along_it() {
        let p = Params::default();
        let clear = 0.5 * SAFE_RADII * p.uav_radius;
        let wall = [column(2.0, 0.0, 1.0)];
        let x = DVec3::new(0.8, 0.0, 5.0);
        let step = keep_apart(
            &view(x, &wall),
            DVec3::new(0.3, 0.1, 0.0),
            DVec3::ZERO,
            &p,
            UNKNOWN,
        );
        assert!((step.x - (0.2 - clear)).abs() < 1e-12, "{step}");
        assert_eq!(step.y, 0.1, "along the wall");
        // Already inside: it may leave, never go deeper.
        let inside = DVec3::new(1.2, 0.0, 5.0);
        let v = view(inside, &wall);
        let deeper = keep_apart(&v, DVec3::new(0.1, 0.0, 0.0), DVec3::ZERO, &p, UNKNOWN);
        assert!(deeper.x.abs() < 1e-12, "{deeper}");
        let out = keep_apart(&v, DVec3::new(-0.1, 0.0, 0.0), DVec3::ZERO, &p, UNKNOWN);
        assert_eq!(out.x, -0.1);
    }

    #[test]
    fn a_member_wedged_between_two_walls_closes_in_on_neither() {
        // Two columns 0.2 apart, the member between them: no step toward either is allowed.
        let p = Params::default();
        let walls = [column(-1.1, 0.0, 1.0), column(1.1, 0.0, 1.0)];
        let x = DVec3::new(0.0, -0.3, 5.0);
        let v = view(x, &walls);
        let step = keep_apart(&v, DVec3::new(0.2, 0.25, 0.0), DVec3::ZERO, &p, UNKNOWN);
        for w in &walls {
            assert!(
                w.signed_distance(x + step) >= w.signed_distance(x) - 1e-9,
                "{step}"
            );
        }
    }

    #[test]
    fn a_member_does_not_ride_the_formations_step_into_a_neighbour_a_wall_holds() {
        // The formation steps east into a column; a neighbour sits at the column's bound, 0.3
        // east of the member (the safety distance 0.25): the member may close by half of 0.05.
        let p = Params::default();
        let wall = [column(2.0, 0.0, 1.0)];
        let (x, shift) = (DVec3::new(0.565, 0.0, 5.0), DVec3::new(0.1, 0.0, 0.0));
        let held = [Sensed {
            position: DVec3::new(0.865, 0.0, 5.0),
            desired: Some(0.3),
            pulled: true,
            paced: true,
        }];
        let mut v = view(x, &wall);
        v.sensed = &held;
        let nearest = wall[0].signed_distance(x + shift);
        let step = keep_apart(&v, shift, shift, &p, nearest);
        assert!((step.x - 0.025).abs() < 1e-12, "{step}");
        // Away from the wall it rides the formation's step as before.
        let free = [Sensed {
            position: DVec3::new(-2.435, 0.0, 5.0),
            ..held[0]
        }];
        let far = DVec3::new(-2.735, 0.0, 5.0);
        let mut v = view(far, &wall);
        v.sensed = &free;
        let nearest = wall[0].signed_distance(far + shift);
        assert_eq!(keep_apart(&v, shift, shift, &p, nearest), shift);
    }

    /// Open: where no step keeps every bound, the guard hovers, and a neighbour riding the
    /// formation's step from behind closes in on the member by the whole step. Keeping the
    /// passes' own step instead, or whichever candidate breaks its bounds least, fixes this
    /// case but let a pair touch in the fold between a box and a sphere
    /// (`a_large_swarm_flowing_between_a_box_and_a_sphere_enters_neither`). Found by review.
    #[test]
    #[ignore = "open: hovering where no step keeps every bound (README)"]
    fn where_no_step_keeps_every_bound_the_member_does_not_hover_into_the_one_behind() {
        // A formation neighbour 0.26 behind rides the formation's step (0.1 east); a hovering
        // body 0.3 ahead. Hovering lets the neighbour close to 0.16, a contact (0.2).
        let p = Params::default();
        let touch = 2.0 * p.uav_radius;
        let x = DVec3::new(0.0, 0.0, 5.0);
        let shift = DVec3::new(0.1, 0.0, 0.0);
        let sensed = [
            body(DVec3::new(-0.26, 0.0, 5.0), Some(0.3), true),
            body(DVec3::new(0.3, 0.0, 5.0), None, false),
        ];
        let mut v = view(x, &[]);
        v.sensed = &sensed;
        let kept = x + keep_apart(&v, shift, shift, &p, UNKNOWN);
        let behind = sensed[0].position + shift;
        assert!((kept - behind).length() >= touch, "{kept}");
        assert!((kept - sensed[1].position).length() >= touch, "{kept}");
    }

    #[test]
    fn a_member_kept_off_a_body_is_not_slid_along_a_fence_into_it() {
        use crate::geofence::{FenceKind, Geofence, keep};
        // A keep-out above y = 1; the member 0.02 below its wall, a hovering body 0.26 below
        // and ahead of it. Kept off the body, the step turns up into the zone; fenced after
        // the guard, it was slid back down along the wall, 0.16 from the body.
        let p = Params::default();
        let safe = SAFE_RADII * p.uav_radius;
        let corners = [(-10.0, 1.0), (10.0, 1.0), (10.0, 5.0), (-10.0, 5.0)];
        let fence = [Geofence {
            kind: FenceKind::KeepOut,
            polygon: corners.map(|(x, y)| DVec2::new(x, y)).to_vec(),
            floor: 0.0,
            ceiling: 10.0,
        }];
        let x = DVec3::new(0.0, 0.98, 5.0);
        let hovering = [body(DVec3::new(0.1, 0.74, 5.0), None, false)];
        let mut v = view(x, &[]);
        v.sensed = &hovering;
        let step = DVec3::new(0.1, 0.0, 0.0);
        let guarded = keep_apart(&v, step, DVec3::ZERO, &p, UNKNOWN);
        let slid = keep(&fence, x, x + guarded, p.uav_radius);
        assert!((slid - hovering[0].position).length() < safe, "{slid}");
        // With the fence in the view the guard holds the member off both.
        v.fences = &fence;
        let kept = x + keep_apart(&v, step, DVec3::ZERO, &p, UNKNOWN);
        let wall = |q: DVec3| fence[0].wall(q).unwrap().0;
        assert!(wall(kept) >= wall(x) - 1e-9, "{kept}");
        assert!(
            (kept - hovering[0].position).length() >= safe - 1e-9,
            "{kept}"
        );
        assert_eq!(
            keep(&fence, x, kept, p.uav_radius),
            kept,
            "nothing left to fence"
        );
    }

    #[test]
    fn a_member_does_not_ride_the_formations_step_into_a_neighbour_it_has_not_heard() {
        // A neighbour 0.3 ahead (the safety distance 0.25), the formation stepping toward it:
        // heard this step, it is counted on to step too, and the member takes the whole step;
        // not heard (its link just lost, it hovers), the member closes by half of 0.05.
        let p = Params::default();
        let (x, shift) = (DVec3::new(0.0, 0.0, 5.0), DVec3::new(0.1, 0.0, 0.0));
        let heard = [Sensed {
            position: DVec3::new(0.3, 0.0, 5.0),
            desired: Some(0.3),
            pulled: true,
            paced: true,
        }];
        let mut v = view(x, &[]);
        v.sensed = &heard;
        assert_eq!(keep_apart(&v, shift, shift, &p, UNKNOWN), shift);
        let silent = [Sensed {
            paced: false,
            ..heard[0]
        }];
        v.sensed = &silent;
        let step = keep_apart(&v, shift, shift, &p, UNKNOWN);
        assert!((step.x - 0.025).abs() < 1e-12, "{step}");
        assert!(step.y.abs() < 1e-12 && step.z.abs() < 1e-12, "{step}");
    }

    #[test]
    fn a_step_kept_off_one_neighbour_is_not_pushed_into_another() {
        // Two neighbours 0.3 away at ±60° ahead, a step a little over both bounds. Kept off
        // each in turn, it is turned onto the other; passed again, it keeps off both.
        let p = Params::default();
        let safe = SAFE_RADII * p.uav_radius;
        let x = DVec3::new(0.0, 0.0, 5.0);
        let at = |deg: f64| {
            let a = deg.to_radians();
            x + 0.3 * DVec3::new(a.cos(), a.sin(), 0.0)
        };
        let two = [-60.0, 60.0].map(|deg| Sensed {
            position: at(deg),
            desired: None,
            pulled: false,
            paced: false,
        });
        let mut v = view(x, &[]);
        v.sensed = &two;
        let step = keep_apart(&v, DVec3::new(0.11, 0.0, 0.0), DVec3::ZERO, &p, UNKNOWN);
        for s in &two {
            let away = (x - s.position).normalize();
            let closing = -step.dot(away);
            // (The passes close in on the corner of the two bounds geometrically: within a
            // millionth, where one pass left 0.004 over.)
            assert!(
                closing <= (0.3 - safe) + 1e-6,
                "{step}: closes {closing} on {}",
                s.position
            );
        }
    }

    proptest! {
        /// Whatever the step, among up to three convex walls of every kind, the member ends no
        /// nearer a wall than half the safety distance, or than it was if it was nearer.
        #[test]
        fn no_step_brings_a_member_nearer_a_wall_than_its_bound(
            x in (-1.0..1.0f64, -1.0..1.0f64, 4.5..5.5f64),
            step in (-0.4..0.4f64, -0.4..0.4f64, -0.3..0.3f64),
            walls in proptest::collection::vec((0usize..3, -2.0..2.0f64, -2.0..2.0f64, 0.2..1.5f64), 1..4),
        ) {
            let p = Params::default();
            let clear = 0.5 * SAFE_RADII * p.uav_radius;
            let walls: Vec<Obstacle> = walls
                .iter()
                .map(|&(kind, cx, cy, r)| match kind {
                    0 => column(cx, cy, r),
                    1 => Obstacle::Sphere { center: DVec3::new(cx, cy, 5.0), radius: r },
                    _ => Obstacle::Box {
                        min: DVec3::new(cx - r, cy - 0.5 * r, 0.0),
                        max: DVec3::new(cx + r, cy + 0.5 * r, 8.0),
                    },
                })
                .collect();
            let x = DVec3::new(x.0, x.1, x.2);
            let v = view(x, &walls);
            let step = DVec3::new(step.0, step.1, step.2);
            // The controller's own measure of the nearest wall, from where it stood.
            let nearest = walls.iter().map(|w| w.signed_distance(x)).fold(f64::INFINITY, f64::min);
            let kept = keep_apart(&v, step, DVec3::ZERO, &p, nearest);
            for w in &walls {
                let (before, after) = (w.signed_distance(x), w.signed_distance(x + kept));
                prop_assert!(after >= before.min(clear) - 1e-9, "{w:?}: {before} -> {after} by {kept}");
            }
        }

        /// Whatever the step, among up to five bodies crowding the member, the member closes
        /// in on none by more than its share of the gap above the safety distance, so two
        /// members doing the same never come nearer than it: wherever some step breaks no
        /// bound. That is so with the formation holding still (bodies of every kind: formation
        /// members that take the formation's step or may not, bodies that fly on their own),
        /// or with every body a formation member that takes the formation's step.
        #[test]
        fn no_step_closes_in_on_a_body_by_more_than_its_share(
            step in (-0.3..0.3f64, -0.3..0.3f64, -0.1..0.1f64),
            moving in proptest::option::of((-0.1..0.1f64, -0.1..0.1f64)),
            bodies in proptest::collection::vec(
                (0.0..std::f64::consts::TAU, 0.18..0.45f64, -0.05..0.05f64, 0usize..3),
                1..6,
            ),
        ) {
            let shift = moving.map_or(DVec3::ZERO, |(x, y)| DVec3::new(x, y, 0.0));
            let kind = |k: usize| if moving.is_some() { 0 } else { k };
            let p = Params::default();
            let safe = SAFE_RADII * p.uav_radius;
            let x = DVec3::new(0.0, 0.0, 5.0);
            let sensed: Vec<Sensed> = bodies
                .iter()
                .map(|&(angle, r, dz, k)| {
                    let position = x + DVec3::new(r * angle.cos(), r * angle.sin(), dz);
                    body(position, (kind(k) < 2).then_some(0.3), kind(k) == 0)
                })
                .collect();
            let mut v = view(x, &[]);
            v.sensed = &sensed;
            let step = DVec3::new(step.0, step.1, step.2);
            let kept = keep_apart(&v, step, shift, &p, UNKNOWN);
            for s in &sensed {
                let (own, share) = match (s.desired, s.paced) {
                    (Some(_), true) => (kept - shift, 0.5),
                    (Some(_), false) => (kept, 0.5),
                    (None, _) => (kept, 1.0),
                };
                let gap = x - s.position;
                let allowed = ((gap.length() - safe) * share).max(0.0);
                let closing = -own.dot(gap.normalize());
                prop_assert!(closing <= allowed + 1e-9, "{s:?}: closes {closing} > {allowed} by {kept}");
            }
        }
    }
}
