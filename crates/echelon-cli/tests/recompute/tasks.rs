//! The tasks' figures recomputed from a run's files: the waypoints passed, a patrol's laps, a
//! scan's coverage (see `check_task`).

use std::collections::BTreeMap;
use std::path::Path;

use super::common::surface_distance;
use super::common::{Rows, close, dist};

/// `metrics.json`'s task block recomputed: each waypoint is passed at the first row, from the
/// start of flight or the end of the hold at the one before, with the leader (the virtual
/// leader; under LT the member on the slot at the anchor) within the tolerance and E under
/// 2 %; the flocking baseline's flock must have settled too (its rule is not recomputed here),
/// so there the pass is checked to be at or after that row and its centroid within the
/// tolerance. A scan's waypoints are those its `waypoints from k:` events list, and its goal
/// changes at its turns, skips and re-plans; its coverage is recomputed too.
#[allow(clippy::too_many_arguments)]
pub fn check_task(
    dir: &Path,
    metrics: &serde_json::Value,
    scenario: &toml::Value,
    rows: &Rows,
    leader: &BTreeMap<u64, [f64; 3]>,
    formations: &[(u64, BTreeMap<usize, [f64; 2]>)],
    errors: &[f64],
    label: &str,
) {
    check_geofences(metrics, scenario, rows, label);
    let last = rows.keys().map(|k| k.0).max().unwrap();
    // The task in force at the end: the last one an order of the timed plan gave before it,
    // or the file's; its figures count from the order on.
    let given = (super::plan_entries(scenario).into_iter().rev())
        .filter(|e| e.get("mission").is_some() || e.get("target").is_some())
        .find(|e| e["at"].as_integer().unwrap() as u64 <= last);
    let given_at = given.as_ref().map(|e| e["at"].as_integer().unwrap() as u64);
    let mission = match &given {
        Some(e) => e.get("mission"),
        None => scenario.get("mission"),
    };
    let Some(mission) = mission else {
        assert!(metrics.get("task").is_none(), "{label}: goto has no block");
        return;
    };
    let task = &metrics["task"];
    assert_eq!(
        task.get("given_at").and_then(|v| v.as_u64()),
        given_at,
        "{label}"
    );
    let since = given_at.unwrap_or(0);
    let scan = mission["task"].as_str() == Some("scan");
    // A pursuit's waypoints are its target's path.
    let listed: Vec<[f64; 3]> = (mission.get("waypoints").or_else(|| mission.get("path")))
        .and_then(|w| w.as_array())
        .map(|w| {
            w.iter()
                .map(|w| [0, 1, 2].map(|k| w[k].as_float().unwrap()))
                .collect()
        })
        .unwrap_or_default();
    let events = std::fs::read_to_string(dir.join("events.csv")).unwrap();
    let waypoint_events: Vec<(u64, String)> = events
        .lines()
        .skip(1)
        .filter(|l| l.split(',').nth(1) == Some("waypoint"))
        .map(|l| {
            let c: Vec<&str> = l.splitn(4, ',').collect();
            (c[0].parse().unwrap(), c[3].trim_matches('"').to_string())
        })
        .filter(|e: &(u64, String)| e.0 >= since)
        .collect();
    // The waypoints in force at a row: as listed, re-listed from k on by the events so far.
    let points_at = |row: u64| -> Vec<[f64; 3]> {
        let mut points = listed.clone();
        for (_, detail) in waypoint_events.iter().filter(|e| e.0 <= row) {
            if let Some(rest) = detail.strip_prefix("waypoints from ") {
                let (from, list) = rest.split_once(": ").unwrap();
                points.truncate(from.parse().unwrap());
                points.extend(list.split(' ').map(|p| {
                    let v: Vec<f64> = p.split(':').map(|x| x.parse().unwrap()).collect();
                    [v[0], v[1], v[2]]
                }));
            }
        }
        points
    };
    let tolerance = mission
        .get("tolerance")
        .map_or(0.1, |v| v.as_float().unwrap());
    let hold = mission
        .get("hold")
        .map_or(0, |v| v.as_integer().unwrap() as u64);
    let algorithm = metrics["algorithm"].as_str().unwrap();
    let flight = (0..=last)
        .find(|&t| rows[&(t, 0)].phase == "flight")
        .map(|f| f.max(since));
    let anchor = |t: u64| match algorithm {
        "lt" => {
            let slots = &formations.iter().rev().find(|f| f.0 <= t).unwrap().1;
            let (&l, _) = slots.iter().find(|(_, s)| **s == [0.0, 0.0]).unwrap();
            rows[&(t, l)].x
        }
        _ => leader[&t],
    };
    let n = rows.keys().map(|k| k.1).max().unwrap() + 1;
    let centroid = |t: u64| {
        let active: Vec<[f64; 3]> = (0..n)
            .map(|i| &rows[&(t, i)])
            .filter(|r| r.status == "active")
            .map(|r| r.x)
            .collect();
        let k = active.len() as f64;
        [0, 1].map(|c| active.iter().map(|x| x[c]).sum::<f64>() / k)
    };
    let passes = task["passes"].as_array().unwrap();
    let mut from = flight.unwrap_or(last + 1);
    let mut previous: Option<usize> = None;
    for (k, p) in passes.iter().enumerate() {
        let at = p["iteration"].as_u64().unwrap();
        let points = points_at(at);
        let w = p["waypoint"].as_u64().unwrap() as usize;
        if scan {
            // In order, though a re-plan may go on along a lane or a point be skipped; the
            // goal last changed at the latest turn, skip or re-plan before the pass.
            assert!(previous.is_none_or(|q| w > q), "{label}: pass {k}");
            from = (waypoint_events.iter())
                .filter(|e| e.0 <= at && !e.1.starts_with("passed"))
                .map(|e| e.0)
                .fold(from, u64::max);
        } else {
            assert_eq!(w, k % points.len(), "{label}: pass {k}");
            let lap = (k / points.len()) as u64;
            assert_eq!(p["lap"].as_u64(), Some(lap), "{label}");
        }
        previous = Some(w);
        let here = |t: u64| {
            dist(anchor(t), points[w]) <= tolerance
                && if algorithm == "flocking" {
                    let c = centroid(t);
                    ((c[0] - points[w][0]).powi(2) + (c[1] - points[w][1]).powi(2)).sqrt()
                        <= tolerance
                } else {
                    errors[t as usize] < 2.0
                }
        };
        let first = (from..=last).find(|&t| here(t));
        if algorithm == "flocking" {
            assert!(
                here(at) && first.is_some_and(|f| f <= at),
                "{label}: pass {k}"
            );
        } else {
            assert_eq!(first, Some(at), "{label}: pass {k} of waypoint {w}");
        }
        from = at + hold + 1;
    }
    let points = points_at(last);
    assert_eq!(
        task["waypoints"].as_u64(),
        Some(points.len() as u64),
        "{label}"
    );
    let is_last = |p: &&serde_json::Value| p["waypoint"].as_u64() == Some(points.len() as u64 - 1);
    let laps = passes.iter().filter(is_last).count();
    assert_eq!(task["laps"].as_u64(), Some(laps as u64), "{label}");
    // Flight rows from the first one to the pass, both counted, as the flight phase counts.
    let first_lap = (passes.iter().find(is_last))
        .map(|p| p["iteration"].as_u64().unwrap() - flight.unwrap() + 1);
    assert_eq!(task["first_lap_iterations"].as_u64(), first_lap, "{label}");
    if mission["task"].as_str() == Some("waypoints")
        && metrics["success"] == true
        && task.get("given_at").is_none()
    {
        let flown = metrics["phases"]["flight"]["iterations"].as_u64();
        assert_eq!(
            first_lap, flown,
            "{label}: a tour's first lap is its flight"
        );
    }
    // A patrol ends at its time limit; waypoints and scans at the last pass.
    if metrics["success"] == true {
        let end = match mission.get("until") {
            Some(u) => u.as_integer().unwrap() as u64,
            None => passes.last().unwrap()["iteration"].as_u64().unwrap(),
        };
        assert_eq!(end, last, "{label}: the last row");
    }
    if scan {
        let obstacles = super::obstacles_at(scenario, since);
        let from = flight.unwrap_or(last + 1);
        check_coverage(
            &task["coverage"],
            mission,
            scenario,
            &obstacles,
            from,
            rows,
            leader,
            label,
        );
    }
    if mission["task"].as_str() == Some("pursue") {
        let anchor_at = |t: u64| anchor(t);
        let in_shape = |t: u64| algorithm == "flocking" || errors[t as usize] < 2.0;
        check_pursuit(
            &task["pursuit"],
            mission,
            flight,
            last,
            &anchor_at,
            &in_shape,
            &centroid,
            algorithm,
            tolerance,
            label,
        );
    }
}

