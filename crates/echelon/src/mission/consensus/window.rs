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

    /// Member i takes in what its heard neighbours hold (`theirs`: each one's buckets and how
    /// many iterations older they are now) as the resilient mode does: at each age it keeps the
    /// (f + 1)-th largest of its own value and theirs (the smallest, of f or fewer). A value
    /// that no more than f members hold (liars', at worst) does not spread, and its own counts
    /// as one of them: every member that heard the same keeps the same, the one whose error it
    /// is too, so that none holds its virtual leader on a value the others left out.
    /// `column` is scratch.
    pub fn merge_trimmed<'a>(
        &mut self,
        i: usize,
        theirs: impl Iterator<Item = (&'a [f64], usize)> + Clone,
        f: usize,
        column: &mut Vec<f64>,
    ) {
        let w = self.width;
        let mine = &mut self.buckets[i * w..(i + 1) * w];
        for (a, m) in mine.iter_mut().enumerate() {
            column.clear();
            column.push(*m);
            let at = |(t, older): (&'a [f64], usize)| a.checked_sub(older).and_then(|k| t.get(k));
            column.extend(theirs.clone().filter_map(at));
            column.sort_by(|x, y| y.total_cmp(x));
            *m = column[f.min(column.len() - 1)];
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

    #[test]
    fn a_trimmed_merge_takes_no_value_that_only_f_members_hold() {
        // Member 0 holds its own window (horizon 2) and hears three neighbours', one of them
        // a step older.
        let own = [0.5, 0.0, 0.05];
        let (a, b, c) = ([0.9, 0.0, 0.0], [0.2, 0.4, 0.0], [0.1, 0.3, 0.0]);
        let theirs = [(&a[..], 0), (&b[..], 0), (&c[..], 1)];
        let mut column = Vec::new();
        let mut w = Window::new(1, 2);
        w.set(0, &own);
        w.merge_trimmed(0, theirs.iter().copied(), 1, &mut column);
        // Age 0: 0.5 (own), 0.9, 0.2; age 1: 0.0 (own), 0.4, c's 0.1 (a step older); age 2:
        // 0.05 (own), 0.0, 0.3: each the second largest.
        assert_eq!(w.of(0), &[0.5, 0.1, 0.05]);
        // Brute force: for every f, each age holds the (f+1)-th largest of its own and those
        // heard there, or the smallest where there are no more than f.
        for f in 0..5 {
            let mut w = Window::new(1, 2);
            w.set(0, &own);
            w.merge_trimmed(0, theirs.iter().copied(), f, &mut column);
            for age in 0..3 {
                let mut all: Vec<f64> = theirs
                    .iter()
                    .filter(|(_, older)| age >= *older)
                    .map(|(t, older)| t[age - older])
                    .chain([own[age]])
                    .collect();
                all.sort_by(|x, y| y.partial_cmp(x).unwrap());
                let want = all.get(f).copied().unwrap_or(*all.last().unwrap());
                assert_eq!(w.of(0)[age], want, "f {f}, age {age}");
            }
        }
        // f = 0 is the plain max-consensus.
        let (mut plain, mut trimmed) = (Window::new(1, 2), Window::new(1, 2));
        plain.set(0, &own);
        trimmed.set(0, &own);
        for (t, older) in theirs {
            plain.merge(0, t, older);
        }
        trimmed.merge_trimmed(0, theirs.iter().copied(), 0, &mut column);
        assert_eq!(plain, trimmed);
    }
}
