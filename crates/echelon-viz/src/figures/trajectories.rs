//! `trajectories-3d` and `trajectories-top`: the paths in the paper's 3-D view and from above.

use glam::DVec3;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::DrawResult;
use super::geometry::{extent, footprint, ring_order, snapshot_rows, wireframe};
use super::marks::draw_paths_and_marks;
use super::style::{FAULT, OBSTACLE, OBSTACLE_FILL, TARGET, draw_map_mesh, title};
use crate::rundata::RunData;
use echelon::geofence::FenceKind;

/// `trajectories-3d`: obstacle wireframes and every path in 3-D, equal scales on all axes.
pub fn trajectories_3d<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    data: &RunData,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let (lo, hi) = extent(data);
    // Equal scales: one span for all three axes, centred on the data (z from the ground).
    let span = (hi - lo).max_element() * 1.05;
    let c = 0.5 * (lo + hi);
    let x = (c.x - span / 2.0)..(c.x + span / 2.0);
    let y = (c.y - span / 2.0)..(c.y + span / 2.0);
    let z = 0.0..span.max(hi.z * 1.1);
    let mut chart = ChartBuilder::on(root)
        .caption(
            title(data, "trajectories (map units, equal scales)"),
            ("sans-serif", 24),
        )
        .margin(20)
        .build_cartesian_3d(x, z, y)?;
    chart.with_projection(|mut p| {
        // Looking down about 30° from the start side, x to the right: like the paper's figures.
        p.pitch = 0.5;
        p.yaw = -0.6;
        p.scale = 0.95;
        p.into_matrix()
    });
    chart
        .configure_axes()
        .light_grid_style(BLACK.mix(0.08))
        .max_light_lines(4)
        .label_style(("sans-serif", 15))
        .draw()?;
    // plotters' 3-D axes are (x, y, z) with y up: map the world's (x, y, z) to (x, z, y).
    let p3 = |p: DVec3| (p.x, p.z, p.y);
    for (k, o) in data.scenario.obstacles.iter().enumerate() {
        for (n, line) in wireframe(o).into_iter().enumerate() {
            let s = chart.draw_series(LineSeries::new(
                line.into_iter().map(p3),
                OBSTACLE.stroke_width(1),
            ))?;
            if k == 0 && n == 0 {
                s.label("obstacles")
                    .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], OBSTACLE));
            }
        }
    }
    draw_paths_and_marks(&mut chart, data, p3, 16)?;
    Ok(())
}

/// `trajectories-top`: obstacle footprints and every path from above, equal scales, with the
/// formation drawn at its snapshot rows.
pub fn trajectories_top<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    data: &RunData,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let (lo, hi) = extent(data);
    // Equal scales: widen the shorter axis to the drawing area's aspect.
    let (w, h) = root.dim_in_pixel();
    let (w, h) = ((w as f64 - 110.0).max(50.0), (h as f64 - 120.0).max(50.0));
    let (mut dx, mut dy) = ((hi.x - lo.x) * 1.08 + 1.0, (hi.y - lo.y) * 1.08 + 1.0);
    if dx / dy < w / h {
        dx = dy * w / h;
    } else {
        dy = dx * h / w;
    }
    let c = 0.5 * (lo + hi);
    let mut chart = ChartBuilder::on(root)
        .caption(title(data, "from above"), ("sans-serif", 22))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(
            (c.x - dx / 2.0)..(c.x + dx / 2.0),
            (c.y - dy / 2.0)..(c.y + dy / 2.0),
        )?;
    draw_map_mesh(&mut chart)?;
    for (k, o) in data.scenario.obstacles.iter().enumerate() {
        let s = chart.draw_series(std::iter::once(Polygon::new(
            footprint(o),
            OBSTACLE_FILL.filled(),
        )))?;
        if k == 0 {
            s.label("obstacle footprint").legend(|(x, y)| {
                Rectangle::new([(x, y - 6), (x + 20, y + 6)], OBSTACLE_FILL.filled())
            });
        }
        let mut outline = footprint(o);
        outline.push(outline[0]);
        chart.draw_series(LineSeries::new(outline, OBSTACLE))?;
    }
    for (k, f) in data.scenario.geofences.iter().enumerate() {
        let (colour, what) = match f.kind {
            FenceKind::KeepOut => (FAULT, "keep-out geofence"),
            FenceKind::KeepIn => (TARGET, "keep-in geofence"),
        };
        let mut outline: Vec<(f64, f64)> = f.polygon.iter().map(|p| (p.x, p.y)).collect();
        outline.push(outline[0]);
        let s = chart.draw_series(DashedLineSeries::new(outline, 8, 5, colour.stroke_width(2)))?;
        if k == 0
            || data.scenario.geofences[..k]
                .iter()
                .all(|g| g.kind != f.kind)
        {
            s.label(what).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
            });
        }
    }
    let xy = |p: DVec3| (p.x, p.y);
    for t in snapshot_rows(data) {
        let mut ring: Vec<(f64, f64)> = ring_order(data, t).into_iter().map(xy).collect();
        if ring.len() > 2 {
            ring.push(ring[0]);
        }
        chart.draw_series(LineSeries::new(
            ring.clone(),
            BLACK.mix(0.7).stroke_width(2),
        ))?;
        chart.draw_series(
            ring.iter()
                .map(|p| Circle::new(*p, 3, BLACK.mix(0.7).filled())),
        )?;
        if let Some(&(x, y)) = ring.iter().max_by(|a, b| a.1.total_cmp(&b.1)) {
            chart.draw_series(std::iter::once(Text::new(
                format!("t={t}"),
                (x, y + 0.4),
                ("sans-serif", 14),
            )))?;
        }
    }
    draw_paths_and_marks(&mut chart, data, xy, 15)?;
    Ok(())
}
