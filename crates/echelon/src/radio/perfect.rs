//! Perfect links' mailboxes (SPEC 3): every sender's last state, heard by everyone at once.
//!
//! A state's position is the sender's own, but its stamp (sent, arrived, the anchor then) is the
//! same for everyone who broadcast at that iteration. So each sender keeps its position and the
//! number of a shared stamp: 28 bytes a member instead of a whole [`Received`]'s 64, which at a
//! million members is most of the radio. The stamps no sender carries any more are dropped when
//! the table fills (one new stamp an iteration: rarely).

use glam::DVec3;

use super::Received;

/// When a state was sent and arrived, and the anchor as it stood when it was sent. Compared by
/// [`Stamp::same`] only (`==` would take −0 for +0).
#[derive(Clone, Copy, Debug)]
struct Stamp {
    sent: u64,
    arrived: u64,
    anchor: DVec3,
}

impl Stamp {
    /// The same stamp, bit for bit (so that sharing one never changes a carried position).
    fn same(&self, o: &Stamp) -> bool {
        let bits = |a: DVec3| a.to_array().map(f64::to_bits);
        self.sent == o.sent && self.arrived == o.arrived && bits(self.anchor) == bits(o.anchor)
    }
}

/// Each sender's last state, by sender.
#[derive(Clone, Debug)]
pub(super) struct Mailboxes {
    position: Vec<DVec3>,
    /// `stamp[j]`: the number of sender j's stamp in `stamps`.
    stamp: Vec<u32>,
    /// The stamps given out, the latest last; some no sender carries any more until the table
    /// is compacted (when full; it holds `2 * SLACK` to start with, room for the few stamps
    /// that silent members carry).
    stamps: Vec<Stamp>,
    /// Compaction's scratch: each stamp's new number.
    renumber: Vec<u32>,
    /// Counts the changes to `stamps` (a stamp given out, the table compacted): a carry found
    /// for one state of the table is good only for it (see [`super::Carry`]).
    generation: u64,
}

/// Half the stamps the table holds to start with.
const SLACK: usize = 64;

/// Not carried by any sender (compaction).
const UNUSED: u32 = u32::MAX;

impl Mailboxes {
    /// Everyone heard at `sent` = `arrived` = 0, at `start`, with the anchor at `anchor`.
    pub fn new(start: &[DVec3], anchor: DVec3) -> Mailboxes {
        let first = Stamp {
            sent: 0,
            arrived: 0,
            anchor,
        };
        let mut stamps = Vec::with_capacity(2 * SLACK);
        stamps.push(first);
        Mailboxes {
            position: start.to_vec(),
            stamp: vec![0; start.len()],
            stamps,
            renumber: Vec::with_capacity(2 * SLACK),
            generation: 1,
        }
    }

    /// Sender j's last state.
    #[inline]
    pub fn get(&self, j: usize) -> Received {
        let s = self.stamps[self.stamp[j] as usize];
        Received {
            sent: s.sent,
            arrived: s.arrived,
            position: self.position[j],
            anchor: s.anchor,
        }
    }

