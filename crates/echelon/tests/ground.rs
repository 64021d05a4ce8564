//! The virtual leader keeps z* and the ground: where it is moved out of an obstacle's grown
//! body (its start, a pursued target's escort point), it goes sideways, never up off the
//! flight altitude nor down through a grown bottom under the ground. Found by flying
//! generated scenarios: the leader started at z = 7.1 or −0.5 against z* = 5 or 0.5 and the
//! gathering never ended, and a swarm followed an escort point to z = −1.55 and "arrived".

use echelon::{Mission, Run, Scenario};

fn fly(text: &str) -> Run {
    let s = Scenario::from_toml_str(text, "ground.toml").unwrap_or_else(|e| panic!("{e}"));
    Mission::new(s).unwrap().run()
}

/// Every position recorded at or above the ground, and the virtual leader's first at z*.
fn assert_above_ground(r: &Run, altitude: f64) {
    let first = &r.frames[0].row();
    assert_eq!(first.virtual_leader.map(|v| v.z), Some(altitude));
    for f in &r.frames {
        let row = f.row();
        let vl = row.virtual_leader.into_iter();
        for p in row.positions.iter().copied().chain(vl) {
            assert!(p.z >= 0.0, "row {}: {p} under the ground", row.iteration);
        }
    }
}

const SWARM: &str = "[swarm]
count = 6
spawn = { kind = \"random_box\", min = [0.0, 0.0, 0.0], max = [6.0, 6.0, 1.0] }
[formation]
spacing = 3.0
";

#[test]
fn a_leader_starting_in_a_boxs_grown_top_moves_aside_and_keeps_z_star() {
    let r = fly(&format!(
        "name = \"above\"\nseed = 1\n{SWARM}[target]\nposition = [30.0, 3.0, 5.0]\n\
         [[obstacles]]\nkind = \"box\"\nmin = [5.0, -4.0, 0.0]\nmax = [9.0, 10.0, 5.5]\n"
    ));
    assert!(r.metrics.success, "{}", r.outcome.reason);
    assert_above_ground(&r, 5.0);
}

#[test]
fn a_leader_starting_under_a_floating_box_moves_aside_not_under_the_ground() {
    let r = fly(
        "name = \"below\"\nseed = 1\n[params]\naltitude = 0.5\n[swarm]\ncount = 12\n\
         spawn = { kind = \"random_box\", min = [-6.0, -3.0, 0.0], max = [0.0, 3.0, 0.2] }\n\
         [formation]\nspacing = 3.0\n[target]\nposition = [-30.0, 0.0, 0.5]\n\
         [[obstacles]]\nkind = \"box\"\nmin = [2.0, -10.0, 1.0]\nmax = [10.0, 10.0, 20.0]\n",
    );
    assert!(r.metrics.success, "{}", r.outcome.reason);
    assert_above_ground(&r, 0.5);
}

#[test]
fn an_escort_point_in_a_columns_grown_foot_goes_round_it_not_under_the_ground() {
    let r = fly(&format!(
        "name = \"escort\"\nseed = 1\n[params]\naltitude = 2.0\n{SWARM}[mission]\ntask = \"pursue\"\n\
         path = [[20.0, 3.0, 2.0], [20.0, 30.0, 2.0]]\nspeed = 0.03\nuntil = 1500\n\
         [[obstacles]]\nkind = \"cylinder\"\nbase = [21.3, 15.0]\nradius = 1.0\nheight = 10.0\n"
    ));
    assert!(r.metrics.success, "{}", r.outcome.reason);
    assert_above_ground(&r, 2.0);
    assert_eq!(r.metrics.collisions, 0);
}

#[test]
fn steering_round_grown_obstacles_never_takes_the_swarm_under_the_ground() {
    // A 64-UAV custom shape at z* = 1 squeezed to pass small obstacles with a comm loss on the
    // way: the leader's steering round their grown bodies took it to z = −1.5 for 304 rows,
    // and 19,152 rows of members below the ground. No step takes an anchor or a member below
    // two body radii now.
    let text = include_str!("data/underground-squeeze.toml");
    let s = Scenario::from_toml_str(text, "underground-squeeze.toml").unwrap();
    let r = Mission::new(s.with_seed(1).unwrap()).unwrap().run();
    assert_above_ground(&r, 1.0);
}
