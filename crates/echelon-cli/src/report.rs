//! The printed summaries: Table-2-style for one run, side by side for `compare`.

use std::fmt::Write;

use echelon::Run;

/// The paper's Table 2, as printed (`data/paper_table2.csv`).
const PAPER_TABLE_2: &str = include_str!("../data/paper_table2.csv");

/// The Table 2 column that a built-in paper scenario reproduces.
fn paper_column(scenario: &str) -> Option<&'static str> {
    match scenario {
        "paper-3uav-lt" => Some("3uav_lt"),
        "paper-6uav-3down" => Some("6uav_3down_vlt"),
        "paper-6uav-2down" => Some("6uav_2down_vlt"),
        _ => None,
    }
}

/// (phase, metric) → value of one Table 2 column.
fn paper_values(column: &str) -> Vec<(String, String, Option<f64>)> {
    let mut lines = PAPER_TABLE_2.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let Some(k) = header.iter().position(|h| *h == column) else {
        return vec![];
    };
    lines
        .map(|l| {
            let cells: Vec<&str> = l.split(',').collect();
            let value = cells.get(k).and_then(|v| v.trim().parse().ok());
            (cells[0].to_string(), cells[1].to_string(), value)
        })
        .collect()
}

fn fmt_opt(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "-".into(), |v| format!("{v:.digits$}"))
}

/// `v` to `digits` places, or a dash for NaN: nothing to summarise (no arrivals, say, or no
/// flight row) reads as a dash, not NaN.
pub fn shown(v: f64, digits: usize) -> String {
    match v.is_nan() {
        true => "–".to_string(),
        false => format!("{v:.digits$}"),
    }
}

fn fmt_iter(v: Option<u64>) -> String {
    v.map_or_else(|| "-".into(), |v| v.to_string())
}

pub fn summary(run: &Run) -> String {
    let m = &run.metrics;
    let mut s = String::new();
    let verdict = if m.success {
        "SUCCESS".to_string()
    } else {
        format!("FAILED: {}", run.outcome.reason)
    };
    let _ = writeln!(
        s,
        "{}  algorithm {}  seed {}  {}",
        m.scenario, m.algorithm, m.seed, verdict
    );
    let _ = writeln!(
        s,
        "{:<10} {:>10} {:>10}  path length per UAV",
        "phase", "iterations", "sim time"
    );
    // Every member's path for a small swarm; for a large one, the spread.
    let paths = |p: &[f64]| {
        if p.len() <= 12 {
            return p
                .iter()
                .map(|v| format!("{v:.2}"))
                .collect::<Vec<_>>()
                .join(" ");
        }
        let mut sorted = p.to_vec();
        sorted.sort_by(f64::total_cmp);
        format!(
            "min {:.2}  median {:.2}  max {:.2}  ({} UAVs)",
            sorted[0],
            sorted[sorted.len() / 2],
            sorted[sorted.len() - 1],
            sorted.len()
        )
    };
    let g = &m.phases.gathering;
    let _ = writeln!(
        s,
        "{:<10} {:>10} {:>9.1}s  {}",
        "gathering",
        g.iterations,
        g.sim_time_s,
        paths(&g.path_length)
    );
    let f = &m.phases.flight;
    let _ = writeln!(
        s,
        "{:<10} {:>10} {:>9.1}s  {}",
        "flight",
        f.iterations,
        f.sim_time_s,
        paths(&f.path_length)
    );
    let bound = run.leader_flight_path() / run.scenario.params.lambda;
    let ratio = run.flight_ratio();
    if ratio.is_finite() {
        let _ = writeln!(
            s,
            "flight: {} iterations holding (2 % rule); lower bound {bound:.0} iterations (leader path / λ), ratio {ratio:.3}",
            f.hold_iterations
        );
    }
    let e = &m.formation_error;
    let _ = writeln!(
        s,
        "formation error: max {} % (flight, outside recovery)  mean {} %  final {:.3} %",
        fmt_opt(e.max_flight_pct, 3),
        fmt_opt(e.mean_flight_pct, 3),
        e.final_pct
    );
    let _ = writeln!(
        s,
        "min separation {}  min obstacle clearance {}  collisions {}",
        fmt_opt(m.min_separation, 3),
        fmt_opt(m.min_obstacle_clearance, 3),
        m.collisions
    );
    s.push_str(&crate::scale::run_lines(m));
    if run.singular > 0 {
        let _ = writeln!(
            s,
            "paper potential: {} terms hit the singularity x2 = T2 - 1 (guarded)",
            run.singular
        );
    }
    if m.faults.len() > 12 {
        // A large swarm's hundreds of losses: the spread, not a line each.
        let mut recovery: Vec<u64> = m
            .faults
            .iter()
            .filter_map(|r| r.recovered.zip(r.reformed).map(|(a, b)| a - b))
            .collect();
        recovery.sort_unstable();
        let detected = m.faults.iter().filter(|r| r.detected.is_some()).count();
        let _ = write!(
            s,
            "{} faults: {detected} detected, {} recovered",
            m.faults.len(),
            recovery.len()
        );
        if let (Some(first), Some(last)) = (recovery.first(), recovery.last()) {
            let _ = write!(
                s,
                "; recovery after re-formation min {first}  median {}  max {last} iterations",
                recovery[recovery.len() / 2]
            );
        }
        let _ = writeln!(s);
    } else if !m.faults.is_empty() {
        let _ = writeln!(
            s,
            "{:>4} {:<10} {:>6} {:>9} {:>9} {:>10} {:>9}",
            "uav", "fault", "at", "detected", "reformed", "recovered", "recovery"
        );
        for r in &m.faults {
            let recovery = r.recovered.zip(r.reformed).map(|(a, b)| a - b);
            let _ = writeln!(
                s,
                "{:>4} {:<10} {:>6} {:>9} {:>9} {:>10} {:>9}",
                r.uav,
                r.kind.as_str(),
                r.iteration,
                fmt_iter(r.detected),
                fmt_iter(r.reformed),
                fmt_iter(r.recovered),
                fmt_iter(recovery)
            );
        }
    }
    s
}

