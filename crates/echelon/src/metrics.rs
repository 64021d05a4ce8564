//! Formation error (SPEC 4.4, Eq. 22) and the run metrics of `metrics.json` (SPEC 6).
//!
//! Metrics are accumulated online, one recorded row at a time, with exactly the definitions of
//! SPEC 6, so that they equal what anyone recomputes from `trajectory.csv`.

use glam::{DVec2, DVec3};
use serde::Serialize;

use crate::faults::FaultReport;
use crate::record::{Phase, Row};
use crate::spatial::{CellGrid, GRID_FROM, ObstacleIndex};
use crate::world::{Obstacle, Status};

/// Eq. 22, scalar reading, for one member at `position`: the mean of `|d_ij − ‖x_i − x_j‖|` over
/// its neighbours `(position, d_ij)` and, when there is one, the anchor `(position, d)` (d the
/// length of the member's own slot offset). `None` when there is nothing to measure against
/// (a member that hears no one).
pub fn phi(
    position: DVec3,
    anchor: Option<(DVec3, f64)>,
    neighbours: impl IntoIterator<Item = (DVec3, f64)>,
) -> Option<f64> {
    let mut phi = Phi::new(position, anchor);
    for (p, d) in neighbours {
        phi.add(p, d);
    }
    phi.value()
}

/// [`phi`] summed term by term, in the order the terms come (the anchor's first).
#[derive(Clone, Copy, Debug)]
pub struct Phi {
    position: DVec3,
    sum: f64,
    n: usize,
}

impl Phi {
    /// The sum for a member at `position`, with the anchor's term if there is one.
    #[inline]
    pub fn new(position: DVec3, anchor: Option<(DVec3, f64)>) -> Phi {
        Phi {
            position,
            sum: anchor.map_or(0.0, |(a, d)| (d - (position - a).length()).abs()),
            n: usize::from(anchor.is_some()),
        }
    }

    /// A neighbour at `p` with desired distance `d`.
    #[inline]
    pub fn add(&mut self, p: DVec3, d: f64) {
        self.sum += (d - (self.position - p).length()).abs();
        self.n += 1;
    }

    /// φ, or `None` with no term at all.
    #[inline]
    pub fn value(self) -> Option<f64> {
        (self.n > 0).then(|| self.sum / self.n as f64)
    }
}

/// φ of a member that cannot measure its place in a formation of `members` (it hears no one):
/// a full ε_r, as far from its shape as a member can be said to be; nothing for a lone member.
pub fn isolated_phi(members: usize, epsilon_r: f64) -> f64 {
    if members > 1 { epsilon_r } else { 0.0 }
}

/// One phase's figures.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PhaseMetrics {
    /// Steps run in the phase.
    pub iterations: u64,
    /// `iterations · dt`, seconds.
    pub sim_time_s: f64,
    /// Per member of the scenario, map units.
    pub path_length: Vec<f64>,
}

/// The flight phase's figures.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FlightMetrics {
    /// Steps run in flight.
    pub iterations: u64,
    /// `iterations · dt`, seconds.
    pub sim_time_s: f64,
    /// Per member of the scenario, map units.
    pub path_length: Vec<f64>,
    /// Flight iterations in which the leader held because E ≥ threshold.
    pub hold_iterations: u64,
}

/// Both phases' figures (the paper's Table 2 rows).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Phases {
    /// Altitude consensus and shape.
    pub gathering: PhaseMetrics,
    /// To the target.
    pub flight: FlightMetrics,
}

/// The formation error's statistics, percent of ε_r (SPEC 6).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FormationErrorMetrics {
    /// Over flight rows outside the recovery windows, percent.
    pub max_flight_pct: f64,
    /// Over all flight rows, percent.
    pub mean_flight_pct: f64,
    /// At the last row, percent.
    pub final_pct: f64,
}

