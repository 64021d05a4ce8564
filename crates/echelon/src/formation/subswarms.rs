//! Hierarchical subswarms: the remedy the paper proposes for swarms of hundreds.
//!
//! The members are split into subswarms of at most M. Each subswarm has a virtual leader of its
//! own and takes a regular polygon around it (the paper's shape for a small swarm); the
//! subswarms' leaders keep a formation of their own (the scenario's shape, at a pitch that keeps
//! neighbouring polygons `spacing` apart) around the swarm's virtual leader, which tracks the
//! target. A member's formation neighbours are the nearest slots of its own subswarm, and its
//! anchor is its subswarm's leader: a disturbance (a loss, an obstacle) is felt, held for and
//! repaired inside one subswarm while the others fly on.
//!
//! Offsets stay flat: member i's offset from the swarm's anchor is its leader's slot plus its slot
//! in the polygon, so E (Eq. 22) is still measured against the whole shape.

use glam::{DVec2, DVec3};

use super::{
    Desired, Formation, NO_NEIGHBOUR, Row, SPARSE_NEIGHBOURS, ShapeKind, assign, largest_offset,
    row, row_distance, row_distances,
};

/// A member of no subswarm.
const NONE: u32 = u32::MAX;
/// Marks `of[i]` of a member lost from that subswarm (found without searching its group).
const LOST: u32 = 1 << 31;

/// How the swarm splits (`formation.subswarm`, `formation.subswarm_min`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Split {
    /// Largest subswarm at assignment, M.
    pub size: usize,
    /// A subswarm left with fewer members than this merges with its nearest neighbour.
    pub min: usize,
    /// Each subswarm's ring opens gaps for the obstacles it passes (`formation.yield`).
    pub yields: bool,
}

/// A subswarm re-formed after a loss, for the events.
#[derive(Clone, Debug, PartialEq)]
pub struct Repair {
    /// The subswarm that took new slots.
    pub subswarm: usize,
    /// The subswarm merged into it, if one was.
    pub merged: Option<usize>,
    /// Its members, with their new offsets from the swarm's anchor.
    pub slots: Vec<(usize, DVec2)>,
}

/// The hierarchy of a large formation.
#[derive(Clone, Debug, PartialEq)]
pub struct Subswarms {
    split: Split,
    spacing: f64,
    /// The world rotation the shapes were laid out with (the heading at assignment).
    heading: DVec2,
    /// `of[i]`: member i's subswarm, kept after i is lost (to know which subswarm to repair).
    of: Vec<u32>,
    /// Each subswarm's members, ascending; empty once merged away or emptied.
    pub(super) groups: Vec<Vec<usize>>,
    /// Subswarms that lost a member since the last repair.
    pending: Vec<usize>,
    /// The subswarm leaders' formation around the swarm's anchor: its members are the
    /// subswarms' numbers, its offsets their leaders' slots.
    pub leaders: Formation,
    /// `home[i]`: member i's slot as its polygon was assigned (what a yielding ring returns to).
    /// Empty when the rings do not yield (16 bytes a member not kept).
    pub(super) home: Vec<DVec2>,
    /// Each subswarm's gaps open at the last step (see `yielding`): a subswarm with one is
    /// passing an obstacle.
    pub(super) held: Vec<Vec<super::yielding::Gap>>,
}

impl Subswarms {
    /// How the swarm was split.
    pub fn split(&self) -> Split {
        self.split
    }

    /// Member i's subswarm, while i is in the formation.
    #[inline]
    pub fn of(&self, i: usize) -> Option<usize> {
        let s = *self.of.get(i)?;
        let member = s & LOST == 0;
        debug_assert!(
            s == NONE || member == self.groups[(s & !LOST) as usize].binary_search(&i).is_ok()
        );
        member.then_some(s as usize)
    }

    /// The subswarm member i was in when it was lost (or is in now).
    pub fn lost_from(&self, i: usize) -> Option<usize> {
        self.of
            .get(i)
            .filter(|&&s| s != NONE)
            .map(|&s| (s & !LOST) as usize)
    }

    /// How many subswarms there were at assignment (their numbers are `0..count`).
    pub fn count(&self) -> usize {
        self.groups.len()
    }

    /// Whether subswarm s's ring holds a gap open round an obstacle (`formation.yield`).
    pub fn yielding(&self, s: usize) -> bool {
        self.held.get(s).is_some_and(|h| !h.is_empty())
    }

    /// Subswarm s's members, ascending.
    pub fn members(&self, s: usize) -> &[usize] {
        &self.groups[s]
    }
}

