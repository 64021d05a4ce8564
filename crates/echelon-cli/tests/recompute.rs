//! The metrics of every built-in under every algorithm, recomputed without echelon's code from
//! `trajectory.csv` (obstacles from the scenario's TOML, slots from the reformation events in
//! `events.csv`, the flocking baseline's lattice from its spacing), and the same checks on a
//! networked swarm's files.

mod common;
#[path = "recompute/tasks.rs"]
mod tasks;

use std::collections::BTreeMap;
use std::path::Path;

#[cfg(feature = "net")]
use common::echelon;
use common::{
    BUILTINS, Rows, close, dist, read_trajectory, run_into, run_text, surface_distance, workspace,
};

/// The formations in force, from the `reformation` events: (from iteration, member → slot).
fn read_formations(dir: &Path) -> Vec<(u64, BTreeMap<usize, [f64; 2]>)> {
    let text = std::fs::read_to_string(dir.join("events.csv")).unwrap();
    text.lines()
        .skip(1)
        .filter(|l| l.split(',').nth(1) == Some("reformation"))
        .map(|l| {
            let iteration = l.split(',').next().unwrap().parse().unwrap();
            let slots = l.split("slots=").nth(1).unwrap().trim_end_matches('"');
            let map = slots
                .split(' ')
                .map(|s| {
                    let p: Vec<&str> = s.split(':').collect();
                    (
                        p[0].parse().unwrap(),
                        [p[1].parse().unwrap(), p[2].parse().unwrap()],
                    )
                })
                .collect();
            (iteration, map)
        })
        .collect()
}

/// E at one row (SPEC 4.4): max over active formation members of the mean |d_ij − ‖x_i − x_j‖|
/// over the other active members within `comm_range` and the virtual leader, over ε_r.
fn formation_error(
    rows: &Rows,
    t: u64,
    slots: &BTreeMap<usize, [f64; 2]>,
    vl: Option<[f64; 3]>,
    (comm_range, epsilon_r): (f64, f64),
) -> f64 {
    let active: Vec<usize> = slots
        .keys()
        .copied()
        .filter(|&m| rows[&(t, m)].status == "active")
        .collect();
    let d2 = |a: [f64; 2], b: [f64; 2]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
    let mut worst = 0.0f64;
    for &i in &active {
        let mut terms = Vec::new();
        if let Some(v) = vl {
            terms.push((d2(slots[&i], [0.0, 0.0]) - dist(rows[&(t, i)].x, v)).abs());
        }
        for &j in active
            .iter()
            .filter(|&&j| j != i && dist(rows[&(t, i)].x, rows[&(t, j)].x) <= comm_range)
        {
            terms.push((d2(slots[&i], slots[&j]) - dist(rows[&(t, i)].x, rows[&(t, j)].x)).abs());
        }
        if !terms.is_empty() {
            worst = worst.max(terms.iter().sum::<f64>() / terms.len() as f64);
        }
    }
    worst / epsilon_r
}

/// The flocking baseline's E at one row: max over active members of the mean |d − ‖x_i − x_j‖|
/// over the other active members within r = κ d (the α-lattice's neighbours), over ε_r;
/// a member with none counts ε_r.
fn lattice_error(rows: &Rows, t: u64, n: usize, (d, kappa): (f64, f64), epsilon_r: f64) -> f64 {
    let active: Vec<usize> = (0..n)
        .filter(|&m| rows[&(t, m)].status == "active")
        .collect();
    let mut worst = 0.0f64;
    for &i in &active {
        let x = rows[&(t, i)].x;
        let near: Vec<f64> = (active.iter())
            .filter(|&&j| j != i)
            .map(|&j| dist(x, rows[&(t, j)].x))
            .filter(|&r| r < kappa * d)
            .collect();
        let phi = if near.is_empty() && active.len() > 1 {
            epsilon_r
        } else if near.is_empty() {
            0.0
        } else {
            near.iter().map(|r| (d - r).abs()).sum::<f64>() / near.len() as f64
        };
        worst = worst.max(phi);
    }
    worst / epsilon_r
}

