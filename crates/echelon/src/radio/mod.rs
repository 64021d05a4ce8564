//! The radio between members (SPEC 3, perfect or imperfect links): what each member has received
//! of each other member's broadcasts.
//!
//! With the default perfect links every member hears every broadcast at once, and one mailbox
//! per sender is enough (O(N)). With loss, bursts, delay or noise each link (receiver, sender)
//! has its own mailbox: independent loss with probability `loss`, bursty loss as a
//! Gilbert–Elliott channel (good → bad with `burst_p`, bad → good with `burst_r`, loss
//! `burst_loss` in the bad state), a delay of `delay` iterations plus up to `delay_jitter` more,
//! and Gaussian noise of standard deviation `noise` on each received coordinate. All draws come
//! from the scenario seed and the iteration, in a fixed order: the same seed gives the same bits.
//!
//! A partition cuts every link between members of different groups for an interval of
//! iterations: nothing crosses, whatever the other settings say.

mod known;
mod perfect;

use std::collections::VecDeque;

use glam::DVec3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub(crate) use self::known::{Carry, Known, carry};
use self::perfect::Mailboxes;

/// The `[comm]` table. `Default` is the paper's perfect links.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Comm {
    /// Independent loss probability per link and iteration.
    pub loss: f64,
    /// Gilbert–Elliott: probability per iteration that a good link turns bad.
    pub burst_p: f64,
    /// Gilbert–Elliott: probability per iteration that a bad link turns good.
    pub burst_r: f64,
    /// Loss probability while a link is bad.
    pub burst_loss: f64,
    /// Fixed delay, iterations.
    pub delay: u64,
    /// Extra random delay, 0 to this many iterations, per message.
    pub delay_jitter: u64,
    /// Standard deviation of the noise on received positions, map units.
    pub noise: f64,
    /// Intervals during which the swarm is cut into groups (`[[comm.partition]]`).
    pub partitions: Vec<Partition>,
}

/// The swarm cut into groups for iterations `from..until`: a link between members of different
/// groups carries nothing then. Members no group lists form one more group, the rest.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Partition {
    /// The first iteration of the cut.
    pub from: u64,
    /// The first iteration after it.
    pub until: u64,
    /// The groups, by member number.
    pub groups: Vec<Vec<usize>>,
}

impl Partition {
    fn group_of(&self, member: usize) -> usize {
        self.groups
            .iter()
            .position(|g| g.contains(&member))
            .unwrap_or(self.groups.len())
    }

    /// Whether the link between `a` and `b` is cut at iteration t.
    pub fn cuts(&self, t: u64, a: usize, b: usize) -> bool {
        (self.from..self.until).contains(&t) && self.group_of(a) != self.group_of(b)
    }
}

impl Comm {
    /// The paper's links: everything arrives at once, exactly.
    pub fn is_perfect(&self) -> bool {
        self.loss == 0.0
            && self.burst_p == 0.0
            && self.delay == 0
            && self.delay_jitter == 0
            && self.noise == 0.0
            && self.partitions.is_empty()
    }

    fn cut(&self, t: u64, a: usize, b: usize) -> bool {
        self.partitions.iter().any(|p| p.cuts(t, a, b))
    }
}

/// A received state: the sender's position at `sent`, received at `arrived`, with the swarm's
/// anchor (the virtual leader) as it stood when it was sent, so that a receiver can carry a late
/// state forward by the anchor's steps since.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Received {
    /// The iteration it was broadcast at.
    pub sent: u64,
    /// The iteration it arrived at.
    pub arrived: u64,
    /// The sender's position (as it said, noise included).
    pub position: DVec3,
    /// The anchor when it was sent.
    pub anchor: DVec3,
}

#[derive(Clone, Debug)]
enum Links {
    /// Everyone hears every broadcast at once: one mailbox per sender.
    Perfect(Mailboxes),
    Lossy {
        /// `mailbox[receiver * n + sender]`.
        mailbox: Vec<Option<Received>>,
        bad: Vec<bool>,
        /// Per sender, its broadcasts of the last iterations (position, anchor), newest first
        /// (`None`: silent).
        history: Vec<VecDeque<Option<(DVec3, DVec3)>>>,
    },
}