/// A pursuit recomputed: the target on its path at its speed (written here again), the
/// interception at the first flight row with the leader within the tolerance of the escort
/// point and E under 2 % (the flocking baseline: its centroid there too; its settling is not
/// recomputed, so there it is checked to be no earlier), and the tracking error from then on.
#[allow(clippy::too_many_arguments)]
fn check_pursuit(
    m: &serde_json::Value,
    mission: &toml::Value,
    flight: Option<u64>,
    last: u64,
    anchor: &dyn Fn(u64) -> [f64; 3],
    in_shape: &dyn Fn(u64) -> bool,
    centroid: &dyn Fn(u64) -> [f64; 2],
    algorithm: &str,
    tolerance: f64,
    label: &str,
) {
    let path: Vec<[f64; 3]> = mission["path"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| [0, 1, 2].map(|k| w[k].as_float().unwrap()))
        .collect();
    let speed = mission["speed"].as_float().unwrap();
    let looped = mission
        .get("loop")
        .and_then(|v| v.as_bool())
        .unwrap_or(false);
    let offset = mission
        .get("offset")
        .map_or([0.0; 3], |o| [0, 1, 2].map(|k| o[k].as_float().unwrap()));
    let mut legs: Vec<([f64; 3], [f64; 3])> = path.windows(2).map(|w| (w[0], w[1])).collect();
    if looped && path.len() > 1 {
        legs.push((path[path.len() - 1], path[0]));
    }
    let total: f64 = legs.iter().map(|(a, b)| dist(*a, *b)).sum();
    let escort = |t: u64| {
        let mut s = speed * t as f64;
        let mut at = path[path.len() - 1];
        if total > 0.0 {
            if looped {
                s %= total;
            }
            for (a, b) in &legs {
                let l = dist(*a, *b);
                if s <= l {
                    at = [0, 1, 2].map(|k| a[k] + (b[k] - a[k]) * s / l);
                    break;
                }
                s -= l;
            }
        } else {
            at = path[0];
        }
        [0, 1, 2].map(|k| at[k] + offset[k])
    };
    let here = |t: u64| {
        let e = escort(t);
        let centred = algorithm != "flocking" || {
            let c = centroid(t);
            ((c[0] - e[0]).powi(2) + (c[1] - e[1]).powi(2)).sqrt() <= tolerance
        };
        dist(anchor(t), e) <= tolerance && in_shape(t) && centred
    };
    let first = flight.and_then(|f| (f..=last).find(|&t| here(t)));
    let at = m["intercepted_at"].as_u64();
    if algorithm == "flocking" {
        assert!(
            at.is_none_or(|a| here(a) && first.is_some_and(|f| f <= a)),
            "{label}"
        );
    } else {
        assert_eq!(at, first, "{label}: interception");
    }
    let Some(at) = at else { return };
    assert_eq!(
        m["intercept_iterations"].as_u64(),
        Some(at - flight.unwrap() + 1)
    );
    let errors: Vec<f64> = (at..=last).map(|t| dist(anchor(t), escort(t))).collect();
    assert_eq!(
        m["escort_rows"].as_u64(),
        Some(errors.len() as u64),
        "{label}"
    );
    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
    let mut sorted = errors.clone();
    sorted.sort_by(f64::total_cmp);
    let p95 = sorted[((0.95 * sorted.len() as f64).ceil() as usize).max(1) - 1];
    for (key, value) in [
        ("tracking_error_mean", mean),
        ("tracking_error_p95", p95),
        ("tracking_error_max", sorted[sorted.len() - 1]),
    ] {
        let reported = m[key].as_f64().unwrap();
        assert!(
            close(reported, value),
            "{label}: {key} {reported} vs {value}"
        );
    }
}

