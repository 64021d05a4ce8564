//! Formation: shapes, slot assignment and desired distances (SPEC 4.2, Eq. 4).

mod assignment;
mod shape;

pub use assignment::assign;
pub use shape::{Shape, ShapeKind};

use glam::{DVec2, DVec3};

/// The formation in force: which members hold which slot, as world-frame offsets from the
/// anchor (the virtual leader in VLT, the leader UAV in LT).
#[derive(Clone, Debug, PartialEq)]
pub struct Formation {
    /// Shape name, for the events.
    pub shape: String,
    /// `offsets[i]` is member i's slot offset, `None` when i is not in the formation.
    offsets: Vec<Option<DVec2>>,
    /// Members in the formation, ascending.
    members: Vec<usize>,
    /// Largest slot distance from the anchor, r_f.
    pub radius: f64,
}

impl Formation {
    /// Builds the shape for `members` and assigns its slots (SPEC 4.2).
    ///
    /// `heading` (unit, x–y) is where the shape's top points. With `leader = Some(l)` (LT), `l`
    /// takes the slot furthest ahead and every offset is taken relative to that slot, so that
    /// the leader's own offset is zero; the others are assigned to the remaining slots.
    pub fn assign(
        kind: &ShapeKind,
        spacing: f64,
        members: &[usize],
        positions: &[DVec3],
        anchor: DVec3,
        heading: DVec2,
        leader: Option<usize>,
    ) -> Formation {
        let kind = kind.for_count(members.len());
        let shape = kind.slots(members.len(), spacing);
        let world: Vec<DVec2> = shape.offsets.iter().map(|p| heading.rotate(*p)).collect();
        let mut offsets = vec![None; positions.len()];
        let mut members: Vec<usize> = members.to_vec();
        members.sort_unstable();
        let (followers, slots, origin) = match leader.filter(|l| members.contains(l)) {
            Some(l) => {
                let top = (0..world.len())
                    .max_by(|&a, &b| {
                        let (pa, pb) = (shape.offsets[a], shape.offsets[b]);
                        pa.x.total_cmp(&pb.x)
                            .then(pb.y.abs().total_cmp(&pa.y.abs()))
                            .then(b.cmp(&a))
                    })
                    .expect("a leader implies one slot at least");
                offsets[l] = Some(DVec2::ZERO);
                let rest: Vec<DVec2> = world
                    .iter()
                    .enumerate()
                    .filter(|(k, _)| *k != top)
                    .map(|(_, p)| *p)
                    .collect();
                let followers: Vec<usize> = members.iter().copied().filter(|&m| m != l).collect();
                (followers, rest, world[top])
            }
            None => (members.clone(), world, DVec2::ZERO),
        };
        let anchor_xy = anchor.truncate();
        let relative: Vec<DVec2> = followers
            .iter()
            .map(|&m| positions[m].truncate() - anchor_xy)
            .collect();
        let slots: Vec<DVec2> = slots.iter().map(|p| *p - origin).collect();
        for (k, slot) in assign(&relative, &slots).into_iter().enumerate() {
            offsets[followers[k]] = Some(slots[slot]);
        }
        let radius = offsets
            .iter()
            .flatten()
            .map(|p| p.length())
            .fold(0.0, f64::max);
        Formation {
            shape: shape.name,
            offsets,
            members,
            radius,
        }
    }

    /// Member i's slot offset from the anchor, world frame.
    pub fn offset(&self, i: usize) -> Option<DVec2> {
        self.offsets.get(i).copied().flatten()
    }

    pub fn contains(&self, i: usize) -> bool {
        self.offset(i).is_some()
    }

    /// The members in the formation, ascending.
    pub fn members(&self) -> &[usize] {
        &self.members
    }

    /// Eq. 4: the desired distance between members i and j, `d_ij = ‖p_i − p_j‖` over slots.
    pub fn desired_distance(&self, i: usize, j: usize) -> Option<f64> {
        Some((self.offset(i)? - self.offset(j)?).length())
    }

    /// Counts a member in again (heard after it was declared lost); it gets a slot at the next
    /// assignment, which the caller makes at once.
    pub fn add(&mut self, i: usize) {
        if !self.members.contains(&i) {
            self.members.push(i);
            self.members.sort_unstable();
        }
    }

    /// Drops a member (it was lost); the others keep their slots until the next assignment.
    pub fn remove(&mut self, i: usize) {
        if let Some(slot) = self.offsets.get_mut(i) {
            *slot = None;
        }
        self.members.retain(|&m| m != i);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn assignment_respects_heading_and_desired_distances() {
        let positions: Vec<DVec3> = [[0.0, 0.0], [3.0, 0.0], [1.5, 2.0]]
            .iter()
            .map(|p| DVec3::new(p[0], p[1], 5.0))
            .collect();
        let anchor = DVec3::new(1.5, 0.8, 5.0);
        let heading = DVec2::new(0.0, 1.0);
        let f = Formation::assign(
            &ShapeKind::Auto,
            1.5,
            &[0, 1, 2],
            &positions,
            anchor,
            heading,
            None,
        );
        assert_eq!(f.shape, "triangle");
        for (i, j) in [(0, 1), (1, 2), (0, 2)] {
            assert!((f.desired_distance(i, j).unwrap() - 1.5).abs() < 1e-12);
        }
        // The top vertex points along the heading (+y) and goes to member 2, the one up there.
        let top = f.offset(2).unwrap();
        assert!(top.x.abs() < 1e-12 && top.y > 0.0);
        assert!((f.radius - 1.5 / 3f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn lt_leader_takes_the_top_at_offset_zero() {
        let positions: Vec<DVec3> = (0..4).map(|k| DVec3::new(k as f64, 0.0, 5.0)).collect();
        let f = Formation::assign(
            &ShapeKind::Auto,
            1.5,
            &[0, 1, 2, 3],
            &positions,
            positions[0],
            DVec2::X,
            Some(0),
        );
        assert_eq!(f.offset(0), Some(DVec2::ZERO));
        assert!(
            (1..4).all(|m| f.offset(m).unwrap().x < 0.0),
            "followers behind the leader"
        );
        assert!(
            (f.desired_distance(0, 1).unwrap() - 1.5).abs() < 1e-9
                || (f.desired_distance(0, 3).unwrap() - 1.5).abs() < 1e-9
        );
    }

    #[test]
    fn remove_drops_a_member() {
        let positions: Vec<DVec3> = (0..3).map(|k| DVec3::new(k as f64, 1.0, 5.0)).collect();
        let mut f = Formation::assign(
            &ShapeKind::Auto,
            1.5,
            &[0, 1, 2],
            &positions,
            DVec3::ZERO,
            DVec2::X,
            None,
        );
        f.remove(1);
        assert_eq!(f.members(), &[0, 2]);
        assert!(f.desired_distance(0, 1).is_none());
    }
}
