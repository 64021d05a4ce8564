//! What a mission leaves behind (SPEC 6): its phases, its rows and its events, with the typed
//! formation records that `events.csv` carries. The simulator writes them and echelon-viz reads
//! them back with the same types, so the file format is defined once.

use std::fmt;
use std::str::FromStr;

use glam::{DVec2, DVec3};

use crate::world::Status;

/// The phase a step runs in (SPEC 4). Arrival ends the mission; it has no steps of its own.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// Altitude consensus and the formation shape at the start area (SPEC 4.1).
    Gathering,
    /// The formation travels to the target (SPEC 4.4–4.6).
    Flight,
}

impl Phase {
    /// The word used in the output files.
    pub fn as_str(self) -> &'static str {
        match self {
            Phase::Gathering => "gathering",
            Phase::Flight => "flight",
        }
    }
}

/// One recorded row set, owned: the state after `iteration` steps (kept when frames are on).
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// The row's iteration (0 is the start).
    pub iteration: u64,
    /// The phase step `iteration` ran in (gathering for row 0).
    pub phase: Phase,
    /// Every member's position, member order.
    pub positions: Vec<DVec3>,
    /// Every member's status, member order.
    pub status: Vec<Status>,
    /// The virtual leader (VLT), `None` for LT.
    pub virtual_leader: Option<DVec3>,
    /// E as a fraction, from true positions.
    pub formation_error: f64,
    /// Inside a recovery window (from a fault to its recovery).
    pub in_recovery: bool,
}

impl Frame {
    /// The frame as a borrowed row.
    pub fn row(&self) -> Row<'_> {
        Row {
            iteration: self.iteration,
            phase: self.phase,
            positions: &self.positions,
            status: &self.status,
            virtual_leader: self.virtual_leader,
            formation_error: self.formation_error,
            in_recovery: self.in_recovery,
        }
    }
}

/// One recorded row set, borrowed from the mission or from a [`Frame`]: what the metrics and
/// the trajectory writer read, so that a run with frames off copies nothing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Row<'a> {
    /// The row's iteration (0 is the start).
    pub iteration: u64,
    /// The phase step `iteration` ran in (gathering for row 0).
    pub phase: Phase,
    /// Every member's position, member order.
    pub positions: &'a [DVec3],
    /// Every member's status, member order.
    pub status: &'a [Status],
    /// The virtual leader (VLT), `None` for LT.
    pub virtual_leader: Option<DVec3>,
    /// E as a fraction, from true positions.
    pub formation_error: f64,
    /// Inside a recovery window (from a fault to its recovery).
    pub in_recovery: bool,
}

impl Row<'_> {
    /// An owned copy.
    pub fn to_frame(&self) -> Frame {
        Frame {
            iteration: self.iteration,
            phase: self.phase,
            positions: self.positions.to_vec(),
            status: self.status.to_vec(),
            virtual_leader: self.virtual_leader,
            formation_error: self.formation_error,
            in_recovery: self.in_recovery,
        }
    }
}

