//! What one member says each iteration in distributed coordination, beside its position: the
//! message a networked member's process sends, so that its neighbours' processes keep their
//! own estimates from it instead of computing everyone's (see the README's "Distributed
//! coordination").

use glam::DVec3;

use super::Consensus;
use super::heartbeat::Rows;

/// Member j's estimates and heartbeat rows as it says them after a step.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Saying {
    /// Its estimate of the virtual leader (VLT; the spawn's for LT, unused).
    pub estimate: DVec3,
    /// Its max-consensus window of E (φ/ε_r), one bucket an iteration of age.
    pub error: Vec<f64>,
    /// Its window of the altitude error, the same way.
    pub altitude: Vec<f64>,
    /// For every member, the last iteration it knows that member was heard.
    pub alive: Vec<u64>,
    /// Over how many links each of those news came.
    pub hops: Vec<u16>,
    /// Its hop distance to every member.
    pub reach: Vec<u16>,
    /// The notices of silence it holds: (first notice, deadline), `u64::MAX` for none.
    pub notice: Vec<(u64, u64)>,
}

impl Consensus {
    /// What member j says now (its state after the last step).
    pub fn saying(&self, j: usize) -> Saying {
        let rows = self.heartbeats.rows(j);
        Saying {
            estimate: self.estimate[j],
            error: self.error.of(j).to_vec(),
            altitude: self.altitude.of(j).to_vec(),
            alive: rows.alive.to_vec(),
            hops: rows.hops.to_vec(),
            reach: rows.reach.to_vec(),
            notice: rows.notice.to_vec(),
        }
    }

    /// Member j said `s`: its rows become what it said, for this step's receipt to read.
    /// False, and nothing taken, if `s` is not of this swarm's shape or (VLT) its estimate is
    /// not finite; under LT the estimate is not read.
    pub fn hear(&mut self, j: usize, s: &Saying) -> bool {
        let w = self.error.of(0).len();
        let n = self.n;
        let fits = j < n
            && (s.estimate.is_finite() || !self.vlt)
            && [s.error.len(), s.altitude.len()] == [w, w]
            && s.error.iter().chain(&s.altitude).all(|v| v.is_finite())
            && [s.alive.len(), s.hops.len(), s.reach.len(), s.notice.len()] == [n; 4];
        if !fits {
            return false;
        }
        if self.vlt {
            self.estimate[j] = s.estimate;
        }
        self.error.set(j, &s.error);
        self.altitude.set(j, &s.altitude);
        let rows = Rows {
            alive: &s.alive,
            hops: &s.hops,
            reach: &s.reach,
            notice: &s.notice,
        };
        self.heartbeats.set_rows(j, rows);
        true
    }

    /// Every other member heard member `j` at t (a networked process's own member, whose
    /// state the tick carried to everyone): their rows as it keeps them say so.
    pub fn heard_by_all(&mut self, j: usize, t: u64) {
        for i in (0..self.n).filter(|&i| i != j) {
            self.heartbeats.heard(i, j, t);
        }
    }
}

#[cfg(test)]
mod tests {
    use glam::DVec3;

    use crate::mission::fixture::square;

    const DISTRIBUTED: &str = "[params]\ncoordination = \"distributed\"\n";

    #[test]
    fn what_a_member_says_is_what_a_listener_keeps_of_it() {
        let mut m = square(DISTRIBUTED);
        for _ in 0..3 {
            m.step();
        }
        let said = m.consensus.as_ref().unwrap().saying(2);
        // A table that never heard member 2 takes its rows whole, bit for bit.
        let mut other = square(DISTRIBUTED);
        let c = other.consensus.as_mut().unwrap();
        assert_ne!(c.saying(2), said);
        assert!(c.hear(2, &said));
        assert_eq!(c.saying(2), said);
        // Anything not of this swarm's shape, or not finite, is dropped whole.
        let before = c.saying(1);
        let mut short = said.clone();
        short.alive.pop();
        let mut wide = said.clone();
        wide.error.push(0.0);
        let mut nan = said.clone();
        nan.altitude[0] = f64::NAN;
        let mut lost = said.clone();
        lost.estimate.x = f64::INFINITY;
        for bad in [short, wide, nan, lost] {
            assert!(!c.hear(1, &bad));
            assert_eq!(c.saying(1), before);
        }
        assert!(!c.hear(4, &said), "no member 4 in a square");
    }

    #[test]
    fn estimates_that_agree_are_their_own_mean() {
        let mut m = square(DISTRIBUTED);
        // Three of the four count (member 3 is down).
        m.swarm.status[3] = crate::world::Status::Crashed;
        let x = DVec3::new(0.1, 0.7, 5.0);
        let c = m.consensus.as_mut().unwrap();
        c.estimate.fill(x);
        // Summed and divided, three copies of x are not x (the test would fail without the
        // rule); every member flying only itself takes its own estimate as the mean.
        assert_ne!((x + x + x) / 3.0, x);
        let (status, f) = (&m.swarm.status, &m.formed.formation);
        assert_eq!(c.mean(status, f), Some(x));
        c.estimate[1].y += 0.3;
        let mean = c.mean(status, f).unwrap();
        assert!((mean.y - 0.8).abs() < 1e-12, "{mean}");
    }
}
