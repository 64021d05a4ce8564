//! Stage 10, record (SPEC 6): row t. E from true positions over the active formation members
//! and the virtual leader (SPEC 4.4), the recovery windows it closes, the metrics, and the row
//! itself when frames are kept.

use glam::{DVec2, DVec3};

use super::formed::Formed;
use super::log::{Log, Recovery, Standing};
use super::parallel::Chunks;
use super::scale::{Scale, ScaleInputs};
use super::sense::Views;
use super::state::SwarmState;
use crate::distances::Distances;
use crate::flocking::{Lattice, recorded_phi};
use crate::metrics::{BodyIndex, MetricsAccumulator, Phi, isolated_phi};
use crate::params::Params;
use crate::record::{Frame, Phase, Row};
use crate::spatial::GRID_FROM;
use crate::topology::linked;
use crate::world::{Obstacle, Status};

/// What the record stage keeps from row to row.
#[derive(Clone, Debug)]
pub(crate) struct Recorder {
    /// Every row, when frames are kept (row 0 alone otherwise).
    pub frames: Vec<Frame>,
    pub keep_frames: bool,
    pub metrics: MetricsAccumulator,
    /// The anchor's flight path so far, and where it was at the last row.
    pub leader_flight: f64,
    last_anchor: DVec3,
    /// The last row's own figures (its positions and statuses are the metrics').
    last: (u64, Phase, Option<DVec3>, f64, bool),
    /// Each member's φ from true positions, this row.
    pub phis: Vec<f64>,
    /// (row, active member) pairs inside a keep-out or outside a keep-in.
    pub breaches: u64,
    /// The formation epoch for which `phis` are also every member's φ as its own view sees it
    /// at the next step, if they are (see [`Recording::views_are_true`]).
    pub phis_seen: Option<u64>,
    /// With `phis_seen`: the views' φ are not `phis` but the record's second buffer (in
    /// subswarms a view measures from its subswarm's leader and E from the whole shape).
    pub phis_apart: bool,
    /// Beyond 64 members, the figures at scale.
    pub scale: Option<Scale>,
    /// Rows under the threshold whose standing waits on E's hold (see [`Standing::Pending`]):
    /// each row's iteration, its E in percent if a flight row, and the row it waits for.
    pending: Vec<(u64, Option<f64>, u64)>,
}

impl Recorder {
    /// For a swarm of `n` whose members move at most `most` in a step (the guard's
    /// [`super::integrate::step_limit`]).
    pub fn new(n: usize, params: &Params, most: f64) -> Recorder {
        Recorder {
            frames: Vec::new(),
            keep_frames: true,
            metrics: MetricsAccumulator::new(n, params.uav_radius).moving_at_most(most),
            leader_flight: 0.0,
            last_anchor: DVec3::ZERO,
            last: (0, Phase::Gathering, None, 0.0, false),
            phis: vec![0.0; n],
            phis_seen: None,
            phis_apart: false,
            breaches: 0,
            scale: (n > crate::formation::EXACT_MAX).then(|| Scale::new(params.max_iterations)),
            pending: Vec::with_capacity(params.recovery_hold as usize + 1),
        }
    }

    /// Row t stands so against the windows: the pending rows it settles are settled, as
    /// inside (a hold they waited on broke) or outside (their windows have closed).
    fn settle(&mut self, t: u64, recovery: Recovery, flight_pct: Option<f64>) {
        if let Some(from) = recovery.broken_from {
            self.pending.retain(|&(row, _, _)| row < from);
        }
        let mut k = 0;
        while k < self.pending.len() {
            let (row, pct, until) = self.pending[k];
            if until > t {
                k += 1;
                continue;
            }
            self.pending.swap_remove(k);
            self.outside(row, pct);
        }
        if let Standing::Pending { until } = recovery.standing {
            self.pending.push((t, flight_pct, until));
        }
    }

    /// Row `row`, which the metrics and the frames took as inside a window, is outside.
    fn outside(&mut self, row: u64, flight_pct: Option<f64>) {
        if let Some(pct) = flight_pct {
            self.metrics.outside_recovery(pct);
        }
        if let Ok(k) = self.frames.binary_search_by_key(&row, |f| f.iteration) {
            self.frames[k].in_recovery = false;
        }
        if self.last.0 == row {
            self.last.4 = false;
        }
    }

    /// The mission has ended at row `last`: the windows E held to the end close, and the rows
    /// that waited on them are outside.
    pub fn close_at_end(&mut self, log: &mut Log, last: u64) {
        log.close_at_end(last);
        for (row, pct, _) in std::mem::take(&mut self.pending) {
            self.outside(row, pct);
        }
    }

    /// Row 0's positions back from `spawn`, if the record left them out (see [`row`]).
    pub fn return_row0(&mut self, spawn: &[DVec3]) {
        if let Some(row0) = self.frames.first_mut()
            && row0.positions.is_empty()
        {
            row0.positions.extend_from_slice(spawn);
        }
    }