    /// Every sender's last state, in sender order.
    pub fn all(&self) -> impl Iterator<Item = Received> + '_ {
        (0..self.position.len()).map(|j| self.get(j))
    }

    /// Each stamp's anchor, by number.
    pub fn anchors(&self) -> impl ExactSizeIterator<Item = DVec3> + '_ {
        self.stamps.iter().map(|s| s.anchor)
    }

    /// How many stamps the table holds before it is compacted or grows.
    pub fn room(&self) -> usize {
        self.stamps.capacity()
    }

    /// How many times the stamps have changed (see [`super::Carry`]).
    pub fn generation(&self) -> u64 {
        self.generation
    }

    /// Each sender's last position, and the number of its stamp.
    pub fn senders(&self) -> (&[DVec3], &[u32]) {
        (&self.position, &self.stamp)
    }

    /// When anyone last heard from sender j.
    #[inline]
    pub fn arrived(&self, j: usize) -> u64 {
        self.stamps[self.stamp[j] as usize].arrived
    }

    /// The number of the stamp (sent, arrived, anchor): the latest if it is the same bit for
    /// bit, else a new one.
    pub fn stamp(&mut self, sent: u64, arrived: u64, anchor: DVec3) -> u32 {
        let wanted = Stamp {
            sent,
            arrived,
            anchor,
        };
        if let Some(last) = self.stamps.last()
            && last.same(&wanted)
        {
            return (self.stamps.len() - 1) as u32;
        }
        if self.stamps.len() == self.stamps.capacity() {
            self.compact();
            // Still half full: more members carry stamps of their own than the table was made
            // for (many fell silent at different iterations). It doubles, rarely.
            if 2 * self.stamps.len() > self.stamps.capacity() {
                let more = self.stamps.capacity();
                self.stamps.reserve_exact(more);
                self.renumber
                    .reserve_exact(self.stamps.capacity() - self.renumber.len());
            }
        }
        self.stamps.push(wanted);
        self.generation += 1;
        (self.stamps.len() - 1) as u32
    }

    /// Sender j's last state is now `position`, with stamp `k` (from [`Mailboxes::stamp`]).
    #[inline]
    pub fn put(&mut self, j: usize, position: DVec3, k: u32) {
        self.stamp[j] = k;
        self.position[j] = position;
    }

    /// Drops the stamps no sender carries, keeping the others in order (and so the latest
    /// last, if carried).
    fn compact(&mut self) {
        self.generation += 1;
        self.renumber.clear();
        self.renumber.resize(self.stamps.len(), UNUSED);
        for &k in &self.stamp {
            self.renumber[k as usize] = 0;
        }
        let mut kept = 0;
        for k in 0..self.stamps.len() {
            if self.renumber[k] != UNUSED {
                self.stamps[kept] = self.stamps[k];
                self.renumber[k] = kept as u32;
                kept += 1;
            }
        }
        self.stamps.truncate(kept);
        for k in &mut self.stamp {
            *k = self.renumber[*k as usize];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn states_sent_together_share_one_stamp_and_the_stamps_no_one_carries_are_dropped() {
        let start = [DVec3::ZERO, DVec3::X, DVec3::Y];
        let mut m = Mailboxes::new(&start, DVec3::Z);
        let a = DVec3::new(1.0, 2.0, 3.0);
        for t in 1..=500u64 {
            let k = m.stamp(t, t, a * t as f64);
            // Member 2 fell silent after iteration 3.
            for j in (0..3).filter(|&j| j != 2 || t <= 3) {
                m.put(j, start[j] + DVec3::X * t as f64, k);
            }
        }
        assert_eq!(
            m.get(0),
            Received {
                sent: 500,
                arrived: 500,
                position: DVec3::X * 500.0,
                anchor: a * 500.0,
            }
        );
        assert_eq!(m.get(2).sent, 3);
        assert_eq!(m.get(2).anchor, a * 3.0);
        assert_eq!(m.arrived(2), 3);
        // Compacted on the way (500 stamps in a table of 2 * SLACK): never grown.
        assert_eq!(m.stamps.capacity(), 2 * SLACK, "never grown");
    }

    #[test]
    fn members_silent_since_different_iterations_keep_their_stamps_as_the_table_grows() {
        let n = 300;
        let start = vec![DVec3::ZERO; n];
        let mut m = Mailboxes::new(&start, DVec3::ZERO);
        for t in 1..=400u64 {
            let k = m.stamp(t, t, DVec3::X * t as f64);
            // Member j < 200 falls silent after iteration j.
            for j in (0..n).filter(|&j| j >= 200 || t <= j as u64) {
                m.put(j, DVec3::Y * t as f64, k);
            }
        }
        for j in 0..n {
            let last = if j >= 200 { 400 } else { j as u64 };
            let got = m.get(j);
            assert_eq!((got.sent, got.arrived), (last, last), "member {j}");
            assert_eq!(got.anchor, DVec3::X * last as f64, "member {j}");
            if last > 0 {
                assert_eq!(got.position, DVec3::Y * last as f64, "member {j}");
            }
        }
        assert!(
            m.stamps.capacity() > 2 * SLACK,
            "grown for 200 silent members"
        );
    }

    #[test]
    fn a_state_with_another_stamp_gets_its_own() {
        let mut m = Mailboxes::new(&[DVec3::ZERO, DVec3::X], DVec3::ZERO);
        let k = m.stamp(5, 7, DVec3::Y);
        m.put(0, DVec3::Z, k);
        let k = m.stamp(4, 7, DVec3::Y);
        m.put(1, DVec3::X, k);
        assert_ne!(m.stamp[0], m.stamp[1]);
        assert_eq!((m.get(0).sent, m.get(1).sent), (5, 4));
        assert_eq!((m.arrived(0), m.arrived(1)), (7, 7));
        assert_eq!(m.get(0).position, DVec3::Z);
        // A signed zero is another anchor: its stamp is not shared.
        let k = m.stamp(8, 8, DVec3::ZERO);
        m.put(0, DVec3::Z, k);
        let k = m.stamp(8, 8, -DVec3::ZERO);
        m.put(1, DVec3::Z, k);
        assert_ne!(m.stamp[0], m.stamp[1]);
        assert_eq!(m.get(1).anchor.x.to_bits(), (-0.0f64).to_bits());
    }
}