macro_rules! event_kinds {
    ($($(#[$doc:meta])* $kind:ident = $word:literal,)*) => {
        /// What an event of `events.csv` records.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
        pub enum EventKind {
            $($(#[$doc])* $kind,)*
        }

        impl EventKind {
            /// Every kind, in the order of the enum.
            pub const ALL: &[EventKind] = &[$(EventKind::$kind,)*];

            /// The word in the `kind` column.
            pub fn as_str(self) -> &'static str {
                match self {
                    $(EventKind::$kind => $word,)*
                }
            }
        }
    };
}

event_kinds! {
    /// A phase starts (`gathering`, `flight`) or the mission arrives (`arrived`) or ends its
    /// patrol (`patrolled …`).
    Phase = "phase",
    /// A waypoint of the task is passed (`passed k lap l`), or flown for (`to k`).
    Waypoint = "waypoint",
    /// A scheduled fault strikes; the detail is its kind.
    Fault = "fault",
    /// The survivors declare a silent member lost.
    Detected = "detected",
    /// A member declared lost is heard again and counted in.
    Rejoined = "rejoined",
    /// A formation takes effect; the detail is a [`Reformation`].
    Reformation = "reformation",
    /// The formation error holds under the threshold again after a loss, from this row.
    Recovered = "recovered",
    /// The leader follows a new path.
    Plan = "plan",
    /// The formation closes its spacing to fit a path.
    Squeeze = "squeeze",
    /// The formation takes its own spacing again.
    Restore = "restore",
    /// At the goal but out of shape for half the stall time, the formation's slots are
    /// assigned again from where the members are.
    Reassign = "reassign",
    /// No progress for `stall_iterations`.
    Stall = "stall",
    /// The mission ends as failed; the detail is the reason.
    MissionFailed = "mission_failed",
    /// A subswarm's ring opens or closes its gaps round obstacles (`formation.yield`); the
    /// detail is a [`Reformation`] listing the slots that moved.
    Yield = "yield",
    /// An order of the timed plan takes effect: a pop-up obstacle, one cleared, a new
    /// formation or a new task.
    Order = "order",
    /// A member's state went non-finite or absurd and it was taken out.
    Quarantine = "quarantine",
    /// Terms of the paper's potential hit its singular line.
    Singularity = "singularity",
}

impl fmt::Display for EventKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for EventKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        EventKind::ALL
            .iter()
            .copied()
            .find(|k| k.as_str() == s)
            .ok_or_else(|| format!("unknown event kind {s:?}"))
    }
}

/// A line of `events.csv`.
#[derive(Clone, Debug, PartialEq)]
pub struct Event {
    /// The row it belongs to.
    pub iteration: u64,
    /// What happened.
    pub kind: EventKind,
    /// The member concerned, if one is.
    pub uav: Option<usize>,
    /// What it says (the `detail` column).
    pub detail: Detail,
}

/// What an event says: free text, or the slots of a [`EventKind::Reformation`] or a
/// [`EventKind::Yield`], kept typed (a million members' slots are 32 bytes each this way, about
/// 76 as text) and written out as text in `events.csv`.
#[derive(Clone, Debug, PartialEq)]
pub enum Detail {
    /// Free text.
    Text(String),
    /// A formation's slots.
    Slots(Box<Reformation>),
}

impl Detail {
    /// The detail of an event of `kind` as `events.csv` writes it: typed slots for the kinds
    /// that list them, text for the others.
    pub fn parse(kind: EventKind, text: &str) -> Result<Detail, String> {
        Ok(match kind {
            EventKind::Reformation | EventKind::Yield => Detail::from(text.parse::<Reformation>()?),
            _ => Detail::Text(text.to_string()),
        })
    }

    /// The slots, if the detail lists them.
    pub fn slots(&self) -> Option<&Reformation> {
        match self {
            Detail::Slots(r) => Some(r),
            Detail::Text(_) => None,
        }
    }
}

impl fmt::Display for Detail {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Detail::Text(t) => f.write_str(t),
            Detail::Slots(r) => r.fmt(f),
        }
    }
}

impl From<String> for Detail {
    fn from(text: String) -> Detail {
        Detail::Text(text)
    }
}

impl From<&str> for Detail {
    fn from(text: &str) -> Detail {
        Detail::Text(text.to_string())
    }
}

impl From<Reformation> for Detail {
    fn from(r: Reformation) -> Detail {
        Detail::Slots(Box::new(r))
    }
}

impl PartialEq<&str> for Detail {
    fn eq(&self, text: &&str) -> bool {
        matches!(self, Detail::Text(t) if t == text)
    }
}

/// A member's slot as a reformation event lists it: `m:dx:dy`, or `m:dx:dy:s` in subswarms.
/// (Numbers as `u32`, and no subswarm as `u32::MAX` rather than an `Option` that would pad
/// the slot to 32 bytes: a million members' slots are kept in the events.)
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Slot {
    /// The member.
    pub member: u32,
    /// Its subswarm, `FLAT` for none (see [`Slot::subswarm`]).
    subswarm: u32,
    /// Its offset from the swarm's anchor, world frame, map units.
    pub offset: DVec2,
}

impl Slot {
    const FLAT: u32 = u32::MAX;

    /// Member `member`'s slot at `offset`, in subswarm `subswarm` (`None`: a swarm not flown
    /// in subswarms). Subswarm numbers are below the member count, far under `u32::MAX`.
    pub fn new(member: u32, offset: DVec2, subswarm: Option<u32>) -> Slot {
        Slot {
            member,
            subswarm: subswarm.unwrap_or(Slot::FLAT),
            offset,
        }
    }

