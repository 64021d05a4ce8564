//! Perfect links' mailboxes (SPEC 3): every sender's last state, heard by everyone at once.
//!
//! A state's position is the sender's own, but its stamp (sent, arrived, the anchor then) is the
//! same for everyone who broadcast at that iteration. So each sender keeps its position and the
//! number of a shared stamp: 28 bytes a member instead of a whole [`Received`]'s 64, which at a
//! million members is most of the radio. A stamp no one's last state carries any more is reused.

use glam::DVec3;

use super::Received;

/// When a state was sent and arrived, and the anchor as it stood when it was sent.
#[derive(Clone, Copy, Debug, PartialEq)]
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
    stamps: Vec<Stamp>,
    /// How many senders' last state carries each stamp (0: free for reuse).
    users: Vec<u32>,
    /// The stamps no one uses.
    free: Vec<u32>,
    /// The stamp given out last, to share with the next state that comes with the same one.
    latest: u32,
}

impl Mailboxes {
    /// Everyone heard at `sent` = `arrived` = 0, at `start`, with the anchor at `anchor`.
    pub fn new(start: &[DVec3], anchor: DVec3) -> Mailboxes {
        let first = Stamp {
            sent: 0,
            arrived: 0,
            anchor,
        };
        // At most one stamp per sender is in use, and one more being given out: reserved now
        // (address space until written) so that a step never allocates, whoever falls silent.
        let most = start.len() + 1;
        let mut stamps = Vec::with_capacity(most);
        stamps.push(first);
        let mut users = Vec::with_capacity(most);
        users.push(start.len() as u32);
        Mailboxes {
            position: start.to_vec(),
            stamp: vec![0; start.len()],
            stamps,
            users,
            free: Vec::with_capacity(most),
            latest: 0,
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

    /// When anyone last heard from sender j.
    #[inline]
    pub fn arrived(&self, j: usize) -> u64 {
        self.stamps[self.stamp[j] as usize].arrived
    }

    /// Sender j's last state is now `position`, sent at `sent`, arrived at `arrived`, with the
    /// anchor at `anchor`: the latest stamp if it is that one (bit for bit), else a new one.
    #[inline]
    pub fn put(&mut self, j: usize, position: DVec3, sent: u64, arrived: u64, anchor: DVec3) {
        let wanted = Stamp {
            sent,
            arrived,
            anchor,
        };
        let latest = self.latest as usize;
        let k = if self.users[latest] > 0 && self.stamps[latest].same(&wanted) {
            self.latest
        } else {
            let k = match self.free.pop() {
                Some(k) => {
                    self.stamps[k as usize] = wanted;
                    k
                }
                None => {
                    self.stamps.push(wanted);
                    self.users.push(0);
                    (self.stamps.len() - 1) as u32
                }
            };
            self.latest = k;
            k
        };
        self.users[k as usize] += 1;
        let old = std::mem::replace(&mut self.stamp[j], k) as usize;
        self.users[old] -= 1;
        if self.users[old] == 0 {
            self.free.push(old as u32);
        }
        self.position[j] = position;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn states_sent_together_share_one_stamp_and_a_stamp_left_unused_is_reused() {
        let start = [DVec3::ZERO, DVec3::X, DVec3::Y];
        let mut m = Mailboxes::new(&start, DVec3::Z);
        let a = DVec3::new(1.0, 2.0, 3.0);
        for t in 1..=50u64 {
            // Member 2 fell silent after iteration 3.
            for j in (0..3).filter(|&j| j != 2 || t <= 3) {
                m.put(j, start[j] + DVec3::X * t as f64, t, t, a * t as f64);
            }
        }
        assert_eq!(
            m.get(0),
            Received {
                sent: 50,
                arrived: 50,
                position: DVec3::X * 50.0,
                anchor: a * 50.0,
            }
        );
        assert_eq!(m.get(2).sent, 3);
        assert_eq!(m.get(2).anchor, a * 3.0);
        assert_eq!(m.arrived(2), 3);
        // Live: member 2's stamp and the latest; the rest came free and were taken again.
        assert!(m.stamps.len() <= 3, "{} stamps", m.stamps.len());
        assert_eq!(m.users.iter().sum::<u32>(), 3);
    }

    #[test]
    fn a_state_with_another_stamp_gets_its_own() {
        let mut m = Mailboxes::new(&[DVec3::ZERO, DVec3::X], DVec3::ZERO);
        m.put(0, DVec3::Z, 5, 7, DVec3::Y);
        m.put(1, DVec3::X, 4, 7, DVec3::Y);
        assert_ne!(m.stamp[0], m.stamp[1]);
        assert_eq!((m.get(0).sent, m.get(1).sent), (5, 4));
        assert_eq!((m.arrived(0), m.arrived(1)), (7, 7));
        assert_eq!(m.get(0).position, DVec3::Z);
        // A signed zero is another anchor: its stamp is not shared.
        m.put(0, DVec3::Z, 8, 8, DVec3::ZERO);
        m.put(1, DVec3::Z, 8, 8, -DVec3::ZERO);
        assert_ne!(m.stamp[0], m.stamp[1]);
        assert_eq!(m.get(1).anchor.x.to_bits(), (-0.0f64).to_bits());
    }
}
