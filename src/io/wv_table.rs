//! A precomputed wavelet variance read from a table — as users of the R packages (simts `wvar`,
//! exported) have them: per row a scale (seconds or samples), the variance and its interval
//! bounds, optionally with a text column naming each row's axis.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::imu_log::ChannelId;
use crate::imu_log::Sensor;
use crate::io::error::IoError;
use crate::io::table::{NumericTable, RowFilter, read_filtered_columns, read_numeric_columns};
use crate::stochastic::wavelet::{WaveletVariance, WvKind, eta3_dof};

/// Columns every WV table has, besides the scale.
const VALUE_COLUMNS: [&str; 3] = ["variance", "ci_low", "ci_high"];

/// A WV table and how to read it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WvFileSpec {
    pub path: PathBuf,
    /// Sampling interval of the series the WV was computed from [s].
    pub dt_s: f64,
    /// Length of that series [samples].
    pub samples: usize,
    /// The scale column and whether it counts samples (else seconds).
    pub scale_column: String,
    pub scale_in_samples: bool,
    /// 1 − confidence level of the intervals.
    pub alpha: f64,
    /// The text column naming each row's axis, if the table holds several.
    pub axis_column: Option<String>,
    /// Each channel and its name in `axis_column` (one entry without it).
    pub axes: Vec<(ChannelId, String)>,
    /// SI value of the signal's unit, per sensor (gyro, accel); variances scale by its square.
    pub si_per_unit: [f64; 2],
}

/// Read the wavelet variance of every declared channel, in SI units squared.
///
/// # Errors
/// [`IoError`] for a missing column or file, a scale that is not a power of two samples, levels
/// out of order, or a variance outside its interval — naming the file line.
pub fn read_wv(spec: &WvFileSpec) -> Result<Vec<(ChannelId, WaveletVariance)>, IoError> {
    let mut wanted = vec![spec.scale_column.as_str()];
    wanted.extend(VALUE_COLUMNS);
    spec.axes
        .iter()
        .map(|(channel, name)| {
            let table = match &spec.axis_column {
                Some(column) => read_filtered_columns(
                    &spec.path,
                    &wanted,
                    &RowFilter {
                        column: column.clone(),
                        value: name.clone(),
                    },
                )?,
                None => read_numeric_columns(&spec.path, &wanted)?,
            };
            let k = match channel.sensor {
                Sensor::Gyro => spec.si_per_unit[0],
                Sensor::Accel => spec.si_per_unit[1],
            };
            Ok((*channel, to_wv(spec, &table, k * k)?))
        })
        .collect()
}

