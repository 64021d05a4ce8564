//! The fast planner against `reference` (the planner as it was): the same blocked cells, the
//! same segment verdicts, the same A* cell paths and the same plans, bit for bit, on random
//! maps of boxes, cylinders and spheres, some out of the flight band, some degenerate.

use std::f64::consts::FRAC_PI_2;

use glam::{DVec2, DVec3};

use super::{Grid, Path, PlanError, plan_astar, reference, segment_clear};
use crate::tracking::clearance;
use crate::world::Obstacle;

/// splitmix64: a deterministic stream without the `rand` API in the way.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next() >> 11) as f64 / (1u64 << 53) as f64)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }

    fn chance(&mut self, p: f64) -> bool {
        self.range(0.0, 1.0) < p
    }

    fn point(&mut self, size: f64, z: f64) -> DVec3 {
        DVec3::new(self.range(-2.0, size), self.range(-2.0, size), z)
    }

    /// A point at any altitude from 0 to 10.
    fn lifted(&mut self, size: f64) -> DVec3 {
        let z = self.range(0.0, 10.0);
        self.point(size, z)
    }
}

/// An obstacle somewhere over a `size` square; some reach the band at altitude z, some miss it.
fn obstacle(rng: &mut Rng, size: f64, z: f64) -> Obstacle {
    let at = DVec2::new(rng.range(0.0, size), rng.range(0.0, size));
    match rng.below(3) {
        0 => Obstacle::Sphere {
            center: at.extend(z + rng.range(-6.0, 6.0)),
            radius: rng.range(0.2, 6.0),
        },
        1 => Obstacle::Cylinder {
            base: at,
            radius: rng.range(0.1, 5.0),
            height: rng.range(0.0, 2.5 * z.max(1.0)),
        },
        _ => {
            let bottom = if rng.chance(0.7) {
                0.0
            } else {
                rng.range(0.0, 2.0 * z)
            };
            let min = at.extend(bottom);
            let size = DVec3::new(
                rng.range(0.1, 15.0),
                rng.range(0.1, 15.0),
                rng.range(0.1, 2.0 * z.max(1.0)),
            );
            Obstacle::Box {
                min,
                max: min + size,
            }
        }
    }
}

/// A closed room (a door of width `door` in its west wall, none when 0) round `c`.
fn room(c: DVec2, half: f64, door: f64) -> Vec<Obstacle> {
    let t = 1.0;
    let wall = |min: DVec2, max: DVec2| Obstacle::Box {
        min: min.extend(0.0),
        max: max.extend(20.0),
    };
    vec![
        wall(c + DVec2::new(-half, half), c + DVec2::new(half, half + t)),
        wall(
            c + DVec2::new(-half, -half - t),
            c + DVec2::new(half, -half),
        ),
        wall(
            c + DVec2::new(half, -half - t),
            c + DVec2::new(half + t, half + t),
        ),
        wall(
            c + DVec2::new(-half - t, -half - t),
            c + DVec2::new(-half, -door / 2.0),
        ),
        wall(
            c + DVec2::new(-half - t, door / 2.0),
            c + DVec2::new(-half, half + t),
        ),
    ]
}

/// A planning query: obstacles, formation radius, ε_r, start, goal, finest cell.
struct Query {
    obstacles: Vec<Obstacle>,
    radius: f64,
    epsilon_r: f64,
    start: DVec3,
    goal: DVec3,
    finest: f64,
}

fn query(rng: &mut Rng) -> Query {
    let size = rng.range(8.0, 50.0);
    let z = rng.range(0.5, 9.0);
    let count = rng.below(9);
    let mut obstacles: Vec<Obstacle> = (0..count).map(|_| obstacle(rng, size, z)).collect();
    let start = rng.point(size, z);
    let goal = rng.lifted(size);
    match rng.below(6) {
        // Shut the goal (or the start) in, or give it a door of some width.
        0 => obstacles.extend(room(goal.truncate(), rng.range(2.0, 9.0), 0.0)),
        1 => obstacles.extend(room(start.truncate(), rng.range(2.0, 9.0), 0.0)),
        2 => obstacles.extend(room(
            goal.truncate(),
            rng.range(4.0, 10.0),
            rng.range(1.0, 10.0),
        )),
        _ => {}
    }
    let radius = if rng.chance(0.15) {
        0.0
    } else {
        rng.range(0.0, 4.0)
    };
    let epsilon_r = if rng.chance(0.3) {
        1.5
    } else {
        rng.range(0.05, 2.5)
    };
    let finest = [0.25, 0.25, 0.5, 0.3, 0.7, 1.0][rng.below(6)];
    Query {
        obstacles,
        radius,
        epsilon_r,
        start,
        goal,
        finest,
    }
}

