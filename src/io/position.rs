//! GNSS and reference position logs: RTKLIB `.pos` files and CSV files with declared columns.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::io::error::IoError;
use crate::io::imu::TimeSpec;
use crate::io::rtklib_pos::read_pos;
use crate::io::table::read_numeric_columns;
use crate::position_log::{Fix, PositionLog};

/// Seconds in one GPS week.
const SECONDS_PER_WEEK: f64 = 604_800.0;

/// Column names of a north/east/vertical triple; `up_is_positive` flips the third.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct NedColumns {
    pub north: String,
    pub east: String,
    pub vertical: String,
    pub up_is_positive: bool,
}

impl NedColumns {
    /// The three column names in north, east, vertical order.
    fn names(&self) -> Vec<&str> {
        vec![&self.north, &self.east, &self.vertical]
    }
}

/// A CSV position log with declared columns (degrees, metres, m/s).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PositionCsvSpec {
    pub time: TimeSpec,
    pub lat_deg: String,
    pub lon_deg: String,
    pub height_m: String,
    pub quality: Option<String>,
    pub velocity: Option<NedColumns>,
    pub sigma: Option<NedColumns>,
    pub attitude_deg: Option<[String; 3]>,
}

/// How to read a position log.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum PositionFormat {
    /// An RTKLIB solution file.
    RtklibPos,
    /// A CSV file with declared columns.
    Csv(Box<PositionCsvSpec>),
}

/// Everything needed to read one position log.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PositionFileSpec {
    pub path: PathBuf,
    pub format: PositionFormat,
    /// Keep epochs whose quality number is at most this (RTKLIB: lower is better); epochs
    /// without a quality are always kept.
    pub worst_quality: Option<u8>,
    /// Added to every time [s].
    pub time_offset_s: f64,
}

/// What reading a position log found.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PositionReport {
    pub path: PathBuf,
    pub epochs_read: usize,
    /// Epochs removed by the quality filter.
    pub below_quality: usize,
    pub epochs_kept: usize,
    /// Count of epochs per quality number, before filtering.
    pub by_quality: std::collections::BTreeMap<u8, usize>,
    pub duration_s: f64,
}

/// Read, filter and check one position log (times must increase).
pub fn read_positions(spec: &PositionFileSpec) -> Result<(PositionLog, PositionReport), IoError> {
    let path = spec.path.as_path();
    let (fixes, lines) = match &spec.format {
        PositionFormat::RtklibPos => {
            let file = read_pos(path)?;
            let fixes: Vec<Fix> = file
                .epochs
                .iter()
                .map(|e| Fix {
                    time_s: f64::from(e.gps_week) * SECONDS_PER_WEEK + e.gps_sow_s,
                    lat_rad: e.lat_deg.to_radians(),
                    lon_rad: e.lon_deg.to_radians(),
                    height_m: e.height_m,
                    vel_ned_m_s: e.vel_ned_m_s,
                    sd_ned_m: Some(e.sd_ned_m),
                    quality: Some(e.quality),
                    attitude_rad: None,
                })
                .collect();
            (fixes, None)
        }
        PositionFormat::Csv(csv) => read_csv_fixes(spec, csv)?,
    };
    let epochs_read = fixes.len();
    let mut by_quality = std::collections::BTreeMap::new();
    for q in fixes.iter().filter_map(|f| f.quality) {
        *by_quality.entry(q).or_insert(0) += 1;
    }
    let mut kept: Vec<Fix> = Vec::with_capacity(fixes.len());
    for (k, mut f) in fixes.into_iter().enumerate() {
        if let (Some(worst), Some(q)) = (spec.worst_quality, f.quality)
            && q > worst
        {
            continue;
        }
        f.time_s += spec.time_offset_s;
        if let Some(prev) = kept.last()
            && f.time_s <= prev.time_s
        {
            let line = lines.as_ref().map_or(k + 1, |l: &Vec<usize>| l[k]);
            return Err(IoError::data(
                path,
                line,
                None,
                format!(
                    "time {:.3} s does not increase after {:.3} s",
                    f.time_s, prev.time_s
                ),
            ));
        }
        kept.push(f);
    }
    if kept.is_empty() {
        return Err(IoError::file(
            path,
            "has no epochs left after the quality filter",
        ));
    }
    let duration_s = kept.last().map_or(0.0, |l| l.time_s) - kept[0].time_s;
    let report = PositionReport {
        path: spec.path.clone(),
        epochs_read,
        below_quality: epochs_read - kept.len(),
        epochs_kept: kept.len(),
        by_quality,
        duration_s,
    };
    Ok((PositionLog { fixes: kept }, report))
}