/// A scan's coverage recomputed: the cells of the area's bounding box whose centres are inside
/// the polygon (crossings counted here) and, at z*, outside every obstacle in force when the
/// scan began and breaching no geofence, and those an active member in flight came within the
/// footprint of from row `from` on; and the virtual leader's flight path from there.
#[allow(clippy::too_many_arguments)]
fn check_coverage(
    c: &serde_json::Value,
    mission: &toml::Value,
    scenario: &toml::Value,
    obstacles: &[toml::Value],
    from: u64,
    rows: &Rows,
    leader: &BTreeMap<u64, [f64; 3]>,
    label: &str,
) {
    let poly: Vec<[f64; 2]> = mission["area"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| [v[0].as_float().unwrap(), v[1].as_float().unwrap()])
        .collect();
    let r = mission["footprint"].as_float().unwrap();
    let cell = mission.get("cell").map_or(0.5, |v| v.as_float().unwrap());
    let fences = scenario
        .get("geofence")
        .and_then(|g| g.as_array())
        .map_or(&[][..], |g| g.as_slice());
    let z = scenario
        .get("params")
        .and_then(|p| p.get("altitude"))
        .map_or(5.0, |v| v.as_float().unwrap());
    let inside = |x: f64, y: f64| {
        let crossings = (0..poly.len())
            .filter(|&k| {
                let (a, b) = (poly[k], poly[(k + 1) % poly.len()]);
                (a[1] > y) != (b[1] > y) && x < a[0] + (b[0] - a[0]) * (y - a[1]) / (b[1] - a[1])
            })
            .count();
        crossings % 2 == 1
    };
    let lo = [0, 1].map(|k| poly.iter().map(|p| p[k]).fold(f64::INFINITY, f64::min));
    let hi = [0, 1].map(|k| poly.iter().map(|p| p[k]).fold(f64::NEG_INFINITY, f64::max));
    let nx = ((hi[0] - lo[0]) / cell).ceil() as usize;
    let ny = ((hi[1] - lo[1]) / cell).ceil() as usize;
    let centre = |i: usize, j: usize| {
        [
            lo[0] + (i as f64 + 0.5) * cell,
            lo[1] + (j as f64 + 0.5) * cell,
        ]
    };
    let free: Vec<(usize, usize)> = (0..ny)
        .flat_map(|j| (0..nx).map(move |i| (i, j)))
        .filter(|&(i, j)| {
            let [x, y] = centre(i, j);
            inside(x, y)
                && obstacles
                    .iter()
                    .all(|o| surface_distance(o, [x, y, z]) > 0.0)
                && !breached(fences, [x, y, z])
        })
        .collect();
    let mut seen = vec![false; nx * ny];
    let flying = rows
        .values()
        .filter(|r| r.phase == "flight" && r.status == "active" && r.iteration >= from);
    for row in flying {
        let (cx, cy) = (row.x[0], row.x[1]);
        let i0 = ((cx - r - lo[0]) / cell).floor().max(0.0) as usize;
        let j0 = ((cy - r - lo[1]) / cell).floor().max(0.0) as usize;
        let span = (2.0 * r / cell) as usize + 2;
        for j in j0..ny.min(j0 + span) {
            for i in i0..nx.min(i0 + span) {
                let [x, y] = centre(i, j);
                if (x - cx).powi(2) + (y - cy).powi(2) <= r * r {
                    seen[j * nx + i] = true;
                }
            }
        }
    }
    let seen_free = free.iter().filter(|&&(i, j)| seen[j * nx + i]).count();
    assert_eq!(c["free_cells"].as_u64(), Some(free.len() as u64), "{label}");
    assert_eq!(c["seen_cells"].as_u64(), Some(seen_free as u64), "{label}");
    let fraction = seen_free as f64 / free.len() as f64;
    assert!(close(c["fraction"].as_f64().unwrap(), fraction), "{label}");
    // LT's leader is a member: its path is the phases' path lengths, checked above.
    if !leader.is_empty() {
        let path: f64 = (leader.keys())
            .filter(|&&t| t >= from.max(1) && rows[&(t, 0)].phase == "flight")
            .map(|&t| dist(leader[&t], leader[&(t - 1)]))
            .sum();
        let reported = c["leader_path_length"].as_f64().unwrap();
        assert!(
            close(reported, path),
            "{label}: leader path {reported} vs {path}"
        );
    }
}

