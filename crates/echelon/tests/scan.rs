//! Field scanning's geometry against independent references (brute force, sampling, closed
//! forms), and the scan built-in end to end: coverage with and without the loss, and the
//! rejections of bad areas.

mod common;

use common::assert_rejects;
use echelon::builtin::builtin;
use echelon::geofence::{FenceKind, Geofence};
use echelon::task::scan::{Clear, Coverage, crossing_edges, doubled_area, repair_points};
use echelon::task::{ScanArea, TaskKind};
use echelon::world::Obstacle;
use echelon::{Mission, Scenario};
use glam::{DVec2, DVec3};
use proptest::prelude::*;

fn area(polygon: Vec<DVec2>, footprint: f64) -> ScanArea {
    ScanArea {
        polygon,
        footprint,
        overlap: 0.1,
        cell: 0.5,
    }
}

fn v2(x: f64, y: f64) -> DVec2 {
    DVec2::new(x, y)
}

/// Winding number about `q`, by summing the angles the edges subtend: a reference for
/// `contains` written another way.
fn winding(p: &[DVec2], q: DVec2) -> i32 {
    let total: f64 = (0..p.len())
        .map(|k| {
            let (a, b) = (p[k] - q, p[(k + 1) % p.len()] - q);
            a.perp_dot(b).atan2(a.dot(b))
        })
        .sum();
    (total / std::f64::consts::TAU).round() as i32
}

/// Whether two closed segments share a point, by sampling one densely against the other.
fn segments_meet(a: DVec2, b: DVec2, c: DVec2, d: DVec2) -> bool {
    let dist = |p: DVec2| {
        let t = ((p - c).dot(d - c) / (d - c).length_squared()).clamp(0.0, 1.0);
        (c + (d - c) * t - p).length()
    };
    (0..=4000).any(|k| dist(a + (b - a) * (k as f64 / 4000.0)) < 1e-3)
}

#[test]
fn a_square_and_a_bow_tie_and_a_comb() {
    let square = vec![v2(0.0, 0.0), v2(4.0, 0.0), v2(4.0, 4.0), v2(0.0, 4.0)];
    assert_eq!(crossing_edges(&square), None);
    assert_eq!(doubled_area(&square), 32.0);
    let bow = vec![v2(0.0, 0.0), v2(4.0, 4.0), v2(4.0, 0.0), v2(0.0, 4.0)];
    assert_eq!(crossing_edges(&bow), Some((0, 2)));
    // A vertex touching a non-adjacent edge is a self-intersection too.
    let touch = vec![v2(0.0, 0.0), v2(4.0, 0.0), v2(2.0, 0.0), v2(2.0, 3.0)];
    assert!(crossing_edges(&touch).is_some());
    let comb = area(
        vec![
            v2(0.0, 0.0),
            v2(6.0, 0.0),
            v2(6.0, 4.0),
            v2(4.0, 4.0),
            v2(4.0, 1.0),
            v2(2.0, 1.0),
            v2(2.0, 4.0),
            v2(0.0, 4.0),
        ],
        1.0,
    );
    assert!(comb.contains(v2(1.0, 3.0)) && comb.contains(v2(5.0, 3.0)));
    assert!(!comb.contains(v2(3.0, 3.0)), "the notch");
    assert_eq!(
        comb.axes(),
        (DVec2::X, DVec2::Y),
        "lanes along the longer side"
    );
}

