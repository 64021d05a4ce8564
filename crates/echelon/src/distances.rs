//! Every pair's distance in a small swarm (up to [`GRID_FROM`] bodies), found once a row: what
//! the cell grid is to a large swarm. The record's E, the row's closest pair and the next
//! step's sensing all measure the same pairs at the same positions; each pair's distance is
//! computed once, `‖x_i − x_j‖`, the same bits either way round (negating a difference is
//! exact).

use glam::DVec3;

use crate::spatial::GRID_FROM;

/// `‖x_i − x_j‖` for every pair of a swarm's positions, as of the last [`Distances::rebuild`].
#[derive(Clone, Debug, Default)]
pub struct Distances {
    n: usize,
    /// Row-major n × n (zero on the diagonal).
    d: Vec<f64>,
}

impl Distances {
    /// The pairs of `positions` (none beyond [`GRID_FROM`] of them: the grid indexes those).
    /// Every pair is measured, crashed bodies' too: testing each pair first costs more than
    /// the square roots it saves.
    pub fn rebuild(&mut self, positions: &[DVec3]) {
        let n = positions.len();
        self.n = 0;
        if n == 0 || n > GRID_FROM {
            self.d.clear();
            return;
        }
        self.n = n;
        self.d.resize(n * n, 0.0);
        // Each row whole, the pairs both ways round (the same bits, and a loop with no index to
        // check): cheaper than a triangle mirrored.
        for (row, &a) in self.d.chunks_exact_mut(n).zip(positions) {
            for (d, &b) in row.iter_mut().zip(positions) {
                *d = (a - b).length();
            }
        }
    }

    /// Member i's distance to every member, by member; empty if the swarm is not indexed.
    #[inline]
    pub fn row(&self, i: usize) -> &[f64] {
        if i < self.n {
            &self.d[i * self.n..(i + 1) * self.n]
        } else {
            &[]
        }
    }

    /// How many positions are indexed (0: none, or a large swarm).
    pub fn len(&self) -> usize {
        self.n
    }

    /// Whether no position is indexed.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// The smallest distance between two of `bodies` (ascending members) and the number of
    /// pairs closer than `contact`: [`crate::metrics::close_pairs`] from the table.
    pub fn close_pairs_among(&self, bodies: &[u32], contact: f64) -> (f64, u64) {
        let (mut closest, mut touching) = (f64::INFINITY, 0u64);
        for (k, &a) in bodies.iter().enumerate() {
            let row = self.row(a as usize);
            for &b in &bodies[k + 1..] {
                let d = row[b as usize];
                closest = closest.min(d);
                touching += u64::from(d < contact);
            }
        }
        (closest, touching)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::close_pairs;

    fn points(n: usize) -> Vec<DVec3> {
        (0..n)
            .map(|i| {
                let t = i as f64;
                DVec3::new(
                    (t * 0.37).sin() * 3.0,
                    (t * 1.3).cos() * 2.0,
                    5.0 + 0.01 * t,
                )
            })
            .collect()
    }

    #[test]
    fn each_distance_is_the_pairs_length_either_way_round() {
        let p = points(17);
        let mut d = Distances::default();
        d.rebuild(&p);
        assert_eq!(d.len(), 17);
        for i in 0..17 {
            for j in 0..17 {
                let want = (p[i] - p[j]).length();
                assert_eq!(d.row(i)[j].to_bits(), want.to_bits(), "{i} {j}");
            }
        }
        d.rebuild(&points(GRID_FROM + 1));
        assert!(d.is_empty() && d.row(0).is_empty());
    }

    #[test]
    fn the_closest_pair_from_the_table_is_the_sweeps() {
        for n in [0, 1, 2, 9, GRID_FROM] {
            let p = points(n);
            let mut d = Distances::default();
            d.rebuild(&p);
            let all: Vec<u32> = (0..n as u32).collect();
            for contact in [0.0, 0.3, 1.0, 10.0] {
                assert_eq!(
                    d.close_pairs_among(&all, contact),
                    close_pairs(&p, contact, 0.5)
                );
            }
            // Some bodies only (the others crashed).
            let some: Vec<u32> = all.iter().copied().filter(|b| b % 3 != 1).collect();
            let subset: Vec<DVec3> = some.iter().map(|&b| p[b as usize]).collect();
            assert_eq!(
                d.close_pairs_among(&some, 0.3),
                close_pairs(&subset, 0.3, 0.5)
            );
        }
    }
}
