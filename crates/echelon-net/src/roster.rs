//! The swarm's keys: every agent signs each message it sends; every receiver checks it
//! against the roster of public keys that `echelon swarm` writes into the run directory.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use echelon::output::{AtomicFile, write_atomic};
use ed25519_dalek::{Signature, Signer, SigningKey, VerifyingKey};
use serde::{Deserialize, Serialize};

use crate::wire::{CLOCK, Message, SIGNATURE, State, Tick};

#[derive(Debug, thiserror::Error)]
pub enum RosterError {
    #[error("{path}: {reason}")]
    File { path: PathBuf, reason: String },
    /// Writing one of the roster's files failed; the error names the file.
    #[error("{0}")]
    Write(std::io::Error),
    #[error("no randomness for keys: {0}")]
    Random(String),
}

fn file_error(path: &Path, reason: impl ToString) -> RosterError {
    RosterError::File {
        path: path.to_path_buf(),
        reason: reason.to_string(),
    }
}

/// `roster.json`: the run's name, each UAV's public key (hex) by UAV number, and the clock's.
#[derive(Serialize, Deserialize)]
struct RosterFile {
    version: u32,
    run: String,
    keys: Vec<String>,
    clock: String,
}

/// The swarm's public keys, by UAV number, and the key of its clock (the launcher's).
#[derive(Clone, Debug)]
pub struct Roster {
    pub run: String,
    keys: Vec<VerifyingKey>,
    clock: VerifyingKey,
}

impl Roster {
    /// Makes a key pair per UAV and one for the clock from the system's randomness; writes
    /// `roster.json` (public keys) and `keys/<uav>.secret`, `keys/clock.secret` (the signing
    /// keys, hex, owner-only) into `dir`.
    pub fn create(dir: &Path, run: &str, count: usize) -> Result<Roster, RosterError> {
        let secrets = dir.join("keys");
        fs::create_dir_all(&secrets).map_err(|e| file_error(&secrets, e))?;
        let new_key = |path: &Path| -> Result<VerifyingKey, RosterError> {
            let mut secret = [0u8; 32];
            getrandom::fill(&mut secret).map_err(|e| RosterError::Random(e.to_string()))?;
            write_private(path, &hex(&secret))?;
            Ok(SigningKey::from_bytes(&secret).verifying_key())
        };
        let keys = (0..count as u32)
            .map(|uav| new_key(&secret_path(dir, uav)))
            .collect::<Result<Vec<_>, _>>()?;
        let roster = Roster {
            run: run.to_string(),
            keys,
            clock: new_key(&secret_path(dir, CLOCK))?,
        };
        let file = RosterFile {
            version: 2,
            run: run.to_string(),
            keys: roster.keys.iter().map(|k| hex(k.as_bytes())).collect(),
            clock: hex(roster.clock.as_bytes()),
        };
        let path = dir.join("roster.json");
        let text = serde_json::to_string_pretty(&file).map_err(|e| file_error(&path, e))?;
        // A reader never sees half a roster.
        write_atomic(&path, |w| w.write_all(text.as_bytes())).map_err(RosterError::Write)?;
        Ok(roster)
    }

    /// Reads `roster.json` from a run directory.
    pub fn load(dir: &Path) -> Result<Roster, RosterError> {
        let path = dir.join("roster.json");
        let text = fs::read_to_string(&path).map_err(|e| file_error(&path, e))?;
        let file: RosterFile = serde_json::from_str(&text).map_err(|e| file_error(&path, e))?;
        if file.version != 2 {
            return Err(file_error(
                &path,
                format!("version {} (this build reads 2)", file.version),
            ));
        }
        let key = |name: String, h: &str| {
            let bytes = unhex::<32>(h)
                .ok_or_else(|| file_error(&path, format!("{name}: not 32 hex bytes")))?;
            VerifyingKey::from_bytes(&bytes).map_err(|e| file_error(&path, format!("{name}: {e}")))
        };
        let keys = file
            .keys
            .iter()
            .enumerate()
            .map(|(uav, h)| key(format!("keys[{uav}]"), h))
            .collect::<Result<_, _>>()?;
        Ok(Roster {
            clock: key("clock".into(), &file.clock)?,
            run: file.run,
            keys,
        })
    }