/// What every member has received of every other's broadcasts.
#[derive(Clone, Debug)]
pub struct Radio {
    comm: Comm,
    seed: u64,
    n: usize,
    links: Links,
    /// The latest iteration anything arrived at: the step being taken in.
    now: u64,
}

impl Radio {
    /// Everyone has heard everyone's starting position at iteration 0, the anchor at `anchor`.
    pub fn new(comm: Comm, seed: u64, start: &[DVec3], anchor: DVec3) -> Radio {
        let n = start.len();
        let links = if comm.is_perfect() {
            Links::Perfect(Mailboxes::new(start, anchor))
        } else {
            let first = |p: DVec3| Received {
                sent: 0,
                arrived: 0,
                position: p,
                anchor,
            };
            let keep = (comm.delay + comm.delay_jitter + 1) as usize;
            Links::Lossy {
                mailbox: (0..n * n).map(|k| Some(first(start[k % n]))).collect(),
                bad: vec![false; n * n],
                history: start
                    .iter()
                    .map(|p| {
                        let mut h = VecDeque::with_capacity(keep + 1);
                        h.push_back(Some((*p, anchor)));
                        h
                    })
                    .collect(),
            }
        };
        Radio {
            comm,
            seed,
            n,
            links,
            now: 0,
        }
    }

    /// Iteration t: members for which `sending(j)` broadcast `position[j]`, with the anchor
    /// at `anchor`; members for which `receiving(i)` take in what reaches them.
    pub fn transmit(
        &mut self,
        t: u64,
        position: &[DVec3],
        anchor: DVec3,
        sending: impl Fn(usize) -> bool,
        receiving: impl Fn(usize) -> bool,
    ) {
        let n = self.n;
        self.now = self.now.max(t);
        match &mut self.links {
            Links::Perfect(last) => {
                let k = last.stamp(t, t, anchor);
                for (j, &p) in position.iter().enumerate() {
                    if sending(j) {
                        last.put(j, p, k);
                    }
                }
            }
            Links::Lossy {
                mailbox,
                bad,
                history,
            } => {
                let c = &self.comm;
                let keep = (c.delay + c.delay_jitter + 1) as usize;
                for (j, h) in history.iter_mut().enumerate() {
                    h.truncate(keep - 1);
                    h.push_front(sending(j).then_some((position[j], anchor)));
                }
                let mut rng = ChaCha8Rng::seed_from_u64(
                    self.seed ^ t.wrapping_mul(0xA24B_AED4_963E_E407) ^ 0x0AD1_0000_0000_0005,
                );
                for i in 0..n {
                    for (j, sent_by_j) in history.iter().enumerate() {
                        // Every link draws the same numbers whatever happens, so that the
                        // stream stays aligned across runs that differ elsewhere.
                        let extra = if c.delay_jitter > 0 {
                            rng.random_range(0..=c.delay_jitter)
                        } else {
                            0
                        };
                        let (u_state, u_loss): (f64, f64) =
                            (rng.random_range(0.0..1.0), rng.random_range(0.0..1.0));
                        let (g1, g2): (f64, f64) = (
                            rng.random_range(f64::EPSILON..1.0),
                            rng.random_range(0.0..1.0),
                        );
                        let g3: f64 = rng.random_range(0.0..1.0);
                        if i == j {
                            continue;
                        }
                        let k = i * n + j;
                        bad[k] = if bad[k] {
                            u_state >= c.burst_r
                        } else {
                            u_state < c.burst_p
                        };
                        let loss = if bad[k] { c.burst_loss } else { c.loss };
                        let age = (c.delay + extra) as usize;
                        let Some(Some((p, stamp))) = sent_by_j.get(age).copied() else {
                            continue;
                        };
                        if !receiving(i) || u_loss < loss || c.cut(t, i, j) {
                            continue;
                        }
                        let sent = t.saturating_sub(age as u64);
                        if mailbox[k].is_some_and(|m| m.sent >= sent) {
                            continue;
                        }
                        // Box–Muller: two independent normals from g1, g2; a third from g1, g3.
                        let r = (-2.0 * g1.ln()).sqrt();
                        let a = std::f64::consts::TAU;
                        let noise =
                            DVec3::new(r * (a * g2).cos(), r * (a * g2).sin(), r * (a * g3).cos())
                                * c.noise;
                        mailbox[k] = Some(Received {
                            sent,
                            arrived: t,
                            position: p + noise,
                            anchor: stamp,
                        });
                    }
                }
            }
        }
    }

