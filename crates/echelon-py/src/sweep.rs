//! Sweeps from Python: the runs of a sweep flown on rayon (the GIL released, Ctrl-C heard
//! between chunks), and `summary.json` from rows however they were flown.

use echelon::Algorithm;
use echelon::sweep::{Plan, RunRow, Vary, summary, variant};
use pyo3::exceptions::{PyKeyboardInterrupt, PyValueError};
use pyo3::prelude::*;
use rayon::prelude::*;

use crate::scenario::{Scenario, scenario_error};

/// Runs between two looks for Ctrl-C.
const CHUNK: usize = 64;

fn algorithm(name: &str) -> PyResult<Algorithm> {
    name.parse()
        .map_err(|e: String| PyValueError::new_err(format!("algorithm: {e}")))
}

/// The rows of runs `indices` of a sweep over `scenario`, for each of `algorithms`, in that
/// order (index-major): each a `runs.csv` line and its recoveries.
#[pyfunction]
#[pyo3(signature = (scenario, indices, algorithms, faults = false, obstacles = false))]
pub fn sweep_rows(
    py: Python<'_>,
    scenario: &Scenario,
    indices: Vec<u64>,
    algorithms: Vec<String>,
    faults: bool,
    obstacles: bool,
) -> PyResult<Vec<(String, Vec<u64>)>> {
    let algorithms = algorithms
        .iter()
        .map(|a| algorithm(a))
        .collect::<PyResult<Vec<_>>>()?;
    // Refused as the file would be if it named that algorithm (once a chunk).
    for &a in &algorithms {
        (scenario.inner.clone().with_algorithm(a)).map_err(|e| scenario_error(py, e))?;
    }
    let vary = Vary { faults, obstacles };
    let jobs: Vec<(u64, Algorithm)> = indices
        .iter()
        .flat_map(|&i| algorithms.iter().map(move |&a| (i, a)))
        .collect();
    let base = &scenario.inner;
    let mut rows = Vec::with_capacity(jobs.len());
    for chunk in jobs.chunks(CHUNK) {
        if py.check_signals().is_err() {
            return Err(PyKeyboardInterrupt::new_err("sweep interrupted"));
        }
        let flown = py.detach(|| {
            chunk
                .par_iter()
                .map(|&(i, a)| {
                    let mut s = variant(base, i, vary)?;
                    s.algorithm = a;
                    RunRow::fly(s, i)
                })
                .collect::<Result<Vec<_>, _>>()
        });
        let flown = flown.map_err(|e| scenario_error(py, e))?;
        rows.extend(flown.into_iter().map(|r| (r.csv(), r.recovery)));
    }
    Ok(rows)
}

/// `summary.json` (as text) of a sweep named `scenario` of `runs` runs of `algorithms` varying
/// `faults`/`obstacles`, from its rows: (algorithm, success, collisions, flight iterations,
/// max flight error % (None where no flight row was outside a recovery window), recoveries)
/// each.
#[pyfunction]
#[allow(clippy::type_complexity, clippy::too_many_arguments)]
pub fn summary_json(
    scenario: String,
    runs: u64,
    algorithms: Vec<String>,
    faults: bool,
    obstacles: bool,
    rows: Vec<(String, bool, u64, u64, Option<f64>, Vec<u64>)>,
) -> PyResult<String> {
    let plan = Plan {
        scenario,
        runs,
        algorithms: algorithms
            .iter()
            .map(|a| algorithm(a))
            .collect::<PyResult<_>>()?,
        vary: Vary { faults, obstacles },
    };
    let rows = rows
        .into_iter()
        .map(
            |(a, success, collisions, flight, max_error_pct, recovery)| {
                Ok(RunRow {
                    run: 0,
                    algorithm: algorithm(&a)?,
                    seed: 0,
                    faults: String::new(),
                    success,
                    reason: String::new(),
                    gathering: 0,
                    flight,
                    collisions,
                    min_separation: None,
                    max_error_pct,
                    recovery,
                })
            },
        )
        .collect::<PyResult<Vec<_>>>()?;
    let (json, _) = summary(&plan, &rows);
    serde_json::to_string_pretty(&json).map_err(|e| PyValueError::new_err(e.to_string()))
}

/// `runs.csv`'s header.
#[pyfunction]
pub fn runs_header() -> &'static str {
    echelon::sweep::HEADER
}
