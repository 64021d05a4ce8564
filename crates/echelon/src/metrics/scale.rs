//! Figures that mean something at scale, for swarms of more than
//! [`EXACT_MAX`](crate::formation::EXACT_MAX) members (the small swarms' figures stay as they
//! are). A large swarm's E is its worst member's φ, and some member is always bent round an
//! obstacle, so E alone cannot tell a formation from a flow. Per row, then, over the active
//! formation members: φ at the 50th and 95th percentiles and at its maximum, and the fraction of
//! members in formation (φ_i / ε_r under the error threshold); the same restricted to members
//! `ε_r` or more from every obstacle. In subswarms, each subswarm's own E_s (the worst φ among
//! its active members), from which a loss's recovery is measured in the subswarm repaired, and
//! each subswarm's E outside its own recovery windows. Every figure is recomputable from
//! `trajectory.csv`, `events.csv` and the scenario (`crates/echelon-cli/tests/large_swarm.rs`).
//!
//! Percentiles are by rank: the p-th of n sorted values is the ⌈p n⌉-th.

use serde::Serialize;

/// One row's figures (a line of `formation.csv`), percent of ε_r where it says `pct`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ScaleRow {
    /// The row.
    pub iteration: u64,
    /// Whether it is a flight row.
    pub flight: bool,
    /// Active formation members.
    pub members: usize,
    /// φ_i / ε_r over them at the 50th and 95th percentile and the maximum, percent.
    pub phi_p50_pct: f64,
    /// See `phi_p50_pct`.
    pub phi_p95_pct: f64,
    /// See `phi_p50_pct` (E, as a percentage).
    pub phi_max_pct: f64,
    /// The fraction with φ_i / ε_r under the error threshold.
    pub in_formation: f64,
    /// Active formation members ε_r or more from every obstacle in force.
    pub away_members: usize,
    /// φ_i / ε_r over those at the 95th percentile, percent (NaN without any).
    pub away_phi_p95_pct: f64,
    /// The fraction of those in formation (NaN without any).
    pub away_in_formation: f64,
}

/// `metrics.json`'s `scale` block: the rows' figures over the flight.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ScaleMetrics {
    /// Flight rows summarised.
    pub flight_rows: u64,
    /// The fraction of members in formation: its median and least over the flight rows.
    pub in_formation_median: f64,
    /// See `in_formation_median`.
    pub in_formation_min: f64,
    /// Medians over the flight rows of the rows' φ percentiles, percent.
    pub phi_p50_median_pct: f64,
    /// See `phi_p50_median_pct`.
    pub phi_p95_median_pct: f64,
    /// See `phi_p50_median_pct`.
    pub phi_max_median_pct: f64,
    /// The 95th percentile of φ among members away from obstacles: its median and maximum
    /// over the flight rows that have any, percent.
    pub away_phi_p95_median_pct: f64,
    /// See `away_phi_p95_median_pct`.
    pub away_phi_p95_max_pct: f64,
    /// The fraction of members away from obstacles in formation, median over those rows.
    pub away_in_formation_median: f64,
    /// In subswarms only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub subswarms: Option<SubswarmMetrics>,
}

/// The subswarms' own figures.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SubswarmMetrics {
    /// Subswarms at assignment.
    pub count: usize,
    /// Each subswarm's largest E_s over its flight rows outside its recovery windows: the
    /// worst subswarm's and the median subswarm's, percent.
    pub error_outside_recovery_worst_pct: f64,
    /// See `error_outside_recovery_worst_pct`.
    pub error_outside_recovery_median_pct: f64,
    /// Losses repaired in a subswarm, and their recovery in it (from the repair to the first
    /// row with that subswarm's E under the threshold): median and maximum, iterations (`null`
    /// without one).
    pub repaired_losses: usize,
    /// See `repaired_losses`.
    pub recovery_median: Option<f64>,
    /// See `repaired_losses`.
    pub recovery_max: Option<u64>,
}

/// The ⌈p n⌉-th smallest of `values` (reordered), NaN when empty: every percentile by rank
/// echelon reports or paces by (the 2 % rule's, a pursuit's tracking error, the figures here).
pub fn percentile(values: &mut [f64], p: f64) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    let k = rank(values.len(), p).expect("not empty");
    *values.select_nth_unstable_by(k, f64::total_cmp).1
}