/// A plan's result as bits: equal exactly when every float is the same to the last bit.
type Bits = Result<(Vec<[u64; 3]>, u64, &'static str), (bool, u64)>;

fn bits(r: &Result<Path, PlanError>) -> Bits {
    match r {
        Ok(p) => Ok((
            p.waypoints
                .iter()
                .map(|w| w.to_array().map(f64::to_bits))
                .collect(),
            p.length.to_bits(),
            p.planner,
        )),
        Err(PlanError::GoalBlocked(c)) => Err((true, c.to_bits())),
        Err(PlanError::NoPath(c)) => Err((false, c.to_bits())),
    }
}

fn same_grid(fast: &Grid, slow: &reference::Grid, what: &str) {
    let (origin, cell, width, height, z) = fast.layout();
    assert_eq!(
        (origin, cell, width, height, z),
        (slow.origin, slow.cell, slow.width, slow.height, slow.z),
        "{what}: layout"
    );
    assert_eq!(fast.cells(), slow.blocked.len(), "{what}: cells");
    let cells = fast.blocked_cells();
    if let Some(i) = (0..cells.len()).find(|&i| cells[i] != slow.blocked[i]) {
        panic!(
            "{what}: cell {i} of {width}x{height}: fast {} reference {}",
            cells[i], slow.blocked[i]
        );
    }
}

#[test]
fn the_grid_blocks_the_cells_every_obstacle_test_blocks() {
    let mut rng = Rng(1);
    let mut blocked = 0;
    for case in 0..400 {
        let q = query(&mut rng);
        let what = format!("case {case}: {:?}", q.obstacles);
        let fast = Grid::for_query(
            q.start,
            q.goal,
            &q.obstacles,
            &[],
            q.radius,
            q.epsilon_r,
            q.finest,
        );
        let slow = reference::Grid::for_query(
            q.start,
            q.goal,
            &q.obstacles,
            q.radius,
            q.epsilon_r,
            q.finest,
        );
        same_grid(&fast, &slow, &what);
        blocked += slow.blocked.iter().filter(|b| **b).count();
        // A grid that covers only part of the map: obstacles cross or miss its edges.
        let corners = [q.start.truncate(), rng.point(20.0, 0.0).truncate()];
        let z = q.start.z;
        let args = (q.radius, q.epsilon_r, z, &corners, q.finest);
        let fast = Grid::new(&q.obstacles, &[], args.0, args.1, args.2, args.3, args.4);
        let slow = reference::Grid::new(&q.obstacles, args.0, args.1, args.2, args.3, args.4);
        same_grid(&fast, &slow, &format!("{what}, corners {corners:?}"));
    }
    assert!(blocked > 100_000, "the maps block cells: {blocked}");
}

#[test]
fn grown_faces_a_hair_from_cell_centres_block_the_same_cells() {
    // Boxes and cylinders whose grown outline passes just inside or just outside cell centres:
    // where a verdict borrowed from a neighbouring cell would be wrong if borrowed too far.
    let corners = [DVec2::new(-3.0, -3.0), DVec2::new(17.0, 15.0)];
    let (radius, epsilon_r, z) = (1.25, 1.5, 4.0);
    let grow = radius + epsilon_r;
    let layout = reference::Grid::new(&[], radius, epsilon_r, z, &corners, 0.25);
    let centre = |x: i32, y: i32| layout.origin + DVec2::new(x as f64, y as f64) * layout.cell;
    let mut rng = Rng(7);
    for case in 0..200 {
        let depth = [1e-9, 1e-6, 1e-4, 1e-3, 0.01][rng.below(5)] * [1.0, -1.0][rng.below(2)];
        let (x, y) = (10 + rng.below(40) as i32, 10 + rng.below(40) as i32);
        let (w, h) = (1 + rng.below(20) as i32, 1 + rng.below(20) as i32);
        let o = if rng.chance(0.5) {
            // The grown faces at depth inside (or outside) the centres of columns x and x + w.
            let lo = centre(x, y) - DVec2::splat(depth - grow);
            let hi = centre(x + w, y + h) + DVec2::splat(depth - grow);
            Obstacle::Box {
                min: lo.extend(0.0),
                max: hi.extend(9.0),
            }
        } else {
            Obstacle::Cylinder {
                base: centre(x, y),
                radius: w as f64 * layout.cell - grow + depth,
                height: 9.0,
            }
        };
        let one = [o];
        let fast = Grid::new(&one, &[], radius, epsilon_r, z, &corners, 0.25);
        let slow = reference::Grid::new(&one, radius, epsilon_r, z, &corners, 0.25);
        same_grid(&fast, &slow, &format!("case {case}: {o:?}"));
    }
}

/// Obstacles the scenario checks would refuse: inverted, negative, not finite.
fn odd_obstacles() -> Vec<Obstacle> {
    let box_ = |min: [f64; 3], max: [f64; 3]| Obstacle::Box {
        min: DVec3::from_array(min),
        max: DVec3::from_array(max),
    };
    vec![
        box_([5.0, 5.0, 0.0], [3.0, 2.0, 9.0]),
        box_([f64::NAN, 5.0, 0.0], [8.0, 7.0, 9.0]),
        box_([1.0, f64::NEG_INFINITY, 0.0], [2.0, 3.0, 9.0]),
        box_([1.0, 2.0, 0.0], [2.0, f64::INFINITY, 9.0]),
        Obstacle::Sphere {
            center: DVec3::new(4.0, 4.0, 3.0),
            radius: -1.0,
        },
        Obstacle::Sphere {
            center: DVec3::new(f64::NAN, 4.0, 3.0),
            radius: 2.0,
        },
        Obstacle::Cylinder {
            base: DVec2::new(6.0, 1.0),
            radius: f64::INFINITY,
            height: 9.0,
        },
        Obstacle::Cylinder {
            base: DVec2::new(6.0, f64::NAN),
            radius: 1.0,
            height: 9.0,
        },
        // Out of the band's reckoning but NaN in every clearance: no segment is clear.
        Obstacle::Sphere {
            center: DVec3::new(4.0, 4.0, f64::NAN),
            radius: 2.0,
        },
        Obstacle::Cylinder {
            base: DVec2::new(6.0, 1.0),
            radius: 1.0,
            height: f64::NAN,
        },
        box_([1.0, 2.0, 0.0], [2.0, 3.0, f64::NAN]),
    ]
}

#[test]
fn odd_obstacles_block_the_same_cells_and_segments() {
    let corners = [DVec2::new(-1.0, -2.0), DVec2::new(12.0, 10.0)];
    let mut rng = Rng(2);
    for o in odd_obstacles() {
        for radius in [0.0, 1.0, -0.5, f64::INFINITY] {
            let one = [o];
            let fast = Grid::new(&one, &[], radius, 1.5, 3.0, &corners, 0.25);
            let slow = reference::Grid::new(&one, radius, 1.5, 3.0, &corners, 0.25);
            same_grid(&fast, &slow, &format!("{o:?} radius {radius}"));
            for k in 0..50 {
                let (mut a, b) = (rng.point(12.0, 3.0), rng.point(12.0, 4.0));
                // Ends that are not numbers (an infinite one would take forever either way).
                match k {
                    0 => a.x = f64::NAN,
                    1 => a.z = f64::NAN,
                    _ => {}
                }
                assert_eq!(
                    segment_clear(a, b, &one, &[], radius, 1.5),
                    reference::segment_clear(a, b, &one, radius, 1.5),
                    "{o:?} radius {radius}: {a} → {b}"
                );
            }
        }
    }
}

#[test]
fn segments_are_clear_exactly_when_every_sample_is() {
    let mut rng = Rng(3);
    let (mut clear, mut total) = (0, 0);
    for case in 0..300 {
        let q = query(&mut rng);
        let size = 50.0;
        for k in 0..60 {
            let a = rng.lifted(size);
            let b = match k % 6 {
                // Degenerate and axis-parallel segments too.
                0 => a,
                1 => DVec3::new(a.x, rng.range(-2.0, size), a.z),
                2 => DVec3::new(rng.range(-2.0, size), a.y, rng.range(0.0, 10.0)),
                3 => a + DVec3::new(rng.range(-0.3, 0.3), rng.range(-0.3, 0.3), 0.0),
                _ => rng.lifted(size),
            };
            let fast = segment_clear(a, b, &q.obstacles, &[], q.radius, q.epsilon_r);
            let slow = reference::segment_clear(a, b, &q.obstacles, q.radius, q.epsilon_r);
            assert_eq!(fast, slow, "case {case}: {a} → {b} in {:?}", q.obstacles);
            clear += usize::from(slow);
            total += 1;
        }
    }
    assert!(
        clear > total / 10 && clear < total * 9 / 10,
        "{clear} of {total} clear"
    );
}

/// A point within `depth` of the boundary of the obstacle grown by the clearance, on the line
/// from far outside to its centre (found by bisection): inside for a positive depth.
fn near_boundary(q: &Query, o: &Obstacle, z: f64, away: DVec2, depth: f64) -> Option<DVec3> {
    let (lo, hi) = o.bounds_xy();
    let centre = (0.5 * (lo + hi)).extend(z);
    let far = centre + (away * 50.0).extend(0.0);
    let blocked = |p: DVec3| clearance(o, p, q.radius, q.epsilon_r) < 0.0;
    if !blocked(centre) || blocked(far) {
        return None;
    }
    let (mut outside, mut inside) = (far, centre);
    for _ in 0..80 {
        let mid = outside.lerp(inside, 0.5);
        if blocked(mid) {
            inside = mid;
        } else {
            outside = mid;
        }
    }
    Some(outside - away.extend(0.0) * depth)
}

#[test]
fn segments_grazing_the_grown_obstacles_are_judged_as_every_sample_is() {
    let mut rng = Rng(6);
    let (mut clear, mut total) = (0, 0);
    for case in 0..300 {
        let q = query(&mut rng);
        for o in &q.obstacles {
            let z = q.start.z;
            let angle = rng.range(0.0, std::f64::consts::TAU);
            let away = DVec2::from_angle(angle);
            let depth = [1e-6, 1e-4, 1e-3, 1e-2, 0.05, 0.2, -1e-3, -0.05][rng.below(8)];
            let Some(p) = near_boundary(&q, o, z, away, depth) else {
                continue;
            };
            let (a, b) = if rng.chance(0.5) {
                // Head on, ending at p: a skip a hair too long would step past it.
                let length = rng.range(0.05, 6.0);
                (p + away.extend(0.0) * length, p)
            } else {
                // Through p, one of its samples, nearly along the boundary.
                let along = DVec2::from_angle(angle + FRAC_PI_2 + rng.range(-0.05, 0.05));
                let half = (1 + rng.below(40)) as f64 * 0.1;
                let tilt = if rng.chance(0.5) {
                    0.0
                } else {
                    rng.range(-0.5, 0.5)
                };
                (p - along.extend(tilt) * half, p + along.extend(tilt) * half)
            };
            let fast = segment_clear(a, b, &q.obstacles, &[], q.radius, q.epsilon_r);
            let slow = reference::segment_clear(a, b, &q.obstacles, q.radius, q.epsilon_r);
            assert_eq!(fast, slow, "case {case}: {a} → {b} by {o:?}, depth {depth}");
            clear += usize::from(slow);
            total += 1;
        }
    }
    // Mostly blocked (inside, or tilted into it), some clear (outside, along it).
    assert!(clear >= 30 && clear < total / 2, "{clear} of {total} clear");
}

#[test]
fn the_search_finds_the_cell_path_the_pathfinding_crate_finds() {
    let mut rng = Rng(4);
    let mut found = 0;
    for case in 0..3000 {
        // Mostly small grids, some as large as the planner's (deep heaps, long ties).
        let most = if case % 50 == 0 { 250 } else { 60 };
        let (width, height) = (1 + rng.below(most) as i32, 1 + rng.below(most) as i32);
        // Empty grids (the most ties) up to mazes with no way through.
        let density = [0.0, 0.05, 0.2, 0.35, 0.45][rng.below(5)];
        let cells: Vec<bool> = (0..width * height).map(|_| rng.chance(density)).collect();
        let fast = Grid::from_cells(DVec2::ZERO, 1.0, (width, height), 0.0, &cells);
        let slow = reference::Grid {
            origin: DVec2::ZERO,
            cell: 1.0,
            width,
            height,
            z: 0.0,
            blocked: cells.clone(),
        };
        let free: Vec<(i32, i32)> = (0..height)
            .flat_map(|y| (0..width).map(move |x| (x, y)))
            .filter(|&c| slow.free(c))
            .collect();
        if free.is_empty() {
            continue;
        }
        for _ in 0..4 {
            let (from, to) = (free[rng.below(free.len())], free[rng.below(free.len())]);
            let path = fast.search(from, to);
            let what =
                format!("case {case}: {width}x{height} density {density}, {from:?} → {to:?}");
            assert_eq!(path, reference::cell_path(&slow, from, to), "{what}");
            assert_eq!(fast.search_wide(from, to), path, "{what}: wide entries");
            found += usize::from(path.is_some());
        }
    }
    assert!(found > 5000, "{found} paths");
}

#[test]
fn plans_are_the_plans_of_the_reference_to_the_last_bit() {
    let mut rng = Rng(5);
    let mut seen = [0; 3];
    for case in 0..400 {
        let q = query(&mut rng);
        let args = (q.radius, q.epsilon_r, q.finest);
        let fast = plan_astar(q.start, q.goal, &q.obstacles, &[], args.0, args.1, args.2);
        let slow = reference::plan_astar(q.start, q.goal, &q.obstacles, args.0, args.1, args.2);
        assert_eq!(
            bits(&fast),
            bits(&slow),
            "case {case}: {} → {}, radius {} ε_r {} cell {}, {:?}",
            q.start,
            q.goal,
            args.0,
            args.1,
            args.2,
            q.obstacles
        );
        seen[match slow {
            Ok(_) => 0,
            Err(PlanError::GoalBlocked(_)) => 1,
            Err(PlanError::NoPath(_)) => 2,
        }] += 1;
    }
    assert!(
        seen.iter().all(|&n| n >= 20),
        "paths, blocked goals, no paths: {seen:?}"
    );
}
