//! A subswarm's ring that yields round obstacles (`formation.yield`, a large swarm in
//! subswarms).
//!
//! Seen from a subswarm's leader flying along its heading, an obstacle's footprint grown by the
//! slots' clearance (a disc of half-width w) sweeps back through the band |y − y_c| ≤ w. Where
//! that band crosses the ring of slots, the ring opens a gap before the obstacle reaches it: the
//! slots in the arc slide along the ring to either side, their neighbours closing up, and slide
//! back once it has passed. The ring keeps its radius and its order, so the members keep their
//! neighbours and nobody is pushed off a slot (the obstacle passes through the gap, or through
//! the empty middle of the ring).
//!
//! A gap opens over a ramp of relative travel twice the arc a slot may slide, so that no slot
//! slides at more than half the speed at which the obstacle comes; the members are fed their
//! slots' slides forward, as they are the anchor's step, and keep their places in the ring. A
//! continuous map of the ring onto the ring less an arc has to break somewhere: each gap breaks
//! it at a cut between two slots, chosen when the gap starts to open (when it moves nobody) and
//! kept until it has closed again. Gaps that overlap add up, each taken from the home angles,
//! so no slot ever jumps across a cut; however crowded, neighbouring slots keep 0.6 of a pitch
//! apart. A gap also opens and closes no faster than its ramp at the leader's speed, whatever
//! happens (a turn, a start next to an obstacle), and a slot moves at most half λ a step.

use std::f64::consts::{PI, TAU};

use glam::{DVec2, DVec3};

use super::{Desired, Formation, largest_offset, row_distance};
use crate::world::Obstacle;

/// Gaps wider than this (half-angle) are not opened: the ring would close up too far. The
/// members are then pushed round that obstacle as without yielding.
const WIDEST: f64 = PI / 4.0;

/// A gap in the ring, broken at `cut` (NaN until it is placed, see [`open`]): fully open it is
/// centred at world angle `centre`, `half` wide each side; a fraction `open` of the way, it is
/// that fraction as wide, and as far from the cut toward `centre`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Gap {
    pub centre: f64,
    pub half: f64,
    pub open: f64,
    pub cut: f64,
    /// How far along the ring the slots either side close up, beyond the gap (angle).
    pub spread: f64,
    /// The obstacle and which of its arcs.
    pub obstacle: u32,
    pub arc: u8,
}

/// A ring's slots that slid at one step: member, new offset, how far it moved.
pub type Slides = Vec<(usize, DVec2, DVec2)>;