/// Where the slots of a formation in subswarms are, in the formation frame (+x toward the
/// target).
struct Layout {
    /// Every member slot: its leader's slot plus its place in the polygon.
    slots: Vec<DVec2>,
    /// The subswarm of each slot.
    group: Vec<u32>,
    /// The leaders' shape.
    leaders: super::Shape,
    /// The largest subswarm.
    largest: usize,
}

impl Layout {
    /// n ≥ 1 members in subswarms of at most `split.size`, as even as can be.
    fn new(kind: &ShapeKind, spacing: f64, split: Split, n: usize) -> Layout {
        let k = n.div_ceil(split.size.max(1));
        let (q, r) = (n / k, n % k);
        let (large, small) = (polygon(q + 1, spacing), polygon(q, spacing));
        let sub_radius = large.iter().map(|p| p.length()).fold(0.0, f64::max);
        let pitch = 2.0 * sub_radius + spacing;
        let leader_kind = match kind.for_count(k) {
            ShapeKind::Auto | ShapeKind::AutoCentred => ShapeKind::Grid,
            // A front of R rows keeps its width: as many columns of leaders at `pitch` as fit
            // across the flat front's n / R columns at `spacing`, and the rows that takes.
            ShapeKind::Rows(rows) => {
                let width = n.div_ceil(rows.max(1)) as f64 * spacing;
                let columns = ((width / pitch).round() as usize).max(1);
                ShapeKind::Rows(k.div_ceil(columns))
            }
            other => other,
        };
        let mut leaders = leader_kind.slots(k, pitch);
        let mut slots = Vec::with_capacity(n);
        let mut group = Vec::with_capacity(n);
        for (s, o) in leaders.offsets.iter().enumerate() {
            let shape = if s < r { &large } else { &small };
            for p in shape {
                slots.push(*o + *p);
                group.push(s as u32);
            }
        }
        // Subswarms of two sizes leave the slots' mean off the leader's: shift everything so
        // that it is on it (a swarm spawned on its slots is in shape round their centroid).
        let mean = slots.iter().sum::<DVec2>() / n as f64;
        for p in slots.iter_mut().chain(leaders.offsets.iter_mut()) {
            *p -= mean;
        }
        Layout {
            slots,
            group,
            leaders,
            largest: if r > 0 { q + 1 } else { q },
        }
    }
}

/// The slots `n` members take with `kind` at `spacing`, formation frame (+x toward the target),
/// flat: in subswarms as [`Formation::assign_subswarms`] lays them out when it would, else the
/// shape's own. For placing a swarm on its slots (the benchmark's).
pub fn slots_for(kind: &ShapeKind, spacing: f64, split: Split, n: usize) -> Vec<DVec2> {
    if uses_subswarms(kind, split, n) {
        Layout::new(kind, spacing, split, n).slots
    } else {
        kind.for_count(n).slots(n, spacing).offsets
    }
}

/// Whether `n` members with `kind` and `split` fly in subswarms.
pub fn uses_subswarms(kind: &ShapeKind, split: Split, n: usize) -> bool {
    n > super::EXACT_MAX && split.size >= 2 && !matches!(kind, ShapeKind::Custom(_))
}

/// The largest distance of a shape's slots from its centre.
fn radius(shape: &[DVec2]) -> f64 {
    shape.iter().map(|p| p.length()).fold(0.0, f64::max)
}

/// The polygon a subswarm of `n` takes around its leader. The regular polygon, centred: the
/// paper's auto rule puts the leader on a vertex for odd counts, which would shift a subswarm
/// that lost one member forward by its radius, into the next.
fn polygon(n: usize, spacing: f64) -> Vec<DVec2> {
    ShapeKind::Polygon.slots(n, spacing).offsets
}

