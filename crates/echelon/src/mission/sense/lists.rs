//! The lists a member's view holds, drawn from the step's views: its heard formation
//! neighbours (all of them, or those the pull keeps) and the bodies its sensors see, each
//! formation member with its d_ij and whether the pull holds it too.

use glam::{DVec2, DVec3};

use super::Seen;
use crate::control::{Neighbour, Sensed, slid};
use crate::formation::{Link, SparseRow};

impl Seen<'_> {
    /// Member i's heard neighbours (bits of `mask`) as its view holds them, into `out`.
    pub fn neighbours(&self, i: usize, mask: u64, origin: DVec2, out: &mut Vec<Neighbour>) {
        // Every link heard over perfect links in a complete graph with no slides, the common
        // small swarm: the row's slots as they are, each where everyone knows it to be.
        if let (u64::MAX, Some(known), None, Some(row)) = (
            mask,
            self.known_all.and_then(|k| k.as_list()),
            self.slid,
            self.formed.formation.complete_row(i),
        ) {
            out.clear();
            out.extend(row.slots.iter().map(|s| {
                let j = s.member as usize;
                debug_assert_eq!(row.offsets[j], Some(s.offset));
                Neighbour {
                    position: known[j],
                    offset: s.offset - origin,
                    desired: s.desired,
                }
            }));
            return;
        }
        self.neighbours_where(i, mask, origin, out, |_, _| true);
    }

    /// [`Seen::neighbours`], those `keep` accepts (given the member and its known position).
    #[inline(always)]
    fn neighbours_where(
        &self,
        i: usize,
        mask: u64,
        origin: DVec2,
        out: &mut Vec<Neighbour>,
        keep: impl Fn(usize, DVec3) -> bool,
    ) {
        let f = &self.formed.formation;
        out.clear();
        // Perfect links in a complete graph with no slides, the common small swarm: the row
        // read straight, the same links in the same order as the general loop below.
        if let (Some(known), None, Some(row)) = (
            self.known_all.and_then(|k| k.as_list()),
            self.slid,
            f.complete_row(i),
        ) {
            out.reserve(row.members.len());
            for (k, (&j, &desired)) in row.members.iter().zip(row.desired).enumerate() {
                // (A 65th entry, the step a member rejoins 64, has no bit: not heard.)
                let heard = if mask == u64::MAX {
                    k < 64
                } else {
                    mask & 1u64.checked_shl(k as u32).unwrap_or(0) != 0
                };
                if k == row.own || desired.is_nan() || !heard {
                    continue;
                }
                let position = known[j];
                if keep(j, position) {
                    out.push(Neighbour {
                        position,
                        offset: row.offsets[j].unwrap_or_default() - origin,
                        desired,
                    });
                }
            }
            return;
        }
        // The same for a large swarm's sparse graph (the closure `each_link` calls a link
        // was not inlined: a call a link), out of line so as not to grow the small swarm's.
        if let (Some(known), None, Some(row)) = (self.known_all, self.slid, f.sparse_row(i)) {
            // A loop for each source of what everyone knows: a read of a list is one load.
            match known.as_list() {
                Some(list) => sparse_neighbours(row, mask, |j| list[j], origin, out, keep),
                None => sparse_neighbours(row, mask, |j| known.at(j), origin, out, keep),
            }
            return;
        }
        let neighbour = |l: Link, position: DVec3| Neighbour {
            position,
            offset: f.offset(l.member).unwrap_or_default() - origin,
            desired: l.desired,
        };
        // The loop without slides is the one every swarm but a yielding one runs.
        match self.slid {
            None => self.each_heard(i, mask, |l, position| {
                if keep(l.member, position) {
                    out.push(neighbour(l, position));
                }
            }),
            Some(_) => self.each_heard(i, mask, |l, position| {
                if keep(l.member, position) {
                    out.push(neighbour(l, self.slid_to(l.member, position)));
                }
            }),
        }
    }

    /// Member i's pull neighbours: in a swarm that flows round obstacles, not those an
    /// obstacle is pushing (their known position within ε_r of one, which the member tells
    /// from the map): one bent round a column lags its slot, and its neighbours away from the
    /// column would be pulled out of shape after it.
    pub(super) fn pull_neighbours(
        &self,
        i: usize,
        mask: u64,
        origin: DVec2,
        out: &mut Vec<Neighbour>,
    ) {
        match (self.formed.regime.flows(), self.known_near) {
            (false, _) => self.neighbours(i, mask, origin, out),
            (true, Some(near)) => self.neighbours_where(i, mask, origin, out, |j, _| !near[j]),
            (true, None) => {
                let clear = |_, p| !self.near_obstacle_at(p);
                self.neighbours_where(i, mask, origin, out, clear);
            }
        }
    }

    /// Calls `f` with each link of member i in `mask` and the neighbour's position as known.
    #[inline(always)]
    pub fn each_heard(&self, i: usize, mask: u64, mut f: impl FnMut(Link, DVec3)) {
        let bit = |l: &Link| mask & 1u64.checked_shl(l.entry).unwrap_or(0) != 0;
        let f = &mut f;
        // One loop for each kind of radio: the perfect one's is a load a link (or three, when
        // what everyone knows is not listed).
        match self.known_all {
            Some(known) if let Some(known) = known.as_list() => {
                self.formed.formation.each_link(i, |l| {
                    if bit(&l) {
                        f(l, known[l.member]);
                    }
                })
            }
            Some(known) => self.formed.formation.each_link(i, |l| {
                if bit(&l) {
                    f(l, known.at(l.member));
                }
            }),
            None => self.formed.formation.each_link(i, |l| {
                if bit(&l)
                    && let Some(m) = self.radio.heard(i, l.member)
                {
                    f(l, self.carry(i, m));
                }
            }),
        }
    }

    /// The bodies `ids` as member i senses them, into `out`: a formation member with its
    /// desired distance (it moves with the anchor; pushed only when closer than d_ij), and,
    /// if it is that close, whether it is one of the neighbours (bits of `mask`) the view's
    /// pull holds.
    pub fn bodies_of(&self, i: usize, mask: u64, ids: &[u32], out: &mut Vec<Sensed>) {
        let f = &self.formed.formation;
        out.clear();
        // The complete graph's row gives d_ij and the link's entry in one load (its d_ij are
        // the offsets' distances, as `desired_distance` takes them).
        let row = f.complete_row(i);
        // Perfect links, every link heard, no leader UAV and no obstacle taking neighbours out
        // of the pull: every formation member sensed is a pull neighbour.
        let all = row.is_some_and(|r| r.members.len() <= 64)
            && mask == u64::MAX
            && self.known_all.is_some()
            && self.uav.is_none()
            && !self.params.resilient;
        if all && self.slid.is_none() {
            let row = row.expect("a complete row");
            out.extend(ids.iter().map(|&j| {
                let desired = row.link(j as usize).map(|(_, d)| d);
                Sensed {
                    position: self.swarm.position[j as usize],
                    desired,
                    pulled: desired.is_some(),
                    paced: desired.is_some() && (self.all_fresh || self.radio.fresh(i, j as usize)),
                }
            }));
            return;
        }
        // A large swarm's sparse graph: its nine pull terms leave each pair a share of a ninth
        // at most, uncounted (the push makes up half the gap, as it did).
        let Some(row) = row else {
            // A member it is not linked with (of another subswarm, or past its sparse links)
            // pushes only within the nearest of its own links' d_ij (or its d_ij, if nearer):
            // within the whole d_ij, every member already in its slot was a disc that those
            // still on their way could not pass. No two slots are nearer, so the slots stay an
            // equilibrium. By a wall the whole push stays, or a flow round it crowds into the
            // fold between two walls.
            let links = f.sparse_row(i).filter(|_| !self.walled(i));
            let nearest = links.map_or(f64::INFINITY, |r| {
                r.links()
                    .map(|(l, _)| l.desired)
                    .fold(f64::INFINITY, f64::min)
            });
            let linked = |j: usize| links.is_some_and(|r| r.members.contains(&(j as u32)));
            out.extend(ids.iter().map(|&j| {
                let j = j as usize;
                let desired =
                    (f.desired_distance(i, j)).map(|d| if linked(j) { d } else { d.min(nearest) });
                let position = self.swarm.position[j];
                Sensed {
                    position: desired.map_or(position, |_| self.slid_to(j, position)),
                    desired,
                    pulled: false,
                    paced: desired.is_some() && (self.all_fresh || self.radio.fresh(i, j)),
                }
            }));
            return;
        };
        let own = slid(self.swarm.position[i], self.slide(i));
        let sensed = |j: u32| {
            let j = j as usize;
            let link = row.link(j);
            let desired = link.map(|(_, d)| d);
            let position = match desired {
                Some(_) => self.slid_to(j, self.swarm.position[j]),
                None => self.swarm.position[j],
            };
            // Only a pair inside d_ij pushes: the flag is read for no other (the controller
            // measures the pair after the feed-forward, a rounding away from this).
            let inside = |d: f64| (own - position).length() < d * (1.0 + 1e-9);
            let pulled = || self.pulls(i, j, link.map(|(k, _)| k), mask);
            Sensed {
                position,
                desired,
                pulled: desired.is_some_and(inside) && (all || pulled()),
                paced: desired.is_some() && (self.all_fresh || self.radio.fresh(i, j)),
            }
        };
        out.extend(ids.iter().map(|&j| sensed(j)));
    }

    /// Whether formation member j, linked by `entry` in the complete graph, is among member i's
    /// pull neighbours this step (as [`Seen::pull_neighbours`] lists them from `mask`; a
    /// complete graph never flows round obstacles, so none is left out for one); never in the
    /// resilient mode, whose trusted lists are its own.
    #[inline]
    fn pulls(&self, i: usize, j: usize, entry: Option<u32>, mask: u64) -> bool {
        let Some(k) = entry else {
            return false;
        };
        if self.params.resilient || self.flies(j) {
            return false;
        }
        debug_assert!(!self.formed.regime.flows());
        mask & 1u64.checked_shl(k).unwrap_or(0) != 0
            && (self.known_all.is_some() || self.radio.heard(i, j).is_some())
    }

    /// The collision guard's margin for member i among the bodies `ids` (see
    /// [`crate::control::LocalView::margin`]): its reference's lag behind its vehicle and the
    /// largest of theirs, under a vehicle model that hides the truth (see `SwarmState::lag`).
    #[inline]
    pub fn margin(&self, i: usize, ids: &[u32]) -> f64 {
        match self.swarm.lag.as_slice() {
            [] => 0.0,
            lag => lag[i] + ids.iter().map(|&j| lag[j as usize]).fold(0.0, f64::max),
        }
    }

    /// Formation member j at `position`, moved on by its slot's slide this step: where its
    /// neighbours take it to be going, as they take the anchor's step.
    #[inline]
    pub fn slid_to(&self, j: usize, position: DVec3) -> DVec3 {
        match self.slid {
            Some(slid) if slid[j] != DVec2::ZERO => position + slid[j].extend(0.0),
            _ => position,
        }
    }

    /// Member i's own slide this step.
    pub fn slide(&self, i: usize) -> DVec2 {
        self.slid.map_or(DVec2::ZERO, |slid| slid[i])
    }

    /// The offset member i's slot is measured from: its subswarm leader's slot, or zero.
    pub fn origin_of(&self, i: usize) -> DVec2 {
        let f = &self.formed.formation;
        self.formed
            .regime
            .anchor_of(f, i)
            .map_or(DVec2::ZERO, |sub| sub.origin)
    }
}

/// The row's member's heard neighbours (bits of `mask`) from its sparse graph `row`, those
/// `keep` accepts, each where everyone knows it to be (`known`), into `out`: the links of
/// `Formation::each_link`, in its order.
#[inline(never)]
fn sparse_neighbours(
    row: SparseRow,
    mask: u64,
    known: impl Fn(usize) -> DVec3,
    origin: DVec2,
    out: &mut Vec<Neighbour>,
    keep: impl Fn(usize, DVec3) -> bool,
) {
    for (l, offset) in row.links() {
        let position = known(l.member);
        if mask & (1 << l.entry) != 0 && keep(l.member, position) {
            out.push(Neighbour {
                position,
                offset: offset - origin,
                desired: l.desired,
            });
        }
    }
}
