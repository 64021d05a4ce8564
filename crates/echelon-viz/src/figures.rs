//! Paper-style figures of a run (PNG and SVG), drawn with `plotters`.
//!
//! - `trajectories-3d`: the paper's view (its Figs. 4–5): obstacle wireframes, start positions,
//!   each member's path, crash and comm-loss points, the virtual leader's path dashed, the
//!   target; equal axis scales.
//! - `trajectories-top`: the same from above, with the formation drawn at the start of flight,
//!   at each re-formation and at the end.
//! - `formation-error`: E (%) against iteration on a log axis, the threshold, phases, faults.
//! - `altitude`: every member's z through gathering, converging on z*.
//! - `compare`: LT and VLT side by side (top views and formation error).

use std::error::Error;
use std::path::{Path, PathBuf};
use std::sync::Once;

use echelon::world::Obstacle;
use glam::{DVec2, DVec3};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontStyle;

use crate::rundata::{EventKind, RunData, Status};

pub type DrawResult = Result<(), Box<dyn Error>>;

/// The member palette (Tableau 10), shared with the replay page.
pub const PALETTE: [(u8, u8, u8); 10] = [
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
    (188, 189, 34),
    (23, 190, 207),
];

pub fn member_colour(i: usize) -> RGBColor {
    let (r, g, b) = PALETTE[i % PALETTE.len()];
    RGBColor(r, g, b)
}

const OBSTACLE: RGBColor = RGBColor(150, 150, 150);
const OBSTACLE_FILL: RGBColor = RGBColor(215, 215, 215);
const LEADER: RGBColor = RGBColor(20, 20, 20);
const TARGET: RGBColor = RGBColor(0, 150, 60);
const FAULT: RGBColor = RGBColor(200, 0, 0);
const REFORM: RGBColor = RGBColor(40, 90, 200);
const THRESHOLD: RGBColor = RGBColor(230, 120, 0);

/// The figures' size in pixels (PNG) and user units (SVG).
pub const SIZE: (u32, u32) = (1200, 900);

/// The bundled DejaVu Sans, so that text renders the same on every machine (no fontconfig).
fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
}

