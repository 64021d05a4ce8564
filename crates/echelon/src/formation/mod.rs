//! Formation: shapes, slot assignment and desired distances (SPEC 4.2, Eq. 4).

mod assignment;
mod shape;
mod subswarms;
mod yielding;

pub use assignment::{EXACT_MAX, assign};
pub use shape::{Shape, ShapeKind};
pub use subswarms::{Repair, Split, Subswarms, slots_for, uses_subswarms};

use glam::{DVec2, DVec3};

use crate::spatial::CellGrid;

/// Formation neighbours of a member in a large swarm (more than [`EXACT_MAX`] members): the
/// members of its `SPARSE_NEIGHBOURS` nearest slots. Smaller swarms keep the paper's complete
/// graph.
pub const SPARSE_NEIGHBOURS: usize = 8;

/// The formation in force: which members hold which slot, as world-frame offsets from the
/// anchor (the virtual leader in VLT, the leader UAV in LT).
#[derive(Clone, Debug, PartialEq)]
pub struct Formation {
    /// Shape name, for the events.
    pub shape: String,
    /// `offsets[i]` is member i's slot offset, `None` when i is not in the formation.
    offsets: Vec<Option<DVec2>>,
    /// Members in the formation, ascending.
    members: Vec<usize>,
    /// Largest slot distance from the anchor, r_f.
    pub radius: f64,
    /// Large swarms: `graph[i]`, the members of the slots nearest member i's (the sparse
    /// formation graph). `None`: the complete graph.
    graph: Option<Vec<Row>>,
    /// Large swarms in subswarms: the hierarchy (see [`Formation::assign_subswarms`]).
    subswarms: Option<Box<Subswarms>>,
    /// Eq. 4's desired distances between each member and its formation neighbours, built with
    /// the formation and again whenever its members or slots change.
    desired: Desired,
}

/// The desired distances d_ij (Eq. 4) of a formation, in each member's view frame (offsets
/// from its own anchor: the swarm's, or in subswarms its subswarm leader's).
#[derive(Clone, Debug, PartialEq)]
enum Desired {
    /// The complete graph: `table[rank(i) * m + rank(j)]` over the m members in order, and
    /// each rank's links as [`CompleteRow::slots`] lists them, from `starts[rank]`.
    Complete {
        rank: Vec<u32>,
        table: Vec<f64>,
        slots: Vec<Slot>,
        starts: Vec<u32>,
    },
    /// The sparse graph: `rows[i][k]` for the k-th entry of member i's graph row.
    Rows(Vec<[f64; SPARSE_NEIGHBOURS]>),
}

/// The iterator of [`Formation::links`]: the entries of a member's graph row, or of the
/// complete graph's member list, that are other members still in the formation.
#[derive(Clone, Debug)]
pub struct Links<'a> {
    own: usize,
    /// The complete graph's members, or empty.
    members: &'a [usize],
    /// The sparse graph's row, or empty.
    row: &'a [u32],
    desired: &'a [f64],
    offsets: &'a [Option<DVec2>],
    k: usize,
}

impl Iterator for Links<'_> {
    type Item = Link;

    #[inline]
    fn next(&mut self) -> Option<Link> {
        while self.k < self.desired.len() {
            let k = self.k;
            self.k += 1;
            let j = match self.row.get(k) {
                Some(&j) => j as usize,
                None => self.members[k],
            };
            if j != self.own && self.offsets[j].is_some() {
                return Some(Link {
                    entry: k as u32,
                    member: j,
                    desired: self.desired[k],
                });
            }
        }
        None
    }
}

/// A formation neighbour as a member's view lists it: which entry of its neighbour list it is
/// (graph row entry, or rank in the complete graph), who, and the desired distance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Link {
    /// The entry's number (below 64): a bit of the member's heard mask.
    pub entry: u32,
    /// The neighbour.
    pub member: usize,
    /// d_ij (Eq. 4), map units.
    pub desired: f64,
}