impl Formation {
    /// Each subswarm's ring, its leader at `leaders[s]`, the swarm flying along unit `heading`
    /// at `speed` (λ: a gap opens no faster than it would at full speed; zero heading: holding,
    /// nothing to yield to), opens and closes its gaps for `obstacles`, its slots kept
    /// `clearance` from their surfaces (see the module's documentation). A subswarm's slots
    /// change when one is more than `tolerance` from where its gaps put it, or once its last
    /// gap has closed (back to its polygon exactly), each by at most half `speed` along the
    /// ring; each change is returned with the slots that moved, their
    /// new offsets and how far they moved. The formation links stay: a ring keeps its order,
    /// so its members their neighbours. Nothing yields in subswarms split without `yields`.
    pub fn yield_subswarms(
        &mut self,
        leaders: &[DVec3],
        heading: DVec2,
        speed: f64,
        obstacles: &[Obstacle],
        clearance: f64,
        tolerance: f64,
    ) -> Vec<(usize, Slides)> {
        let mut changes = Vec::new();
        if heading == DVec2::ZERO {
            return changes;
        }
        let Formation {
            offsets,
            graph,
            desired,
            subswarms: Some(sub),
            ..
        } = self
        else {
            return changes;
        };
        // Rings that do not yield keep no home slots to return to.
        if !sub.split().yields {
            return changes;
        }
        let (mut open_now, mut angles, mut warped) = (Vec::new(), Vec::new(), Vec::new());
        for s in 0..sub.groups.len() {
            let group = &sub.groups[s];
            let (Some(centre), Some(leader)) = (sub.leaders.offset(s), leaders.get(s)) else {
                continue;
            };
            let Some(&first) = group.first() else {
                continue;
            };
            let radius = (sub.home[first] - centre).length();
            if group.len() < 3 || !radius.is_finite() || radius <= 0.0 {
                continue;
            }
            let pitch = TAU / group.len() as f64;
            let at = leader.truncate();
            // Beyond this no gap can be opening: the ring, the band and the longest ramp.
            let far = radius * (1.0 + 2.0 * (WIDEST + 0.5 * pitch));
            let discs = (obstacles.iter().enumerate()).filter_map(|(k, o)| {
                let (c, w) = reach(o, leader.z, clearance)?;
                ((c - at).length() < far + w).then_some((c, w, k as u32))
            });
            gaps(
                at,
                radius,
                heading,
                speed,
                discs,
                pitch,
                &sub.held[s],
                &mut open_now,
            );
            let home = &sub.home;
            let away = |&m: &usize| offsets[m] != Some(home[m]);
            if open_now.is_empty() && !group.iter().any(away) {
                continue;
            }
            angles.clear();
            angles.extend(group.iter().map(|&m| (home[m] - centre).to_angle()));
            open(&angles, &mut open_now, &mut warped);
            sub.held[s].clone_from(&open_now);
            // Where each slot is bound: its polygon's exactly where no gap moves it.
            let target = |k: usize, m: usize| match warped[k] == angles[k] {
                true => home[m],
                false => centre + (home[m] - centre).length() * DVec2::from_angle(warped[k]),
            };
            let behind = (group.iter().enumerate())
                .map(|(k, &m)| (target(k, m) - offsets[m].unwrap_or(DVec2::NAN)).length())
                .fold(0.0, f64::max);
            if !open_now.is_empty() && behind <= tolerance {
                continue;
            }
            // Each slot goes there along the ring by at most `most` a step: the gaps' own
            // ramps keep to half of it, and this bounds what a change of geometry (an arc that
            // splits in two, an obstacle that comes or goes) can ask.
            let most = 0.5 * speed;
            let mut listed = Vec::new();
            for (k, &m) in group.iter().enumerate() {
                let (Some(old), goal) = (offsets[m], target(k, m)) else {
                    continue;
                };
                if old == goal {
                    continue;
                }
                let r = (goal - centre).length();
                let from = (old - centre).to_angle();
                let turn = wrap((goal - centre).to_angle() - from);
                let new = if r * turn.abs() <= most {
                    goal
                } else {
                    centre + r * DVec2::from_angle(from + turn.signum() * most / r)
                };
                offsets[m] = Some(new);
                listed.push((m, new, new - old));
            }
            if let (Some(graph), Desired::Rows(rows)) = (graph.as_ref(), &mut *desired) {
                for &m in group {
                    rows[m] = row_distance(offsets, &graph[m], m, &|_| centre);
                }
            }
            changes.push((s, listed));
        }
        if !changes.is_empty() {
            self.radius = largest_offset(&self.offsets);
        }
        changes
    }
}

/// The disc outside which a point at altitude `z` is at least `clearance` from obstacle `o`:
/// a cylinder's or a sphere's own cross-section grown by it; a box's footprint's bounding disc.
/// `None` if nothing of `o` is within `clearance` of that altitude.
pub(crate) fn reach(o: &Obstacle, z: f64, clearance: f64) -> Option<(DVec2, f64)> {
    match *o {
        Obstacle::Cylinder {
            base,
            radius,
            height,
        } => (z <= height + clearance).then_some((base, radius + clearance)),
        Obstacle::Sphere { center, radius } => {
            let (dz, grown) = (z - center.z, radius + clearance);
            (dz.abs() < grown).then(|| (center.truncate(), (grown * grown - dz * dz).sqrt()))
        }
        Obstacle::Box { min, max } => {
            (z >= min.z - clearance && z <= max.z + clearance).then(|| {
                let half = 0.5 * (max - min).truncate();
                (0.5 * (min + max).truncate(), half.length() + clearance)
            })
        }
    }
}

/// An arc of the ring (angles from the heading, `from` < `to`) the band crosses.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Arc {
    pub from: f64,
    pub to: f64,
}

impl Arc {
    /// The extent along the heading of the ring points on the arc, for a ring of `radius`.
    fn along(&self, radius: f64) -> (f64, f64) {
        let has = |a: f64| {
            let k = ((self.from - a) / TAU).ceil();
            a + k * TAU <= self.to
        };
        let ends = [self.from.cos(), self.to.cos()];
        let hi = if has(0.0) { 1.0 } else { ends[0].max(ends[1]) };
        let lo = if has(PI) { -1.0 } else { ends[0].min(ends[1]) };
        (radius * lo, radius * hi)
    }
}

