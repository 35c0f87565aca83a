//! The numerics of `driftlab.allantools`: allantools' `adev` and `oadev` on phase or
//! frequency data, on its τ grids, returning its tuple (taus, devs, errors, ns).

use driftlab_core::stochastic::allan::{self as allan, DataKind, Overlap, TauGrid};
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1};
use pyo3::prelude::*;

use crate::input::error;

type Tuple<'py> = (
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
);

/// `adev` (overlapping = false) or `oadev` (true) of contiguous float64 `data`. `grid` is
/// "all", "octave", "decade" or "log10" unless `taus` is given.
#[pyfunction]
#[pyo3(signature = (data, rate, data_type, grid, taus, overlapping))]
pub(crate) fn allan_deviation<'py>(
    py: Python<'py>,
    data: PyReadonlyArray1<'py, f64>,
    rate: f64,
    data_type: &str,
    grid: &str,
    taus: Option<Vec<f64>>,
    overlapping: bool,
) -> PyResult<Tuple<'py>> {
    if !(rate.is_finite() && rate > 0.0) {
        return Err(error(format!(
            "rate must be a finite sampling rate > 0 Hz, got {rate}"
        )));
    }
    let data = data
        .as_slice()
        .map_err(|_| error("internal: data must be contiguous"))?;
    let grid = match (taus, grid) {
        (Some(t), _) => TauGrid::Taus(t),
        (None, "all") => TauGrid::All,
        (None, "octave") => TauGrid::Octave,
        (None, "decade") => TauGrid::Decade,
        (None, "log10") => TauGrid::Log10,
        (None, other) => {
            return Err(error(format!(
                "taus must be \"all\", \"octave\", \"decade\", \"log10\" or a list of τ [s], got \"{other}\""
            )));
        }
    };
    let overlap = if overlapping {
        Overlap::Overlapping
    } else {
        Overlap::NonOverlapping
    };
    let kind = match data_type {
        "phase" => DataKind::Phase,
        "freq" => DataKind::Frequency,
        other => return Err(error(format!("unknown data_type: {other}"))),
    };
    let result = py.detach(|| allan::allan_deviation(data, kind, rate, &grid, overlap));
    let d = result.map_err(|e| error(format!("data: {e}")))?;
    let ns: Vec<f64> = d.ns.iter().map(|&n| n as f64).collect();
    Ok((
        d.taus_s.into_pyarray(py),
        d.devs.into_pyarray(py),
        d.errors.into_pyarray(py),
        ns.into_pyarray(py),
    ))
}