/// `metrics.json`, key for key as in SPEC 6.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Metrics {
    /// The scenario's name.
    pub scenario: String,
    /// "vlt" or "lt".
    pub algorithm: String,
    /// The seed flown.
    pub seed: u64,
    /// Arrived.
    pub success: bool,
    /// Per phase.
    pub phases: Phases,
    /// E's statistics.
    pub formation_error: FormationErrorMetrics,
    /// `null` with fewer than two members.
    pub min_separation: Option<f64>,
    /// `null` without obstacles.
    pub min_obstacle_clearance: Option<f64>,
    /// (row, pair) closer than two body radii plus (row, member, obstacle) closer than one.
    pub collisions: u64,
    /// What happened to each fault.
    pub faults: Vec<FaultReport>,
    /// "straight" or "astar": what the leader followed (the last plan's).
    pub planner: String,
    /// Length of the first plan from the start of flight, map units; `null` without flight.
    pub planned_path_length: Option<f64>,
    /// Time spent planning, all plans together (not deterministic, like `wall_time_s`).
    pub planning_time_s: f64,
    /// Plans made after the first: after re-formations, when blocked, to squeeze or restore.
    pub replans: u64,
    /// Wall time of the run, seconds.
    pub wall_time_s: f64,
}

/// Buffers for [`close_pairs`], reused row to row: the bodies sorted along x at the last row,
/// which the next row's sort starts from (bodies move little: it is nearly sorted already).
#[derive(Clone, Debug, Default)]
pub struct PairScratch {
    order: Vec<u32>,
    /// The bodies `order` holds, ascending.
    of: Vec<usize>,
}

/// The smallest distance between two of `points` and the number of pairs closer than `contact`,
/// exactly. `hint` is a guess at the smallest distance (the last iteration's): every pair within
/// max(hint, contact) is found through a cell grid in linear time, and if one is, the minimum is
/// among them; if none is, a sweep along x (sorted, each point compared only with those less
/// than the current bound further along) finds it.
pub fn close_pairs(points: &[DVec3], contact: f64, hint: f64) -> (f64, u64) {
    let reach = hint.max(contact);
    let grid = (reach.is_finite() && points.len() > GRID_FROM)
        .then(|| CellGrid::build(points.iter().copied().enumerate(), reach));
    let all: Vec<usize> = (0..points.len()).collect();
    close_pairs_among(
        points,
        &all,
        contact,
        hint,
        grid.as_ref(),
        &mut PairScratch::default(),
    )
}

/// [`close_pairs`] over `points[k]` for k in `bodies` (ascending), with a grid of them (any cell
/// size: the answer does not depend on it) when there are more than [`GRID_FROM`].
pub fn close_pairs_among(
    points: &[DVec3],
    bodies: &[usize],
    contact: f64,
    hint: f64,
    grid: Option<&CellGrid>,
    scratch: &mut PairScratch,
) -> (f64, u64) {
    let reach = hint.max(contact);
    if reach.is_finite()
        && bodies.len() > GRID_FROM
        && let Some(grid) = grid
    {
        let (mut closest, mut touching) = (f64::INFINITY, 0u64);
        for &a in bodies {
            let p = points[a];
            grid.near(p, reach, |b| {
                if b > a {
                    let d = (p - points[b]).length();
                    closest = closest.min(d);
                    touching += u64::from(d < contact);
                }
            });
        }
        if closest <= reach {
            return (closest, touching);
        }
    }
    let order = &mut scratch.order;
    if scratch.of != bodies {
        scratch.of.clear();
        scratch.of.extend_from_slice(bodies);
        order.clear();
        order.extend(bodies.iter().map(|&b| b as u32));
    }
    // A total order (ties by member): the result does not depend on where the sort starts.
    order.sort_by(|&a, &b| {
        let (a, b) = (a as usize, b as usize);
        points[a].x.total_cmp(&points[b].x).then(a.cmp(&b))
    });
    let (mut closest, mut touching) = (f64::INFINITY, 0u64);
    for (k, &a) in order.iter().enumerate() {
        let a = points[a as usize];
        for &b in &order[k + 1..] {
            let b = points[b as usize];
            let dx = b.x - a.x;
            if dx > closest.max(contact) {
                break;
            }
            let d = (a - b).length();
            closest = closest.min(d);
            touching += u64::from(d < contact);
        }
    }
    (closest, touching)
}