/// Member `own`'s row of the complete graph (see [`Formation::complete_row`]).
#[derive(Clone, Copy, Debug)]
pub struct CompleteRow<'a> {
    /// Its own rank: the entry that is not a link.
    pub own: usize,
    /// The members by rank.
    pub members: &'a [usize],
    /// Every member's slot offset, by member.
    pub offsets: &'a [Option<DVec2>],
    /// d_ij by rank (NaN: no slot, not a link).
    pub desired: &'a [f64],
    /// Every member's rank, by member (`u32::MAX`: not in the formation).
    pub rank: &'a [u32],
    /// Its links to the first 64 ranks, in rank order, each with the member's offset and
    /// d_ij: what a view that hears every link lists, found once at the formation's making.
    pub slots: &'a [Slot],
}

/// A link of the complete graph as a member's view lists it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Slot {
    /// The member at the other end.
    pub member: u32,
    /// Its slot offset from the anchor.
    pub offset: DVec2,
    /// d_ij.
    pub desired: f64,
}

impl CompleteRow<'_> {
    /// Member j's entry and d_ij, if it is linked to the row's member.
    #[inline]
    pub fn link(&self, j: usize) -> Option<(u32, f64)> {
        let q = *self.rank.get(j)? as usize;
        let d = *self.desired.get(q)?;
        (q != self.own && !d.is_nan()).then_some((q as u32, d))
    }
}

/// Member `own`'s row of the sparse graph (see [`Formation::sparse_row`]).
#[derive(Clone, Copy, Debug)]
pub struct SparseRow<'a> {
    /// The row's member.
    pub own: usize,
    /// Its neighbours by entry, [`NO_NEIGHBOUR`] after the last.
    pub members: &'a [u32; SPARSE_NEIGHBOURS],
    /// d_ij by entry.
    pub desired: &'a [f64; SPARSE_NEIGHBOURS],
    /// Every member's slot offset, by member (a link to a member with none is no link).
    pub offsets: &'a [Option<DVec2>],
}

impl<'a> SparseRow<'a> {
    /// The row's links in entry order, each with the neighbour's slot offset: those of
    /// [`Formation::each_link`] (an entry to the row's own member or to one with no slot is
    /// none).
    #[inline]
    pub fn links(self) -> impl Iterator<Item = (Link, DVec2)> + 'a {
        let (own, offsets) = (self.own, self.offsets);
        (self.members.iter().zip(self.desired).enumerate())
            .take_while(|(_, (j, _))| **j != NO_NEIGHBOUR)
            .filter_map(move |(k, (&j, &desired))| {
                let member = j as usize;
                let offset = offsets[member].filter(|_| member != own)?;
                let link = Link {
                    entry: k as u32,
                    member,
                    desired,
                };
                Some((link, offset))
            })
    }
}

impl Formation {
    /// Builds the shape for `members` and assigns its slots (SPEC 4.2).
    ///
    /// `heading` (unit, x–y) is where the shape's top points. With `leader = Some(l)` (LT), `l`
    /// takes the slot furthest ahead and every offset is taken relative to that slot, so that
    /// the leader's own offset is zero; the others are assigned to the remaining slots.
    pub fn assign(
        kind: &ShapeKind,
        spacing: f64,
        members: &[usize],
        positions: &[DVec3],
        anchor: DVec3,
        heading: DVec2,
        leader: Option<usize>,
    ) -> Formation {
        let kind = kind.for_count(members.len());
        let shape = kind.slots(members.len(), spacing);
        let world: Vec<DVec2> = shape.offsets.iter().map(|p| heading.rotate(*p)).collect();
        let mut offsets = vec![None; positions.len()];
        let mut members: Vec<usize> = members.to_vec();
        members.sort_unstable();
        let (followers, slots, origin) = match leader.filter(|l| members.contains(l)) {
            Some(l) => {
                let top = (0..world.len())
                    .max_by(|&a, &b| {
                        let (pa, pb) = (shape.offsets[a], shape.offsets[b]);
                        pa.x.total_cmp(&pb.x)
                            .then(pb.y.abs().total_cmp(&pa.y.abs()))
                            .then(b.cmp(&a))
                    })
                    .expect("a leader implies one slot at least");
                offsets[l] = Some(DVec2::ZERO);
                let rest: Vec<DVec2> = world
                    .iter()
                    .enumerate()
                    .filter(|(k, _)| *k != top)
                    .map(|(_, p)| *p)
                    .collect();
                let followers: Vec<usize> = members.iter().copied().filter(|&m| m != l).collect();
                (followers, rest, world[top])
            }
            None => (members.clone(), world, DVec2::ZERO),
        };
        let anchor_xy = anchor.truncate();
        let relative: Vec<DVec2> = followers
            .iter()
            .map(|&m| positions[m].truncate() - anchor_xy)
            .collect();
        let slots: Vec<DVec2> = slots.iter().map(|p| *p - origin).collect();
        for (k, slot) in assign(&relative, &slots).into_iter().enumerate() {
            offsets[followers[k]] = Some(slots[slot]);
        }
        // Every member has a slot now: the members are those with an offset.
        Formation::from_offsets(shape.name, offsets)
    }

