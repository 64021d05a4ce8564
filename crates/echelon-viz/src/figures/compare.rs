//! `compare`: runs of one scenario side by side (LT and VLT, two planners, or every algorithm),
//! top views over formation error.

use std::error::Error;
use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{DrawResult, formation_error, render, trajectories_top};
use crate::rundata::RunData;

/// The side-by-side sheet for `echelon compare`, a column a run, written into `dir` as
/// `compare.png` / `.svg`.
pub fn plot_compare(runs: &[&RunData], dir: &Path) -> Result<Vec<PathBuf>, Box<dyn Error>> {
    let width = 1000 * runs.len().max(2) as u32;
    render(
        dir,
        "compare",
        (width, 1500),
        |r| compare_sheet(r, runs),
        |r| compare_sheet(r, runs),
    )
}

/// "leader tracking, astar planner" and the like, for the sheet's title.
fn describe(run: &RunData) -> String {
    let who = match run.algorithm() {
        "lt" => "leader tracking",
        "flocking" => "flocking",
        _ => "virtual leader tracking",
    };
    format!(
        "{who}, {} planner",
        run.metrics["planner"].as_str().unwrap_or("?")
    )
}

fn compare_sheet<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, runs: &[&RunData]) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let Some(first) = runs.first() else {
        return Ok(());
    };
    let who: Vec<String> = runs.iter().map(|r| describe(r)).collect();
    let title = match who.as_slice() {
        [a, b] => format!("{a} (left) vs {b} (right)"),
        _ => format!("left to right: {}", who.join("; ")),
    };
    let title = format!(
        "{}: {title}, seed {}",
        first.scenario.name, first.metrics["seed"]
    );
    let root = root.titled(&title, ("sans-serif", 26))?;
    let (_, height) = root.dim_in_pixel();
    let (top, bottom) = root.split_vertically(height * 62 / 100);
    let columns = (1, runs.len());
    for (area, run) in top.split_evenly(columns).iter().zip(runs) {
        trajectories_top(area, run)?;
    }
    for (area, run) in bottom.split_evenly(columns).iter().zip(runs) {
        formation_error(area, run)?;
    }
    Ok(())
}