impl Formation {
    /// A large formation in subswarms (see the module's documentation). Falls back to the flat
    /// formation of [`Formation::assign`] for a swarm of [`super::EXACT_MAX`] or fewer, a custom
    /// shape (it places every member itself), or `split.size` below 2.
    pub fn assign_subswarms(
        kind: &ShapeKind,
        spacing: f64,
        split: Split,
        members: &[usize],
        positions: &[DVec3],
        anchor: DVec3,
        heading: DVec2,
    ) -> Formation {
        let n = members.len();
        if !uses_subswarms(kind, split, n) {
            return Formation::assign(kind, spacing, members, positions, anchor, heading, None);
        }
        let layout = Layout::new(kind, spacing, split, n);
        let slots: Vec<DVec2> = layout.slots.iter().map(|p| heading.rotate(*p)).collect();
        let slot_group = layout.group;
        let leader_shape = layout.leaders;
        let k = leader_shape.offsets.len();
        let mut sorted = members.to_vec();
        sorted.sort_unstable();
        let anchor_xy = anchor.truncate();
        let relative: Vec<DVec2> = sorted
            .iter()
            .map(|&m| positions[m].truncate() - anchor_xy)
            .collect();
        let mut offsets = vec![None; positions.len()];
        let mut of = vec![NONE; positions.len()];
        let mut groups = vec![Vec::new(); k];
        for (idx, slot) in assign(&relative, &slots).into_iter().enumerate() {
            let m = sorted[idx];
            offsets[m] = Some(slots[slot]);
            of[m] = slot_group[slot];
            // Members come in ascending order: each group stays sorted.
            groups[slot_group[slot] as usize].push(m);
        }
        let mut graph = vec![[NO_NEIGHBOUR; SPARSE_NEIGHBOURS]; positions.len()];
        for group in &groups {
            group_graph(&offsets, group, &mut graph);
        }
        let leader_offsets: Vec<Option<DVec2>> = leader_shape
            .offsets
            .iter()
            .map(|o| Some(heading.rotate(*o)))
            .collect();
        let home: Vec<DVec2> = match split.yields {
            true => offsets.iter().map(|o| o.unwrap_or_default()).collect(),
            false => Vec::new(),
        };
        let leaders = Formation::from_offsets(leader_shape.name.clone(), leader_offsets);
        let radius = largest_offset(&offsets);
        let origin = |i: usize| match of[i] {
            NONE => DVec2::ZERO,
            s => leaders.offset(s as usize).unwrap_or_default(),
        };
        let desired = Desired::Rows(row_distances(&offsets, &graph, origin));
        Formation {
            shape: format!(
                "{} of {k} subswarms ({}-gons)",
                leader_shape.name, layout.largest
            ),
            offsets,
            members: sorted,
            radius,
            graph: Some(graph),
            desired,
            subswarms: Some(Box::new(Subswarms {
                split,
                spacing,
                heading,
                of,
                groups,
                pending: Vec::new(),
                leaders,
                home,
                held: vec![Vec::new(); k],
            })),
        }
    }

    /// The hierarchy, for a formation in subswarms.
    pub fn subswarms(&self) -> Option<&Subswarms> {
        self.subswarms.as_deref()
    }