/// The geofence breaches recomputed: (row, active member) pairs inside a keep-out's polygon
/// (crossings counted here) within its floor and ceiling, or not inside a keep-in's.
fn check_geofences(metrics: &serde_json::Value, scenario: &toml::Value, rows: &Rows, label: &str) {
    let Some(fences) = scenario.get("geofence").and_then(|g| g.as_array()) else {
        assert!(
            metrics.get("geofence_breaches").is_none(),
            "{label}: no fences, no count"
        );
        return;
    };
    let mut breaches = 0u64;
    for row in rows.values().filter(|r| r.status == "active") {
        breaches += u64::from(breached(fences, row.x));
    }
    assert_eq!(
        metrics["geofence_breaches"].as_u64(),
        Some(breaches),
        "{label}: breaches"
    );
}

/// Whether a point at `[x, y, z]` breaches any of `fences` (the scenario's `geofence` tables):
/// strictly inside a keep-out's polygon (crossings counted here, its edges left out) within its
/// floor and ceiling, or not strictly inside a keep-in's.
fn breached(fences: &[toml::Value], [x, y, z]: [f64; 3]) -> bool {
    fences.iter().any(|f| {
        let poly: Vec<[f64; 2]> = (f["polygon"].as_array().unwrap().iter())
            .map(|v| [v[0].as_float().unwrap(), v[1].as_float().unwrap()])
            .collect();
        let crossings = (0..poly.len())
            .filter(|&k| {
                let (a, b) = (poly[k], poly[(k + 1) % poly.len()]);
                (a[1] > y) != (b[1] > y) && x < a[0] + (b[0] - a[0]) * (y - a[1]) / (b[1] - a[1])
            })
            .count();
        let floor = f.get("floor").map_or(0.0, |v| v.as_float().unwrap());
        let ceiling = f
            .get("ceiling")
            .map_or(f64::INFINITY, |v| v.as_float().unwrap());
        // A point on the boundary is not inside (the library's signed distance is 0 there).
        let on_edge = (0..poly.len()).any(|k| {
            let (a, b) = (poly[k], poly[(k + 1) % poly.len()]);
            let (ab, aq) = ([b[0] - a[0], b[1] - a[1]], [x - a[0], y - a[1]]);
            let t =
                ((aq[0] * ab[0] + aq[1] * ab[1]) / (ab[0] * ab[0] + ab[1] * ab[1])).clamp(0.0, 1.0);
            let c = [a[0] + ab[0] * t - x, a[1] + ab[1] * t - y];
            (c[0] * c[0] + c[1] * c[1]).sqrt() == 0.0
        });
        let within = crossings % 2 == 1 && !on_edge && (floor..=ceiling).contains(&z);
        (f["kind"].as_str() == Some("keep_out")) == within
    })
}
