//! `formation-scale`: a swarm of more than 64 members over the run, from `formation.csv`. Above,
//! φ / ε_r at the 50th and 95th percentiles and at its maximum (E), and the 95th percentile
//! among members away from obstacles, on a log axis with the threshold; below, the fraction of
//! members in formation, of all and of those away from obstacles.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::DrawResult;
use super::style::{THRESHOLD, draw_legend, member_colour, title};
use crate::rundata::RunData;
use crate::scale::ScaleLine;

/// A curve: its label, the figure drawn, and the palette colour.
type Curve = (&'static str, fn(&ScaleLine) -> f64, usize);

/// The figure, if the run has `formation.csv`.
pub fn formation_scale<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    data: &RunData,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let Some(lines) = &data.scale else {
        return Ok(());
    };
    let (upper, lower) = root.split_vertically(root.dim_in_pixel().1 * 3 / 5);
    const FLOOR: f64 = 1e-3;
    let last = lines.len().saturating_sub(1).max(1) as f64;
    let start = data
        .flight_start()
        .map_or(0.0, |t| data.iterations[t] as f64);
    let series = |f: fn(&ScaleLine) -> f64| -> Vec<(f64, f64)> {
        (lines.iter().enumerate())
            .filter(|(_, l)| !f(l).is_nan())
            .map(|(t, l)| (t as f64, f(l).max(FLOOR)))
            .collect()
    };
    let top = lines.iter().map(|l| l.phi_max_pct).fold(10.0, f64::max) * 2.0;
    let mut chart = ChartBuilder::on(&upper)
        .caption(title(data, "φ across the swarm"), ("sans-serif", 22))
        .margin(15)
        .x_label_area_size(35)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..last, (FLOOR..top).log_scale())?;
    chart
        .configure_mesh()
        .light_line_style(BLACK.mix(0.05))
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_desc("φ / ε_r (%), log scale")
        .y_label_formatter(&|v| format!("{v}"))
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .draw()?;
    let threshold = 100.0 * data.scenario.params.error_threshold;
    chart
        .draw_series(DashedLineSeries::new(
            vec![(0.0, threshold), (last, threshold)],
            10,
            5,
            THRESHOLD.stroke_width(2),
        ))?
        .label(format!("{threshold} % threshold"))
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], THRESHOLD.stroke_width(2)));
    chart.draw_series(DashedLineSeries::new(
        vec![(start, FLOOR), (start, top)],
        6,
        4,
        BLACK.mix(0.6).stroke_width(2),
    ))?;
    let curves: [Curve; 4] = [
        ("median", |l| l.phi_p50_pct, 2),
        ("95th percentile", |l| l.phi_p95_pct, 0),
        (
            "95th percentile, away from obstacles",
            |l| l.away_phi_p95_pct,
            4,
        ),
        ("maximum (E)", |l| l.phi_max_pct, 3),
    ];
    for (label, f, colour) in curves {
        let c = member_colour(colour);
        chart
            .draw_series(LineSeries::new(series(f), c.stroke_width(2)))?
            .label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(3)));
    }
    draw_legend(&mut chart, SeriesLabelPosition::UpperRight, 14)?;

    let mut chart = ChartBuilder::on(&lower)
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..last, 0.0..100.0)?;
    chart
        .configure_mesh()
        .light_line_style(BLACK.mix(0.05))
        .x_desc("iteration (dashed: gathering | flight)")
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_desc("members in formation (%)")
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .draw()?;
    chart.draw_series(DashedLineSeries::new(
        vec![(start, 0.0), (start, 100.0)],
        6,
        4,
        BLACK.mix(0.6).stroke_width(2),
    ))?;
    let fractions: [Curve; 2] = [
        ("all members", |l| l.in_formation, 0),
        ("away from obstacles", |l| l.away_in_formation, 4),
    ];
    for (label, f, colour) in fractions {
        let c = member_colour(colour);
        let points: Vec<(f64, f64)> = (lines.iter().enumerate())
            .filter(|(_, l)| !f(l).is_nan())
            .map(|(t, l)| (t as f64, 100.0 * f(l)))
            .collect();
        chart
            .draw_series(LineSeries::new(points, c.stroke_width(2)))?
            .label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(3)));
    }
    draw_legend(&mut chart, SeriesLabelPosition::LowerRight, 14)?;
    Ok(())
}