    /// The last row recorded.
    pub fn latest(&self) -> Row<'_> {
        let (positions, status) = self.metrics.last_row();
        let (iteration, phase, virtual_leader, formation_error, in_recovery) = self.last;
        Row {
            iteration,
            phase,
            positions,
            status,
            virtual_leader,
            formation_error,
            in_recovery,
        }
    }
}

/// Where the record's row comes from.
pub(crate) struct Recording<'a> {
    pub t: u64,
    pub phase: Phase,
    pub swarm: &'a SwarmState,
    pub formed: &'a Formed,
    pub virtual_leader: Option<DVec3>,
    pub anchor: DVec3,
    pub params: &'a Params,
    pub obstacles: &'a [Obstacle],
    /// The geofences whose breaches are counted.
    pub fences: &'a [crate::geofence::Geofence],
    /// Every member's view holds the truth: a flat formation round the virtual leader, perfect
    /// links in an infinite range, no liar and no resilient filtering. Its members' φ at the
    /// next step are then the record's (while nothing changes in between and all of them are
    /// active): the same terms, summed in the same order.
    pub views_are_true: bool,
    /// The flocking baseline's lattice: E is its deviation ([`crate::flocking::lattice_phi`]).
    pub lattice: Option<&'a Lattice>,
    /// The scenario's given starting positions, which row 0 does not copy when it starts there
    /// (the scenario keeps them to the end: a million members' 24 bytes each, and no copy at
    /// the setup's peak).
    pub spawn: Option<&'a [DVec3]>,
}

/// Records row t; in subswarms whose views hold the truth, also every member's φ as its view
/// will see it at the next step, into `next` (the errors stage's spare buffer).
pub(crate) fn row(
    rec: &mut Recorder,
    log: &mut Log,
    views: &mut Views,
    chunks: &mut Chunks,
    next: &mut Vec<f64>,
    r: &Recording,
) {
    let p = r.params;
    // The bodies indexed where they are now serve this row's E, its windows, its closest pair
    // and the next step's sensing.
    views.index_bodies(r.swarm, p.epsilon_r);
    let apart = r.views_are_true && r.lattice.is_none() && r.formed.formation.subswarms().is_some();
    let next = apart.then_some(next);
    let (error, all_active) = formation_error(r, &views.index.pairs, &mut rec.phis, next, chunks);
    rec.phis_seen = (r.views_are_true && all_active).then_some(r.formed.epoch);
    rec.phis_apart = apart;
    let recovery = log.recovery(r.t, error, p.error_threshold, |j| in_reach(r, views, j));
    // A pending row is taken as inside until it is settled.
    let in_recovery = recovery.standing != Standing::Outside;
    let row = Row {
        iteration: r.t,
        phase: r.phase,
        positions: &r.swarm.position,
        status: &r.swarm.status,
        virtual_leader: r.virtual_leader,
        formation_error: error,
        in_recovery,
    };
    let index = Some(if r.swarm.len() > GRID_FROM {
        BodyIndex::Cells(&views.index.bodies)
    } else {
        BodyIndex::Pairs(&views.index.pairs)
    });
    let metrics = &mut rec.metrics;
    match &mut rec.scale {
        Some(scale) => {
            let inputs = ScaleInputs {
                t: r.t,
                flight: r.phase == Phase::Flight,
                phis: &rec.phis,
                formation: &r.formed.formation,
                status: &r.swarm.status,
                positions: &r.swarm.position,
                obstacles: r.obstacles,
                bodies: &views.index.bodies,
                params: p,
            };
            // Each reads the row and the bodies' grid and keeps figures of its own: at scale,
            // side by side.
            rayon::join(
                || metrics.observe(&row, r.obstacles, index),
                || scale.observe(&inputs, log),
            );
        }
        None => metrics.observe(&row, r.obstacles, index),
    }
    // (row, active member) pairs breaching a fence (no pass over the members without one).
    if !r.fences.is_empty() {
        let members = r.swarm.position.iter().zip(&r.swarm.status);
        rec.breaches += members
            .filter(|(p, s)| **s == Status::Active && r.fences.iter().any(|f| f.breached(**p)))
            .count() as u64;
    }
    if r.phase == Phase::Flight {
        rec.leader_flight += (r.anchor - rec.last_anchor).length();
    }
    rec.last_anchor = r.anchor;
    if rec.keep_frames || rec.frames.is_empty() {
        // Row 0 started where the scenario says: its positions come back at the end.
        let given = rec.frames.is_empty() && r.spawn == Some(row.positions);
        let positions = if given { &[][..] } else { row.positions };
        rec.frames.push(Row { positions, ..row }.to_frame());
    }
    rec.last = (r.t, r.phase, r.virtual_leader, error, in_recovery);
    let flight_pct = (r.phase == Phase::Flight && r.t > 0).then_some(100.0 * error);
    rec.settle(r.t, recovery, flight_pct);
}