/// Runs of one scenario side by side, a column each; `paper` adds the Table 2 column where
/// there is one.
pub fn compare_labelled(runs: &[(&str, &Run)], title: &str, paper: bool) -> String {
    let mut s = String::new();
    let Some(&(_, first)) = runs.first() else {
        return s;
    };
    let name = &first.metrics.scenario;
    let paper = if paper {
        paper_column(name).map(paper_values).unwrap_or_default()
    } else {
        Vec::new()
    };
    let _ = writeln!(s, "{name}, seed {}: {title}", first.metrics.seed);
    let head = if paper.is_empty() {
        String::new()
    } else {
        format!(" {:>12}", "paper")
    };
    let labels: String = runs.iter().map(|(l, _)| format!(" {l:>12}")).collect();
    let _ = writeln!(s, "{:<28}{labels}{head}", "");
    let paper_get = |phase: &str, metric: &str| {
        paper
            .iter()
            .find(|(p, m, _)| p == phase && m == metric)
            .and_then(|r| r.2)
    };
    let mut row = |label: &str, cell: &dyn Fn(&Run) -> String, p: Option<f64>| {
        let p = if paper.is_empty() {
            String::new()
        } else {
            format!(" {:>12}", fmt_opt(p, 1))
        };
        let cells: String = runs
            .iter()
            .map(|(_, r)| format!(" {:>12}", cell(r)))
            .collect();
        let _ = writeln!(s, "{label:<28}{cells}{p}");
    };
    let verdict = |r: &Run| {
        use echelon::task::TaskKind;
        match (
            r.metrics.success,
            r.scenario.task_at(r.outcome.iteration).0.kind,
        ) {
            (false, _) => "FAILED",
            (true, TaskKind::Patrol) => "patrolled",
            (true, TaskKind::Pursue) => "escorted",
            (true, _) => "arrived",
        }
        .to_string()
    };
    row("outcome", &verdict, None);
    row(
        "gathering iterations",
        &|r| r.metrics.phases.gathering.iterations.to_string(),
        paper_get("gathering", "iterations"),
    );
    row(
        "flight iterations",
        &|r| r.metrics.phases.flight.iterations.to_string(),
        paper_get("flight", "iterations"),
    );
    row(
        "flight holding",
        &|r| r.metrics.phases.flight.hold_iterations.to_string(),
        None,
    );
    // Ours is simulated time (iterations × dt); what the paper's is, the note says.
    row(
        "gathering time, s",
        &|r| format!("{:.1}", r.metrics.phases.gathering.sim_time_s),
        paper_get("gathering", "time_s"),
    );
    row(
        "flight time, s",
        &|r| format!("{:.1}", r.metrics.phases.flight.sim_time_s),
        paper_get("flight", "time_min").map(|m| 60.0 * m),
    );
    let n = first.metrics.phases.gathering.path_length.len();
    for i in 0..n {
        let key = format!("path_{}", i + 1);
        row(
            &format!("gathering path UAV {i}"),
            &|r| format!("{:.2}", r.metrics.phases.gathering.path_length[i]),
            paper_get("gathering", &key),
        );
    }
    for i in 0..n {
        let key = format!("path_{}", i + 1);
        row(
            &format!("flight path UAV {i}"),
            &|r| format!("{:.2}", r.metrics.phases.flight.path_length[i]),
            paper_get("flight", &key),
        );
    }
    row(
        "max flight formation error",
        &|r| format!("{} %", fmt_opt(r.metrics.formation_error.max_flight_pct, 3)),
        None,
    );
    row(
        "min separation",
        &|r| fmt_opt(r.metrics.min_separation, 3),
        None,
    );
    row("collisions", &|r| r.metrics.collisions.to_string(), None);
    row("planner", &|r| r.metrics.planner.clone(), None);
    row(
        "planned path length",
        &|r| fmt_opt(r.metrics.planned_path_length, 2),
        None,
    );
    for (label, r) in runs {
        if !r.metrics.success {
            let _ = writeln!(s, "{label} failed: {}", r.outcome.reason);
        }
    }
    if !paper.is_empty() {
        let _ = writeln!(
            s,
            "paper: one MATLAB run per column, no seeds or obstacle coordinates published: compare orders of magnitude and trends, not digits"
        );
        let wall: Vec<String> = (runs.iter())
            .map(|(l, r)| format!("{l} {:.1} ms", 1e3 * r.metrics.wall_time_s))
            .collect();
        let _ = writeln!(
            s,
            "time: ours is simulated, iterations × dt; the paper's runs at 1.7-1.9 iterations a second in every column and phase whatever the swarm's size (about 0.55 s an iteration, a step it does not state); our wall clock here: {}",
            wall.join(", ")
        );
    }
    s
}

