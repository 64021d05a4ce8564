//! Resilient consensus (`params.resilient`): W-MSR filtering of what neighbours report, so that
//! up to `resilient_f` Byzantine neighbours cannot drag a member's altitude outside the range of
//! the honest values.

/// W-MSR (weighted mean-subsequence-reduced) filtering of received values: of those above
/// `own`, the `f` largest are dropped, and of those below it the `f` smallest. With at most f
/// Byzantine neighbours, what is left lies within the range of honest values. Sorts `values`
/// in place and returns what is kept, ascending.
pub fn w_msr(own: f64, values: &mut [f64], f: usize) -> &[f64] {
    values.sort_by(f64::total_cmp);
    let above = values.iter().filter(|v| **v > own).count();
    let below = values.iter().filter(|v| **v < own).count();
    let (drop_low, drop_high) = (below.min(f), above.min(f));
    let n = values.len();
    &values[drop_low..n - drop_high]
}

/// The altitudes a resilient member filters (W-MSR): on the stack for a view of up to 64
/// neighbours (the complete graph's largest), on the heap beyond.
pub(crate) struct Heights {
    stack: [f64; 64],
    heap: Vec<f64>,
}

impl Default for Heights {
    fn default() -> Self {
        Heights {
            stack: [0.0; 64],
            heap: Vec::new(),
        }
    }
}

impl Heights {
    pub(crate) fn filter(
        &mut self,
        own: f64,
        heights: impl ExactSizeIterator<Item = f64>,
        f: usize,
    ) -> &[f64] {
        let n = heights.len();
        let values = if n <= self.stack.len() {
            &mut self.stack[..n]
        } else {
            self.heap.resize(n, 0.0);
            &mut self.heap[..]
        };
        for (v, h) in values.iter_mut().zip(heights) {
            *v = h;
        }
        w_msr(own, values, f)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn w_msr_drops_the_extremes_beyond_the_own_value() {
        // One liar far below: dropped; the honest spread survives.
        assert_eq!(w_msr(5.0, &mut [5.1, 4.9, 0.0, 5.05], 1), [4.9, 5.05]);
        assert_eq!(
            w_msr(5.0, &mut [6.0, 7.0], 1),
            [6.0],
            "only values above: one dropped"
        );
        assert_eq!(
            w_msr(5.0, &mut [5.0, 5.0], 1),
            [5.0, 5.0],
            "equal values stay"
        );
    }
}