    pub fn len(&self) -> usize {
        self.keys.len()
    }

    pub fn is_empty(&self) -> bool {
        self.keys.is_empty()
    }

    /// The key of a sender: a UAV, or [`CLOCK`].
    pub fn key(&self, sender: u32) -> Option<&VerifyingKey> {
        match sender {
            CLOCK => Some(&self.clock),
            uav => self.keys.get(uav as usize),
        }
    }
}

fn secret_path(dir: &Path, sender: u32) -> PathBuf {
    let name = match sender {
        CLOCK => "clock".to_string(),
        uav => uav.to_string(),
    };
    dir.join("keys").join(format!("{name}.secret"))
}

/// One sender's side (an agent's, or the clock's): its key and its sequence numbers.
pub struct Sender {
    uav: u32,
    key: SigningKey,
    seq: u64,
}

impl Sender {
    /// The signing key of UAV `uav` (or of the [`CLOCK`]) from the run directory.
    pub fn load(dir: &Path, uav: u32) -> Result<Sender, RosterError> {
        let path = secret_path(dir, uav);
        let text = fs::read_to_string(&path).map_err(|e| file_error(&path, e))?;
        let secret =
            unhex::<32>(text.trim()).ok_or_else(|| file_error(&path, "not 32 hex bytes"))?;
        Ok(Sender::new(uav, SigningKey::from_bytes(&secret)))
    }

    pub fn new(uav: u32, key: SigningKey) -> Sender {
        Sender { uav, key, seq: 0 }
    }

    /// The signed message for `state`, stamped with this sender's number and its next
    /// sequence number.
    pub fn seal(&mut self, state: State) -> Vec<u8> {
        self.seq += 1;
        let state = State {
            uav: self.uav,
            seq: self.seq,
            ..state
        };
        self.sign(Message::State(state))
    }

    /// The signed tick (the clock's), stamped with the next sequence number.
    pub fn seal_tick(&mut self, tick: Tick) -> Vec<u8> {
        self.seq += 1;
        let seq = self.seq;
        self.sign(Message::Tick(Tick { seq, ..tick }))
    }

    fn sign(&self, message: Message) -> Vec<u8> {
        let mut out = message.body();
        let signature = self.key.sign(&out).to_bytes();
        out.extend_from_slice(&signature);
        out
    }
}

/// Why a message was dropped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Rejected {
    /// Not a version-3 message of the right length, or a tick relaying an unsound state or one
    /// from outside the roster.
    Malformed,
    /// A body with no signature.
    Unsigned,
    /// From a UAV the roster does not list.
    UnknownKey,
    /// The signature does not verify against the sender's key (a forgery, or corrupted).
    BadSignature,
    /// A sequence number not above the last accepted from that sender (a replay).
    Replayed,
}

/// How many messages of each kind a receiver saw.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Counts {
    pub accepted: u64,
    pub malformed: u64,
    pub unsigned: u64,
    pub unknown_key: u64,
    pub bad_signature: u64,
    pub replayed: u64,
}

/// A receiver's check of everything it hears, against the roster.
pub struct Guard {
    roster: Roster,
    /// The last sequence number accepted from each UAV, then from the clock.
    last: Vec<Option<u64>>,
    pub counts: Counts,
}

impl Guard {
    pub fn new(roster: Roster) -> Guard {
        let last = vec![None; roster.len() + 1];
        Guard {
            roster,
            last,
            counts: Counts::default(),
        }
    }

    /// The message in `payload` if it is well formed, signed by its sender's key and newer
    /// than anything accepted from that sender; else why not (and it is counted).
    pub fn accept(&mut self, payload: &[u8]) -> Result<Message, Rejected> {
        let result = self.check(payload);
        self.count(&result);
        result
    }

