//! `formation-error`: E (%) against iteration on a log axis, with the threshold, the phases,
//! the faults and the re-formations.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::DrawResult;
use super::style::{FAULT, REFORM, THRESHOLD, draw_legend, title};
use crate::rundata::{EventKind, RunData};

/// `formation-error`: E (%) on a log axis against iteration, with the threshold, the start of
/// flight, each fault and each re-formation.
pub fn formation_error<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    data: &RunData,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    const FLOOR: f64 = 1e-3;
    // Rows are iterations, or every K-th of a run recorded with `--record-every K`.
    let x = |t: usize| data.iterations[t] as f64;
    let series: Vec<(f64, f64)> = (0..data.rows())
        .map(|t| (x(t), data.formation_error_pct(t).max(FLOOR)))
        .collect();
    let top = series.iter().map(|p| p.1).fold(10.0, f64::max) * 2.0;
    let last = (data.last_iteration_recorded() as f64).max(1.0);
    let mut chart = ChartBuilder::on(root)
        .caption(title(data, "swarm formation error E"), ("sans-serif", 22))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..last, (FLOOR..top).log_scale())?;
    chart
        .configure_mesh()
        .light_line_style(BLACK.mix(0.05))
        .x_desc("iteration")
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_desc("E (%), log scale")
        .y_label_formatter(&|v| {
            if *v >= 1.0 {
                format!("{v:.0}")
            } else {
                format!("{v}")
            }
        })
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .draw()?;
    let threshold = 100.0 * data.scenario.params.error_threshold;
    if let Some(start) = data.flight_start() {
        let x = x(start);
        chart
            .draw_series(DashedLineSeries::new(
                vec![(x, FLOOR), (x, top)],
                6,
                4,
                BLACK.mix(0.6).stroke_width(2),
            ))?
            .label("gathering | flight")
            .legend(|(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], BLACK.mix(0.6).stroke_width(2))
            });
    }
    let mut first_fault = true;
    for e in data.events.iter().filter(|e| e.kind == EventKind::Fault) {
        let x = e.iteration as f64;
        let s = chart.draw_series(LineSeries::new(
            vec![(x, FLOOR), (x, top)],
            FAULT.mix(0.7).stroke_width(2),
        ))?;
        if first_fault {
            s.label("fault").legend(|(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], FAULT.stroke_width(2))
            });
            first_fault = false;
        }
        let who = e
            .uav
            .map(|u| format!("UAV {u} {}", e.detail))
            .unwrap_or_default();
        chart.draw_series(std::iter::once(Text::new(
            who,
            (x + 3.0, top / 3.0),
            ("sans-serif", 13).into_font().color(&FAULT),
        )))?;
    }
    let mut first_reform = true;
    for f in data.formations.iter().skip(1) {
        let x = f.from as f64;
        let s = chart.draw_series(DashedLineSeries::new(
            vec![(x, FLOOR), (x, top)],
            3,
            3,
            REFORM.stroke_width(2),
        ))?;
        if first_reform {
            s.label("re-formation").legend(|(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], REFORM.stroke_width(2))
            });
            first_reform = false;
        }
    }
    chart
        .draw_series(DashedLineSeries::new(
            vec![(0.0, threshold), (last, threshold)],
            10,
            5,
            THRESHOLD.stroke_width(2),
        ))?
        .label(format!("{threshold} % threshold"))
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], THRESHOLD.stroke_width(2)));
    chart
        .draw_series(LineSeries::new(
            series,
            RGBColor(31, 119, 180).stroke_width(2),
        ))?
        .label("E")
        .legend(|(x, y)| {
            PathElement::new(
                vec![(x, y), (x + 20, y)],
                RGBColor(31, 119, 180).stroke_width(3),
            )
        });
    draw_legend(&mut chart, SeriesLabelPosition::UpperRight, 15)?;
    Ok(())
}