/// The timed plan's entries (`[[plan]]`), in time order.
fn plan_entries(scenario: &toml::Value) -> Vec<toml::Value> {
    (scenario.get("plan").and_then(|p| p.as_array()))
        .cloned()
        .unwrap_or_default()
}

/// The obstacles in force at row `t`: the file's `[[obstacles]]` and the plan's pop-ups up to
/// `t` (numbered after them in file order), less those its orders cleared.
fn obstacles_at(scenario: &toml::Value, t: u64) -> Vec<toml::Value> {
    let list = |v: Option<&toml::Value>| v.and_then(|o| o.as_array()).cloned().unwrap_or_default();
    let mut all: Vec<(usize, toml::Value)> = list(scenario.get("obstacles"))
        .into_iter()
        .enumerate()
        .collect();
    let mut next = all.len();
    for entry in plan_entries(scenario) {
        if entry["at"].as_integer().unwrap() as u64 > t {
            break;
        }
        let cleared: Vec<usize> = list(entry.get("remove_obstacles"))
            .iter()
            .map(|v| v.as_integer().unwrap() as usize)
            .collect();
        all.retain(|(k, _)| !cleared.contains(k));
        for o in list(entry.get("obstacles")) {
            all.push((next, o));
            next += 1;
        }
    }
    all.into_iter().map(|(_, o)| o).collect()
}

/// Every metric of a run directory recomputed from its files, without echelon's code: E per
/// row (slots from the `reformation` events), its flight maximum outside the recovery windows,
/// mean and final; recovery per fault; iterations and path lengths per phase; separation,
/// clearance and collisions (obstacles from the directory's `scenario.toml`).
/// The first row from `from` on from which every row holds for `hold` rows, or up to `last`.
fn held_from(holds: impl Fn(u64) -> bool, from: u64, last: u64, hold: u64) -> Option<u64> {
    (from..=last).find(|&s| (s..=last.min(s + hold - 1)).all(&holds))
}

