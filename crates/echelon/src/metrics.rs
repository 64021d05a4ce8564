//! Formation error (SPEC 4.4, Eq. 22) and the run metrics of `metrics.json` (SPEC 6).
//!
//! Metrics are accumulated online, one recorded frame at a time, with exactly the definitions of
//! SPEC 6, so that they equal what anyone recomputes from `trajectory.csv`.

use glam::{DVec2, DVec3};
use serde::Serialize;

use crate::faults::FaultReport;
use crate::formation::Formation;
use crate::mission::Phase;
use crate::mission::{GRID_FROM, PARALLEL_FROM};
use crate::spatial::{CellGrid, ObstacleIndex};
use crate::topology::linked;
use crate::world::{Obstacle, Status};
use rayon::prelude::*;

/// Eq. 22, scalar reading, for one member: the mean of `|d_ij − ‖x_i − x_j‖|` over its
/// neighbours `(position, offset)` and, when there is one, the anchor at offset zero. `None`
/// when there is nothing to measure against (a member that hears no one).
pub fn phi(
    position: DVec3,
    offset: DVec2,
    anchor: Option<DVec3>,
    neighbours: impl IntoIterator<Item = (DVec3, DVec2)>,
) -> Option<f64> {
    let mut sum = anchor.map_or(0.0, |a| (offset.length() - (position - a).length()).abs());
    let mut n = usize::from(anchor.is_some());
    for (p, o) in neighbours {
        sum += ((offset - o).length() - (position - p).length()).abs();
        n += 1;
    }
    (n > 0).then(|| sum / n as f64)
}

/// φ of a member that cannot measure its place in a formation of `members` (it hears no one):
/// a full ε_r, as far from its shape as a member can be said to be; nothing for a lone member.
pub fn isolated_phi(members: usize, epsilon_r: f64) -> f64 {
    if members > 1 { epsilon_r } else { 0.0 }
}

/// The swarm's formation error rate `E = max_i φ_i / ε_r` (SPEC 4.4) from true positions, over
/// the active members of the formation and the virtual leader (when there is one). A member's
/// neighbours N_i are the other active formation members within `comm_range` (all of them with
/// the default infinite range), as in its own view; one with none counts [`isolated_phi`].
pub fn swarm_formation_error(
    formation: &Formation,
    positions: &[DVec3],
    status: &[Status],
    virtual_leader: Option<DVec3>,
    epsilon_r: f64,
    comm_range: f64,
) -> f64 {
    let active: Vec<(usize, DVec2)> = formation
        .members()
        .iter()
        .filter(|&&m| status[m] == Status::Active)
        .filter_map(|&m| Some((m, formation.offset(m)?)))
        .collect();
    let isolated = isolated_phi(active.len(), epsilon_r);
    let linked_to = |i: usize, j: usize| linked((positions[i] - positions[j]).length(), comm_range);
    let phi_of = |&(i, oi): &(usize, DVec2)| {
        let result = if formation.is_sparse() {
            let others = formation
                .neighbours(i)
                .filter(|&j| status[j] == Status::Active && linked_to(i, j))
                .filter_map(|j| Some((positions[j], formation.offset(j)?)));
            phi(positions[i], oi, virtual_leader, others)
        } else {
            // The complete graph: every other active member, from the list at hand.
            let others = active
                .iter()
                .filter(|(j, _)| *j != i && linked_to(i, *j))
                .map(|&(j, oj)| (positions[j], oj));
            phi(positions[i], oi, virtual_leader, others)
        };
        result.unwrap_or(isolated)
    };
    // The maximum is exact in any order: in parallel for a large swarm, the same bits.
    let worst = if active.len() >= PARALLEL_FROM {
        active.par_iter().map(phi_of).reduce(|| 0.0, f64::max)
    } else {
        active.iter().map(phi_of).fold(0.0, f64::max)
    };
    worst / epsilon_r
}

