//! The wire format, version 1: one message per UAV per tick.
//!
//! | bytes | field | type |
//! |---|---|---|
//! | 0..4 | magic `ECHL` | 4 ASCII bytes |
//! | 4 | version (1) | u8 |
//! | 5 | kind (1 = state) | u8 |
//! | 6..8 | reserved, 0 | u16 |
//! | 8..12 | sender UAV | u32 |
//! | 12..20 | sequence number, strictly increasing per sender | u64 |
//! | 20..28 | tick (iteration) | u64 |
//! | 28..52 | position x, y, z | 3 × f64 |
//! | 52..76 | the sender's estimate of the virtual leader x, y, z | 3 × f64 |
//! | 76..84 | the sender's local formation error φ_i (Eq. 22) | f64 |
//! | 84 | status (0 active, 1 comm_lost, 2 crashed) | u8 |
//! | 85 | phase (0 gathering, 1 flight, 2 arrived) | u8 |
//! | 86..88 | reserved, 0 | u16 |
//! | 88..152 | ed25519 signature of bytes 0..88 | 64 bytes |
//!
//! All little-endian. In Python: `struct.unpack("<4sBBHIQQ3d3ddBBH", payload[:88])`.

/// The format's version, byte 4.
pub const VERSION: u8 = 1;
/// Bytes 0..4.
pub const MAGIC: [u8; 4] = *b"ECHL";
/// The signed part.
pub const BODY: usize = 88;
/// A whole message: the body and its signature.
pub const LENGTH: usize = BODY + 64;

const KIND_STATE: u8 = 1;

/// One UAV's state at a tick, as it broadcasts it (the default: all zero).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct State {
    pub uav: u32,
    pub seq: u64,
    pub tick: u64,
    pub position: [f64; 3],
    pub virtual_leader: [f64; 3],
    pub phi: f64,
    pub status: u8,
    pub phase: u8,
}

impl State {
    /// The signed body (bytes 0..88).
    pub fn body(&self) -> [u8; BODY] {
        let mut b = [0u8; BODY];
        b[0..4].copy_from_slice(&MAGIC);
        b[4] = VERSION;
        b[5] = KIND_STATE;
        b[8..12].copy_from_slice(&self.uav.to_le_bytes());
        b[12..20].copy_from_slice(&self.seq.to_le_bytes());
        b[20..28].copy_from_slice(&self.tick.to_le_bytes());
        for (k, v) in self.position.iter().chain(&self.virtual_leader).enumerate() {
            b[28 + 8 * k..36 + 8 * k].copy_from_slice(&v.to_le_bytes());
        }
        b[76..84].copy_from_slice(&self.phi.to_le_bytes());
        b[84] = self.status;
        b[85] = self.phase;
        b
    }

    /// Reads a body; `None` unless it is a version-1 state message.
    pub fn parse(body: &[u8]) -> Option<State> {
        if body.len() != BODY || body[0..4] != MAGIC || body[4] != VERSION || body[5] != KIND_STATE
        {
            return None;
        }
        let u64_at = |k: usize| u64::from_le_bytes(body[k..k + 8].try_into().expect("8 bytes"));
        let f64_at = |k: usize| f64::from_bits(u64_at(k));
        Some(State {
            uav: u32::from_le_bytes(body[8..12].try_into().expect("4 bytes")),
            seq: u64_at(12),
            tick: u64_at(20),
            position: [f64_at(28), f64_at(36), f64_at(44)],
            virtual_leader: [f64_at(52), f64_at(60), f64_at(68)],
            phi: f64_at(76),
            status: body[84],
            phase: body[85],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> State {
        State {
            uav: 3,
            seq: 41,
            tick: 17,
            position: [1.5, -2.25, 5.0],
            virtual_leader: [0.1, 0.2, 5.0],
            phi: 0.0125,
            status: 0,
            phase: 1,
        }
    }

    #[test]
    fn a_state_survives_the_round_trip_bit_for_bit() {
        let s = sample();
        assert_eq!(State::parse(&s.body()), Some(s));
        let odd = State {
            position: [f64::MIN_POSITIVE, -0.0, 1e300],
            ..s
        };
        assert_eq!(
            State::parse(&odd.body()).unwrap().position[1].to_bits(),
            (-0.0f64).to_bits()
        );
    }

    #[test]
    fn the_layout_is_the_documented_one() {
        let b = sample().body();
        assert_eq!(&b[0..4], b"ECHL");
        assert_eq!(b[4], 1);
        assert_eq!(u32::from_le_bytes(b[8..12].try_into().unwrap()), 3);
        assert_eq!(u64::from_le_bytes(b[12..20].try_into().unwrap()), 41);
        assert_eq!(f64::from_le_bytes(b[36..44].try_into().unwrap()), -2.25);
        assert_eq!(f64::from_le_bytes(b[76..84].try_into().unwrap()), 0.0125);
        assert_eq!(b[85], 1);
    }

    #[test]
    fn other_versions_and_kinds_and_lengths_are_not_states() {
        let mut b = sample().body();
        assert!(State::parse(&b[..BODY - 1]).is_none());
        b[4] = 2;
        assert!(State::parse(&b).is_none());
        b[4] = VERSION;
        b[5] = 9;
        assert!(State::parse(&b).is_none());
        b[5] = 1;
        b[0] = b'X';
        assert!(State::parse(&b).is_none());
    }
}
