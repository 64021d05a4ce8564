//! The wire format, version 3: every message is a body and the ed25519 signature of the body
//! (its last 64 bytes), little-endian throughout. Two kinds of body share a 36-byte header.
//! Reserved bytes are 0, or the message is malformed.
//!
//! | bytes | field | type |
//! |---|---|---|
//! | 0..4 | magic `ECHL` | 4 ASCII bytes |
//! | 4 | version (3) | u8 |
//! | 5 | kind (1 = state, 2 = tick) | u8 |
//! | 6..8 | reserved, 0 | u16 |
//! | 8..12 | sender: a UAV, or 4294967295 for the swarm's clock | u32 |
//! | 12..20 | sequence number, strictly increasing per sender | u64 |
//! | 20..28 | tick (iteration) | u64 |
//! | 28..36 | the sender's clock when it sent, µs since the Unix epoch | u64 |
//!
//! A **state** (kind 1, 96 bytes + 64) is one UAV's state after the tick's step:
//!
//! | bytes | field | type |
//! |---|---|---|
//! | 36..60 | position x, y, z | 3 × f64 |
//! | 60..84 | the sender's estimate of the virtual leader x, y, z (NaN: none, LT) | 3 × f64 |
//! | 84..92 | the sender's local formation error φ_i (Eq. 22) | f64 |
//! | 92 | status (0 active, 1 comm_lost, 2 crashed) | u8 |
//! | 93 | phase (0 gathering, 1 flight, 2 arrived) | u8 |
//! | 94..96 | reserved, 0 | u16 |
//!
//! In Python: `struct.unpack("<4sBBHIQQQ3d3ddBBH", payload[:96])`.
//!
//! A **tick** (kind 2, 40 + 160k bytes + 64) is the swarm's clock telling everyone to take the
//! tick's step (the swarm's time source, GPS time in a real swarm). It carries the k states of
//! the previous tick that count as heard, each whole and as its sender signed it, so that a
//! member hears one message a tick instead of one from every other member:
//!
//! | bytes | field | type |
//! |---|---|---|
//! | 36..40 | k | u32 |
//! | 40..40+160k | the states heard, their senders ascending: body and signature each | k × 160 bytes |
//!
//! A tick numbered 2⁶⁴ − 1 is the end of the run.

/// The format's version, byte 4.
pub const VERSION: u8 = 3;
/// Bytes 0..4.
pub const MAGIC: [u8; 4] = *b"ECHL";
/// A state's signed part.
pub const BODY: usize = 96;
/// A whole state message: the body and its signature.
pub const LENGTH: usize = BODY + SIGNATURE;
/// The signature after every body.
pub const SIGNATURE: usize = 64;
/// The sender number of the swarm's clock.
pub const CLOCK: u32 = u32::MAX;
/// The tick number that ends a run.
pub const END: u64 = u64::MAX;

const HEADER: usize = 36;
const KIND_STATE: u8 = 1;
const KIND_TICK: u8 = 2;

/// One UAV's state at a tick, as it broadcasts it (the default: all zero).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct State {
    pub uav: u32,
    pub seq: u64,
    pub tick: u64,
    pub time_us: u64,
    pub position: [f64; 3],
    pub virtual_leader: [f64; 3],
    pub phi: f64,
    pub status: u8,
    pub phase: u8,
}

/// A member's state as the clock relays it: the state and its sender's signature of its body.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Relayed {
    pub state: State,
    pub signature: [u8; SIGNATURE],
}

impl Relayed {
    /// A whole state message (body and signature) as a tick carries it; `None` unless it is one.
    pub fn from_signed(message: &[u8]) -> Option<Relayed> {
        if message.len() != LENGTH {
            return None;
        }
        Some(Relayed {
            state: State::parse(&message[..BODY])?,
            signature: message[BODY..].try_into().expect("64 bytes"),
        })
    }
}

/// The clock's word to take a tick's step.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Tick {
    pub seq: u64,
    pub tick: u64,
    pub time_us: u64,
    /// The states of the previous tick that count as heard, their senders ascending.
    pub states: Vec<Relayed>,
}

