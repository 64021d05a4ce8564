//! `echelon ablate`: named variants of one scenario flown on the same seeds, side by side.
//!
//! A variant is a set of scenario keys (`params.potential = "paper"`), set on the scenario's
//! own text and validated whole, exactly as if the file said so. The built-in variants are
//! echelon's readings of the paper, each undone alone, and the paper as printed as far as it is
//! well-posed; `--variant "NAME: key = value; key = value"` adds a user's own. Writes
//! `ablate.csv` (a row per variant) and `runs.csv` (a row per run, from which every figure of
//! the table recomputes) into the output directory. Gathering iterations are over every run,
//! flight iterations and flight / lower bound over the runs that arrived, max E (outside
//! recovery) over the runs that reached flight; quantiles are nearest-rank, medians the lower
//! median.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use echelon::sweep::{RunRow, quantile};
use echelon::{Algorithm, Mission, Scenario};
use rayon::prelude::*;

use crate::files;
use crate::report::lower_median;
use crate::scenario::{configure, load};

/// A built-in variant: its name, what it undoes, its keys (dotted path, TOML value).
pub type Builtin = (
    &'static str,
    &'static str,
    &'static [(&'static str, &'static str)],
);

/// The built-in variants.
pub const VARIANTS: &[Builtin] = &[
    ("default", "echelon's reading", &[]),
    (
        "paper-potential",
        "the literal pull and push of Eqs. 13 and 15",
        &[("params.potential", "\"paper\"")],
    ),
    (
        "no-feedforward",
        "members do not add the leader's step to their own",
        &[("params.feedforward", "false")],
    ),
    (
        "fixed-step",
        "the fixed λ instead of Eq. 24's adaptive step",
        &[("params.adaptive_step", "false")],
    ),
    (
        "per-term",
        "each pull term saturated at λ_i, then the mean (SPEC 4.3's first reading)",
        &[("params.pull", "\"per_term\"")],
    ),
    (
        "unit-sum",
        "Eq. 17 as printed: the sum of unit pull steps",
        &[("params.pull", "\"unit_sum\"")],
    ),
    (
        "switch",
        "the paper's either-pull-or-push switch at ε_r",
        &[("params.pull_push", "\"switch\"")],
    ),
    (
        "push-xy",
        "the push in x-y only (Eq. 14)",
        &[("params.push_3d", "false")],
    ),
    (
        "straight",
        "no planner: the leader steers the straight line",
        &[("tracking.planner", "\"straight\"")],
    ),
    (
        "printed",
        "the paper as printed, as far as it is well-posed: the literal potential, no \
         feed-forward, Eq. 17's sum of unit steps, the pull-or-push switch, the push in x-y, \
         no planner",
        &[
            ("params.potential", "\"paper\""),
            ("params.feedforward", "false"),
            ("params.pull", "\"unit_sum\""),
            ("params.pull_push", "\"switch\""),
            ("params.push_3d", "false"),
            ("tracking.planner", "\"straight\""),
        ],
    ),
];

/// A variant: its name and its keys, each a dotted path and a TOML value.
#[derive(Clone, Debug, PartialEq)]
pub struct Variant {
    pub name: String,
    pub keys: Vec<(String, String)>,
}

/// `NAME: key = value; key = value`.
pub fn parse_variant(spec: &str) -> Result<Variant> {
    let Some((name, keys)) = spec.split_once(':') else {
        bail!("--variant {spec:?}: expected \"NAME: key = value; key = value\"");
    };
    let keys = keys
        .split(';')
        .filter(|k| !k.trim().is_empty())
        .map(|k| match k.split_once('=') {
            Some((key, value)) => Ok((key.trim().to_string(), value.trim().to_string())),
            None => bail!("--variant {spec:?}: {k:?} is not key = value"),
        })
        .collect::<Result<_>>()?;
    // A name is a row of ablate.csv and runs.csv: one field, unquoted.
    let name = name.trim();
    if name.is_empty() || name.contains([',', '"', '\n', '\r']) {
        bail!("--variant {spec:?}: a name must be non-empty, without commas or quotes");
    }
    Ok(Variant {
        name: name.to_string(),
        keys,
    })
}

/// The variants named (built-ins) and given (`--variant`), in that order.
pub fn variants(named: &[String], given: &[String]) -> Result<Vec<Variant>> {
    let mut out = Vec::new();
    for n in named {
        let Some((name, _, keys)) = VARIANTS.iter().find(|(v, _, _)| v == n) else {
            let known: Vec<_> = VARIANTS.iter().map(|v| v.0).collect();
            bail!(
                "--variants: unknown variant {n:?}, expected {}",
                known.join(", ")
            );
        };
        out.push(Variant {
            name: name.to_string(),
            keys: keys
                .iter()
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect(),
        });
    }
    for g in given {
        out.push(parse_variant(g)?);
    }
    if out.is_empty() {
        bail!("no variants to fly");
    }
    // Two rows of one name could not be told apart.
    for (k, v) in out.iter().enumerate() {
        if out[..k].iter().any(|u| u.name == v.name) {
            bail!("variant {:?} is given twice: names must differ", v.name);
        }
    }
    Ok(out)
}

