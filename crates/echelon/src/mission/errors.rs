//! Stage 5, errors (SPEC 4.4, Eq. 22): each active formation member's φ_i from its own view,
//! and E as the 2 % rule reads it.

use glam::DVec3;

use super::flock;
use super::formed::Formed;
use super::parallel::{Chunk, Chunks};
use super::regime::Hold;
use super::sense::{Seen, view};
use crate::control::formation_error;
use crate::flocking::Lattice;
use crate::metrics::{Phi, isolated_phi, phi};
use crate::params::Params;
use crate::world::Status;

/// φ_i of every member this step (0 for those not in the formation), and a buffer.
#[derive(Clone, Debug)]
pub(crate) struct Errors {
    pub phis: Vec<f64>,
    /// In a swarm that flows round obstacles, the φ_i of each member a wall holds, which
    /// `phis` counts as 0 (see [`Hold::held`]); 0 for the others.
    pub held: Vec<f64>,
    /// The hold's buffer; from a record to the next step's φ, in subswarms whose views hold
    /// the truth, the views' φ the record measured (see `record::row`).
    pub scratch: Vec<f64>,
    /// Debug builds: where the reused φ wait while the views' own are measured.
    #[cfg(debug_assertions)]
    pub spare: Vec<f64>,
}

impl Errors {
    /// For a swarm of `n`.
    pub fn new(n: usize) -> Errors {
        Errors {
            phis: vec![0.0; n],
            held: vec![0.0; n],
            scratch: Vec::with_capacity(n),
            #[cfg(debug_assertions)]
            spare: Vec::new(),
        }
    }
}

/// Every member's φ_i from its local view (`heard`, `pushed` from the sense stage).
pub(crate) fn measure(
    errors: &mut Errors,
    heard: &[u64],
    pushed: &[bool],
    chunks: &mut Chunks,
    seen: &Seen,
    lattice: Option<&Lattice>,
) {
    let f = &seen.formed.formation;
    let isolated = isolated_phi(f.members().len(), seen.params.epsilon_r);
    // Member i's φ_i, and whether it is measured from its anchor (where a wall's hold counts).
    let phi_of = |chunk: &mut Chunk, i: usize| -> (f64, bool) {
        if seen.swarm.status[i] != Status::Active || !f.contains(i) || !seen.measures(i) {
            (0.0, false)
        } else if let Some(lattice) = lattice {
            (
                flock::view_phi(seen, i, heard[i], lattice).unwrap_or(isolated),
                false,
            )
        } else if seen.flies(i) {
            // The leader UAV measures itself against its neighbours alone.
            let list: &[_] = if seen.params.resilient {
                chunk.trusted_of(i)
            } else {
                seen.neighbours(i, heard[i], seen.origin_of(i), &mut chunk.neighbours);
                &chunk.neighbours
            };
            let list = list.iter().map(|n| (n.position, n.desired));
            (
                phi(seen.swarm.position[i], None, list).unwrap_or(isolated),
                false,
            )
        } else {
            // φ_i needs no sensing (Eq. 22: neighbours and anchor): summed straight from the
            // view's lists, as `formation_error` sums a built view.
            match seen.anchor_of(i, DVec3::ZERO) {
                Some((anchor, _, origin)) if !seen.params.resilient => {
                    let x = seen.swarm.position[i];
                    let offset = f.offset(i).unwrap_or_default() - origin;
                    let mut phi = Phi::new(x, Some((anchor, offset.length())));
                    seen.each_heard(i, heard[i], |l, p| phi.add(p, l.desired));
                    (phi.value().unwrap_or(0.0), true)
                }
                Some(_) => match view(seen, heard[i], i, DVec3::ZERO, chunk, false) {
                    Some(view) => (formation_error(&view), true),
                    None => (isolated, true),
                },
                // An LT follower that cannot hear its leader cannot place itself.
                None => (isolated, false),
            }
        }
    };
    if !seen.formed.regime.flows() {
        // No member is pushed (see `sense::build`).
        chunks.run(&mut errors.phis, |chunk, members, out| {
            for (k, i) in members.enumerate() {
                out[k] = phi_of(chunk, i).0;
            }
        });
        return;
    }
    let Errors { phis, held, .. } = errors;
    chunks.run2(phis, held, |chunk, members, out, held| {
        for (k, i) in members.enumerate() {
            // A large swarm flows round obstacles: a member an obstacle is pushing does not
            // hold the whole swarm back, but arrival waits for it (`Hold::held`).
            let (phi, anchored) = phi_of(chunk, i);
            (out[k], held[k]) = parted(phi, pushed[i] && anchored);
        }
    });
}

/// A member's φ as E counts it and as arrival alone does: a member a wall holds (`pushed`)
/// counts for arrival only (see [`Hold::held`]).
#[inline]
pub(crate) fn parted(phi: f64, pushed: bool) -> (f64, f64) {
    if pushed { (0.0, phi) } else { (phi, 0.0) }
}

/// E as the 2 % rule reads it this step (see [`super::regime::Regime::hold`]).
pub(crate) fn hold(
    errors: &mut Errors,
    formed: &mut Formed,
    virtual_leader: Option<DVec3>,
    params: &Params,
) -> Hold {
    let Errors {
        phis,
        held,
        scratch,
        ..
    } = errors;
    let mut hold = formed.regime.hold(
        &formed.formation,
        phis,
        virtual_leader,
        params.epsilon_r,
        params.error_threshold,
        scratch,
    );
    if formed.regime.flows() {
        // The maximum is exact in any order.
        hold.held = held.iter().copied().fold(0.0, f64::max) / params.epsilon_r;
        hold.worst = hold.worst.max(hold.held);
    }
    hold
}

#[cfg(test)]
mod tests {
    use crate::control::{LocalView, Neighbour, formation_error};
    use crate::mission::fixture::square;
    use glam::{DVec2, DVec3};

    #[test]
    fn each_members_phi_is_eq_22_of_its_view() {
        let mut m = square("");
        // Member 1 off its slot by 0.3 in y, and everyone hears it: its φ and its
        // neighbours' rise.
        m.swarm.position[1].y += 0.3;
        m.swarm.touched = true;
        m.exchange(1);
        m.sense();
        m.recorder.phis_seen = None;
        m.measure_phis();
        let f = &m.formed.formation;
        let vl = m.leader.virtual_leader().unwrap();
        for i in 0..4 {
            let neighbours: Vec<Neighbour> = (0..4)
                .filter(|&j| j != i)
                .map(|j| {
                    Neighbour::new(
                        m.swarm.position[j],
                        f.offset(j).unwrap(),
                        f.offset(i).unwrap(),
                    )
                })
                .collect();
            let view = LocalView {
                position: m.swarm.position[i],
                offset: f.offset(i).unwrap(),
                anchor: vl,
                anchor_step: DVec3::ZERO,
                neighbours: &neighbours,
                sensed: &[],
                obstacles: &[],
                fences: &[],
                round_to_slot: false,
                clear_by: 0.0,
                margin: 0.0,
                slide: DVec2::ZERO,
            };
            assert_eq!(m.errors.phis[i], formation_error(&view), "member {i}");
        }
        assert!(m.errors.phis[1] > 0.05 && m.errors.phis.iter().all(|p| *p > 0.0));
        // A crashed member measures nothing.
        m.swarm.status[3] = crate::world::Status::Crashed;
        m.measure_phis();
        assert_eq!(m.errors.phis[3], 0.0);
    }
}
