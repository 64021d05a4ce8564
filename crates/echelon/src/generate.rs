//! Generated scenarios for sweeps: random city layouts, the planner's test bed.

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

/// Numbers the members of a scenario with given spawn positions at random (drawn from
/// `seed`): the same places, each taken by another member, as a swarm spawned at random is
/// numbered with no regard to where its members are. Does nothing to a spawn box.
pub fn scatter(scenario: &mut Scenario, seed: u64) {
    if let crate::scenario::Spawn::Positions(p) = &mut scenario.spawn {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5CA7_7E40_0000_0004);
        // Fisher–Yates.
        for i in (1..p.len()).rev() {
            p.swap(i, rng.random_range(0..=i));
        }
    }
}

/// The benchmark swarm: `n` UAVs already in a square grid at z* (spacing ε_r), the
/// virtual leader at its centre, the target a million units ahead (and no iteration limit), and a lattice of thin cylinders
/// (radius 0.4, every 10 spacings, each midway between four slots) over the whole area the swarm covers and flies over, so that the
/// first step is flight and every member keeps meeting obstacles. Straight-line steering: the
/// step is what is measured, not the planner.
///
/// Beyond 64 members the swarm flies in subswarms of at most `subswarm` (0: one flat
/// formation), already on their slots.
pub fn bench_swarm(n: usize, subswarm: usize) -> Result<Scenario, ScenarioError> {
    let text = format!(
        "name = \"bench-{n}\"\nseed = 1\n[swarm]\ncount = {n}\n\
         spawn = {{ kind = \"random_box\", min = [0.0, 0.0, 5.0], max = [1.0, 1.0, 5.0] }}\n\
         [formation]\nshape = \"grid\"\n[tracking]\nplanner = \"straight\"\n\
         [target]\nposition = [1000000.0, 0.0, 5.0]\n"
    );
    // Only the small parts go through the parser; the spawn is set below.
    let mut s =
        Scenario::from_toml_str(&text.replace(&format!("count = {n}"), "count = 1"), "bench")?;
    s.count = n;
    s.subswarms = crate::formation::Split {
        size: subswarm,
        min: (subswarm / 4).max(1),
        yields: false,
    };
    // A benchmark steps as long as it is asked to.
    s.params.max_iterations = u64::MAX / 2;
    let spacing = s.spacing;
    // On the grid shape's own slots (heading +x), around the origin: in subswarms beyond 64
    // members, as the scenario's default splits it.
    let slots =
        crate::formation::slots_for(&crate::formation::ShapeKind::Grid, spacing, s.subswarms, n);
    s.spawn = crate::scenario::Spawn::Positions(
        slots.iter().map(|o| o.extend(s.params.altitude)).collect(),
    );
    // Columns on the slot lattice shifted by 5.5 spacings both ways (each midway between
    // four slots, 1.06 spacings from them), every 10 spacings, over the swarm and 210 units
    // ahead of it (the longest benchmark flies 200).
    let (lo, hi) = slots.iter().fold(
        (
            glam::DVec2::splat(f64::INFINITY),
            glam::DVec2::splat(f64::NEG_INFINITY),
        ),
        |(lo, hi), o| (lo.min(*o), hi.max(*o)),
    );
    let first = slots[0];
    let pitch = 10.0 * spacing;
    let at = |from: f64, to: f64, origin: f64| {
        let k0 = ((from - origin) / pitch).floor() as i64;
        let k1 = ((to - origin) / pitch).ceil() as i64;
        (k0..=k1).map(move |k| origin + (k as f64 + 0.55) * pitch)
    };
    for x in at(lo.x - pitch, hi.x + 210.0, first.x) {
        for y in at(lo.y - pitch, hi.y + pitch, first.y) {
            // None on the virtual leader's start (the centroid, at the origin).
            if glam::DVec2::new(x, y).length() < 4.0 {
                continue;
            }
            s.obstacles.push(crate::world::Obstacle::Cylinder {
                base: glam::DVec2::new(x, y),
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
    fn scattering_renumbers_the_same_places_and_the_same_way_each_time() {
        let places = |s: &Scenario| match &s.spawn {
            crate::scenario::Spawn::Positions(p) => p.clone(),
            _ => unreachable!("the bench swarm is given its places"),
        };
        let before = places(&bench_swarm(500, 16).unwrap());
        let mut a = bench_swarm(500, 16).unwrap();
        scatter(&mut a, 1);
        let mut b = bench_swarm(500, 16).unwrap();
        scatter(&mut b, 1);
        let (after, again) = (places(&a), places(&b));
        assert_eq!(after, again, "drawn from the seed");
        let moved = before.iter().zip(&after).filter(|(x, y)| x != y).count();
        assert!(moved > 450, "only {moved} of 500 renumbered");
        let key = |p: &glam::DVec3| (p.x.to_bits(), p.y.to_bits(), p.z.to_bits());
        let (mut x, mut y): (Vec<_>, Vec<_>) = (
            before.iter().map(key).collect(),
            after.iter().map(key).collect(),
        );
        x.sort_unstable();
        y.sort_unstable();
        assert_eq!(x, y, "the same places");
    }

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