/// Whether comm-lost member j is still within ε_r of an active formation member: there to
/// push them.
fn in_reach(r: &Recording, views: &Views, j: usize) -> bool {
    let (position, status) = (&r.swarm.position, &r.swarm.status);
    if status[j] != Status::CommLost {
        return false;
    }
    let (x, eps) = (position[j], r.params.epsilon_r);
    let pushes = |i: usize| {
        i != j
            && status[i] == Status::Active
            && r.formed.formation.contains(i)
            && (position[i] - x).length() < eps
    };
    if r.swarm.len() > GRID_FROM {
        let mut any = false;
        views.index.bodies.near(x, eps, |i| any |= pushes(i));
        any
    } else {
        (0..r.swarm.len()).any(pushes)
    }
}

/// The swarm's formation error rate `E = max_i φ_i / ε_r` (SPEC 4.4) from true positions, over
/// the active members of the formation and the virtual leader (when there is one). A member's
/// neighbours N_i are the other active formation members within `comm_range` (all of them with
/// the default infinite range), as in its own view; one with none counts [`isolated_phi`].
/// Also whether every member of the formation is active. With `next` (subswarms, every view
/// holding the truth), each member's φ as its view will measure it at the next step too, from
/// the same distances (see [`subswarm_phis`]).
fn formation_error(
    r: &Recording,
    pairs: &Distances,
    phis: &mut [f64],
    next: Option<&mut Vec<f64>>,
    chunks: &mut Chunks,
) -> (f64, bool) {
    let f = &r.formed.formation;
    let status = &r.swarm.status;
    let active = |i: usize| status[i] == Status::Active && f.contains(i);
    let count = f.members().iter().filter(|&&m| active(m)).count();
    let isolated = isolated_phi(count, r.params.epsilon_r);
    // In subswarms a member's links hold the distances from its subswarm leader's frame; E is
    // measured against the whole shape, from the swarm's.
    let flat = f.subswarms().is_none();
    // Positions are always finite (the guard sees to it): within an infinite range.
    let everyone = r.params.comm_range == f64::INFINITY;
    if let Some(next) = next {
        debug_assert!(!flat && everyone && r.lattice.is_none());
        next.clear();
        next.resize(phis.len(), 0.0);
        chunks.run2(phis, next, |_, members, out, own| {
            for (k, i) in members.enumerate() {
                (out[k], own[k]) = match active(i) {
                    true => subswarm_phis(r, i, isolated),
                    false => (0.0, 0.0),
                };
            }
        });
        let error = phis.iter().copied().fold(0.0, f64::max) / r.params.epsilon_r;
        return (error, count == f.members().len());
    }
    chunks.run(phis, |_, members, out| {
        for (k, i) in members.enumerate() {
            out[k] = match (active(i), flat, everyone) {
                (false, _, _) => 0.0,
                (true, _, _) if let Some(lattice) = r.lattice => {
                    let (position, status) = (&r.swarm.position, &r.swarm.status);
                    recorded_phi(i, position, status, f.members(), lattice).unwrap_or(isolated)
                }
                (true, true, true) if pairs.len() == r.swarm.len() => {
                    let at = pairs.row(i);
                    match f.complete_row(i) {
                        Some(row) => {
                            let x = r.swarm.position[i];
                            let oi = f.offset(i).unwrap_or_default();
                            let mut phi = Phi::new(x, r.virtual_leader.map(|a| (a, oi.length())));
                            if row.members.len() <= 64 {
                                // Its slots are its links, in the same order.
                                for s in row.slots {
                                    let j = s.member as usize;
                                    if status[j] == Status::Active {
                                        phi.add_distance(at[j], s.desired);
                                    }
                                }
                            } else {
                                let links = row.members.iter().zip(row.desired).enumerate();
                                for (k, (&j, &d)) in links {
                                    if k != row.own && !d.is_nan() && status[j] == Status::Active {
                                        phi.add_distance(at[j], d);
                                    }
                                }
                            }
                            phi.value().unwrap_or(isolated)
                        }
                        None => member_phi::<true, true>(r, i, isolated),
                    }
                }
                (true, true, true) => member_phi::<true, true>(r, i, isolated),
                (true, true, false) => member_phi::<true, false>(r, i, isolated),
                (true, false, true) => member_phi::<false, true>(r, i, isolated),
                (true, false, false) => member_phi::<false, false>(r, i, isolated),
            };
        }
    });
    // The maximum is exact in any order.
    let error = phis.iter().copied().fold(0.0, f64::max) / r.params.epsilon_r;
    (error, count == f.members().len())
}

