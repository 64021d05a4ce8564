//! Sharded sweeps, for batch schedulers (Slurm job arrays, Kubernetes Jobs): `echelon sweep
//! --shard I/N` flies the run indices ≡ I mod N and writes their `runs.csv` lines with
//! `shard.json` (the plan, and each run's recoveries, which the summary needs);
//! `echelon sweep-merge` checks that the shards are one sweep's, complete, and writes its
//! `runs.csv` and `summary.json`, byte for byte those of the unsharded sweep.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use echelon::Algorithm;
use echelon::sweep::{HEADER, Plan, RunRow, Vary, summary};
use serde::{Deserialize, Serialize};
use serde_json::json;

use crate::files::atomic;

/// `shard.json`, key for key.
#[derive(Serialize, Deserialize)]
struct ShardFile {
    scenario: String,
    /// What was flown, as a fingerprint of the scenario's text (its vehicle included) and seed:
    /// two files of one name are two sweeps. Absent in shards written before it was kept.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    flown: Option<String>,
    runs: u64,
    algorithms: Vec<String>,
    vary: VaryFile,
    shard: ShardNumber,
    interrupted: bool,
    /// Each row's recoveries: (run, algorithm, iterations).
    recovery: Vec<(u64, String, Vec<u64>)>,
}

#[derive(Serialize, Deserialize)]
struct VaryFile {
    faults: bool,
    obstacles: bool,
}

#[derive(Serialize, Deserialize)]
struct ShardNumber {
    index: u64,
    of: u64,
}

/// Writes shard `shard` = (I, N) of the sweep `plan`: its rows as `runs.csv`, and
/// `shard.json`.
pub fn write_shard(
    out: &Path,
    plan: &Plan,
    flown: &echelon::Scenario,
    shard: (u64, u64),
    rows: &[RunRow],
    interrupted: bool,
) -> Result<()> {
    let file = ShardFile {
        scenario: plan.scenario.clone(),
        flown: Some(fingerprint(flown)),
        runs: plan.runs,
        algorithms: plan.algorithms.iter().map(|a| a.to_string()).collect(),
        vary: VaryFile {
            faults: plan.vary.faults,
            obstacles: plan.vary.obstacles,
        },
        shard: ShardNumber {
            index: shard.0,
            of: shard.1,
        },
        interrupted,
        recovery: rows
            .iter()
            .map(|r| (r.run, r.algorithm.to_string(), r.recovery.clone()))
            .collect(),
    };
    atomic(out, "shard.json", |w| {
        serde_json::to_writer_pretty(&mut *w, &file)?;
        std::io::Write::write_all(w, b"\n")
    })
}

/// FNV-1a (64 bits) of the scenario's seed and text: stable across builds and machines.
fn fingerprint(s: &echelon::Scenario) -> String {
    let text = format!("{}\n{}", s.seed, s.source);
    let hash = (text.bytes()).fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
    });
    format!("{hash:016x}")
}

/// One shard as read back: its plan, its shard numbers, and its rows (line and row).
struct Shard {
    plan: Plan,
    flown: Option<String>,
    index: u64,
    of: u64,
    interrupted: bool,
    rows: Vec<(String, RunRow)>,
}