/// The rows of one channel as a classical WV with eta3 degrees of freedom.
fn to_wv(spec: &WvFileSpec, t: &NumericTable, si2: f64) -> Result<WaveletVariance, IoError> {
    let at = |row: usize, column: &str, message: String| {
        IoError::data(&spec.path, t.line_of(row), Some(column), message)
    };
    let n = spec.samples;
    let mut levels = Vec::new();
    for (row, &scale) in t.columns[0].iter().enumerate() {
        let samples = if spec.scale_in_samples {
            scale
        } else {
            scale / spec.dt_s
        };
        let j = samples.log2().round();
        if !(j >= 1.0 && (samples / j.exp2() - 1.0).abs() < 1e-6) {
            return Err(at(
                row,
                &spec.scale_column,
                format!(
                    "scale {scale} is {samples} samples, not a power of two ≥ 2 (Haar levels are 2^j samples)"
                ),
            ));
        }
        let j = j as u32;
        if levels.last().is_some_and(|&last| j <= last) {
            return Err(at(
                row,
                &spec.scale_column,
                "scales must increase from row to row".into(),
            ));
        }
        if (1usize << j) > n {
            return Err(at(
                row,
                &spec.scale_column,
                format!("scale of {samples} samples exceeds the series length {n}"),
            ));
        }
        let (v, lo, hi) = (t.columns[1][row], t.columns[2][row], t.columns[3][row]);
        if !(v > 0.0 && lo > 0.0 && lo <= v && v <= hi) {
            return Err(at(
                row,
                "variance",
                format!("need 0 < ci_low ≤ variance ≤ ci_high, found {lo}, {v}, {hi}"),
            ));
        }
        levels.push(j);
    }
    let scales: Vec<f64> = levels.iter().map(|&j| f64::from(j).exp2()).collect();
    let (coefficients, dof) = levels.iter().map(|&j| eta3_dof(n, j)).unzip();
    let si = |c: &Vec<f64>| c.iter().map(|x| x * si2).collect();
    Ok(WaveletVariance {
        kind: WvKind::Classical,
        n,
        levels,
        scales,
        variance: si(&t.columns[1]),
        ci_low: si(&t.columns[2]),
        ci_high: si(&t.columns[3]),
        coefficients,
        dof,
        alpha: spec.alpha,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::imu_log::Axis;

    fn spec(path: PathBuf, scale_in_samples: bool) -> WvFileSpec {
        WvFileSpec {
            path,
            dt_s: 0.01,
            samples: 1000,
            scale_column: if scale_in_samples { "tau" } else { "scale_s" }.into(),
            scale_in_samples,
            alpha: 0.05,
            axis_column: None,
            axes: vec![(
                ChannelId {
                    sensor: Sensor::Gyro,
                    axis: Axis::X,
                },
                String::new(),
            )],
            si_per_unit: [std::f64::consts::PI / 180.0, 9.80665],
        }
    }

    fn write(dir: &tempfile::TempDir, text: &str) -> PathBuf {
        let p = dir.path().join("wv.csv");
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn levels_dof_and_si_units_by_hand() {
        let dir = tempfile::tempdir().unwrap();
        let p = write(
            &dir,
            "scale_s,variance,ci_low,ci_high\n0.02,4,3,5\n0.08,1,0.5,2\n",
        );
        let wv = &read_wv(&spec(p, false)).unwrap()[0].1;
        // 0.02 s and 0.08 s at 100 Hz: 2 and 8 samples, levels 1 and 3.
        assert_eq!(wv.levels, vec![1, 3]);
        assert_eq!(wv.scales, vec![2.0, 8.0]);
        // M_j = N − 2^j + 1, η_j = M_j / 2^j.
        assert_eq!(wv.coefficients, vec![999, 993]);
        assert_eq!(wv.dof, vec![499.5, 993.0 / 8.0]);
        // (deg/s)² → (rad/s)².
        let k = (std::f64::consts::PI / 180.0).powi(2);
        assert!((wv.variance[0] - 4.0 * k).abs() < 1e-18);
        assert!((wv.ci_high[1] - 2.0 * k).abs() < 1e-18);
    }

    #[test]
    fn bad_rows_are_located() {
        let dir = tempfile::tempdir().unwrap();
        for (text, fragment) in [
            (
                "tau,variance,ci_low,ci_high\n2,4,3,5\n3,1,0.5,2\n",
                "wv.csv:3",
            ),
            (
                "tau,variance,ci_low,ci_high\n2,4,3,5\n3,1,0.5,2\n",
                "not a power of two",
            ),
            (
                "tau,variance,ci_low,ci_high\n4,4,3,5\n2,1,0.5,2\n",
                "scales must increase",
            ),
            (
                "tau,variance,ci_low,ci_high\n2,4,4.5,5\n",
                "0 < ci_low ≤ variance ≤ ci_high",
            ),
            (
                "tau,variance,ci_low,ci_high\n2048,4,3,5\n",
                "exceeds the series length 1000",
            ),
        ] {
            let e = read_wv(&spec(write(&dir, text), true))
                .unwrap_err()
                .to_string();
            assert!(e.contains(fragment), "{fragment:?} not in {e}");
        }
    }
}
