//! Colours, fonts, titles and legend labels shared by every figure.

use std::sync::Once;

use plotters::chart::{ChartContext, SeriesLabelPosition};
use plotters::coord::CoordTranslate;
use plotters::prelude::{BLACK, Color, DrawingBackend, WHITE};
use plotters::style::{FontStyle, RGBColor};

use super::DrawResult;

use crate::rundata::RunData;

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

/// The colour of member `i` in every figure (the palette, round again past its end).
pub fn member_colour(i: usize) -> RGBColor {
    let (r, g, b) = PALETTE[i % PALETTE.len()];
    RGBColor(r, g, b)
}

pub(super) const OBSTACLE: RGBColor = RGBColor(150, 150, 150);
pub(super) const OBSTACLE_FILL: RGBColor = RGBColor(215, 215, 215);
/// A pop-up obstacle of the timed plan (`[[plan]]`), in force from its order on.
pub(super) const POP_UP: RGBColor = RGBColor(205, 92, 60);
pub(super) const POP_UP_FILL: RGBColor = RGBColor(245, 208, 195);
pub(super) const LEADER: RGBColor = RGBColor(20, 20, 20);
pub(super) const TARGET: RGBColor = RGBColor(0, 150, 60);
pub(super) const FAULT: RGBColor = RGBColor(200, 0, 0);
pub(super) const REFORM: RGBColor = RGBColor(40, 90, 200);
pub(super) const THRESHOLD: RGBColor = RGBColor(230, 120, 0);

/// The bundled DejaVu Sans, so that text renders the same on every machine (no fontconfig).
pub(super) fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
}

/// UAVs listed one by one in a trajectory legend; the rest get one entry.
pub(super) const LEGEND_MEMBERS: usize = 16;

pub(super) fn member_label(data: &RunData, i: usize) -> String {
    if data.lt_leader() == Some(i) {
        format!("UAV {i} (leader)")
    } else {
        format!("UAV {i}")
    }
}

pub(super) fn title(data: &RunData, what: &str) -> String {
    use echelon::task::TaskKind;
    let verdict = match (data.success(), data.task().0.kind) {
        (false, _) => "failed",
        (true, TaskKind::Patrol) => "patrolled",
        (true, TaskKind::Pursue) => "escorted",
        (true, _) => "arrived",
    };
    format!(
        "{} ({}, seed {}): {what}, {verdict}",
        data.scenario.name,
        data.algorithm().to_uppercase(),
        data.metrics["seed"]
    )
}

/// A map's mesh from above: x and y in map units, light lines.
pub(super) fn draw_map_mesh<DB: plotters::prelude::DrawingBackend>(
    chart: &mut plotters::prelude::ChartContext<
        '_,
        DB,
        plotters::prelude::Cartesian2d<
            plotters::coord::types::RangedCoordf64,
            plotters::coord::types::RangedCoordf64,
        >,
    >,
) -> super::DrawResult
where
    DB::ErrorType: 'static,
{
    use plotters::prelude::{BLACK, Color};
    chart
        .configure_mesh()
        .light_line_style(BLACK.mix(0.05))
        .x_desc("x (map units)")
        .y_desc("y (map units)")
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .draw()?;
    Ok(())
}

/// The series' legend box, as every figure draws it: at `position`, labels `size` px.
pub(super) fn draw_legend<'a, DB: DrawingBackend + 'a, C: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, C>,
    position: SeriesLabelPosition,
    size: u32,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.3))
        .label_font(("sans-serif", size))
        .draw()?;
    Ok(())
}
