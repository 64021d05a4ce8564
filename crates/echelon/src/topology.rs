//! Communication graph and consensus (SPEC 3, Eqs. 2–3).
//!
//! The graph is rebuilt every iteration from the members' broadcast positions and `comm_range`.
//! Consensus is provided in two forms: a general row-stochastic update `C(t+1) = D·C(t)` (Eq. 3),
//! and the local row that one member evaluates from what it received (Eq. 2), which is what the
//! gathering altitude update (Eqs. 5–6) uses.

/// A row-stochastic matrix stored by rows of `(column, weight)`: each member's weights over the
/// members it hears. Rows sum to one.
#[derive(Clone, Debug, PartialEq)]
pub struct RowStochastic {
    rows: Vec<Vec<(usize, f64)>>,
}

/// Why a consensus matrix was refused.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ConsensusError {
    /// A row's weights do not sum to one.
    #[error("row {row} sums to {sum}, not 1")]
    NotStochastic {
        /// The row.
        row: usize,
        /// Its sum.
        sum: f64,
    },
    /// A weight is negative, NaN or infinite.
    #[error("row {row} has a negative or non-finite weight")]
    BadWeight {
        /// The row.
        row: usize,
    },
    /// A row names a member that is not there.
    #[error("row {row} names column {column}, beyond the {n} members")]
    OutOfRange {
        /// The row.
        row: usize,
        /// The column it names.
        column: usize,
        /// How many members there are.
        n: usize,
    },
}

impl RowStochastic {
    /// Checks that every weight is finite and non-negative and every row sums to one.
    pub fn new(rows: Vec<Vec<(usize, f64)>>) -> Result<Self, ConsensusError> {
        let n = rows.len();
        for (row, entries) in rows.iter().enumerate() {
            let mut sum = 0.0;
            for &(column, w) in entries {
                if column >= n {
                    return Err(ConsensusError::OutOfRange { row, column, n });
                }
                if !(w.is_finite() && w >= 0.0) {
                    return Err(ConsensusError::BadWeight { row });
                }
                sum += w;
            }
            if (sum - 1.0).abs() > 1e-9 {
                return Err(ConsensusError::NotStochastic { row, sum });
            }
        }
        Ok(RowStochastic { rows })
    }

    /// Equal weights over each member's in-neighbours and itself: the standard choice for a
    /// graph given by adjacency lists (`heard[i]` lists whom i hears).
    pub fn uniform_with_self(heard: &[Vec<usize>]) -> Self {
        let rows = heard
            .iter()
            .enumerate()
            .map(|(i, list)| {
                let mut cols: Vec<usize> = list.iter().copied().filter(|&j| j != i).collect();
                cols.push(i);
                cols.sort_unstable();
                cols.dedup();
                let w = 1.0 / cols.len() as f64;
                cols.into_iter().map(|j| (j, w)).collect()
            })
            .collect();
        RowStochastic { rows }
    }

    /// How many members (rows).
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// No members at all.
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// One consensus step, Eq. 3: `C(t+1) = D·C(t)`.
    pub fn step(&self, c: &[f64]) -> Vec<f64> {
        assert_eq!(c.len(), self.rows.len(), "state and matrix sizes differ");
        self.rows
            .iter()
            .map(|row| row.iter().map(|&(j, w)| w * c[j]).sum())
            .collect()
    }
}

/// One member's consensus row with equal weights over the values it received (Eq. 2 with
/// `d_ij = 1/|N_i|`): the mean of its neighbours' values. `None` when it heard no one.
#[inline]
pub fn neighbour_mean(values: impl IntoIterator<Item = f64>) -> Option<f64> {
    let (sum, n) = values
        .into_iter()
        .fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    (n > 0).then(|| sum / n as f64)
}

/// The mean of points, summed as differences from the first: points that agree give it back
/// bit for bit, where a plain sum over the count rounds. The equal-weight local consensus row
/// (Eq. 2) the networked swarm's virtual-leader estimates are agreed by. `None` for
/// no points.
pub fn agreeing_mean(points: impl IntoIterator<Item = glam::DVec3>) -> Option<glam::DVec3> {
    let mut points = points.into_iter();
    let first = points.next()?;
    let (sum, n) = points.fold((glam::DVec3::ZERO, 1usize), |(s, n), p| {
        (s + (p - first), n + 1)
    });
    Some(first + sum / n as f64)
}

