//! Losses by heartbeat gossip (SPEC 4.6, distributed): each member keeps, for every member,
//! the last iteration it knows that member was heard and over how many links the news came;
//! it suspects one whose news is older than the heartbeat allows for that many links. The
//! first notice spreads with its deadline, fixed by the one who noticed: its stamp plus the
//! agreement window plus the time a notice takes to cross the swarm as that member sees it.
//! Every member that still holds the notice at the deadline drops the member, all at once.

use super::{Solo, active};
use crate::formation::Formation;
use crate::metrics::Agreement;
use crate::world::Status;

/// Not noticed.
const NEVER: (u64, u64) = (u64::MAX, u64::MAX);

/// What each member knows of everyone's heartbeats, and of their silences.
#[derive(Clone, Debug, Default)]
pub(crate) struct Heartbeats {
    n: usize,
    /// `alive[i * n + j]`: the last iteration member i knows j was heard.
    alive: Vec<u64>,
    /// `hops[i * n + j]`: over how many links that news came (n: never heard since the start).
    hops: Vec<u16>,
    /// `notice[i * n + j]`: the first notice of j's silence that member i holds, and its
    /// deadline.
    notice: Vec<(u64, u64)>,
    /// `direct[i * n + j]`: the last iteration i heard j itself.
    direct: Vec<u64>,
    /// `reach[i * n + j]`: i's hop distance to j (distance-vector: 1 if heard directly within
    /// the heartbeat, else one more than the least its neighbours of this step said; n: not
    /// known). What the eccentricity is read from: the freshest news may come round a lost
    /// message, over more links than the shortest way.
    reach: Vec<u16>,
    /// The row of `reach` being gathered from this step's neighbours.
    gathering: Vec<u16>,
    /// A table as said (see [`Heartbeats::said`]): whether row j holds any notice. Empty in a
    /// member's own table, where every row is read.
    noticing: Vec<bool>,
}

/// Who keeps a table's rows: the formation's active members, or those a networked member's
/// process that flies only itself keeps (`only`).
#[derive(Clone, Copy)]
pub(crate) struct Keepers<'a> {
    pub status: &'a [Status],
    pub formation: &'a Formation,
    pub only: Option<Solo>,
}

impl<'a> Keepers<'a> {
    /// Those whose rows are kept here, ascending.
    pub fn each(self) -> impl Iterator<Item = usize> + Clone + 'a {
        let only = self.only;
        active(self.formation, self.status).filter(move |&i| Solo::kept(only, i))
    }
}

/// One member's rows of a table as it says them: whom it last knew heard when, over how many
/// links, its hop distances and the notices it holds.
pub(crate) struct Rows<'a> {
    pub alive: &'a [u64],
    pub hops: &'a [u16],
    pub reach: &'a [u16],
    pub notice: &'a [(u64, u64)],
}

/// How long news takes and how long silence may last, iterations.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Timing {
    /// Silent iterations before a neighbour is suspected (`heartbeat_timeout`).
    pub timeout: u64,
    /// The link's largest delay.
    pub latency: u64,
    /// `agreement_window`.
    pub window: u64,
}

impl Timing {
    /// Iterations a relayed state is older for each link it crossed.
    fn per_hop(&self) -> u64 {
        1 + self.latency
    }
}

impl Heartbeats {
    /// Everyone heard everyone at iteration 0 (the spawn), over links not yet known.
    pub fn new(n: usize) -> Heartbeats {
        let mut hops = vec![n as u16; n * n];
        for i in 0..n {
            hops[i * n + i] = 0;
        }
        Heartbeats {
            n,
            alive: vec![0; n * n],
            reach: hops.clone(),
            hops,
            notice: vec![NEVER; n * n],
            direct: vec![0; n * n],
            gathering: vec![n as u16; n],
            noticing: Vec::new(),
        }
    }

