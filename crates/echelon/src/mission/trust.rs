//! The resilient mode's view (`params.resilient`): a member checks what its neighbours
//! report against what it senses, and leaves out the `resilient_f` least consistent with the
//! formation.

use glam::DVec3;

use super::parallel::Chunk;
use super::sense::Seen;
use crate::control::{Neighbour, Sensed};

/// The most sensed bodies no neighbour claims that a member keeps track of: more would be more
/// liars than the mode tolerates by far.
const UNCLAIMED: usize = 8;

/// Member i's neighbours as it trusts them (resilient mode), appended to the chunk's lists.
/// The leader UAV checks its neighbours against no sensing: its view is never built with it.
pub(crate) fn trust(seen: &Seen, i: usize, mask: u64, chunk: &mut Chunk) {
    let origin = seen.origin_of(i);
    let Chunk {
        neighbours,
        bodies,
        sensed,
        sensed_start,
        trusted,
        first,
        ..
    } = chunk;
    seen.neighbours(i, mask, origin, neighbours);
    bodies.clear();
    if !seen.flies(i) {
        let k = i - *first;
        let ids = &sensed[sensed_start[k] as usize..];
        seen.bodies_of(i, mask, ids, bodies);
    }
    seen.distrust(i, neighbours, bodies);
    trusted.extend_from_slice(neighbours);
}

impl Seen<'_> {
    /// Resilient mode: a received position that disagrees with what the member's own sensors
    /// see of that member (within ε_r) is replaced by the sensed one; a member claimed to be
    /// within sensing range where nothing is sensed is dropped; then the `resilient_f`
    /// neighbours least consistent with the formation are left out: the largest of
    /// |d_ij − ‖x_i − x_j‖| and of x_j's distance from its own slot round the anchor.
    fn distrust(&self, i: usize, neighbours: &mut Vec<Neighbour>, sensed: &[Sensed]) {
        let p = self.params;
        let x = self.swarm.position[i];
        let tolerance = 0.25 * p.epsilon_r;
        // Sensed formation members (those with a desired distance).
        let bodies = || {
            sensed
                .iter()
                .filter(|s| s.desired.is_some())
                .map(|s| s.position)
        };
        // A sensed body no neighbour's claim is at: someone there lies about where it is.
        // (Bodies carry no names: in a formation tighter than ε_r a neighbour claimed beyond
        // sensing range has honest neighbours of its own near the member, which its claim
        // must not be replaced with.)
        let claims_at = |y: DVec3| {
            neighbours
                .iter()
                .any(|n| (y - n.position).length() <= tolerance)
        };
        let mut unclaimed = [DVec3::NAN; UNCLAIMED];
        let mut count = 0;
        for y in bodies().filter(|&y| !claims_at(y)).take(UNCLAIMED) {
            unclaimed[count] = y;
            count += 1;
        }
        let unclaimed = &unclaimed[..count];
        let nearest = |c: DVec3, among: &mut dyn Iterator<Item = DVec3>| {
            among.min_by(|a, b| (*a - c).length().total_cmp(&(*b - c).length()))
        };
        neighbours.retain_mut(|n| {
            let c = n.position;
            match nearest(c, &mut bodies()) {
                Some(y) if (y - c).length() <= tolerance => true,
                // Claimed beyond sensing range: what is sensed cannot gainsay it, unless a body
                // no one claims is close by (the liar's own).
                Some(_) if (x - c).length() > p.epsilon_r => {
                    match nearest(c, &mut unclaimed.iter().copied()) {
                        Some(u) if (x - u).length() <= 0.8 * p.epsilon_r => n.position = u,
                        _ => {}
                    }
                    true
                }
                Some(y) => {
                    n.position = nearest(c, &mut unclaimed.iter().copied()).unwrap_or(y);
                    true
                }
                // Claimed close, but nothing there.
                None => (x - c).length() > 0.8 * p.epsilon_r,
            }
        });
        let f = p.resilient_f as usize;
        if neighbours.len() > f + 1 {
            // Inconsistent with the member itself (its distance off d_ij), or with the anchor
            // everyone shares (off its own slot): a liar whose neighbours have bent to fit its
            // lie, as they do when it lies from the start of gathering, is still far off its slot.
            let anchor = self.anchor_of(i, DVec3::ZERO).map(|(a, _, _)| a);
            let misfit = |n: &Neighbour| {
                let apart = (n.desired - (x - n.position).length()).abs();
                let off_slot = anchor.map_or(0.0, |a| {
                    (n.position - (a.truncate() + n.offset).extend(a.z)).length()
                });
                apart.max(off_slot)
            };
            neighbours.sort_by(|a, b| misfit(a).total_cmp(&misfit(b)));
            neighbours.truncate(neighbours.len() - f);
        }
    }
}