fn check_metrics_against_files(dir: &Path, label: &str) {
    let metrics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("metrics.json")).unwrap()).unwrap();
    let scenario: toml::Value =
        toml::from_str(&std::fs::read_to_string(dir.join("scenario.toml")).unwrap()).unwrap();
    let radius = 0.1;
    let comm_range = scenario
        .get("params")
        .and_then(|p| p.get("comm_range"))
        .and_then(|v| v.as_float())
        .unwrap_or(f64::INFINITY);
    let float = |table: &str, key: &str| {
        scenario
            .get(table)
            .and_then(|t| t.get(key))
            .and_then(|v| v.as_float())
    };
    let epsilon_r = float("params", "epsilon_r").unwrap_or(1.5);
    // The flocking baseline's lattice: the formation's spacing (default ε_r) and κ.
    let flocking = (metrics["algorithm"] == "flocking").then(|| {
        let d = float("formation", "spacing").unwrap_or(epsilon_r);
        (d, float("flocking", "kappa").unwrap_or(1.2))
    });
    let plan = plan_entries(&scenario);
    let hold = scenario
        .get("params")
        .and_then(|p| p.get("recovery_hold"))
        .and_then(|v| v.as_integer())
        .unwrap_or(10) as u64;
    let (rows, n, leader) = read_trajectory(dir);
    let formations = read_formations(dir);
    let (mut e_max, mut e_sum, mut e_rows) = (None::<f64>, 0.0, 0u64);
    let mut errors = Vec::new();
    let last = rows.keys().map(|k| k.0).max().unwrap();

    let mut paths = BTreeMap::<String, Vec<f64>>::new();
    let mut iterations = BTreeMap::<String, u64>::new();
    let (mut min_sep, mut min_clear, mut collisions) = (f64::INFINITY, f64::INFINITY, 0u64);
    for t in 0..=last {
        let row = |i: usize| &rows[&(t, i)];
        if t > 0 {
            let phase = row(0).phase.clone();
            *iterations.entry(phase.clone()).or_default() += 1;
            let path = paths.entry(phase).or_insert_with(|| vec![0.0; n]);
            for (i, p) in path.iter_mut().enumerate() {
                let prev = &rows[&(t - 1, i)];
                if prev.status != "crashed" {
                    *p += dist(row(i).x, prev.x);
                }
            }
        }
        let bodies: Vec<usize> = (0..n).filter(|&i| row(i).status != "crashed").collect();
        let world = obstacles_at(&scenario, t);
        for (k, &i) in bodies.iter().enumerate() {
            for &j in &bodies[k + 1..] {
                let d = dist(row(i).x, row(j).x);
                min_sep = min_sep.min(d);
                collisions += u64::from(d < 2.0 * radius);
            }
            for o in &world {
                let c = surface_distance(o, row(i).x);
                min_clear = min_clear.min(c);
                collisions += u64::from(c < radius);
            }
        }
        assert_eq!(row(0).iteration, t);
        let slots = &formations.iter().rev().find(|f| f.0 <= t).unwrap().1;
        errors.push(
            100.0
                * match flocking {
                    Some((d, kappa)) => {
                        // An order of the timed plan may set a new spacing.
                        let d = (plan.iter().rev())
                            .filter(|e| e["at"].as_integer().unwrap() as u64 <= t)
                            .find_map(|e| e.get("formation")?.get("spacing")?.as_float())
                            .unwrap_or(d);
                        lattice_error(&rows, t, n, (d, kappa), epsilon_r)
                    }
                    None => {
                        let reach = (comm_range, epsilon_r);
                        formation_error(&rows, t, slots, leader.get(&t).copied(), reach)
                    }
                },
        );
    }
    // Recovery, recomputed: from each fault to the first row, from the re-formation that
    // follows its `detected` event on, from which E holds under 2 % for `recovery_hold` rows
    // (or to the last row).
    let events = std::fs::read_to_string(dir.join("events.csv")).unwrap();
    let event_rows: Vec<Vec<&str>> = events
        .lines()
        .skip(1)
        .map(|l| l.splitn(4, ',').collect())
        .collect();
    let mut windows = Vec::new();
    for fault in event_rows.iter().filter(|e| e[1] == "fault") {
        let at: u64 = fault[0].parse().unwrap();
        let detected = event_rows
            .iter()
            .find(|e| e[1] == "detected" && e[2] == fault[2] && e[0].parse::<u64>().unwrap() >= at)
            .map(|e| e[0].parse::<u64>().unwrap());
        // The re-formation that follows the detection; none (LT without its leader), no
        // recovery.
        let reformed = detected.and_then(|d| {
            event_rows
                .iter()
                .map(|e| (e[1], e[0].parse::<u64>().unwrap()))
                .find(|&(kind, t)| kind == "reformation" && t >= d)
                .map(|(_, t)| t)
        });
        // A comm-lost member within ε_r of an active formation member still pushes it: its
        // fault is not over.
        let lost = fault[2].parse::<usize>().unwrap();
        let comm_loss = fault[3] == "comm_loss";
        let in_reach = |t: u64| {
            let slots = &formations.iter().rev().find(|f| f.0 <= t).unwrap().1;
            let x = rows[&(t, lost)].x;
            comm_loss
                && rows[&(t, lost)].status == "comm_lost"
                && (0..n).any(|i| {
                    i != lost
                        && rows[&(t, i)].status == "active"
                        && slots.contains_key(&i)
                        && dist(rows[&(t, i)].x, x) < epsilon_r
                })
        };
        let holds = |t: u64| errors[t as usize] < 2.0 && !in_reach(t);
        let recovered = reformed.and_then(|r| held_from(holds, r, last, hold));
        let reported = metrics["faults"].as_array().unwrap().iter().find(|f| {
            f["iteration"].as_u64() == Some(at) && f["uav"].as_u64() == fault[2].parse().ok()
        });
        assert_eq!(
            reported.and_then(|f| f["recovered"].as_u64()),
            recovered,
            "{label}: recovery of UAV {}",
            fault[2]
        );
        windows.push((at, recovered.unwrap_or(u64::MAX)));
    }
    // A squeeze, restore or reassignment of the formation, or an order of the timed plan,
    // opens a window too, until E is back under.
    for e in event_rows
        .iter()
        .filter(|e| ["squeeze", "restore", "reassign", "order"].contains(&e[1]))
    {
        let from: u64 = e[0].parse().unwrap();
        let under = |t: u64| errors[t as usize] < 2.0;
        let to = held_from(under, from + 1, last, hold).unwrap_or(u64::MAX);
        windows.push((from, to));
    }
    for t in 1..=last {
        if rows[&(t, 0)].phase == "flight" {
            let e = errors[t as usize];
            e_sum += e;
            e_rows += 1;
            if !windows.iter().any(|&(from, to)| t >= from && t < to) {
                e_max = Some(e_max.map_or(e, |m| m.max(e)));
            }
        }
    }
    tasks::check_task(
        dir,
        &metrics,
        &scenario,
        &rows,
        &leader,
        &formations,
        &errors,
        label,
    );
    let e_final = errors[last as usize];
    let fe = &metrics["formation_error"];
    // Null, not 0, where there is no row to take it over.
    let both = |got: Option<f64>, want: Option<f64>| match (got, want) {
        (Some(g), Some(w)) => close(g, w),
        (g, w) => g.is_none() && w.is_none(),
    };
    assert!(
        both(fe["max_flight_pct"].as_f64(), e_max),
        "{label}: max E {} vs {e_max:?}",
        fe["max_flight_pct"]
    );
    let mean = (e_rows > 0).then(|| e_sum / e_rows as f64);
    assert!(
        both(fe["mean_flight_pct"].as_f64(), mean),
        "{label}: mean E"
    );
    assert!(
        close(fe["final_pct"].as_f64().unwrap(), e_final),
        "{label}: final E"
    );
    for phase in ["gathering", "flight"] {
        let m = &metrics["phases"][phase];
        assert_eq!(
            m["iterations"].as_u64().unwrap(),
            iterations.get(phase).copied().unwrap_or(0),
            "{label} {phase}"
        );
        let expected = paths.get(phase).cloned().unwrap_or_else(|| vec![0.0; n]);
        let got: Vec<f64> = m["path_length"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        assert_eq!(got.len(), n);
        for (a, b) in got.iter().zip(&expected) {
            assert!(close(*a, *b), "{label} {phase}: path {a} vs recomputed {b}");
        }
        assert!(close(
            m["sim_time_s"].as_f64().unwrap(),
            0.1 * m["iterations"].as_u64().unwrap() as f64
        ));
    }
    assert!(
        close(metrics["min_separation"].as_f64().unwrap(), min_sep),
        "{label}: separation"
    );
    // Null without obstacles.
    let clearance = metrics["min_obstacle_clearance"].as_f64();
    assert!(
        clearance.map_or(min_clear == f64::INFINITY, |c| close(c, min_clear)),
        "{label}: clearance {clearance:?} vs {min_clear}"
    );
    assert_eq!(
        metrics["collisions"].as_u64().unwrap(),
        collisions,
        "{label}"
    );
}