/// One phase's figures.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PhaseMetrics {
    pub iterations: u64,
    pub sim_time_s: f64,
    /// Per member of the scenario, map units.
    pub path_length: Vec<f64>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FlightMetrics {
    pub iterations: u64,
    pub sim_time_s: f64,
    pub path_length: Vec<f64>,
    /// Flight iterations in which the leader held because E ≥ threshold.
    pub hold_iterations: u64,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Phases {
    pub gathering: PhaseMetrics,
    pub flight: FlightMetrics,
}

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
    pub scenario: String,
    pub algorithm: String,
    pub seed: u64,
    pub success: bool,
    pub phases: Phases,
    pub formation_error: FormationErrorMetrics,
    /// `null` with fewer than two members.
    pub min_separation: Option<f64>,
    /// `null` without obstacles.
    pub min_obstacle_clearance: Option<f64>,
    pub collisions: u64,
    pub faults: Vec<FaultReport>,
    /// "straight" or "astar": what the leader followed (the last plan's).
    pub planner: String,
    /// Length of the first plan from the start of flight, map units; `null` without flight.
    pub planned_path_length: Option<f64>,
    /// Time spent planning, all plans together (not deterministic, like `wall_time_s`).
    pub planning_time_s: f64,
    /// Plans made after the first: after re-formations, when blocked, to squeeze or restore.
    pub replans: u64,
    pub wall_time_s: f64,
}

/// One recorded row set: the state after `iteration` steps.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    pub iteration: u64,
    /// The phase step `iteration` ran in (gathering for row 0).
    pub phase: Phase,
    pub positions: Vec<DVec3>,
    pub status: Vec<Status>,
    pub virtual_leader: Option<DVec3>,
    /// E as a fraction, from true positions.
    pub formation_error: f64,
    /// Inside a recovery window (from a fault to its recovery).
    pub in_recovery: bool,
}

/// Running totals over frames (SPEC 6 definitions).
#[derive(Clone, Debug)]
pub struct MetricsAccumulator {
    uav_radius: f64,
    previous: Option<(Vec<DVec3>, Vec<Status>)>,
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
}

