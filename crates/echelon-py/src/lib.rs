//! `echelon._echelon`: the Rust core behind the `echelon` Python package. The Python part
//! (`python/echelon/`) wraps it in pandas DataFrames and the learning environments; everything
//! that computes is here, and releases the GIL while it does.

mod mission;
mod scenario;
mod sweep;

use pyo3::prelude::*;

/// The compiled core of the `echelon` package.
#[pymodule]
fn _echelon(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<scenario::Scenario>()?;
    m.add_class::<mission::Mission>()?;
    m.add_class::<mission::RunData>()?;
    m.add_function(wrap_pyfunction!(scenario::builtins, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::sweep_rows, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::summary_json, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::runs_header, m)?)?;
    Ok(())
}