/// Active member i's φ from true positions: its neighbours are the active formation members it
/// is linked with (all of them, `EVERYONE`, in an infinite range), measured from the swarm's
/// anchor (`FLAT`: its links' distances are from there already).
#[inline(always)]
fn member_phi<const FLAT: bool, const EVERYONE: bool>(
    r: &Recording,
    i: usize,
    isolated: f64,
) -> f64 {
    let f = &r.formed.formation;
    let (position, status) = (&r.swarm.position, &r.swarm.status);
    let range = r.params.comm_range;
    let x = position[i];
    let oi = f.offset(i).unwrap_or_default();
    let mut phi = Phi::new(x, r.virtual_leader.map(|a| (a, oi.length())));
    f.each_link(i, |l| {
        let p = position[l.member];
        if status[l.member] == Status::Active && (EVERYONE || linked((x - p).length(), range)) {
            let d = if FLAT {
                l.desired
            } else {
                (oi - f.offset(l.member).unwrap_or_default()).length()
            };
            phi.add(p, d);
        }
    });
    phi.value().unwrap_or(isolated)
}

/// Active member i's φ in subswarms from true positions: the record's, against the whole
/// shape round the virtual leader ([`member_phi`]), and its view's at the next step, against
/// its subswarm's leader with its links' own distances (as `errors::measure` sums it from
/// its lists: every link heard, every neighbour known where it is), in one pass over its links.
#[inline(always)]
fn subswarm_phis(r: &Recording, i: usize, isolated: f64) -> (f64, f64) {
    let f = &r.formed.formation;
    let (position, status) = (&r.swarm.position, &r.swarm.status);
    let x = position[i];
    let oi = f.offset(i).unwrap_or_default();
    let mut whole = Phi::new(x, r.virtual_leader.map(|a| (a, oi.length())));
    let (anchor, origin) = match r.formed.regime.anchor_of(f, i) {
        Some(sub) => (sub.position, sub.origin),
        None => (r.virtual_leader.unwrap_or_default(), DVec2::ZERO),
    };
    let mut own = Phi::new(x, Some((anchor, (oi - origin).length())));
    let mut add = |j: usize, oj: DVec2, desired: f64| {
        if status[j] == Status::Active {
            let d = (x - position[j]).length();
            whole.add_distance(d, (oi - oj).length());
            own.add_distance(d, desired);
        }
    };
    // The sparse row read straight: the same links as `each_link`, without a call a link.
    match f.sparse_row(i) {
        Some(row) => row.links().for_each(|(l, oj)| add(l.member, oj, l.desired)),
        None => f.each_link(i, |l| {
            add(l.member, f.offset(l.member).unwrap_or_default(), l.desired)
        }),
    }
    (
        whole.value().unwrap_or(isolated),
        own.value().unwrap_or(0.0),
    )
}

#[cfg(test)]
mod tests {
    use crate::metrics::phi;
    use crate::mission::fixture::square;

    #[test]
    fn the_recorded_error_is_the_worst_members_phi_from_true_positions() {
        let mut m = square("");
        m.step();
        m.swarm.position[0].x += 0.2;
        m.record(1);
        let f = &m.formed.formation;
        let vl = m.leader.virtual_leader().unwrap();
        let x = &m.swarm.position;
        let worst = (0..4)
            .map(|i| {
                let oi = f.offset(i).unwrap();
                let others = (0..4)
                    .filter(|&j| j != i)
                    .map(|j| (x[j], (oi - f.offset(j).unwrap()).length()));
                phi(x[i], Some((vl, oi.length())), others).unwrap()
            })
            .fold(0.0, f64::max);
        assert_eq!(m.latest().formation_error, worst / 1.5);
        assert!(worst > 0.0);
        assert_eq!(m.latest().positions, &m.swarm.position[..]);
    }

    #[test]
    fn in_subswarms_the_record_measures_the_next_steps_view_phi_too() {
        let scenario = crate::generate::bench_swarm(200, 16).unwrap();
        let mut m = crate::mission::Mission::new(scenario).unwrap();
        m.step();
        m.step();
        assert!(m.recorder.phis_apart);
        assert_eq!(m.recorder.phis_seen, Some(m.formed.epoch));
        let recorded = m.errors.scratch.clone();
        // The next step's views, measured by the errors stage itself.
        m.exchange(m.iteration + 1);
        m.sense();
        m.recorder.phis_seen = None;
        m.measure_phis();
        let mut apart = 0;
        for (i, r) in recorded.iter().enumerate() {
            if !m.views.pushed[i] {
                assert_eq!(r.to_bits(), m.errors.phis[i].to_bits(), "member {i}");
            }
            apart += usize::from(*r != m.recorder.phis[i]);
        }
        // Against a subswarm's leader, not the whole shape: not E's φ.
        assert!(apart > 100, "{apart}");
    }
}
