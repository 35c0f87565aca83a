//! `driftlab._driftlab`: the native part of the Python package `driftlab`, built on the
//! numerics core `driftlab-core` only.
//!
//! Every function takes the arrays the Python layer prepared (`driftlab/_input.py`: float64,
//! C-contiguous, one row per axis), releases the GIL for the computation, runs the axes in
//! parallel (rayon) and returns plain dicts of numpy arrays that the Python layer wraps in
//! result objects. Errors are [`input::DriftlabError`] (a `ValueError`) with the located
//! messages of the core.

mod allantools;
mod calibration;
mod characterise;
mod input;
mod models;

use pyo3::prelude::*;

#[pymodule]
fn _driftlab(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("DriftlabError", m.py().get_type::<input::DriftlabError>())?;
    m.add_function(wrap_pyfunction!(characterise::allan, m)?)?;
    m.add_function(wrap_pyfunction!(characterise::wavelet_variance, m)?)?;
    m.add_function(wrap_pyfunction!(characterise::contamination_test, m)?)?;
    m.add_function(wrap_pyfunction!(characterise::acf_gauss_markov, m)?)?;
    m.add_function(wrap_pyfunction!(models::gmwm, m)?)?;
    m.add_function(wrap_pyfunction!(models::select, m)?)?;
    m.add_function(wrap_pyfunction!(models::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(calibration::calibrate_six_position, m)?)?;
    m.add_function(wrap_pyfunction!(calibration::calibrate_rate_table, m)?)?;
    m.add_function(wrap_pyfunction!(allantools::allan_deviation, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
