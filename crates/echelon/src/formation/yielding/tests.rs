//! The yielding ring's tests: its geometry against brute force, its gaps' properties, and a
//! subswarm formation flown past a column.

use super::*;

/// Ring points (angles from the heading) in the band, sampled finely.
fn in_band(y: f64, w: f64, radius: f64, theta: f64) -> bool {
    (radius * theta.sin() - y).abs() <= w
}

#[test]
fn the_arcs_are_the_ring_points_in_the_band() {
    let radius = 3.8;
    for &(y, w) in &[(0.0, 1.1), (2.0, 1.1), (-3.0, 1.1), (3.5, 0.6), (-4.5, 1.0)] {
        let found = arcs(y, w, radius);
        for k in 0..3600 {
            let theta = -PI + TAU * (k as f64 + 0.5) / 3600.0;
            let on = found.iter().flatten().any(|a| {
                let t = a.from + (theta - a.from).rem_euclid(TAU);
                t <= a.to
            });
            assert_eq!(on, in_band(y, w, radius, theta), "y {y} w {w} θ {theta}");
        }
    }
    assert_eq!(
        arcs(5.0, 1.0, 3.8),
        [None, None],
        "the band misses the ring"
    );
    assert_eq!(arcs(0.0, 5.0, 3.8), [None, None], "the band covers it");
}

#[test]
fn an_arcs_extent_along_the_heading_is_its_points() {
    let radius = 2.0;
    for arc in arcs(1.5, 1.0, radius)
        .iter()
        .chain(&arcs(0.3, 0.5, radius))
        .flatten()
    {
        let xs: Vec<f64> = (0..=1000)
            .map(|k| radius * (arc.from + (arc.to - arc.from) * k as f64 / 1000.0).cos())
            .collect();
        let (lo, hi) = arc.along(radius);
        let min = xs.iter().copied().fold(f64::INFINITY, f64::min);
        let max = xs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        assert!(
            (lo - min).abs() < 1e-4 && (hi - max).abs() < 1e-4,
            "{arc:?}"
        );
    }
}

fn ring(n: usize, start: f64) -> Vec<f64> {
    (0..n)
        .map(|k| wrap(start + TAU * k as f64 / n as f64))
        .collect()
}

#[test]
fn a_gap_empties_its_arc_keeps_the_order_and_moves_nothing_far_from_it() {
    let pitch = TAU / 16.0;
    for &(centre, half, cut) in &[(0.3, 0.3, 0.28), (3.0, 0.5, -3.1), (-2.0, 0.2, -1.9)] {
        let gap = Gap {
            centre,
            half,
            open: 1.0,
            cut,
            spread: 2.0 * pitch,
            obstacle: 0,
            arc: 0,
        };
        let before = ring(16, 0.05);
        let after: Vec<f64> = before.iter().map(|&a| warp(a, &gap)).collect();
        for (&b, &a) in before.iter().zip(&after) {
            assert!(
                wrap(a - centre).abs() >= half - 1e-12,
                "{b} → {a} in the gap"
            );
            let reach = gap.spread + half + wrap(centre - cut).abs();
            if wrap(b - cut).abs() >= reach {
                assert_eq!(a, b, "far from the gap");
            }
        }
        // The order round the ring is kept: sorted from the cut, before and after.
        let from_cut = |v: &[f64]| {
            let mut w: Vec<(f64, usize)> = (v.iter().enumerate())
                .map(|(k, &a)| ((a - cut).rem_euclid(TAU), k))
                .collect();
            w.sort_by(|p, q| p.0.total_cmp(&q.0));
            w.into_iter().map(|p| p.1).collect::<Vec<_>>()
        };
        assert_eq!(from_cut(&before), from_cut(&after));
    }
}

#[test]
fn a_gap_opens_smoothly_and_closed_moves_nothing() {
    let (pitch, before) = (TAU / 12.0, ring(12, 0.0));
    let at = |open: f64| {
        let gap = Gap {
            centre: 0.1,
            half: 0.4,
            open,
            cut: 0.5 * pitch,
            spread: 2.0 * pitch,
            obstacle: 0,
            arc: 0,
        };
        before.iter().map(|&a| warp(a, &gap)).collect::<Vec<_>>()
    };
    assert!(
        at(0.0)
            .iter()
            .zip(&before)
            .all(|(a, b)| (a - b).abs() < 1e-12)
    );
    for k in 0..40 {
        let (o0, o1) = (0.025 * k as f64, 0.025 * (k + 1) as f64);
        for (a, b) in at(o0).iter().zip(&at(o1)) {
            // A fortieth of the way moves no slot more than a fortieth of the gap and drift.
            assert!(wrap(a - b).abs() <= 0.025 * 0.5, "{o0}: {}", a - b);
        }
    }
}