#[test]
fn metrics_equal_what_the_trajectory_says_for_every_builtin() {
    for name in BUILTINS {
        for algorithm in ["vlt", "lt", "flocking"] {
            let (dir, output) = run_into(name, &["--algorithm", algorithm]);
            assert!(
                output.status.code().is_some_and(|c| c == 0 || c == 2),
                "{name}: {output:?}"
            );
            check_metrics_against_files(dir.path(), &format!("{name} {algorithm}"));
        }
    }
}

/// The files of a networked swarm (one process per UAV, real kills) pass the same
/// checks as the simulator's, in lock-step and in real time.
#[cfg(feature = "net")]
#[test]
fn a_networked_swarms_files_pass_the_same_checks_in_lock_step_and_in_real_time() {
    let agent = Path::new(env!("CARGO_BIN_EXE_echelon")).with_file_name("echelon-agent");
    assert!(
        agent.exists(),
        "{} missing: test the workspace with --all-features",
        agent.display()
    );
    for mode in [&["--lock-step"][..], &["--rate", "20"]] {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().to_str().unwrap();
        let mut args = vec!["swarm", "field-6uav-3down", "--out", out];
        args.extend_from_slice(mode);
        let output = echelon(&args);
        // Lock-step must arrive. Real time shares two cores with the other tests here: states
        // that miss their deadlines can make it fail (exit 2), but its record must still be
        // complete and consistent.
        let arrived = output.status.success();
        assert!(
            arrived || (mode.len() == 2 && output.status.code() == Some(2)),
            "{mode:?}: {output:?}"
        );
        check_metrics_against_files(dir.path(), &format!("swarm {mode:?}"));
        let network: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(dir.path().join("network.json")).unwrap(),
        )
        .unwrap();
        let faults = network["faults"].as_array().unwrap();
        assert_eq!(faults.len(), 3, "{mode:?}");
        assert!(faults.iter().all(|f| f["token_gone_after_ms"].is_number()));
        // The three killed processes wrote nothing at the end; the survivors did.
        if arrived {
            assert_eq!(network["member_stats"], 3, "{mode:?}");
        }
    }
}

