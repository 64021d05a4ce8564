//! The resilient mode's view (`params.resilient`): a member checks what its neighbours
//! report against what it senses, and leaves out the `resilient_f` least consistent with the
//! formation.

use glam::DVec3;

use super::parallel::Chunk;
use super::sense::Seen;
use crate::control::{Neighbour, Sensed};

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
        seen.bodies_of(i, ids, bodies);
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
        neighbours.retain_mut(|n| {
            // Sensed formation members (those with a desired distance).
            let sensed = sensed
                .iter()
                .filter(|s| s.desired.is_some())
                .map(|s| s.position)
                .min_by(|a, b| {
                    (*a - n.position)
                        .length()
                        .total_cmp(&(*b - n.position).length())
                });
            match sensed {
                Some(y) if (y - n.position).length() <= tolerance => true,
                Some(y)
                    if (x - n.position).length() > p.epsilon_r
                        && (x - y).length() > 0.8 * p.epsilon_r =>
                {
                    true
                }
                Some(y) => {
                    n.position = y;
                    true
                }
                // Claimed close, but nothing there.
                None => (x - n.position).length() > 0.8 * p.epsilon_r,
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
