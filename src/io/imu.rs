//! IMU logs from files: declared columns and units → an SI [`ImuLog`] in the body FRD frame,
//! after the checks and repairs of [`IngestPolicy`], each of which is counted in the
//! [`IngestReport`] (nothing is dropped silently).

use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use crate::imu_log::{Axis, Channel, ChannelId, ImuLog, Sensor, Timebase};
use crate::io::error::IoError;
use crate::io::table::{NumericTable, read_numeric_columns};

/// Seconds in one GPS week.
const SECONDS_PER_WEEK: f64 = 604_800.0;

/// Gaps are intervals longer than this many nominal sampling intervals.
pub const GAP_FACTOR: f64 = 1.5;

/// Default plausible range of a gyro sample, ±70 rad/s (±4011 deg/s): just above the widest
/// full-scale range of real IMU gyros (±4000 deg/s); a larger value is a corrupted word (a bit
/// flip in an exponent, a unit mix-up), not a measurement.
pub const DEFAULT_GYRO_RANGE_SI: f64 = 70.0;

/// Default plausible range of an accelerometer sample, ±4000 m/s² (±408 g): just above the
/// widest full-scale range of real IMU accelerometers (±400 g high-g parts).
pub const DEFAULT_ACCEL_RANGE_SI: f64 = 4000.0;

/// Where the sample times come from.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum TimeSpec {
    /// No time column: uniform sampling at the declared rate.
    Rate { rate_hz: f64 },
    /// One column of seconds.
    Seconds { column: String },
    /// GPS week and seconds of week; times become seconds since the GPS epoch.
    GpsWeek { week: String, seconds: String },
}

/// The columns of one sensor and how to turn them into SI rates.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SensorColumns {
    /// (axis, column name) pairs; any subset of x, y, z.
    pub columns: Vec<(Axis, String)>,
    /// SI value of one unit of the file (e.g. π/180 for `deg/s`, 9.80665 for `g`).
    pub scale: f64,
    /// The file holds increments (rad, m/s) per sample rather than rates.
    pub increments: bool,
    /// Largest plausible magnitude of a sample as a rate [rad/s or m/s²] (increments are
    /// divided by the nominal interval first); see [`RangePolicy`].
    pub range_si: f64,
}

/// What to do with rows whose sensor values repeat the previous row exactly.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DuplicatePolicy {
    /// Keep them (they are counted and reported). Quantised static logs repeat by chance.
    Keep,
    /// Remove them (drive0708's logger writes some samples twice).
    Drop,
    /// Stop with the line of the first one.
    Error,
}

/// What to do with NaN or infinite values.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum NonFinitePolicy {
    /// Remove the rows that hold them (counted).
    Drop,
    /// Stop with the line and column of the first one.
    Error,
}

/// What to do with samples outside their sensor's plausible range
/// ([`SensorColumns::range_si`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RangePolicy {
    /// Stop with the line, column and value of the first one.
    Error,
    /// Remove the rows that hold them (counted).
    Drop,
    /// Keep them, counted and located in the checks (later stages then refuse any statistic
    /// they make non-finite).
    Flag,
}

/// What to do with intervals longer than [`GAP_FACTOR`] sampling intervals.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GapPolicy {
    /// Keep the samples; gaps are counted and reported.
    Keep,
    /// Stop with the line of the first gap.
    Error,
}

/// Checks and repairs applied while ingesting.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct IngestPolicy {
    pub duplicates: DuplicatePolicy,
    pub nonfinite: NonFinitePolicy,
    pub out_of_range: RangePolicy,
    pub gaps: GapPolicy,
    /// Fewest samples the requested analyses can work with.
    pub min_samples: usize,
}

/// Everything needed to read one IMU file.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ImuFileSpec {
    pub path: PathBuf,
    pub time: TimeSpec,
    /// Added to every time stamp [s] (e.g. −0.125 s logging delay of drive0708).
    pub time_offset_s: f64,
    /// Nominal rate [Hz] when declared alongside a time column (else the median interval).
    pub rate_hz: Option<f64>,
    pub gyro: Option<SensorColumns>,
    pub accel: Option<SensorColumns>,
    /// IMU → body FRD rotation C: x_body = C · x_imu (applied to full 3-axis sensors).
    pub rotation: Option<Matrix3<f64>>,
    pub policy: IngestPolicy,
}

