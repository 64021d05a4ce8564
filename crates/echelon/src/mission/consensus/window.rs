//! Windowed max-consensus (distributed E): the largest value heard, within a freshness horizon.

/// Windowed max-consensus: for each member, the largest value it knows of at each age
/// 0..=horizon (iterations since it was measured). Its estimate is the largest of them; a value
/// older than the horizon drops out, and the next largest fresh one takes over.
#[derive(Clone, Debug, Default, PartialEq)]
pub(crate) struct Window {
    /// `buckets[i * width + a]`.
    buckets: Vec<f64>,
    width: usize,
}

impl Window {
    pub fn new(n: usize, horizon: u64) -> Window {
        let width = horizon as usize + 1;
        Window {
            buckets: vec![0.0; n * width],
            width,
        }
    }

    pub fn of(&self, i: usize) -> &[f64] {
        &self.buckets[i * self.width..(i + 1) * self.width]
    }

    /// Member i's values as it said them (a row long: [`super::Consensus::hear`] checks).
    pub fn set(&mut self, i: usize, values: &[f64]) {
        let w = self.width;
        self.buckets[i * w..(i + 1) * w].copy_from_slice(values);
    }

    /// Member i's values are one iteration older.
    pub fn age(&mut self, i: usize) {
        let w = self.width;
        let b = &mut self.buckets[i * w..(i + 1) * w];
        b.copy_within(..w - 1, 1);
        b[0] = 0.0;
    }

    /// Member i takes in `theirs`, a neighbour's buckets, `older` iterations older now.
    pub fn merge(&mut self, i: usize, theirs: &[f64], older: usize) {
        let w = self.width;
        let mine = &mut self.buckets[i * w..(i + 1) * w];
        for (m, t) in mine.iter_mut().skip(older).zip(theirs) {
            *m = m.max(*t);
        }
    }

    /// Member i measured `value` itself.
    pub fn measure(&mut self, i: usize, value: f64) {
        let b = &mut self.buckets[i * self.width];
        *b = b.max(value);
    }

    /// Member i's estimate: the largest value it knows of no older than `horizon`.
    pub fn estimate(&self, i: usize, horizon: u64) -> f64 {
        let fresh = (horizon as usize + 1).min(self.width);
        self.of(i)[..fresh].iter().copied().fold(0.0, f64::max)
    }
}

#[cfg(test)]
mod tests {
    use super::Window;

    #[test]
    fn the_largest_fresh_value_wins_and_an_old_one_drops_out() {
        // Two members, a horizon of 3: member 1 measures 0.5 once, member 0 hears it a step
        // later (one iteration older on arrival).
        let mut w = Window::new(2, 3);
        w.measure(1, 0.5);
        let said = w.clone();
        w.age(0);
        w.merge(0, said.of(1), 1);
        assert_eq!(w.estimate(0, 3), 0.5);
        w.measure(0, 0.1);
        // Aged past the horizon the 0.5 drops out, and the 0.1 member 0 measured takes over
        // until it too is older than the horizon.
        for age in 2..=3 {
            w.age(0);
            assert_eq!(w.estimate(0, 3), 0.5, "age {age}");
        }
        w.age(0);
        assert_eq!(w.estimate(0, 3), 0.1);
        w.age(0);
        assert_eq!(w.estimate(0, 3), 0.0);
        // A shorter horizon sees less of the window.
        let mut v = Window::new(1, 5);
        v.measure(0, 0.7);
        v.age(0);
        v.age(0);
        assert_eq!((v.estimate(0, 5), v.estimate(0, 1)), (0.7, 0.0));
    }
}
