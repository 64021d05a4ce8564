//! The run's files (SPEC 6, plus `scenario.toml`, the scenario's text, for the figures),
//! written atomically through [`echelon::output::write_atomic`]: a reader never sees half a
//! file and a failed run leaves the previous files whole.

use std::io;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use echelon::Run;
use echelon::output::{AtomicFile, write_atomic, write_run_files};

/// The files of a run whose trajectory was streamed (see [`streamed`]), into `dir` (created if
/// need be), an earlier run's left there removed (see [`echelon::output::write_run_files`];
/// `--plot` draws the figures anew).
pub fn write_run_except_trajectory(run: &Run, dir: &Path) -> Result<()> {
    Ok(write_run_files(run, dir, false)?)
}

/// A file of `dir` (created if need be) written bit by bit while a run goes on, put in place
/// only by [`AtomicFile::persist`]: a run that fails or is killed leaves the previous file whole.
pub fn streamed(dir: &Path, name: &str) -> Result<AtomicFile> {
    create_dir(dir)?;
    Ok(AtomicFile::create(&dir.join(name))?)
}

/// The file `name` of `dir` (created if need be), written whole by `write` or not at all.
pub fn atomic(
    dir: &Path,
    name: &str,
    write: impl FnOnce(&mut AtomicFile) -> io::Result<()>,
) -> Result<()> {
    create_dir(dir)?;
    Ok(write_atomic(&dir.join(name), write)?)
}

/// Removes `dir/name`, an earlier run's file this run does not write, if it is there.
pub fn remove_stale(dir: &Path, name: &str) -> Result<()> {
    Ok(echelon::output::remove_stale(dir, name)?)
}

/// `runs/<label>`, the default directory of a command's files. The label comes from the
/// scenario's name, which is free text: a path separator or a leading dot in it (`../../x`)
/// would put the files outside `runs/`, so those become `_`.
pub fn default_dir(label: String) -> PathBuf {
    let mut safe: String = (label.chars())
        .map(|c| match c {
            '/' | '\\' => '_',
            c if c.is_control() => '_',
            c => c,
        })
        .collect();
    if safe.starts_with('.') || safe.is_empty() {
        safe.insert(0, '_');
    }
    PathBuf::from("runs").join(safe)
}

fn create_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A scenario named `../../x` wrote its files two levels above `runs/`.
    #[test]
    fn a_default_directory_stays_inside_runs() {
        assert_eq!(
            default_dir("paper-5uav-vlt-seed7".into()),
            Path::new("runs/paper-5uav-vlt-seed7")
        );
        for name in ["../../x-vlt-seed7", "/tmp/abs-sweep", "a\\b", ".hidden", ""] {
            let d = default_dir(name.into());
            let parts: Vec<_> = d.components().collect();
            assert_eq!(parts.len(), 2, "{name:?} gave {}", d.display());
            assert_eq!(parts[0].as_os_str(), "runs");
            assert!(
                !parts[1].as_os_str().to_string_lossy().starts_with('.'),
                "{name:?}"
            );
        }
    }
}
