//! What the processes of one networked run share through its directory (written by the
//! launcher before any agent starts): `swarm.json`, the scenario, the roster; and what each
//! process leaves there when it ends: `stats/<uav>.json`, `stats/observer.json`.

use std::collections::BTreeMap;
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::Context;
use serde::{Deserialize, Serialize};

use crate::roster::Counts;

/// How the processes of a run connect.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum Topology {
    /// The launcher is a zenoh router; every agent is its client, with one TCP link.
    #[default]
    Router,
    /// Every process is a peer; they connect to the launcher and gossip makes a full mesh
    /// (n(n − 1)/2 links).
    Mesh,
}

/// `swarm.json`: how the processes of the run find each other and keep time.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct SwarmConfig {
    /// The run's name: the key expressions' prefix.
    pub run: String,
    /// The launcher's listening endpoint, which every process connects to (in a mesh, gossip
    /// then links every pair).
    pub hub: String,
    /// Lock-step (a tick waits for every live member) or real time at `rate_hz`.
    pub lock_step: bool,
    pub rate_hz: f64,
    /// The zenoh transport lease, ms: how soon a dead process's liveliness token goes.
    pub lease_ms: u64,
    /// How the processes connect: through the launcher as a router, or a full mesh of peers.
    #[serde(default)]
    pub topology: Topology,
    /// Steps a member may go unheard before a replica counts it silent (0 in lock-step).
    pub grace: u64,
    /// Each member steps on its own clock and hears the others directly (see
    /// [`crate::launch::Mode::OwnClocks`]).
    #[serde(default)]
    pub own_clocks: bool,
}

impl SwarmConfig {
    pub fn load(dir: &Path) -> anyhow::Result<SwarmConfig> {
        let path = dir.join("swarm.json");
        let text = fs::read_to_string(&path).with_context(|| path.display().to_string())?;
        serde_json::from_str(&text).with_context(|| path.display().to_string())
    }
}

/// Ages of the neighbour states a process used, in 0.1 ms buckets (bucket → count).
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct Ages(pub BTreeMap<u64, u64>);

impl Ages {
    pub fn add(&mut self, age_us: u64) {
        *self.0.entry(age_us / 100).or_default() += 1;
    }

    pub fn merge(&mut self, other: &Ages) {
        for (b, c) in &other.0 {
            *self.0.entry(*b).or_default() += c;
        }
    }

    pub fn count(&self) -> u64 {
        self.0.values().sum()
    }

    /// The q-quantile, ms (the upper edge of its bucket); `None` when empty.
    pub fn quantile_ms(&self, q: f64) -> Option<f64> {
        let n = self.count();
        let rank = ((n as f64 * q).ceil() as u64).clamp(1, n.max(1));
        let mut seen = 0;
        for (b, c) in &self.0 {
            seen += c;
            if seen >= rank {
                return Some((b + 1) as f64 / 10.0);
            }
        }
        None
    }
}

/// `stats/<uav>.json`: what one member's process did, written when the run ends (a killed
/// process writes none).
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct MemberStats {
    pub uav: u32,
    pub steps: u64,
    pub sent: u64,
    /// The bytes of the states it sent (with what it said, in distributed coordination).
    #[serde(default)]
    pub sent_bytes: u64,
    /// It flew only its own member (distributed coordination under VLT), keeping its own
    /// estimates from what the others said; otherwise it stepped a replica of everyone.
    #[serde(default)]
    pub flies_only_itself: bool,
    /// What others said that did not fit the swarm (dropped).
    #[serde(default)]
    pub unfit_sayings: u64,
    /// How its own replica's mission ended, and at which iteration (none if the run ended
    /// first).
    #[serde(default)]
    pub outcome: Option<(u64, String)>,
    /// Its own re-formations: (iteration, fingerprint of the slots), see [`reformations`].
    #[serde(default)]
    pub reformations: Vec<(u64, u64)>,
    /// It stepped on its own clock, hearing the others directly (see
    /// [`crate::launch::Mode::OwnClocks`]).
    #[serde(default)]
    pub own_clock: bool,
    /// On its own clock: the steps it took more than half a period after they were due.
    #[serde(default)]
    pub late_steps: u64,
    /// The messages it heard: every member's first states, then the clock's ticks (on its own
    /// clock, every member's states).
    pub received: Counts,
    /// The other members' states it stepped with (each came in a tick, or directly on its own
    /// clock), by age.
    pub ages: Ages,
    pub cpu_s: f64,
    pub wall_s: f64,
}

/// `stats/observer.json`.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct ObserverStats {
    pub steps: u64,
    pub received: Counts,
    /// Listed states that had not come when the wait gave up (lock-step).
    pub missing: u64,
    /// The largest spread of the members' virtual-leader estimates over the run (the largest
    /// distance of one from their mean), map units; the spread per iteration is in
    /// `consensus.csv`.
    pub max_leader_spread: f64,
    /// Distributed coordination: how many of the members' sayings differed from the
    /// observer's own replica of them (each taken in instead, see `Mission::hear_saying`),
    /// and the first (iteration, member) that did. A member whose own mission ended first
    /// repeats its last saying, which is not counted again.
    #[serde(default)]
    pub replica_apart: u64,
    #[serde(default)]
    pub replica_apart_first: Option<(u64, u32)>,
    /// The re-formations the observer recorded, as [`MemberStats::reformations`].
    #[serde(default)]
    pub reformations: Vec<(u64, u64)>,
    pub cpu_s: f64,
    pub wall_s: f64,
}