    /// Member j's rows as it says them.
    pub fn rows(&self, j: usize) -> Rows<'_> {
        let r = j * self.n..(j + 1) * self.n;
        Rows {
            alive: &self.alive[r.clone()],
            hops: &self.hops[r.clone()],
            reach: &self.reach[r.clone()],
            notice: &self.notice[r],
        }
    }

    /// Member j's rows as it said them (each n long: [`super::Consensus::hear`] checks).
    pub fn set_rows(&mut self, j: usize, rows: Rows) {
        let r = j * self.n..(j + 1) * self.n;
        self.alive[r.clone()].copy_from_slice(rows.alive);
        self.hops[r.clone()].copy_from_slice(rows.hops);
        self.reach[r.clone()].copy_from_slice(rows.reach);
        self.notice[r].copy_from_slice(rows.notice);
    }

    /// This table as what its members say: each row marked with whether it holds a notice,
    /// so that a receiver skips the rows of those who hold none (most, most of the time: in
    /// a swarm of n, n² rows a step, n entries each).
    pub fn said(&mut self) {
        let n = self.n;
        self.noticing.clear();
        self.noticing
            .extend((0..n).map(|j| self.notice[j * n..(j + 1) * n].iter().any(|x| *x != NEVER)));
    }

    /// Member i is alive at t (it knows that of itself); its receipt of step t begins.
    pub fn itself(&mut self, i: usize, t: u64) {
        self.alive[i * self.n + i] = t;
        self.gathering.fill(self.n as u16);
    }

    /// Member i heard j directly at t.
    pub fn heard(&mut self, i: usize, j: usize, t: u64) {
        let k = i * self.n + j;
        self.alive[k] = t;
        self.hops[k] = 1;
        self.direct[k] = t;
    }

    /// Member i's receipt of step t ends: its hop distances from what this step brought.
    pub fn settle(&mut self, i: usize, t: u64, timing: &Timing) {
        let n = self.n;
        for j in (0..n).filter(|&j| j != i) {
            let k = i * n + j;
            if t - self.direct[k] <= timing.timeout && self.direct[k] > 0 {
                self.reach[k] = 1;
            } else if (self.gathering[j] as usize) < n {
                self.reach[k] = self.gathering[j];
            }
        }
    }

    /// Member i takes in what neighbour j said (`said`, its table as sent): fresher news of
    /// anyone, one link further, and the notices it holds that i's own news does not refute.
    pub fn relay(&mut self, i: usize, j: usize, said: &Heartbeats, timing: &Timing) {
        let n = self.n;
        let (row, theirs) = (i * n..(i + 1) * n, j * n..(j + 1) * n);
        let news = said.alive[theirs.clone()]
            .iter()
            .zip(&said.hops[theirs.clone()]);
        for ((a, h), (b, g)) in self.alive[row.clone()]
            .iter_mut()
            .zip(&mut self.hops[row.clone()])
            .zip(news)
        {
            let g = g.saturating_add(1).min(n as u16);
            if *b > *a || (*b == *a && g < *h) {
                (*a, *h) = (*b, g);
            }
        }
        for (g, r) in self.gathering.iter_mut().zip(&said.reach[theirs.clone()]) {
            *g = (*g).min(r.saturating_add(1).min(n as u16));
        }
        // A row of no notices changes nothing (NEVER is the largest stamp).
        if said.noticing.get(j) == Some(&false) {
            return;
        }
        for (m, theirs) in row.zip(&said.notice[theirs]) {
            if *theirs < self.notice[m] && !self.refutes(m, theirs.0, timing) {
                self.notice[m] = *theirs;
            }
        }
    }

    /// Whether the news in entry `k` shows that a notice stamped `at` is false: the member
    /// was heard later than the silence it claims.
    fn refutes(&self, k: usize, at: u64, timing: &Timing) -> bool {
        self.alive[k] + self.allowed(k, timing) >= at
    }

    /// How old news of entry `k` may be before its member is suspected: the heartbeat for
    /// news heard directly, and each further link's delay on top.
    fn allowed(&self, k: usize, timing: &Timing) -> u64 {
        let further = u64::from(self.hops[k].saturating_sub(1));
        timing.timeout + timing.latency + further * timing.per_hop()
    }

    /// Member i's eccentricity as far as it knows at t: its largest hop distance to anyone it
    /// has fresh news of (the silent, whose distances only grow, and those never reached left
    /// out), at least 1.
    pub fn eccentricity(&self, i: usize, t: u64, timing: &Timing) -> u64 {
        let n = self.n;
        let fresh = |k: usize| t - self.alive[k] <= self.allowed(k, timing);
        let known = (i * n..(i + 1) * n).filter(|&k| (self.reach[k] as usize) < n && fresh(k));
        u64::from(known.map(|k| self.reach[k]).max().unwrap_or(1).max(1))
    }

    /// Step t: each active formation member suspects whoever it has no recent enough news of
    /// and drops the notices its news refutes; then the decisions whose deadline is t. Returns
    /// the members lost, ascending; `agreement` counts who decided otherwise than the
    /// majority, and how long each notice took to reach everyone.
    pub fn decide(
        &mut self,
        t: u64,
        keepers: Keepers,
        timing: &Timing,
        agreement: &mut Agreement,
        spreading: &mut Vec<Spreading>,
    ) -> Vec<usize> {
        let n = self.n;
        let (formation, only) = (keepers.formation, keepers.only);
        let knowing: Vec<usize> = keepers.each().collect();
        for &i in &knowing {
            // A crossing takes at most about twice the eccentricity in links.
            let diameter = 2 * self.eccentricity(i, t, timing) - 1;
            let deadline = timing.window + timing.latency + (diameter - 1) * timing.per_hop();
            for &j in formation.members().iter().filter(|&&j| j != i) {
                let k = i * n + j;
                if self.notice[k] != NEVER && self.refutes(k, self.notice[k].0, timing) {
                    self.notice[k] = NEVER;
                }
                if self.notice[k] == NEVER && t - self.alive[k] > self.allowed(k, timing) {
                    self.notice[k] = (t, t + deadline);
                }
            }
        }
        // A member that holds a notice against every other hears no one: its notices say
        // nothing of the others (members each out of range of all the others had dropped
        // everyone, "no members left" while all flew), so it does not vote on them. Asked
        // only once a decision is due, not every step, and as the notices stood before any.
        let mut deaf: Option<Vec<bool>> = None;
        let mut lost = Vec::new();
        // A member flying only itself decides by its own notices alone.
        let deciding = match only {
            Some(o) => match knowing.iter().position(|&i| i == o.own) {
                Some(k) => &knowing[k..=k],
                None => &[],
            },
            None => &knowing[..],
        };
        for &j in formation.members() {
            let first = deciding
                .iter()
                .map(|&i| self.notice[i * n + j])
                .min()
                .unwrap_or(NEVER);
            match spreading.iter_mut().find(|s| s.member == j) {
                Some(s) if first == NEVER => s.decided = true,
                Some(s) => s.notice = s.notice.min(first),
                None if first != NEVER => spreading.push(Spreading {
                    member: j,
                    notice: first,
                    reached: false,
                    decided: false,
                }),
                None => {}
            }
            let Some(s) = spreading.iter_mut().find(|s| s.member == j) else {
                continue;
            };
            if s.decided || t < s.notice.1 {
                continue;
            }
            s.decided = true;
            // A member flying only itself holds this notice: it decides so.
            if only.is_some() {
                lost.push(j);
                continue;
            }
            let notice = &self.notice;
            let deaf = deaf.get_or_insert_with(|| {
                let deaf = |i: usize| {
                    knowing
                        .iter()
                        .all(|&k| k == i || notice[i * n + k] != NEVER)
                };
                (0..n).map(|i| knowing.contains(&i) && deaf(i)).collect()
            });
            let others = knowing.iter().filter(|&&i| i != j && !deaf[i]);
            let holding = others
                .clone()
                .filter(|&&i| self.notice[i * n + j] != NEVER)
                .count();
            let of = others.count();
            // A member still flying votes too, to keep itself: in a swarm cut in halves each
            // half would otherwise drop the other, and every member would be lost. With no
            // voter at all (a member no one active hears of), it is dropped.
            let voters = of + usize::from(knowing.contains(&j));
            let drop = voters == 0 || 2 * holding > voters;
            agreement.late_members += if drop { of - holding } else { holding } as u64;
            if drop {
                lost.push(j);
            } else {
                // The simulator flies one formation: the minority takes the majority's view.
                for &i in &knowing {
                    self.notice[i * n + j] = NEVER;
                }
            }
        }
        for s in spreading.iter_mut().filter(|s| !s.reached) {
            let j = s.member;
            if knowing
                .iter()
                .all(|&i| i == j || self.notice[i * n + j] != NEVER)
            {
                s.reached = true;
                let took = t - s.notice.0;
                let most = &mut agreement.loss_notice_iterations_max;
                *most = (*most).max(took);
            }
        }
        spreading.retain(|s| !s.decided);
        // A member flying only itself holds no notice against itself (it knows it is alive),
        // but the others may have dropped it, its own states lost on the way while it heard
        // them: it follows what they said they hold, with the vote the simulator takes (its
        // own to keep itself among them), or it would fly a formation they no longer fly.
        if let Some(o) = only
            && formation.contains(o.own)
            && keepers.status[o.own] == Status::Active
        {
            let others = active(formation, keepers.status).filter(|&i| i != o.own);
            let holding = (others.clone())
                .filter(|&i| self.notice[i * n + o.own].1 == t)
                .count();
            if 2 * holding > others.count() + 1 {
                lost.push(o.own);
                lost.sort_unstable();
            }
        }
        lost
    }

    /// The dropped members (`dropped`) that a majority of the active formation members have
    /// fresh news of again: they rejoin.
    pub fn returning(
        &self,
        t: u64,
        keepers: Keepers,
        dropped: &[bool],
        timing: &Timing,
    ) -> Vec<usize> {
        let n = self.n;
        let (status, formation) = (keepers.status, keepers.formation);
        (0..n)
            .filter(|&j| dropped[j] && status[j] == Status::Active && !formation.contains(j))
            .filter(|&j| {
                let fresh =
                    |i: &usize| t - self.alive[i * n + j] <= self.allowed(i * n + j, timing);
                // A member flying only itself, dropped by the others, rejoins as they take it
                // back: by their news of it, as they said it.
                let (fresh, of) = if keepers.only.is_some_and(|o| o.own == j) {
                    let everyone = active(formation, status);
                    (everyone.clone().filter(fresh).count(), everyone.count())
                } else {
                    let kept = keepers.each();
                    (kept.clone().filter(fresh).count(), kept.count())
                };
                2 * fresh > of
            })
            .collect()
    }
}

