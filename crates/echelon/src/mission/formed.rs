//! The formation in force and its regime, and how a new one is assigned (SPEC 4.2).

use glam::{DVec2, DVec3};

use super::regime::{Regime, regime_for};
use crate::formation::{Formation, ShapeKind};
use crate::record::{Reformation, Scope, Slot};
use crate::scenario::Scenario;

/// The formation in force, the rules its size brings, and a count of the changes to it (a
/// stage that built something from the formation knows whether it is still the same).
#[derive(Debug)]
pub(crate) struct Formed {
    pub formation: Formation,
    pub regime: Box<dyn Regime>,
    pub epoch: u64,
    /// A yielding ring's slots slid along it this step (`formation.yield`): by member, how far
    /// (zero for the rest; empty when nothing ever slid), fed forward like the anchor's step.
    pub slid: Vec<DVec2>,
    /// The members whose `slid` is not zero.
    pub sliding: Vec<usize>,
}

impl Formed {
    /// A formation in force from now on, its subswarm leaders (if any) on their slots round
    /// `anchor`. The subswarm leaders' errors of this step carry over.
    pub fn new(formation: Formation, anchor: DVec3, previous: Option<&dyn Regime>) -> Formed {
        let regime = regime_for(&formation, anchor, previous);
        Formed {
            formation,
            regime,
            epoch: 0,
            slid: Vec::new(),
            sliding: Vec::new(),
        }
    }

    /// Replaces the formation (a re-formation, a squeeze, a restore).
    pub fn replace(&mut self, formation: Formation, anchor: DVec3) {
        self.regime = regime_for(&formation, anchor, Some(self.regime.as_ref()));
        self.formation = formation;
        self.epoch += 1;
    }

    /// The formation changed in place (a repair).
    pub fn touched(&mut self) {
        self.epoch += 1;
    }

    /// The formation now in force, with every slot, so that E can be recomputed from the
    /// files. In subswarms each slot also names its member's subswarm (`m:dx:dy:s`), which
    /// with the slots gives every member's formation neighbours (the 8 nearest slots of its
    /// subswarm).
    pub fn record(&self) -> Reformation {
        let f = &self.formation;
        let sub = f.subswarms();
        // Sized up front: at a million members a grown list would waste a quarter of its size.
        let mut slots = Vec::with_capacity(f.members().len());
        slots.extend(f.members().iter().filter_map(|&m| {
            let subswarm = sub.and_then(|sub| sub.of(m)).map(|s| s as u32);
            Some(Slot::new(m as u32, f.offset(m)?, subswarm))
        }));
        Reformation {
            shape: f.shape.clone(),
            scope: Scope::Whole,
            slots,
        }
    }
}

/// The formation for `members` with `shape` at `spacing` round `anchor`, facing the target: in
/// subswarms for a large VLT swarm (the scenario's `formation.subswarm`), flat otherwise; with
/// `lt_leader` (LT) that member on the top slot.
pub(crate) fn assign_for(
    scenario: &Scenario,
    shape: &ShapeKind,
    spacing: f64,
    members: &[usize],
    positions: &[DVec3],
    anchor: DVec3,
    lt_leader: Option<usize>,
) -> Formation {
    let toward = heading(anchor, scenario.target);
    match lt_leader {
        Some(l) => Formation::assign(shape, spacing, members, positions, anchor, toward, Some(l)),
        None => Formation::assign_subswarms(
            shape,
            spacing,
            scenario.subswarms,
            members,
            positions,
            anchor,
            toward,
        ),
    }
}

/// Where each member should be: its slot round `anchor`, or where it is without one. What a
/// distributed swarm assigns new slots from, since every member knows the slots alike.
pub(crate) fn slot_positions(f: &Formation, anchor: DVec3, positions: &[DVec3]) -> Vec<DVec3> {
    (0..positions.len())
        .map(|m| match f.offset(m) {
            Some(o) => anchor + o.extend(0.0),
            None => positions[m],
        })
        .collect()
}

/// Unit x–y direction from `from` toward `to` (+x when they coincide).
fn heading(from: DVec3, to: DVec3) -> DVec2 {
    (to - from).truncate().try_normalize().unwrap_or(DVec2::X)
}
