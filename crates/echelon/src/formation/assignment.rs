//! Slot assignment (SPEC 4.2): members to slots by minimum total squared distance, with the
//! Hungarian (Kuhn–Munkres) method of the `pathfinding` crate.

use glam::DVec2;
use pathfinding::prelude::{Matrix, kuhn_munkres_min};

/// For each member (row), the index of its slot, minimising Σ ‖position − slot‖².
/// Needs at least as many slots as members. Costs are scaled to integers (Kuhn–Munkres needs an
/// exact ordered sum); the scale keeps 12 significant digits of the largest cost.
pub fn assign(positions: &[DVec2], slots: &[DVec2]) -> Vec<usize> {
    assert!(positions.len() <= slots.len(), "more members than slots");
    if positions.is_empty() {
        return vec![];
    }
    let cost = |p: &DVec2, s: &DVec2| (*p - *s).length_squared();
    let largest = positions
        .iter()
        .flat_map(|p| slots.iter().map(move |s| cost(p, s)))
        .fold(0.0, f64::max)
        .max(f64::MIN_POSITIVE);
    let scale = 1e12 / largest;
    let rows: Vec<Vec<i64>> = positions
        .iter()
        .map(|p| {
            slots
                .iter()
                .map(|s| (cost(p, s) * scale).round() as i64)
                .collect()
        })
        .collect();
    let weights = Matrix::from_rows(rows).expect("rows have equal length");
    kuhn_munkres_min(&weights).1
}

#[cfg(test)]
mod tests {
    use super::*;

    fn permutations(n: usize) -> Vec<Vec<usize>> {
        if n == 0 {
            return vec![vec![]];
        }
        let mut out = Vec::new();
        for p in permutations(n - 1) {
            for k in 0..=p.len() {
                let mut q = p.clone();
                q.insert(k, n - 1);
                out.push(q);
            }
        }
        out
    }

    #[test]
    fn kuhn_munkres_equals_brute_force_on_small_random_cases() {
        let mut s: u64 = 99;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64 * 10.0 - 5.0
        };
        for case in 0..200 {
            let n = 1 + case % 7;
            let positions: Vec<DVec2> = (0..n).map(|_| DVec2::new(rnd(), rnd())).collect();
            let slots: Vec<DVec2> = (0..n).map(|_| DVec2::new(rnd(), rnd())).collect();
            let total = |a: &[usize]| -> f64 {
                a.iter()
                    .enumerate()
                    .map(|(i, &k)| (positions[i] - slots[k]).length_squared())
                    .sum()
            };
            let hungarian = assign(&positions, &slots);
            let mut seen = hungarian.clone();
            seen.sort_unstable();
            assert_eq!(seen, (0..n).collect::<Vec<_>>(), "a permutation");
            let brute = permutations(n)
                .iter()
                .map(|p| total(p))
                .fold(f64::INFINITY, f64::min);
            assert!(
                (total(&hungarian) - brute).abs() < 1e-6 * brute.max(1.0),
                "case {case}"
            );
        }
    }

    #[test]
    fn fewer_members_than_slots_take_the_nearest() {
        let slots = [
            DVec2::new(0.0, 0.0),
            DVec2::new(10.0, 0.0),
            DVec2::new(5.0, 5.0),
        ];
        assert_eq!(assign(&[DVec2::new(9.0, 1.0)], &slots), vec![1]);
    }
}
