//! `echelon plot` and `echelon replay`: pictures of a finished run, from its directory alone.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result};
use echelon_viz::{RunData, figures, replay};

/// `echelon plot`: the run's figures, drawn into its directory; their paths on stdout.
pub fn plot(run_dir: &Path) -> Result<ExitCode> {
    for f in plot_dir(run_dir)? {
        println!("{}", f.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// `echelon replay`: the run's replay page, at `output` or else `RUN_DIR/replay.html`.
pub fn replay(run_dir: &Path, output: Option<PathBuf>) -> Result<ExitCode> {
    let data = RunData::load(run_dir)?;
    let output = output.unwrap_or_else(|| run_dir.join("replay.html"));
    // Into a directory not made yet, as `run --out` writes into one.
    if let Some(parent) = output.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)
            .with_context(|| format!("creating {}", parent.display()))?;
    }
    // The error names the page already.
    replay::write_replay(&data, &output)?;
    println!("{}", output.display());
    Ok(ExitCode::SUCCESS)
}

/// Draws the figures of a run directory.
pub fn plot_dir(dir: &Path) -> Result<Vec<PathBuf>> {
    let data = RunData::load(dir)?;
    figures::plot_run(&data)
        .map_err(|e| anyhow::anyhow!("drawing the figures of {}: {e}", dir.display()))
}
