//! The wire format, version 4: every message is a body and the ed25519 signature of the body
//! (its last 64 bytes), little-endian throughout. Two kinds of body share a 36-byte header.
//! Reserved bytes are 0, or the message is malformed.
//!
//! | bytes | field | type |
//! |---|---|---|
//! | 0..4 | magic `ECHL` | 4 ASCII bytes |
//! | 4 | version (4) | u8 |
//! | 5 | kind (1 = state, 2 = tick) | u8 |
//! | 6..8 | reserved, 0 | u16 |
//! | 8..12 | sender: a UAV, or 4294967295 for the swarm's clock | u32 |
//! | 12..20 | sequence number, strictly increasing per sender | u64 |
//! | 20..28 | tick (iteration) | u64 |
//! | 28..36 | the sender's clock when it sent, µs since the Unix epoch | u64 |
//!
//! A **state** (kind 1, 96 bytes + what it says + 64) is one UAV's state after the tick's step:
//!
//! | bytes | field | type |
//! |---|---|---|
//! | 36..60 | position x, y, z | 3 × f64 |
//! | 60..84 | the sender's estimate of the virtual leader x, y, z (NaN: none, LT) | 3 × f64 |
//! | 84..92 | the sender's local formation error φ_i (Eq. 22) | f64 |
//! | 92 | status (0 active, 1 comm_lost, 2 crashed) | u8 |
//! | 93 | phase (0 gathering, 1 flight, 2 arrived) | u8 |
//! | 94..96 | n: the members its saying covers (0: it says nothing more) | u16 |
//!
//! In Python: `struct.unpack("<4sBBHIQQQ3d3ddBBH", payload[:96])`.
//!
//! In distributed coordination a member says more ([`echelon::mission::Saying`]): its estimate
//! of the virtual leader is bytes 60..84, and after byte 96 come
//!
//! | bytes (from 96) | field | type |
//! |---|---|---|
//! | 0..2 | w: its windows' width | u16 |
//! | 2..4 | m: the notices of silence it holds | u16 |
//! | 4.. | its window of E, then of the altitude error (one bucket an iteration of age) | 2w × f64 |
//! | then | for each member, how many iterations before this tick it last knew it heard | n × u32 |
//! | then | over how many links that news came, then its hop distance to each | 2n × u8 |
//! | then | each notice: the member (ascending), the first notice and the deadline | m × (u16, u64, u64) |
//!
//! so the body is 100 + 16w + 6n + 18m bytes long (up to 255 members).
//!
//! A **tick** (kind 2, 40 bytes + the states + 64) is the swarm's clock telling everyone to take
//! the tick's step (the swarm's time source, GPS time in a real swarm). It carries the k states
//! of the previous tick that count as heard, each whole and as its sender signed it, so that a
//! member hears one message a tick instead of one from every other member:
//!
//! | bytes | field | type |
//! |---|---|---|
//! | 36..40 | k | u32 |
//! | 40.. | the states heard, their senders ascending: each its length (u32), body and signature | k × (4 + length) bytes |
//!
//! A tick numbered 2⁶⁴ − 1 is the end of the run.

use echelon::mission::Saying;

/// The format's version, byte 4.
pub const VERSION: u8 = 4;
/// Bytes 0..4.
pub const MAGIC: [u8; 4] = *b"ECHL";
/// A state's signed part, without a saying.
pub const BODY: usize = 96;
/// A whole state message without a saying: the body and its signature.
pub const LENGTH: usize = BODY + SIGNATURE;
/// The longest state message: a saying of 255 members, each noticed, with windows of up to
/// 4,096 iterations (distributed coordination flies up to 64).
pub const LONGEST: usize = BODY + 4 + 16 * 4096 + 24 * 255 + SIGNATURE;
/// A notice not held (`(u64::MAX, u64::MAX)` in a saying's row).
const NEVER: (u64, u64) = (u64::MAX, u64::MAX);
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
#[derive(Clone, Debug, Default, PartialEq)]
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
    /// What it says beside its state in distributed coordination (its estimate is
    /// `virtual_leader`, and the saying's own `estimate` is ignored on the wire).
    pub saying: Option<Box<Saying>>,
}