/// What ingestion found and repaired; part of every run summary.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IngestReport {
    pub path: PathBuf,
    pub rows_read: usize,
    pub samples_kept: usize,
    /// Rows whose sensor values equal the previous row's.
    pub duplicate_rows: usize,
    pub duplicates_dropped: usize,
    /// First line (1-based) of a duplicate, if any.
    pub first_duplicate_line: Option<usize>,
    pub nonfinite_rows_dropped: usize,
    /// Samples (cells) outside their sensor's plausible range.
    #[serde(default)]
    pub out_of_range_samples: usize,
    /// Rows removed for holding one (`out_of_range = "drop"`).
    #[serde(default)]
    pub out_of_range_rows_dropped: usize,
    /// The first sample outside its range, if any.
    #[serde(default)]
    pub first_out_of_range: Option<OutOfRange>,
    /// Intervals longer than `GAP_FACTOR` nominal intervals.
    pub gaps: usize,
    /// Longest interval between kept samples [s].
    pub max_interval_s: f64,
    /// Shortest interval between kept samples [s].
    pub min_interval_s: f64,
    pub first_gap_line: Option<usize>,
    /// Nominal sampling interval [s].
    pub dt_s: f64,
    pub duration_s: f64,
}

/// Where a sample outside its plausible range was found.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OutOfRange {
    /// 1-based line of the file (row for Parquet).
    pub line: usize,
    pub column: String,
    /// The value as a rate and the range it exceeds, in `unit`.
    pub value_si: f64,
    pub range_si: f64,
    /// `rad/s` or `m/s^2`.
    pub unit: String,
}