/// The scenario with the variant's keys set on its text, validated whole.
pub fn apply(base: &Scenario, v: &Variant) -> Result<Scenario> {
    let mut table: toml::Table = toml::from_str(&base.source)
        .with_context(|| format!("{}: re-reading the scenario's text", base.origin))?;
    for (key, value) in &v.keys {
        let parsed: toml::Table = toml::from_str(&format!("v = {value}"))
            .with_context(|| format!("variant {}: {key} = {value} is not a TOML value", v.name))?;
        let mut path: Vec<&str> = key.split('.').collect();
        let leaf = path.pop().expect("split yields one at least");
        let mut at = &mut table;
        for part in path {
            at = at
                .entry(part)
                .or_insert_with(|| toml::Value::Table(toml::Table::new()))
                .as_table_mut()
                .with_context(|| format!("variant {}: {key}: {part} is not a table", v.name))?;
        }
        at.insert(leaf.to_string(), parsed["v"].clone());
    }
    let text = toml::to_string(&table)?;
    let origin = format!("{} (variant {})", base.origin, v.name);
    Ok(Scenario::from_toml_str(&text, &origin)?)
}

/// One run's figures, as `runs.csv` has them: a sweep's row, the flight over its lower bound
/// and the terms that hit the paper potential's singularity.
struct Flown {
    row: RunRow,
    ratio: f64,
    singular: u64,
}