    /// A formation of every index with an offset, already placed (also the subswarm leaders').
    fn from_offsets(shape: String, offsets: Vec<Option<DVec2>>) -> Formation {
        let members: Vec<usize> = (0..offsets.len())
            .filter(|&i| offsets[i].is_some())
            .collect();
        let radius = largest_offset(&offsets);
        let graph = Formation::sparse_for(members.len()).then(|| sparse_graph(&offsets, &members));
        let desired = match &graph {
            Some(g) => Desired::Rows(row_distances(&offsets, g, |_| DVec2::ZERO)),
            None => complete_distances(&offsets, &members),
        };
        Formation {
            shape,
            offsets,
            members,
            radius,
            graph,
            subswarms: None,
            desired,
        }
    }

    /// Calls `f` with each of member i's [`Formation::links`], in order: the same links, in a
    /// loop specialised for the graph at hand (the step's hot loops go through this).
    #[inline(always)]
    pub fn each_link(&self, i: usize, mut f: impl FnMut(Link)) {
        match &self.desired {
            Desired::Rows(_) => {
                if let Some(row) = self.sparse_row(i) {
                    row.links().for_each(|(l, _)| f(l));
                }
            }
            Desired::Complete { rank, table, .. } => {
                let m = self.members.len();
                let Some(r) = rank.get(i).map(|&r| r as usize).filter(|&r| r < m) else {
                    return;
                };
                let d = &table[r * m..(r + 1) * m];
                for (k, (&member, &desired)) in self.members.iter().zip(d).enumerate() {
                    // A member with no slot (counted in again, re-formed at once) has none.
                    if k != r && !desired.is_nan() {
                        f(Link {
                            entry: k as u32,
                            member,
                            desired,
                        });
                    }
                }
            }
        }
    }