    /// Its subswarm, in a swarm flown in subswarms.
    pub fn subswarm(&self) -> Option<u32> {
        (self.subswarm != Slot::FLAT).then_some(self.subswarm)
    }
}

/// Which slots a reformation event changes.
#[derive(Clone, Debug, PartialEq)]
pub enum Scope {
    /// Every slot is listed: the formation is these slots and no others.
    Whole,
    /// One subswarm took new slots (the listed ones), perhaps with another merged into it;
    /// `without` lost theirs; every other member keeps its slot.
    Subswarm {
        /// The subswarm re-formed.
        subswarm: usize,
        /// A subswarm merged into it.
        merged: Option<usize>,
        /// The members lost.
        without: Vec<usize>,
    },
    /// One subswarm's ring yields round obstacles: the listed slots moved along it, every
    /// other member keeps its slot.
    Yield {
        /// The subswarm.
        subswarm: usize,
    },
    /// Every member keeps its slot; `without` lost theirs (a flat large swarm's repair).
    Kept {
        /// The members lost.
        without: Vec<usize>,
    },
}

/// The detail of a reformation event: the shape's name, the scope and the slots listed, enough
/// to recompute the formation error from the files (SPEC 6).
#[derive(Clone, Debug, PartialEq)]
pub struct Reformation {
    /// The shape's name, e.g. `6-gon` or `grid 5x4 of 20 subswarms (16-gons)`.
    pub shape: String,
    /// Which slots change.
    pub scope: Scope,
    /// The slots listed (every slot for [`Scope::Whole`]), member order.
    pub slots: Vec<Slot>,
}

fn ids(list: &[usize]) -> String {
    list.iter()
        .map(usize::to_string)
        .collect::<Vec<_>>()
        .join(" ")
}

impl fmt::Display for Reformation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "shape={}; ", self.shape)?;
        match &self.scope {
            Scope::Whole => {}
            Scope::Subswarm {
                subswarm,
                merged,
                without,
            } => {
                write!(f, "subswarm {subswarm}")?;
                if let Some(g) = merged {
                    write!(f, ", subswarm {g} merged into it")?;
                }
                write!(f, ", without {}; ", ids(without))?;
            }
            Scope::Yield { subswarm } => write!(f, "yield of subswarm {subswarm}; ")?,
            Scope::Kept { without } => return write!(f, "kept slots, without {}", ids(without)),
        }
        f.write_str("slots=")?;
        for (k, s) in self.slots.iter().enumerate() {
            let sep = if k == 0 { "" } else { " " };
            write!(f, "{sep}{}:{}:{}", s.member, s.offset.x, s.offset.y)?;
            if let Some(g) = s.subswarm() {
                write!(f, ":{g}")?;
            }
        }
        Ok(())
    }
}