/// Draws a figure into `dir/name.png` and `dir/name.svg`, each through a temporary file renamed
/// into place. plotters' backends are distinct types, so the caller hands over the same generic
/// drawing function twice (see [`plot_run`]). Returns both paths.
pub fn render(
    dir: &Path,
    name: &str,
    size: (u32, u32),
    bitmap: impl Fn(&DrawingArea<BitMapBackend<'_>, Shift>) -> DrawResult,
    svg: impl Fn(&DrawingArea<SVGBackend<'_>, Shift>) -> DrawResult,
) -> Result<Vec<PathBuf>, Box<dyn Error>> {
    register_font();
    let png = dir.join(format!("{name}.png"));
    let tmp = dir.join(format!(".{name}.tmp.png"));
    {
        let root = BitMapBackend::new(&tmp, size).into_drawing_area();
        bitmap(&root)?;
        root.present()?;
    }
    std::fs::rename(&tmp, &png)?;
    let svg_path = dir.join(format!("{name}.svg"));
    let tmp = dir.join(format!(".{name}.tmp.svg"));
    {
        let root = SVGBackend::new(&tmp, size).into_drawing_area();
        svg(&root)?;
        root.present()?;
    }
    std::fs::rename(&tmp, &svg_path)?;
    Ok(vec![png, svg_path])
}

/// Writes every figure of one run into its directory.
pub fn plot_run(data: &RunData) -> Result<Vec<PathBuf>, Box<dyn Error>> {
    // The same generic drawing function, once per backend (see `render`).
    macro_rules! figure {
        ($name:expr, $size:expr, $draw:ident) => {
            render(
                &data.dir,
                $name,
                $size,
                |r| $draw(r, data),
                |r| $draw(r, data),
            )?
        };
    }
    let mut out = Vec::new();
    out.extend(figure!("trajectories-3d", SIZE, trajectories_3d));
    out.extend(figure!("trajectories-top", SIZE, trajectories_top));
    out.extend(figure!("formation-error", (1200, 600), formation_error));
    out.extend(figure!("altitude", (1200, 600), altitude));
    Ok(out)
}

/// The LT / VLT sheet for `echelon compare`, written into `dir` as `compare.png` / `.svg`.
pub fn plot_compare(
    lt: &RunData,
    vlt: &RunData,
    dir: &Path,
) -> Result<Vec<PathBuf>, Box<dyn Error>> {
    render(
        dir,
        "compare",
        (2000, 1500),
        |r| compare_sheet(r, lt, vlt),
        |r| compare_sheet(r, lt, vlt),
    )
}

/// "leader tracking, astar planner" and the like, for the sheet's title.
fn describe(run: &RunData) -> String {
    let who = if run.algorithm() == "lt" {
        "leader tracking"
    } else {
        "virtual leader tracking"
    };
    format!(
        "{who}, {} planner",
        run.metrics["planner"].as_str().unwrap_or("?")
    )
}

fn compare_sheet<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    lt: &RunData,
    vlt: &RunData,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let title = format!(
        "{}: {} (left) vs {} (right), seed {}",
        lt.scenario.name,
        describe(lt),
        describe(vlt),
        lt.metrics["seed"]
    );
    let root = root.titled(&title, ("sans-serif", 26))?;
    let (_, height) = root.dim_in_pixel();
    let (top, bottom) = root.split_vertically(height * 62 / 100);
    let halves = top.split_evenly((1, 2));
    trajectories_top(&halves[0], lt)?;
    trajectories_top(&halves[1], vlt)?;
    let halves = bottom.split_evenly((1, 2));
    formation_error(&halves[0], lt)?;
    formation_error(&halves[1], vlt)?;
    Ok(())
}

// ---- geometry helpers -------------------------------------------------------------------

/// Wireframe polylines of an obstacle, 3-D.
fn wireframe(o: &Obstacle) -> Vec<Vec<DVec3>> {
    let ring = |c: DVec2, r: f64, z: f64| -> Vec<DVec3> {
        (0..=36)
            .map(|k| {
                let a = std::f64::consts::TAU * k as f64 / 36.0;
                (c + DVec2::new(a.cos(), a.sin()) * r).extend(z)
            })
            .collect()
    };
    match *o {
        Obstacle::Sphere { center, radius } => {
            let mut lines = Vec::new();
            for k in 1..6 {
                let phi = std::f64::consts::PI * k as f64 / 6.0;
                lines.push(ring(
                    center.truncate(),
                    radius * phi.sin(),
                    center.z + radius * phi.cos(),
                ));
            }
            for k in 0..6 {
                let a = std::f64::consts::PI * k as f64 / 6.0;
                let dir = DVec3::new(a.cos(), a.sin(), 0.0);
                lines.push(
                    (0..=36)
                        .map(|j| {
                            let t = std::f64::consts::TAU * j as f64 / 36.0;
                            center + radius * (dir * t.cos() + DVec3::Z * t.sin())
                        })
                        .collect(),
                );
            }
            lines
        }
        Obstacle::Cylinder {
            base,
            radius,
            height,
        } => {
            let mut lines = vec![ring(base, radius, 0.0), ring(base, radius, height)];
            for k in 0..8 {
                let a = std::f64::consts::TAU * k as f64 / 8.0;
                let p = base + DVec2::new(a.cos(), a.sin()) * radius;
                lines.push(vec![p.extend(0.0), p.extend(height)]);
            }
            lines
        }
        Obstacle::Box { min, max } => {
            let c = |x: bool, y: bool, z: bool| {
                DVec3::new(
                    if x { max.x } else { min.x },
                    if y { max.y } else { min.y },
                    if z { max.z } else { min.z },
                )
            };
            let mut lines = Vec::new();
            for z in [false, true] {
                lines.push(vec![
                    c(false, false, z),
                    c(true, false, z),
                    c(true, true, z),
                    c(false, true, z),
                    c(false, false, z),
                ]);
            }
            for (x, y) in [(false, false), (true, false), (true, true), (false, true)] {
                lines.push(vec![c(x, y, false), c(x, y, true)]);
            }
            lines
        }
    }
}

/// An obstacle's footprint seen from above, as a polygon.
fn footprint(o: &Obstacle) -> Vec<(f64, f64)> {
    let circle = |c: DVec2, r: f64| -> Vec<(f64, f64)> {
        (0..48)
            .map(|k| {
                let a = std::f64::consts::TAU * k as f64 / 48.0;
                (c.x + r * a.cos(), c.y + r * a.sin())
            })
            .collect()
    };
    match *o {
        Obstacle::Sphere { center, radius } => circle(center.truncate(), radius),
        Obstacle::Cylinder { base, radius, .. } => circle(base, radius),
        Obstacle::Box { min, max } => vec![
            (min.x, min.y),
            (max.x, min.y),
            (max.x, max.y),
            (min.x, max.y),
        ],
    }
}

/// Where and how each member's flight ended badly: (row, member, kind).
fn fault_points(data: &RunData) -> Vec<(usize, usize, Status)> {
    let mut out = Vec::new();
    for i in 0..data.count {
        for t in 1..data.rows() {
            let (before, now) = (data.status[t - 1][i], data.status[t][i]);
            if before == Status::Active && now != Status::Active {
                out.push((t, i, now));
            }
        }
    }
    out
}

/// Rows of a member's path: up to and including the row where it crashed.
fn member_path(data: &RunData, i: usize) -> Vec<DVec3> {
    let end = (0..data.rows())
        .find(|&t| data.status[t][i] == Status::Crashed)
        .unwrap_or(data.rows() - 1);
    (0..=end).map(|t| data.positions[t][i]).collect()
}

/// Rows at which to draw the formation in the top view: start of flight, each re-formation in
/// flight once it has recovered, the last row.
fn snapshot_rows(data: &RunData) -> Vec<usize> {
    let mut rows: Vec<usize> = data.flight_start().into_iter().collect();
    for f in &data.formations {
        let t = f.from as usize;
        if data.flight.get(t).copied().unwrap_or(false) {
            // When the new shape stands: its recovery (or a few rows on without one).
            let recovered = data
                .events
                .iter()
                .find(|e| e.kind == EventKind::Recovered && e.iteration >= f.from);
            rows.push(
                recovered
                    .map_or(t + 30, |e| e.iteration as usize)
                    .min(data.rows() - 1),
            );
        }
    }
    rows.push(data.rows() - 1);
    rows.sort_unstable();
    rows.dedup();
    rows
}

/// Active formation members at row t in the order of their slots around the anchor.
fn ring_order(data: &RunData, t: usize) -> Vec<DVec3> {
    let f = data.formation_at(t);
    let mut slots: Vec<(usize, DVec2)> = f
        .slots
        .iter()
        .copied()
        .filter(|(m, _)| data.status[t][*m] == Status::Active)
        .collect();
    let centre = slots.iter().map(|(_, o)| *o).sum::<DVec2>() / slots.len().max(1) as f64;
    slots.sort_by(|a, b| {
        (a.1 - centre)
            .to_angle()
            .total_cmp(&(b.1 - centre).to_angle())
    });
    slots.iter().map(|(m, _)| data.positions[t][*m]).collect()
}

/// Bounding box of everything worth seeing: paths, leader, target, obstacles near them.
fn extent(data: &RunData) -> (DVec3, DVec3) {
    let mut lo = DVec3::splat(f64::INFINITY);
    let mut hi = DVec3::splat(f64::NEG_INFINITY);
    let mut add = |p: DVec3| {
        lo = lo.min(p);
        hi = hi.max(p);
    };
    for row in &data.positions {
        row.iter().for_each(|p| add(*p));
    }
    data.virtual_leader.iter().flatten().for_each(|p| add(*p));
    add(data.scenario.target);
    for o in &data.scenario.obstacles {
        for line in wireframe(o) {
            line.into_iter().for_each(&mut add);
        }
    }
    lo.z = lo.z.min(0.0);
    (lo, hi)
}

/// UAVs listed one by one in a trajectory legend; the rest get one entry.
const LEGEND_MEMBERS: usize = 16;

fn member_label(data: &RunData, i: usize) -> String {
    if data.lt_leader() == Some(i) {
        format!("UAV {i} (leader)")
    } else {
        format!("UAV {i}")
    }
}

fn title(data: &RunData, what: &str) -> String {
    let verdict = if data.success() { "arrived" } else { "failed" };
    format!(
        "{} ({}, seed {}): {what}, {verdict}",
        data.scenario.name,
        data.algorithm().to_uppercase(),
        data.metrics["seed"]
    )
}

// ---- the figures ------------------------------------------------------------------------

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

/// Each member's path in its colour, start dots, the virtual leader dashed, crash and
/// comm-loss markers, the target, and the legend: in any chart, 2-D or 3-D.
fn draw_paths_and_marks<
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
    chart
        .draw_series(std::iter::once(Circle::new(
            project(data.scenario.target),
            9,
            TARGET.stroke_width(3),
        )))?
        .label("target")
        .legend(|(x, y)| Circle::new((x + 10, y), 6, TARGET.stroke_width(3)));
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.3))
        .label_font(("sans-serif", legend_size))
        .draw()?;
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
    chart
        .configure_mesh()
        .light_line_style(BLACK.mix(0.05))
        .x_desc("x (map units)")
        .y_desc("y (map units)")
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .draw()?;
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

