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
//! - `coverage` (a scan's runs): the area's cells seen and missed, and the lanes flown.
//! - `formation-scale` (a swarm of more than 64): φ's percentiles and the members in formation
//!   over the run, from `formation.csv`.
//! - `stability`: a heat map of the formation error over λ and the controller's rate
//!   (`echelon stability`).
//!
//! Each figure is a generic drawing function over any plotters backend, in a module of its own;
//! [`render`] draws one into both files.

mod altitude;
mod compare;
mod coverage;
mod formation_error;
mod geometry;
mod marks;
mod scale;
mod stability;
mod style;
mod trajectories;

use std::error::Error;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

use echelon::output::write_atomic;
use image::codecs::png::PngEncoder;
use image::{ColorType, ImageEncoder, ImageError};
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::rundata::RunData;

pub use altitude::altitude;
pub use compare::plot_compare;
pub use coverage::coverage;
pub use formation_error::formation_error;
pub use scale::formation_scale;
pub use stability::{Cell, stability};
pub use style::{PALETTE, member_colour};
pub use trajectories::{trajectories_3d, trajectories_top};

use style::register_font;

/// What a drawing function returns: plotters' errors differ by backend, so they are boxed.
pub type DrawResult = Result<(), Box<dyn Error>>;

/// The figures' size in pixels (PNG) and user units (SVG).
pub const SIZE: (u32, u32) = (1200, 900);

/// Draws a figure into `dir/name.png` and `dir/name.svg`: each is drawn in memory, then written
/// whole through [`write_atomic`], so a failed drawing leaves the previous files as they were.
/// plotters' backends are distinct types, so the caller hands over the same generic drawing
/// function twice (see [`plot_run`]). Returns both paths.
pub fn render(
    dir: &Path,
    name: &str,
    size: (u32, u32),
    bitmap: impl Fn(&DrawingArea<BitMapBackend<'_>, Shift>) -> DrawResult,
    svg: impl Fn(&DrawingArea<SVGBackend<'_>, Shift>) -> DrawResult,
) -> Result<Vec<PathBuf>, Box<dyn Error>> {
    register_font();
    let png = dir.join(format!("{name}.png"));
    // RGB, zeroed, as plotters' own file backend starts it.
    let mut pixels = vec![0; 3 * size.0 as usize * size.1 as usize];
    {
        let root = BitMapBackend::with_buffer(&mut pixels, size).into_drawing_area();
        bitmap(&root)?;
        root.present()?;
    }
    // The encoder and settings plotters' file backend uses, so the bytes are the same.
    write_atomic(&png, |w| {
        PngEncoder::new(w)
            .write_image(&pixels, size.0, size.1, ColorType::Rgb8)
            .map_err(|e| match e {
                ImageError::IoError(e) => e,
                e => io::Error::other(e),
            })
    })?;
    let svg_path = dir.join(format!("{name}.svg"));
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
        svg(&root)?;
        root.present()?;
    }
    write_atomic(&svg_path, |w| w.write_all(text.as_bytes()))?;
    Ok(vec![png, svg_path])
}

/// Every figure [`plot_run`] can draw, by name (each a `.png` and an `.svg`): the list the
/// run's writer clears an earlier run's figures by.
pub use echelon::output::FIGURES;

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
    if data.task().0.scan.is_some() {
        out.extend(figure!("coverage", SIZE, coverage));
    }
    if data.scale.is_some() {
        out.extend(figure!("formation-scale", (1200, 900), formation_scale));
    }
    Ok(out)
}