fn read_shard(dir: &Path) -> Result<Shard> {
    let name = |f: &str| dir.join(f);
    let text = std::fs::read_to_string(name("shard.json"))
        .with_context(|| format!("{}: not a shard's directory", name("shard.json").display()))?;
    let file: ShardFile = serde_json::from_str(&text)
        .with_context(|| format!("{}: not a shard.json", name("shard.json").display()))?;
    let algorithms = (file.algorithms.iter())
        .map(|a| a.parse::<Algorithm>())
        .collect::<Result<Vec<_>, String>>()
        .map_err(|e| anyhow::anyhow!("{}: algorithms: {e}", name("shard.json").display()))?;
    let flown = file.flown;
    let plan = Plan {
        scenario: file.scenario,
        runs: file.runs,
        algorithms,
        vary: Vary {
            faults: file.vary.faults,
            obstacles: file.vary.obstacles,
        },
    };
    let mut recovery: HashMap<(u64, String), Vec<u64>> = (file.recovery.into_iter())
        .map(|(run, a, values)| ((run, a), values))
        .collect();
    let csv = std::fs::read_to_string(name("runs.csv"))
        .with_context(|| format!("reading {}", name("runs.csv").display()))?;
    let mut lines = csv.lines();
    if lines.next() != Some(HEADER) {
        bail!(
            "{}: line 1: not runs.csv's header",
            name("runs.csv").display()
        );
    }
    let mut rows = Vec::new();
    for (k, line) in lines.enumerate() {
        let at = || format!("{}: line {}", name("runs.csv").display(), k + 2);
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != 12 {
            bail!("{}: {} fields, expected 12", at(), f.len());
        }
        let num = |i: usize| f[i].parse::<u64>().with_context(at);
        let run = num(0)?;
        let algorithm: Algorithm = f[1]
            .parse()
            .map_err(|e: String| anyhow::anyhow!("{}: {e}", at()))?;
        let row = RunRow {
            run,
            algorithm,
            seed: num(2)?,
            faults: f[3].to_string(),
            success: f[4].parse().with_context(at)?,
            reason: f[5].to_string(),
            gathering: num(6)?,
            flight: num(7)?,
            collisions: num(8)?,
            min_separation: None,
            max_error_pct: match f[10] {
                "" => None,
                v => Some(v.parse().with_context(at)?),
            },
            recovery: recovery.remove(&(run, f[1].to_string())).ok_or_else(|| {
                anyhow::anyhow!(
                    "{}: run {run} {} has no recoveries in shard.json",
                    at(),
                    f[1]
                )
            })?,
        };
        rows.push((line.to_string(), row));
    }
    Ok(Shard {
        plan,
        flown,
        index: file.shard.index,
        of: file.shard.of,
        interrupted: file.interrupted,
        rows,
    })
}

/// `echelon sweep-merge DIR... --out OUT`.
pub fn command(dirs: &[PathBuf], out: Option<PathBuf>) -> Result<ExitCode> {
    let shards = dirs
        .iter()
        .map(|d| read_shard(d))
        .collect::<Result<Vec<_>>>()?;
    let Some(first) = shards.first() else {
        bail!("sweep-merge: no shard directories given");
    };
    let n = first.of;
    let mut seen = vec![false; n as usize];
    for (s, dir) in shards.iter().zip(dirs) {
        if s.plan != first.plan || s.of != n || s.flown != first.flown {
            bail!(
                "{}: not a shard of the same sweep as {}",
                dir.display(),
                dirs[0].display()
            );
        }
        if s.index >= n || std::mem::replace(&mut seen[s.index as usize], true) {
            bail!(
                "{}: shard {}/{n} given twice or out of range",
                dir.display(),
                s.index
            );
        }
    }
    if let Some(missing) = seen.iter().position(|s| !s) {
        bail!("sweep-merge: shard {missing}/{n} is missing");
    }
    let plan = first.plan.clone();
    let order = |a: Algorithm| plan.algorithms.iter().position(|&b| b == a).unwrap_or(0);
    let interrupted = shards.iter().any(|s| s.interrupted);
    let mut rows: Vec<(String, RunRow)> = shards.into_iter().flat_map(|s| s.rows).collect();
    rows.sort_by_key(|(_, r)| (r.run, order(r.algorithm)));
    let out = out.unwrap_or_else(|| crate::files::default_dir(format!("{}-sweep", plan.scenario)));
    atomic(&out, "runs.csv", |w| {
        use std::io::Write;
        writeln!(w, "{HEADER}")?;
        rows.iter().try_for_each(|(line, _)| writeln!(w, "{line}"))
    })?;
    let rows: Vec<RunRow> = rows.into_iter().map(|(_, r)| r).collect();
    let (mut summary, table) = summary(&plan, &rows);
    if interrupted {
        summary["interrupted"] = json!(true);
    }
    atomic(&out, "summary.json", |w| {
        serde_json::to_writer_pretty(&mut *w, &summary)?;
        std::io::Write::write_all(w, b"\n")
    })?;
    print!("{table}");
    println!(
        "{} runs from {n} shards; files in {}",
        rows.len(),
        out.display()
    );
    Ok(ExitCode::SUCCESS)
}