/// Read, check, scale and rotate one IMU file.
pub fn read_imu(spec: &ImuFileSpec) -> Result<(ImuLog, IngestReport), IoError> {
    let path = spec.path.as_path();
    let sensors: Vec<(Sensor, &SensorColumns)> = [
        (Sensor::Gyro, spec.gyro.as_ref()),
        (Sensor::Accel, spec.accel.as_ref()),
    ]
    .into_iter()
    .filter_map(|(s, c)| c.map(|c| (s, c)))
    .collect();
    if sensors.iter().all(|(_, c)| c.columns.is_empty()) {
        return Err(IoError::file(
            path,
            "no gyro or accel columns were declared",
        ));
    }

    let time_cols: Vec<&str> = match &spec.time {
        TimeSpec::Rate { .. } => vec![],
        TimeSpec::Seconds { column } => vec![column.as_str()],
        TimeSpec::GpsWeek { week, seconds } => vec![week.as_str(), seconds.as_str()],
    };
    let mut ids = Vec::new();
    let mut wanted: Vec<&str> = time_cols.clone();
    for (sensor, cols) in &sensors {
        for (axis, name) in &cols.columns {
            ids.push(ChannelId {
                sensor: *sensor,
                axis: *axis,
            });
            wanted.push(name.as_str());
        }
    }
    let table = read_numeric_columns(path, &wanted)?;
    let rows_read = table.rows();
    let n_time = time_cols.len();

    let times = match &spec.time {
        TimeSpec::Rate { .. } => None,
        TimeSpec::Seconds { .. } => Some(table.columns[0].clone()),
        TimeSpec::GpsWeek { .. } => Some(
            table.columns[0]
                .iter()
                .zip(&table.columns[1])
                .map(|(w, s)| w * SECONDS_PER_WEEK + s)
                .collect::<Vec<f64>>(),
        ),
    };

    let limits = column_limits(spec, &sensors, times.as_deref())?;
    let keep = select_rows(spec, &table, n_time, &wanted, &limits)?;
    let kept_rows: Vec<usize> = (0..rows_read).filter(|&r| keep.keep[r]).collect();

    // Timebase and nominal interval.
    let (time, dt_s, intervals) = match (&spec.time, times) {
        (TimeSpec::Rate { rate_hz }, _) => {
            let dt = 1.0 / rate_hz;
            (
                Timebase::Uniform {
                    t0_s: spec.time_offset_s,
                    dt_s: dt,
                },
                dt,
                None,
            )
        }
        (_, Some(t)) => {
            let stamps: Vec<f64> = kept_rows
                .iter()
                .map(|&r| t[r] + spec.time_offset_s)
                .collect();
            for w in 1..stamps.len() {
                if stamps[w] <= stamps[w - 1] {
                    return Err(IoError::data(
                        path,
                        table.line_of(kept_rows[w]),
                        Some(time_cols[n_time - 1]),
                        format!(
                            "time {:.6} s does not increase after {:.6} s on line {}",
                            stamps[w],
                            stamps[w - 1],
                            table.line_of(kept_rows[w - 1])
                        ),
                    ));
                }
            }
            let diffs: Vec<f64> = stamps.windows(2).map(|w| w[1] - w[0]).collect();
            let dt = match spec.rate_hz {
                Some(r) => 1.0 / r,
                None => median(&diffs).ok_or_else(|| {
                    IoError::file(path, "needs at least two samples to know its sampling rate")
                })?,
            };
            (Timebase::Stamped(stamps), dt, Some(diffs))
        }
        (_, None) => unreachable!("a time column was requested"),
    };

    // Gaps.
    let (mut gaps, mut first_gap_line) = (0, None);
    let (mut min_iv, mut max_iv) = (dt_s, dt_s);
    if let Some(diffs) = &intervals {
        min_iv = f64::INFINITY;
        max_iv = 0.0;
        for (k, &d) in diffs.iter().enumerate() {
            min_iv = min_iv.min(d);
            max_iv = max_iv.max(d);
            if d > GAP_FACTOR * dt_s {
                gaps += 1;
                let line = table.line_of(kept_rows[k + 1]);
                first_gap_line.get_or_insert(line);
                if spec.policy.gaps == GapPolicy::Error {
                    return Err(IoError::data(
                        path,
                        line,
                        None,
                        format!(
                            "gap of {:.4} s before this sample, more than {GAP_FACTOR} sampling \
                             intervals of {:.4} s (set `gaps = \"keep\"` to accept and count gaps)",
                            d, dt_s
                        ),
                    ));
                }
            }
        }
    }

    if kept_rows.len() < spec.policy.min_samples {
        return Err(IoError::file(
            path,
            format!(
                "has {} usable samples; the requested analyses need at least {}",
                kept_rows.len(),
                spec.policy.min_samples
            ),
        ));
    }

    // SI scaling, increments → rates, rotation.
    let mut channels: Vec<Channel> = Vec::with_capacity(ids.len());
    let mut col = n_time;
    for (sensor, cols) in &sensors {
        for (axis, _) in &cols.columns {
            let raw = &table.columns[col];
            col += 1;
            let values: Vec<f64> = kept_rows
                .iter()
                .enumerate()
                .map(|(k, &r)| {
                    let v = raw[r] * cols.scale;
                    if cols.increments {
                        let dt = match (&intervals, k) {
                            (Some(d), k) if k > 0 => d[k - 1],
                            _ => dt_s,
                        };
                        v / dt
                    } else {
                        v
                    }
                })
                .collect();
            channels.push(Channel {
                id: ChannelId {
                    sensor: *sensor,
                    axis: *axis,
                },
                values,
            });
        }
    }
    if let Some(c) = &spec.rotation {
        for sensor in [Sensor::Gyro, Sensor::Accel] {
            rotate_sensor(path, &mut channels, sensor, c)?;
        }
    }

    let log = ImuLog {
        time,
        dt_s,
        channels,
    };
    let report = IngestReport {
        path: spec.path.clone(),
        rows_read,
        samples_kept: kept_rows.len(),
        duplicate_rows: keep.duplicates,
        duplicates_dropped: if spec.policy.duplicates == DuplicatePolicy::Drop {
            keep.duplicates
        } else {
            0
        },
        first_duplicate_line: keep.first_duplicate_line,
        nonfinite_rows_dropped: keep.nonfinite,
        out_of_range_samples: keep.out_of_range,
        out_of_range_rows_dropped: keep.out_of_range_dropped,
        first_out_of_range: keep.first_out_of_range,
        gaps,
        max_interval_s: max_iv,
        min_interval_s: min_iv,
        first_gap_line,
        dt_s,
        duration_s: log.duration_s(),
    };
    Ok((log, report))
}

