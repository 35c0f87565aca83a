//! The calibration results as the paper's Table 7: biases (m/s² and mg; deg/s and deg/h),
//! scale factors (ppm) with standard errors, and the largest misalignment (mrad).

use std::fmt::Write as _;

use super::CalibrationResult;
use crate::calibration::TriadFit;
use crate::io::artefact::{CsvTable, num};

/// One row per sensor axis: biases [SI, and mg or deg/h], scale factor [ppm] (NaN for the
/// static-window gyro bias).
pub(crate) struct Row {
    pub sensor: &'static str,
    pub axis: &'static str,
    pub bias_si: f64,
    pub bias_se_si: f64,
    pub bias: f64,
    pub bias_se: f64,
    pub unit: &'static str,
    pub scale_ppm: f64,
    pub scale_se_ppm: f64,
}

/// One calibrated sensor of a result: its name, its fit, and its bias and bias SE in the
/// display unit `unit` (mg for accelerometers, deg/h for gyroscopes).
struct SensorFit<'a> {
    name: &'static str,
    fit: &'a TriadFit,
    bias: [f64; 3],
    bias_se: [f64; 3],
    unit: &'static str,
}

/// The calibrated sensors of `r`: the accelerometers, then the gyroscopes.
fn sensors(r: &CalibrationResult) -> Vec<SensorFit<'_>> {
    let accel = r.accel.as_ref().map(|a| SensorFit {
        name: "accel",
        fit: &a.fit,
        bias: a.bias_mg(),
        bias_se: a.bias_se_mg(),
        unit: "mg",
    });
    let gyro = r.gyro.as_ref().map(|g| SensorFit {
        name: "gyro",
        fit: &g.fit,
        bias: g.bias_deg_h(),
        bias_se: g.bias_se_deg_h(),
        unit: "deg/h",
    });
    [accel, gyro].into_iter().flatten().collect()
}

/// The rows of the paper's Table 7: accelerometers, gyroscopes, then the static-window gyro
/// bias when estimated.
pub(crate) fn rows(r: &CalibrationResult) -> Vec<Row> {
    const AXES: [&str; 3] = ["x", "y", "z"];
    let mut out = Vec::new();
    for s in sensors(r) {
        let (ppm, ppm_se) = (s.fit.scale_ppm(), s.fit.scale_se_ppm());
        for k in 0..3 {
            out.push(Row {
                sensor: s.name,
                axis: AXES[k],
                bias_si: s.fit.bias[k],
                bias_se_si: s.fit.bias_se[k],
                bias: s.bias[k],
                bias_se: s.bias_se[k],
                unit: s.unit,
                scale_ppm: ppm[k],
                scale_se_ppm: ppm_se[k],
            });
        }
    }
    if let Some(g) = &r.gyro_static {
        let (dh, dh_se) = (g.bias_deg_h(), g.bias_se.map(|x| x.to_degrees() * 3600.0));
        for k in 0..3 {
            out.push(Row {
                sensor: "gyro (static window)",
                axis: AXES[k],
                bias_si: g.bias[k],
                bias_se_si: g.bias_se[k],
                bias: dh[k],
                bias_se: dh_se[k],
                unit: "deg/h",
                scale_ppm: f64::NAN,
                scale_se_ppm: f64::NAN,
            });
        }
    }
    out
}

/// `calibration.csv`: sensor, axis, bias in SI and in mg / deg/h with standard errors, scale
/// factor in ppm.
pub(super) fn table(r: &CalibrationResult) -> CsvTable {
    let mut t = CsvTable::new(&[
        "sensor",
        "axis",
        "bias_si",
        "bias_se_si",
        "si_unit",
        "bias",
        "bias_se",
        "unit",
        "scale_ppm",
        "scale_se_ppm",
    ]);
    for row in rows(r) {
        t.push(vec![
            row.sensor.into(),
            row.axis.into(),
            num(row.bias_si),
            num(row.bias_se_si),
            if row.sensor.starts_with("gyro") {
                "rad/s"
            } else {
                "m/s^2"
            }
            .into(),
            num(row.bias),
            num(row.bias_se),
            row.unit.into(),
            num(row.scale_ppm),
            num(row.scale_se_ppm),
        ]);
    }
    t
}

/// The text table for the run summary.
pub(super) fn text(r: &CalibrationResult) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "  calibration (local gravity {:.6} m/s^2; like the paper's Table 7):",
        r.gravity_m_s2
    );
    for row in rows(r) {
        let si_unit = if row.sensor.starts_with("gyro") {
            "deg/s"
        } else {
            "m/s^2"
        };
        let si_shown = if row.sensor.starts_with("gyro") {
            row.bias_si.to_degrees()
        } else {
            row.bias_si
        };
        let _ = writeln!(
            t,
            "    {:<5} {}  bias {:+.6} {si_unit} ({:+.4} ± {:.4} {}){}",
            row.sensor,
            row.axis,
            si_shown,
            row.bias,
            row.bias_se,
            row.unit,
            if row.scale_ppm.is_nan() {
                String::new()
            } else {
                format!(
                    "   scale factor {:+.1} ± {:.1} ppm",
                    row.scale_ppm, row.scale_se_ppm
                )
            }
        );
    }
    for s in sensors(r) {
        let Some(m) = s.fit.misalignment_mrad() else {
            continue;
        };
        let _ = writeln!(
            t,
            "    {} misalignment (mrad, off-diagonal): [{:+.3} {:+.3}; {:+.3} {:+.3}; {:+.3} {:+.3}]",
            s.name,
            m[(0, 1)],
            m[(0, 2)],
            m[(1, 0)],
            m[(1, 2)],
            m[(2, 0)],
            m[(2, 1)]
        );
    }
    t
}