proptest! {
    #[test]
    fn contains_agrees_with_the_winding_number(
        pts in prop::collection::vec((-10.0f64..10.0, -10.0f64..10.0), 3..8),
        q in (-11.0f64..11.0, -11.0f64..11.0),
    ) {
        let p: Vec<DVec2> = pts.iter().map(|&(x, y)| v2(x, y)).collect();
        prop_assume!(crossing_edges(&p).is_none() && doubled_area(&p).abs() > 1.0);
        let q = v2(q.0, q.1);
        // Off the boundary by a margin, where either rule is unambiguous.
        let near = (0..p.len()).any(|k| {
            let (a, b) = (p[k], p[(k + 1) % p.len()]);
            let t = ((q - a).dot(b - a) / (b - a).length_squared()).clamp(0.0, 1.0);
            (a + (b - a) * t - q).length() < 1e-6
        });
        prop_assume!(!near);
        prop_assert_eq!(area(p.clone(), 1.0).contains(q), winding(&p, q) != 0);
    }

    #[test]
    fn crossing_edges_agrees_with_sampling(
        pts in prop::collection::vec((-5.0f64..5.0, -5.0f64..5.0), 4..7),
    ) {
        let p: Vec<DVec2> = pts.iter().map(|&(x, y)| v2(x, y)).collect();
        let n = p.len();
        let sampled = (0..n).any(|i| {
            (i + 1..n).any(|j| {
                j != i + 1 && !(i == 0 && j == n - 1)
                    && segments_meet(p[i], p[(i + 1) % n], p[j], p[(j + 1) % n])
            })
        });
        // Sampling misses meetings closer than its step; skip the near misses it cannot judge.
        let found = crossing_edges(&p).is_some();
        if found != sampled {
            let close = (0..n).any(|i| (i + 1..n).any(|j| {
                let (a, b, c, d) = (p[i], p[(i + 1) % n], p[j], p[(j + 1) % n]);
                let gap = (0..=400).map(|k| {
                    let x = a + (b - a) * (k as f64 / 400.0);
                    let t = ((x - c).dot(d - c) / (d - c).length_squared()).clamp(0.0, 1.0);
                    (c + (d - c) * t - x).length()
                }).fold(f64::INFINITY, f64::min);
                j != i + 1 && !(i == 0 && j == n - 1) && gap < 0.05
            }));
            prop_assert!(close, "{:?}: found {} sampled {}", p, found, sampled);
        }
    }

    #[test]
    fn the_lanes_bands_cover_the_area_from_edge_to_edge(
        w in 10.0f64..60.0, h in 5.0f64..40.0, r in 0.5f64..3.0, overlap in 0.0f64..0.5,
    ) {
        let mut a = area(vec![v2(0.0, 0.0), v2(w, 0.0), v2(w, h), v2(0.0, h)], r);
        a.overlap = overlap;
        let offsets = [v2(0.0, 1.0), v2(0.0, -1.0), v2(1.0, 0.0), v2(-1.0, 0.0)];
        let band = a.swath(&offsets);
        // Across either axis, intervals [±1 − r, ±1 + r] and two at 0: from −1 − r to 1 + r.
        prop_assert!((band.0 + 1.0 + r).abs() < 1e-12 && (band.1 - 1.0 - r).abs() < 1e-12);
        let (_, v) = a.axes();
        let (lo, hi) = a.bounds();
        let clear = Clear { obstacles: &[], fences: &[], radius: 1.0, epsilon_r: 1.5 };
        let lanes = a.lanes(band, lo.dot(v) - band.0, true, true, 1.0, 5.0, clear, usize::MAX);
        // The bound validation takes before building them holds: no more lanes, no longer ones.
        let (most, per_lane) = a.lanes_bound(band, a.overlap, 1.0);
        prop_assert!(lanes.len() as f64 <= most, "{} lanes, bound {}", lanes.len(), most);
        prop_assert!(lanes.iter().all(|l| l.len() as f64 <= per_lane), "bound {}", per_lane);
        // Built with a limit, one past it tells there are too many.
        let few = a.lanes(band, lo.dot(v) - band.0, true, true, 1.0, 5.0, clear, 1);
        prop_assert_eq!(few.len(), lanes.len().min(2));
        let across: Vec<f64> = lanes.iter().map(|l| l[0].truncate().dot(v)).collect();
        // Every line across the area lies in some lane's band.
        for k in 0..=200 {
            let y = lo.dot(v) + (hi.dot(v) - lo.dot(v)) * k as f64 / 200.0;
            prop_assert!(across.iter().any(|&c| y >= c + band.0 - 1e-9 && y <= c + band.1 + 1e-9), "{} uncovered", y);
        }
        // Lanes alternate, and each runs the area's length and the formation's reach past it.
        for (k, l) in lanes.iter().enumerate() {
            let (u0, u1) = (l[0].truncate().dot(a.axes().0), l[l.len() - 1].truncate().dot(a.axes().0));
            prop_assert_eq!(u1 > u0, k % 2 == 0);
            prop_assert!((u0.min(u1) + 1.0).abs() < 1e-9 && (u0.max(u1) - a.bounds().1.dot(a.axes().0) - 1.0).abs() < 1e-9);
        }
    }
}