/// Whether two communicating members are linked (SPEC 3): within `comm_range`.
pub fn linked(distance: f64, comm_range: f64) -> bool {
    distance <= comm_range
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_agreeing_mean_keeps_agreeing_points_bit_for_bit() {
        use glam::DVec3;
        let p = DVec3::new(0.1, 0.7, 5.3);
        assert_eq!(agreeing_mean([p; 7]), Some(p));
        assert_ne!(
            [p; 7].iter().sum::<DVec3>() / 7.0,
            p,
            "a plain mean would round here"
        );
        let m = agreeing_mean([DVec3::ZERO, DVec3::new(2.0, 4.0, -6.0)]).unwrap();
        assert_eq!(m, DVec3::new(1.0, 2.0, -3.0));
        assert_eq!(agreeing_mean(std::iter::empty()), None);
    }

    /// Left Perron eigenvector of D (μᵀD = μᵀ, Σμ = 1) by Gaussian elimination on
    /// (Dᵀ − I)μ = 0 with one equation replaced by Σμ = 1: independent of the iteration.
    fn left_eigenvector(d: &[Vec<f64>]) -> Vec<f64> {
        let n = d.len();
        let mut a: Vec<Vec<f64>> = (0..n)
            .map(|r| {
                let mut row: Vec<f64> = (0..n)
                    .map(|c| d[c][r] - if r == c { 1.0 } else { 0.0 })
                    .collect();
                row.push(0.0);
                row
            })
            .collect();
        a[n - 1] = vec![1.0; n + 1];
        for col in 0..n {
            let pivot = (col..n)
                .max_by(|&x, &y| a[x][col].abs().total_cmp(&a[y][col].abs()))
                .unwrap();
            a.swap(col, pivot);
            let pivot_row = a[col].clone();
            for (r, row) in a.iter_mut().enumerate() {
                if r != col {
                    let f = row[col] / pivot_row[col];
                    for (x, p) in row.iter_mut().zip(&pivot_row).skip(col) {
                        *x -= f * p;
                    }
                }
            }
        }
        (0..n).map(|r| a[r][n] / a[r][r]).collect()
    }

    fn lcg(seed: u64) -> impl FnMut() -> f64 {
        let mut s = seed;
        move || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    #[test]
    fn consensus_converges_to_left_eigenvector_weighted_mean() {
        for seed in 0..20 {
            let mut rnd = lcg(seed);
            let n = 3 + (rnd() * 8.0) as usize;
            // A directed ring (strongly connected) plus random extra links, random weights,
            // self-loops so that the chain is aperiodic.
            let mut dense = vec![vec![0.0; n]; n];
            for (i, row) in dense.iter_mut().enumerate() {
                row[i] = 0.2 + rnd();
                row[(i + 1) % n] = 0.2 + rnd();
                for w in row.iter_mut() {
                    if rnd() < 0.3 {
                        *w += rnd();
                    }
                }
                let s: f64 = row.iter().sum();
                row.iter_mut().for_each(|w| *w /= s);
            }
            let rows = dense
                .iter()
                .map(|r| {
                    r.iter()
                        .enumerate()
                        .filter(|(_, w)| **w > 0.0)
                        .map(|(j, w)| (j, *w))
                        .collect()
                })
                .collect();
            let d = RowStochastic::new(rows).unwrap();
            let c0: Vec<f64> = (0..n).map(|_| rnd() * 10.0 - 5.0).collect();
            let mu = left_eigenvector(&dense);
            let expected: f64 = mu.iter().zip(&c0).map(|(m, c)| m * c).sum();
            let mut c = c0.clone();
            for _ in 0..5000 {
                c = d.step(&c);
            }
            for v in c {
                assert!(
                    (v - expected).abs() < 1e-9,
                    "seed {seed}: {v} vs {expected}"
                );
            }
        }
    }

    #[test]
    fn symmetric_uniform_graph_reaches_the_plain_mean() {
        let heard = vec![vec![1, 2], vec![0, 2], vec![0, 1]];
        let d = RowStochastic::uniform_with_self(&heard);
        let mut c = vec![0.0, 3.0, 9.0];
        for _ in 0..200 {
            c = d.step(&c);
        }
        assert!(c.iter().all(|v| (v - 4.0).abs() < 1e-12));
    }

    #[test]
    fn rejects_rows_that_do_not_sum_to_one() {
        let err = RowStochastic::new(vec![vec![(0, 0.5)], vec![(1, 1.0)]]).unwrap_err();
        assert_eq!(err, ConsensusError::NotStochastic { row: 0, sum: 0.5 });
        assert!(RowStochastic::new(vec![vec![(3, 1.0)]]).is_err());
        assert!(RowStochastic::new(vec![vec![(0, f64::NAN)]]).is_err());
    }

    #[test]
    fn neighbour_mean_is_the_mean() {
        assert_eq!(neighbour_mean([1.0, 2.0, 6.0]), Some(3.0));
        assert_eq!(neighbour_mean(std::iter::empty()), None);
    }
}
