//! The controller's tests, a behaviour of `member_control` each.

use super::*;

fn view<'a>(position: DVec3, offset: DVec2, neighbours: &'a [Neighbour]) -> LocalView<'a> {
    LocalView {
        position,
        offset,
        anchor: DVec3::new(0.0, 0.0, 5.0),
        anchor_step: DVec3::ZERO,
        round_to_slot: false,
        clear_by: 0.0,
        margin: 0.0,
        slide: DVec2::ZERO,
        neighbours,
        sensed: &[],
        obstacles: &[],
        fences: &[],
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
        pulled: true,
        paced: true,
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

/// Under a vehicle model each reference may sit off its vehicle: the guard keeps the pair's
/// references that much farther apart (the margin), so that the vehicles keep the safety
/// distance too. A member pulled east at λ toward a body 0.3 ahead that does not fly with the
/// formation (outside a tiny ε_r, so that only the guard acts): it closes by the whole gap
/// over the safety distance (0.25) and the margin, never more.
#[test]
fn the_guard_keeps_the_references_apart_by_the_margin_too() {
    let me = DVec3::new(0.0, 0.0, 5.0);
    let params = Params {
        epsilon_r: 0.2,
        ..Params::default()
    };
    for (margin, expected) in [(0.0, 0.05), (0.02, 0.03), (0.05, 0.0), (0.1, 0.0)] {
        let sensed = [Sensed {
            position: DVec3::new(0.3, 0.0, 5.0),
            desired: None,
            pulled: false,
            paced: false,
        }];
        let mut v = view(me, DVec2::new(5.0, 0.0), &[]);
        v.sensed = &sensed;
        v.margin = margin;
        let c = member_control(&v, 0.1, &params, &NewtonPotential);
        assert!(
            (c.step.x - expected).abs() < 1e-12,
            "margin {margin}: {}",
            c.step
        );
    }
}

#[test]
fn close_bodies_and_obstacles_push() {
    let sensed = [Sensed {
        position: DVec3::new(0.7, 0.0, 5.0),
        desired: None,
        pulled: false,
        paced: false,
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

/// A member that got inside a column is pushed out through its nearest face, under either
/// potential, even with its slot inside the column ahead of it: not further in.
#[test]
fn a_member_inside_an_obstacle_is_pushed_out_through_its_nearest_face() {
    let column = [Obstacle::Cylinder {
        base: DVec2::new(2.0, 0.0),
        radius: 1.0,
        height: 10.0,
    }];
    // 0.3 inside the column's west face, its slot at the column's axis.
    let mut v = view(DVec3::new(1.3, 0.1, 5.0), DVec2::new(2.0, 0.0), &[]);
    v.obstacles = &column;
    for potential in [PotentialKind::Newton, PotentialKind::Paper] {
        let c = control_for(potential, &v, 0.1, &Params::default());
        let after = v.position + c.step;
        assert!(c.step.x < -0.2, "{potential:?}: {}", c.step);
        assert!(
            column[0].signed_distance(after) > column[0].signed_distance(v.position),
            "{potential:?}: from {} to {after}",
            v.position
        );
    }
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
        pulled: true,
        paced: true,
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
            fences: &[],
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

#[test]
fn a_large_swarms_member_is_pushed_by_a_column_only_where_its_way_to_its_slot_comes_near_it() {
    let column = [Obstacle::Cylinder {
        base: DVec2::new(0.0, 1.3),
        radius: 0.5,
        height: 12.0,
    }];
    let p = Params::default();
    let balance = PushProfile::of(&p).balance();
    let me = DVec3::new(0.0, 0.0, 5.0);
    let step = |slot: DVec2, round: bool| {
        let v = LocalView {
            anchor: DVec3::new(0.0, 0.0, 5.0),
            obstacles: &column,
            fences: &[],
            round_to_slot: round,
            clear_by: if round { balance } else { 0.0 },
            margin: 0.0,
            ..view(me, slot, &[])
        };
        member_control(&v, 0.1, &p, &NewtonPotential).step
    };
    // In its slot 0.8 from the column's surface (beyond the balance distance, within ε_r): a
    // large swarm's member stays; a small swarm's is pushed away as the paper says.
    assert!(0.8 > balance && 0.8 < p.epsilon_r, "{balance}");
    assert_eq!(step(DVec2::ZERO, true), DVec3::ZERO);
    assert!(
        step(DVec2::ZERO, false).y < -1e-3,
        "{}",
        step(DVec2::ZERO, false)
    );
    // Its slot beyond the column: the way there crosses it, and the push is back.
    let beyond = DVec2::new(0.0, 2.6);
    let pushed = step(beyond, true);
    let unpushed = {
        let v = LocalView {
            anchor: DVec3::new(0.0, 0.0, 5.0),
            round_to_slot: true,
            clear_by: balance,
            margin: 0.0,
            ..view(me, beyond, &[])
        };
        member_control(&v, 0.1, &p, &NewtonPotential).step
    };
    assert!(pushed.y < unpushed.y - 1e-3, "{pushed} vs {unpushed}");
}

/// A formation neighbour inside d_ij pushes a member in its slot by at most half of what the
/// pair lacks (the neighbour makes up the other half), however stiff the push is there; at a
/// loose spacing the cap does not bind and the push is Eq. 20's.
#[test]
fn a_neighbours_push_makes_up_at_most_half_of_the_gap() {
    let p = Params::default();
    let lambda = 0.1;
    let push_alone = |r: f64, d: f64| {
        let sensed = [Sensed {
            position: DVec3::new(r, 0.0, 5.0),
            desired: Some(d),
            pulled: false,
            paced: true,
        }];
        let mut v = view(DVec3::new(0.0, 0.0, 5.0), DVec2::ZERO, &[]);
        v.sensed = &sensed;
        member_control(&v, lambda, &p, &NewtonPotential).step
    };
    // Spacing 0.3, 0.25 apart: Eq. 20 alone would step 0.179 away, 3.6 times the gap.
    let profile = PushProfile::of(&p).within(0.3);
    assert!(lambda * profile.magnitude(0.25) > 0.17);
    let step = push_alone(0.25, 0.3);
    assert!(
        (step - DVec3::new(-0.025, 0.0, 0.0)).length() < 1e-12,
        "{step}"
    );
    // Spacing 1.5, 1.0 apart: λ (g(1.0) − g(1.5)), well under half the gap.
    let free = lambda * PushProfile::of(&p).within(1.5).magnitude(1.0);
    assert!(free < 0.25);
    let step = push_alone(1.0, 1.5);
    assert!(
        (step - DVec3::new(-free, 0.0, 0.0)).length() < 1e-15,
        "{step}"
    );
}

/// A neighbour inside d_ij that the pull holds too: its push makes up half the gap less what
/// the member's pull toward d_ij from it does (a fifth of the gap, unsaturated, in a view of
/// four neighbours and the anchor), so that the pair, both doing so, opens by the gap and no
/// more (a line of five at spacing 0.4 swung about its slots every iteration and stalled).
#[test]
fn a_pulled_neighbours_push_counts_the_pulls_share_of_the_gap() {
    let p = Params::default();
    let (lambda, d, r) = (0.1, 0.4, 0.35);
    let me = DVec3::new(0.0, 0.0, 5.0);
    // Three far neighbours exactly at their distances and the anchor at the member's slot:
    // their terms are zero, and the pull is the close one's (d − r)/5 away from it.
    let own = DVec2::ZERO;
    let at = |x: f64, y: f64| DVec3::new(x, y, 5.0);
    let mut n = vec![Neighbour::new(at(r, 0.0), DVec2::new(d, 0.0), own)];
    for (x, y) in [(-0.8, 0.0), (0.0, 0.8), (0.0, -0.8)] {
        n.push(Neighbour::new(at(x, y), DVec2::new(x, y), own));
    }
    let step = |pulled: bool| {
        let sensed = [Sensed {
            position: at(r, 0.0),
            desired: Some(d),
            pulled,
            paced: true,
        }];
        let v = LocalView {
            sensed: &sensed,
            anchor: me,
            ..view(me, own, &n)
        };
        member_control(&v, lambda, &p, &NewtonPotential).step
    };
    let gap = d - r;
    let pull = gap / 5.0;
    // Pulled: the pull's fifth and the push's capped rest make up half the gap together.
    let held = step(true);
    assert!((held.x + 0.5 * gap).abs() < 1e-12, "{held}");
    // Not pulled (not heard this step): the push alone may make up half.
    let alone = step(false);
    assert!((alone.x + pull + 0.5 * gap).abs() < 1e-12, "{alone}");
}
