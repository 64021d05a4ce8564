//! # echelon-viz
//!
//! Pictures of an echelon run, made from its output directory alone (SPEC 6 files and the
//! `scenario.toml` copy): nothing is simulated again.
//!
//! - [`rundata`]: reads a run directory back ([`rundata::RunData`]).
//! - [`figures`]: paper-style PNG/SVG figures with `plotters`.
//! - [`replay`]: one self-contained HTML page, a 3-D replay with play/pause, scrubber, speed,
//!   orbit and zoom.

pub mod figures;
pub mod replay;
pub mod rundata;
pub mod scale;

pub use rundata::RunData;