impl FromStr for Reformation {
    type Err = String;
    fn from_str(detail: &str) -> Result<Self, String> {
        let bad = || format!("bad reformation detail {detail:?}");
        let rest = detail.strip_prefix("shape=").ok_or_else(bad)?;
        let (shape, rest) = rest.split_once("; ").ok_or_else(bad)?;
        let number = |s: &str| s.parse::<usize>().map_err(|_| bad());
        let small = |s: &str| s.parse::<u32>().map_err(|_| bad());
        let list = |s: &str| {
            s.split_whitespace()
                .map(number)
                .collect::<Result<Vec<_>, _>>()
        };
        let (scope, slots) = if let Some(slots) = rest.strip_prefix("slots=") {
            (Scope::Whole, slots)
        } else if let Some(rest) = rest.strip_prefix("yield of subswarm ") {
            let (subswarm, slots) = rest.split_once("; slots=").ok_or_else(bad)?;
            let subswarm = number(subswarm)?;
            (Scope::Yield { subswarm }, slots)
        } else if let Some(without) = rest.strip_prefix("kept slots, without ") {
            let without = list(without)?;
            (Scope::Kept { without }, "")
        } else {
            let head = rest.strip_prefix("subswarm ").ok_or_else(bad)?;
            let (head, slots) = head.split_once("; slots=").ok_or_else(bad)?;
            let (which, without) = head.split_once(", without ").ok_or_else(bad)?;
            let (subswarm, merged) = match which.split_once(", subswarm ") {
                Some((s, m)) => {
                    let m = m.strip_suffix(" merged into it").ok_or_else(bad)?;
                    (number(s)?, Some(number(m)?))
                }
                None => (number(which)?, None),
            };
            let without = list(without)?;
            let scope = Scope::Subswarm {
                subswarm,
                merged,
                without,
            };
            (scope, slots)
        };
        let slots = slots
            .split_whitespace()
            .map(|s| {
                let mut p = s.split(':');
                let mut next = || p.next().ok_or_else(bad);
                let member = small(next()?)?;
                let x = next()?.parse().map_err(|_| bad())?;
                let y = next()?.parse().map_err(|_| bad())?;
                let subswarm = p.next().map(small).transpose()?;
                if subswarm == Some(Slot::FLAT) {
                    return Err(bad());
                }
                Ok(Slot::new(member, DVec2::new(x, y), subswarm))
            })
            .collect::<Result<Vec<_>, String>>()?;
        Ok(Reformation {
            shape: shape.to_string(),
            scope,
            slots,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn event_kinds_round_trip_through_their_words() {
        for &k in EventKind::ALL {
            assert_eq!(k.as_str().parse::<EventKind>(), Ok(k));
        }
        assert!("nonsense".parse::<EventKind>().is_err());
    }

    #[test]
    fn reformations_are_written_as_before_and_read_back() {
        let slot = |member, x, y, subswarm| Slot::new(member, DVec2::new(x, y), subswarm);
        let cases = [
            (
                Reformation {
                    shape: "6-gon, leader on a vertex".into(),
                    scope: Scope::Whole,
                    slots: vec![slot(0, 1.5, 0.0, None), slot(3, -0.75, 1.299, None)],
                },
                "shape=6-gon, leader on a vertex; slots=0:1.5:0 3:-0.75:1.299",
            ),
            (
                Reformation {
                    shape: "grid 2x2".into(),
                    scope: Scope::Kept {
                        without: vec![1, 3],
                    },
                    slots: vec![],
                },
                "shape=grid 2x2; kept slots, without 1 3",
            ),
            (
                Reformation {
                    shape: "grid 1x2 of 2 subswarms (2-gons)".into(),
                    scope: Scope::Subswarm {
                        subswarm: 1,
                        merged: Some(0),
                        without: vec![0],
                    },
                    slots: vec![slot(2, 5.0, 5.0, Some(1)), slot(3, 6.0, 6.5, Some(1))],
                },
                "shape=grid 1x2 of 2 subswarms (2-gons); subswarm 1, subswarm 0 merged into \
                 it, without 0; slots=2:5:5:1 3:6:6.5:1",
            ),
            (
                Reformation {
                    shape: "g".into(),
                    scope: Scope::Subswarm {
                        subswarm: 4,
                        merged: None,
                        without: vec![7, 9],
                    },
                    slots: vec![slot(8, 0.1, -0.2, Some(4))],
                },
                "shape=g; subswarm 4, without 7 9; slots=8:0.1:-0.2:4",
            ),
            (
                Reformation {
                    shape: "g".into(),
                    scope: Scope::Yield { subswarm: 2 },
                    slots: vec![slot(5, 1.25, -3.5, Some(2))],
                },
                "shape=g; yield of subswarm 2; slots=5:1.25:-3.5:2",
            ),
        ];
        for (r, text) in cases {
            assert_eq!(r.to_string(), text);
            assert_eq!(text.parse::<Reformation>(), Ok(r));
        }
        assert!("nonsense".parse::<Reformation>().is_err());
        assert!("shape=x; slots=1:2".parse::<Reformation>().is_err());
        // The one subswarm number a slot cannot hold.
        assert!(
            "shape=x; slots=1:2:3:4294967295"
                .parse::<Reformation>()
                .is_err()
        );
        assert_eq!(
            slot(1, 2.0, 3.0, Some(4294967294)).subswarm(),
            Some(4294967294)
        );
        assert_eq!(slot(1, 2.0, 3.0, None).subswarm(), None);
        // 24 bytes a slot: a million members' first formation is kept in the events.
        assert_eq!(std::mem::size_of::<Slot>(), 24);
    }
}
