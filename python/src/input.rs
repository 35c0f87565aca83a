//! Input arrays and error values: what every function of the module shares.
//!
//! The Python layer (`driftlab/_input.py`) turns any accepted array into a C-contiguous
//! float64 array of shape (k, n): one row per axis (the columns of a 2-D input, or the one
//! 1-D series). Here those rows become slices without a copy, are checked, and a failure
//! becomes a [`DriftlabError`] whose text locates the sample as the CLI locates a CSV cell.

use numpy::{PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

pyo3::create_exception!(
    _driftlab,
    DriftlabError,
    pyo3::exceptions::PyValueError,
    "Invalid input or parameters for a driftlab computation (a ValueError). The message \
     locates the problem: the sample (`x[41, 2] (column 2)`), the level, the model term."
);

/// A [`DriftlabError`] with this message.
pub(crate) fn error(message: impl std::fmt::Display) -> PyErr {
    DriftlabError::new_err(message.to_string())
}

/// The rows of a (k, n) C-contiguous array, one per axis, borrowed.
///
/// # Errors
/// A non-contiguous array (the Python layer never passes one) or n = 0.
pub(crate) fn rows<'a>(array: &'a PyReadonlyArray2<'_, f64>) -> PyResult<Vec<&'a [f64]>> {
    let n = array.shape()[1];
    let data = array
        .as_slice()
        .map_err(|_| error("internal: the array must be C-contiguous"))?;
    if n == 0 {
        return Err(error("x is empty: no samples"));
    }
    Ok(data.chunks_exact(n).collect())
}

/// How a sample is named in messages: `x[row]` for a 1-D input, `x[row, col] (column col)`
/// for a 2-D one.
pub(crate) fn sample_name(two_d: bool, row: usize, col: usize) -> String {
    if two_d {
        format!("x[{row}, {col}] (column {col})")
    } else {
        format!("x[{row}]")
    }
}

/// The prefix of an error about a whole axis: `column col: ` for a 2-D input.
pub(crate) fn axis_prefix(two_d: bool, col: usize) -> String {
    if two_d {
        format!("column {col}: ")
    } else {
        String::new()
    }
}

/// Checks that every sample is finite (the first offender is named).
pub(crate) fn check_finite(rows: &[&[f64]], two_d: bool) -> PyResult<()> {
    for (col, row) in rows.iter().enumerate() {
        if let Some(i) = row.iter().position(|v| !v.is_finite()) {
            return Err(error(format!(
                "{}: value {} is not finite",
                sample_name(two_d, i, col),
                row[i]
            )));
        }
    }
    Ok(())
}

/// The sampling interval 1/rate_hz [s].
pub(crate) fn interval(rate_hz: f64) -> PyResult<f64> {
    if rate_hz.is_finite() && rate_hz > 0.0 {
        Ok(1.0 / rate_hz)
    } else {
        Err(error(format!(
            "rate_hz must be a finite sampling rate > 0 Hz, got {rate_hz}"
        )))
    }
}

/// Checks 0 < alpha < 1.
pub(crate) fn check_alpha(alpha: f64) -> PyResult<()> {
    if alpha > 0.0 && alpha < 1.0 {
        Ok(())
    } else {
        Err(error(format!("alpha must lie in (0, 1), got {alpha}")))
    }
}

/// Runs `f` on every axis in parallel with the GIL released; the first failing axis (in
/// axis order) gives the error, prefixed with its column.
pub(crate) fn per_axis<T: Send>(
    py: Python<'_>,
    rows: &[&[f64]],
    two_d: bool,
    f: impl Fn(&[f64]) -> Result<T, String> + Sync,
) -> PyResult<Vec<T>> {
    use rayon::prelude::*;
    let results: Vec<Result<T, String>> = py.detach(|| rows.par_iter().map(|x| f(x)).collect());
    results
        .into_iter()
        .enumerate()
        .map(|(col, r)| r.map_err(|m| error(format!("{}{m}", axis_prefix(two_d, col)))))
        .collect()
}
