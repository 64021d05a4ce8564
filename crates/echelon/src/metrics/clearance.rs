//! A row's least body–obstacle clearance and its body–obstacle contacts (SPEC 6), exactly,
//! searched near where the last row's was.

use glam::{DVec2, DVec3};

use crate::spatial::{GRID_FROM, ObstacleIndex, merged};
use crate::world::Obstacle;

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

/// The search's state, kept from row to row.
#[derive(Clone, Debug)]
pub(crate) struct Clearance {
    uav_radius: f64,
    /// The last row's smallest obstacle clearance (or a bound above it), and the obstacle index
    /// sized for it.
    pub last: f64,
    index: Option<ObstacleIndex>,
    /// The obstacles a row's few bodies test.
    candidates: Vec<usize>,
    /// The most a body moves from one row to the next, if known.
    pub step_bound: Option<f64>,
}

impl Clearance {
    /// Contacts closer than `uav_radius`.
    pub(crate) fn new(uav_radius: f64) -> Clearance {
        Clearance {
            uav_radius,
            last: f64::INFINITY,
            index: None,
            candidates: Vec::new(),
            step_bound: None,
        }
    }

    /// The smallest body–obstacle clearance of a row and the body–obstacle contacts, exactly.
    /// Few obstacles are all tested. Among many, bodies test only those near: out to a reach of
    /// about twice the last row's clearance (16 body radii at first), those within reach of the
    /// box round all the bodies when they are few, else those a cell index lists near each one;
    /// when nothing is found within the reach, it grows fourfold, and after eight tries every
    /// pair is tested.
    pub(crate) fn least(
        &mut self,
        positions: &[DVec3],
        bodies: &[u32],
        obstacles: &[Obstacle],
    ) -> (f64, u64) {
        if obstacles.is_empty() {
            return (f64::INFINITY, 0);
        }
        let contact = self.uav_radius;
        let mut tally = Tally::new(contact);
        if obstacles.len() <= FEW_OBSTACLES {
            for &b in bodies {
                for o in obstacles {
                    tally.add(o, positions[b as usize]);
                }
            }
            return (tally.least, tally.hits);
        }
        let mut want = match (self.last.is_finite(), self.step_bound) {
            // No body moved further: the nearest pair is within the last clearance plus that.
            (true, Some(d)) => (self.last + d).max(contact),
            (true, None) => (1.5 * self.last).max(contact),
            (false, _) => 16.0 * contact,
        };
        // A few bodies test the obstacles within reach of all of them (of their x–y box): an
        // index fine enough to tell them apart would be rebuilt at every change of the reach.
        let few = bodies.len() <= GRID_FROM;
        let (mut lo, mut hi) = (DVec2::INFINITY, DVec2::NEG_INFINITY);
        for &b in bodies {
            lo = lo.min(positions[b as usize].truncate());
            hi = hi.max(positions[b as usize].truncate());
        }
        if !few && let Some(found) = self.clear_of_the_field(positions, bodies, obstacles, (lo, hi))
        {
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
                for &b in bodies {
                    for &k in &self.candidates {
                        tally.add(&obstacles[k], positions[b as usize]);
                    }
                }
                reach
            } else {
                match &mut self.index {
                    Some(x) if x.reach() >= want && x.reach() <= 4.0 * want => {}
                    Some(x) => x.rebuild(obstacles, 2.0 * want),
                    None => self.index = Some(ObstacleIndex::build(obstacles, 2.0 * want)),
                }
                let index = self.index.as_ref().expect("built above");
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
                tally = merged(bodies, || Tally::new(contact), near, Tally::merge);
                index.reach()
            };
            // Every pair within the reach was tested: the least of them is the least of all.
            if tally.least <= reach {
                self.last = tally.least.max(0.0);
                return (tally.least, tally.hits);
            }
            want = 4.0 * reach;
        }
        let mut tally = Tally::new(contact);
        for &b in bodies {
            for o in obstacles {
                tally.add(o, positions[b as usize]);
            }
        }
        self.last = tally.least.max(0.0);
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
        bodies: &[u32],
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
        let upper = bodies
            .iter()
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
        for &b in bodies {
            for &k in &self.candidates {
                tally.add(&obstacles[k], positions[b as usize]);
            }
        }
        self.last = tally.least.max(0.0);
        Some((tally.least, tally.hits))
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
            let mut search = Clearance::new(0.1);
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
                let all: Vec<u32> = (0..bodies.len() as u32).collect();
                assert_eq!(
                    search.least(&bodies, &all, &obstacles),
                    (least, hits),
                    "{n} bodies, row {row}"
                );
            }
        }
    }
}
