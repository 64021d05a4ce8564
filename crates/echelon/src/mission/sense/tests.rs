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

#[test]
fn a_large_swarms_member_a_fence_holds_is_pushed_as_by_an_obstacle() {
    // 100 members spawned beside a keep-out: a large swarm flows round what holds its members,
    // and a fence across its gathering footprint had held those against it off their slots,
    // and the whole gathering with them (0 of 20 seeds of one generated run).
    let text = "name = \"fenced\"\nseed = 2\n[swarm]\ncount = 100\n\
        spawn = { kind = \"random_box\", min = [0.0, 0.0, 0.0], max = [14.0, 14.0, 3.0] }\n\
        [target]\nposition = [40.0, 7.0, 5.0]\n\
        [[geofence]]\nkind = \"keep_out\"\npolygon = [[6.0, 6.0], [9.0, 6.0], [9.0, 9.0], [6.0, 9.0]]\n";
    let s = crate::Scenario::from_toml_str(text, "fenced.toml").unwrap();
    let zone = s.geofences[0].clone();
    let eps = s.params.epsilon_r;
    let mut m = crate::Mission::new(s).unwrap();
    m.sense();
    let mut held = 0;
    for i in 0..100 {
        let near = zone.signed_distance_xy(m.swarm.position[i].truncate()) < eps;
        assert_eq!(m.views.pushed[i], near, "member {i}");
        held += usize::from(near);
    }
    assert!(held > 0, "some members start within ε_r of the fence");
}