/// The table of `variants` over seeds `0..seeds`.
pub fn command(
    scenario: &str,
    algorithm: Option<Algorithm>,
    seeds: u64,
    variants: &[Variant],
    out: Option<PathBuf>,
) -> Result<ExitCode> {
    if seeds == 0 {
        bail!("--seeds: at least one");
    }
    let base = load(scenario)?;
    let out = out.unwrap_or_else(|| crate::files::default_dir(format!("{}-ablate", base.name)));
    let flown: Vec<Scenario> = variants
        .iter()
        .map(|v| apply(&base, v))
        .collect::<Result<_>>()?;
    let jobs: Vec<(usize, u64)> = (0..variants.len())
        .flat_map(|v| (0..seeds).map(move |s| (v, s)))
        .collect();
    let runs: Vec<Flown> = jobs
        .par_iter()
        .map(|&(v, seed)| {
            let s = configure(flown[v].clone(), algorithm, Some(seed))?;
            let a = s.algorithm;
            let run = Mission::new(s)?.without_frames().run();
            Ok(Flown {
                row: RunRow::of(seed, a, seed, &run),
                ratio: run.flight_ratio(),
                singular: run.singular,
            })
        })
        .collect::<Result<_>>()?;
    let mut per_run = String::from(
        "variant,seed,success,gathering,flight,flight_ratio,max_error_pct,min_separation,\
         collisions,singular,reason\n",
    );
    for (
        &(v, seed),
        Flown {
            row: r,
            ratio,
            singular,
        },
    ) in jobs.iter().zip(&runs)
    {
        let _ = writeln!(
            per_run,
            "{},{seed},{},{},{},{ratio},{},{},{},{singular},\"{}\"",
            variants[v].name,
            r.success,
            r.gathering,
            r.flight,
            r.max_error_pct.map_or(String::new(), |e| e.to_string()),
            // As sweep's runs.csv has it: empty with no pair to measure (one member).
            r.min_separation.map_or(String::new(), |d| d.to_string()),
            r.collisions,
            r.reason.replace('"', "\"\"")
        );
    }
    let mut csv = String::from(
        "variant,runs,arrived,gathering_p50,gathering_p95,flight_p50,flight_p95,ratio_p50,\
         max_error_p50,max_error_max,min_separation,collisions,singular\n",
    );
    let mut table = format!(
        "{} ({}), {seeds} seeds from 0\n{:<18} {:>8} {:>13} {:>13} {:>7} {:>15} {:>8} {:>5} {:>9}\n",
        base.name,
        algorithm.unwrap_or(base.algorithm),
        "variant",
        "arrived",
        "gather p50/95",
        "flight p50/95",
        "ratio",
        "max E p50/max",
        "min sep",
        "coll",
        "singular"
    );
    for (k, v) in variants.iter().enumerate() {
        let rows = &runs[k * seeds as usize..(k + 1) * seeds as usize];
        let arrived = rows.iter().filter(|r| r.row.success).count();
        let gathering: Vec<u64> = rows.iter().map(|r| r.row.gathering).collect();
        // Flight and its ratio over the runs that arrived; E over those that flew.
        let arrivals = || rows.iter().filter(|r| r.row.success);
        let flight: Vec<u64> = arrivals().map(|r| r.row.flight).collect();
        let ratio = lower_median(arrivals().map(|r| r.ratio));
        let flew = || rows.iter().filter(|r| r.row.flight > 0);
        let error_of = |r: &Flown| r.row.max_error_pct.unwrap_or(f64::NAN);
        let error = lower_median(flew().map(error_of));
        let error_max = flew().map(error_of).fold(f64::NAN, f64::max);
        let separation = rows
            .iter()
            .map(|r| r.row.min_separation.unwrap_or(f64::NAN))
            .fold(f64::NAN, f64::min);
        let collisions: u64 = rows.iter().map(|r| r.row.collisions).sum();
        let singular: u64 = rows.iter().map(|r| r.singular).sum();
        let q = |x: &[u64], p| quantile(x, p).map_or("-".into(), |v| v.to_string());
        let (g50, g95, f50, f95) = (
            q(&gathering, 0.5),
            q(&gathering, 0.95),
            q(&flight, 0.5),
            q(&flight, 0.95),
        );
        // Nothing to summarise (no arrival, no flight) is "-", as the quantiles have it.
        let cell = |v: f64| match v.is_nan() {
            true => "-".to_string(),
            false => v.to_string(),
        };
        let _ = writeln!(
            csv,
            "{},{seeds},{arrived},{g50},{g95},{f50},{f95},{},{},{},{},{collisions},{singular}",
            v.name,
            cell(ratio),
            cell(error),
            cell(error_max),
            cell(separation)
        );
        let fixed = |v: f64, digits: usize| match v.is_nan() {
            true => "-".to_string(),
            false => format!("{v:.digits$}"),
        };
        let _ = writeln!(
            table,
            "{:<18} {:>8} {:>13} {:>13} {:>7} {:>15} {:>8} {collisions:>5} {singular:>9}",
            v.name,
            format!("{arrived}/{seeds}"),
            format!("{g50}/{g95}"),
            format!("{f50}/{f95}"),
            fixed(ratio, 3),
            format!("{}/{} %", fixed(error, 2), fixed(error_max, 2)),
            fixed(separation, 3),
        );
    }
    files::atomic(&out, "ablate.csv", |w| w.write_all(csv.as_bytes()))?;
    files::atomic(&out, "runs.csv", |w| w.write_all(per_run.as_bytes()))?;
    print!("{table}");
    println!("files: {}", out.display());
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn base() -> Scenario {
        echelon::builtin::builtin("paper-5uav").unwrap().unwrap()
    }

    /// A name with a comma wrote a row of 14 fields under 13 columns, and two variants of one
    /// name two rows no one could tell apart.
    #[test]
    fn variant_names_are_single_fields_and_distinct() {
        for bad in [
            "a,b: params.lambda = 0.2",
            "\"q\": params.lambda = 0.2",
            ": params.lambda = 0.2",
        ] {
            assert!(parse_variant(bad).is_err(), "{bad}");
        }
        let twice = variants(
            &["default".into()],
            &["default: params.lambda = 0.2".into()],
        );
        assert!(twice.unwrap_err().to_string().contains("given twice"));
        assert!(variants(&["default".into(), "default".into()], &[]).is_err());
    }

    #[test]
    fn a_variant_sets_its_keys_on_the_scenario_and_is_validated_whole() {
        let v =
            parse_variant("mine: params.lambda = 0.2; tracking.planner = \"straight\"").unwrap();
        assert_eq!(v.name, "mine");
        let s = apply(&base(), &v).unwrap();
        assert_eq!(s.params.lambda, 0.2);
        assert_eq!(s.planner, echelon::planner::PlannerKind::Straight);
        assert_eq!(s.count, base().count, "the rest as the file says");
        let bad = parse_variant("bad: params.lambda = -1").unwrap();
        let e = apply(&base(), &bad).unwrap_err().to_string();
        assert!(
            e.contains("params.lambda") && e.contains("variant bad"),
            "{e}"
        );
        let unknown = parse_variant("typo: params.lamda = 0.2").unwrap();
        assert!(
            apply(&base(), &unknown)
                .unwrap_err()
                .to_string()
                .contains("lamda")
        );
        assert!(parse_variant("no colon").is_err());
        assert!(variants(&["nope".into()], &[]).is_err());
    }

    #[test]
    fn every_built_in_variant_applies_to_every_built_in() {
        let all: Vec<String> = VARIANTS.iter().map(|v| v.0.to_string()).collect();
        for (name, _, _) in echelon::builtin::BUILTINS {
            let s = echelon::builtin::builtin(name).unwrap().unwrap();
            for v in variants(&all, &[]).unwrap() {
                apply(&s, &v).unwrap_or_else(|e| panic!("{name} {}: {e}", v.name));
            }
        }
    }
}
