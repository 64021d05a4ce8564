//! Marks common to the trajectory views: paths, start dots, the virtual leader, faults, the
//! target or the task's waypoints, and the legend.

use glam::DVec3;
use plotters::prelude::*;

use super::DrawResult;
use super::geometry::{fault_points, member_path};
use super::style::{
    FAULT, LEADER, LEGEND_MEMBERS, TARGET, THRESHOLD, draw_legend, member_colour, member_label,
};
use crate::rundata::{RunData, Status};
use echelon::task::TaskKind;

/// Each member's path in its colour, start dots, the virtual leader dashed, crash and
/// comm-loss markers, the target, and the legend: in any chart, 2-D or 3-D.
pub(super) fn draw_paths_and_marks<
    'a,
    DB: DrawingBackend + 'a,
    P: Clone + 'static,
    C: plotters::coord::CoordTranslate<From = P>,
>(
    chart: &mut ChartContext<'a, DB, C>,
    data: &RunData,
    project: impl Fn(DVec3) -> P + Copy,
    legend_size: u32,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    for i in 0..data.count {
        let colour = member_colour(i);
        let series = chart.draw_series(LineSeries::new(
            member_path(data, i).into_iter().map(project),
            colour.stroke_width(2),
        ))?;
        // A legend entry per UAV only for a swarm that fits in it: hundreds would run off
        // the picture.
        let label = match i.cmp(&LEGEND_MEMBERS) {
            std::cmp::Ordering::Less => member_label(data, i),
            std::cmp::Ordering::Equal => format!("UAVs {i}-{} (not listed)", data.count - 1),
            std::cmp::Ordering::Greater => continue,
        };
        series.label(label).legend(move |(x, y)| {
            PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(3))
        });
    }
    chart
        .draw_series(
            data.positions[0]
                .iter()
                .map(|p| Circle::new(project(*p), 4, BLACK.filled())),
        )?
        .label("start")
        .legend(|(x, y)| Circle::new((x + 10, y), 4, BLACK.filled()));
    let vl: Vec<P> = data
        .virtual_leader
        .iter()
        .flatten()
        .map(|p| project(*p))
        .collect();
    if !vl.is_empty() {
        chart
            .draw_series(DashedLineSeries::new(vl, 8, 6, LEADER.stroke_width(2)))?
            .label("virtual leader")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 8, y)], LEADER.stroke_width(2)));
    }
    draw_fault_markers(chart, data, project)?;
    let (task, target) = data.task();
    let waypoints = data.task_waypoints();
    if let Some(p) = &task.pursuit {
        // The target's path (closed if it loops), and where it was at the last row.
        let mut route: Vec<P> = p.path.iter().map(|w| project(*w)).collect();
        if p.looped {
            route.push(project(p.path[0]));
        }
        chart
            .draw_series(DashedLineSeries::new(
                route,
                6,
                4,
                THRESHOLD.stroke_width(2),
            ))?
            .label(format!("target's path ({} a step)", p.speed))
            .legend(|(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], THRESHOLD.stroke_width(2))
            });
        let row = (data.positions.len() as u64).saturating_sub(1);
        chart
            .draw_series(std::iter::once(TriangleMarker::new(
                project(p.target_at(row)),
                9,
                THRESHOLD.filled(),
            )))?
            .label("target at the end")
            .legend(|(x, y)| TriangleMarker::new((x + 10, y), 6, THRESHOLD.filled()));
    } else if task.kind == TaskKind::Scan {
        // A scan's many points: its lanes dashed, each point a dot.
        let route: Vec<P> = waypoints.iter().map(|w| project(*w)).collect();
        chart
            .draw_series(DashedLineSeries::new(route, 4, 6, TARGET.stroke_width(1)))?
            .label(format!("scan lanes ({} points)", waypoints.len()))
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], TARGET.stroke_width(1)));
        chart.draw_series(
            waypoints
                .iter()
                .map(|w| Circle::new(project(*w), 2, TARGET.filled())),
        )?;
    } else if task.kind != TaskKind::Goto {
        // The route the task flies (a patrol's closed), each waypoint numbered as listed.
        let mut route: Vec<P> = waypoints.iter().map(|w| project(*w)).collect();
        if task.kind == TaskKind::Patrol {
            route.push(project(waypoints[0]));
        }
        chart
            .draw_series(DashedLineSeries::new(route, 4, 6, TARGET.stroke_width(1)))?
            .label(format!("{} ({})", task.kind.as_str(), waypoints.len()))
            .legend(|(x, y)| {
                Rectangle::new([(x + 5, y - 5), (x + 15, y + 5)], TARGET.stroke_width(2))
            });
        let size = legend_size.max(12);
        chart.draw_series(waypoints.iter().enumerate().map(|(k, w)| {
            EmptyElement::at(project(*w))
                + Rectangle::new([(-6, -6), (6, 6)], TARGET.stroke_width(2))
                + Text::new(
                    k.to_string(),
                    (8, -8 - size as i32),
                    ("sans-serif", size).into_font().color(&TARGET),
                )
        }))?;
    }
    if task.kind != TaskKind::Patrol && task.kind != TaskKind::Pursue {
        chart
            .draw_series(std::iter::once(Circle::new(
                project(target),
                9,
                TARGET.stroke_width(3),
            )))?
            .label("target")
            .legend(|(x, y)| Circle::new((x + 10, y), 6, TARGET.stroke_width(3)));
    }
    draw_legend(chart, SeriesLabelPosition::UpperLeft, legend_size)?;
    Ok(())
}

/// Crash ✕ and comm-loss ▲ where members went down, in any chart (2-D or 3-D).
fn draw_fault_markers<
    DB: DrawingBackend,
    P: Clone + 'static,
    C: plotters::coord::CoordTranslate<From = P>,
>(
    chart: &mut ChartContext<'_, DB, C>,
    data: &RunData,
    p3: impl Fn(DVec3) -> P,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let faults = fault_points(data);
    let crashes: Vec<_> = faults
        .iter()
        .filter(|f| f.2 == Status::Crashed)
        .map(|f| p3(data.positions[f.0][f.1]))
        .collect();
    let lost: Vec<_> = faults
        .iter()
        .filter(|f| f.2 == Status::CommLost)
        .map(|f| p3(data.positions[f.0][f.1]))
        .collect();
    if !crashes.is_empty() {
        chart
            .draw_series(
                crashes
                    .into_iter()
                    .map(|p| Cross::new(p, 8, FAULT.stroke_width(3))),
            )?
            .label("crash")
            .legend(|(x, y)| Cross::new((x + 10, y), 6, FAULT.stroke_width(3)));
    }
    if !lost.is_empty() {
        chart
            .draw_series(
                lost.into_iter()
                    .map(|p| TriangleMarker::new(p, 8, FAULT.filled())),
            )?
            .label("comm loss")
            .legend(|(x, y)| TriangleMarker::new((x + 10, y), 6, FAULT.filled()));
    }
    Ok(())
}
