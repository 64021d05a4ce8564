//! The closest pair of bodies of a row and the pairs in contact (SPEC 6), exactly and in
//! linear time.

use glam::DVec3;

use crate::spatial::{CellGrid, GRID_FROM, merged};

/// Buffers for [`close_pairs`], reused row to row: the bodies sorted along x at the last row,
/// which the next row's sort starts from (bodies move little: it is nearly sorted already).
#[derive(Clone, Debug, Default)]
pub struct PairScratch {
    order: Vec<u32>,
    /// The bodies `order` holds, ascending.
    of: Vec<u32>,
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
    let all: Vec<u32> = (0..points.len() as u32).collect();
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
    bodies: &[u32],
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
        let near = |some: &[u32]| {
            let (mut closest, mut touching) = (f64::INFINITY, 0u64);
            for &a in some {
                let a = a as usize;
                let p = points[a];
                grid.near(p, reach, |b| {
                    if b > a {
                        let d = (p - points[b]).length();
                        closest = closest.min(d);
                        touching += u64::from(d < contact);
                    }
                });
            }
            (closest, touching)
        };
        // A minimum and a count: the same in any order, so on any number of threads.
        let none = || (f64::INFINITY, 0);
        let (closest, touching) = merged(bodies, none, near, |a, b| (a.0.min(b.0), a.1 + b.1));
        if closest <= reach {
            return (closest, touching);
        }
    }
    let order = &mut scratch.order;
    if scratch.of != bodies {
        scratch.of.clear();
        scratch.of.extend_from_slice(bodies);
        order.clear();
        order.extend_from_slice(bodies);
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

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn close_pairs_match_brute_force() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut rnd = || rng.random_range(0.0..1.0);
        for n in [0, 1, 2, 10, 300, 2000, 5000] {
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
}
