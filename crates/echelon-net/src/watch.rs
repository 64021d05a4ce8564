//! What the launcher hears while it keeps the swarm's time: each member's signed states of the
//! newest ticks, which processes are ready, when each liveliness token went, and whether a tick
//! has the quorum of reports it waits for in real time.

use std::collections::BTreeMap;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use crate::roster::{Guard, Roster};
use crate::transport::Liveliness;
use crate::wire::{Message, Relayed, SIGNATURE, now_us};

/// Real time: the share of the live members whose states must have come before a tick goes. A
/// machine that stalls the whole swarm at once (on this host, every replica planning the route
/// in the same tick) would otherwise leave everyone unlisted, and everyone lost after the
/// heartbeat; a minority that is late is left out, as it should be.
const QUORUM: (usize, usize) = (3, 4);

/// A message or a token the launcher's subscriptions passed on.
pub(crate) enum Input {
    State(Vec<u8>),
    Token(&'static str, Liveliness),
}

/// What the launcher hears: each member's states of the newest few ticks, which processes are
/// ready, and when each liveliness token went.
pub(crate) struct Watch {
    rx: mpsc::Receiver<Input>,
    pub(crate) guard: Guard,
    pub(crate) reported: Vec<BTreeMap<u64, Relayed>>,
    pub(crate) ready: Vec<bool>,
    pub(crate) gone_at: BTreeMap<u32, u64>,
}

impl Watch {
    /// Listening on `rx` for the states of `members` signed by `roster`'s keys, and for
    /// `processes` processes to be ready; nothing heard yet.
    pub(crate) fn new(
        rx: mpsc::Receiver<Input>,
        roster: Roster,
        members: usize,
        processes: usize,
    ) -> Watch {
        Watch {
            rx,
            guard: Guard::new(roster),
            reported: vec![BTreeMap::new(); members],
            ready: vec![false; processes],
            gone_at: BTreeMap::new(),
        }
    }

    /// Takes in what comes within `timeout` (one message at most).
    pub(crate) fn take(&mut self, timeout: Duration) {
        match self.rx.recv_timeout(timeout) {
            Ok(Input::State(p)) => {
                if let Ok(Message::State(state)) = self.guard.accept(&p)
                    && let Some(r) = self.reported.get_mut(state.uav as usize)
                {
                    // The guard took a whole state message: its last bytes are the signature.
                    let signature = p[p.len() - SIGNATURE..].try_into().expect("64 bytes");
                    r.insert(state.tick, Relayed { state, signature });
                    while r.len() > 16 {
                        r.pop_first();
                    }
                }
            }
            Ok(Input::Token("ready", Liveliness::Alive(u))) => {
                if let Some(r) = self.ready.get_mut(u as usize) {
                    *r = true;
                }
            }
            Ok(Input::Token("alive", Liveliness::Gone(u))) => {
                self.gone_at.entry(u).or_insert_with(now_us);
            }
            Ok(Input::Token(..)) | Err(_) => {}
        }
    }

    /// Whether [`QUORUM`] of the live members (not `down`, token not gone) have reported
    /// `tick`.
    pub(crate) fn quorum(&self, down: &[bool], tick: u64) -> bool {
        let (mut live, mut came) = (0, 0);
        for j in (0..down.len()).filter(|&j| !down[j] && !self.gone_at.contains_key(&(j as u32))) {
            live += 1;
            came += usize::from(self.reported[j].contains_key(&tick));
        }
        QUORUM.1 * came >= QUORUM.0 * live
    }