/// Which rows survive the duplicate, non-finite and range checks.
struct RowSelection {
    keep: Vec<bool>,
    duplicates: usize,
    first_duplicate_line: Option<usize>,
    nonfinite: usize,
    out_of_range: usize,
    out_of_range_dropped: usize,
    first_out_of_range: Option<OutOfRange>,
}

/// The range check of one sensor column: |raw · `to_rate`| ≤ `range_si`.
struct ColumnLimit {
    sensor: Sensor,
    /// SI rate per file unit: the scale, divided by the nominal interval for increments.
    to_rate: f64,
    range_si: f64,
}

/// The range check of every sensor column, in table order. Increments are compared as rates
/// over the nominal interval: the declared rate, else the median interval of the time column.
fn column_limits(
    spec: &ImuFileSpec,
    sensors: &[(Sensor, &SensorColumns)],
    times: Option<&[f64]>,
) -> Result<Vec<ColumnLimit>, IoError> {
    let declared = match spec.time {
        TimeSpec::Rate { rate_hz } => Some(rate_hz),
        _ => spec.rate_hz,
    };
    let mut nominal_dt = None;
    let mut limits = Vec::new();
    for (sensor, cols) in sensors {
        let to_rate = if cols.increments {
            let dt = match (declared, nominal_dt) {
                (Some(rate), _) => 1.0 / rate,
                (None, Some(dt)) => dt,
                (None, None) => {
                    let t = times.unwrap_or_default();
                    let diffs: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
                    let dt = median(&diffs).filter(|d| *d > 0.0).ok_or_else(|| {
                        IoError::file(
                            &spec.path,
                            "needs at least two increasing time stamps to turn increments into rates",
                        )
                    })?;
                    *nominal_dt.insert(dt)
                }
            };
            cols.scale / dt
        } else {
            cols.scale
        };
        for _ in &cols.columns {
            limits.push(ColumnLimit {
                sensor: *sensor,
                to_rate,
                range_si: cols.range_si,
            });
        }
    }
    Ok(limits)
}

fn select_rows(
    spec: &ImuFileSpec,
    table: &NumericTable,
    n_time: usize,
    names: &[&str],
    limits: &[ColumnLimit],
) -> Result<RowSelection, IoError> {
    let path = spec.path.as_path();
    let rows = table.rows();
    let sensor_cols = &table.columns[n_time..];
    let mut sel = RowSelection {
        keep: vec![true; rows],
        duplicates: 0,
        first_duplicate_line: None,
        nonfinite: 0,
        out_of_range: 0,
        out_of_range_dropped: 0,
        first_out_of_range: None,
    };
    for r in 0..rows {
        if let Some(c) = table.columns.iter().position(|c| !c[r].is_finite()) {
            match spec.policy.nonfinite {
                NonFinitePolicy::Error => {
                    return Err(IoError::data(
                        path,
                        table.line_of(r),
                        Some(names[c]),
                        format!(
                            "value {} is not finite (set `nonfinite = \"drop\"` to remove such rows)",
                            table.columns[c][r]
                        ),
                    ));
                }
                NonFinitePolicy::Drop => {
                    sel.keep[r] = false;
                    sel.nonfinite += 1;
                    continue;
                }
            }
        }
        let mut outside = false;
        for (k, (c, limit)) in sensor_cols.iter().zip(limits).enumerate() {
            let value_si = c[r] * limit.to_rate;
            if value_si.abs() <= limit.range_si {
                continue;
            }
            outside = true;
            sel.out_of_range += 1;
            let column = names[n_time + k];
            if spec.policy.out_of_range == RangePolicy::Error {
                let unit = limit.sensor.si_unit();
                let shown = if limit.to_rate == 1.0 {
                    format!("{value_si:e} {unit}")
                } else {
                    format!("{:e} ({value_si:e} {unit})", c[r])
                };
                return Err(IoError::data(
                    path,
                    table.line_of(r),
                    Some(column),
                    format!(
                        "value {shown} is outside the plausible {} range \
                         ±{} {unit}: a corrupted word or a wrong unit? (declare the sensor's \
                         range with `range = \"±… {unit}\"` in `{} = {{ … }}` to widen it, or \
                         set `out_of_range = \"drop\"` or `\"flag\"` to remove or keep and \
                         count such rows)",
                        limit.sensor.name(),
                        limit.range_si,
                        limit.sensor.name(),
                    ),
                ));
            }
            sel.first_out_of_range.get_or_insert_with(|| OutOfRange {
                line: table.line_of(r),
                column: column.to_owned(),
                value_si,
                range_si: limit.range_si,
                unit: limit.sensor.si_unit().to_owned(),
            });
        }
        if outside && spec.policy.out_of_range == RangePolicy::Drop {
            sel.keep[r] = false;
            sel.out_of_range_dropped += 1;
            continue;
        }
        if r > 0 && sensor_cols.iter().all(|c| c[r] == c[r - 1]) {
            sel.duplicates += 1;
            let line = table.line_of(r);
            sel.first_duplicate_line.get_or_insert(line);
            match spec.policy.duplicates {
                DuplicatePolicy::Error => {
                    return Err(IoError::data(
                        path,
                        line,
                        None,
                        "sensor values repeat the previous row exactly (set `duplicates = \"drop\"` \
                         to remove such rows, or `\"keep\"` to keep and count them)",
                    ));
                }
                DuplicatePolicy::Drop => sel.keep[r] = false,
                DuplicatePolicy::Keep => {}
            }
        }
    }
    Ok(sel)
}