impl Tick {
    /// The UAVs whose states of the previous tick count as heard, ascending.
    pub fn heard(&self) -> impl Iterator<Item = u32> + '_ {
        self.states.iter().map(|r| r.state.uav)
    }

    /// Whether `uav`'s state of the previous tick counts as heard.
    pub fn lists(&self, uav: u32) -> bool {
        self.states
            .binary_search_by_key(&uav, |r| r.state.uav)
            .is_ok()
    }
}

/// A parsed body.
#[derive(Clone, Debug, PartialEq)]
pub enum Message {
    State(State),
    Tick(Tick),
}

impl Message {
    pub fn sender(&self) -> u32 {
        match self {
            Message::State(s) => s.uav,
            Message::Tick(_) => CLOCK,
        }
    }

    pub fn seq(&self) -> u64 {
        match self {
            Message::State(s) => s.seq,
            Message::Tick(t) => t.seq,
        }
    }

    /// Reads a body; `None` unless it is a whole, well-formed version-3 body.
    pub fn parse(body: &[u8]) -> Option<Message> {
        if body.len() < HEADER || body[0..4] != MAGIC || body[4] != VERSION || body[6..8] != [0, 0]
        {
            return None;
        }
        let u32_at = |k: usize| u32::from_le_bytes(body[k..k + 4].try_into().expect("4 bytes"));
        let u64_at = |k: usize| u64::from_le_bytes(body[k..k + 8].try_into().expect("8 bytes"));
        let f64_at = |k: usize| f64::from_bits(u64_at(k));
        let (sender, seq, tick, time_us) = (u32_at(8), u64_at(12), u64_at(20), u64_at(28));
        match body[5] {
            KIND_STATE if body.len() == BODY && sender != CLOCK && body[94..96] == [0, 0] => {
                Some(Message::State(State {
                    uav: sender,
                    seq,
                    tick,
                    time_us,
                    position: [f64_at(36), f64_at(44), f64_at(52)],
                    virtual_leader: [f64_at(60), f64_at(68), f64_at(76)],
                    phi: f64_at(84),
                    status: body[92],
                    phase: body[93],
                }))
            }
            KIND_TICK if sender == CLOCK && body.len() >= HEADER + 4 => {
                let k = u32_at(36) as usize;
                if body.len() != HEADER + 4 + LENGTH * k {
                    return None;
                }
                let states = body[HEADER + 4..]
                    .chunks_exact(LENGTH)
                    .map(Relayed::from_signed)
                    .collect::<Option<Vec<Relayed>>>()?;
                if !states.windows(2).all(|w| w[0].state.uav < w[1].state.uav) {
                    return None;
                }
                Some(Message::Tick(Tick {
                    seq,
                    tick,
                    time_us,
                    states,
                }))
            }
            _ => None,
        }
    }

    /// The body, to be signed.
    pub fn body(&self) -> Vec<u8> {
        let (kind, sender, seq, tick, time_us) = match self {
            Message::State(s) => (KIND_STATE, s.uav, s.seq, s.tick, s.time_us),
            Message::Tick(t) => (KIND_TICK, CLOCK, t.seq, t.tick, t.time_us),
        };
        let mut b = Vec::with_capacity(BODY);
        b.extend_from_slice(&MAGIC);
        b.extend_from_slice(&[VERSION, kind, 0, 0]);
        b.extend_from_slice(&sender.to_le_bytes());
        b.extend_from_slice(&seq.to_le_bytes());
        b.extend_from_slice(&tick.to_le_bytes());
        b.extend_from_slice(&time_us.to_le_bytes());
        match self {
            Message::State(s) => {
                for v in s.position.iter().chain(&s.virtual_leader).chain([&s.phi]) {
                    b.extend_from_slice(&v.to_le_bytes());
                }
                b.extend_from_slice(&[s.status, s.phase, 0, 0]);
            }
            Message::Tick(t) => {
                b.reserve(4 + LENGTH * t.states.len());
                b.extend_from_slice(&(t.states.len() as u32).to_le_bytes());
                for r in &t.states {
                    b.extend_from_slice(&r.state.body());
                    b.extend_from_slice(&r.signature);
                }
            }
        }
        b
    }
}

