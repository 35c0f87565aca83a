//! Estimating a unit's corrections from its calibration run: the windows of a recorded run
//! (in the calibration log or in files of their own) or of a simulated one, the six-position
//! accelerometer fit, the rate-table gyro fit and the static gyro bias.

use std::ops::Range;

use super::{CalibrateError, CalibrationResult};
use crate::calibration::accelerometer::{AccelPosition, least_squares, six_position};
use crate::calibration::gyroscope::{
    EarthRateRemoval, RateWindow, TableEarthRate, rate_table, rate_table_least_squares, static_bias,
};
use crate::calibration::{CalibrationError, FitMethod, Orientation, WindowStats};
use crate::config::pipeline::{CalibrationSource, CalibrationSpec};
use crate::imu_log::{ImuLog, Sensor};
use crate::io::imu::read_imu;
use crate::sim::calibration::simulate_calibration_run;

/// One window in samples of the calibration log.
struct Window {
    orientation: Orientation,
    table_rate_rad_s: f64,
    samples: Range<usize>,
}

/// Run the calibration of one unit.
pub(super) fn estimate(spec: &CalibrationSpec) -> Result<CalibrationResult, CalibrateError> {
    let (log, windows, gyro_static) = match &spec.source {
        CalibrationSource::Simulated(run) => {
            let sim = simulate_calibration_run(run);
            let windows = sim
                .windows
                .iter()
                .map(|w| Window {
                    orientation: w.orientation,
                    table_rate_rad_s: w.table_rate_rad_s,
                    samples: w.samples.clone(),
                })
                .collect();
            (sim.log, windows, None)
        }
        CalibrationSource::File {
            spec: file,
            windows: declared,
            static_gyro,
        } => {
            let (base, _) = read_imu(file)?;
            // Windows with a file of their own become ranges of that file appended to `log`
            // (windows of the calibration log itself are checked against `base`).
            let mut log = base.clone();
            let mut windows = Vec::new();
            let mut gyro_static_range = None;
            let all = declared
                .iter()
                .map(|w| (w, false))
                .chain(static_gyro.iter().map(|g| (&g.window, true)));
            for (w, is_static_gyro) in all {
                let what = if w.rate_rad_s == 0.0 {
                    w.orientation.to_string()
                } else {
                    format!(
                        "{} at {:.3} deg/s",
                        w.orientation,
                        w.rate_rad_s.to_degrees()
                    )
                };
                let range = match &w.path {
                    None => samples(&base, w.window_s.expect("validated"), &what)?,
                    Some(path) => {
                        let mut own = (**file).clone();
                        own.path = path.clone();
                        let (part, _) = read_imu(&own)?;
                        let r = match w.window_s {
                            Some(ws) => samples(&part, ws, &what)?,
                            None => 0..part.len(),
                        };
                        let offset = log.len();
                        append(&mut log, &part);
                        (offset + r.start)..(offset + r.end)
                    }
                };
                if is_static_gyro {
                    gyro_static_range = Some(range);
                } else {
                    windows.push(Window {
                        orientation: w.orientation,
                        table_rate_rad_s: w.rate_rad_s,
                        samples: range,
                    });
                }
            }
            let gyro_static = match (static_gyro, gyro_static_range) {
                (Some(g), Some(range)) => {
                    let stats = WindowStats::from_log(&log, Sensor::Gyro, range)?;
                    let earth = match (spec.remove_earth_rate, spec.latitude_rad, g.heading_rad) {
                        (true, Some(latitude_rad), Some(h)) => EarthRateRemoval::Full {
                            latitude_rad,
                            body_to_ned: g.window.orientation.body_to_ned(h),
                        },
                        (true, Some(latitude_rad), None) => EarthRateRemoval::VerticalOnly {
                            latitude_rad,
                            orientation: g.window.orientation,
                        },
                        _ => EarthRateRemoval::None,
                    };
                    Some(static_bias(&stats, &earth)?)
                }
                _ => None,
            };
            (log, windows, gyro_static)
        }
    };
    let has = |sensor| log.channels.iter().any(|c| c.id.sensor == sensor);
    let static_windows: Vec<&Window> = windows
        .iter()
        .filter(|w| w.table_rate_rad_s == 0.0)
        .collect();
    let rate_windows: Vec<&Window> = windows
        .iter()
        .filter(|w| w.table_rate_rad_s != 0.0)
        .collect();

    let accel = if has(Sensor::Accel) && !static_windows.is_empty() {
        let positions = static_windows
            .iter()
            .map(|w| {
                Ok(AccelPosition {
                    orientation: w.orientation,
                    stats: WindowStats::from_log(&log, Sensor::Accel, w.samples.clone())?,
                })
            })
            .collect::<Result<Vec<_>, CalibrationError>>()?;
        Some(match spec.method {
            FitMethod::ClosedForm => six_position(&positions, spec.gravity_m_s2)?,
            FitMethod::LeastSquares => least_squares(&positions, spec.gravity_m_s2)?,
        })
    } else {
        None
    };
    let gyro = if has(Sensor::Gyro) && !rate_windows.is_empty() {
        let rates = rate_windows
            .iter()
            .map(|w| {
                Ok(RateWindow {
                    orientation: w.orientation,
                    rate_rad_s: w.table_rate_rad_s,
                    stats: WindowStats::from_log(&log, Sensor::Gyro, w.samples.clone())?,
                })
            })
            .collect::<Result<Vec<_>, CalibrationError>>()?;
        let earth = match (spec.remove_earth_rate, spec.latitude_rad) {
            (true, Some(latitude_rad)) => TableEarthRate::RemoveVertical { latitude_rad },
            _ => TableEarthRate::Ignore,
        };
        Some(match spec.method {
            FitMethod::ClosedForm => rate_table(&rates, earth)?,
            FitMethod::LeastSquares => rate_table_least_squares(&rates, earth)?,
        })
    } else {
        None
    };
    Ok(CalibrationResult {
        gravity_m_s2: spec.gravity_m_s2,
        accel,
        gyro,
        gyro_static,
    })
}

/// The sample range of a window [s from the first sample].
fn samples(log: &ImuLog, w: [f64; 2], what: &str) -> Result<Range<usize>, CalibrateError> {
    let duration_s = log.duration_s();
    let (a, b) = (
        (w[0] / log.dt_s).round() as usize,
        (w[1] / log.dt_s).round() as usize,
    );
    if w[1] > duration_s + 0.5 * log.dt_s || b > log.len() {
        return Err(CalibrateError::Window {
            what: what.to_owned(),
            window: w,
            duration_s,
        });
    }
    Ok(a..b)
}

/// Append the samples of `part` to `log` (channel by channel; the timebase is not used for
/// calibration windows, which are sample ranges).
fn append(log: &mut ImuLog, part: &ImuLog) {
    for (c, p) in log.channels.iter_mut().zip(&part.channels) {
        c.values.extend_from_slice(&p.values);
    }
}
