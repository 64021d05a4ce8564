//! The metrics of `metrics.json` accumulated online, row by row (SPEC 6).

use glam::DVec3;

use super::clearance::Clearance;
use super::pairs::{PairScratch, close_pairs_among};
use super::{FlightMetrics, FormationErrorMetrics, PhaseMetrics, Phases};
use crate::distances::Distances;
use crate::record::{Phase, Row};
use crate::spatial::{CellGrid, GRID_FROM};
use crate::world::{Obstacle, Status};

fn phase_index(p: Phase) -> usize {
    match p {
        Phase::Gathering => 0,
        Phase::Flight => 1,
    }
}

/// What a row's bodies are indexed by, for its closest pair.
#[derive(Clone, Copy, Debug)]
pub enum BodyIndex<'a> {
    /// The physical bodies by cell (a large swarm).
    Cells(&'a CellGrid),
    /// Every pair's distance at the row's positions (a small swarm).
    Pairs(&'a Distances),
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
    /// The search for the least obstacle clearance.
    clearance: Clearance,
    min_clearance: f64,
    collisions: u64,
    error_max: Option<f64>,
    error_sum: f64,
    error_rows: u64,
    error_final: f64,
    bodies: Vec<u32>,
    pairs: PairScratch,
    /// Floors under the closest pair and the obstacle clearance of the rows since each was
    /// last searched: a row whose floor is above the least so far (and above contact) can
    /// neither lower it nor touch, and is not searched.
    pair_floor: Floor,
    clearance_floor: Floor,
    /// Rows whose closest pair, and whose clearance, were searched.
    searched: [u64; 2],
}

/// A lower bound on a row's least distance (between two bodies, or from a body to an
/// obstacle), carried from the last row that found it: since then the distance fell by at most
/// `drift` (the sum over the rows of each row's bound: both distances are 1-Lipschitz in each
/// body's position).
#[derive(Clone, Copy, Debug)]
struct Floor {
    /// The least distance of the row that found it (−∞ until one did).
    at: f64,
    drift: f64,
}

impl Floor {
    const UNKNOWN: Floor = Floor {
        at: f64::NEG_INFINITY,
        drift: 0.0,
    };

    fn found(at: f64) -> Floor {
        Floor { at, drift: 0.0 }
    }

    /// Whether every distance now is above `least`; always, when the row that found it had
    /// none (no pair, no obstacle: none since either). The margin covers the rounding of the
    /// distances and of the drift's sum many times over.
    fn above(self, least: f64) -> bool {
        let floor = self.at * (1.0 - 1e-9) - self.drift * (1.0 + 1e-9) - 1e-6;
        floor > least || self.at == f64::INFINITY
    }

    /// An upper bound on the least distance now.
    fn ceiling(self) -> f64 {
        self.at + self.drift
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
            clearance: Clearance::new(uav_radius),
            min_clearance: f64::INFINITY,
            collisions: 0,
            error_max: None,
            error_sum: 0.0,
            error_rows: 0,
            error_final: 0.0,
            bodies: Vec::with_capacity(count),
            pairs: PairScratch::default(),
            pair_floor: Floor::UNKNOWN,
            clearance_floor: Floor::UNKNOWN,
            searched: [0; 2],
        }
    }

    /// The obstacles given to [`MetricsAccumulator::observe`] are not those of the last row
    /// (a timed plan's entry changed the world): its clearance is searched again.
    pub fn world_changed(&mut self) {
        self.clearance_floor = Floor::UNKNOWN;
    }

    /// Bodies move at most `d` from one row to the next (it only makes the search for the
    /// closest obstacle cheaper; every figure stays exact).
    pub fn moving_at_most(mut self, d: f64) -> Self {
        self.clearance.step_bound = Some(d);
        self
    }

    /// Takes in the next row. `index`, when given, holds the row's physical bodies by cell (any
    /// cell size), or every pair's distance at the row's positions: the closest pair is found
    /// through it instead of a grid or a sweep of its own. `obstacles` are the last row's
    /// unless [`MetricsAccumulator::world_changed`] says otherwise.
    pub fn observe(&mut self, row: &Row, obstacles: &[Obstacle], index: Option<BodyIndex>) {
        let k = phase_index(row.phase);
        let (prev, prev_status) = &mut self.previous;
        // The largest step of a body since the last row, and the largest step relative to
        // one body's (a formation flying as one moves its pairs apart by far less than it
        // moves); a body back from a crash (or a row of another length) has no bound.
        let (mut step, mut relative) = (0.0f64, 0.0f64);
        let mut unbounded = prev.len() != row.positions.len();
        if !prev.is_empty() {
            self.iterations[k] += 1;
            let moved = |i: usize| row.positions[i] - prev[i];
            let first = (0..prev.len()).find(|&i| prev_status[i] != Status::Crashed);
            let reference = first.map_or(DVec3::ZERO, moved);
            for (i, &was) in prev_status.iter().enumerate() {
                if was != Status::Crashed {
                    let delta = moved(i);
                    let d = delta.length();
                    self.path[k][i] += d;
                    step = step.max(d);
                    relative = relative.max((delta - reference).length_squared());
                    unbounded |= d.is_nan();
                } else {
                    unbounded |= row.status[i].is_physical();
                }
            }
        }
        // A pair's distance changes by at most the two bodies' steps, or their steps relative
        // to any one vector; a body's clearance by at most its step.
        self.pair_floor.drift += 2.0 * step.min(relative.sqrt());
        self.clearance_floor.drift += step;
        if unbounded {
            self.pair_floor = Floor::UNKNOWN;
            self.clearance_floor = Floor::UNKNOWN;
        }
        self.bodies.clear();
        self.bodies
            .extend((0..row.status.len() as u32).filter(|&i| row.status[i as usize].is_physical()));
        let contact = 2.0 * self.uav_radius;
        if self.pair_floor.above(self.min_separation.max(contact)) {
            self.last_closest = 1.5 * self.pair_floor.ceiling();
        } else {
            let (closest, touching) = self.closest_pair(row.positions, index);
            self.searched[0] += 1;
            self.pair_floor = Floor::found(closest);
            self.last_closest = 1.5 * closest;
            self.min_separation = self.min_separation.min(closest);
            self.collisions += touching;
        }
        if self
            .clearance_floor
            .above(self.min_clearance.max(self.uav_radius))
        {
            if self.clearance.last.is_finite() {
                self.clearance.last = self.clearance_floor.ceiling().max(0.0);
            }
        } else {
            let (clearance, hits) = (self.clearance).least(row.positions, &self.bodies, obstacles);
            self.searched[1] += 1;
            self.clearance_floor = Floor::found(clearance);
            self.min_clearance = self.min_clearance.min(clearance);
            self.collisions += hits;
        }
        if row.phase == Phase::Flight && row.iteration > 0 {
            let pct = 100.0 * row.formation_error;
            self.error_sum += pct;
            self.error_rows += 1;
            if !row.in_recovery {
                self.outside_recovery(pct);
            }
        }
        self.error_final = 100.0 * row.formation_error;
        let (prev, prev_status) = &mut self.previous;
        prev.clear();
        prev.extend_from_slice(row.positions);
        prev_status.clear();
        prev_status.extend_from_slice(row.status);
    }

    /// The closest pair among the row's bodies and the pairs in contact, exactly.
    fn closest_pair(&mut self, positions: &[DVec3], index: Option<BodyIndex>) -> (f64, u64) {
        let contact = 2.0 * self.uav_radius;
        let grid = match index {
            Some(BodyIndex::Pairs(pairs)) if pairs.len() == positions.len() => {
                return pairs.close_pairs_among(&self.bodies, contact);
            }
            Some(BodyIndex::Cells(grid)) => Some(grid),
            _ => None,
        };
        let reach = self.last_closest.max(contact);
        let own;
        let grid = match grid {
            // A grid of far larger cells than the reach would make every query a crowd.
            Some(g) if reach <= 2.0 * g.cell_size() => Some(g),
            _ if reach.is_finite() && self.bodies.len() > GRID_FROM => {
                let points = (self.bodies.iter()).map(|&b| (b as usize, positions[b as usize]));
                own = CellGrid::build(points, reach);
                Some(&own)
            }
            _ => None,
        };
        let (bodies, last) = (&self.bodies, self.last_closest);
        close_pairs_among(positions, bodies, contact, last, grid, &mut self.pairs)
    }

    /// How many rows had their closest pair, and their obstacle clearance, searched; the
    /// others were bounded away from the least so far and from contact.
    pub fn searched_rows(&self) -> [u64; 2] {
        self.searched
    }

    /// The last row taken in: positions and statuses.
    pub fn last_row(&self) -> (&[DVec3], &[Status]) {
        (&self.previous.0, &self.previous.1)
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
        self.error_max = Some(self.error_max.map_or(pct, |m| m.max(pct)));
    }

    /// E's statistics so far.
    pub fn formation_error(&self) -> FormationErrorMetrics {
        FormationErrorMetrics {
            max_flight_pct: self.error_max,
            mean_flight_pct: (self.error_rows > 0).then(|| self.error_sum / self.error_rows as f64),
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

    /// A flight row of `positions` and `status`, in shape, outside any recovery window.
    fn flight(iteration: u64, positions: Vec<DVec3>, status: Vec<Status>) -> crate::record::Frame {
        crate::record::Frame {
            iteration,
            phase: Phase::Flight,
            positions,
            status,
            virtual_leader: None,
            formation_error: 0.0,
            in_recovery: false,
        }
    }

    #[test]
    fn bounded_rows_give_the_brute_force_minima_and_contacts() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let n = 12;
        let column = |x: f64| Obstacle::Cylinder {
            base: DVec2::new(x, -2.0),
            radius: 0.5,
            height: 10.0,
        };
        let mut positions: Vec<DVec3> = (0..n)
            .map(|k| DVec3::new(-8.0 + 0.9 * k as f64, 3.0 * (k % 3) as f64, 5.0))
            .collect();
        let mut status = vec![Status::Active; n];
        let mut world = vec![column(0.0), column(6.0)];
        let mut acc = MetricsAccumulator::new(n, 0.1);
        // The same rows with every pair's distance given.
        let (mut indexed, mut table) = (acc.clone(), crate::distances::Distances::default());
        let (mut least_pair, mut least_clear, mut contacts) = (f64::INFINITY, f64::INFINITY, 0);
        for t in 0..600u64 {
            // Small steps towards +x, now and then a member that jumps next to another and
            // back, a crash, a member back from one, or a column that appears in the way.
            for p in positions.iter_mut() {
                p.x += 0.01 + rng.random_range(-0.002..0.002);
                p.y += rng.random_range(-0.002..0.002);
            }
            match t % 97 {
                13 => positions[3] = positions[4] + DVec3::new(0.15, 0.0, 0.0),
                14 => positions[3] = positions[4] - DVec3::new(0.9, 0.0, 0.0),
                40 => status[7] = Status::Crashed,
                71 => {
                    status[7] = Status::Active;
                    positions[7] = positions[8] + DVec3::new(0.0, 0.1, 0.0);
                }
                72 => positions[7] = positions[8] - DVec3::new(0.9, 0.0, 0.0),
                90 => {
                    // Just behind member 0: in contact, then left behind.
                    world.push(Obstacle::Cylinder {
                        base: DVec2::new(positions[0].x - 0.55, positions[0].y),
                        radius: 0.5,
                        height: 10.0,
                    });
                    acc.world_changed();
                    indexed.world_changed();
                }
                _ => {}
            }
            let bodies: Vec<usize> = (0..n).filter(|&i| status[i].is_physical()).collect();
            for (a, &i) in bodies.iter().enumerate() {
                for o in &world {
                    let c = o.signed_distance(positions[i]);
                    least_clear = f64::min(least_clear, c);
                    contacts += u64::from(c < 0.1);
                }
                for &j in &bodies[a + 1..] {
                    let d = (positions[i] - positions[j]).length();
                    least_pair = f64::min(least_pair, d);
                    contacts += u64::from(d < 0.2);
                }
            }
            acc.observe(
                &flight(t, positions.clone(), status.clone()).row(),
                &world,
                None,
            );
            assert_eq!(acc.min_separation(), Some(least_pair), "row {t}");
            assert_eq!(acc.min_obstacle_clearance(), Some(least_clear), "row {t}");
            assert_eq!(acc.collisions(), contacts, "row {t}");
            table.rebuild(&positions);
            let row = flight(t, positions.clone(), status.clone());
            indexed.observe(&row.row(), &world, Some(BodyIndex::Pairs(&table)));
            assert_eq!(indexed.min_separation(), Some(least_pair), "row {t}");
            assert_eq!(indexed.collisions(), contacts, "row {t}");
        }
        // Most rows were bounded, not searched: the test is of the bounds.
        let [pairs, clearances] = acc.searched_rows();
        assert!(
            pairs < 300 && clearances < 300,
            "searched {pairs} and {clearances}"
        );
        assert!(contacts > 0);
    }

    #[test]
    fn bounds_fall_as_fast_as_a_pair_closes_in_a_moving_swarm_and_a_body_flies_at_a_wall() {
        // A wall along the swarm's way, and one across it that body 3 reaches near the end.
        let wall = [
            Obstacle::Box {
                min: DVec3::new(-1000.0, 50.0, 0.0),
                max: DVec3::new(1000.0, 60.0, 10.0),
            },
            Obstacle::Box {
                min: DVec3::new(120.0, -1000.0, 0.0),
                max: DVec3::new(130.0, 1000.0, 10.0),
            },
        ];
        // The whole swarm flies at 0.3 a row along x (body 0 with nothing else). Bodies 1 and
        // 2 close head-on besides, 0.05 each a row: the pair bound falls by twice the largest
        // step relative to body 0's. Body 3 flies at the wall at 0.05. Bodies 4 and 5 start
        // closer than any other pair, body 6 closer to the wall than any other body, and at
        // row 1 they all leave (the least so far is theirs). The clearance bound falls with
        // the whole step: the wall across the way comes 0.3 a row closer.
        let at = |t: f64| {
            let leave = if t >= 1.0 { 30.0 } else { 0.0 };
            let with = DVec3::new(0.3 * t, 0.0, 0.0);
            [
                DVec3::new(-60.0, 20.0, 5.0),
                DVec3::new(-5.0 + 0.05 * t, 0.0, 5.0),
                DVec3::new(5.0 - 0.05 * t, 0.0, 5.0),
                DVec3::new(40.0, 30.0 + 0.05 * t, 5.0),
                DVec3::new(-40.0 - leave, 10.0, 5.0),
                DVec3::new(-39.0 + leave, 10.0, 5.0),
                DVec3::new(0.0, 48.0 - leave, 5.0),
            ]
            .map(|p| p + with)
            .to_vec()
        };
        let mut acc = MetricsAccumulator::new(7, 0.1);
        let (mut least_pair, mut least_clear) = (f64::INFINITY, f64::INFINITY);
        for t in 0..400u64 {
            let positions = at(t as f64);
            for (a, p) in positions.iter().enumerate() {
                for w in &wall {
                    least_clear = least_clear.min(w.signed_distance(*p));
                }
                for q in &positions[a + 1..] {
                    least_pair = least_pair.min((*p - *q).length());
                }
            }
            let frame = flight(t, positions, vec![Status::Active; 7]);
            acc.observe(&frame.row(), &wall, None);
            assert_eq!(acc.min_separation(), Some(least_pair), "row {t}");
            assert_eq!(acc.min_obstacle_clearance(), Some(least_clear), "row {t}");
        }
        let [pairs, clearances] = acc.searched_rows();
        assert!(
            pairs < 350 && clearances < 350,
            "searched {pairs} and {clearances}"
        );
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
            (e.max_flight_pct.unwrap() - 4.0).abs() < 1e-12,
            "row 3 is in a recovery window"
        );
        assert!((e.mean_flight_pct.unwrap() - 3.0).abs() < 1e-12);
        assert!((e.final_pct - 4.0).abs() < 1e-12);
    }
}