/// Apply x_body = C · x_imu to a sensor's three channels; a sensor with only some axes cannot
/// be rotated.
fn rotate_sensor(
    path: &Path,
    channels: &mut [Channel],
    sensor: Sensor,
    c: &Matrix3<f64>,
) -> Result<(), IoError> {
    let idx: Vec<Option<usize>> = Axis::ALL
        .iter()
        .map(|&axis| {
            channels
                .iter()
                .position(|ch| ch.id == ChannelId { sensor, axis })
        })
        .collect();
    match idx.iter().filter(|i| i.is_some()).count() {
        0 => Ok(()),
        3 => {
            let [ix, iy, iz] = [idx[0].unwrap(), idx[1].unwrap(), idx[2].unwrap()];
            for k in 0..channels[ix].values.len() {
                let v = Vector3::new(
                    channels[ix].values[k],
                    channels[iy].values[k],
                    channels[iz].values[k],
                );
                let b = c * v;
                channels[ix].values[k] = b.x;
                channels[iy].values[k] = b.y;
                channels[iz].values[k] = b.z;
            }
            Ok(())
        }
        _ => Err(IoError::file(
            path,
            format!(
                "a rotation to body FRD needs all three {} axes, but only some are declared",
                sensor.name()
            ),
        )),
    }
}