/// A row's figures from its members' φ_i (map units), with the threshold and ε_r: `values`
/// holds the active formation members' φ, those clear of the obstacles first (`clear` of
/// them). One buffer serves both sets: a million members' 8 bytes each fewer than two (every
/// figure is by value, in any order, and each set's selections stay within it).
pub fn row_figures(
    iteration: u64,
    flight: bool,
    values: &mut [f64],
    clear: usize,
    threshold: f64,
    epsilon_r: f64,
) -> ScaleRow {
    let pct = |v: f64| 100.0 * v / epsilon_r;
    let within = |v: &[f64]| {
        let n = v.iter().filter(|&&phi| phi / epsilon_r < threshold).count();
        if v.is_empty() {
            f64::NAN
        } else {
            n as f64 / v.len() as f64
        }
    };
    let away = &mut values[..clear];
    let (away_members, away_in_formation) = (away.len(), within(away));
    let away_p95 = percentile(away, 0.95);
    let phis = values;
    let in_formation = within(phis);
    let p50 = percentile(phis, 0.5);
    // The 50th percentile's selection leaves every larger rank above it: the 95th and the
    // maximum are found among those alone.
    let n = phis.len();
    let (p95, max) = match (rank(n, 0.5), rank(n, 0.95)) {
        (Some(k), Some(j)) => {
            let upper = &mut phis[k..];
            let p95 = *upper.select_nth_unstable_by(j - k, f64::total_cmp).1;
            (p95, upper.iter().copied().fold(0.0, f64::max))
        }
        _ => (f64::NAN, 0.0),
    };
    ScaleRow {
        iteration,
        flight,
        members: n,
        in_formation,
        away_members,
        away_in_formation,
        phi_max_pct: pct(max),
        phi_p50_pct: pct(p50),
        phi_p95_pct: pct(p95),
        away_phi_p95_pct: pct(away_p95),
    }
}

/// The 0-based rank [`percentile`] takes for p of n values (`None` when empty).
fn rank(n: usize, p: f64) -> Option<usize> {
    (n > 0).then(|| ((n as f64 * p).ceil() as usize).clamp(1, n) - 1)
}

/// The `scale` block from the rows, with the subswarms' figures if any.
pub fn summarise(rows: &[ScaleRow], subswarms: Option<SubswarmMetrics>) -> ScaleMetrics {
    let flight: Vec<&ScaleRow> = rows.iter().filter(|r| r.flight).collect();
    let median = |f: &dyn Fn(&ScaleRow) -> f64| {
        let mut v: Vec<f64> = flight
            .iter()
            .map(|r| f(r))
            .filter(|v| !v.is_nan())
            .collect();
        percentile(&mut v, 0.5)
    };
    let fold = |f: &dyn Fn(&ScaleRow) -> f64, max: bool| {
        let v = flight.iter().map(|r| f(r)).filter(|v| !v.is_nan());
        if max {
            v.fold(f64::NAN, f64::max)
        } else {
            v.fold(f64::NAN, f64::min)
        }
    };
    ScaleMetrics {
        flight_rows: flight.len() as u64,
        in_formation_median: median(&|r| r.in_formation),
        in_formation_min: fold(&|r| r.in_formation, false),
        phi_p50_median_pct: median(&|r| r.phi_p50_pct),
        phi_p95_median_pct: median(&|r| r.phi_p95_pct),
        phi_max_median_pct: median(&|r| r.phi_max_pct),
        away_phi_p95_median_pct: median(&|r| r.away_phi_p95_pct),
        away_phi_p95_max_pct: fold(&|r| r.away_phi_p95_pct, true),
        away_in_formation_median: median(&|r| r.away_in_formation),
        subswarms,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_are_by_rank_and_a_row_counts_its_members_in_formation() {
        let mut v: Vec<f64> = (1..=20).map(f64::from).rev().collect();
        assert_eq!(percentile(&mut v, 0.5), 10.0);
        assert_eq!(percentile(&mut v, 0.95), 19.0);
        assert_eq!(percentile(&mut [3.0], 0.95), 3.0);
        assert!(percentile(&mut [], 0.5).is_nan());
        // ε_r = 1.5, threshold 2 %: in formation below φ = 0.03.
        // The two clear of the obstacles first.
        let mut phis = [0.3, 0.0, 0.01, 0.02, 0.029, 0.031];
        let r = row_figures(7, true, &mut phis, 2, 0.02, 1.5);
        assert_eq!((r.members, r.away_members), (6, 2));
        assert_eq!(r.in_formation, 4.0 / 6.0);
        assert_eq!(r.away_in_formation, 0.5);
        assert!((r.phi_max_pct - 20.0).abs() < 1e-12);
        assert!((r.phi_p50_pct - 100.0 * 0.02 / 1.5).abs() < 1e-12);
        assert!((r.phi_p95_pct - 20.0).abs() < 1e-12, "the 6th of 6");
        let empty = row_figures(8, true, &mut [], 0, 0.02, 1.5);
        assert!(empty.in_formation.is_nan() && empty.away_phi_p95_pct.is_nan());
        let s = summarise(&[r, empty], None);
        assert_eq!(s.flight_rows, 2);
        assert_eq!(
            s.in_formation_median,
            4.0 / 6.0,
            "the row without members skipped"
        );
    }
}