fn phase_index(p: Phase) -> usize {
    match p {
        Phase::Gathering => 0,
        Phase::Flight => 1,
    }
}

/// Running totals over rows (SPEC 6 definitions).
#[derive(Clone, Debug)]
pub struct MetricsAccumulator {
    uav_radius: f64,
    /// The last row's positions and statuses (empty before the first row).
    previous: (Vec<DVec3>, Vec<Status>),
    iterations: [u64; 2],
    path: [Vec<f64>; 2],
    min_separation: f64,
    /// 1.5 × the last row's smallest separation: the search radius of the next.
    last_closest: f64,
    /// The last row's smallest obstacle clearance, and the obstacle index sized for it.
    last_clearance: f64,
    obstacle_index: Option<ObstacleIndex>,
    min_clearance: f64,
    collisions: u64,
    error_max: f64,
    error_sum: f64,
    error_rows: u64,
    error_final: f64,
    bodies: Vec<usize>,
    /// The obstacles a row's few bodies test.
    candidates: Vec<usize>,
    /// The most a body moves from one row to the next, if known.
    step_bound: Option<f64>,
    pairs: PairScratch,
}

/// Up to this many obstacles a row's clearance tests every body against every obstacle.
const FEW_OBSTACLES: usize = 16;

/// The least body–obstacle clearance and the contacts among the pairs tested.
struct Tally {
    contact: f64,
    least: f64,
    hits: u64,
}

impl Tally {
    fn new(contact: f64) -> Tally {
        Tally {
            contact,
            least: f64::INFINITY,
            hits: 0,
        }
    }

    #[inline]
    fn add(&mut self, o: &Obstacle, p: DVec3) {
        let c = o.signed_distance(p);
        self.least = self.least.min(c);
        self.hits += u64::from(c < self.contact);
    }
}

impl MetricsAccumulator {
    /// Totals for a swarm of `count`, contacts counted at `uav_radius`.
    pub fn new(count: usize, uav_radius: f64) -> Self {
        MetricsAccumulator {
            uav_radius,
            previous: (Vec::with_capacity(count), Vec::with_capacity(count)),
            iterations: [0; 2],
            path: [vec![0.0; count], vec![0.0; count]],
            min_separation: f64::INFINITY,
            last_closest: f64::INFINITY,
            last_clearance: f64::INFINITY,
            obstacle_index: None,
            min_clearance: f64::INFINITY,
            collisions: 0,
            error_max: 0.0,
            error_sum: 0.0,
            error_rows: 0,
            error_final: 0.0,
            bodies: Vec::with_capacity(count),
            candidates: Vec::new(),
            step_bound: None,
            pairs: PairScratch::default(),
        }
    }

    /// Bodies move at most `d` from one row to the next (it only makes the search for the
    /// closest obstacle cheaper; every figure stays exact).
    pub fn moving_at_most(mut self, d: f64) -> Self {
        self.step_bound = Some(d);
        self
    }