/// Fixes and their file lines from a CSV position log.
fn read_csv_fixes(
    spec: &PositionFileSpec,
    csv: &PositionCsvSpec,
) -> Result<(Vec<Fix>, Option<Vec<usize>>), IoError> {
    let mut wanted: Vec<&str> = match &csv.time {
        TimeSpec::Rate { .. } => {
            return Err(IoError::file(
                &spec.path,
                "a position log needs a time column",
            ));
        }
        TimeSpec::Seconds { column } => vec![column],
        TimeSpec::GpsWeek { week, seconds } => vec![week, seconds],
    };
    let n_time = wanted.len();
    wanted.extend([&csv.lat_deg, &csv.lon_deg, &csv.height_m].map(String::as_str));
    let q_at = push_optional(&mut wanted, csv.quality.as_deref().map(|q| vec![q]));
    let v_at = push_optional(&mut wanted, csv.velocity.as_ref().map(NedColumns::names));
    let s_at = push_optional(&mut wanted, csv.sigma.as_ref().map(NedColumns::names));
    let a_at = push_optional(
        &mut wanted,
        csv.attitude_deg
            .as_ref()
            .map(|a| a.iter().map(String::as_str).collect()),
    );
    let t = read_numeric_columns(&spec.path, &wanted)?;
    let c = &t.columns;
    let triple = |at: usize, r: usize, up: bool| {
        [
            c[at][r],
            c[at + 1][r],
            if up { -c[at + 2][r] } else { c[at + 2][r] },
        ]
    };
    let mut fixes = Vec::with_capacity(t.rows());
    for r in 0..t.rows() {
        if let Some(k) = c.iter().position(|col| !col[r].is_finite()) {
            return Err(IoError::data(
                &spec.path,
                t.line_of(r),
                Some(wanted[k]),
                format!("value {} is not finite", c[k][r]),
            ));
        }
        let time_s = if n_time == 2 {
            c[0][r] * SECONDS_PER_WEEK + c[1][r]
        } else {
            c[0][r]
        };
        let quality = match q_at {
            Some(at) => {
                let q = c[at][r];
                if q.fract() != 0.0 || !(0.0..=255.0).contains(&q) {
                    return Err(IoError::data(
                        &spec.path,
                        t.line_of(r),
                        Some(wanted[at]),
                        format!("quality {q} is not a small whole number"),
                    ));
                }
                Some(q as u8)
            }
            None => None,
        };
        fixes.push(Fix {
            time_s,
            lat_rad: c[n_time][r].to_radians(),
            lon_rad: c[n_time + 1][r].to_radians(),
            height_m: c[n_time + 2][r],
            vel_ned_m_s: v_at.map(|at| {
                triple(
                    at,
                    r,
                    csv.velocity.as_ref().is_some_and(|v| v.up_is_positive),
                )
            }),
            sd_ned_m: s_at.map(|at| triple(at, r, false).map(f64::abs)),
            quality,
            attitude_rad: a_at.map(|at| triple(at, r, false).map(f64::to_radians)),
        });
    }
    let lines = (0..t.rows()).map(|r| t.line_of(r)).collect();
    Ok((fixes, Some(lines)))
}

/// Append optional columns to the request list; their first index, if any.
fn push_optional<'a>(wanted: &mut Vec<&'a str>, cols: Option<Vec<&'a str>>) -> Option<usize> {
    cols.map(|c| {
        let at = wanted.len();
        wanted.extend(c);
        at
    })
}