    /// What [`Guard::accept`] says of each payload, in order, with the signatures verified as
    /// one batch: about twice as fast per signature as one by one (a member's process checks
    /// every other member's state every tick). A batch that fails verification is checked one
    /// by one to find the forgeries.
    pub fn accept_all(&mut self, payloads: &[Vec<u8>]) -> Vec<Result<Message, Rejected>> {
        let parsed: Vec<Result<Message, Rejected>> =
            payloads.iter().map(|p| self.parse_signed(p)).collect();
        let signed: Vec<usize> = (0..payloads.len()).filter(|&k| parsed[k].is_ok()).collect();
        let split = |k: usize| payloads[k].len() - SIGNATURE;
        let bodies: Vec<&[u8]> = signed.iter().map(|&k| &payloads[k][..split(k)]).collect();
        let signatures: Vec<Signature> = signed
            .iter()
            .map(|&k| Signature::from_bytes(payloads[k][split(k)..].try_into().expect("64 bytes")))
            .collect();
        let keys: Vec<VerifyingKey> = signed
            .iter()
            .map(|&k| {
                let sender = parsed[k].as_ref().expect("signed").sender();
                *self.roster.key(sender).expect("parse_signed checked")
            })
            .collect();
        let all_good = ed25519_dalek::verify_batch(&bodies, &signatures, &keys).is_ok();
        let mut good = vec![false; payloads.len()];
        for (i, &k) in signed.iter().enumerate() {
            good[k] = all_good || keys[i].verify_strict(bodies[i], &signatures[i]).is_ok();
        }
        parsed
            .into_iter()
            .zip(good)
            .map(|(p, good)| {
                let result = match p {
                    Ok(m) if good => self.fresh(m),
                    Ok(_) => Err(Rejected::BadSignature),
                    Err(e) => Err(e),
                };
                self.count(&result);
                result
            })
            .collect()
    }

    fn count(&mut self, result: &Result<Message, Rejected>) {
        let c = &mut self.counts;
        match result {
            Ok(_) => c.accepted += 1,
            Err(Rejected::Malformed) => c.malformed += 1,
            Err(Rejected::Unsigned) => c.unsigned += 1,
            Err(Rejected::UnknownKey) => c.unknown_key += 1,
            Err(Rejected::BadSignature) => c.bad_signature += 1,
            Err(Rejected::Replayed) => c.replayed += 1,
        }
    }

    /// A state the guard accepts, or `None` (counted like any other message).
    pub fn accept_state(&mut self, payload: &[u8]) -> Option<State> {
        match self.accept(payload) {
            Ok(Message::State(s)) => Some(s),
            _ => None,
        }
    }

    fn check(&mut self, payload: &[u8]) -> Result<Message, Rejected> {
        let message = self.parse_signed(payload)?;
        let (body, signature) = payload.split_at(payload.len() - SIGNATURE);
        let key = self
            .roster
            .key(message.sender())
            .expect("parse_signed checked");
        let signature = Signature::from_bytes(signature.try_into().expect("64 bytes"));
        key.verify_strict(body, &signature)
            .map_err(|_| Rejected::BadSignature)?;
        self.fresh(message)
    }

    /// A well-formed, signed message from a sender the roster lists (its signature not yet
    /// checked).
    fn parse_signed(&self, payload: &[u8]) -> Result<Message, Rejected> {
        if Message::parse(payload).is_some() {
            return Err(Rejected::Unsigned);
        }
        let split = payload
            .len()
            .checked_sub(SIGNATURE)
            .ok_or(Rejected::Malformed)?;
        let message = Message::parse(&payload[..split]).ok_or(Rejected::Malformed)?;
        // A tick's states were checked by the clock, which signed the tick: a member takes them
        // on its word (checking them again is the N² cost the relay saves), but only sound states
        // of members the roster lists.
        let sound = match &message {
            Message::State(s) => s.is_sound(),
            Message::Tick(t) => t
                .states
                .iter()
                .all(|r| r.state.is_sound() && self.roster.key(r.state.uav).is_some()),
        };
        if !sound {
            return Err(Rejected::Malformed);
        }
        self.roster
            .key(message.sender())
            .ok_or(Rejected::UnknownKey)?;
        Ok(message)
    }

