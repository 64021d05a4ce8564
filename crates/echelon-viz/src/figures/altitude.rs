//! `altitude`: every member's z through gathering, converging on z*.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::DrawResult;
use super::style::{draw_legend, member_colour, member_label, title};
use crate::rundata::RunData;

/// `altitude`: each member's z against iteration through gathering and a little of the flight,
/// with z* dashed.
pub fn altitude<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, data: &RunData) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let z_star = data.scenario.params.altitude;
    // Gathering and a little of the flight after it.
    let end = data
        .flight_start()
        .map_or(data.rows(), |s| (s + s / 3 + 10).min(data.rows()));
    let (mut lo, mut hi) = (z_star, z_star);
    for row in &data.positions[..end] {
        for p in row {
            lo = lo.min(p.z);
            hi = hi.max(p.z);
        }
    }
    let pad = 0.08 * (hi - lo).max(1.0);
    // Rows are iterations, or every K-th of a run recorded with `--record-every K`.
    let x = |t: usize| data.iterations[t] as f64;
    let right = x(end.min(data.rows()).saturating_sub(1)).max(1.0);
    let mut chart = ChartBuilder::on(root)
        .caption(
            title(data, "altitude consensus (Eqs. 5-7)"),
            ("sans-serif", 22),
        )
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..right, (lo - pad)..(hi + pad))?;
    chart
        .configure_mesh()
        .light_line_style(BLACK.mix(0.05))
        .x_desc("iteration")
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_desc("z (map units)")
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .draw()?;
    chart
        .draw_series(DashedLineSeries::new(
            vec![(0.0, z_star), (right, z_star)],
            8,
            6,
            BLACK.stroke_width(2),
        ))?
        .label(format!("z* = {z_star}"))
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
    if let Some(start) = data.flight_start() {
        let x = x(start);
        chart.draw_series(LineSeries::new(
            vec![(x, lo - pad), (x, hi + pad)],
            BLACK.mix(0.4),
        ))?;
        chart.draw_series(std::iter::once(Text::new(
            "flight starts",
            (x + 1.0, lo),
            ("sans-serif", 14),
        )))?;
    }
    for i in 0..data.count {
        let colour = member_colour(i);
        chart
            .draw_series(LineSeries::new(
                (0..end).map(|t| (x(t), data.positions[t][i].z)),
                colour.stroke_width(2),
            ))?
            .label(member_label(data, i))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(3))
            });
    }
    draw_legend(&mut chart, SeriesLabelPosition::LowerRight, 15)?;
    Ok(())
}
