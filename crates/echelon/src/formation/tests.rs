use super::*;

#[test]
fn assignment_respects_heading_and_desired_distances() {
    let positions: Vec<DVec3> = [[0.0, 0.0], [3.0, 0.0], [1.5, 2.0]]
        .iter()
        .map(|p| DVec3::new(p[0], p[1], 5.0))
        .collect();
    let anchor = DVec3::new(1.5, 0.8, 5.0);
    let heading = DVec2::new(0.0, 1.0);
    let f = Formation::assign(
        &ShapeKind::Auto,
        1.5,
        &[0, 1, 2],
        &positions,
        anchor,
        heading,
        None,
    );
    assert_eq!(f.shape, "triangle");
    for (i, j) in [(0, 1), (1, 2), (0, 2)] {
        assert!((f.desired_distance(i, j).unwrap() - 1.5).abs() < 1e-12);
    }
    // The top vertex points along the heading (+y) and goes to member 2, the one up there.
    let top = f.offset(2).unwrap();
    assert!(top.x.abs() < 1e-12 && top.y > 0.0);
    assert!((f.radius - 1.5 / 3f64.sqrt()).abs() < 1e-12);
}

#[test]
fn lt_leader_takes_the_top_at_offset_zero() {
    let positions: Vec<DVec3> = (0..4).map(|k| DVec3::new(k as f64, 0.0, 5.0)).collect();
    let f = Formation::assign(
        &ShapeKind::Auto,
        1.5,
        &[0, 1, 2, 3],
        &positions,
        positions[0],
        DVec2::X,
        Some(0),
    );
    assert_eq!(f.offset(0), Some(DVec2::ZERO));
    assert!(
        (1..4).all(|m| f.offset(m).unwrap().x < 0.0),
        "followers behind the leader"
    );
    assert!(
        (f.desired_distance(0, 1).unwrap() - 1.5).abs() < 1e-9
            || (f.desired_distance(0, 3).unwrap() - 1.5).abs() < 1e-9
    );
}

#[test]
fn large_swarms_get_a_sparse_graph_of_the_nearest_slots() {
    let n = 400;
    let positions: Vec<DVec3> = (0..n)
        .map(|k| DVec3::new((k % 20) as f64 * 2.0, (k / 20) as f64 * 2.0, 5.0))
        .collect();
    let members: Vec<usize> = (0..n).collect();
    let f = Formation::assign(
        &ShapeKind::Grid,
        1.5,
        &members,
        &positions,
        DVec3::new(19.0, 19.0, 5.0),
        DVec2::X,
        None,
    );
    for i in 0..n {
        let near: Vec<usize> = f.neighbours(i).collect();
        assert_eq!(near.len(), SPARSE_NEIGHBOURS, "member {i}");
        // Brute force: the chosen slots are as near as the 8 nearest can be (ties aside).
        let oi = f.offset(i).unwrap();
        let mut all: Vec<f64> = (0..n)
            .filter(|&j| j != i)
            .map(|j| (f.offset(j).unwrap() - oi).length())
            .collect();
        all.sort_by(f64::total_cmp);
        let mut chosen: Vec<f64> = near
            .iter()
            .map(|&j| (f.offset(j).unwrap() - oi).length())
            .collect();
        chosen.sort_by(f64::total_cmp);
        assert_eq!(chosen, all[..SPARSE_NEIGHBOURS], "member {i}");
    }
    let small = Formation::assign(
        &ShapeKind::Grid,
        1.5,
        &members[..EXACT_MAX],
        &positions,
        DVec3::ZERO,
        DVec2::X,
        None,
    );
    assert_eq!(small.neighbours(0).count(), EXACT_MAX - 1, "complete graph");
}

#[test]
fn remove_drops_a_member() {
    let positions: Vec<DVec3> = (0..3).map(|k| DVec3::new(k as f64, 1.0, 5.0)).collect();
    let mut f = Formation::assign(
        &ShapeKind::Auto,
        1.5,
        &[0, 1, 2],
        &positions,
        DVec3::ZERO,
        DVec2::X,
        None,
    );
    f.remove(1);
    assert_eq!(f.members(), &[0, 2]);
    assert!(f.desired_distance(0, 1).is_none());
}