/// The lower median of the finite values (a value some run did reach); NaN if there are none.
pub fn lower_median(values: impl IntoIterator<Item = f64>) -> f64 {
    let mut v: Vec<f64> = values.into_iter().filter(|x| x.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    v.get(v.len().saturating_sub(1) / 2)
        .copied()
        .unwrap_or(f64::NAN)
}

/// Statistics over seeds: what `echelon seeds` prints.
pub fn seeds(runs: &[Run]) -> String {
    let mut s = String::new();
    let Some(first) = runs.first() else { return s };
    let n = runs.len();
    let median = |mut v: Vec<f64>| -> f64 {
        v.retain(|x| x.is_finite());
        if v.is_empty() {
            return f64::NAN;
        }
        v.sort_by(f64::total_cmp);
        let k = v.len();
        if k % 2 == 1 {
            v[k / 2]
        } else {
            0.5 * (v[k / 2 - 1] + v[k / 2])
        }
    };
    let max = |v: Vec<f64>| v.into_iter().fold(f64::NAN, f64::max);
    let col = |f: &dyn Fn(&Run) -> f64| runs.iter().map(f).collect::<Vec<f64>>();
    // The flight's length and its ratio over the arrivals, as `sweep` and `ablate` take them:
    // a failed run's flight ended where it failed.
    let arrived = |f: &dyn Fn(&Run) -> f64| {
        let arrivals = runs.iter().filter(|r| r.metrics.success);
        arrivals.map(f).collect::<Vec<f64>>()
    };
    let ok = runs.iter().filter(|r| r.metrics.success).count();
    let over = if ok < n {
        format!("  (the {ok} arrivals)")
    } else {
        String::new()
    };
    let collisions: u64 = runs.iter().map(|r| r.metrics.collisions).sum();
    let _ = writeln!(
        s,
        "{} ({}), {n} seeds from {}",
        first.metrics.scenario, first.metrics.algorithm, first.metrics.seed
    );
    let _ = writeln!(s, "success {ok}/{n}   collisions {collisions}");
    let _ = writeln!(
        s,
        "gathering iterations: median {:.1}  max {:.0}",
        median(col(&|r| r.metrics.phases.gathering.iterations as f64)),
        max(col(&|r| r.metrics.phases.gathering.iterations as f64))
    );
    let flight = |r: &Run| r.metrics.phases.flight.iterations as f64;
    let _ = writeln!(
        s,
        "flight iterations:    median {}  max {}{over}",
        shown(median(arrived(&flight)), 1),
        shown(max(arrived(&flight)), 0)
    );
    let ratio = |r: &Run| r.flight_ratio();
    let _ = writeln!(
        s,
        "flight / lower bound: median {}  max {}{over}",
        shown(median(arrived(&ratio)), 3),
        shown(max(arrived(&ratio)), 3)
    );
    // Over the runs with a flight row outside recovery (none, and there is nothing to read).
    let errors: Vec<f64> = (runs.iter())
        .filter_map(|r| r.metrics.formation_error.max_flight_pct)
        .collect();
    let _ = writeln!(
        s,
        "max flight formation error (outside recovery): median {} %  max {} %",
        shown(median(errors.clone()), 3),
        shown(max(errors), 3)
    );
    let recovery: Vec<f64> = runs
        .iter()
        .flat_map(|r| {
            r.metrics
                .faults
                .iter()
                .filter_map(|f| Some((f.recovered? - f.reformed?) as f64))
        })
        .collect();
    if !recovery.is_empty() {
        let _ = writeln!(
            s,
            "recovery after re-formation: median {:.1}  max {:.0} iterations ({} recoveries)",
            median(recovery.clone()),
            max(recovery.clone()),
            recovery.len()
        );
    }
    s.push_str(&crate::scale::seeds_lines(runs));
    let breaches: Vec<u64> = runs
        .iter()
        .filter_map(|r| r.metrics.geofence_breaches)
        .collect();
    if !breaches.is_empty() {
        let total: u64 = breaches.iter().sum();
        let breaching = breaches.iter().filter(|&&b| b > 0).count();
        let _ = writeln!(
            s,
            "geofence breaches: {total} (row, member) pairs, in {breaching} runs"
        );
    }
    let tasks: Vec<_> = runs
        .iter()
        .filter_map(|r| r.metrics.task.as_ref())
        .collect();
    if let Some(t) = tasks.first().filter(|t| t.pursuit.is_none()) {
        let passes: Vec<f64> = tasks.iter().map(|t| t.passes.len() as f64).collect();
        let laps: Vec<f64> = tasks.iter().map(|t| t.laps as f64).collect();
        let first_lap: Vec<f64> = tasks
            .iter()
            .filter_map(|t| t.first_lap_iterations.map(|v| v as f64))
            .collect();
        // From one pass to the next (the hold at the first included).
        let legs: Vec<f64> = tasks
            .iter()
            .flat_map(|t| {
                t.passes
                    .windows(2)
                    .map(|w| (w[1].iteration - w[0].iteration) as f64)
            })
            .collect();
        let min = |v: &[f64]| v.iter().copied().fold(f64::NAN, f64::min);
        let _ = writeln!(
            s,
            "task {} ({} waypoints): passes per run min {} median {}; laps min {} \
             median {}; first lap median {} max {} iterations ({} runs); pass to \
             pass median {} max {} iterations",
            t.kind,
            t.waypoints,
            shown(min(&passes), 0),
            shown(median(passes.clone()), 1),
            shown(min(&laps), 0),
            shown(median(laps.clone()), 1),
            shown(median(first_lap.clone()), 1),
            shown(max(first_lap.clone()), 0),
            first_lap.len(),
            shown(median(legs.clone()), 1),
            shown(max(legs), 0)
        );
    }
    let covered: Vec<f64> = tasks
        .iter()
        .filter_map(|t| t.coverage.as_ref().map(|c| 100.0 * c.fraction))
        .collect();
    let chases: Vec<_> = tasks.iter().filter_map(|t| t.pursuit.as_ref()).collect();
    if !chases.is_empty() {
        let v = |f: &dyn Fn(&echelon::task::PursuitMetrics) -> Option<f64>| -> Vec<f64> {
            chases.iter().filter_map(|c| f(c)).collect()
        };
        let intercept = v(&|c| c.intercept_iterations.map(|i| i as f64));
        let mean = v(&|c| c.intercepted_at.map(|_| c.tracking_error_mean));
        let p95 = v(&|c| c.intercepted_at.map(|_| c.tracking_error_p95));
        let worst = v(&|c| c.intercepted_at.map(|_| c.tracking_error_max));
        let _ = writeln!(
            s,
            "pursuit at {} a step: intercepted {}/{n}, after median {:.1} max {:.0} flight \
             iterations; tracking error (map units) mean: median {:.4} max {:.4}; p95: median \
             {:.4} max {:.4}; max: median {:.3} max {:.3}",
            chases[0].target_speed,
            intercept.len(),
            median(intercept.clone()),
            max(intercept.clone()),
            median(mean.clone()),
            max(mean),
            median(p95.clone()),
            max(p95),
            median(worst.clone()),
            max(worst)
        );
    }
    if !covered.is_empty() {
        let least = covered.iter().copied().fold(f64::INFINITY, f64::min);
        let _ = writeln!(
            s,
            "coverage of free cells: median {:.2} %  min {least:.2} %",
            median(covered.clone())
        );
    }
    let agreements: Vec<_> = runs.iter().filter_map(|r| r.metrics.agreement).collect();
    if !agreements.is_empty() {
        let top = |f: &dyn Fn(&echelon::metrics::Agreement) -> f64| {
            let v: Vec<f64> = agreements.iter().map(f).collect();
            (median(v.clone()), max(v))
        };
        let vl = top(&|a| a.virtual_leader_disagree_iterations_max as f64);
        let e = top(&|a| a.error_disagree_iterations_max as f64);
        let notice = top(&|a| a.loss_notice_iterations_max as f64);
        let late: u64 = agreements.iter().map(|a| a.late_members).sum();
        let _ = writeln!(
            s,
            "distributed estimates apart (longest stretch, iterations): virtual leader median \
             {:.1} max {:.0}; E median {:.1} max {:.0}; a loss's notice reaches everyone in \
             median {:.1} max {:.0}; late members {late}",
            vl.0, vl.1, e.0, e.1, notice.0, notice.1
        );
    }
    let _ = writeln!(
        s,
        "min separation: min {:.3}",
        col(&|r| r.metrics.min_separation.unwrap_or(f64::INFINITY))
            .into_iter()
            .fold(f64::INFINITY, f64::min)
    );
    for r in runs.iter().filter(|r| !r.metrics.success) {
        let _ = writeln!(s, "  seed {} failed: {}", r.metrics.seed, r.outcome.reason);
    }
    s
}

/// Planning times on a 200 x 200-cell map: a city of 4 x 4 blocks at the 0.25 cell, with a
/// hexagon's clearance, corner to corner; every run shifts the blocks so that each plan differs.
pub fn bench_planner(runs: u32) -> String {
    use echelon::planner::{Grid, PlannerKind, plan};
    use glam::DVec3;
    let mut s = String::new();
    let mut times = Vec::new();
    let (radius, eps, cell) = (1.75, 1.5, 0.25);
    for k in 0..runs.max(1) {
        let shift = f64::from(k % 5) * 0.3;
        let mut obstacles = Vec::new();
        for i in 0..4 {
            for j in 0..4 {
                let (x, y) = (2.0 + 8.0 * f64::from(i) + shift, 2.0 + 8.0 * f64::from(j));
                let size = 1.0 + f64::from((i * 7 + j * 3) % 2);
                obstacles.push(echelon::world::Obstacle::Box {
                    min: DVec3::new(x, y, 0.0),
                    max: DVec3::new(x + size, y + size, 12.0),
                });
            }
        }
        let (start, goal) = (DVec3::new(0.0, 0.0, 5.0), DVec3::new(33.0, 33.0, 5.0));
        let (path, seconds) = plan(
            PlannerKind::Astar,
            start,
            goal,
            &obstacles,
            &[],
            radius,
            eps,
            cell,
        );
        times.push(seconds * 1000.0);
        if k == 0 {
            let (w, h) = Grid::for_query(start, goal, &obstacles, &[], radius, eps, cell).dims();
            match path {
                Ok(p) => {
                    let _ = writeln!(
                        s,
                        "grid {w} x {h} cells; path {:.2} units, {} waypoints",
                        p.length,
                        p.waypoints.len()
                    );
                }
                Err(e) => {
                    let _ = writeln!(s, "grid {w} x {h} cells; no path: {e}");
                }
            }
        }
    }
    times.sort_by(f64::total_cmp);
    let _ = writeln!(
        s,
        "A* + line of sight, {} plans (grid built each time): median {:.2} ms, max {:.2} ms",
        times.len(),
        times[times.len() / 2],
        times[times.len() - 1]
    );
    s
}
