//! One run of a sweep and its line of `runs.csv`.

use crate::scenario::{Algorithm, Scenario, ScenarioError};
use crate::{Mission, Run};

/// `runs.csv`'s header.
pub const HEADER: &str = "run,algorithm,seed,faults,success,reason,gathering_iterations,flight_iterations,collisions,min_separation,max_flight_pct,recovery_max";

/// One run's parameters and metrics: a line of `runs.csv`, and every recovery (the summary's
/// quantiles are over all of them; the line keeps their maximum).
#[derive(Clone, Debug, PartialEq)]
pub struct RunRow {
    /// The run index.
    pub run: u64,
    /// What flew it.
    pub algorithm: Algorithm,
    /// The seed it flew with (drawn from the scenario's and the index).
    pub seed: u64,
    /// Its faults as `uav:kind@iteration`, space-separated.
    pub faults: String,
    /// Arrived.
    pub success: bool,
    /// Why it ended.
    pub reason: String,
    /// Gathering iterations.
    pub gathering: u64,
    /// Flight iterations.
    pub flight: u64,
    /// `metrics.json`'s collisions.
    pub collisions: u64,
    /// Smallest separation; `None` with fewer than two members.
    pub min_separation: Option<f64>,
    /// Max flight formation error outside recovery, percent.
    pub max_error_pct: Option<f64>,
    /// Iterations from each re-formation to its recovery.
    pub recovery: Vec<u64>,
}

impl RunRow {
    /// Flies run `run`, the scenario `s` (a sweep's variant), without frames.
    pub fn fly(s: Scenario, run: u64) -> Result<RunRow, ScenarioError> {
        let algorithm = s.algorithm;
        let seed = s.seed;
        Ok(RunRow::of(
            run,
            algorithm,
            seed,
            &Mission::new(s)?.without_frames().run(),
        ))
    }

    /// The row of a finished run.
    pub fn of(run: u64, algorithm: Algorithm, seed: u64, r: &Run) -> RunRow {
        let m = &r.metrics;
        let faults = m
            .faults
            .iter()
            .map(|f| format!("{}:{}@{}", f.uav, f.kind.as_str(), f.iteration))
            .collect::<Vec<_>>()
            .join(" ");
        RunRow {
            run,
            algorithm,
            seed,
            faults,
            success: m.success,
            reason: r.outcome.reason.clone(),
            gathering: m.phases.gathering.iterations,
            flight: m.phases.flight.iterations,
            collisions: m.collisions,
            min_separation: m.min_separation,
            max_error_pct: m.formation_error.max_flight_pct,
            recovery: m
                .faults
                .iter()
                .filter_map(|f| Some(f.recovered? - f.reformed?))
                .collect(),
        }
    }

    /// The line of `runs.csv` (no newline).
    pub fn csv(&self) -> String {
        format!(
            "{},{},{},{},{},{},{},{},{},{},{},{}",
            self.run,
            self.algorithm,
            self.seed,
            self.faults,
            self.success,
            self.reason.replace(',', ";"),
            self.gathering,
            self.flight,
            self.collisions,
            self.min_separation
                .map(|v| v.to_string())
                .unwrap_or_default(),
            self.max_error_pct
                .map(|v| v.to_string())
                .unwrap_or_default(),
            self.recovery
                .iter()
                .max()
                .map(|v| v.to_string())
                .unwrap_or_default()
        )
    }
}