    /// A verified message, unless its sequence number is not above the last accepted from its
    /// sender (a replay).
    fn fresh(&mut self, message: Message) -> Result<Message, Rejected> {
        let sender = message.sender();
        let slot = if sender == CLOCK {
            self.roster.len()
        } else {
            sender as usize
        };
        let last = &mut self.last[slot];
        if last.is_some_and(|l| message.seq() <= l) {
            return Err(Rejected::Replayed);
        }
        *last = Some(message.seq());
        Ok(message)
    }
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn unhex<const N: usize>(text: &str) -> Option<[u8; N]> {
    if text.len() != 2 * N || !text.is_ascii() {
        return None;
    }
    let mut out = [0u8; N];
    for (k, byte) in out.iter_mut().enumerate() {
        *byte = u8::from_str_radix(&text[2 * k..2 * k + 2], 16).ok()?;
    }
    Some(out)
}

/// A secret, readable by its owner only, written whole or not at all.
fn write_private(path: &Path, text: &str) -> Result<(), RosterError> {
    let mut file = AtomicFile::create_private(path).map_err(RosterError::Write)?;
    file.write_all(text.as_bytes())
        .map_err(RosterError::Write)?;
    file.persist().map_err(RosterError::Write)
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::wire::{BODY, Relayed};

    fn state(tick: u64) -> State {
        State {
            tick,
            position: [tick as f64, 2.0, 5.0],
            ..State::default()
        }
    }

    #[test]
    fn a_roster_on_disk_signs_and_verifies_and_counts_every_kind_of_bad_message() {
        let dir = tempfile::tempdir().unwrap();
        let roster = Roster::create(dir.path(), "run-1", 3).unwrap();
        let loaded = Roster::load(dir.path()).unwrap();
        assert_eq!(loaded.run, "run-1");
        assert_eq!(loaded.len(), 3);
        assert_eq!(loaded.key(2), roster.key(2));
        let mut one = Sender::load(dir.path(), 1).unwrap();
        let mut guard = Guard::new(loaded);

        let first = one.seal(state(1));
        let got = guard.accept_state(&first).unwrap();
        assert_eq!((got.uav, got.seq, got.tick), (1, 1, 1));
        // The same message again, and an older one after a newer: replays.
        let second = one.seal(state(2));
        assert!(guard.accept(&second).is_ok());
        assert_eq!(guard.accept(&first), Err(Rejected::Replayed));
        assert_eq!(guard.accept(&second), Err(Rejected::Replayed));
        // A rogue with its own key claiming to be UAV 1: a forgery.
        let mut rogue = Sender::new(1, SigningKey::from_bytes(&[7u8; 32]));
        let mut forged = rogue.seal(state(3));
        assert_eq!(guard.accept(&forged), Err(Rejected::BadSignature));
        // A genuine message with one bit changed after signing.
        let mut tampered = one.seal(state(4));
        tampered[30] ^= 1;
        assert_eq!(guard.accept(&tampered), Err(Rejected::BadSignature));
        // No signature; a sender the roster does not list; not a message at all.
        assert_eq!(guard.accept(&first[..BODY]), Err(Rejected::Unsigned));
        // The clock's ticks are checked against its own key: a UAV's key cannot sign one.
        let mut clock = Sender::load(dir.path(), CLOCK).unwrap();
        let mut zero = Sender::load(dir.path(), 0).unwrap();
        let relay = |m: &[u8]| Relayed::from_signed(m).unwrap();
        let tick = Tick {
            tick: 4,
            states: vec![relay(&zero.seal(state(3))), relay(&second)],
            ..Tick::default()
        };
        let sealed = clock.seal_tick(tick.clone());
        assert_eq!(
            guard.accept(&sealed),
            Ok(Message::Tick(Tick {
                seq: 1,
                ..tick.clone()
            }))
        );
        let mut fake_clock = Sender::new(CLOCK, SigningKey::from_bytes(&[1u8; 32]));
        assert_eq!(
            guard.accept(&fake_clock.seal_tick(tick.clone())),
            Err(Rejected::BadSignature)
        );
        assert_eq!(guard.accept(&sealed), Err(Rejected::Replayed));
        // A tick relaying a state of a UAV outside the roster, or an unsound one, is malformed
        // (however the clock signed it).
        let mut strange = relay(&second);
        strange.state.uav = 9;
        let mut unsound = relay(&second);
        unsound.state.position[0] = f64::NAN;
        for bad in [strange, unsound] {
            let t = Tick {
                states: vec![bad],
                ..tick.clone()
            };
            assert_eq!(guard.accept(&clock.seal_tick(t)), Err(Rejected::Malformed));
        }
        forged[8..12].copy_from_slice(&9u32.to_le_bytes());
        assert_eq!(guard.accept(&forged), Err(Rejected::UnknownKey));
        assert_eq!(guard.accept(b"hello"), Err(Rejected::Malformed));
        assert_eq!(
            guard.accept(&[first.as_slice(), &[0]].concat()),
            Err(Rejected::Malformed)
        );
        assert_eq!(
            guard.counts,
            Counts {
                accepted: 3,
                malformed: 4,
                unsigned: 1,
                unknown_key: 1,
                bad_signature: 3,
                replayed: 3,
            }
        );
        // The secret files are the owner's alone.
        use std::os::unix::fs::PermissionsExt;
        let mode = fs::metadata(dir.path().join("keys/0.secret"))
            .unwrap()
            .permissions()
            .mode();
        assert_eq!(mode & 0o077, 0);
    }

    #[test]
    fn a_batch_is_judged_exactly_as_one_by_one() {
        let dir = tempfile::tempdir().unwrap();
        let roster = Roster::create(dir.path(), "run-b", 3).unwrap();
        let mut senders: Vec<Sender> = (0..3)
            .map(|u| Sender::load(dir.path(), u).unwrap())
            .collect();
        let mut rogue = Sender::new(1, SigningKey::from_bytes(&[7u8; 32]));
        let mut stranger = Sender::new(9, SigningKey::from_bytes(&[8u8; 32]));
        let mut mixed = Vec::new();
        for tick in 1..20 {
            mixed.push(senders[(tick % 3) as usize].seal(state(tick)));
        }
        let genuine = mixed[4].clone();
        let mut tampered = senders[2].seal(state(40));
        tampered[40] ^= 4;
        let sealed = senders[0].seal(state(41));
        mixed.extend([
            rogue.seal(state(30)),
            genuine,
            sealed[..BODY].to_vec(),
            stranger.seal(state(31)),
            tampered,
            b"junk".to_vec(),
            sealed,
        ]);
        for honest_only in [false, true] {
            let batch: Vec<Vec<u8>> = if honest_only {
                mixed[..19].to_vec()
            } else {
                mixed.clone()
            };
            let mut one = Guard::new(roster.clone());
            let singly: Vec<_> = batch.iter().map(|m| one.accept(m)).collect();
            let mut all = Guard::new(roster.clone());
            assert_eq!(all.accept_all(&batch), singly);
            assert_eq!(all.counts, one.counts);
        }
    }

    #[test]
    fn a_damaged_roster_is_rejected_with_the_file_and_the_key() {
        let dir = tempfile::tempdir().unwrap();
        Roster::create(dir.path(), "r", 2).unwrap();
        let path = dir.path().join("roster.json");
        let text = fs::read_to_string(&path).unwrap().replacen(
            "\"keys\": [\n    \"",
            "\"keys\": [\n    \"zz",
            1,
        );
        fs::write(&path, text).unwrap();
        let e = Roster::load(dir.path()).unwrap_err().to_string();
        assert!(e.contains("roster.json") && e.contains("keys[0]"), "{e}");
    }
}