/// The smallest distance between two of `points` and the number of pairs closer than `contact`,
/// exactly. `hint` is a guess at the smallest distance (the last iteration's): every pair within
/// max(hint, contact) is found through a cell grid of that size in linear time, and if one is,
/// the minimum is among them; if none is, a sweep along x (sorted, each point compared only with
/// those less than the current bound further along) finds it.
pub fn close_pairs(points: &[DVec3], contact: f64, hint: f64) -> (f64, u64) {
    let reach = hint.max(contact);
    if reach.is_finite() && points.len() > GRID_FROM {
        let grid = CellGrid::build(points.iter().copied().enumerate(), reach);
        let (mut closest, mut touching) = (f64::INFINITY, 0u64);
        for (a, p) in points.iter().enumerate() {
            grid.near(*p, reach, |b| {
                if b > a {
                    let d = (*p - points[b]).length();
                    closest = closest.min(d);
                    touching += u64::from(d < contact);
                }
            });
        }
        if closest <= reach {
            return (closest, touching);
        }
    }
    let mut order: Vec<usize> = (0..points.len()).collect();
    order.sort_by(|&a, &b| points[a].x.total_cmp(&points[b].x).then(a.cmp(&b)));
    let (mut closest, mut touching) = (f64::INFINITY, 0u64);
    for (k, &a) in order.iter().enumerate() {
        for &b in &order[k + 1..] {
            let dx = points[b].x - points[a].x;
            if dx > closest.max(contact) {
                break;
            }
            let d = (points[a] - points[b]).length();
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

impl MetricsAccumulator {
    pub fn new(count: usize, uav_radius: f64) -> Self {
        MetricsAccumulator {
            uav_radius,
            previous: None,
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
        }
    }

    pub fn observe(&mut self, frame: &Frame, obstacles: &[Obstacle]) {
        let k = phase_index(frame.phase);
        if let Some((prev, prev_status)) = &self.previous {
            self.iterations[k] += 1;
            for i in 0..prev.len() {
                if prev_status[i] != Status::Crashed {
                    self.path[k][i] += (frame.positions[i] - prev[i]).length();
                }
            }
        }
        let bodies: Vec<DVec3> = frame
            .positions
            .iter()
            .zip(&frame.status)
            .filter(|(_, s)| s.is_physical())
            .map(|(p, _)| *p)
            .collect();
        let (closest, touching) = close_pairs(&bodies, 2.0 * self.uav_radius, self.last_closest);
        self.last_closest = 1.5 * closest;
        self.min_separation = self.min_separation.min(closest);
        self.collisions += touching;
        let (clearance, hits) = self.clearances(&bodies, obstacles);
        self.min_clearance = self.min_clearance.min(clearance);
        self.collisions += hits;
        if frame.phase == Phase::Flight && frame.iteration > 0 {
            let pct = 100.0 * frame.formation_error;
            self.error_sum += pct;
            self.error_rows += 1;
            if !frame.in_recovery {
                self.error_max = self.error_max.max(pct);
            }
        }
        self.error_final = 100.0 * frame.formation_error;
        self.previous = Some((frame.positions.clone(), frame.status.clone()));
    }

    /// The smallest body–obstacle clearance of a row and the body–obstacle contacts, exactly.
    /// Bodies test only the obstacles an index lists near them, out to a reach of about twice
    /// the last row's clearance (16 body radii at first); when nothing is found within the
    /// reach, it grows fourfold, and after eight tries every pair is tested.
    fn clearances(&mut self, bodies: &[DVec3], obstacles: &[Obstacle]) -> (f64, u64) {
        if obstacles.is_empty() {
            return (f64::INFINITY, 0);
        }
        let contact = self.uav_radius;
        let mut want = if self.last_clearance.is_finite() {
            (1.5 * self.last_clearance).max(contact)
        } else {
            16.0 * contact
        };
        for _ in 0..8 {
            if self
                .obstacle_index
                .as_ref()
                .is_none_or(|x| x.reach() < want || x.reach() > 4.0 * want)
            {
                self.obstacle_index = Some(ObstacleIndex::build(obstacles, 2.0 * want));
            }
            let index = self.obstacle_index.as_ref().expect("built above");
            let (mut least, mut hits) = (f64::INFINITY, 0);
            for p in bodies {
                for &k in index.near(*p) {
                    let c = obstacles[k as usize].signed_distance(*p);
                    least = least.min(c);
                    hits += u64::from(c < contact);
                }
            }
            // Every pair within the reach was tested: the least of them is the least of all.
            if least <= index.reach() {
                self.last_clearance = least.max(0.0);
                return (least, hits);
            }
            want = 4.0 * index.reach();
        }
        let (mut least, mut hits) = (f64::INFINITY, 0);
        for p in bodies {
            for o in obstacles {
                let c = o.signed_distance(*p);
                least = least.min(c);
                hits += u64::from(c < contact);
            }
        }
        self.last_clearance = least.max(0.0);
        (least, hits)
    }

    pub fn collisions(&self) -> u64 {
        self.collisions
    }

    /// The metrics so far; the identity fields and the fault reports come from the mission.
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

    pub fn min_separation(&self) -> Option<f64> {
        self.min_separation
            .is_finite()
            .then_some(self.min_separation)
    }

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
    fn phi_is_zero_in_shape_and_measures_distance_errors() {
        let a = DVec2::new(1.0, 0.0);
        let b = DVec2::new(-1.0, 0.0);
        let exact = phi(a.extend(0.0), a, Some(DVec3::ZERO), [(b.extend(0.0), b)]);
        assert_eq!(exact, Some(0.0));
        assert_eq!(
            phi(a.extend(0.0), a, None, []),
            None,
            "nothing to measure against"
        );
        // Member at 1.3 from the anchor and 2.3 from b: errors 0.3 and 0.3.
        let off = phi(
            DVec3::new(1.3, 0.0, 0.0),
            a,
            Some(DVec3::ZERO),
            [(b.extend(0.0), b)],
        )
        .unwrap();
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
            assert_eq!(
                acc.clearances(&bodies, &obstacles),
                (least, hits),
                "row {row}"
            );
        }
    }

    #[test]
    fn accumulator_follows_the_spec_definitions() {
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
            &frame(0, Phase::Gathering, [0.0, 1.0], [Active, Active]),
            &wall,
        );
        acc.observe(
            &frame(1, Phase::Gathering, [0.5, 1.0], [Active, Active]),
            &wall,
        );
        acc.observe(
            &frame(2, Phase::Flight, [0.6, 1.95], [Active, Active]),
            &wall,
        );
        acc.observe(
            &frame(3, Phase::Flight, [0.6, 1.95], [Crashed, Active]),
            &wall,
        );
        acc.observe(
            &frame(4, Phase::Flight, [0.6, 1.95], [Crashed, Active]),
            &wall,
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
