//! Which scenario a command flies: a file or a built-in, with the command line's overrides;
//! `echelon scenarios` and `echelon validate`.

use std::path::Path;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use echelon::builtin::{BUILTINS, LARGE_BUILTINS, builtin};
use echelon::{Algorithm, Scenario};

/// A file path, or else a built-in's name.
pub fn load(name: &str) -> Result<Scenario> {
    let path = Path::new(name);
    if path.exists() {
        return Ok(Scenario::load(path)?);
    }
    match builtin(name) {
        Some(s) => Ok(s?),
        None => bail!("{name}: no such file or built-in scenario (see `echelon scenarios`)"),
    }
}

/// The command line's `--algorithm` and `--seed` over the scenario's own.
pub fn configure(
    mut s: Scenario,
    algorithm: Option<Algorithm>,
    seed: Option<u64>,
) -> Result<Scenario> {
    if let Some(a) = algorithm {
        s.algorithm = a;
    }
    if let Some(seed) = seed {
        s = s.with_seed(seed).context("with the seed given")?;
    }
    Ok(s)
}

/// `echelon scenarios`: the built-ins, one a line with what each is for.
pub fn list() -> Result<ExitCode> {
    for (name, about, _) in BUILTINS.iter().chain(LARGE_BUILTINS) {
        println!("{name:<18} {about}");
    }
    Ok(ExitCode::SUCCESS)
}

/// `echelon validate`: reads a scenario file and says what it holds, without flying it.
pub fn validate(file: &Path) -> Result<ExitCode> {
    let s = Scenario::load(file)?;
    println!(
        "{}: ok ({}, {} UAVs, {} obstacles, {} fault entries)",
        file.display(),
        s.algorithm,
        s.count,
        s.obstacles.len(),
        s.faults.len()
    );
    Ok(ExitCode::SUCCESS)
}