    /// Re-forms every subswarm that lost members since the last call (a loss is
    /// repaired inside its subswarm): the survivors take a new polygon around their leader
    /// (`leader_positions[s]`), by Kuhn–Munkres. A subswarm left with fewer than
    /// `split.min` members first merges into the subswarm whose leader's slot is nearest
    /// (fewest members on a tie); an emptied subswarm leaves the leaders' formation.
    pub fn repair_subswarms(
        &mut self,
        positions: &[DVec3],
        leader_positions: &[DVec3],
    ) -> Vec<Repair> {
        let Some(sub) = self.subswarms.as_deref_mut() else {
            return Vec::new();
        };
        let mut pending = std::mem::take(&mut sub.pending);
        pending.sort_unstable();
        pending.dedup();
        let mut repairs = Vec::new();
        for g in pending {
            if !sub.leaders.contains(g) {
                continue; // merged away earlier in this repair
            }
            let mut target = g;
            let mut merged = None;
            if sub.groups[g].is_empty() {
                sub.leaders.remove(g);
                continue;
            }
            if sub.groups[g].len() < sub.split.min {
                let centre = |h: usize| sub.leaders.offset(h).unwrap_or_default();
                let here = centre(g);
                // Only into a subswarm whose larger ring still keeps half a spacing from every
                // other ring (the layout leaves a whole one between the largest): merged
                // into a neighbour twice its size, the ring came down on the next one's slots
                // (1,108 contacts in a generated run). With none, it re-forms where it is.
                let ring = |k: usize| radius(&polygon(k, sub.spacing));
                let room = |h: &usize| {
                    let grown = ring(sub.groups[*h].len() + sub.groups[g].len());
                    sub.leaders.members().iter().all(|&o| {
                        o == *h
                            || o == g
                            || (centre(o) - centre(*h)).length()
                                >= grown + ring(sub.groups[o].len()) + 0.5 * sub.spacing
                    })
                };
                let nearest = sub
                    .leaders
                    .members()
                    .iter()
                    .copied()
                    .filter(|&h| h != g)
                    .filter(room)
                    .min_by(|&a, &b| {
                        let d = |h: usize| (centre(h) - here).length();
                        d(a).total_cmp(&d(b))
                            .then(sub.groups[a].len().cmp(&sub.groups[b].len()))
                            .then(a.cmp(&b))
                    });
                if let Some(h) = nearest {
                    let moving = std::mem::take(&mut sub.groups[g]);
                    for &m in &moving {
                        sub.of[m] = h as u32;
                    }
                    sub.groups[h].extend(moving);
                    sub.groups[h].sort_unstable();
                    sub.leaders.remove(g);
                    target = h;
                    merged = Some(g);
                }
            }
            let group = &sub.groups[target];
            let centre = sub.leaders.offset(target).unwrap_or_default();
            let leader = leader_positions
                .get(target)
                .map_or(DVec2::ZERO, |p| p.truncate());
            let shape: Vec<DVec2> = polygon(group.len(), sub.spacing)
                .iter()
                .map(|p| sub.heading.rotate(*p))
                .collect();
            let relative: Vec<DVec2> = group
                .iter()
                .map(|&m| positions[m].truncate() - leader)
                .collect();
            let mut slots = Vec::with_capacity(group.len());
            for (k, slot) in assign(&relative, &shape).into_iter().enumerate() {
                let offset = centre + shape[slot];
                self.offsets[group[k]] = Some(offset);
                if let Some(home) = sub.home.get_mut(group[k]) {
                    *home = offset;
                }
                slots.push((group[k], offset));
            }
            // A new polygon: any gap opens afresh.
            sub.held[target].clear();
            if let Some(graph) = self.graph.as_mut() {
                group_graph(&self.offsets, group, graph);
                if let Desired::Rows(rows) = &mut self.desired {
                    for &m in group {
                        rows[m] = row_distance(&self.offsets, &graph[m], m, &|_| centre);
                    }
                }
            }
            repairs.push(Repair {
                subswarm: target,
                merged,
                slots,
            });
        }
        self.radius = largest_offset(&self.offsets);
        repairs
    }

    /// Notes a lost member's subswarm for the next [`Formation::repair_subswarms`].
    pub(super) fn forget_in_subswarm(&mut self, i: usize) {
        if let Some(sub) = self.subswarms.as_deref_mut()
            && let Some(s) = sub.of(i)
        {
            let group = &mut sub.groups[s];
            if let Ok(k) = group.binary_search(&i) {
                group.remove(k);
                sub.pending.push(s);
            }
            sub.of[i] |= LOST;
        }
    }
}