/// Each re-formation among `events` (whole or in part): its iteration and a fingerprint of
/// its record (FNV-1a of the `detail` text: shape and every slot to the last digit), so that
/// processes that each re-formed on their own can be compared without shipping the slots.
pub fn reformations(events: &[echelon::record::Event]) -> Vec<(u64, u64)> {
    let reformation = echelon::record::EventKind::Reformation;
    (events.iter().filter(|e| e.kind == reformation))
        .map(|e| {
            let text = e.detail.to_string();
            let hash = (text.bytes()).fold(0xcbf2_9ce4_8422_2325_u64, |h, b| {
                (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
            });
            (e.iteration, hash)
        })
        .collect()
}

pub fn stats_path(dir: &Path, who: &str) -> PathBuf {
    dir.join("stats").join(format!("{who}.json"))
}

/// Writes `bytes` to `path`, creating its directory, whole or not at all (through
/// [`echelon::output::write_atomic`]), so a reader never sees half a file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    if let Some(parent) = path.parent() {
        fs::create_dir_all(parent).with_context(|| parent.display().to_string())?;
    }
    // Its errors name the file already.
    echelon::output::write_atomic(path, |w| w.write_all(bytes))?;
    Ok(())
}

pub fn write_json(path: &Path, value: &impl Serialize) -> anyhow::Result<()> {
    let mut text = serde_json::to_vec_pretty(value)?;
    text.push(b'\n');
    write_atomic(path, &text)
}

/// CPU time this process has used, s (user + system).
pub fn cpu_seconds() -> f64 {
    // SAFETY: getrusage writes into the struct it is given and nothing else.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    if unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut usage) } != 0 {
        return f64::NAN;
    }
    let s = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    s(usage.ru_utime) + s(usage.ru_stime)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_reformation_is_fingerprinted_by_its_every_slot_and_nothing_else_counts() {
        use echelon::builtin::builtin;
        let s = builtin("field-6uav-3down").unwrap().unwrap();
        let run = echelon::Mission::new(s).unwrap().run();
        let prints = reformations(&run.events);
        let whole = |k| run.events.iter().filter(|e| e.kind == k).count();
        assert_eq!(prints.len(), whole(echelon::record::EventKind::Reformation));
        assert!(
            prints.len() >= 4,
            "the first formation and one for each of 3 losses"
        );
        // One digit of one slot moved: another fingerprint, the rest as they were.
        let mut events = run.events.clone();
        let e = (events.iter_mut())
            .find(|e| {
                e.iteration == prints[1].0 && e.kind == echelon::record::EventKind::Reformation
            })
            .unwrap();
        let text = e.detail.to_string();
        let at = text
            .rfind(|c: char| c.is_ascii_digit() && c != '9')
            .unwrap();
        let bumped = format!(
            "{}{}{}",
            &text[..at],
            (text.as_bytes()[at] + 1) as char,
            &text[at + 1..]
        );
        e.detail = echelon::record::Detail::Text(bumped);
        let again = reformations(&events);
        assert_ne!(again[1], prints[1]);
        assert_eq!((again[0], &again[2..]), (prints[0], &prints[2..]));
    }

    #[test]
    fn age_quantiles_come_from_the_buckets() {
        let mut a = Ages::default();
        assert_eq!(a.quantile_ms(0.5), None);
        for us in [50, 150, 250, 350, 10_050] {
            a.add(us);
        }
        // Five samples: the median is the third (250 µs, bucket 2: up to 0.3 ms), p99 the last.
        assert_eq!(a.quantile_ms(0.5), Some(0.3));
        assert_eq!(a.quantile_ms(0.99), Some(10.1));
        let mut b = Ages::default();
        b.merge(&a);
        b.merge(&a);
        assert_eq!(b.count(), 10);
        assert_eq!(b.quantile_ms(0.5), Some(0.3));
    }

    #[test]
    fn cpu_time_is_measured() {
        // Spin (each step through black_box, so the optimiser cannot fold the loop into a
        // closed form) until the clock moves: a clock that never moves, or is
        // not a number, fails after five seconds of wall time.
        let before = cpu_seconds();
        assert!(before.is_finite() && before >= 0.0, "{before}");
        let start = std::time::Instant::now();
        let mut x = 0u64;
        while cpu_seconds() <= before {
            for k in 0..100_000u64 {
                x = std::hint::black_box(x.wrapping_add(k * k));
            }
            assert!(
                start.elapsed().as_secs() < 5,
                "CPU time stayed at {before} s"
            );
        }
        assert!(cpu_seconds().is_finite());
    }
}
