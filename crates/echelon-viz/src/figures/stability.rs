//! `stability`: where CBVLT keeps the formation, over a grid of the step coefficient λ and the
//! controller's rate. Each cell is coloured by the median, over its seeds, of the flight's
//! largest formation error (green under the 2 % threshold, through yellow, to
//! red at 20 % and beyond, log scale), and labelled with that error and the missions that
//! arrived.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::DrawResult;

/// One cell of the grid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cell {
    /// λ, map units per iteration.
    pub lambda: f64,
    /// Controller rate, Hz (1/dt).
    pub rate: f64,
    /// Median over the seeds of the flight's max formation error, % (NaN if no mission reached
    /// flight).
    pub error_pct: f64,
    /// Missions that arrived.
    pub arrived: usize,
    /// Missions flown.
    pub runs: usize,
}

/// The colour of an error: green under `threshold` %, then yellow to red at 10× it (log).
fn colour(error: f64, threshold: f64) -> RGBColor {
    if !error.is_finite() {
        return RGBColor(120, 120, 120);
    }
    if error < threshold {
        return RGBColor(90, 180, 90);
    }
    let f = ((error / threshold).log10()).clamp(0.0, 1.0);
    RGBColor(230, (220.0 * (1.0 - f)) as u8 + 20, 60)
}

/// The heat map of `cells` (any order; λ on x, rate on y), titled with `title`.
pub fn stability<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    cells: &[Cell],
    title: &str,
    threshold_pct: f64,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let axis = |f: fn(&Cell) -> f64| {
        let mut v: Vec<f64> = cells.iter().map(f).collect();
        v.sort_by(f64::total_cmp);
        v.dedup();
        v
    };
    let (lambdas, rates) = (axis(|c| c.lambda), axis(|c| c.rate));
    let (nx, ny) = (lambdas.len().max(1), rates.len().max(1));
    let mut chart = ChartBuilder::on(root)
        .caption(title, ("sans-serif", 22))
        .margin(15)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..nx as f64, 0.0..ny as f64)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_label_formatter(&|_| String::new())
        .y_label_formatter(&|_| String::new())
        .x_desc("λ (map units per iteration)")
        .y_desc("controller rate (Hz)")
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .draw()?;
    // Tick labels at the cells' centres, in pixels (plotters places its own at round values).
    let font = ("sans-serif", 15).into_font();
    for (k, l) in lambdas.iter().enumerate() {
        let (x, y) = chart.backend_coord(&(k as f64 + 0.5, 0.0));
        root.draw(&Text::new(format!("{l}"), (x - 12, y + 8), font.clone()))?;
    }
    for (k, r) in rates.iter().enumerate() {
        let (x, y) = chart.backend_coord(&(0.0, k as f64 + 0.5));
        root.draw(&Text::new(format!("{r}"), (x - 40, y - 8), font.clone()))?;
    }
    for c in cells {
        let x = lambdas.iter().position(|l| *l == c.lambda).unwrap_or(0) as f64;
        let y = rates.iter().position(|r| *r == c.rate).unwrap_or(0) as f64;
        chart.draw_series(std::iter::once(Rectangle::new(
            [(x + 0.02, y + 0.02), (x + 0.98, y + 0.98)],
            colour(c.error_pct, threshold_pct).filled(),
        )))?;
        let label = if c.error_pct.is_finite() {
            format!("{:.1} %", c.error_pct)
        } else {
            "no flight".to_string()
        };
        for (k, text) in [label, format!("{}/{} arrived", c.arrived, c.runs)]
            .into_iter()
            .enumerate()
        {
            chart.draw_series(std::iter::once(Text::new(
                text,
                (x + 0.12, y + 0.62 - 0.22 * k as f64),
                ("sans-serif", 16),
            )))?;
        }
    }
    Ok(())
}
