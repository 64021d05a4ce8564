//! Generated scenarios for sweeps: random city layouts (issue 4's test of the planner).

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::scenario::{Scenario, ScenarioError};

/// A random city between the spawn box and the target, fully determined by `seed`: 2–5 × 2–5
/// blocks of 3–7 units a side and 6–20 high, streets 6.5–10 wide (room for the default
/// hexagon's clearance), about one block in six left out. 6 UAVs, VLT, default planner.
pub fn city(seed: u64) -> Result<Scenario, ScenarioError> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xC17F_0000_0000_0003);
    let (cols, rows) = (rng.random_range(2..=5), rng.random_range(2..=5));
    let mut text = String::new();
    let mut x = 14.0;
    let mut blocks = Vec::new();
    let mut top = f64::NEG_INFINITY;
    for _ in 0..cols {
        let width: f64 = rng.random_range(3.0..7.0);
        let mut y = -6.0;
        for _ in 0..rows {
            let depth: f64 = rng.random_range(3.0..7.0);
            let height: f64 = rng.random_range(6.0..20.0);
            if rng.random_range(0.0..1.0) > 1.0 / 6.0 {
                blocks.push((x, y, x + width, y + depth, height));
            }
            top = top.max(y + depth);
            y += depth + rng.random_range(6.5..10.0);
        }
        x += width + rng.random_range(6.5..10.0);
    }
    let target_y: f64 = rng.random_range(-6.0..top);
    text.push_str(&format!(
        "name = \"city-{seed}\"\nseed = {seed}\n[swarm]\ncount = 6\n\
         spawn = {{ kind = \"random_box\", min = [0.0, 0.0, 0.0], max = [6.0, 6.0, 3.0] }}\n\
         [target]\nposition = [{}, {target_y}, 5.0]\n",
        x + 6.0
    ));
    for (a, b, c, d, h) in blocks {
        text.push_str(&format!(
            "[[obstacles]]\nkind = \"box\"\nmin = [{a}, {b}, 0.0]\nmax = [{c}, {d}, {h}]\n"
        ));
    }
    Scenario::from_toml_str(&text, &format!("city-{seed}"))
}

/// The benchmark swarm of issue 6: `n` UAVs already in a square grid at z* (spacing ε_r), the
/// virtual leader at its centre, the target 10,000 units ahead, and a lattice of thin cylinders
/// (radius 0.4, every 15 units, each midway between four slots) over the whole area the swarm covers and flies over, so that the
/// first step is flight and every member keeps meeting obstacles. Straight-line steering: the
/// step is what is measured, not the planner.
pub fn bench_swarm(n: usize) -> Result<Scenario, ScenarioError> {
    let text = format!(
        "name = \"bench-{n}\"\nseed = 1\n[swarm]\ncount = {n}\n\
         spawn = {{ kind = \"random_box\", min = [0.0, 0.0, 5.0], max = [1.0, 1.0, 5.0] }}\n\
         [formation]\nshape = \"grid\"\n[tracking]\nplanner = \"straight\"\n\
         [target]\nposition = [10000.0, 0.0, 5.0]\n"
    );
    // Only the small parts go through the parser; the spawn is set below.
    let mut s =
        Scenario::from_toml_str(&text.replace(&format!("count = {n}"), "count = 1"), "bench")?;
    s.count = n;
    let spacing = s.spacing;
    let cols = (n as f64).sqrt().ceil() as usize;
    let half = (cols as f64 - 1.0) / 2.0 * spacing;
    s.spawn = crate::scenario::Spawn::Positions(
        (0..n)
            .map(|k| {
                let (r, c) = ((k / cols) as f64, (k % cols) as f64);
                glam::DVec3::new(r * spacing - half, c * spacing - half, s.params.altitude)
            })
            .collect(),
    );
    let pitch = 15.0;
    let reach = half + 2.0 * spacing;
    let steps = (reach * 2.0 / pitch).ceil() as i64 + 1;
    for i in 0..steps + 4 {
        for j in 0..steps {
            s.obstacles.push(crate::world::Obstacle::Cylinder {
                base: glam::DVec2::new(
                    -reach + pitch * (i as f64 + 0.55),
                    -reach + pitch * (j as f64 + 0.35),
                ),
                radius: 0.4,
                height: 12.0,
            });
        }
    }
    s.source = text;
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cities_are_valid_deterministic_and_varied() {
        let a = city(3).unwrap();
        assert_eq!(a, city(3).unwrap());
        let counts: Vec<usize> = (0..30).map(|s| city(s).unwrap().obstacles.len()).collect();
        assert!(
            counts.iter().min() < counts.iter().max(),
            "box counts vary: {counts:?}"
        );
        assert!(counts.iter().all(|&n| n <= 25));
    }
}