/// A member's state as the clock relays it: the state and its sender's signature of its body.
#[derive(Clone, Debug, PartialEq)]
pub struct Relayed {
    pub state: State,
    pub signature: [u8; SIGNATURE],
}

impl Relayed {
    /// A whole state message (body and signature) as a tick carries it; `None` unless it is one.
    pub fn from_signed(message: &[u8]) -> Option<Relayed> {
        if !(LENGTH..=LONGEST).contains(&message.len()) {
            return None;
        }
        let body = message.len() - SIGNATURE;
        Some(Relayed {
            state: State::parse(&message[..body])?,
            signature: message[body..].try_into().expect("64 bytes"),
        })
    }

    /// Its length as a tick carries it (body and signature).
    fn length(&self) -> usize {
        self.state.body_length() + SIGNATURE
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

    /// Reads a body; `None` unless it is a whole, well-formed version-4 body.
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
            KIND_STATE if body.len() >= BODY && sender != CLOCK => {
                let virtual_leader = [f64_at(60), f64_at(68), f64_at(76)];
                let n = u16::from_le_bytes([body[94], body[95]]) as usize;
                let saying = match n {
                    0 if body.len() == BODY => None,
                    0 => return None,
                    n => Some(Box::new(parse_saying(
                        &body[BODY..],
                        n,
                        tick,
                        virtual_leader,
                    )?)),
                };
                Some(Message::State(State {
                    uav: sender,
                    seq,
                    tick,
                    time_us,
                    position: [f64_at(36), f64_at(44), f64_at(52)],
                    virtual_leader,
                    phi: f64_at(84),
                    status: body[92],
                    phase: body[93],
                    saying,
                }))
            }
            KIND_TICK if sender == CLOCK && body.len() >= HEADER + 4 => {
                let k = u32_at(36) as usize;
                let mut rest = &body[HEADER + 4..];
                let mut states = Vec::with_capacity(k.min(rest.len() / (4 + LENGTH)));
                for _ in 0..k {
                    let length = u32::from_le_bytes(rest.get(..4)?.try_into().ok()?) as usize;
                    states.push(Relayed::from_signed(rest.get(4..4 + length)?)?);
                    rest = &rest[4 + length..];
                }
                if !rest.is_empty() {
                    return None;
                }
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
        let mut b = Vec::with_capacity(match self {
            Message::State(s) => s.body_length(),
            Message::Tick(_) => HEADER + 4,
        });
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
                let n = s.saying.as_ref().map_or(0, |y| y.alive.len() as u16);
                b.extend_from_slice(&[s.status, s.phase]);
                b.extend_from_slice(&n.to_le_bytes());
                if let Some(y) = &s.saying {
                    write_saying(y, s.tick, &mut b);
                }
            }
            Message::Tick(t) => {
                let length: usize = t.states.iter().map(|r| 4 + r.length()).sum();
                b.reserve(4 + length);
                b.extend_from_slice(&(t.states.len() as u32).to_le_bytes());
                for r in &t.states {
                    b.extend_from_slice(&(r.length() as u32).to_le_bytes());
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
    /// LT has no virtual leader); a saying's windows finite. Receivers drop anything else as
    /// malformed.
    pub fn is_sound(&self) -> bool {
        let v = self.virtual_leader;
        let finite = v.iter().all(|x| x.is_finite());
        let windows = |y: &Saying| y.error.iter().chain(&y.altitude).all(|x| x.is_finite());
        self.position.iter().all(|x| x.is_finite())
            && (finite || v.iter().all(|x| x.is_nan()))
            && self.saying.as_deref().is_none_or(windows)
    }

    /// The signed body.
    pub fn body(&self) -> Vec<u8> {
        Message::State(self.clone()).body()
    }

    /// The body's length: 96 bytes, and what it says (see the module's table).
    pub fn body_length(&self) -> usize {
        self.saying.as_ref().map_or(BODY, |y| {
            let held = y.notice.iter().filter(|&&x| x != NEVER).count();
            BODY + 4 + 16 * y.error.len() + 6 * y.alive.len() + 18 * held
        })
    }

    /// Reads a body; `None` unless it is a version-4 state.
    pub fn parse(body: &[u8]) -> Option<State> {
        match Message::parse(body)? {
            Message::State(s) => Some(s),
            Message::Tick(_) => None,
        }
    }

    /// The sender and tick of a state message (body and signature) without reading the rest;
    /// `None` unless it starts as a version-4 state.
    pub fn peek(message: &[u8]) -> Option<(u32, u64)> {
        let h = message.get(..HEADER)?;
        let ok = h[0..4] == MAGIC && h[4] == VERSION && h[5] == KIND_STATE;
        let u32_at = |k: usize| u32::from_le_bytes(h[k..k + 4].try_into().expect("4 bytes"));
        let u64_at = |k: usize| u64::from_le_bytes(h[k..k + 8].try_into().expect("8 bytes"));
        ok.then(|| (u32_at(8), u64_at(20)))
    }
}

/// A saying of `n` members after byte 96 of a state of `tick` (`estimate`: bytes 60..84);
/// `None` unless `bytes` is exactly one: its windows as wide as its length says, its notices
/// of members in the swarm, ascending.
fn parse_saying(bytes: &[u8], n: usize, tick: u64, estimate: [f64; 3]) -> Option<Saying> {
    let u16_at = |k: usize| u16::from_le_bytes([bytes[k], bytes[k + 1]]) as usize;
    if bytes.len() < 4 || n > 255 {
        return None;
    }
    let (w, m) = (u16_at(0), u16_at(2));
    if w == 0 || m > n || bytes.len() != 4 + 16 * w + 6 * n + 18 * m {
        return None;
    }
    let mut at = 4;
    let mut take = |k: usize| {
        let s = &bytes[at..at + k];
        at += k;
        s
    };
    let u64_of = |c: &[u8]| u64::from_le_bytes(c.try_into().expect("8 bytes"));
    let f64s = |b: &[u8]| -> Vec<f64> {
        b.chunks_exact(8)
            .map(|c| f64::from_bits(u64_of(c)))
            .collect()
    };
    let error = f64s(take(8 * w));
    let altitude = f64s(take(8 * w));
    let alive = (take(4 * n).chunks_exact(4))
        .map(|c| tick.wrapping_sub(u32::from_le_bytes(c.try_into().expect("4 bytes")).into()))
        .collect();
    let hops = take(n).iter().map(|&h| u16::from(h)).collect();
    let reach = take(n).iter().map(|&r| u16::from(r)).collect();
    let mut notice = vec![NEVER; n];
    let mut last = None;
    for e in take(18 * m).chunks_exact(18) {
        let j = u16::from_le_bytes([e[0], e[1]]) as usize;
        if j >= n || last.is_some_and(|l| l >= j) {
            return None;
        }
        last = Some(j);
        notice[j] = (u64_of(&e[2..10]), u64_of(&e[10..18]));
    }
    Some(Saying {
        estimate: glam::DVec3::from_array(estimate),
        error,
        altitude,
        alive,
        hops,
        reach,
        notice,
    })
}

/// The bytes of a saying after byte 96 of a state of `tick` (see the module's table). News
/// older than 2³² − 1 iterations, or more than 255 links away, is written as that old or far.
fn write_saying(y: &Saying, tick: u64, b: &mut Vec<u8>) {
    let held: Vec<(usize, &(u64, u64))> = y
        .notice
        .iter()
        .enumerate()
        .filter(|(_, x)| **x != NEVER)
        .collect();
    b.extend_from_slice(&(y.error.len() as u16).to_le_bytes());
    b.extend_from_slice(&(held.len() as u16).to_le_bytes());
    for v in y.error.iter().chain(&y.altitude) {
        b.extend_from_slice(&v.to_le_bytes());
    }
    for a in &y.alive {
        let age = u32::try_from(tick.saturating_sub(*a)).unwrap_or(u32::MAX);
        b.extend_from_slice(&age.to_le_bytes());
    }
    b.extend(y.hops.iter().chain(&y.reach).map(|&h| h.min(255) as u8));
    for (j, (first, deadline)) in held {
        b.extend_from_slice(&(j as u16).to_le_bytes());
        b.extend_from_slice(&first.to_le_bytes());
        b.extend_from_slice(&deadline.to_le_bytes());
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
            saying: None,
        }
    }

    fn saying() -> Saying {
        Saying {
            estimate: glam::DVec3::new(0.1, 0.2, 5.0),
            error: vec![0.02, 0.0, -0.0, 1e-300],
            altitude: vec![0.5, 0.25, 0.0, 3.0],
            alive: vec![16, 17, 0],
            hops: vec![1, 0, 3],
            reach: vec![1, 0, 3],
            notice: vec![(14, 20), (u64::MAX, u64::MAX), (u64::MAX, u64::MAX)],
        }
    }

    #[test]
    fn a_state_survives_the_round_trip_bit_for_bit() {
        let s = sample();
        assert_eq!(s.body().len(), BODY);
        assert_eq!(State::parse(&s.body()), Some(s.clone()));
        // What a member says too, its estimate the state's virtual leader.
        let said = State {
            saying: Some(Box::new(saying())),
            ..s.clone()
        };
        let body = said.body();
        assert_eq!(body.len(), 100 + 16 * 4 + 6 * 3 + 18);
        assert_eq!(body.len(), said.body_length());
        let back = State::parse(&body).unwrap();
        assert_eq!(back, said);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        let y = back.saying.unwrap();
        assert_eq!(bits(&y.error), bits(&saying().error));
        assert_eq!(State::peek(&body), Some((3, 17)));
        // A saying cut short, or longer than it says, or with its reserved bytes set, is none.
        assert!(State::parse(&body[..body.len() - 2]).is_none());
        assert!(State::parse(&[body.as_slice(), &[0; 8]].concat()).is_none());
        // Notices of members past the swarm, or out of order, make no saying.
        let mut past = body.clone();
        let at = body.len() - 18;
        past[at..at + 2].copy_from_slice(&3u16.to_le_bytes());
        assert!(State::parse(&past).is_none());
        // A saying of non-finite windows is not sound.
        let mut bad = said.clone();
        bad.saying.as_mut().unwrap().error[1] = f64::NAN;
        assert!(!State::parse(&bad.body()).unwrap().is_sound());
        assert!(said.is_sound());
        let odd = State {
            position: [f64::MIN_POSITIVE, -0.0, 1e300],
            ..s.clone()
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
        assert_eq!(body.len(), 40 + 3 * (4 + 160));
        // Each relayed state is its length, then its sender's message byte for byte: body,
        // then signature.
        assert_eq!(body[40 + 164..40 + 168], 160u32.to_le_bytes());
        assert_eq!(&body[40 + 168..40 + 168 + BODY], relayed(2).state.body());
        assert_eq!(&body[40 + 168 + BODY..40 + 328], &[2u8; SIGNATURE]);
        assert_eq!(Message::parse(&body), Some(Message::Tick(t.clone())));
        assert_eq!(t.heard().collect::<Vec<_>>(), [0, 2, 5]);
        assert!(t.lists(2) && !t.lists(3));
        // States longer or shorter than their count, or out of order, make no tick.
        assert!(Message::parse(&body[..body.len() - LENGTH]).is_none());
        assert!(Message::parse(&[body.as_slice(), &[0; LENGTH]].concat()).is_none());
        // A state with a saying rides whole, its length before it.
        let mut long = relayed(4);
        long.state.saying = Some(Box::new(saying()));
        let with = Tick {
            states: vec![relayed(0), long.clone()],
            ..t.clone()
        };
        let b = Message::Tick(with.clone()).body();
        assert_eq!(
            b.len(),
            40 + 4 + 160 + 4 + long.state.body_length() + SIGNATURE
        );
        assert_eq!(Message::parse(&b), Some(Message::Tick(with)));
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
        assert_eq!(b[4], 4);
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