/// A loss noticed and not yet decided: the first notice and its deadline, and whether every
/// member has it yet.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Spreading {
    member: usize,
    notice: (u64, u64),
    reached: bool,
    decided: bool,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn timing() -> Timing {
        Timing {
            timeout: 3,
            latency: 0,
            window: 5,
        }
    }

    #[test]
    fn news_travels_a_link_an_iteration_and_keeps_its_hop_count() {
        // A line 0 - 1 - 2: 2 is heard by 1 at t, and 0 learns it from 1 one link further.
        let mut table = Heartbeats::new(3);
        table.itself(1, 7);
        table.heard(1, 0, 7);
        table.heard(1, 2, 7);
        table.settle(1, 7, &timing());
        let said = table.clone();
        table.itself(0, 8);
        table.heard(0, 1, 8);
        table.relay(0, 1, &said, &timing());
        table.settle(0, 8, &timing());
        assert_eq!((table.alive[2], table.hops[2]), (7, 2));
        assert_eq!(
            table.eccentricity(0, 8, &timing()),
            2,
            "2 is two links away"
        );
        assert_eq!(table.eccentricity(1, 8, &timing()), 1);
        // Silent long enough, 2 no longer counts.
        assert_eq!(table.eccentricity(0, 20, &timing()), 1);
        // Older news does not replace fresher.
        let mut stale = Heartbeats::new(3);
        stale.heard(1, 2, 3);
        table.relay(0, 1, &stale, &timing());
        assert_eq!(table.alive[2], 7);
    }

    #[test]
    fn a_said_table_passes_on_the_notices_its_rows_hold_and_skips_the_rows_of_none() {
        // Member 1 holds a notice of 2; member 2 holds none.
        let mut table = Heartbeats::new(3);
        table.notice[3 + 2] = (20, 30);
        let mut said = table.clone();
        said.said();
        assert_eq!(said.noticing, [false, true, false]);
        let (mut marked, mut unmarked) = (table.clone(), table.clone());
        for j in [1, 2] {
            marked.relay(0, j, &said, &timing());
            unmarked.relay(0, j, &table, &timing());
        }
        assert_eq!(marked.notice[2], (20, 30), "passed on");
        assert_eq!(
            (marked.notice, marked.alive),
            (unmarked.notice, unmarked.alive)
        );
    }

    #[test]
    fn a_notice_is_refuted_by_news_of_the_member_heard_since() {
        let t = &timing();
        let mut table = Heartbeats::new(2);
        table.heard(0, 1, 10);
        // Noticed at 20 (silent since before 16): news of 1 heard at 10 does not refute it...
        assert!(!table.refutes(1, 20, t));
        // ...news heard at 17 does (17 + 3 ≥ 20).
        table.heard(0, 1, 17);
        assert!(table.refutes(1, 20, t));
    }
}