/// Each member of `group` gets as neighbours the members of the [`SPARSE_NEIGHBOURS`] slots of
/// its group nearest its own (all of them in a small group).
fn group_graph(offsets: &[Option<DVec2>], group: &[usize], graph: &mut [Row]) {
    for &m in group {
        let Some(here) = offsets[m] else { continue };
        let distance = |j: usize| (offsets[j].unwrap_or(DVec2::NAN) - here).length();
        let mut near: Vec<usize> = group.iter().copied().filter(|&j| j != m).collect();
        near.sort_by(|&a, &b| distance(a).total_cmp(&distance(b)).then(a.cmp(&b)));
        near.truncate(SPARSE_NEIGHBOURS);
        near.sort_unstable();
        graph[m] = row(&near);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SPLIT: Split = Split {
        size: 16,
        min: 4,
        yields: false,
    };

    fn scattered(n: usize) -> Vec<DVec3> {
        (0..n)
            .map(|k| DVec3::new((k % 37) as f64 * 1.3, (k / 37) as f64 * 1.1, 2.0))
            .collect()
    }

    fn build(n: usize, kind: &ShapeKind) -> Formation {
        let positions = scattered(n);
        let members: Vec<usize> = (0..n).collect();
        Formation::assign_subswarms(
            kind,
            1.5,
            SPLIT,
            &members,
            &positions,
            DVec3::new(20.0, 10.0, 5.0),
            DVec2::new(0.6, 0.8),
        )
    }

    #[test]
    fn every_member_gets_one_subswarm_of_at_most_m_in_a_polygon_round_its_leader() {
        for n in [65, 100, 1000, 1601] {
            let f = build(n, &ShapeKind::Auto);
            let sub = f.subswarms().expect("hierarchical");
            assert_eq!(sub.count(), n.div_ceil(16), "n = {n}");
            let mut seen = vec![0; n];
            for s in 0..sub.count() {
                let group = sub.members(s);
                // As even as can be: q or q + 1 members.
                let q = n / sub.count();
                assert!(group.len() == q || group.len() == q + 1, "n = {n}");
                assert!(group.len() <= 16, "n = {n}");
                let centre = sub.leaders.offset(s).unwrap();
                // A regular polygon round the leader's slot: equal radii, sides of `spacing`.
                let radii: Vec<f64> = group
                    .iter()
                    .map(|&m| (f.offset(m).unwrap() - centre).length())
                    .collect();
                assert!(radii.iter().all(|r| (r - radii[0]).abs() < 1e-9), "n = {n}");
                for &m in group {
                    seen[m] += 1;
                    assert_eq!(sub.of(m), Some(s));
                    // Its neighbours are in its own subswarm only.
                    assert!(f.neighbours(m).all(|j| sub.of(j) == Some(s)));
                    assert_eq!(
                        f.neighbours(m).count(),
                        SPARSE_NEIGHBOURS.min(group.len() - 1)
                    );
                }
            }
            assert!(seen.iter().all(|&c| c == 1), "n = {n}: a partition");
            // Polygons of neighbouring subswarms stay at least `spacing` apart.
            let mut closest = f64::INFINITY;
            for i in 0..n {
                for j in i + 1..n {
                    if sub.of(i) != sub.of(j) {
                        closest =
                            closest.min((f.offset(i).unwrap() - f.offset(j).unwrap()).length());
                    }
                }
            }
            assert!(closest >= 1.5 - 1e-9, "n = {n}: {closest}");
        }
    }

    #[test]
    fn small_swarms_and_custom_shapes_stay_flat() {
        assert!(build(64, &ShapeKind::Auto).subswarms().is_none());
        let offsets: Vec<DVec2> = (0..100).map(|k| DVec2::new(k as f64 * 2.0, 0.0)).collect();
        assert!(
            build(100, &ShapeKind::Custom(offsets))
                .subswarms()
                .is_none()
        );
    }

    #[test]
    fn a_loss_is_repaired_inside_its_subswarm_and_a_depleted_one_merges() {
        let n = 320;
        let positions = scattered(n);
        let mut f = build(n, &ShapeKind::Grid);
        let sub = f.subswarms().unwrap().clone();
        let leaders: Vec<DVec3> = (0..sub.count())
            .map(|s| (DVec2::new(20.0, 10.0) + sub.leaders.offset(s).unwrap()).extend(5.0))
            .collect();
        let before = f.clone();
        let victim = sub.members(3)[0];
        f.remove(victim);
        let repairs = f.repair_subswarms(&positions, &leaders);
        assert_eq!(repairs.len(), 1);
        assert_eq!(repairs[0].subswarm, 3);
        assert_eq!(repairs[0].slots.len(), 15);
        // Nobody outside subswarm 3 moved; subswarm 3 is a 15-gon round its leader.
        for m in 0..n {
            if m != victim && sub.of(m) != Some(3) {
                assert_eq!(f.offset(m), before.offset(m));
            }
        }
        let centre = sub.leaders.offset(3).unwrap();
        let group = f.subswarms().unwrap().members(3).to_vec();
        let radius = (f.offset(group[0]).unwrap() - centre).length();
        assert!(
            group
                .iter()
                .all(|&m| ((f.offset(m).unwrap() - centre).length() - radius).abs() < 1e-9)
        );
        // Take subswarm 7 down to 3 members (below min = 4): it merges into its nearest.
        let seven = f.subswarms().unwrap().members(7).to_vec();
        for &m in &seven[3..] {
            f.remove(m);
        }
        let repairs = f.repair_subswarms(&positions, &leaders);
        assert_eq!(repairs.len(), 1);
        assert_eq!(repairs[0].merged, Some(7));
        let into = repairs[0].subswarm;
        let s = f.subswarms().unwrap();
        assert!(!s.leaders.contains(7));
        assert!(s.members(7).is_empty());
        assert!(seven[..3].iter().all(|&m| s.of(m) == Some(into)));
        assert_eq!(s.members(into).len(), 3 + sub.members(into).len());
        // Its new neighbour is the nearest leader slot.
        let d =
            |h: usize| (sub.leaders.offset(h).unwrap() - sub.leaders.offset(7).unwrap()).length();
        assert!(
            (0..sub.count())
                .filter(|&h| h != 7)
                .all(|h| d(h) >= d(into) - 1e-9)
        );
    }
}
