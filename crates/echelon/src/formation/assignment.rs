//! Slot assignment (SPEC 4.2): members to slots by minimum total squared distance, with the
//! Hungarian (Kuhn–Munkres) method of the `pathfinding` crate.
//!
//! Kuhn–Munkres is O(n³): beyond [`EXACT_MAX`] members the swarm is split into
//! subswarms by recursive bisection, members and slots alike: both sorted along the slots'
//! longer axis and cut at the same rank (the optimal matching in one dimension), until a part has
//! at most [`SUBSWARM`] members, which Kuhn–Munkres then assigns exactly. O(n log² n), and each
//! member's slot lies among those of the members near it.

use glam::DVec2;
use pathfinding::prelude::{Matrix, kuhn_munkres_min};

/// For each member (row), the index of its slot, minimising Σ ‖position − slot‖².
/// Needs at least as many slots as members. Costs are scaled to integers (Kuhn–Munkres needs an
/// exact ordered sum); the scale keeps 12 significant digits of the largest cost.
pub fn assign(positions: &[DVec2], slots: &[DVec2]) -> Vec<usize> {
    assert!(positions.len() <= slots.len(), "more members than slots");
    if positions.len() > EXACT_MAX && positions.len() == slots.len() {
        let mut out = vec![0; positions.len()];
        let members: Vec<usize> = (0..positions.len()).collect();
        let places: Vec<usize> = (0..slots.len()).collect();
        bisect(positions, slots, members, places, &mut out);
        return out;
    }
    exact(positions, slots)
}

/// Largest swarm assigned exactly by Kuhn–Munkres (the paper's sizes and well beyond).
pub const EXACT_MAX: usize = 64;
/// Largest part of a bisection, assigned exactly.
pub const SUBSWARM: usize = 16;

fn bisect(
    positions: &[DVec2],
    slots: &[DVec2],
    mut members: Vec<usize>,
    mut places: Vec<usize>,
    out: &mut [usize],
) {
    if members.len() <= SUBSWARM {
        let p: Vec<DVec2> = members.iter().map(|&m| positions[m]).collect();
        let s: Vec<DVec2> = places.iter().map(|&k| slots[k]).collect();
        for (m, k) in members.iter().zip(exact(&p, &s)) {
            out[*m] = places[k];
        }
        return;
    }
    let (lo, hi) = places.iter().fold(
        (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY)),
        |(lo, hi), &k| (lo.min(slots[k]), hi.max(slots[k])),
    );
    let extent = hi - lo;
    // Along the longer axis, ties broken across it, on coordinates rounded to 10⁻⁹ of the
    // extent: members sitting on their slots sort exactly as the slots do, even when rotating
    // the shape to its heading left rounding differences in the last bits.
    let unit = extent.max_element().max(f64::MIN_POSITIVE) * 1e-9;
    let key = |p: DVec2| {
        let q = ((p - lo) / unit).round();
        let (a, b) = if extent.x >= extent.y {
            (q.x, q.y)
        } else {
            (q.y, q.x)
        };
        (a as i64, b as i64)
    };
    let order = |a: DVec2, b: DVec2| key(a).cmp(&key(b));
    places.sort_by(|&a, &b| order(slots[a], slots[b]).then(a.cmp(&b)));
    members.sort_by(|&a, &b| order(positions[a], positions[b]).then(a.cmp(&b)));
    let half = members.len() / 2;
    let (m_hi, p_hi) = (members.split_off(half), places.split_off(half));
    bisect(positions, slots, members, places, out);
    bisect(positions, slots, m_hi, p_hi, out);
}

fn exact(positions: &[DVec2], slots: &[DVec2]) -> Vec<usize> {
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
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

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
    fn bisection_gives_a_permutation_close_to_the_optimum() {
        // A 30×30 grid of slots and members scattered around it: the exact optimum is out of
        // reach, but it is at least the sum of each member's distance to its nearest slot.
        let n = 900;
        let slots: Vec<DVec2> = (0..n)
            .map(|k| DVec2::new((k % 30) as f64, (k / 30) as f64) * 1.5)
            .collect();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut rnd = || rng.random_range(0.0..1.0);
        let positions: Vec<DVec2> = (0..n)
            .map(|_| DVec2::new(rnd() * 60.0 - 8.0, rnd() * 60.0 - 8.0))
            .collect();
        let a = assign(&positions, &slots);
        let mut seen = a.clone();
        seen.sort_unstable();
        assert_eq!(seen, (0..n).collect::<Vec<_>>(), "a permutation");
        let cost: f64 = a
            .iter()
            .enumerate()
            .map(|(i, &k)| (positions[i] - slots[k]).length_squared())
            .sum();
        // An assignment that ignores position (member i to slot i) as the other yardstick.
        let blind: f64 = (0..n)
            .map(|i| (positions[i] - slots[i]).length_squared())
            .sum();
        assert!(cost < 0.25 * blind, "bisection {cost} vs blind {blind}");
        // Members already in their slots (any order) get exactly their own slot back.
        let shuffled: Vec<DVec2> = (0..n).map(|k| slots[(k * 7) % n]).collect();
        let back = assign(&shuffled, &slots);
        assert!((0..n).all(|k| back[k] == (k * 7) % n));
        // So do members on slots that rounding moved in the last bits (a shape rotated to a
        // heading a hair off an axis): the ties along the grid's rows must not split apart.
        let rotated: Vec<DVec2> = slots
            .iter()
            .map(|s| DVec2::new(1.0, 3e-17).rotate(*s))
            .collect();
        let back = assign(&shuffled, &rotated);
        assert!((0..n).all(|k| back[k] == (k * 7) % n), "rotated by 3e-17");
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
