//! What everyone knows of each sender with perfect links (SPEC 3): its last state, carried
//! forward by the virtual leader's steps since it was sent, read from the mailboxes or from a
//! list.

use glam::DVec3;

use super::{Links, Radio};

/// How far a state sent with the anchor at `anchor` is carried when the virtual leader is at
/// `by` (if states are carried by its steps): the one subtraction every carried state takes.
#[inline]
pub(crate) fn carry(by: Option<DVec3>, anchor: DVec3) -> DVec3 {
    match by {
        Some(vl) => vl - anchor,
        None => DVec3::ZERO,
    }
}

/// With perfect links, what everyone knows of each sender now: its last position, carried
/// forward by the virtual leader's steps since it was sent. Read from the mailboxes on demand
/// (a list of them would take 24 bytes a member), or from a list where that costs little.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Known<'a>(Source<'a>);

#[derive(Clone, Copy, Debug)]
enum Source<'a> {
    /// Each sender's last position and the number of its stamp, and each stamp's carry (from
    /// [`Radio::carry`]). Each carry is the subtraction carrying a state on its own makes, so
    /// a read is that sum, bit for bit; the senders of an iteration share a stamp, which keeps
    /// the table small.
    Carried {
        position: &'a [DVec3],
        stamp: &'a [u32],
        carry: &'a [DVec3],
    },
    Listed(&'a [DVec3]),
}

impl<'a> Known<'a> {
    /// What everyone knows, listed by sender (as [`Known::at`] gives it).
    pub fn listed(known: &'a [DVec3]) -> Known<'a> {
        Known(Source::Listed(known))
    }

    /// Where everyone knows sender j to be.
    #[inline]
    pub fn at(&self, j: usize) -> DVec3 {
        match self.0 {
            Source::Carried {
                position,
                stamp,
                carry,
            } => position[j] + carry[stamp[j] as usize],
            Source::Listed(known) => known[j],
        }
    }

    /// The list, if it is one.
    #[inline]
    pub fn as_list(&self) -> Option<&'a [DVec3]> {
        match self.0 {
            Source::Listed(known) => Some(known),
            Source::Carried { .. } => None,
        }
    }

    /// How many senders.
    pub fn len(&self) -> usize {
        match self.0 {
            Source::Carried { position, .. } => position.len(),
            Source::Listed(known) => known.len(),
        }
    }
}

/// Each stamp's carry, as [`Radio::carry`] found it, and for which state of the mailboxes: a
/// transmission after it may add stamps or renumber them, and a read through it would then
/// be wrong.
#[derive(Clone, Debug, Default)]
pub(crate) struct Carry {
    table: Vec<DVec3>,
    generation: u64,
}

impl Radio {
    /// With perfect links, each stamp's carry by `by` (the virtual leader now, if received
    /// states are carried by its steps: it less the stamp's anchor) into `carry`, for
    /// [`Radio::known`] until the next transmission.
    pub(crate) fn carry(&self, by: Option<DVec3>, carry: &mut Carry) {
        carry.table.clear();
        if let Links::Perfect(last) = &self.links {
            // Room for as many stamps as the table holds, so that a steady step allocates nothing.
            carry.table.reserve(last.room());
            carry
                .table
                .extend(last.anchors().map(|anchor| self::carry(by, anchor)));
            carry.generation = last.generation();
        }
    }

    /// With perfect links, what everyone knows of each sender by `carry`; `None` for imperfect
    /// ones. Panics if the mailboxes have changed since `carry` was found (a caller's bug:
    /// the reads would be wrong).
    pub(crate) fn known<'a>(&'a self, carry: &'a Carry) -> Option<Known<'a>> {
        match &self.links {
            Links::Perfect(last) => {
                assert_eq!(
                    carry.generation,
                    last.generation(),
                    "the stamps' carries were found before the last transmission"
                );
                let (position, stamp) = last.senders();
                Some(Known(Source::Carried {
                    position,
                    stamp,
                    carry: &carry.table,
                }))
            }
            Links::Lossy { .. } => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::Comm;
    use super::*;

    #[test]
    fn what_everyone_knows_is_each_state_carried_on_its_own_bit_for_bit() {
        let n = 100;
        let start: Vec<DVec3> = (0..n)
            .map(|k| DVec3::new(0.1 * k as f64, -0.0, 5.0))
            .collect();
        let mut r = Radio::new(Comm::default(), 1, &start, DVec3::new(0.3, -0.0, 5.0));
        let room = |r: &Radio| match &r.links {
            Links::Perfect(last) => last.room(),
            Links::Lossy { .. } => unreachable!("perfect links"),
        };
        let first_room = room(&r);
        // The anchor moves by steps that do not sum exactly; member j falls silent after
        // iteration j, so the members carry many stamps (the table compacts, then grows).
        let anchor = |t: u64| DVec3::new(0.3 + 0.1 * t as f64, 0.7 / (t as f64 + 3.0), 5.0);
        let mut carry = Carry::default();
        for t in 1..=300u64 {
            let at: Vec<DVec3> = (0..n)
                .map(|k| start[k] + DVec3::new(0.013, -0.007, 0.0) * t as f64)
                .collect();
            r.transmit(t, &at, anchor(t), |j| t <= j as u64, |_| true);
            for by in [None, Some(anchor(t) + DVec3::new(0.05, 0.02, 0.0))] {
                r.carry(by, &mut carry);
                let known = r.known(&carry).expect("perfect links");
                assert_eq!(known.len(), n);
                for j in 0..n {
                    let m = r.heard(j, j).unwrap();
                    let one = m.position + by.map_or(DVec3::ZERO, |vl| vl - m.anchor);
                    let bits = |p: DVec3| p.to_array().map(f64::to_bits);
                    assert_eq!(bits(known.at(j)), bits(one), "iteration {t}, member {j}");
                }
            }
        }
        assert!(room(&r) > first_room, "the stamps' table grew");
        // A carry found before a transmission is not read through.
        r.transmit(301, &start, DVec3::ZERO, |_| true, |_| true);
        let stale = std::panic::catch_unwind(|| r.known(&carry).map(|k| k.at(0)));
        assert!(stale.is_err(), "a stale carry is refused");
        let lossy = Comm {
            loss: 0.1,
            ..Comm::default()
        };
        let r = Radio::new(lossy, 1, &start, DVec3::ZERO);
        assert!(
            r.known(&Carry::default()).is_none(),
            "no one knowledge for all over lossy links"
        );
    }
}