/// field-6uav-3down on a seed a fault sweep drew, with `faults` and `params` tables added:
/// flown into a directory of `dir` named `label`, its files checked against a recomputation,
/// its metrics.json returned.
fn fly_checked(
    dir: &Path,
    label: &str,
    seed: u64,
    faults: &str,
    params: &str,
) -> serde_json::Value {
    let text = std::fs::read_to_string(workspace().join("scenarios/field-6uav-3down.toml"))
        .unwrap()
        .replace("seed = 7", &format!("seed = {seed}"));
    let text = text.split("[[faults]]").next().unwrap().to_string() + faults + params;
    let out = run_text(dir, label, &text);
    check_metrics_against_files(&out, label);
    serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap()
}

fn fault(at: u64, uav: usize, kind: &str) -> String {
    format!("[[faults]]\nat = {at}\nuav = {uav}\nkind = \"{kind}\"\n\n")
}

/// Three crashes: after one, E dips under the threshold and climbs over it again. Windows that
/// close at the first row under (`recovery_hold = 1`) end there; the default ones close once E
/// holds, later, and leave the climb inside.
#[test]
fn a_dip_under_the_threshold_that_e_climbs_out_of_does_not_end_the_recovery() {
    let dir = tempfile::tempdir().unwrap();
    let faults = fault(261, 3, "crash") + &fault(288, 0, "crash") + &fault(310, 4, "crash");
    let seed = 2735393886380588306;
    let first = "[params]\nrecovery_hold = 1\n";
    let held = fly_checked(dir.path(), "held", seed, &faults, "");
    let first = fly_checked(dir.path(), "first-under", seed, &faults, first);
    let recovered = |m: &serde_json::Value| -> Vec<u64> {
        let faults = m["faults"].as_array().unwrap();
        faults
            .iter()
            .map(|f| f["recovered"].as_u64().unwrap())
            .collect()
    };
    let (a, b) = (recovered(&held), recovered(&first));
    assert!(
        a.iter().zip(&b).all(|(a, b)| a >= b) && a != b,
        "{a:?} {b:?}"
    );
    let max = |m: &serde_json::Value| m["formation_error"]["max_flight_pct"].as_f64().unwrap();
    assert!(max(&held) < max(&first), "{} {}", max(&held), max(&first));
}

