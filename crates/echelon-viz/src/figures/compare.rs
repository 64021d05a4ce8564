//! `compare`: LT and VLT side by side, top views over formation error.

use std::error::Error;
use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{DrawResult, formation_error, render, trajectories_top};
use crate::rundata::RunData;

/// The LT / VLT sheet for `echelon compare`, written into `dir` as `compare.png` / `.svg`.
pub fn plot_compare(
    lt: &RunData,
    vlt: &RunData,
    dir: &Path,
) -> Result<Vec<PathBuf>, Box<dyn Error>> {
    render(
        dir,
        "compare",
        (2000, 1500),
        |r| compare_sheet(r, lt, vlt),
        |r| compare_sheet(r, lt, vlt),
    )
}

/// "leader tracking, astar planner" and the like, for the sheet's title.
fn describe(run: &RunData) -> String {
    let who = if run.algorithm() == "lt" {
        "leader tracking"
    } else {
        "virtual leader tracking"
    };
    format!(
        "{who}, {} planner",
        run.metrics["planner"].as_str().unwrap_or("?")
    )
}

fn compare_sheet<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    lt: &RunData,
    vlt: &RunData,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let title = format!(
        "{}: {} (left) vs {} (right), seed {}",
        lt.scenario.name,
        describe(lt),
        describe(vlt),
        lt.metrics["seed"]
    );
    let root = root.titled(&title, ("sans-serif", 26))?;
    let (_, height) = root.dim_in_pixel();
    let (top, bottom) = root.split_vertically(height * 62 / 100);
    let halves = top.split_evenly((1, 2));
    trajectories_top(&halves[0], lt)?;
    trajectories_top(&halves[1], vlt)?;
    let halves = bottom.split_evenly((1, 2));
    formation_error(&halves[0], lt)?;
    formation_error(&halves[1], vlt)?;
    Ok(())
}