#[test]
fn coverage_marks_exactly_the_cells_within_the_footprint() {
    let a = area(
        vec![v2(0.0, 0.0), v2(10.0, 0.0), v2(10.0, 6.0), v2(0.0, 6.0)],
        1.3,
    );
    let obstacles = [Obstacle::Sphere {
        center: DVec3::new(7.0, 3.0, 5.0),
        radius: 1.0,
    }];
    let mut c = Coverage::new(&a, &obstacles, &[], 5.0);
    let free = c.free_cells();
    // 20 × 12 cells; the sphere's cut at z = 5 is a disc of radius 1 (π r² ≈ 3.14 → 12 cells).
    let brute_free = (0..240)
        .filter(|k| {
            let p = v2((k % 20) as f64 * 0.5 + 0.25, (k / 20) as f64 * 0.5 + 0.25);
            (p - v2(7.0, 3.0)).length() > 1.0
        })
        .count();
    assert_eq!(free, brute_free);
    let at = DVec3::new(3.1, 2.2, 5.0);
    c.observe(at);
    let brute_seen = (0..240)
        .filter(|k| {
            let p = v2((k % 20) as f64 * 0.5 + 0.25, (k / 20) as f64 * 0.5 + 0.25);
            (p - at.truncate()).length() <= 1.3 && (p - v2(7.0, 3.0)).length() > 1.0
        })
        .count();
    assert_eq!(c.seen_cells(), brute_seen);
    assert_eq!(c.unseen().len(), free - brute_seen);
    // A footprint off the grid's corner sees only what it reaches.
    c.observe(DVec3::new(-0.6, -0.6, 5.0));
    assert_eq!(
        c.seen_cells(),
        brute_seen + 1,
        "only the corner cell (0.25, 0.25) is within 1.3"
    );
}

#[test]
fn cells_a_geofence_forbids_are_not_free() {
    let a = area(
        vec![v2(0.0, 0.0), v2(10.0, 0.0), v2(10.0, 6.0), v2(0.0, 6.0)],
        1.3,
    );
    let fence = |kind, polygon: Vec<DVec2>, floor: f64| Geofence {
        kind,
        polygon,
        floor,
        ceiling: f64::INFINITY,
    };
    let square =
        |x0: f64, y0: f64, x1: f64, y1: f64| vec![v2(x0, y0), v2(x1, y0), v2(x1, y1), v2(x0, y1)];
    let centre = |k: usize| v2((k % 20) as f64 * 0.5 + 0.25, (k / 20) as f64 * 0.5 + 0.25);
    let count = |keep: &dyn Fn(DVec2) -> bool| (0..240).filter(|&k| keep(centre(k))).count();
    // A keep-out over x in [2, 5], y in [1, 4]: its 6 × 6 cells are not free.
    let out = [fence(FenceKind::KeepOut, square(2.0, 1.0, 5.0, 4.0), 0.0)];
    let c = Coverage::new(&a, &[], &out, 5.0);
    let outside = |p: DVec2| !(p.x > 2.0 && p.x < 5.0 && p.y > 1.0 && p.y < 4.0);
    assert_eq!(c.free_cells(), count(&outside));
    assert_eq!(c.free_cells(), 240 - 36);
    // The same zone above the scan altitude forbids nothing there.
    let high = [fence(FenceKind::KeepOut, square(2.0, 1.0, 5.0, 4.0), 8.0)];
    assert_eq!(Coverage::new(&a, &[], &high, 5.0).free_cells(), 240);
    // A keep-in over x < 6: only the cells inside it are free.
    let keep_in = [fence(FenceKind::KeepIn, square(-1.0, -1.0, 6.0, 7.0), 0.0)];
    let c = Coverage::new(&a, &[], &keep_in, 5.0);
    assert_eq!(c.free_cells(), count(&|p: DVec2| p.x < 6.0));
    assert!(c.unseen().iter().all(|p| p.x < 6.0));
}

