//! The run's files (SPEC 6, plus `scenario.toml`, the scenario's text, for the figures),
//! written atomically: each goes to a temporary file in the same directory and
//! is renamed into place, so a reader never sees half a file and a failed run leaves the
//! previous files whole.

use std::io::{BufWriter, Write};
use std::path::Path;

use anyhow::{Context, Result};
use echelon::Run;
use echelon::output::{write_events, write_metrics, write_trajectory};

pub fn write_run(run: &Run, dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    atomic(dir, "trajectory.csv", |w| write_trajectory(run, w))?;
    write_run_except_trajectory(run, dir)
}

/// The files of a run whose trajectory was streamed (see [`Streamed`]).
pub fn write_run_except_trajectory(run: &Run, dir: &Path) -> Result<()> {
    atomic(dir, "events.csv", |w| write_events(run, w))?;
    atomic(dir, "metrics.json", |w| write_metrics(run, w))?;
    atomic(dir, "scenario.toml", |w| {
        w.write_all(run.scenario.source.as_bytes())
    })?;
    Ok(())
}

/// A file written bit by bit while a run goes on, renamed into place only by
/// [`Streamed::persist`]: a run that fails or is killed leaves the previous file whole.
pub struct Streamed {
    target: std::path::PathBuf,
    writer: BufWriter<tempfile::NamedTempFile>,
}

impl Streamed {
    pub fn create(dir: &Path, name: &str) -> Result<Streamed> {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let tmp = temporary(dir, name)?;
        Ok(Streamed {
            target: dir.join(name),
            writer: BufWriter::with_capacity(1 << 20, tmp),
        })
    }

    pub fn writer(&mut self) -> &mut impl Write {
        &mut self.writer
    }

    pub fn persist(self) -> Result<()> {
        let target = self.target;
        let tmp = self
            .writer
            .into_inner()
            .map_err(|e| e.into_error())
            .with_context(|| format!("writing {}", target.display()))?;
        tmp.as_file()
            .sync_all()
            .with_context(|| format!("syncing {}", target.display()))?;
        tmp.persist(&target)
            .with_context(|| format!("renaming into {}", target.display()))?;
        Ok(())
    }
}

fn temporary(dir: &Path, name: &str) -> Result<tempfile::NamedTempFile> {
    let prefix = format!(".{name}.");
    let mut builder = tempfile::Builder::new();
    builder.prefix(&prefix).suffix(".tmp");
    // A temporary file is private (0600); the data files are for everyone to read.
    #[cfg(unix)]
    builder.permissions(std::os::unix::fs::PermissionsExt::from_mode(0o644));
    builder
        .tempfile_in(dir)
        .with_context(|| format!("creating a temporary file in {}", dir.display()))
}

pub fn atomic(
    dir: &Path,
    name: &str,
    write: impl FnOnce(&mut BufWriter<tempfile::NamedTempFile>) -> std::io::Result<()>,
) -> Result<()> {
    let mut file = Streamed::create(dir, name)?;
    write(&mut file.writer).with_context(|| format!("writing {}", file.target.display()))?;
    file.persist()
}
