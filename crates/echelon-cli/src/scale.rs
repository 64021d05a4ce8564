//! The summaries' lines for a swarm of more than 64 members: the figures at scale of
//! `metrics.json`'s `scale` block (see `echelon::metrics::scale`).

use std::fmt::Write;

use echelon::Run;
use echelon::metrics::Metrics;

// A figure with no row to take it over (a swarm that never left gathering) is NaN: a dash.
use crate::report::{lower_median, shown};

/// A run's lines (empty for a small swarm).
pub fn run_lines(m: &Metrics) -> String {
    let mut s = String::new();
    let Some(k) = &m.scale else { return s };
    let _ = writeln!(
        s,
        "at scale (flight): in formation median {} %  least {} %; φ median of p50 {} %  p95 {} %  max {} %",
        shown(100.0 * k.in_formation_median, 1),
        shown(100.0 * k.in_formation_min, 1),
        shown(k.phi_p50_median_pct, 3),
        shown(k.phi_p95_median_pct, 3),
        shown(k.phi_max_median_pct, 3)
    );
    let _ = writeln!(
        s,
        "  away from obstacles: p95 φ median {} %  max {} %; in formation median {} %",
        shown(k.away_phi_p95_median_pct, 3),
        shown(k.away_phi_p95_max_pct, 3),
        shown(100.0 * k.away_in_formation_median, 1)
    );
    if let Some(sub) = &k.subswarms {
        let _ = write!(
            s,
            "  {} subswarms: E outside their own recovery worst {} %  median {} %",
            sub.count,
            shown(sub.error_outside_recovery_worst_pct, 3),
            shown(sub.error_outside_recovery_median_pct, 3)
        );
        if let (Some(median), Some(max)) = (sub.recovery_median, sub.recovery_max) {
            let _ = write!(
                s,
                "; {} losses recovered in their subswarm after median {median:.0}  max {max} iterations",
                sub.repaired_losses
            );
        }
        let _ = writeln!(s);
    }
    s
}

/// The lines of `echelon seeds` over runs of a large swarm (empty otherwise): medians over the
/// runs of each run's figure, and the recoveries in the subswarms over all of them.
pub fn seeds_lines(runs: &[Run]) -> String {
    let mut s = String::new();
    let scales: Vec<_> = runs
        .iter()
        .filter_map(|r| r.metrics.scale.as_ref())
        .collect();
    if scales.is_empty() {
        return s;
    }
    let col = |f: &dyn Fn(&echelon::metrics::scale::ScaleMetrics) -> f64| {
        scales.iter().map(|k| f(k)).collect::<Vec<f64>>()
    };
    let least = |v: Vec<f64>| v.into_iter().fold(f64::NAN, f64::min);
    let most = |v: Vec<f64>| v.into_iter().fold(f64::NAN, f64::max);
    let _ = writeln!(
        s,
        "in formation over the flight (each run's median): median {} %  least {} %",
        shown(100.0 * lower_median(col(&|k| k.in_formation_median)), 1),
        shown(100.0 * least(col(&|k| k.in_formation_median)), 1)
    );
    let _ = writeln!(
        s,
        "p95 φ away from obstacles (each run's median): median {} %  max {} %; its largest in a run: median {} %  max {} %",
        shown(lower_median(col(&|k| k.away_phi_p95_median_pct)), 3),
        shown(most(col(&|k| k.away_phi_p95_median_pct)), 3),
        shown(lower_median(col(&|k| k.away_phi_p95_max_pct)), 3),
        shown(most(col(&|k| k.away_phi_p95_max_pct)), 3)
    );
    let recovery: Vec<f64> = (runs.iter())
        .flat_map(|r| r.metrics.faults.iter())
        .filter_map(|f| Some((f.subswarm_recovered? - f.reformed?) as f64))
        .collect();
    if !recovery.is_empty() {
        let _ = writeln!(
            s,
            "recovery in the subswarm repaired: median {:.0}  max {:.0} iterations ({} losses)",
            lower_median(recovery.clone()),
            most(recovery.clone()),
            recovery.len()
        );
    }
    let worst = col(&|k| {
        k.subswarms
            .as_ref()
            .map_or(f64::NAN, |sub| sub.error_outside_recovery_worst_pct)
    });
    if worst.iter().any(|w| !w.is_nan()) {
        let _ = writeln!(
            s,
            "subswarm E outside its recovery (each run's worst subswarm): median {:.3} %  max {:.3} %",
            lower_median(worst.clone()),
            most(worst)
        );
    }
    s
}