    /// Member i's formation neighbours with their desired distances, in the order of its
    /// neighbour list (see [`Formation::neighbours`]). The distances are taken between the
    /// members' offsets from their own anchor, exactly as a member's view holds them.
    #[inline]
    pub fn links(&self, i: usize) -> Links<'_> {
        let none = Links {
            own: i,
            members: &[],
            row: &[],
            desired: &[],
            offsets: &self.offsets,
            k: 0,
        };
        match &self.desired {
            Desired::Rows(rows) => {
                match (self.graph.as_ref().and_then(|g| g.get(i)), rows.get(i)) {
                    (Some(row), Some(d)) => {
                        let len = row.iter().take_while(|&&j| j != NO_NEIGHBOUR).count();
                        Links {
                            row: &row[..len],
                            desired: &d[..len],
                            ..none
                        }
                    }
                    _ => none,
                }
            }
            Desired::Complete { rank, table, .. } => {
                let m = self.members.len();
                match rank.get(i).map(|&r| r as usize).filter(|&r| r < m) {
                    Some(r) => Links {
                        members: &self.members,
                        desired: &table[r * m..(r + 1) * m],
                        ..none
                    },
                    None => none,
                }
            }
        }
    }

    /// The complete graph's row of member i: its own rank, the members in order, their slot
    /// offsets by member and its d_ij to each (NaN for a member with no slot); `None` in the
    /// sparse graph or for a member with no rank. The same links as [`Formation::each_link`],
    /// for the loops that want the row itself.
    #[inline(always)]
    pub fn complete_row(&self, i: usize) -> Option<CompleteRow<'_>> {
        let Desired::Complete {
            rank,
            table,
            slots,
            starts,
        } = &self.desired
        else {
            return None;
        };
        let m = self.members.len();
        let r = rank.get(i).map(|&r| r as usize).filter(|&r| r < m)?;
        Some(CompleteRow {
            own: r,
            members: &self.members,
            offsets: &self.offsets,
            desired: &table[r * m..(r + 1) * m],
            rank,
            slots: &slots[starts[r] as usize..starts[r + 1] as usize],
        })
    }

    /// The sparse graph's row of member i; `None` in the complete graph. The same links as
    /// [`Formation::each_link`] (an entry to i itself or to a member with no slot skipped), for
    /// the loops that want the row itself.
    #[inline]
    pub fn sparse_row(&self, i: usize) -> Option<SparseRow<'_>> {
        let Desired::Rows(rows) = &self.desired else {
            return None;
        };
        Some(SparseRow {
            own: i,
            members: self.graph.as_ref()?.get(i)?,
            desired: rows.get(i)?,
            offsets: &self.offsets,
        })
    }

    /// Whether this is a large swarm's formation (more than [`EXACT_MAX`] members, sparse graph).
    pub fn is_sparse(&self) -> bool {
        self.graph.is_some()
    }

    /// Whether a formation of `members` members is a large swarm's (see [`Formation::is_sparse`]),
    /// flat or in subswarms.
    pub fn sparse_for(members: usize) -> bool {
        members > EXACT_MAX
    }

    /// The clearance the leader keeps from obstacles, planning and steering: the formation's
    /// radius, so that a small swarm goes round obstacles whole (SPEC 4.5). A large swarm, a
    /// hundred units across, would find no way through any obstacle field like that: it flows
    /// round obstacles instead, each member pushed by what it senses (Eq. 15's obstacle term),
    /// and its leader keeps clear only itself.
    pub fn clearance_radius(&self) -> f64 {
        if self.is_sparse() { 0.0 } else { self.radius }
    }

    /// Member i's formation neighbours still in the formation: every other member (the paper's
    /// complete graph), or in a large swarm those of the nearest slots.
    pub fn neighbours(&self, i: usize) -> impl Iterator<Item = usize> + '_ {
        let sparse = self
            .graph
            .as_ref()
            .and_then(|g| g.get(i))
            .into_iter()
            .flatten()
            .copied()
            .take_while(|&j| j != NO_NEIGHBOUR)
            .map(|j| j as usize);
        let complete: &[usize] = if self.graph.is_some() {
            &[]
        } else {
            &self.members
        };
        sparse
            .chain(complete.iter().copied())
            .filter(move |&j| j != i && self.contains(j))
    }

    /// Member i's slot offset from the anchor, world frame.
    pub fn offset(&self, i: usize) -> Option<DVec2> {
        self.offsets.get(i).copied().flatten()
    }

    /// Whether member i holds a slot.
    pub fn contains(&self, i: usize) -> bool {
        self.offset(i).is_some()
    }

    /// The members in the formation, ascending.
    pub fn members(&self) -> &[usize] {
        &self.members
    }

    /// Eq. 4: the desired distance between members i and j, `d_ij = ‖p_i − p_j‖` over slots.
    pub fn desired_distance(&self, i: usize, j: usize) -> Option<f64> {
        Some((self.offset(i)? - self.offset(j)?).length())
    }

    /// Counts a member in again (heard after it was declared lost); it gets a slot at the next
    /// assignment, which the caller makes at once.
    pub fn add(&mut self, i: usize) {
        if !self.members.contains(&i) {
            self.members.push(i);
            self.members.sort_unstable();
            self.renumber();
        }
    }

    /// Drops a member (it was lost); the others keep their slots until the next assignment
    /// (and, in a large swarm, their neighbour lists, less this member).
    pub fn remove(&mut self, i: usize) {
        self.forget_in_subswarm(i);
        if let Some(slot) = self.offsets.get_mut(i) {
            *slot = None;
        }
        self.members.retain(|&m| m != i);
        self.renumber();
    }

    /// The complete graph's table follows its members (their ranks change with the set).
    fn renumber(&mut self) {
        if let Desired::Complete { .. } = self.desired {
            self.desired = complete_distances(&self.offsets, &self.members);
        }
    }
}