#[test]
fn repair_points_see_every_cell_a_clear_point_can() {
    let unseen: Vec<DVec2> = (0..30)
        .map(|k| v2((k % 6) as f64 * 1.7, (k / 6) as f64 * 2.3))
        .collect();
    let offsets = [v2(1.0, 0.0), v2(-1.0, 0.0)];
    let obstacles = [Obstacle::Cylinder {
        base: v2(4.0, 4.0),
        radius: 1.0,
        height: 10.0,
    }];
    let clear = Clear {
        obstacles: &obstacles,
        fences: &[],
        radius: 1.0,
        epsilon_r: 0.5,
    };
    let points = repair_points(&unseen, &offsets, 1.5, DVec2::ZERO, 5.0, clear);
    for p in &points {
        assert!(clear.at(*p), "{p}");
    }
    let sees = |p: DVec2, q: DVec2| offsets.iter().any(|o| (p + *o - q).length() <= 1.5);
    for q in &unseen {
        let seen = points.iter().any(|p| sees(p.truncate(), *q));
        // A fine search round the cell for any clear point that sees it.
        let reachable = (0..=40).any(|i| {
            (0..=40).any(|j| {
                let p = *q + v2(i as f64 - 20.0, j as f64 - 20.0) * 0.15;
                sees(p, *q) && clear.at(p.extend(5.0))
            })
        });
        assert!(seen || !reachable, "{q} missed");
    }
    assert!(points.len() < unseen.len(), "one point sees several cells");
}

#[test]
fn the_scan_covers_the_field_with_and_without_its_loss() {
    let s = builtin("scan-field").unwrap().unwrap();
    assert_eq!(s.task.kind, TaskKind::Scan);
    for (faults, least) in [(true, 0.95), (false, 0.98)] {
        for seed in [7, 1] {
            let mut s = s.clone().with_seed(seed).unwrap();
            if !faults {
                s.faults.clear();
            }
            let r = Mission::new(s).unwrap().run();
            assert!(r.metrics.success, "{}", r.outcome.reason);
            assert_eq!(r.metrics.collisions, 0);
            let c = r.metrics.task.as_ref().unwrap().coverage.as_ref().unwrap();
            assert!(c.fraction >= least, "faults {faults} seed {seed}: {c:?}");
            assert_eq!(c.fraction, c.seen_cells as f64 / c.free_cells as f64);
            let re_laned = r
                .events
                .iter()
                .filter(|e| e.detail.to_string().starts_with("waypoints from"))
                .count();
            // Planned at the start of flight, again after the loss, then the repair.
            assert!(re_laned > usize::from(faults), "{re_laned}");
        }
    }
}

