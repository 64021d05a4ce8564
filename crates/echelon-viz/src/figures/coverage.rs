//! `coverage`: a scan's grid from above, each free cell seen or missed, the obstacles' cells,
//! and the lanes the virtual leader flew over it.

use glam::DVec3;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::DrawResult;
use super::geometry::footprint;
use super::style::{
    FAULT, LEADER, OBSTACLE, OBSTACLE_FILL, TARGET, draw_legend, draw_map_mesh, title,
};
use crate::rundata::RunData;

/// `coverage` (a scan's runs only): the cells seen in the target's green, the free ones missed
/// in red, the area outline and the leader's path in flight.
pub fn coverage<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, data: &RunData) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let (Some(area), Some(cells)) = (data.task().0.scan.as_ref(), data.coverage()) else {
        return Ok(());
    };
    let (lo, hi) = area.bounds();
    let pad = 2.0 * area.footprint;
    let (free, seen) = cells.cells().fold((0, 0), |(f, s), (_, free, seen)| {
        (f + usize::from(free), s + usize::from(free && seen))
    });
    let reported = data.metrics["task"]["coverage"]["fraction"].as_f64();
    let what = format!(
        "coverage {:.2} % of {free} free cells ({:.2} % in the recorded rows)",
        100.0 * reported.unwrap_or(f64::NAN),
        100.0 * seen as f64 / free.max(1) as f64
    );
    let mut chart = ChartBuilder::on(root)
        .caption(title(data, &what), ("sans-serif", 20))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d((lo.x - pad)..(hi.x + pad), (lo.y - pad)..(hi.y + pad))?;
    draw_map_mesh(&mut chart)?;
    let h = cells.cell() / 2.0;
    let square = |c: glam::DVec2, colour: RGBAColor| {
        Rectangle::new([(c.x - h, c.y - h), (c.x + h, c.y + h)], colour.filled())
    };
    let inside = |c: glam::DVec2| area.contains(c);
    chart
        .draw_series(
            cells
                .cells()
                .filter(|&(c, free, seen)| free && seen && inside(c))
                .map(|(c, _, _)| square(c, TARGET.mix(0.35))),
        )?
        .label("seen")
        .legend(|(x, y)| Rectangle::new([(x, y - 6), (x + 20, y + 6)], TARGET.mix(0.35).filled()));
    chart
        .draw_series(
            cells
                .cells()
                .filter(|&(_, free, seen)| free && !seen)
                .map(|(c, _, _)| square(c, FAULT.mix(0.8))),
        )?
        .label("free, missed")
        .legend(|(x, y)| Rectangle::new([(x, y - 6), (x + 20, y + 6)], FAULT.mix(0.8).filled()));
    chart
        .draw_series(
            cells
                .cells()
                .filter(|&(c, free, _)| !free && inside(c))
                .map(|(c, _, _)| square(c, OBSTACLE_FILL.mix(1.0))),
        )?
        .label("inside an obstacle")
        .legend(|(x, y)| Rectangle::new([(x, y - 6), (x + 20, y + 6)], OBSTACLE_FILL.filled()));
    for o in &data.obstacles_at(data.task_given_at()) {
        let mut outline = footprint(o);
        outline.push(outline[0]);
        chart.draw_series(LineSeries::new(outline, OBSTACLE))?;
    }
    let mut outline: Vec<(f64, f64)> = area.polygon.iter().map(|p| (p.x, p.y)).collect();
    outline.push(outline[0]);
    chart
        .draw_series(LineSeries::new(outline, BLACK.stroke_width(2)))?
        .label("area")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
    let flown: Vec<(f64, f64)> = (0..data.positions.len())
        .filter(|&t| data.flight[t])
        .filter_map(|t| data.virtual_leader[t])
        .map(|p: DVec3| (p.x, p.y))
        .collect();
    chart
        .draw_series(LineSeries::new(flown, LEADER.stroke_width(1)))?
        .label("virtual leader in flight")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], LEADER.stroke_width(1)));
    draw_legend(&mut chart, SeriesLabelPosition::UpperRight, 14)?;
    Ok(())
}