/// The complete graph's d_ij table by rank (members with no slot get none: their rows stay
/// unused, as they have no offset to be a neighbour by), and each rank's slots.
fn complete_distances(offsets: &[Option<DVec2>], members: &[usize]) -> Desired {
    let m = members.len();
    let mut rank = vec![u32::MAX; offsets.len()];
    let mut table = vec![f64::NAN; m * m];
    for (r, &i) in members.iter().enumerate() {
        rank[i] = r as u32;
        for (q, &j) in members.iter().enumerate() {
            if let (Some(a), Some(b)) = (offsets[i], offsets[j]) {
                table[r * m + q] = (a - b).length();
            }
        }
    }
    let mut slots = Vec::new();
    let mut starts = Vec::with_capacity(m + 1);
    starts.push(0);
    for r in 0..m {
        let row = &table[r * m..(r + 1) * m];
        // (A 65th entry, the step a member rejoins 64, has no bit in a heard mask.)
        for (q, (&j, &desired)) in members.iter().zip(row).enumerate().take(64) {
            if let (false, false, Some(offset)) = (q == r, desired.is_nan(), offsets[j]) {
                let member = j as u32;
                slots.push(Slot {
                    member,
                    offset,
                    desired,
                });
            }
        }
        starts.push(slots.len() as u32);
    }
    Desired::Complete {
        rank,
        table,
        slots,
        starts,
    }
}

/// The sparse graph's d_ij per row entry, in each member's view frame (`origin(i)` is the
/// offset of member i's anchor: zero, or its subswarm leader's slot).
fn row_distances(
    offsets: &[Option<DVec2>],
    graph: &[Row],
    origin: impl Fn(usize) -> DVec2,
) -> Vec<[f64; SPARSE_NEIGHBOURS]> {
    (0..graph.len())
        .map(|i| row_distance(offsets, &graph[i], i, &origin))
        .collect()
}

/// One member's row of [`row_distances`].
fn row_distance(
    offsets: &[Option<DVec2>],
    row: &Row,
    i: usize,
    origin: &impl Fn(usize) -> DVec2,
) -> [f64; SPARSE_NEIGHBOURS] {
    let mut d = [f64::NAN; SPARSE_NEIGHBOURS];
    let Some(own) = offsets.get(i).copied().flatten() else {
        return d;
    };
    let c = origin(i);
    for (slot, &j) in d.iter_mut().zip(row) {
        if let Some(o) = offsets.get(j as usize).copied().flatten() {
            // As the view holds them: each offset from the member's own anchor.
            *slot = ((own - c) - (o - c)).length();
        }
    }
    d
}

/// r_f: the largest slot distance from the anchor.
fn largest_offset(offsets: &[Option<DVec2>]) -> f64 {
    offsets
        .iter()
        .flatten()
        .map(|p| p.length())
        .fold(0.0, f64::max)
}

/// A member's row of the sparse graph: its neighbours ascending, then [`NO_NEIGHBOUR`] (32 bytes
/// a member, where a `Vec<usize>` of 8 took 88 and an allocation).
pub(crate) type Row = [u32; SPARSE_NEIGHBOURS];

/// Fills the rest of a [`Row`].
pub(crate) const NO_NEIGHBOUR: u32 = u32::MAX;

/// A row from a list of at most [`SPARSE_NEIGHBOURS`] members (member numbers are below
/// `scenario::MAX_COUNT`, far under `u32::MAX`).
pub(crate) fn row(list: &[usize]) -> Row {
    let mut row = [NO_NEIGHBOUR; SPARSE_NEIGHBOURS];
    for (slot, &j) in row.iter_mut().zip(list) {
        *slot = j as u32;
    }
    row
}

/// For each member, the members of the `SPARSE_NEIGHBOURS` slots nearest its own.
fn sparse_graph(offsets: &[Option<DVec2>], members: &[usize]) -> Vec<Row> {
    let slots: Vec<DVec3> = offsets
        .iter()
        .map(|o| o.unwrap_or(DVec2::NAN).extend(0.0))
        .collect();
    let grid = CellGrid::build(members.iter().map(|&m| (m, slots[m])), 1.0);
    let mut graph = vec![[NO_NEIGHBOUR; SPARSE_NEIGHBOURS]; offsets.len()];
    for &m in members {
        let mut near = grid.nearest(&slots, slots[m], SPARSE_NEIGHBOURS, m);
        near.sort_unstable();
        graph[m] = row(&near);
    }
    graph
}

#[cfg(test)]
mod tests;