    /// Takes in the next row. `grid`, when given, holds exactly the row's physical bodies by
    /// cell (any cell size): the closest pair is searched through it instead of a grid of its
    /// own.
    pub fn observe(&mut self, row: &Row, obstacles: &[Obstacle], grid: Option<&CellGrid>) {
        let k = phase_index(row.phase);
        let (prev, prev_status) = &mut self.previous;
        if !prev.is_empty() {
            self.iterations[k] += 1;
            for i in 0..prev.len() {
                if prev_status[i] != Status::Crashed {
                    self.path[k][i] += (row.positions[i] - prev[i]).length();
                }
            }
        }
        self.bodies.clear();
        self.bodies
            .extend((0..row.status.len()).filter(|&i| row.status[i].is_physical()));
        let contact = 2.0 * self.uav_radius;
        let reach = self.last_closest.max(contact);
        let own;
        let grid = match grid {
            // A grid of far larger cells than the reach would make every query a crowd.
            Some(g) if reach <= 2.0 * g.cell_size() => Some(g),
            _ if reach.is_finite() && self.bodies.len() > GRID_FROM => {
                let points = self.bodies.iter().map(|&b| (b, row.positions[b]));
                own = CellGrid::build(points, reach);
                Some(&own)
            }
            _ => None,
        };
        let (closest, touching) = close_pairs_among(
            row.positions,
            &self.bodies,
            contact,
            self.last_closest,
            grid,
            &mut self.pairs,
        );
        self.last_closest = 1.5 * closest;
        self.min_separation = self.min_separation.min(closest);
        self.collisions += touching;
        let (clearance, hits) = self.clearances(row.positions, obstacles);
        self.min_clearance = self.min_clearance.min(clearance);
        self.collisions += hits;
        if row.phase == Phase::Flight && row.iteration > 0 {
            let pct = 100.0 * row.formation_error;
            self.error_sum += pct;
            self.error_rows += 1;
            if !row.in_recovery {
                self.error_max = self.error_max.max(pct);
            }
        }
        self.error_final = 100.0 * row.formation_error;
        let (prev, prev_status) = &mut self.previous;
        prev.clear();
        prev.extend_from_slice(row.positions);
        prev_status.clear();
        prev_status.extend_from_slice(row.status);
    }

    /// The last row taken in: positions and statuses.
    pub fn last_row(&self) -> (&[DVec3], &[Status]) {
        (&self.previous.0, &self.previous.1)
    }

    /// The smallest body–obstacle clearance of a row and the body–obstacle contacts, exactly.
    /// Few obstacles are all tested. Among many, bodies test only those near: out to a reach of
    /// about twice the last row's clearance (16 body radii at first), those within reach of the
    /// box round all the bodies when they are few, else those a cell index lists near each one;
    /// when nothing is found within the reach, it grows fourfold, and after eight tries every
    /// pair is tested.
    fn clearances(&mut self, positions: &[DVec3], obstacles: &[Obstacle]) -> (f64, u64) {
        if obstacles.is_empty() {
            return (f64::INFINITY, 0);
        }
        let contact = self.uav_radius;
        let mut tally = Tally::new(contact);
        if obstacles.len() <= FEW_OBSTACLES {
            for &b in &self.bodies {
                for o in obstacles {
                    tally.add(o, positions[b]);
                }
            }
            return (tally.least, tally.hits);
        }
        let mut want = match (self.last_clearance.is_finite(), self.step_bound) {
            // No body moved further: the nearest pair is within the last clearance plus that.
            (true, Some(d)) => (self.last_clearance + d).max(contact),
            (true, None) => (1.5 * self.last_clearance).max(contact),
            (false, _) => 16.0 * contact,
        };
        // A few bodies test the obstacles within reach of all of them (of their x–y box): an
        // index fine enough to tell them apart would be rebuilt at every change of the reach.
        let few = self.bodies.len() <= GRID_FROM;
        let (mut lo, mut hi) = (DVec2::INFINITY, DVec2::NEG_INFINITY);
        for &b in self.bodies.iter().filter(|_| few) {
            lo = lo.min(positions[b].truncate());
            hi = hi.max(positions[b].truncate());
        }
        for _ in 0..8 {
            let mut tally = Tally::new(contact);
            let reach = if few {
                let reach = want;
                let within = |o: &Obstacle| {
                    let (a, b) = o.bounds_xy();
                    (a - hi).max(lo - b).max(DVec2::ZERO).length() <= reach
                };
                self.candidates.clear();
                self.candidates
                    .extend((0..obstacles.len()).filter(|&k| within(&obstacles[k])));
                for &b in &self.bodies {
                    for &k in &self.candidates {
                        tally.add(&obstacles[k], positions[b]);
                    }
                }
                reach
            } else {
                match &mut self.obstacle_index {
                    Some(x) if x.reach() >= want && x.reach() <= 4.0 * want => {}
                    Some(x) => x.rebuild(obstacles, 2.0 * want),
                    None => self.obstacle_index = Some(ObstacleIndex::build(obstacles, 2.0 * want)),
                }
                let index = self.obstacle_index.as_ref().expect("built above");
                for &b in &self.bodies {
                    let p = positions[b];
                    for &k in index.near(p) {
                        tally.add(&obstacles[k as usize], p);
                    }
                }
                index.reach()
            };
            // Every pair within the reach was tested: the least of them is the least of all.
            if tally.least <= reach {
                self.last_clearance = tally.least.max(0.0);
                return (tally.least, tally.hits);
            }
            want = 4.0 * reach;
        }
        let mut tally = Tally::new(contact);
        for &b in &self.bodies {
            for o in obstacles {
                tally.add(o, positions[b]);
            }
        }
        self.last_clearance = tally.least.max(0.0);
        (tally.least, tally.hits)
    }

