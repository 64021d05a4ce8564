//! A sweep's `summary.json` and its printed table, from its rows alone: the same figures
//! whether the rows were flown here, on another machine, or in shards.

use std::fmt::Write as _;

use serde_json::json;

use super::{RunRow, Vary, wilson_95};
use crate::scenario::Algorithm;

/// What a sweep flew: the scenario's name, how many runs of which algorithms, what varied.
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    /// The scenario's name.
    pub scenario: String,
    /// Runs per algorithm.
    pub runs: u64,
    /// The algorithms flown, each over every run index.
    pub algorithms: Vec<Algorithm>,
    /// What varied besides the spawn.
    pub vary: Vary,
}

/// `summary.json` of `rows` (those finished: fewer than planned means interrupted), and the
/// table `echelon sweep` prints (without its timing line).
pub fn summary(plan: &Plan, rows: &[RunRow]) -> (serde_json::Value, String) {
    let mut summary = serde_json::Map::new();
    let planned = plan.runs as usize * plan.algorithms.len();
    summary.insert("scenario".into(), json!(plan.scenario));
    summary.insert("runs".into(), json!(plan.runs));
    summary.insert("completed".into(), json!(rows.len()));
    summary.insert("interrupted".into(), json!(rows.len() < planned));
    summary.insert(
        "vary".into(),
        json!({"faults": plan.vary.faults, "obstacles": plan.vary.obstacles}),
    );
    let mut table = String::new();
    let _ = writeln!(
        table,
        "{} — {} runs{}{}",
        plan.scenario,
        plan.runs,
        if plan.vary.faults {
            ", random faults"
        } else {
            ""
        },
        if plan.vary.obstacles {
            ", obstacle jitter"
        } else {
            ""
        }
    );
    // The label column fits the longest name ("FLOCKING"), five wide as it always was.
    let w = (plan.algorithms.iter())
        .map(|a| a.as_str().len())
        .fold(5, usize::max);
    let _ = writeln!(
        table,
        "{:<w$} {:>8} {:>18} {:>10} {:>14} {:>14} {:>20} {:>10}",
        "",
        "success",
        "95 % Wilson",
        "collisions",
        "flight med/p95",
        "recoveries",
        "recovery med/p95/max",
        "max E %"
    );
    for &a in &plan.algorithms {
        let mine: Vec<&RunRow> = rows.iter().filter(|r| r.algorithm == a).collect();
        let n = mine.len() as u64;
        let ok = mine.iter().filter(|r| r.success).count() as u64;
        let (lo, hi) = wilson_95(ok, n);
        let collisions: u64 = mine.iter().map(|r| r.collisions).sum();
        let flights: Vec<u64> = mine
            .iter()
            .filter(|r| r.success)
            .map(|r| r.flight)
            .collect();
        let recovery: Vec<u64> = mine
            .iter()
            .flat_map(|r| r.recovery.iter().copied())
            .collect();
        let max_error = mine
            .iter()
            .filter(|r| r.success)
            .filter_map(|r| r.max_error_pct)
            .reduce(f64::max);
        let q = |v: &[u64], p: f64| quantile(v, p);
        summary.insert(
            a.to_string(),
            json!({
                "runs": n, "successes": ok, "success_rate": if n > 0 { ok as f64 / n as f64 } else { 0.0 },
                "wilson_95": [lo, hi], "collisions": collisions,
                "runs_with_collisions": mine.iter().filter(|r| r.collisions > 0).count(),
                "flight_iterations": {"median": q(&flights, 0.5), "p95": q(&flights, 0.95)},
                "recovery_iterations": {"count": recovery.len(), "median": q(&recovery, 0.5), "p95": q(&recovery, 0.95), "max": recovery.iter().max()},
                "max_flight_error_pct": max_error,
            }),
        );
        let fmt = |v: Option<u64>| v.map_or("-".to_string(), |v| v.to_string());
        let _ = writeln!(
            table,
            "{:<w$} {:>7.2}% {:>18} {:>10} {:>14} {:>14} {:>20} {:>10}",
            a.to_string().to_uppercase(),
            if n > 0 {
                100.0 * ok as f64 / n as f64
            } else {
                0.0
            },
            format!("[{:.2}, {:.2}] %", 100.0 * lo, 100.0 * hi),
            collisions,
            format!("{}/{}", fmt(q(&flights, 0.5)), fmt(q(&flights, 0.95))),
            recovery.len(),
            format!(
                "{}/{}/{}",
                fmt(q(&recovery, 0.5)),
                fmt(q(&recovery, 0.95)),
                fmt(recovery.iter().max().copied())
            ),
            max_error.map_or("-".to_string(), |e| format!("{e:.3}"))
        );
    }
    (serde_json::Value::Object(summary), table)
}

/// The `p` quantile (nearest rank) of unsorted values; `None` when empty.
pub fn quantile(values: &[u64], p: f64) -> Option<u64> {
    if values.is_empty() {
        return None;
    }
    let mut v = values.to_vec();
    v.sort_unstable();
    let rank = ((p * v.len() as f64).ceil() as usize).clamp(1, v.len());
    Some(v[rank - 1])
}
