//! `calibrate_six_position` and `calibrate_rate_table`: the deterministic calibrations on
//! windows of triad samples (each a (3, n) array of x, y, z samples in SI units).

use driftlab_core::calibration::accelerometer::{AccelPosition, least_squares, six_position};
use driftlab_core::calibration::gyroscope::{
    RateWindow, TableEarthRate, rate_table, rate_table_least_squares,
};
use driftlab_core::calibration::{Orientation, TriadFit, WindowStats};
use driftlab_core::imu_log::Axis;
use numpy::{PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::input::error;

/// An orientation: "x up", "y down", … (also "+x", "-z"), or the up unit vector in the body
/// frame as three numbers.
fn orientation(o: &Bound<'_, PyAny>, window: usize) -> PyResult<Orientation> {
    if let Ok(text) = o.extract::<String>() {
        let t = text.trim().to_ascii_lowercase();
        let (axis, up) = match t.as_str() {
            "x up" | "+x" | "x" => (Axis::X, true),
            "x down" | "-x" => (Axis::X, false),
            "y up" | "+y" | "y" => (Axis::Y, true),
            "y down" | "-y" => (Axis::Y, false),
            "z up" | "+z" | "z" => (Axis::Z, true),
            "z down" | "-z" => (Axis::Z, false),
            _ => {
                return Err(error(format!(
                    "window {window}: orientation \"{text}\" is not one of \"x up\", \"x down\", \
                     \"y up\", \"y down\", \"z up\", \"z down\" (or an up vector)"
                )));
            }
        };
        return Ok(if up {
            Orientation::Up(axis)
        } else {
            Orientation::Down(axis)
        });
    }
    let up: [f64; 3] = o.extract().map_err(|_| {
        error(format!(
            "window {window}: an orientation is a string such as \"x up\" or an up vector of 3 numbers"
        ))
    })?;
    Ok(Orientation::Tilted { up })
}

/// The statistics of one (3, n) window.
fn stats(window: usize, w: &PyReadonlyArray2<'_, f64>) -> PyResult<WindowStats> {
    let n = w.shape()[1];
    let data = w
        .as_slice()
        .map_err(|_| error("internal: windows must be C-contiguous"))?;
    if w.shape()[0] != 3 {
        return Err(error(format!(
            "window {window}: expected 3 columns (x, y, z), got {}",
            w.shape()[0]
        )));
    }
    let axes = [&data[..n], &data[n..2 * n], &data[2 * n..]];
    WindowStats::from_samples(axes).map_err(|e| {
        // from_samples numbers its window 0: say which one it is.
        error(format!("window {window}: {e}"))
    })
}

fn method_is_least_squares(method: &str) -> PyResult<bool> {
    match method {
        "closed-form" => Ok(false),
        "least-squares" => Ok(true),
        other => Err(error(format!(
            "method must be \"closed-form\" or \"least-squares\", got \"{other}\""
        ))),
    }
}

/// The rows of a 3×3 matrix.
fn matrix<M: std::ops::Index<(usize, usize), Output = f64>>(m: &M) -> Vec<Vec<f64>> {
    (0..3)
        .map(|i| (0..3).map(|j| m[(i, j)]).collect())
        .collect()
}

fn fit_dict<'py>(py: Python<'py>, fit: &TriadFit) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("bias", fit.bias.to_vec())?;
    d.set_item("bias_se", fit.bias_se.to_vec())?;
    d.set_item("scale", fit.scale.to_vec())?;
    d.set_item("scale_se", fit.scale_se.to_vec())?;
    d.set_item("misalignment", fit.misalignment.as_ref().map(matrix::<_>))?;
    d.set_item(
        "misalignment_se",
        fit.misalignment_se.as_ref().map(matrix::<_>),
    )?;
    d.set_item("k", matrix(&fit.k()))?;
    d.set_item("residual_rms", fit.residual_rms.to_vec())?;
    d.set_item("residual_dof", fit.residual_dof)?;
    d.set_item("windows", fit.windows)?;
    Ok(d)
}

/// Accelerometer calibration from static windows.
#[pyfunction]
#[pyo3(signature = (windows, orientations, gravity_m_s2, method))]
pub(crate) fn calibrate_six_position<'py>(
    py: Python<'py>,
    windows: Vec<PyReadonlyArray2<'py, f64>>,
    orientations: Vec<Bound<'py, PyAny>>,
    gravity_m_s2: f64,
    method: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let least = method_is_least_squares(method)?;
    if windows.len() != orientations.len() {
        return Err(error(format!(
            "{} windows but {} orientations",
            windows.len(),
            orientations.len()
        )));
    }
    let positions: Vec<AccelPosition> = windows
        .iter()
        .zip(&orientations)
        .enumerate()
        .map(|(i, (w, o))| {
            Ok(AccelPosition {
                orientation: orientation(o, i)?,
                stats: stats(i, w)?,
            })
        })
        .collect::<PyResult<_>>()?;
    let calibration = if least {
        least_squares(&positions, gravity_m_s2)
    } else {
        six_position(&positions, gravity_m_s2)
    }
    .map_err(error)?;
    let d = fit_dict(py, &calibration.fit)?;
    d.set_item("gravity_m_s2", calibration.gravity_m_s2)?;
    d.set_item("bias_mg", calibration.bias_mg().to_vec())?;
    Ok(d)
}

/// Gyroscope calibration from rate-table windows.
#[pyfunction]
#[pyo3(signature = (windows, rates_rad_s, orientations, latitude_rad, method))]
pub(crate) fn calibrate_rate_table<'py>(
    py: Python<'py>,
    windows: Vec<PyReadonlyArray2<'py, f64>>,
    rates_rad_s: Vec<f64>,
    orientations: Vec<Bound<'py, PyAny>>,
    latitude_rad: Option<f64>,
    method: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let least = method_is_least_squares(method)?;
    if windows.len() != orientations.len() || windows.len() != rates_rad_s.len() {
        return Err(error(format!(
            "{} windows, {} rates and {} orientations: give one of each per window",
            windows.len(),
            rates_rad_s.len(),
            orientations.len()
        )));
    }
    let table: Vec<RateWindow> = windows
        .iter()
        .zip(&orientations)
        .zip(&rates_rad_s)
        .enumerate()
        .map(|(i, ((w, o), &rate))| {
            Ok(RateWindow {
                orientation: orientation(o, i)?,
                rate_rad_s: rate,
                stats: stats(i, w)?,
            })
        })
        .collect::<PyResult<_>>()?;
    let earth = match latitude_rad {
        None => TableEarthRate::Ignore,
        Some(latitude_rad) => TableEarthRate::RemoveVertical { latitude_rad },
    };
    let calibration = if least {
        rate_table_least_squares(&table, earth)
    } else {
        rate_table(&table, earth)
    }
    .map_err(error)?;
    let d = fit_dict(py, &calibration.fit)?;
    d.set_item("bias_deg_h", calibration.bias_deg_h().to_vec())?;
    Ok(d)
}