    /// Contacts so far.
    pub fn collisions(&self) -> u64 {
        self.collisions
    }

    /// The phases' figures so far.
    pub fn phases(&self, dt: f64, hold_iterations: u64) -> Phases {
        Phases {
            gathering: PhaseMetrics {
                iterations: self.iterations[0],
                sim_time_s: self.iterations[0] as f64 * dt,
                path_length: self.path[0].clone(),
            },
            flight: FlightMetrics {
                iterations: self.iterations[1],
                sim_time_s: self.iterations[1] as f64 * dt,
                path_length: self.path[1].clone(),
                hold_iterations,
            },
        }
    }

    /// E's statistics so far.
    pub fn formation_error(&self) -> FormationErrorMetrics {
        FormationErrorMetrics {
            max_flight_pct: self.error_max,
            mean_flight_pct: if self.error_rows == 0 {
                0.0
            } else {
                self.error_sum / self.error_rows as f64
            },
            final_pct: self.error_final,
        }
    }

    /// The smallest separation so far (`None` with fewer than two bodies).
    pub fn min_separation(&self) -> Option<f64> {
        self.min_separation
            .is_finite()
            .then_some(self.min_separation)
    }

    /// The smallest obstacle clearance so far (`None` without obstacles).
    pub fn min_obstacle_clearance(&self) -> Option<f64> {
        self.min_clearance.is_finite().then_some(self.min_clearance)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec2;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn phi_is_zero_in_shape_and_measures_distance_errors() {
        let a = DVec2::new(1.0, 0.0);
        let b = DVec2::new(-1.0, 0.0);
        let d = (a - b).length();
        let anchor = Some((DVec3::ZERO, a.length()));
        let exact = phi(a.extend(0.0), anchor, [(b.extend(0.0), d)]);
        assert_eq!(exact, Some(0.0));
        assert_eq!(
            phi(a.extend(0.0), None, []),
            None,
            "nothing to measure against"
        );
        // Member at 1.3 from the anchor and 2.3 from b: errors 0.3 and 0.3.
        let off = phi(DVec3::new(1.3, 0.0, 0.0), anchor, [(b.extend(0.0), d)]).unwrap();
        assert!((off - 0.3).abs() < 1e-12);
    }

    #[test]
    fn close_pairs_match_brute_force() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut rnd = || rng.random_range(0.0..1.0);
        for n in [0, 1, 2, 10, 300, 2000] {
            let points: Vec<DVec3> = (0..n)
                .map(|_| DVec3::new(rnd() * 30.0, rnd() * 30.0, rnd() * 2.0))
                .collect();
            let (mut closest, mut touching) = (f64::INFINITY, 0);
            for a in 0..n {
                for b in a + 1..n {
                    let d = (points[a] - points[b]).length();
                    closest = closest.min(d);
                    touching += u64::from(d < 1.2);
                }
            }
            for hint in [f64::INFINITY, 0.01, 0.5, 3.0] {
                let got = close_pairs(&points, 1.2, hint);
                assert_eq!(got, (closest, touching), "n {n} hint {hint}");
            }
        }
    }