impl State {
    /// A position that is a position, and a leader estimate that is one or is none (all NaN:
    /// LT has no virtual leader). Receivers drop anything else as malformed.
    pub fn is_sound(&self) -> bool {
        let v = self.virtual_leader;
        self.position.iter().all(|x| x.is_finite())
            && (v.iter().all(|x| x.is_finite()) || v.iter().all(|x| x.is_nan()))
    }

    /// The signed body (bytes 0..96).
    pub fn body(&self) -> Vec<u8> {
        Message::State(*self).body()
    }

    /// Reads a body; `None` unless it is a version-3 state.
    pub fn parse(body: &[u8]) -> Option<State> {
        match Message::parse(body)? {
            Message::State(s) => Some(s),
            Message::Tick(_) => None,
        }
    }
}

/// Microseconds since the Unix epoch by this machine's clock.
pub fn now_us() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as u64)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> State {
        State {
            uav: 3,
            seq: 41,
            tick: 17,
            time_us: 1_700_000_000_000_001,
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
        assert_eq!(s.body().len(), BODY);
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

    fn relayed(uav: u32) -> Relayed {
        Relayed {
            state: State { uav, ..sample() },
            signature: [uav as u8; SIGNATURE],
        }
    }

    #[test]
    fn a_tick_survives_the_round_trip_with_the_states_it_carries_as_signed() {
        let t = Tick {
            seq: 5,
            tick: 9,
            time_us: 12,
            states: vec![relayed(0), relayed(2), relayed(5)],
        };
        let body = Message::Tick(t.clone()).body();
        assert_eq!(body.len(), 40 + 3 * 160);
        // Each relayed state is its sender's message byte for byte: body, then signature.
        assert_eq!(&body[40 + 160..40 + 160 + BODY], relayed(2).state.body());
        assert_eq!(&body[40 + 160 + BODY..40 + 320], &[2u8; SIGNATURE]);
        assert_eq!(Message::parse(&body), Some(Message::Tick(t.clone())));
        assert_eq!(t.heard().collect::<Vec<_>>(), [0, 2, 5]);
        assert!(t.lists(2) && !t.lists(3));
        // States longer or shorter than their count, or out of order, make no tick.
        assert!(Message::parse(&body[..body.len() - LENGTH]).is_none());
        assert!(Message::parse(&[body.as_slice(), &[0; LENGTH]].concat()).is_none());
        let shuffled = Tick {
            states: vec![relayed(2), relayed(0)],
            ..t.clone()
        };
        assert!(Message::parse(&Message::Tick(shuffled).body()).is_none());
        let twice = Tick {
            states: vec![relayed(2), relayed(2)],
            ..t
        };
        assert!(Message::parse(&Message::Tick(twice).body()).is_none());
    }

    #[test]
    fn reserved_bytes_must_be_zero() {
        let mut b = sample().body();
        b[7] = 1;
        assert!(State::parse(&b).is_none());
        let mut b = sample().body();
        b[95] = 1;
        assert!(State::parse(&b).is_none());
    }

    #[test]
    fn the_layout_is_the_documented_one() {
        let b = sample().body();
        assert_eq!(&b[0..4], b"ECHL");
        assert_eq!(b[4], 3);
        assert_eq!(u32::from_le_bytes(b[8..12].try_into().unwrap()), 3);
        assert_eq!(u64::from_le_bytes(b[12..20].try_into().unwrap()), 41);
        assert_eq!(
            u64::from_le_bytes(b[28..36].try_into().unwrap()),
            1_700_000_000_000_001
        );
        assert_eq!(f64::from_le_bytes(b[44..52].try_into().unwrap()), -2.25);
        assert_eq!(f64::from_le_bytes(b[84..92].try_into().unwrap()), 0.0125);
        assert_eq!(b[93], 1);
    }

    #[test]
    fn other_versions_and_kinds_and_lengths_are_not_messages() {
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
        // A state claiming to come from the clock, or a tick from a UAV, is neither.
        let mut clock = sample();
        clock.uav = CLOCK;
        assert!(Message::parse(&clock.body()).is_none());
        let mut tick = Message::Tick(Tick::default()).body();
        tick[8..12].copy_from_slice(&3u32.to_le_bytes());
        assert!(Message::parse(&tick).is_none());
    }
}
