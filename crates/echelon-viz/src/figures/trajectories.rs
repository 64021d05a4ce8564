//! `trajectories-3d` and `trajectories-top`: the paths in the paper's 3-D view and from above.

use glam::DVec3;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::DrawResult;
use super::geometry::{extent, footprint, ring_order, snapshot_rows, wireframe};
use super::marks::draw_paths_and_marks;
use super::style::{
    FAULT, OBSTACLE, OBSTACLE_FILL, POP_UP, POP_UP_FILL, TARGET, draw_map_mesh, title,
};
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
    let spans = data.scenario.obstacle_spans();
    for (k, span) in spans.iter().enumerate() {
        let (o, from) = (&span.obstacle, span.from);
        // A pop-up of the timed plan in its own colour, labelled once.
        let (colour, what) = if from > 0 {
            (POP_UP, "pop-up obstacles")
        } else {
            (OBSTACLE, "obstacles")
        };
        let first = spans[..k].iter().all(|s| (s.from > 0) != (from > 0));
        for (n, line) in wireframe(o).into_iter().enumerate() {
            let s = chart.draw_series(LineSeries::new(
                line.into_iter().map(p3),
                colour.stroke_width(1),
            ))?;
            if first && n == 0 {
                s.label(what)
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour));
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
    let spans = data.scenario.obstacle_spans();
    for (k, span) in spans.iter().enumerate() {
        let (o, from, until) = (span.obstacle, span.from, span.until);
        // The timed plan's pop-ups in their own colour, and what it cleared dashed; each
        // labelled with the rows it stood in force.
        let (line, fill, what) = if from > 0 {
            (POP_UP, POP_UP_FILL, "pop-up obstacle (from iteration)")
        } else {
            (OBSTACLE, OBSTACLE_FILL, "obstacle footprint")
        };
        let first = spans[..k].iter().all(|s| (s.from > 0) != (from > 0));
        let s = chart.draw_series(std::iter::once(Polygon::new(
            footprint(&o),
            fill.mix(if until.is_some() { 0.4 } else { 1.0 }).filled(),
        )))?;
        if first {
            s.label(what)
                .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 20, y + 6)], fill.filled()));
        }
        let mut outline = footprint(&o);
        outline.push(outline[0]);
        match until {
            Some(_) => chart.draw_series(DashedLineSeries::new(
                outline.clone(),
                5,
                4,
                line.stroke_width(1),
            ))?,
            None => chart.draw_series(LineSeries::new(outline.clone(), line))?,
        };
        let when = match (from, until) {
            (0, None) => None,
            (0, Some(u)) => Some(format!("until {u}")),
            (f, None) => Some(format!("from {f}")),
            (f, Some(u)) => Some(format!("{f} to {u}")),
        };
        if let Some(when) = when {
            let top = outline
                .iter()
                .copied()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |a, p| {
                    (a.0.min(p.0), a.1.max(p.1))
                });
            chart.draw_series(std::iter::once(Text::new(
                when,
                (top.0, top.1 + 0.3),
                ("sans-serif", 14).into_font().color(&line),
            )))?;
        }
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
        let twice_area: f64 = (0..ring.len())
            .map(|k| {
                let (a, b) = (ring[k], ring[(k + 1) % ring.len()]);
                a.0 * b.1 - b.0 * a.1
            })
            .sum();
        let span = |k: fn(&(f64, f64)) -> f64| {
            let v = ring.iter().map(k);
            v.clone().fold(f64::NEG_INFINITY, f64::max) - v.fold(f64::INFINITY, f64::min)
        };
        let (sx, sy) = (span(|p| p.0), span(|p| p.1));
        if twice_area.abs() > 0.1 * sx.max(sy).powi(2) {
            ring.push(ring[0]);
        } else if ring.len() > 1 {
            // (Nearly) a line: drawn end to end, by x or by y, whichever it runs more along,
            // since a wide stroke doubling back on itself spikes.
            if sx >= sy {
                ring.sort_by(|p, q| p.0.total_cmp(&q.0));
            } else {
                ring.sort_by(|p, q| p.1.total_cmp(&q.1));
            }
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
