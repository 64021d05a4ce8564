//! The sense stage's tests: what a member senses and hears, against brute force.

use crate::mission::fixture::square;

#[test]
fn a_member_senses_exactly_the_bodies_within_its_sensor_radius() {
    let mut m = square("[params]\nepsilon_r = 1.6\n");
    // Side 1.5 (within 1.6), diagonal 2.12 (beyond): each member senses its two sides.
    m.sense();
    for i in 0..4 {
        let mut got: Vec<u32> = m.chunks.list()[0].sensed_of(i).to_vec();
        got.sort_unstable();
        let want: Vec<u32> = (0..4u32)
            .filter(|&j| j as usize != i)
            .filter(|&j| (m.swarm.position[i] - m.swarm.position[j as usize]).length() <= 1.6)
            .collect();
        assert_eq!(got, want, "member {i}");
        assert_eq!(want.len(), 2);
    }
}

#[test]
fn out_of_comm_range_a_neighbour_is_not_heard() {
    // Sides 1.5, diagonals 2.12: a range of 2 links each member with its two sides only.
    let mut m = square("[params]\ncomm_range = 2.0\n");
    m.sense();
    for i in 0..4 {
        let heard: Vec<usize> = {
            let mut v = Vec::new();
            m.formed.formation.each_link(i, |l| {
                if m.views.heard[i] & (1 << l.entry) != 0 {
                    v.push(l.member);
                }
            });
            v
        };
        let near: Vec<usize> = (0..4)
            .filter(|&j| j != i && (m.swarm.position[i] - m.swarm.position[j]).length() <= 2.0)
            .collect();
        assert_eq!(heard, near, "member {i}");
    }
}