/// The arcs of a ring of `radius` within the band |y − `y`| ≤ `w` (y across the heading, to
/// its left): none, one (the band reaches past the ring's side), or two (front and back).
/// The whole ring in the band gives none: there is no gap to open.
pub(crate) fn arcs(y: f64, w: f64, radius: f64) -> [Option<Arc>; 2] {
    let (a, b) = ((y - w) / radius, (y + w) / radius);
    let ordered = a.partial_cmp(&b) == Some(std::cmp::Ordering::Less);
    if a >= 1.0 || b <= -1.0 || (a <= -1.0 && b >= 1.0) || !ordered {
        return [None, None];
    }
    if b >= 1.0 {
        let s = a.asin();
        return [
            Some(Arc {
                from: s,
                to: PI - s,
            }),
            None,
        ];
    }
    if a <= -1.0 {
        let s = b.asin();
        return [
            Some(Arc {
                from: -PI - s,
                to: s,
            }),
            None,
        ];
    }
    let (sa, sb) = (a.asin(), b.asin());
    [
        Some(Arc { from: sa, to: sb }),
        Some(Arc {
            from: PI - sb,
            to: PI - sa,
        }),
    ]
}

/// How far open the gap for `arc` is, 0 to 1, with the obstacle's centre at `x` along the
/// heading (the band's half-width `w`): fully open while the obstacle is level with the arc,
/// closing over `ramp` of travel before and after.
pub(crate) fn openness(arc: &Arc, radius: f64, x: f64, w: f64, ramp: f64) -> f64 {
    let (lo, hi) = arc.along(radius);
    let off = (x - hi - w).max(lo - x - w).max(0.0);
    (1.0 - off / ramp).clamp(0.0, 1.0)
}

/// The gaps a ring of `radius` round `leader` flying along unit `heading` at `speed` (map units
/// a step) opens for the discs (centre, half-width, obstacle number) near it, `held` the gaps
/// open at the last step: each keeps its cut, and opens or closes by no more than its ramp
/// allows at that speed (so that a gap met at once, when the leader turns or starts, still
/// opens gently); one no longer called for closes so. `pitch` is the angle between
/// neighbouring slots.
#[allow(clippy::too_many_arguments)]
pub(crate) fn gaps(
    leader: DVec2,
    radius: f64,
    heading: DVec2,
    speed: f64,
    discs: impl Iterator<Item = (DVec2, f64, u32)>,
    pitch: f64,
    held: &[Gap],
    out: &mut Vec<Gap>,
) {
    let turn = heading.to_angle();
    // A slot slides at most the gap and half a pitch (the cut is within half a pitch of the
    // centre it opens toward): a ramp of twice that. Its member is fed the slide forward.
    let ramp = |half: f64| 2.0 * (half + 0.5 * pitch) * radius;
    let rate = |half: f64| speed / ramp(half);
    out.clear();
    for (centre, w, obstacle) in discs {
        let rel = centre - leader;
        let (x, y) = (rel.dot(heading), rel.dot(heading.perp()));
        for (k, arc) in arcs(y, w, radius).iter().enumerate() {
            let Some(arc) = arc else { continue };
            let half = 0.5 * (arc.to - arc.from);
            if half > WIDEST {
                continue;
            }
            let target = openness(arc, radius, x, w, ramp(half));
            let arc_no = k as u8;
            let before = held
                .iter()
                .find(|g| g.obstacle == obstacle && g.arc == arc_no);
            let (open, cut) = match before {
                Some(g) => (
                    target.clamp(g.open - rate(half), g.open + rate(half)),
                    g.cut,
                ),
                None => (target.min(rate(half)), f64::NAN),
            };
            if open <= 0.0 {
                continue;
            }
            out.push(Gap {
                centre: wrap(turn + 0.5 * (arc.from + arc.to)),
                half,
                open,
                cut,
                spread: (2.0 * pitch).max(2.0 * half),
                obstacle,
                arc: arc_no,
            });
        }
    }
    // Those no longer called for close as gently, where they were.
    let n = out.len();
    for g in held {
        let closing = g.open - rate(g.half);
        let kept = (out[..n].iter()).any(|o| o.obstacle == g.obstacle && o.arc == g.arc);
        if !kept && closing > 0.0 {
            out.push(Gap {
                open: closing,
                ..*g
            });
        }
    }
}