#[test]
fn bad_areas_are_rejected_naming_the_key() {
    let good = builtin("scan-field").unwrap().unwrap().source;
    let with = |from: &str, to: &str| {
        assert!(good.contains(from), "{from}");
        good.replace(from, to)
    };
    let square = "area = [[0.0, 0.0], [60.0, 0.0], [60.0, 40.0], [0.0, 40.0]]";
    assert_rejects(
        &with(
            square,
            "area = [[0.0, 0.0], [60.0, 40.0], [60.0, 0.0], [0.0, 40.0]]",
        ),
        "mission.area",
        "intersects itself: edges 0 and 2",
    );
    assert_rejects(
        &with(square, "area = [[0.0, 0.0], [60.0, 0.0]]"),
        "mission.area",
        "at least 3",
    );
    assert_rejects(
        &with(square, "area = [[0.0, 0.0], [30.0, 0.0], [60.0, 0.0]]"),
        "mission.area",
        "has no area",
    );
    assert_rejects(
        &with(
            square,
            "area = [[38.5, 24.5], [43.5, 24.5], [43.5, 29.5], [38.5, 29.5]]",
        ),
        "mission.area",
        "has no free cell",
    );
    assert_rejects(
        &with("footprint = 2.0", "footprint = 0.0"),
        "mission.footprint",
        "positive",
    );
    assert_rejects(
        &with("footprint = 2.0\n", ""),
        "mission.footprint",
        "missing",
    );
    assert_rejects(
        &with("overlap = 0.1", "overlap = 1.0"),
        "mission.overlap",
        "[0, 1)",
    );
    assert_rejects(
        &with("cell = 0.5", "cell = 0.001"),
        "mission.cell",
        "coverage cells",
    );
    assert_rejects(
        &with("cell = 0.5", "cell = 0.5\nuntil = 900"),
        "mission.until",
        "not read by task \"scan\"",
    );
    assert_rejects(
        &with(
            "task = \"scan\"",
            "task = \"waypoints\"\nwaypoints = [[1.0, 1.0, 5.0]]",
        ),
        "mission.area",
        "only by \"scan\"",
    );
    // Too many lanes to fly are refused before they are built (an overlap of 0.9999 once
    // made a million lanes of points and ran out of memory), naming what makes them many.
    assert_rejects(
        &with("overlap = 0.1", "overlap = 0.9999"),
        "mission.overlap",
        "lanes across the area",
    );
    assert_rejects(
        &with(
            square,
            "area = [[0.0, 0.0], [1e6, 0.0], [1e6, 1e6], [0.0, 1e6]]",
        )
        .replace("cell = 0.5", "cell = 1000.0"),
        "mission.area",
        "waypoints",
    );
    assert_rejects(
        &with(
            square,
            "area = [[0.0, 0.0], [1e6, 0.0], [1e6, 3000.0], [0.0, 3000.0]]",
        )
        .replace("cell = 0.5", "cell = 1000.0"),
        "mission.area",
        "waypoints",
    );
    // An area wholly in a keep-out has nothing to scan: no cell of it is free.
    let fence = "\n[[geofence]]\nkind = \"keep_out\"\n\
                 polygon = [[-5.0, -5.0], [65.0, -5.0], [65.0, 45.0], [-5.0, 45.0]]\n\
                 ceiling = 30.0\n";
    assert_rejects(
        &format!("{good}{fence}"),
        "mission.area",
        "where a geofence forbids flight",
    );
    // So is one the fences leave too narrow for the formation's clearance (a keep-in half a
    // unit round a strip): it failed as flight started.
    let strip = "area = [[0.0, 0.0], [60.0, 0.0], [60.0, 3.0], [0.0, 3.0]]";
    let keep_in = "\n[[geofence]]\nkind = \"keep_in\"\n\
                   polygon = [[-20.0, -0.5], [80.0, -0.5], [80.0, 3.5], [-20.0, 3.5]]\n\
                   floor = 0.0\nceiling = 50.0\n";
    assert_rejects(
        &format!("{}{keep_in}", with(square, strip)),
        "mission.area",
        "no lane point the formation",
    );
    assert!(Scenario::from_toml_str(&good, "good.toml").is_ok());
}

/// Lanes an obstacle takes out do not count against the limit: the lanes are counted as built
/// (at most one past the limit), not bounded from the area alone.
#[test]
fn lanes_an_obstacle_removes_do_not_count_against_the_limit() {
    let text = |overlap: &str, obstacle: bool| {
        let box_ = "[[obstacles]]\nkind = \"box\"\nmin = [-50.0, -10.0, 0.0]\nmax = [250.0, 60.0, 100.0]\n";
        format!(
            "name = \"thinned\"\n[swarm]\ncount = 3\n\
             spawn = {{ kind = \"random_box\", min = [0.0, 90.0, 0.0], max = [6.0, 96.0, 3.0] }}\n\
             [mission]\ntask = \"scan\"\n\
             area = [[0.0, 0.0], [200.0, 0.0], [200.0, 100.0], [0.0, 100.0]]\n\
             footprint = 0.5\noverlap = {overlap}\ncell = 1.0\n{}",
            if obstacle { box_ } else { "" }
        )
    };
    // Some 4,100 lanes across the open area, about 1,500 beside the box.
    assert!(Scenario::from_toml_str(&text("0.976", true), "thinned.toml").is_ok());
    let e = Scenario::from_toml_str(&text("0.976", false), "open.toml").unwrap_err();
    assert_eq!(e.key, "mission.overlap", "{e}");
    assert!(e.reason.contains("more than 2000 lanes"), "{e}");
}