/// Median of a slice (None when empty).
fn median(values: &[f64]) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    let mut v = values.to_vec();
    let mid = v.len() / 2;
    let (_, m, _) = v.select_nth_unstable_by(mid, f64::total_cmp);
    Some(*m)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(path: PathBuf, time: TimeSpec) -> ImuFileSpec {
        ImuFileSpec {
            path,
            time,
            time_offset_s: 0.0,
            rate_hz: None,
            gyro: Some(SensorColumns {
                columns: vec![(Axis::X, "g".into())],
                scale: 1f64.to_radians(),
                increments: false,
                range_si: DEFAULT_GYRO_RANGE_SI,
            }),
            accel: None,
            rotation: None,
            policy: IngestPolicy {
                duplicates: DuplicatePolicy::Keep,
                nonfinite: NonFinitePolicy::Error,
                out_of_range: RangePolicy::Error,
                gaps: GapPolicy::Error,
                min_samples: 2,
            },
        }
    }

    fn file(dir: &tempfile::TempDir, text: &str) -> PathBuf {
        let p = dir.path().join("log.csv");
        std::fs::write(&p, text).unwrap();
        p
    }

    fn seconds() -> TimeSpec {
        TimeSpec::Seconds { column: "t".into() }
    }

    #[test]
    fn increments_become_rates_over_their_own_interval() {
        // 0.1 deg over 0.01 s = 10 deg/s; 0.3 deg over the next 0.02 s (a kept gap) = 15 deg/s.
        let dir = tempfile::tempdir().unwrap();
        let p = file(&dir, "t,g\n0.00,0.1\n0.01,0.1\n0.03,0.3\n0.04,0.1\n");
        let mut s = spec(p, seconds());
        s.rate_hz = Some(100.0);
        s.policy.gaps = GapPolicy::Keep;
        s.gyro.as_mut().unwrap().increments = true;
        let (log, report) = read_imu(&s).unwrap();
        let v: Vec<f64> = log.channels[0]
            .values
            .iter()
            .map(|r| r.to_degrees())
            .collect();
        for (got, want) in v.iter().zip([10.0, 10.0, 15.0, 10.0]) {
            assert!((got - want).abs() < 1e-9, "{v:?}");
        }
        assert_eq!(report.gaps, 1);
        assert_eq!(report.first_gap_line, Some(4));
        assert!((report.max_interval_s - 0.02).abs() < 1e-12);
    }

    #[test]
    fn gaps_stop_the_run_unless_kept() {
        let dir = tempfile::tempdir().unwrap();
        let p = file(&dir, "t,g\n0.00,1\n0.01,2\n0.03,3\n0.04,4\n0.05,5\n");
        let e = read_imu(&spec(p, seconds())).unwrap_err().to_string();
        // Median interval 0.01 s; 0.02 s > 1.5 × 0.01 s before line 4.
        assert!(e.contains("log.csv:4: gap of 0.0200 s"), "{e}");
    }

    #[test]
    fn time_must_increase() {
        let dir = tempfile::tempdir().unwrap();
        let p = file(&dir, "t,g\n0.00,1\n0.01,2\n0.01,3\n");
        let e = read_imu(&spec(p, seconds())).unwrap_err().to_string();
        assert!(
            e.contains("log.csv:4 (column `t`): time 0.010000 s does not increase"),
            "{e}"
        );
    }

    #[test]
    fn non_finite_values_stop_or_are_dropped_and_counted() {
        let dir = tempfile::tempdir().unwrap();
        let p = file(&dir, "t,g\n0.00,1\n0.01,NaN\n0.02,3\n0.03,inf\n0.04,5\n");
        let mut s = spec(p, seconds());
        s.policy.gaps = GapPolicy::Keep;
        let e = read_imu(&s).unwrap_err().to_string();
        assert!(
            e.contains("log.csv:3 (column `g`): value NaN is not finite"),
            "{e}"
        );
        s.policy.nonfinite = NonFinitePolicy::Drop;
        let (log, report) = read_imu(&s).unwrap();
        assert_eq!(report.nonfinite_rows_dropped, 2);
        assert_eq!(log.len(), 3);
    }

    #[test]
    fn samples_beyond_the_plausible_range_stop_or_are_dropped_or_flagged() {
        // Line 4 holds a corrupted word (1e308 deg/s); 100 deg/s on line 3 is well inside the
        // default ±70 rad/s (±4011 deg/s).
        let dir = tempfile::tempdir().unwrap();
        let p = file(&dir, "g\n0.1\n100\n1e308\n0.1\n0.2\n");
        let mut s = spec(p, TimeSpec::Rate { rate_hz: 100.0 });
        let e = read_imu(&s).unwrap_err().to_string();
        assert!(
            e.contains("log.csv:4 (column `g`): value 1e308 (1.7453292519943295e306 rad/s) is outside the plausible gyro range ±70 rad/s"),
            "{e}"
        );
        assert!(e.contains("`out_of_range = \"drop\"`"), "{e}");

        s.policy.out_of_range = RangePolicy::Drop;
        let (log, r) = read_imu(&s).unwrap();
        let deg = 1f64.to_radians();
        assert_eq!(
            log.channels[0].values,
            vec![0.1 * deg, 100.0 * deg, 0.1 * deg, 0.2 * deg]
        );
        assert_eq!(
            (r.out_of_range_samples, r.out_of_range_rows_dropped),
            (1, 1)
        );

        s.policy.out_of_range = RangePolicy::Flag;
        let (log, r) = read_imu(&s).unwrap();
        assert_eq!(log.channels[0].values.len(), 5);
        assert_eq!(
            (r.out_of_range_samples, r.out_of_range_rows_dropped),
            (1, 0)
        );
        let o = r.first_out_of_range.unwrap();
        assert_eq!(
            (o.line, o.column.as_str(), o.unit.as_str()),
            (4, "g", "rad/s")
        );
        assert_eq!((o.value_si, o.range_si), (1e308 * deg, 70.0));
    }

    #[test]
    fn the_range_of_increments_applies_to_their_rate() {
        // 0.6 deg per 0.01 s is 60 deg/s: inside ±100 deg/s, outside ±50 deg/s (line 3).
        let dir = tempfile::tempdir().unwrap();
        let p = file(&dir, "g\n0.1\n0.6\n0.1\n");
        let mut s = spec(p, TimeSpec::Rate { rate_hz: 100.0 });
        let g = s.gyro.as_mut().unwrap();
        g.increments = true;
        g.range_si = 100f64.to_radians();
        assert!(read_imu(&s).is_ok());
        s.gyro.as_mut().unwrap().range_si = 50f64.to_radians();
        let e = read_imu(&s).unwrap_err().to_string();
        assert!(e.contains("log.csv:3 (column `g`): value 6e-1"), "{e}");
    }

    #[test]
    fn repeated_rows_are_kept_dropped_or_refused() {
        let dir = tempfile::tempdir().unwrap();
        let p = file(&dir, "g\n1\n2\n2\n3\n3\n3\n");
        let mut s = spec(p, TimeSpec::Rate { rate_hz: 10.0 });
        let (log, report) = read_imu(&s).unwrap();
        assert_eq!((report.duplicate_rows, log.len()), (3, 6));
        assert_eq!(report.first_duplicate_line, Some(4));
        s.policy.duplicates = DuplicatePolicy::Drop;
        let (log, report) = read_imu(&s).unwrap();
        assert_eq!((report.duplicates_dropped, log.len()), (3, 3));
        s.policy.duplicates = DuplicatePolicy::Error;
        let e = read_imu(&s).unwrap_err().to_string();
        assert!(e.contains("log.csv:4: sensor values repeat"), "{e}");
    }

    #[test]
    fn too_few_samples_for_the_analyses() {
        let dir = tempfile::tempdir().unwrap();
        let p = file(&dir, "g\n1\n2\n3\n");
        let mut s = spec(p, TimeSpec::Rate { rate_hz: 10.0 });
        s.policy.min_samples = 256;
        let e = read_imu(&s).unwrap_err().to_string();
        assert!(
            e.contains("has 3 usable samples; the requested analyses need at least 256"),
            "{e}"
        );
    }

    #[test]
    fn gps_week_time_and_a_rotation() {
        // Week 1, 10 s → 604810 s since the GPS epoch. A 90° yaw mount: x_body = C x_imu with
        // C = [[0,1,0],[-1,0,0],[0,0,1]] maps imu (1,2,3) to body (2,−1,3).
        let dir = tempfile::tempdir().unwrap();
        let p = file(&dir, "w,s,a,b,c\n1,10.00,1,2,3\n1,10.01,1,2,3.5\n");
        let mut s = spec(
            p,
            TimeSpec::GpsWeek {
                week: "w".into(),
                seconds: "s".into(),
            },
        );
        s.gyro = Some(SensorColumns {
            columns: vec![
                (Axis::X, "a".into()),
                (Axis::Y, "b".into()),
                (Axis::Z, "c".into()),
            ],
            scale: 1.0,
            increments: false,
            range_si: DEFAULT_GYRO_RANGE_SI,
        });
        s.rotation = Some(Matrix3::new(0.0, 1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 1.0));
        let (log, _) = read_imu(&s).unwrap();
        let Timebase::Stamped(t) = &log.time else {
            panic!()
        };
        assert_eq!(t[0], 604_810.0);
        let first: Vec<f64> = log.channels.iter().map(|c| c.values[0]).collect();
        assert_eq!(first, [2.0, -1.0, 3.0]);
    }

    #[test]
    fn parquet_logs_read_like_csv() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("log.parquet");
        let g: Vec<f64> = (0..300).map(|k| f64::from(k) * 0.5).collect();
        crate::io::table::write_parquet(&p, &[("g", &g)]);
        let (log, report) = read_imu(&spec(p, TimeSpec::Rate { rate_hz: 100.0 })).unwrap();
        assert_eq!(report.rows_read, 300);
        assert!((log.channels[0].values[2] - 1f64.to_radians()).abs() < 1e-15);
    }
}