#[test]
fn the_complete_rows_are_the_links_in_order() {
    let links = |f: &Formation, i: usize| {
        let mut out = Vec::new();
        f.each_link(i, |l| {
            out.push((l.entry as usize, l.member, l.desired.to_bits()))
        });
        out
    };
    let from_row = |f: &Formation, i: usize| {
        let row = f.complete_row(i).expect("a complete graph");
        let entries = row.members.iter().zip(row.desired).enumerate();
        let linked = entries.filter(|&(k, (_, d))| k != row.own && !d.is_nan());
        linked
            .map(|(k, (&j, d))| (k, j, d.to_bits()))
            .collect::<Vec<_>>()
    };
    let (anchor, heading) = (DVec3::new(3.0, 1.0, 5.0), DVec2::Y);
    let grid = |positions: &[DVec3]| {
        let members: Vec<usize> = (0..positions.len()).collect();
        Formation::assign(
            &ShapeKind::Grid,
            1.0,
            &members,
            positions,
            anchor,
            heading,
            None,
        )
    };
    let at = |i: usize, y: f64| DVec3::new(i as f64, y * i as f64, 5.0);
    let mut f = grid(&(0..7).map(|i| at(i, 0.3)).collect::<Vec<_>>());
    // A member dropped, then one counted in again before its slot is assigned (no offset).
    f.remove(2);
    f.add(2);
    for i in 0..7 {
        assert_eq!(from_row(&f, i), links(&f, i), "member {i}");
        let row = f.complete_row(i).unwrap();
        assert_eq!(row.offsets[3], f.offset(3));
        // Each link found from its two members; nothing else is a link.
        let found: Vec<_> = (0..7)
            .filter_map(|j| row.link(j).map(|(k, d)| (k as usize, j, d.to_bits())))
            .collect();
        assert_eq!(found, links(&f, i), "member {i}");
        // Its slots are its links, each with the other member's offset.
        let slots: Vec<_> = (row.slots.iter())
            .map(|s| (s.member as usize, s.desired.to_bits(), Some(s.offset)))
            .collect();
        let expected: Vec<_> = (links(&f, i).into_iter())
            .map(|(_, j, d)| (j, d, f.offset(j)))
            .collect();
        assert_eq!(slots, expected, "member {i}");
    }
    // A 65th member counted in, before it is re-formed: it has no slot, so it is in no list.
    let positions: Vec<DVec3> = (0..EXACT_MAX + 1).map(|i| at(i, 0.3)).collect();
    let members: Vec<usize> = (0..EXACT_MAX).collect();
    let mut full = Formation::assign(
        &ShapeKind::Grid,
        1.0,
        &members,
        &positions,
        anchor,
        heading,
        None,
    );
    full.add(EXACT_MAX);
    assert_eq!(full.members().len(), EXACT_MAX + 1);
    let row = full
        .complete_row(EXACT_MAX - 1)
        .expect("a complete graph of 64");
    assert_eq!(row.slots.len(), EXACT_MAX - 1);
    assert!(row.slots.iter().all(|s| s.member as usize != EXACT_MAX));
    assert!(
        f.complete_row(2)
            .is_some_and(|r| r.desired.iter().all(|d| d.is_nan()))
    );
    // The sparse graph of a large swarm has no complete rows.
    let big = grid(&(0..2 * EXACT_MAX).map(|i| at(i, 0.0)).collect::<Vec<_>>());
    assert!(big.complete_row(0).is_none() && !links(&big, 0).is_empty());
}

#[test]
fn the_sparse_graphs_distances_are_taken_from_each_members_anchor() {
    use super::subswarms::Split;
    let n = 320;
    let positions: Vec<DVec3> = (0..n)
        .map(|k| DVec3::new((k % 37) as f64 * 1.3, (k / 37) as f64 * 1.1, 2.0))
        .collect();
    let members: Vec<usize> = (0..n).collect();
    let split = Split {
        size: 16,
        min: 4,
        yields: false,
    };
    let (anchor, heading) = (DVec3::new(20.0, 10.0, 5.0), DVec2::new(0.6, 0.8));
    let mut f = Formation::assign_subswarms(
        &ShapeKind::Grid,
        1.5,
        split,
        &members,
        &positions,
        anchor,
        heading,
    );
    let flat = Formation::assign(
        &ShapeKind::Grid,
        1.5,
        &members,
        &positions,
        anchor,
        heading,
        None,
    );
    let check = |f: &Formation| {
        let origin = |i: usize| match f.subswarms() {
            Some(sub) => sub.leaders.offset(sub.of(i).unwrap()).unwrap(),
            None => DVec2::ZERO,
        };
        let mut count = 0;
        for &i in f.members() {
            let (oi, c) = (f.offset(i).unwrap(), origin(i));
            let mut each = Vec::new();
            f.each_link(i, |l| each.push(l));
            let row: Vec<Link> = f.sparse_row(i).unwrap().links().map(|(l, _)| l).collect();
            assert_eq!(each, row, "member {i}");
            assert_eq!(f.links(i).collect::<Vec<_>>(), row, "member {i}");
            for l in row {
                let oj = f.offset(l.member).unwrap();
                // Bit for bit as the member's view holds the two slots: from its anchor.
                assert_eq!(
                    l.desired.to_bits(),
                    ((oi - c) - (oj - c)).length().to_bits()
                );
                // Eq. 4 over the slots themselves, to rounding.
                assert!((l.desired - f.desired_distance(i, l.member).unwrap()).abs() < 1e-12);
                count += 1;
            }
        }
        assert!(count > 6 * f.members().len(), "{count} links");
    };
    check(&flat);
    check(&f);
    // After a loss repaired inside its subswarm, and a depleted subswarm merged into another.
    let sub = f.subswarms().unwrap().clone();
    let leaders: Vec<DVec3> = (0..sub.count())
        .map(|s| (anchor.truncate() + sub.leaders.offset(s).unwrap()).extend(5.0))
        .collect();
    f.remove(sub.members(3)[0]);
    for &m in &sub.members(7)[3..] {
        f.remove(m);
    }
    assert_eq!(f.repair_subswarms(&positions, &leaders).len(), 2);
    check(&f);
}
