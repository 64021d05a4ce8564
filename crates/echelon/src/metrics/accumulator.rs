//! The metrics of `metrics.json` accumulated online, row by row (SPEC 6).

use glam::{DVec2, DVec3};

use super::pairs::{PairScratch, close_pairs_among};
use super::{FlightMetrics, FormationErrorMetrics, PhaseMetrics, Phases};
use crate::record::{Phase, Row};
use crate::spatial::{CellGrid, GRID_FROM, ObstacleIndex, merged};
use crate::world::{Obstacle, Status};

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
    bodies: Vec<u32>,
    /// The obstacles a row's few bodies test.
    candidates: Vec<usize>,
    /// The most a body moves from one row to the next, if known.
    step_bound: Option<f64>,
    pairs: PairScratch,
}

/// Up to this many obstacles a row's clearance tests every body against every obstacle.
const FEW_OBSTACLES: usize = 16;

/// The least body–obstacle clearance and the contacts among the pairs tested.
#[derive(Clone, Copy)]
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

    /// Both tallies' pairs in one.
    fn merge(a: Tally, b: Tally) -> Tally {
        Tally {
            contact: a.contact,
            least: a.least.min(b.least),
            hits: a.hits + b.hits,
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
            .extend((0..row.status.len() as u32).filter(|&i| row.status[i as usize].is_physical()));
        let contact = 2.0 * self.uav_radius;
        let reach = self.last_closest.max(contact);
        let own;
        let grid = match grid {
            // A grid of far larger cells than the reach would make every query a crowd.
            Some(g) if reach <= 2.0 * g.cell_size() => Some(g),
            _ if reach.is_finite() && self.bodies.len() > GRID_FROM => {
                let points = (self.bodies.iter()).map(|&b| (b as usize, row.positions[b as usize]));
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
                    tally.add(o, positions[b as usize]);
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
        for &b in &self.bodies {
            lo = lo.min(positions[b as usize].truncate());
            hi = hi.max(positions[b as usize].truncate());
        }
        if !few && let Some(found) = self.clear_of_the_field(positions, obstacles, (lo, hi)) {
            return found;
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
                        tally.add(&obstacles[k], positions[b as usize]);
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
                let near = |some: &[u32]| {
                    let mut tally = Tally::new(contact);
                    for &b in some {
                        let p = positions[b as usize];
                        for &k in index.near(p) {
                            tally.add(&obstacles[k as usize], p);
                        }
                    }
                    tally
                };
                // A minimum and a count: the same in any order, so on any number of threads.
                tally = merged(&self.bodies, || Tally::new(contact), near, Tally::merge);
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
                tally.add(o, positions[b as usize]);
            }
        }
        self.last_clearance = tally.least.max(0.0);
        (tally.least, tally.hits)
    }

    /// A swarm clear of an obstacle field (flown past it, or not there yet): the reach that
    /// finds its nearest obstacle spans most of the field, and the index would list nearly
    /// every obstacle for every body. Each obstacle's x–y box is at least as far from every body
    /// as from the bodies' box; the obstacle with the least such bound gives an upper bound of
    /// the clearance, and only the obstacles bounded within it (or within contact) can hold the
    /// least clearance or a contact. `None` when the swarm is in the field: an obstacle's box
    /// meets the bodies' box, or more than a few obstacles are bounded within reach.
    fn clear_of_the_field(
        &mut self,
        positions: &[DVec3],
        obstacles: &[Obstacle],
        (lo, hi): (DVec2, DVec2),
    ) -> Option<(f64, u64)> {
        let bound = |o: &Obstacle| {
            let (a, b) = o.bounds_xy();
            (a - hi).max(lo - b).max(DVec2::ZERO).length()
        };
        let (nearest, least) = obstacles
            .iter()
            .enumerate()
            .map(|(k, o)| (k, bound(o)))
            .min_by(|a, b| a.1.total_cmp(&b.1))?;
        // An obstacle's box meets the bodies' box: the swarm is in the field.
        if least <= 0.0 {
            return None;
        }
        let upper = (self.bodies.iter())
            .map(|&b| obstacles[nearest].signed_distance(positions[b as usize]))
            .fold(f64::INFINITY, f64::min)
            .max(self.uav_radius);
        self.candidates.clear();
        for (k, o) in obstacles.iter().enumerate() {
            if bound(o) <= upper {
                if self.candidates.len() == FEW_OBSTACLES {
                    return None;
                }
                self.candidates.push(k);
            }
        }
        let mut tally = Tally::new(self.uav_radius);
        for &b in &self.bodies {
            for &k in &self.candidates {
                tally.add(&obstacles[k], positions[b as usize]);
            }
        }
        self.last_clearance = tally.least.max(0.0);
        Some((tally.least, tally.hits))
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

    /// A flight row taken in as inside a recovery window, with E `pct` percent, is outside.
    pub fn outside_recovery(&mut self, pct: f64) {
        self.error_max = self.error_max.max(pct);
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
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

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
        // 5,000 bodies: the search runs in parallel.
        for n in [200, 5000] {
            let mut acc = MetricsAccumulator::new(n, 0.1);
            // Rows drifting from inside the field to 5,000 units away, jumping back in, then
            // just past the field (the bodies' box clear of it) and far past it.
            let shifts = [0.0, 0.3, 40.0, 5000.0, 0.1, 101.0, 130.0, 400.0];
            for (row, shift) in shifts.into_iter().enumerate() {
                let bodies: Vec<DVec3> = (0..n)
                    .map(|_| DVec3::new(rnd() * 100.0 + shift, rnd() * 100.0, rnd() * 6.0))
                    .collect();
                let (mut least, mut hits) = (f64::INFINITY, 0);
                for p in &bodies {
                    for o in &obstacles {
                        least = least.min(o.signed_distance(*p));
                        hits += u64::from(o.signed_distance(*p) < 0.1);
                    }
                }
                acc.bodies = (0..bodies.len() as u32).collect();
                assert_eq!(
                    acc.clearances(&bodies, &obstacles),
                    (least, hits),
                    "{n} bodies, row {row}"
                );
            }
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