    #[test]
    fn clearance_and_contacts_match_brute_force_near_and_far() {
        let mut rng = ChaCha8Rng::seed_from_u64(21);
        let mut rnd = || rng.random_range(0.0..1.0);
        let obstacles: Vec<Obstacle> = (0..40)
            .map(|_| Obstacle::Cylinder {
                base: DVec2::new(rnd() * 100.0, rnd() * 100.0),
                radius: 0.2 + rnd(),
                height: 10.0,
            })
            .collect();
        let mut acc = MetricsAccumulator::new(200, 0.1);
        // Rows drifting from inside the field to 5,000 units away, then jumping back in.
        for (row, shift) in [0.0, 0.3, 40.0, 5000.0, 0.1].into_iter().enumerate() {
            let bodies: Vec<DVec3> = (0..200)
                .map(|_| DVec3::new(rnd() * 100.0 + shift, rnd() * 100.0, rnd() * 6.0))
                .collect();
            let (mut least, mut hits) = (f64::INFINITY, 0);
            for p in &bodies {
                for o in &obstacles {
                    least = least.min(o.signed_distance(*p));
                    hits += u64::from(o.signed_distance(*p) < 0.1);
                }
            }
            acc.bodies = (0..bodies.len()).collect();
            assert_eq!(
                acc.clearances(&bodies, &obstacles),
                (least, hits),
                "row {row}"
            );
        }
    }

    #[test]
    fn accumulator_follows_the_spec_definitions() {
        use crate::record::Frame;
        let frame = |iteration, phase, xs: [f64; 2], status: [Status; 2]| Frame {
            iteration,
            phase,
            positions: xs.iter().map(|x| DVec3::new(*x, 0.0, 5.0)).collect(),
            status: status.to_vec(),
            virtual_leader: None,
            formation_error: 0.01 * iteration as f64,
            in_recovery: iteration == 3,
        };
        use Status::*;
        let wall = [Obstacle::Box {
            min: DVec3::new(2.0, -1.0, 0.0),
            max: DVec3::new(3.0, 1.0, 9.0),
        }];
        let mut acc = MetricsAccumulator::new(2, 0.1);
        acc.observe(
            &frame(0, Phase::Gathering, [0.0, 1.0], [Active, Active]).row(),
            &wall,
            None,
        );
        acc.observe(
            &frame(1, Phase::Gathering, [0.5, 1.0], [Active, Active]).row(),
            &wall,
            None,
        );
        acc.observe(
            &frame(2, Phase::Flight, [0.6, 1.95], [Active, Active]).row(),
            &wall,
            None,
        );
        acc.observe(
            &frame(3, Phase::Flight, [0.6, 1.95], [Crashed, Active]).row(),
            &wall,
            None,
        );
        acc.observe(
            &frame(4, Phase::Flight, [0.6, 1.95], [Crashed, Active]).row(),
            &wall,
            None,
        );
        let p = acc.phases(0.1, 0);
        assert_eq!(p.gathering.iterations, 1);
        assert_eq!(p.flight.iterations, 3);
        assert!((p.gathering.path_length[0] - 0.5).abs() < 1e-12);
        assert!((p.flight.path_length[1] - 0.95).abs() < 1e-12);
        // Member 1 is 0.05 from the wall in rows 2, 3 and 4: three collisions.
        assert_eq!(acc.collisions(), 3);
        assert!((acc.min_obstacle_clearance().unwrap() - 0.05).abs() < 1e-12);
        // The closest pair is row 1's 0.5; rows with a crashed member have no pair at all.
        assert!((acc.min_separation().unwrap() - 0.5).abs() < 1e-12);
        let e = acc.formation_error();
        assert!(
            (e.max_flight_pct - 4.0).abs() < 1e-12,
            "row 3 is in a recovery window"
        );
        assert!((e.mean_flight_pct - 3.0).abs() < 1e-12);
        assert!((e.final_pct - 4.0).abs() < 1e-12);
    }
}