/// A crash, then a member lost to silence whose failsafe hovers it where the re-formed swarm
/// flies: E dips under the threshold, then the hovering member pushes the swarm over it again,
/// more than the hold later (2.12 % outside recovery when only E's hold closed the window). The
/// comm loss recovers only once no active member has it within ε_r, and E holds.
#[test]
fn a_comm_loss_recovers_only_once_its_hovering_member_is_out_of_reach() {
    let dir = tempfile::tempdir().unwrap();
    let faults = fault(223, 1, "crash") + &fault(227, 2, "comm_loss");
    let m = fly_checked(dir.path(), "reach", 591455807721581804, &faults, "");
    let faults = m["faults"].as_array().unwrap();
    let recovered = |k: usize| faults[k]["recovered"].as_u64().unwrap();
    assert!(recovered(1) > recovered(0) + 20, "{faults:?}");
    let max = m["formation_error"]["max_flight_pct"].as_f64().unwrap();
    assert!(max < 2.0, "{max}");
}

/// A loss recovered at its re-formation row (E under the threshold there at once): that row
/// is outside the fault's window and counts in the flight maximum. A second window opened for
/// the same loss, as for a loss to silence with no fault behind it, took it out (the max read
/// 0.514 % against the recovered row's 0.676 %). The pair is 0.3 apart, the least spacing
/// allowed, with ε_r 2 so that the survivor's step at the re-formation ends within 2 % of it.
#[test]
fn a_loss_recovered_at_its_re_formation_row_counts_that_row() {
    let dir = tempfile::tempdir().unwrap();
    let text = "name = \"pair\"\nseed = 340905\n[swarm]\ncount = 2\n\
        spawn = { kind = \"random_box\", min = [0.0, 0.0, 0.0], max = [4.0, 4.0, 0.0] }\n\
        [formation]\nspacing = 0.3\n[target]\nposition = [16.398, 21.08, 5.0]\n\
        [[faults]]\nat = 174\nuav = 0\nkind = \"crash\"\n\
        [params]\nepsilon_r = 2.0\n";
    let out = run_text(dir.path(), "pair", text);
    check_metrics_against_files(&out, "pair");
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    let f = &m["faults"][0];
    assert_eq!(
        (f["reformed"].as_u64(), f["recovered"].as_u64()),
        (Some(177), Some(177))
    );
    assert!(
        m["formation_error"]["max_flight_pct"].as_f64().unwrap() > 0.5,
        "{m}"
    );
}

/// A scan with a keep-out over part of its area: the cells under the zone are no free cells
/// (the swarm may not fly there), as the recomputation from the files counts them too; a cell
/// centre on the zone's edge is not in it (for the library as for the recomputation).
#[test]
fn a_scans_coverage_leaves_out_the_cells_a_keep_out_forbids() {
    let dir = tempfile::tempdir().unwrap();
    let plain = builtin_coverage_free_cells();
    // 7 × 10 units at cells of 0.5: 280 cells; from x = 30.25, a column of centres on the edge.
    for (x0, zone) in [("30.0", 280), ("30.25", 260)] {
        let text = std::fs::read_to_string(workspace().join("scenarios/scan-field.toml")).unwrap()
            + &format!(
                "\n[[geofence]]\nkind = \"keep_out\"\n\
                 polygon = [[{x0}, 5.0], [37.0, 5.0], [37.0, 15.0], [{x0}, 15.0]]\n"
            );
        let label = format!("fenced-scan-{x0}");
        let out = run_text(dir.path(), &label, &text);
        check_metrics_against_files(&out, &label);
        let m: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap())
                .unwrap();
        let c = &m["task"]["coverage"];
        assert_eq!(c["free_cells"].as_u64(), Some(plain - zone), "{label}: {c}");
        assert!(c["fraction"].as_f64().unwrap() > 0.92, "{label}: {c}");
    }
}

/// `scan-field`'s free cells without a fence.
fn builtin_coverage_free_cells() -> u64 {
    let s = echelon::builtin::builtin("scan-field").unwrap().unwrap();
    let area = s.task.scan.as_ref().unwrap();
    let c = echelon::task::scan::Coverage::new(area, &s.obstacles, &[], s.params.altitude);
    c.free_cells() as u64
}