/// The slots at `home` (world angles) with `gaps` open, into `out`: each slot moved by the sum
/// of what each gap alone moves it (a gap without a cut yet gets one halfway between the two
/// home slots either side of its centre). Taken from the home angles, which never cross a cut,
/// no slot ever jumps; each gap alone keeps the order and closes a side up by at most a third
/// (its spread is at least twice its half-width), so two overlapping gaps still keep it.
pub(crate) fn open(home: &[f64], gaps: &mut [Gap], out: &mut Vec<f64>) {
    for gap in gaps.iter_mut() {
        if gap.cut.is_nan() {
            gap.cut = cut_near(gap.centre, home);
        }
    }
    out.clear();
    out.extend(home.iter().map(|&a| {
        let moved: f64 = gaps.iter().map(|g| wrap(warp(a, g) - a)).sum();
        if moved == 0.0 { a } else { wrap(a + moved) }
    }));
    separate(home, out);
}

/// Keeps neighbouring slots (in the ring's order, `home`'s) at least 0.6 of their home pitch
/// apart, however many gaps crowd one stretch of the ring: the nearest such angles to `out`
/// (pool-adjacent-violators on the angles less k steps of that least, round the ring from the
/// widest space). Continuous in `out`, and nothing moves when no pair is too close.
fn separate(home: &[f64], out: &mut [f64]) {
    let n = home.len();
    if n < 3 {
        return;
    }
    let least = 0.6 * TAU / n as f64;
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| home[a].total_cmp(&home[b]));
    let ahead = |k: usize| wrap(out[order[(k + 1) % n]] - out[order[k]]);
    if (0..n).all(|k| ahead(k) >= least) {
        return;
    }
    // From the slot after the widest space, where the ring is not crowded.
    let first = ((0..n)
        .max_by(|&a, &b| ahead(a).total_cmp(&ahead(b)))
        .unwrap_or(0)
        + 1)
        % n;
    let mut y = Vec::with_capacity(n);
    let mut u = out[order[first]];
    for k in 0..n {
        if k > 0 {
            u += wrap(out[order[(first + k) % n]] - out[order[(first + k - 1) % n]]);
        }
        y.push(u - k as f64 * least);
    }
    // Pool adjacent violators: blocks of (mean, size), non-decreasing.
    let mut blocks: Vec<(f64, usize)> = Vec::with_capacity(n);
    for &v in &y {
        blocks.push((v, 1));
        while blocks.len() > 1 && blocks[blocks.len() - 2].0 > blocks[blocks.len() - 1].0 {
            let (b, nb) = blocks.pop().unwrap_or_default();
            let (a, na) = blocks.pop().unwrap_or_default();
            blocks.push(((a * na as f64 + b * nb as f64) / (na + nb) as f64, na + nb));
        }
    }
    let mut k = 0;
    for (mean, size) in blocks {
        for _ in 0..size {
            out[order[(first + k) % n]] = wrap(mean + k as f64 * least);
            k += 1;
        }
    }
}

/// The angle halfway between the two slots either side of `centre`.
fn cut_near(centre: f64, angles: &[f64]) -> f64 {
    let after = angles
        .iter()
        .map(|&a| wrap(a - centre))
        .filter(|&d| d >= 0.0)
        .fold(PI, f64::min);
    let before = angles
        .iter()
        .map(|&a| wrap(a - centre))
        .filter(|&d| d < 0.0)
        .fold(-PI, f64::max);
    wrap(centre + 0.5 * (after + before))
}

/// Where a slot at world angle `angle` goes with `gap` open: slots from the cut up to `spread`
/// beyond the gap on either side close up to leave the gap empty; the rest stay.
pub(crate) fn warp(angle: f64, gap: &Gap) -> f64 {
    let drift = wrap(gap.centre - gap.cut);
    let reach = gap.spread + gap.half + drift.abs();
    let d = wrap(angle - gap.cut);
    let (centre, half) = (gap.cut + gap.open * drift, gap.open * gap.half);
    let (lo, hi) = (centre - half, centre + half);
    let (c, c_lo, c_hi) = (gap.cut, gap.cut - reach, gap.cut + reach);
    // The cut's own side of the gap, unrolled next to it.
    let (lo, hi) = (c + wrap(lo - c), c + wrap(hi - c));
    if d >= 0.0 && d < reach {
        wrap(hi + d * (c_hi - hi) / reach)
    } else if d < 0.0 && d > -reach {
        wrap(lo + d * (lo - c_lo) / reach)
    } else {
        angle
    }
}

/// An angle in [−π, π).
pub(crate) fn wrap(a: f64) -> f64 {
    (a + PI).rem_euclid(TAU) - PI
}

#[cfg(test)]
mod tests;