    /// Holds `tick` until [`QUORUM`] of the live members have reported it, for at most
    /// `limit` (or until `stop`): how long it held, or `None` if the quorum was there already.
    pub(crate) fn hold(
        &mut self,
        down: &[bool],
        tick: u64,
        limit: Duration,
        stop: impl Fn() -> bool,
    ) -> Option<Duration> {
        if self.quorum(down, tick) {
            return None;
        }
        let since = Instant::now();
        while !self.quorum(down, tick) && since.elapsed() < limit && !stop() {
            self.take(Duration::from_millis(5));
        }
        Some(since.elapsed())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::roster::Sender;
    use crate::wire::State;

    /// A watch over `n` members whose reports are `came[j]` (tick 7 or nothing).
    fn watch(came: &[bool]) -> Watch {
        let dir = tempfile::tempdir().unwrap();
        let roster = Roster::create(dir.path(), "quorum", came.len()).unwrap();
        let report = |uav: u32| {
            let state = State {
                uav,
                tick: 7,
                ..State::default()
            };
            BTreeMap::from([(
                7,
                Relayed {
                    state,
                    signature: [0; SIGNATURE],
                },
            )])
        };
        let mut w = Watch::new(mpsc::channel().1, roster, came.len(), came.len());
        for j in (0..came.len()).filter(|&j| came[j]) {
            w.reported[j] = report(j as u32);
        }
        w
    }

    #[test]
    fn a_tick_goes_once_three_quarters_of_the_live_members_have_reported() {
        let up = [false; 8];
        // 6 of 8 is three quarters; 5 of 8 is not.
        let six = [true, true, true, true, true, true, false, false];
        assert!(watch(&six).quorum(&up, 7));
        let five = [true, true, true, true, true, false, false, false];
        assert!(!watch(&five).quorum(&up, 7));
        // Another tick's reports do not count.
        assert!(!watch(&six).quorum(&up, 8));
        // The killed and those whose token went are not waited for: 5 of the 6 left.
        let mut down = up;
        down[6] = true;
        let mut w = watch(&five);
        w.gone_at.insert(7, 0);
        assert!(!w.quorum(&up, 7), "the token alone leaves 5 of 7");
        assert!(w.quorum(&down, 7));
        // Nobody left alive: nothing to wait for.
        assert!(watch(&[false; 3]).quorum(&[true; 3], 7));
    }

    /// A watch over `n` members of a roster made in `dir`, and the channel it listens on.
    fn listening(dir: &std::path::Path, n: usize) -> (Watch, mpsc::Sender<Input>) {
        let roster = Roster::create(dir, "hold", n).unwrap();
        let (tx, rx) = mpsc::channel();
        (Watch::new(rx, roster, n, n), tx)
    }

    /// Member `uav`'s signed report of `tick`.
    fn report(dir: &std::path::Path, uav: u32, tick: u64) -> Input {
        let mut sender = Sender::load(dir, uav).unwrap();
        Input::State(sender.seal(State {
            tick,
            ..State::default()
        }))
    }

    #[test]
    fn a_tick_short_of_its_quorum_is_held_until_the_late_reports_come_or_the_limit() {
        let dir = tempfile::tempdir().unwrap();
        let (mut w, tx) = listening(dir.path(), 4);
        let up = [false; 4];
        // Two of four have reported tick 7; the third comes 300 ms late.
        for j in 0..2 {
            tx.send(report(dir.path(), j, 7)).unwrap();
        }
        let late = report(dir.path(), 2, 7);
        let sender = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(300));
            tx.send(late).unwrap();
            tx
        });
        let long = Duration::from_secs(30);
        let held = w.hold(&up, 7, long, || false).expect("short of its quorum");
        assert!(
            held >= Duration::from_millis(300),
            "went before the report: {held:?}"
        );
        assert!(held < long, "held to the limit: {held:?}");
        assert!(w.quorum(&up, 7));
        assert_eq!(
            w.hold(&up, 7, long, || false),
            None,
            "three of four: no hold"
        );
        // Tick 8: nobody reports. Held for the limit, then it goes without them.
        let _tx = sender.join().unwrap();
        let limit = Duration::from_millis(200);
        let held = w.hold(&up, 8, limit, || false).expect("nobody reported");
        assert!(held >= limit, "{held:?}");
        assert!(!w.quorum(&up, 8));
        // An interruption ends a hold at once.
        let held = w.hold(&up, 8, long, || true).expect("nobody reported");
        assert!(held < long, "{held:?}");
    }
}