    /// A state of `sender`, broadcast at iteration `sent`, received from outside by everyone at
    /// `arrived`, with the anchor as it stood when it was sent (a process of a networked swarm
    /// feeds its replica what the real network brought).
    pub fn deliver(
        &mut self,
        sender: usize,
        sent: u64,
        arrived: u64,
        position: DVec3,
        anchor: DVec3,
    ) {
        self.now = self.now.max(arrived);
        match &mut self.links {
            Links::Perfect(last) => {
                let k = last.stamp(sent, arrived, anchor);
                last.put(sender, position, k);
            }
            Links::Lossy { mailbox, .. } => {
                let received = Received {
                    sent,
                    arrived,
                    position,
                    anchor,
                };
                for i in (0..self.n).filter(|&i| i != sender) {
                    mailbox[i * self.n + sender] = Some(received);
                }
            }
        }
    }

    /// Whether the links are perfect: everyone has received the same of each sender.
    pub fn is_perfect(&self) -> bool {
        matches!(self.links, Links::Perfect(_))
    }

    /// What everyone last received from each sender, in sender order, with perfect links;
    /// `None` for imperfect ones.
    pub fn perfect(&self) -> Option<impl Iterator<Item = Received> + '_> {
        match &self.links {
            Links::Perfect(last) => Some(last.all()),
            Links::Lossy { .. } => None,
        }
    }

    /// How many members send and receive.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Whether there is no member at all.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// What `receiver` last received from `sender`.
    pub fn heard(&self, receiver: usize, sender: usize) -> Option<Received> {
        match &self.links {
            Links::Perfect(last) => Some(last.get(sender)),
            Links::Lossy { mailbox, .. } => mailbox[receiver * self.n + sender],
        }
    }

    /// Whether a state of `sender` reached `receiver` in the step being taken in (the latest
    /// anything arrived at): not if the sender fell silent, or its message was lost or is late.
    #[inline]
    pub fn fresh(&self, receiver: usize, sender: usize) -> bool {
        let arrived = match &self.links {
            Links::Perfect(last) => Some(last.arrived(sender)),
            Links::Lossy { mailbox, .. } => mailbox[receiver * self.n + sender].map(|m| m.arrived),
        };
        arrived.is_some_and(|a| a >= self.now)
    }

    /// With perfect links, whether a state of every one of `senders` arrived in the step being
    /// taken in (everyone holds the same of a sender); `false` with imperfect ones, where that
    /// is each receiver's own ([`Radio::fresh`]).
    pub fn all_fresh(&self, senders: &[usize]) -> bool {
        match &self.links {
            Links::Perfect(last) => senders.iter().all(|&j| last.arrived(j) >= self.now),
            Links::Lossy { .. } => false,
        }
    }

    /// The last iteration anyone received anything from `sender` (its heartbeat, SPEC 4.6).
    pub fn last_arrival(&self, sender: usize) -> Option<u64> {
        match &self.links {
            Links::Perfect(last) => Some(last.arrived(sender)),
            Links::Lossy { mailbox, .. } => (0..self.n)
                .filter(|&i| i != sender)
                .filter_map(|i| mailbox[i * self.n + sender].map(|m| m.arrived))
                .max(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(n: usize) -> Vec<DVec3> {
        (0..n).map(|k| DVec3::new(k as f64, 0.0, 5.0)).collect()
    }

    #[test]
    fn perfect_links_deliver_everything_at_once() {
        let mut r = Radio::new(Comm::default(), 1, &line(3), DVec3::ZERO);
        let moved: Vec<DVec3> = line(3).iter().map(|p| *p + DVec3::X).collect();
        r.transmit(1, &moved, DVec3::ZERO, |j| j != 2, |_| true);
        assert_eq!(
            r.heard(0, 1).unwrap(),
            Received {
                sent: 1,
                arrived: 1,
                position: moved[1],
                anchor: DVec3::ZERO,
            }
        );
        assert_eq!(
            r.heard(0, 2).unwrap().sent,
            0,
            "a silent member's last state stays"
        );
        assert_eq!(r.last_arrival(2), Some(0));
    }

    #[test]
    fn delay_and_loss_behave_as_configured() {
        let comm = Comm {
            loss: 0.3,
            delay: 3,
            ..Comm::default()
        };
        let n = 4;
        let mut r = Radio::new(comm.clone(), 7, &line(n), DVec3::ZERO);
        let (mut delivered, mut offered) = (0, 0);
        for t in 1..=2000u64 {
            let p: Vec<DVec3> = line(n).iter().map(|q| *q + DVec3::X * t as f64).collect();
            r.transmit(t, &p, DVec3::ZERO, |_| true, |_| true);
            for i in 0..n {
                for j in (0..n).filter(|&j| j != i) {
                    let m = r.heard(i, j).unwrap();
                    if t > 3 {
                        assert!(t - m.sent >= 3, "nothing arrives early");
                        offered += 1;
                        delivered += usize::from(m.arrived == t);
                        // What arrives is the sender's state when it was sent.
                        assert_eq!(m.position.x, j as f64 + m.sent as f64);
                    }
                }
            }
        }
        let rate = delivered as f64 / offered as f64;
        assert!((rate - 0.7).abs() < 0.02, "delivery rate {rate}");
        let again = {
            let mut r2 = Radio::new(comm.clone(), 7, &line(n), DVec3::ZERO);
            r2.transmit(1, &line(n), DVec3::ZERO, |_| true, |_| true);
            r2.heard(2, 1)
        };
        let mut r3 = Radio::new(comm, 7, &line(n), DVec3::ZERO);
        r3.transmit(1, &line(n), DVec3::ZERO, |_| true, |_| true);
        assert_eq!(again, r3.heard(2, 1), "deterministic");
    }

    #[test]
    fn bursts_lose_runs_of_messages() {
        let comm = Comm {
            burst_p: 0.05,
            burst_r: 0.2,
            burst_loss: 1.0,
            ..Comm::default()
        };
        let mut r = Radio::new(comm, 3, &line(2), DVec3::ZERO);
        let mut gaps = Vec::new();
        let mut last = 0;
        for t in 1..=5000u64 {
            r.transmit(t, &line(2), DVec3::ZERO, |_| true, |_| true);
            let m = r.heard(0, 1).unwrap();
            if m.arrived == t {
                if t - last > 1 {
                    gaps.push(t - last - 1);
                }
                last = t;
            }
        }
        let mean = gaps.iter().sum::<u64>() as f64 / gaps.len() as f64;
        // Bad spells last 1/r = 5 iterations on average.
        assert!((mean - 5.0).abs() < 1.0, "mean burst {mean}");
    }

    #[test]
    fn noise_has_the_configured_spread() {
        let comm = Comm {
            noise: 0.1,
            ..Comm::default()
        };
        let mut r = Radio::new(comm, 9, &line(2), DVec3::ZERO);
        let mut sq = 0.0;
        let k = 4000;
        for t in 1..=k {
            r.transmit(t, &line(2), DVec3::ZERO, |_| true, |_| true);
            let e = r.heard(0, 1).unwrap().position - line(2)[1];
            sq += e.x * e.x;
        }
        let sd = (sq / k as f64).sqrt();
        assert!((sd - 0.1).abs() < 0.01, "{sd}");
    }

    #[test]
    fn a_partition_cuts_only_links_across_groups_and_only_for_its_interval() {
        let comm = Comm {
            partitions: vec![Partition {
                from: 5,
                until: 10,
                groups: vec![vec![0, 1]],
            }],
            ..Comm::default()
        };
        assert!(!comm.is_perfect());
        let n = 4;
        let mut r = Radio::new(comm, 2, &line(n), DVec3::ZERO);
        for t in 1..=15u64 {
            r.transmit(t, &line(n), DVec3::ZERO, |_| true, |_| true);
            for i in 0..n {
                for j in (0..n).filter(|&j| j != i) {
                    let across = (i < 2) != (j < 2);
                    let fresh = r.heard(i, j).unwrap().arrived == t;
                    assert_eq!(
                        fresh,
                        !(across && (5..10).contains(&t)),
                        "t {t}: {i} from {j}"
                    );
                }
            }
        }
    }
}