pub fn formation_error<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    data: &RunData,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    const FLOOR: f64 = 1e-3;
    let series: Vec<(f64, f64)> = (0..data.rows())
        .map(|t| (t as f64, data.formation_error_pct(t).max(FLOOR)))
        .collect();
    let top = series.iter().map(|p| p.1).fold(10.0, f64::max) * 2.0;
    let last = data.rows().saturating_sub(1).max(1) as f64;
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
        let x = start as f64;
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
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.3))
        .label_font(("sans-serif", 15))
        .draw()?;
    Ok(())
}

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
    let mut chart = ChartBuilder::on(root)
        .caption(
            title(data, "altitude consensus (Eqs. 5-7)"),
            ("sans-serif", 22),
        )
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..(end.max(2) - 1) as f64, (lo - pad)..(hi + pad))?;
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
            vec![(0.0, z_star), ((end.max(2) - 1) as f64, z_star)],
            8,
            6,
            BLACK.stroke_width(2),
        ))?
        .label(format!("z* = {z_star}"))
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
    if let Some(start) = data.flight_start() {
        let x = start as f64;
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
                (0..end).map(|t| (t as f64, data.positions[t][i].z)),
                colour.stroke_width(2),
            ))?
            .label(member_label(data, i))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(3))
            });
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.3))
        .label_font(("sans-serif", 15))
        .draw()?;
    Ok(())
}