#[test]
fn a_ring_flown_past_a_column_keeps_its_slots_clear_of_it() {
    // A 16-gon of side 1.5 flies +x past a column crossing its path at y: every slot keeps
    // the clearance all the way, and no slot moves at more than half the column's speed
    // (0.1 a step) relative to the ring.
    let (n, radius) = (16, 1.5 / (2.0 * (PI / 16.0).sin()));
    let (w, pitch) = (0.5 + 0.6, TAU / n as f64);
    // The band grazing the ring's side at y = −3.1 would need a gap over 45° each side:
    // none opens (the push takes those members round).
    for (y, yields) in [
        (0.0, true),
        (0.4, true),
        (1.2, true),
        (2.5, true),
        (4.2, true),
    ]
    .into_iter()
    .chain([(-3.1, false)])
    {
        let home = ring(n, 0.1);
        let mut held = Vec::new();
        let (mut open_now, mut last, mut now) = (Vec::new(), home.clone(), Vec::new());
        let mut opened = false;
        for step in 0..=800 {
            let leader = DVec2::new(-40.0 + 0.1 * step as f64, 0.0);
            let column = DVec2::new(0.0, y);
            let disc = std::iter::once((column, w, 0));
            gaps(
                leader,
                radius,
                DVec2::X,
                0.1,
                disc,
                pitch,
                &held,
                &mut open_now,
            );
            open(&home, &mut open_now, &mut now);
            held.clone_from(&open_now);
            opened |= !held.is_empty();
            for (a, b) in now.iter().zip(&last) {
                let moved = radius * wrap(a - b).abs();
                assert!(
                    moved <= 0.1 / 2.0,
                    "y {y} step {step}: a slot moved {moved}"
                );
            }
            for &a in now.iter().filter(|_| yields) {
                let slot = leader + radius * DVec2::from_angle(a);
                let d = (slot - column).length();
                assert!(d >= w - 0.05, "y {y} step {step}: slot {slot}, {d} from it");
            }
            last.clone_from(&now);
        }
        assert!(
            opened == yields && held.is_empty(),
            "y {y}: opened, closed once past"
        );
        assert!(now.iter().zip(&home).all(|(a, b)| (a - b).abs() < 1e-12));
    }
}

#[test]
fn crowded_gaps_keep_neighbouring_slots_apart_and_nothing_moves_without_crowding() {
    let home = ring(16, 0.05);
    let pitch = TAU / 16.0;
    let mut out = home.clone();
    separate(&home, &mut out);
    assert_eq!(out, home, "nothing too close: nothing moves");
    // Three gaps side by side crowd one stretch of the ring.
    let mut gaps: Vec<Gap> = [0.0, 0.45, 0.9]
        .iter()
        .enumerate()
        .map(|(k, &centre)| Gap {
            centre,
            half: 0.3,
            open: 1.0,
            cut: f64::NAN,
            spread: 2.0 * pitch,
            obstacle: k as u32,
            arc: 0,
        })
        .collect();
    open(&home, &mut gaps, &mut out);
    let mut sorted = out.clone();
    sorted.sort_by(f64::total_cmp);
    for k in 0..16 {
        let gap = wrap(sorted[(k + 1) % 16] - sorted[k]);
        assert!(gap >= 0.6 * pitch - 1e-9, "{k}: {gap}");
    }
}

#[test]
fn a_subswarm_formation_yields_round_a_column_by_small_slides_and_comes_back_whole() {
    use crate::formation::{ShapeKind, Split};
    let n = 96;
    let split = Split {
        size: 16,
        min: 4,
        yields: true,
    };
    let members: Vec<usize> = (0..n).collect();
    let spawn: Vec<DVec3> = (0..n)
        .map(|k| DVec3::new((k % 12) as f64 * 1.4, (k / 12) as f64 * 1.3, 5.0))
        .collect();
    let anchor = DVec3::new(0.0, 0.0, 5.0);
    let mut f = Formation::assign_subswarms(
        &ShapeKind::Grid,
        1.5,
        split,
        &members,
        &spawn,
        anchor,
        DVec2::X,
    );
    let before = f.clone();
    let sub = f.subswarms().unwrap().clone();
    let column = [Obstacle::Cylinder {
        base: DVec2::new(30.0, sub.leaders.offset(0).unwrap().y + 1.0),
        radius: 0.5,
        height: 12.0,
    }];
    let (speed, mut changed) = (0.1, 0);
    for step in 0..900 {
        let vl = anchor + DVec3::new(speed * step as f64, 0.0, 0.0);
        let leaders: Vec<DVec3> = (0..sub.count())
            .map(|s| vl + sub.leaders.offset(s).unwrap().extend(0.0))
            .collect();
        let moves = f.yield_subswarms(&leaders, DVec2::X, speed, &column, 0.62, 0.1);
        for (_, slots) in &moves {
            for &(_, _, slid) in slots {
                assert!(slid.length() <= 0.5 * speed + 1e-9, "step {step}: {slid}");
            }
        }
        changed += moves.len();
        // Within each subswarm the slots keep apart; everyone keeps a slot.
        for s in 0..sub.count() {
            let group = sub.members(s);
            for (a, &i) in group.iter().enumerate() {
                for &j in &group[a + 1..] {
                    let d = (f.offset(i).unwrap() - f.offset(j).unwrap()).length();
                    assert!(d > 0.8, "step {step}: {i} and {j} {d} apart");
                }
            }
        }
    }
    assert!(changed > 0, "it yielded");
    for m in 0..n {
        assert_eq!(f.offset(m), before.offset(m), "member {m} back in its slot");
    }
}
