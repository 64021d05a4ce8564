//! Which scenario a command flies: a file or a built-in, with the command line's overrides;
//! `echelon scenarios` and `echelon validate`.

use std::path::Path;
use std::process::ExitCode;
use std::sync::OnceLock;

use anyhow::{Context, Result, bail};
use echelon::builtin::{BUILTINS, LARGE_BUILTINS, builtin};
use echelon::vehicle::Vehicle;
use echelon::{Algorithm, Scenario};

/// The command line's `--vehicle`, for every scenario the command flies.
pub static VEHICLE: OnceLock<Option<String>> = OnceLock::new();

/// A file path, or else a built-in's name (with `--vehicle` applied), each key it sets that
/// does nothing for its swarm said on stderr (see [`Scenario::idle_keys`]).
pub fn load(name: &str) -> Result<Scenario> {
    let s = load_quietly(name)?;
    for idle in s.idle_keys() {
        eprintln!("warning: {idle} (the key does nothing here)");
    }
    Ok(s)
}

fn load_quietly(name: &str) -> Result<Scenario> {
    let path = Path::new(name);
    let s = if path.exists() {
        // With --vehicle, the file is validated with its table appended, once: a file that
        // needs a vehicle (a motor loss, wind) is valid only so.
        if let Some(Some(spec)) = VEHICLE.get() {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("{}: cannot read", path.display()))?;
            return appended(&text, &path.display().to_string(), spec);
        }
        Scenario::load(path)?
    } else {
        match builtin(name) {
            Some(s) => s?,
            None => bail!("{name}: no such file or built-in scenario (see `echelon scenarios`)"),
        }
    };
    with_vehicle(s)
}

/// `--vehicle MODEL[:AIRFRAME]`: the scenario as if its file ended with that `[vehicle]` table,
/// validated whole (so `[environment]` and the faults are checked against the model), and
/// written so into the run's `scenario.toml`.
pub fn with_vehicle(s: Scenario) -> Result<Scenario> {
    let Some(Some(spec)) = VEHICLE.get() else {
        return Ok(s);
    };
    appended(&s.source, &s.origin, spec)
}

/// The scenario `source` (from `origin`) with `--vehicle spec`'s table appended.
fn appended(source: &str, origin: &str, spec: &str) -> Result<Scenario> {
    if source
        .lines()
        .any(|l| l.trim_start().starts_with("[vehicle]"))
    {
        bail!(
            "{origin}: --vehicle: the scenario has a [vehicle] table of its own; edit it instead"
        );
    }
    let text = format!("{source}\n[vehicle]\n{}", vehicle_keys(spec));
    let mut v = Scenario::from_toml_str(&text, &format!("{origin} with --vehicle {spec}"))?;
    v.origin = origin.to_string();
    Ok(v)
}

/// `--vehicle`'s vehicle alone, for a scenario built in code (whose text is not the swarm);
/// `None` without `--vehicle`.
pub fn vehicle_alone(dt: f64) -> Result<Option<Vehicle>> {
    let Some(Some(spec)) = VEHICLE.get() else {
        return Ok(None);
    };
    let file = format!("--vehicle {spec}");
    Ok(Some(echelon::scenario::vehicle_table(
        &vehicle_keys(spec),
        dt,
        &file,
    )?))
}

/// `MODEL[:AIRFRAME]` as the keys of a `[vehicle]` table.
fn vehicle_keys(spec: &str) -> String {
    match spec.split_once(':') {
        Some((m, a)) => format!("model = {m:?}\nairframe = {a:?}\n"),
        None => format!("model = {spec:?}\n"),
    }
}

/// An error naming `flag` if `algorithms` lists one twice (its runs would share a directory
/// and a summary).
pub fn distinct(algorithms: &[Algorithm], flag: &str) -> Result<()> {
    match (1..algorithms.len()).find(|&k| algorithms[..k].contains(&algorithms[k])) {
        Some(k) => bail!("{flag}: {} is listed twice", algorithms[k]),
        None => Ok(()),
    }
}

/// The command line's `--algorithm` and `--seed` over the scenario's own.
pub fn configure(
    mut s: Scenario,
    algorithm: Option<Algorithm>,
    seed: Option<u64>,
) -> Result<Scenario> {
    if let Some(a) = algorithm {
        s = s
            .with_algorithm(a)
            .with_context(|| format!("--algorithm {a}"))?;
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
    // A file or a built-in's name, `--vehicle` applied, as the commands that fly it take it.
    let s = match file.to_str() {
        Some(name) => load(name)?,
        None => with_vehicle(Scenario::load(file)?)?,
    };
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
