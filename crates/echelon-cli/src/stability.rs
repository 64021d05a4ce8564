//! `echelon stability`: where CBVLT keeps the formation, over a grid of the step coefficient λ
//! and the controller's rate (1/dt). Each cell flies the scenario on `seeds` seeds with λ set,
//! ρ and `max_step` scaled with it (the scenario's ratios kept) and dt = 1/rate, and without its
//! faults: the map is of the controller, and a fault's recovery window, which can last the
//! whole flight at a high rate, would hide the very rows it is about. It reports the missions
//! that arrived and the median and largest of each flight's max formation error.
//! Writes `stability.csv` and the `stability` figure (PNG and SVG) into the output directory.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Result, bail};
use echelon::{Mission, Scenario};
use echelon_viz::figures::{self, Cell};
use rayon::prelude::*;

use crate::files;
use crate::report::lower_median;
use crate::scenario::load;

/// The scenario with λ, ρ and `max_step` scaled to `lambda` and dt = 1/`rate`.
fn at(base: &Scenario, lambda: f64, rate: f64, seed: u64) -> Result<Scenario> {
    let mut s = base.clone();
    s.faults.clear();
    let p = &mut s.params;
    let (rho, step) = (p.rho / p.lambda, p.max_step / p.lambda);
    p.lambda = lambda;
    p.rho = rho * lambda;
    p.max_step = step * lambda;
    p.dt = 1.0 / rate;
    Ok(s.with_seed(seed)?)
}

/// The grid's table, the CSV and the figure.
pub fn command(
    scenario: &str,
    lambdas: &[f64],
    rates: &[f64],
    seeds: u64,
    out: Option<PathBuf>,
) -> Result<ExitCode> {
    if let Some(v) = lambdas
        .iter()
        .chain(rates)
        .find(|v| !(v.is_finite() && **v > 0.0))
    {
        bail!("--lambda and --rate take positive numbers, got {v}");
    }
    if seeds == 0 {
        bail!("--seeds: at least one");
    }
    let base = load(scenario)?;
    // The grid's cells are set in code: refused where a scenario file would be.
    for &r in rates {
        let s = at(&base, lambdas[0], r, 0)?;
        if let Some(steps) = s.vehicle.too_many_inner_steps(s.params.dt) {
            bail!(
                "--rate {r}: dt = {} s is {steps:.3e} inner steps an iteration at \
                 vehicle.inner_rate = {} Hz, more than {:.0} (a scenario file refuses it: one \
                 step would run for minutes)",
                s.params.dt,
                s.vehicle.inner_rate,
                echelon::vehicle::MAX_INNER_STEPS
            );
        }
    }
    for &l in lambdas {
        let p = &at(&base, l, rates[0], 0)?.params;
        if let Some((key, step)) = p.step_past_sensing() {
            bail!(
                "--lambda {l}: {key} would be {step}, beyond the sensing range ε_r = {} \
                 (a scenario file refuses it: a member would move past what it senses)",
                p.epsilon_r
            );
        }
    }
    let out = out.unwrap_or_else(|| crate::files::default_dir(format!("{}-stability", base.name)));
    let jobs: Vec<(f64, f64, u64)> = lambdas
        .iter()
        .flat_map(|&l| {
            rates
                .iter()
                .flat_map(move |&r| (0..seeds).map(move |s| (l, r, s)))
        })
        .collect();
    let runs: Vec<(bool, Option<f64>)> = jobs
        .par_iter()
        .map(|&(l, r, seed)| {
            let run = Mission::new(at(&base, l, r, seed)?)?.without_frames().run();
            let m = &run.metrics;
            let flew = m.phases.flight.iterations > 0;
            Ok((m.success, m.formation_error.max_flight_pct.filter(|_| flew)))
        })
        .collect::<Result<_>>()?;
    let mut cells = Vec::new();
    let mut csv =
        String::from("lambda,rate_hz,leader_speed,seeds,arrived,median_error_pct,max_error_pct\n");
    let mut table = format!(
        "{:>8} {:>8} {:>8} {:>9} {:>10} {:>10}\n",
        "lambda", "rate Hz", "speed", "arrived", "median E", "max E"
    );
    for (chunk, (l, r)) in runs
        .chunks(seeds as usize)
        .zip(jobs.iter().step_by(seeds as usize).map(|j| (j.0, j.1)))
    {
        let arrived = chunk.iter().filter(|(ok, _)| *ok).count();
        let e = || chunk.iter().filter_map(|(_, e)| *e);
        let median = lower_median(e());
        let max = e().fold(f64::NAN, f64::max);
        let speed = l * r;
        // No run of the cell flew: no figure (an empty field, a dash), not NaN.
        let field = |v: f64| {
            if v.is_nan() {
                String::new()
            } else {
                v.to_string()
            }
        };
        let pct = |v: f64| match v.is_nan() {
            true => crate::report::shown(v, 2),
            false => format!("{v:.2}%"),
        };
        let (m, x) = (field(median), field(max));
        let _ = writeln!(csv, "{l},{r},{speed},{seeds},{arrived},{m},{x}");
        let _ = writeln!(
            table,
            "{l:>8} {r:>8} {speed:>8.2} {:>9} {:>10} {:>10}",
            format!("{arrived}/{seeds}"),
            pct(median),
            pct(max)
        );
        cells.push(Cell {
            lambda: l,
            rate: r,
            error_pct: median,
            arrived,
            runs: seeds as usize,
        });
    }
    files::atomic(&out, "stability.csv", |w| w.write_all(csv.as_bytes()))?;
    let threshold = 100.0 * base.params.error_threshold;
    let title = format!(
        "{} ({}, {}, no faults): median of the flights' max E",
        base.name,
        base.algorithm,
        base.vehicle.model.as_str()
    );
    let drawn = figures::render(
        &out,
        "stability",
        (1200, 900),
        |r| figures::stability(r, &cells, &title, threshold),
        |r| figures::stability(r, &cells, &title, threshold),
    )
    .map_err(|e| anyhow::anyhow!("drawing the stability figure: {e}"))?;
    print!("{table}");
    println!("files: {}", out.join("stability.csv").display());
    for f in drawn {
        println!("figure: {}", f.display());
    }
    Ok(ExitCode::SUCCESS)
}
