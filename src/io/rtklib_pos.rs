//! Reader for RTKLIB `.pos` solution files (the text output of RTKPOST, RNX2RTKP and RTKNAVI).
//!
//! # Accepted layout
//!
//! Lines that start with `%` are header or comment lines. RTKLIB writes optional
//! program/input/option lines (`% program   : RTKPOST …`), then one *column header* line that
//! names the time system and the columns, e.g.
//!
//! ```text
//! %  GPST  latitude(deg) longitude(deg)  height(m)  Q  ns  sdn(m) sde(m) sdu(m) sdne(m) sdeu(m) sdun(m) age(s) ratio vn(m/s) ve(m/s) vu(m/s) sdvn sdve sdvu sdvne sdveu sdvun
//! ```
//!
//! The column header is required (RTKLIB option `out-outhead = on`): without it neither the time
//! system nor the column layout can be known. Its first word is the time system (`GPST`, `UTC`
//! or `JST`), then the 13 position columns, then optionally the 9 velocity columns
//! (`out-outvel = on`). Only latitude/longitude/height in decimal degrees is supported; a header
//! with degrees-minutes-seconds (`latitude(d'")`), ECEF (`x-ecef(m)`) or ENU baseline
//! (`e-baseline(m)`) columns is rejected with an error that names the header line.
//!
//! Each data line starts with the time in one of RTKLIB's two forms, followed by the columns:
//! - calendar `YYYY/MM/DD HH:MM:SS.sss` (`out-timeform = hms`), or
//! - `WEEK SOW`: week number since the GPS epoch (1980-01-06) and seconds of week
//!   (`out-timeform = tow`).
//!
//! Fields are separated by white space and/or commas (RTKLIB's `out-fieldsep`). `Q` and `ns`
//! may be written as integers (`1`) or as integral decimals (`1.0000000`). Times must strictly
//! increase.
//!
//! # Time systems
//!
//! Every epoch is returned in GPS time (week, seconds of week), whatever the file's time system
//! ([`PosFile::time_system`] records what the file used):
//! - `GPST`: taken as written.
//! - `UTC`: GPS = UTC + (GPS − UTC), the leap-second offset from the table in this module
//!   (0 s at the GPS epoch, 18 s since 2017-01-01). No leap second has been scheduled after
//!   2017-01-01 at the time of writing, so later dates use 18 s; if IERS announces one, the
//!   table must be extended. Calendar times inside a leap second (`23:59:60`) are not accepted.
//! - `JST`: RTKLIB's Japan Standard Time, UTC + 9 h; converted to UTC, then as above.
//!
//! Times before the GPS epoch are rejected.
//!
//! # Conventions of the returned values
//!
//! Positions stay in degrees and metres as written (WGS84 latitude/longitude, ellipsoidal height
//! unless the file was produced with RTKLIB's geodetic-height option). Standard deviations are
//! in the file's north/east/up axes except that `sdu` is reported as the σ of *down* (the same
//! number). Velocities are converted to NED: (vn, ve, −vu).

use std::collections::BTreeMap;
use std::path::Path;

use crate::calendar::{days_from_civil, days_in_month};
use crate::io::error::IoError;

/// RTKLIB solution quality `Q` of an integer-ambiguity fixed RTK solution (the best).
pub const QUALITY_FIX: u8 = 1;
/// RTKLIB solution quality `Q` of a float RTK solution.
pub const QUALITY_FLOAT: u8 = 2;
/// RTKLIB solution quality `Q` of an SBAS-corrected solution.
pub const QUALITY_SBAS: u8 = 3;
/// RTKLIB solution quality `Q` of a DGPS/DGNSS solution.
pub const QUALITY_DGPS: u8 = 4;
/// RTKLIB solution quality `Q` of a single-point (standalone) solution.
pub const QUALITY_SINGLE: u8 = 5;
/// RTKLIB solution quality `Q` of a precise-point-positioning solution.
pub const QUALITY_PPP: u8 = 6;

/// Largest `Q` RTKLIB writes (7 = dead reckoning); larger values are rejected as corrupt.
const MAX_QUALITY: u8 = 7;

/// The time system a `.pos` file was written in (first word of its column header).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimeSystem {
    /// GPS time (`GPST`); epochs are taken as written.
    Gpst,
    /// UTC (`UTC`); converted to GPS time with the leap-second table (18 s since 2017-01-01).
    Utc,
    /// Japan Standard Time (`JST`, UTC + 9 h); converted to UTC, then to GPS time.
    Jst,
}

/// One epoch of an RTKLIB solution, in SI units and degrees as written, time in GPS time.
#[derive(Debug, Clone, PartialEq)]
pub struct PosEpoch {
    /// GPS week number since 1980-01-06 (not rolled over at 1024).
    pub gps_week: u32,
    /// GPS seconds of week, s, in `[0, 604800)`.
    pub gps_sow_s: f64,
    /// Latitude, degrees (positive north).
    pub lat_deg: f64,
    /// Longitude, degrees (positive east).
    pub lon_deg: f64,
    /// Height, m (ellipsoidal, as RTKLIB writes it by default).
    pub height_m: f64,
    /// RTKLIB solution quality `Q`: 1 fix, 2 float, 3 SBAS, 4 DGPS, 5 single, 6 PPP, 7 dead
    /// reckoning; lower is better. See the `QUALITY_*` constants.
    pub quality: u8,
    /// Number of satellites used (`ns`).
    pub num_sats: u32,
    /// Position standard deviations, m: (σ north, σ east, σ down), where σ down is the file's
    /// `sdu` (the σ of up and of down are the same number).
    pub sd_ned_m: [f64; 3],
    /// The position cross terms `sdne`, `sdeu`, `sdun`, m, as written: RTKLIB's signed square
    /// root of the covariance, sign(c)·√|c| (axes north/east/up, not converted to down).
    pub sd_cross_m: [f64; 3],
    /// Age of differential corrections, s.
    pub age_s: f64,
    /// Ambiguity-resolution ratio test value (0 when not computed).
    pub ratio: f64,
    /// Velocity in NED, m/s: (vn, ve, −vu). `None` when the file has no velocity columns.
    pub vel_ned_m_s: Option<[f64; 3]>,
    /// Velocity standard deviations, m/s: (σ vn, σ ve, σ vd = `sdvu`). `None` when the file has
    /// no velocity columns. The velocity cross terms (`sdvne`, `sdveu`, `sdvun`) are checked to
    /// be numbers but not kept.
    pub sd_vel_ned_m_s: Option<[f64; 3]>,
}

/// A parsed `.pos` file: its time system and its epochs in increasing GPS time.
#[derive(Debug, Clone, PartialEq)]
pub struct PosFile {
    /// The time system the file was written in. The epochs are always in GPS time (UTC and JST
    /// are converted with leap seconds; see the module documentation).
    pub time_system: TimeSystem,
    /// The solution epochs, strictly increasing in time; never empty.
    pub epochs: Vec<PosEpoch>,
}

impl PosFile {
    /// The epochs whose quality is at least as good as `worst_quality_allowed`, i.e. with
    /// `1 <= Q <= worst_quality_allowed` (RTKLIB: lower `Q` is better). So
    /// [`QUALITY_FIX`] (1) keeps fixed solutions only, [`QUALITY_FLOAT`] (2) fixed and float,
    /// [`QUALITY_SINGLE`] (5) everything up to single-point. `Q = 0` is never kept.
    pub fn filter_quality(&self, worst_quality_allowed: u8) -> Vec<&PosEpoch> {
        self.epochs
            .iter()
            .filter(|e| (1..=worst_quality_allowed).contains(&e.quality))
            .collect()
    }

    /// Number of epochs for each quality value `Q` present in the file.
    pub fn count_by_quality(&self) -> BTreeMap<u8, usize> {
        let mut counts = BTreeMap::new();
        for epoch in &self.epochs {
            *counts.entry(epoch.quality).or_insert(0) += 1;
        }
        counts
    }
}

/// Reads and parses an RTKLIB `.pos` file (plain text; decompress `.gz` files first).
pub fn read_pos(path: &Path) -> Result<PosFile, IoError> {
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("gz"))
    {
        return Err(IoError::File {
            path: path.to_path_buf(),
            message: "gzip-compressed .pos files are not supported; decompress the file first"
                .to_owned(),
        });
    }
    let text = std::fs::read_to_string(path).map_err(|source| IoError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    parse_pos(&text, path)
}

/// Parses the text of an RTKLIB `.pos` file; `path` is used in error messages only.
///
/// Errors are located ([`IoError::Data`] with the 1-based line and, for a bad value, the column
/// name as written in the header): unsupported or malformed column headers, wrong field counts,
/// values that are not numbers, invalid dates and times, and times that do not increase (naming
/// both lines). A file without a column header or without epochs is an [`IoError::File`].
pub fn parse_pos(text: &str, path: &Path) -> Result<PosFile, IoError> {
    let mut header: Option<Header> = None;
    let mut time_form: Option<TimeForm> = None;
    let mut epochs: Vec<PosEpoch> = Vec::new();
    let mut previous: Option<(usize, i64, f64)> = None;

    for (index, raw) in text.lines().enumerate() {
        let line = index + 1;
        let content = raw.trim();
        if content.is_empty() {
            continue;
        }
        if let Some(comment) = content.strip_prefix('%') {
            if let Some(found) = Header::parse(comment, line, path)? {
                if let Some(first) = &header {
                    first.check_same(&found, path)?;
                } else {
                    header = Some(found);
                }
            }
            continue;
        }
        let Some(header) = &header else {
            return Err(data_error(
                path,
                line,
                None,
                "data line before the column header (`%  GPST  latitude(deg) longitude(deg) …`); \
                 write the file with RTKLIB option out-outhead=on"
                    .to_owned(),
            ));
        };
        let row = Row {
            tokens: tokens(content).collect(),
            line,
            path,
            header,
        };
        let form = *time_form.get_or_insert_with(|| TimeForm::detect(row.tokens[0]));
        let epoch = row.parse(form)?;
        let (week, sow) = (i64::from(epoch.gps_week), epoch.gps_sow_s);
        if let Some((prev_line, prev_week, prev_sow)) = previous
            && (week, sow) <= (prev_week, prev_sow)
        {
            return Err(data_error(
                path,
                line,
                Some(&header.time_label),
                format!(
                    "time does not increase: GPS week {week} {sow:.3} s here, \
                     GPS week {prev_week} {prev_sow:.3} s on line {prev_line}"
                ),
            ));
        }
        previous = Some((line, week, sow));
        epochs.push(epoch);
    }

    let Some(header) = header else {
        return Err(IoError::File {
            path: path.to_path_buf(),
            message: "no RTKLIB column header line (`%  GPST  latitude(deg) longitude(deg) …`) \
                      found; is this an RTKLIB .pos file written with out-outhead=on?"
                .to_owned(),
        });
    };
    if epochs.is_empty() {
        return Err(IoError::File {
            path: path.to_path_buf(),
            message: format!(
                "no solution epochs after the column header on line {}",
                header.line
            ),
        });
    }
    Ok(PosFile {
        time_system: header.time_system,
        epochs,
    })
}

/// The position columns RTKLIB writes for lat/lon/height in decimal degrees.
const LLH_COLUMNS: [&str; 13] = [
    "latitude(deg)",
    "longitude(deg)",
    "height(m)",
    "Q",
    "ns",
    "sdn(m)",
    "sde(m)",
    "sdu(m)",
    "sdne(m)",
    "sdeu(m)",
    "sdun(m)",
    "age(s)",
    "ratio",
];

/// The optional velocity columns that follow [`LLH_COLUMNS`] (`vu` is up).
const VEL_COLUMNS: [&str; 9] = [
    "vn(m/s)", "ve(m/s)", "vu(m/s)", "sdvn", "sdve", "sdvu", "sdvne", "sdveu", "sdvun",
];

/// Number of leading tokens that hold the time, in both time forms.
const TIME_TOKENS: usize = 2;

/// Seconds in a day.
const DAY_S: i64 = 86_400;

/// Seconds in a week.
const WEEK_S: f64 = 604_800.0;

/// JST − UTC, s.
const JST_MINUS_UTC_S: i64 = 9 * 3_600;

/// Days from 1970-01-01 to the GPS epoch, 1980-01-06.
const GPS_EPOCH_DAY: i64 = days_from_civil(1980, 1, 6);

/// The UTC dates on which GPS − UTC grew by one second (it was 0 s at the GPS epoch), as
/// (year, month, day) of the first day with the new offset. GPS − UTC = number of entries on or
/// before the date; 18 s since 2017-01-01.
const LEAP_SECOND_DATES: [(i64, u32, u32); 18] = [
    (1981, 7, 1),
    (1982, 7, 1),
    (1983, 7, 1),
    (1985, 7, 1),
    (1988, 1, 1),
    (1990, 1, 1),
    (1991, 1, 1),
    (1992, 7, 1),
    (1993, 7, 1),
    (1994, 7, 1),
    (1996, 1, 1),
    (1997, 7, 1),
    (1999, 1, 1),
    (2006, 1, 1),
    (2009, 1, 1),
    (2012, 7, 1),
    (2015, 7, 1),
    (2017, 1, 1),
];

/// GPS − UTC, s, on the UTC day `utc_day` (days since the GPS epoch).
fn gps_minus_utc_s(utc_day: i64) -> i64 {
    let steps = LEAP_SECOND_DATES
        .iter()
        .filter(|&&(y, m, d)| days_from_civil(y, m, d) - GPS_EPOCH_DAY <= utc_day)
        .count();
    i64::try_from(steps).expect("the leap-second table is short")
}

/// Adds whole seconds to a (week, seconds-of-week) time and renormalises it.
fn shift_time(week: i64, sow: f64, seconds: i64) -> (i64, f64) {
    // `seconds` is far less than a week, so one carry suffices.
    let shifted = sow + seconds as f64;
    if shifted >= WEEK_S {
        (week + 1, shifted - WEEK_S)
    } else if shifted < 0.0 {
        (week - 1, shifted + WEEK_S)
    } else {
        (week, shifted)
    }
}

/// Splits a line into fields at white space and commas.
fn tokens(text: &str) -> impl Iterator<Item = &str> {
    text.split(|c: char| c.is_whitespace() || c == ',')
        .filter(|t| !t.is_empty())
}

/// Builds an [`IoError::Data`].
fn data_error(path: &Path, line: usize, column: Option<&str>, message: String) -> IoError {
    IoError::Data {
        path: path.to_path_buf(),
        line,
        column: column.map(str::to_owned),
        message,
    }
}

/// What the column header line says about the layout.
struct Header {
    /// 1-based line of the column header.
    line: usize,
    /// Time system of the data lines.
    time_system: TimeSystem,
    /// The time-system word as written (used as the column name of the time fields).
    time_label: String,
    /// Whether the 9 velocity columns follow the position columns.
    has_velocity: bool,
}

impl Header {
    /// Interprets a `%` line (without the `%`). Returns `None` for other header or comment
    /// lines, and an error for a column header this reader does not support.
    fn parse(comment: &str, line: usize, path: &Path) -> Result<Option<Header>, IoError> {
        let words: Vec<&str> = tokens(comment).collect();
        let Some((&label, columns)) = words.split_first() else {
            return Ok(None);
        };
        let time_system = match label {
            "GPST" => TimeSystem::Gpst,
            "UTC" | "UTCT" => TimeSystem::Utc,
            "JST" => TimeSystem::Jst,
            _ => return Ok(None),
        };
        let unsupported = |column: &str, what: &str| {
            data_error(
                path,
                line,
                Some(column),
                format!(
                    "{what} solutions are not supported; write latitude/longitude/height in \
                     decimal degrees (RTKLIB options out-solformat=llh, out-degform=deg)"
                ),
            )
        };
        match columns.first() {
            Some(c) if c.starts_with("latitude(d'") => {
                return Err(unsupported(c, "degrees-minutes-seconds latitude/longitude"));
            }
            Some(c) if c.ends_with("-ecef(m)") => return Err(unsupported(c, "ECEF x/y/z")),
            Some(c) if c.ends_with("-baseline(m)") => {
                return Err(unsupported(c, "ENU baseline"));
            }
            _ => {}
        }
        let expected = LLH_COLUMNS.iter().chain(VEL_COLUMNS.iter());
        for (position, (found, wanted)) in columns.iter().zip(expected).enumerate() {
            if found != wanted {
                return Err(data_error(
                    path,
                    line,
                    Some(found),
                    format!(
                        "unexpected column header: expected `{wanted}` as column {} after \
                         `{label}`, found `{found}`",
                        position + 1
                    ),
                ));
            }
        }
        let (without_vel, with_vel) = (LLH_COLUMNS.len(), LLH_COLUMNS.len() + VEL_COLUMNS.len());
        if columns.len() != without_vel && columns.len() != with_vel {
            return Err(data_error(
                path,
                line,
                None,
                format!(
                    "unexpected column header: expected {without_vel} columns after `{label}` \
                     (`latitude(deg)` … `ratio`) or {with_vel} (with `vn(m/s)` … `sdvun`), \
                     found {}",
                    columns.len()
                ),
            ));
        }
        Ok(Some(Header {
            line,
            time_system,
            time_label: label.to_owned(),
            has_velocity: columns.len() == with_vel,
        }))
    }

    /// Number of fields a data line must have.
    fn field_count(&self) -> usize {
        TIME_TOKENS
            + LLH_COLUMNS.len()
            + if self.has_velocity {
                VEL_COLUMNS.len()
            } else {
                0
            }
    }

    /// Checks that a repeated column header (e.g. in concatenated files) matches the first.
    fn check_same(&self, other: &Header, path: &Path) -> Result<(), IoError> {
        if self.time_system == other.time_system && self.has_velocity == other.has_velocity {
            return Ok(());
        }
        Err(data_error(
            path,
            other.line,
            None,
            format!(
                "this column header differs from the one on line {} (time system or velocity \
                 columns); files with different layouts cannot be read as one",
                self.line
            ),
        ))
    }
}

/// The two ways RTKLIB writes the time of a data line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum TimeForm {
    /// `YYYY/MM/DD HH:MM:SS.sss`.
    Calendar,
    /// `WEEK SOW`.
    WeekSow,
}

impl TimeForm {
    /// The form of a data line from its first field (a calendar date contains `/`).
    fn detect(first_token: &str) -> TimeForm {
        if first_token.contains('/') {
            TimeForm::Calendar
        } else {
            TimeForm::WeekSow
        }
    }
}

/// The fields of one data line, with what is needed to report errors in it.
struct Row<'a> {
    /// The fields: two time fields, then one per header column.
    tokens: Vec<&'a str>,
    /// 1-based line number.
    line: usize,
    /// The file, for errors.
    path: &'a Path,
    /// The file's column header.
    header: &'a Header,
}

impl Row<'_> {
    /// Parses the line into an epoch in GPS time; `form` is the file's time form.
    fn parse(&self, form: TimeForm) -> Result<PosEpoch, IoError> {
        let expected = self.header.field_count();
        if self.tokens.len() != expected {
            let time = match form {
                TimeForm::Calendar => "date and time",
                TimeForm::WeekSow => "GPS week and seconds of week",
            };
            return Err(data_error(
                self.path,
                self.line,
                None,
                format!(
                    "expected {expected} fields ({time}, then the {} columns of the header on \
                     line {}), found {}",
                    expected - TIME_TOKENS,
                    self.header.line,
                    self.tokens.len()
                ),
            ));
        }
        let (week, sow) = self.gps_time(form)?;
        let vel = if self.header.has_velocity {
            let first = LLH_COLUMNS.len();
            let v = self.triple(first)?;
            let sd = self.triple(first + 3)?;
            // The velocity cross terms are validated only.
            self.triple(first + 6)?;
            Some(([v[0], v[1], -v[2]], sd))
        } else {
            None
        };
        Ok(PosEpoch {
            gps_week: week,
            gps_sow_s: sow,
            lat_deg: self.number(0)?,
            lon_deg: self.number(1)?,
            height_m: self.number(2)?,
            quality: u8::try_from(self.integer(3, u64::from(MAX_QUALITY))?)
                .expect("bounded by MAX_QUALITY"),
            num_sats: u32::try_from(self.integer(4, u64::from(u32::MAX))?)
                .expect("bounded by u32::MAX"),
            sd_ned_m: self.triple(5)?,
            sd_cross_m: self.triple(8)?,
            age_s: self.number(11)?,
            ratio: self.number(12)?,
            vel_ned_m_s: vel.map(|(v, _)| v),
            sd_vel_ned_m_s: vel.map(|(_, sd)| sd),
        })
    }

    /// An error located on this line, in `column`.
    fn error(&self, column: &str, message: String) -> IoError {
        data_error(self.path, self.line, Some(column), message)
    }

    /// Header name of column `index` (0 = latitude).
    fn column_name(index: usize) -> &'static str {
        LLH_COLUMNS
            .get(index)
            .copied()
            .unwrap_or_else(|| VEL_COLUMNS[index - LLH_COLUMNS.len()])
    }

    /// Column `index` (0 = latitude) as a finite number.
    fn number(&self, index: usize) -> Result<f64, IoError> {
        let text = self.tokens[TIME_TOKENS + index];
        match text.parse::<f64>() {
            Ok(value) if value.is_finite() => Ok(value),
            _ => Err(self.error(
                Self::column_name(index),
                format!("expected a number, found `{text}`"),
            )),
        }
    }

    /// Columns `first..first + 3` as finite numbers.
    fn triple(&self, first: usize) -> Result<[f64; 3], IoError> {
        Ok([
            self.number(first)?,
            self.number(first + 1)?,
            self.number(first + 2)?,
        ])
    }

    /// Column `index` as an integer in `0..=max`, written as `21` or `21.0000000`.
    fn integer(&self, index: usize, max: u64) -> Result<u64, IoError> {
        let value = self.number(index)?;
        if value.fract() == 0.0 && (0.0..=max as f64).contains(&value) {
            // Integral and in range, so the conversion is exact.
            Ok(value as u64)
        } else {
            Err(self.error(
                Self::column_name(index),
                format!(
                    "expected an integer from 0 to {max}, found `{}`",
                    self.tokens[TIME_TOKENS + index]
                ),
            ))
        }
    }

    /// The line's time converted to GPS (week, seconds of week).
    fn gps_time(&self, form: TimeForm) -> Result<(u32, f64), IoError> {
        let (week, sow) = match form {
            TimeForm::Calendar => self.calendar_time()?,
            TimeForm::WeekSow => self.week_sow_time()?,
        };
        let (week, sow) = match self.header.time_system {
            TimeSystem::Gpst => (week, sow),
            TimeSystem::Utc => Self::utc_to_gps(week, sow),
            TimeSystem::Jst => {
                let (week, sow) = shift_time(week, sow, -JST_MINUS_UTC_S);
                Self::utc_to_gps(week, sow)
            }
        };
        let week = u32::try_from(week).map_err(|_| {
            self.error(
                &self.header.time_label,
                format!(
                    "time `{} {}` is before the GPS epoch (1980-01-06 00:00:00 GPST)",
                    self.tokens[0], self.tokens[1]
                ),
            )
        })?;
        Ok((week, sow))
    }

    /// Converts a UTC (week, seconds of week) time to GPS time.
    fn utc_to_gps(week: i64, sow: f64) -> (i64, f64) {
        // `sow` is in [0, 604800), so the floor fits a day of the week.
        let utc_day = week * 7 + (sow / DAY_S as f64).floor() as i64;
        shift_time(week, sow, gps_minus_utc_s(utc_day))
    }

    /// Parses `YYYY/MM/DD HH:MM:SS.sss` into (week, seconds of week) of the file's time scale,
    /// counted from 1980-01-06 00:00:00 (the week may be negative).
    fn calendar_time(&self) -> Result<(i64, f64), IoError> {
        let (date, time) = (self.tokens[0], self.tokens[1]);
        let label = &self.header.time_label;
        let bad_date = || self.error(label, format!("expected a date YYYY/MM/DD, found `{date}`"));
        let mut parts = date.split('/');
        let (Some(y), Some(m), Some(d), None) =
            (parts.next(), parts.next(), parts.next(), parts.next())
        else {
            return Err(bad_date());
        };
        let (Ok(year), Ok(month), Ok(day)) = (y.parse::<i64>(), m.parse::<u32>(), d.parse::<u32>())
        else {
            return Err(bad_date());
        };
        if !(1..=12).contains(&month) || day < 1 || day > days_in_month(year, month) {
            return Err(bad_date());
        }

        let bad_time = || {
            self.error(
                label,
                format!("expected a time of day HH:MM:SS.sss, found `{time}`"),
            )
        };
        let mut parts = time.split(':');
        let (Some(h), Some(mi), Some(s), None) =
            (parts.next(), parts.next(), parts.next(), parts.next())
        else {
            return Err(bad_time());
        };
        let (Ok(hour), Ok(minute), Ok(second)) =
            (h.parse::<i64>(), mi.parse::<i64>(), s.parse::<f64>())
        else {
            return Err(bad_time());
        };
        if !(0..24).contains(&hour) || !(0..60).contains(&minute) || !(0.0..60.0).contains(&second)
        {
            return Err(bad_time());
        }

        let days = days_from_civil(year, month, day) - GPS_EPOCH_DAY;
        let whole_s = days.rem_euclid(7) * DAY_S + hour * 3_600 + minute * 60;
        Ok((days.div_euclid(7), whole_s as f64 + second))
    }

    /// Parses `WEEK SOW` into (week, seconds of week) of the file's time scale.
    fn week_sow_time(&self) -> Result<(i64, f64), IoError> {
        let (week, sow) = (self.tokens[0], self.tokens[1]);
        let label = &self.header.time_label;
        let week = week.parse::<u32>().map_err(|_| {
            self.error(
                label,
                format!("expected a GPS week (an integer ≥ 0), found `{week}`"),
            )
        })?;
        match sow.parse::<f64>() {
            Ok(value) if (0.0..WEEK_S).contains(&value) => Ok((i64::from(week), value)),
            _ => Err(self.error(
                label,
                format!("expected seconds of week in [0, 604800), found `{sow}`"),
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEADER_NO_VEL: &str = "%  GPST  latitude(deg) longitude(deg)  height(m)   Q  ns   sdn(m)   sde(m)   sdu(m)  sdne(m)  sdeu(m)  sdun(m) age(s)  ratio";
    const VEL_HEADER_TAIL: &str =
        "   vn(m/s)    ve(m/s)    vu(m/s)      sdvn     sdve     sdvu    sdvne    sdveu    sdvun";
    /// The 13 position columns of a plausible epoch.
    const LLH_VALUES: &str = "40.096626800 -105.147448300 1601.4740 1 21 0.0099 0.0099 0.0100 0.0000 0.0000 -0.0010 0.0 2.5";
    /// The 9 velocity columns of a plausible epoch.
    const VEL_VALUES: &str = "0.0100 -0.0020 0.0090 0.0587 0.0587 0.0587 0.0000 0.0000 0.0000";

    fn path() -> &'static Path {
        Path::new("fixture.pos")
    }

    /// A header with the given time label and velocity columns, then the lines.
    fn with_vel(label: &str, lines: &[String]) -> String {
        let header = HEADER_NO_VEL.replacen("GPST", label, 1);
        format!("{header}{VEL_HEADER_TAIL}\n{}\n", lines.join("\n"))
    }

    fn line(time: &str) -> String {
        format!("{time} {LLH_VALUES} {VEL_VALUES}")
    }

    /// The (line, column, message) of a Data error; panics on anything else.
    fn data_err(result: Result<PosFile, IoError>) -> (usize, Option<String>, String) {
        match result {
            Err(IoError::Data {
                line,
                column,
                message,
                ..
            }) => (line, column, message),
            other => panic!("expected a Data error, got {other:?}"),
        }
    }

    #[test]
    fn calendar_conversion_matches_known_dates() {
        assert_eq!(days_from_civil(1970, 1, 1), 0);
        assert_eq!(GPS_EPOCH_DAY, 3_657);
        assert_eq!(
            days_from_civil(2000, 3, 1) - days_from_civil(2000, 2, 28),
            2
        );
        // 2025-07-08 is a Tuesday of GPS week 2374.
        let days = days_from_civil(2025, 7, 8) - GPS_EPOCH_DAY;
        assert_eq!((days.div_euclid(7), days.rem_euclid(7)), (2374, 2));
        assert_eq!(days_in_month(2024, 2), 29);
        assert_eq!(days_in_month(1900, 2), 28);
        assert_eq!(days_in_month(2000, 2), 29);
    }

    #[test]
    fn leap_second_table() {
        let day = |y, m, d| days_from_civil(y, m, d) - GPS_EPOCH_DAY;
        assert_eq!(gps_minus_utc_s(0), 0);
        assert_eq!(gps_minus_utc_s(day(1981, 6, 30)), 0);
        assert_eq!(gps_minus_utc_s(day(1981, 7, 1)), 1);
        assert_eq!(gps_minus_utc_s(day(2006, 1, 1)), 14);
        assert_eq!(gps_minus_utc_s(day(2016, 12, 31)), 17);
        assert_eq!(gps_minus_utc_s(day(2017, 1, 1)), 18);
        assert_eq!(gps_minus_utc_s(day(2025, 7, 8)), 18);
    }

    #[test]
    fn calendar_gpst_with_velocity() {
        let text = format!(
            "% program   : RTKPOST ver.demo5\n% (lat/lon/height=WGS84/ellipsoidal,Q=1:fix,2:float,3:sbas,4:dgps,5:single,6:ppp,ns=# of satellites)\n{}",
            with_vel(
                "GPST",
                &[
                    line("2025/07/08 19:34:18.499"),
                    line("2025/07/12 23:59:59.750"),
                    line("2025/07/13 00:00:00.000"),
                ]
            )
        );
        let file = parse_pos(&text, path()).unwrap();
        assert_eq!(file.time_system, TimeSystem::Gpst);
        let e = &file.epochs[0];
        assert_eq!((e.gps_week, e.gps_sow_s), (2374, 243_258.499));
        assert_eq!(
            (e.lat_deg, e.lon_deg, e.height_m),
            (40.0966268, -105.1474483, 1601.474)
        );
        assert_eq!((e.quality, e.num_sats), (1, 21));
        assert_eq!(e.sd_ned_m, [0.0099, 0.0099, 0.0100]);
        assert_eq!(e.sd_cross_m, [0.0, 0.0, -0.0010]);
        assert_eq!((e.age_s, e.ratio), (0.0, 2.5));
        assert_eq!(e.vel_ned_m_s, Some([0.0100, -0.0020, -0.0090]));
        assert_eq!(e.sd_vel_ned_m_s, Some([0.0587, 0.0587, 0.0587]));
        // Saturday's last second, then the week rolls over.
        assert_eq!(
            (file.epochs[1].gps_week, file.epochs[1].gps_sow_s),
            (2374, 604_799.75)
        );
        assert_eq!(
            (file.epochs[2].gps_week, file.epochs[2].gps_sow_s),
            (2375, 0.0)
        );
    }

    #[test]
    fn week_sow_form_without_velocity() {
        let text = format!(
            "{HEADER_NO_VEL}\n2374 243258.499 {LLH_VALUES}\n2374,243258.749,{}\n",
            LLH_VALUES.replace(' ', ",")
        );
        let file = parse_pos(&text, path()).unwrap();
        assert_eq!(file.epochs.len(), 2);
        let e = &file.epochs[1];
        assert_eq!((e.gps_week, e.gps_sow_s), (2374, 243_258.749));
        assert_eq!(e.height_m, 1601.474);
        assert_eq!((e.vel_ned_m_s, e.sd_vel_ned_m_s), (None, None));
    }

    #[test]
    fn utc_and_jst_are_converted_with_leap_seconds() {
        let utc = with_vel("UTC", &[line("2025/07/08 19:34:00.499")]);
        let file = parse_pos(&utc, path()).unwrap();
        assert_eq!(file.time_system, TimeSystem::Utc);
        assert_eq!(file.epochs[0].gps_sow_s, 243_258.499);

        let jst = with_vel("JST", &[line("2025/07/09 04:34:00.499")]);
        let file = parse_pos(&jst, path()).unwrap();
        assert_eq!(file.time_system, TimeSystem::Jst);
        assert_eq!(
            (file.epochs[0].gps_week, file.epochs[0].gps_sow_s),
            (2374, 243_258.499)
        );

        // Week/SOW written in UTC: the offset carries into the next week.
        let utc_tow = with_vel("UTC", &[line("2374 604790.0")]);
        let e = &parse_pos(&utc_tow, path()).unwrap().epochs[0];
        assert_eq!((e.gps_week, e.gps_sow_s), (2375, 8.0));

        // Before 1981-07-01 GPS − UTC was 0.
        let early = with_vel("UTC", &[line("1980/01/06 00:00:00.0")]);
        let e = &parse_pos(&early, path()).unwrap().epochs[0];
        assert_eq!((e.gps_week, e.gps_sow_s), (0, 0.0));
    }

    #[test]
    fn bad_number_is_located() {
        let bad = line("2025/07/08 19:34:18.749").replacen("1601.4740", "abc", 1);
        let text = with_vel("GPST", &[line("2025/07/08 19:34:18.499"), bad]);
        let err = parse_pos(&text, path()).unwrap_err();
        assert_eq!(
            err.to_string(),
            "fixture.pos:3 (column `height(m)`): expected a number, found `abc`"
        );
        let nan = line("2025/07/08 19:34:18.499").replacen("0.0090", "nan", 1);
        let (line_no, column, _) = data_err(parse_pos(&with_vel("GPST", &[nan]), path()));
        assert_eq!((line_no, column.as_deref()), (2, Some("vu(m/s)")));
    }

    #[test]
    fn bad_quality_and_sats_are_rejected() {
        let q = line("2025/07/08 19:34:18.499").replacen(" 1 21 ", " 9 21 ", 1);
        let (_, column, message) = data_err(parse_pos(&with_vel("GPST", &[q]), path()));
        assert_eq!(column.as_deref(), Some("Q"));
        assert_eq!(message, "expected an integer from 0 to 7, found `9`");
        let ns = line("2025/07/08 19:34:18.499").replacen(" 1 21 ", " 1 21.5 ", 1);
        let (_, column, _) = data_err(parse_pos(&with_vel("GPST", &[ns]), path()));
        assert_eq!(column.as_deref(), Some("ns"));
    }

    #[test]
    fn wrong_field_count_names_expected_and_found() {
        let short = format!("2025/07/08 19:34:18.499 {LLH_VALUES} 0.01 0.02");
        let (line_no, column, message) = data_err(parse_pos(&with_vel("GPST", &[short]), path()));
        assert_eq!((line_no, column), (2, None));
        assert_eq!(
            message,
            "expected 24 fields (date and time, then the 22 columns of the header on line 1), found 17"
        );
        let long = format!("2374 243258.499 {LLH_VALUES} 7");
        let text = format!("{HEADER_NO_VEL}\n{long}\n");
        let (_, _, message) = data_err(parse_pos(&text, path()));
        assert!(message.starts_with("expected 15 fields (GPS week and seconds of week"));
        assert!(message.ends_with("found 16"), "{message}");
    }

    #[test]
    fn non_increasing_time_names_both_lines() {
        let text = with_vel(
            "GPST",
            &[
                line("2025/07/08 19:34:18.499"),
                line("2025/07/08 19:34:18.749"),
                line("2025/07/08 19:34:18.749"),
            ],
        );
        let (line_no, column, message) = data_err(parse_pos(&text, path()));
        assert_eq!((line_no, column.as_deref()), (4, Some("GPST")));
        assert!(message.contains("on line 3"), "{message}");
    }

    #[test]
    fn invalid_times_are_rejected() {
        for (time, wanted) in [
            (
                "2025/02/29 00:00:00.0",
                "expected a date YYYY/MM/DD, found `2025/02/29`",
            ),
            ("2025/07/08 24:00:00.0", "expected a time of day"),
            ("2025/07/08 19:34:60.0", "expected a time of day"),
            ("1980/01/05 23:59:59.0", "is before the GPS epoch"),
            ("2374 604800.0", "expected seconds of week in [0, 604800)"),
            ("-1 100.0", "expected a GPS week"),
        ] {
            let (_, column, message) =
                data_err(parse_pos(&with_vel("GPST", &[line(time)]), path()));
            assert_eq!(column.as_deref(), Some("GPST"));
            assert!(message.contains(wanted), "{time}: {message}");
        }
        // The time form is fixed by the first data line.
        let text = with_vel(
            "GPST",
            &[line("2025/07/08 19:34:18.499"), line("2374 243258.749")],
        );
        let (line_no, _, message) = data_err(parse_pos(&text, path()));
        assert_eq!(line_no, 3);
        assert!(message.contains("expected a date"), "{message}");
    }

    #[test]
    fn unsupported_headers_are_rejected_with_their_line() {
        let ecef = "% program   : RTKPOST\n%  GPST  x-ecef(m)  y-ecef(m)  z-ecef(m)  Q  ns  sdx(m)  sdy(m)  sdz(m)  sdxy(m)  sdyz(m)  sdzx(m) age(s) ratio\n";
        let (line_no, column, message) = data_err(parse_pos(ecef, path()));
        assert_eq!((line_no, column.as_deref()), (2, Some("x-ecef(m)")));
        assert!(message.starts_with("ECEF x/y/z solutions are not supported"));

        let dms = HEADER_NO_VEL
            .replace("latitude(deg)", "latitude(d'\")")
            .replace("longitude(deg)", "longitude(d'\")");
        let (line_no, _, message) = data_err(parse_pos(&dms, path()));
        assert_eq!(line_no, 1);
        assert!(message.starts_with("degrees-minutes-seconds"));

        let enu = "%  GPST  e-baseline(m) n-baseline(m) u-baseline(m) Q ns\n";
        let (_, column, _) = data_err(parse_pos(enu, path()));
        assert_eq!(column.as_deref(), Some("e-baseline(m)"));

        let renamed = HEADER_NO_VEL.replace("sdun(m)", "sdue(m)");
        let (_, column, message) = data_err(parse_pos(&renamed, path()));
        assert_eq!(column.as_deref(), Some("sdue(m)"));
        assert!(
            message.contains("expected `sdun(m)` as column 11"),
            "{message}"
        );

        let truncated = format!("{HEADER_NO_VEL} vn(m/s) ve(m/s) vu(m/s)");
        let (_, _, message) = data_err(parse_pos(&truncated, path()));
        assert!(message.ends_with("found 16"), "{message}");
    }

    #[test]
    fn missing_header_or_epochs_are_file_errors() {
        let (line_no, _, message) = data_err(parse_pos(&line("2374 243258.499"), path()));
        assert_eq!(line_no, 1);
        assert!(message.starts_with("data line before the column header"));
        assert!(matches!(
            parse_pos("% program : RTKPOST\n", path()),
            Err(IoError::File { .. })
        ));
        let err = parse_pos(&format!("% comment\n{HEADER_NO_VEL}\n\n"), path()).unwrap_err();
        assert_eq!(
            err.to_string(),
            "`fixture.pos`: no solution epochs after the column header on line 2"
        );
    }

    #[test]
    fn repeated_header_must_match() {
        let same = format!(
            "{HEADER_NO_VEL}\n2374 1.0 {LLH_VALUES}\n% program : RTKPOST\n{HEADER_NO_VEL}\n2374 2.0 {LLH_VALUES}\n"
        );
        assert_eq!(parse_pos(&same, path()).unwrap().epochs.len(), 2);
        let different = format!(
            "{HEADER_NO_VEL}\n2374 1.0 {LLH_VALUES}\n{}\n",
            HEADER_NO_VEL.replacen("GPST", "UTC", 1)
        );
        let (line_no, _, message) = data_err(parse_pos(&different, path()));
        assert_eq!(line_no, 3);
        assert!(message.contains("on line 1"), "{message}");
    }

    #[test]
    fn quality_filter_and_counts() {
        let lines: Vec<String> = [(1.0, 1), (2.0, 2), (3.0, 5), (4.0, 1), (5.0, 2)]
            .iter()
            .map(|(sow, q)| {
                format!(
                    "2374 {sow} {}",
                    LLH_VALUES.replacen(" 1 21 ", &format!(" {q} 21 "), 1)
                )
            })
            .collect();
        let text = format!("{HEADER_NO_VEL}\n{}\n", lines.join("\n"));
        let file = parse_pos(&text, path()).unwrap();
        assert_eq!(
            file.count_by_quality(),
            BTreeMap::from([(1, 2), (2, 2), (5, 1)])
        );
        let sow = |worst| -> Vec<f64> {
            file.filter_quality(worst)
                .iter()
                .map(|e| e.gps_sow_s)
                .collect()
        };
        assert_eq!(sow(QUALITY_FIX), [1.0, 4.0]);
        assert_eq!(sow(QUALITY_FLOAT), [1.0, 2.0, 4.0, 5.0]);
        assert_eq!(sow(QUALITY_SINGLE).len(), 5);
        assert!(sow(0).is_empty());
    }

    #[test]
    fn read_pos_reports_missing_and_gz_files() {
        let missing = Path::new("/nonexistent/driftlab/solution.pos");
        assert!(matches!(read_pos(missing), Err(IoError::Read { .. })));
        let gz = Path::new("/nonexistent/driftlab/solution.pos.gz");
        assert!(matches!(read_pos(gz), Err(IoError::File { .. })));
    }

    #[test]
    fn real_drive0708_file() {
        let Some(pos_path) = crate::test_data::data_file(
            "real_drive0708_file",
            "dynamic/drive0708/gnss_1934_sf.pos",
        ) else {
            return;
        };
        let file = read_pos(&pos_path).unwrap();
        assert_eq!(file.time_system, TimeSystem::Gpst);
        assert_eq!(file.epochs.len(), 2_197);
        assert_eq!(file.filter_quality(QUALITY_FIX).len(), 2_189);
        assert_eq!(
            file.count_by_quality(),
            BTreeMap::from([(QUALITY_FIX, 2_189), (QUALITY_FLOAT, 8)])
        );
        let first = &file.epochs[0];
        assert_eq!((first.gps_week, first.gps_sow_s), (2374, 243_258.499));
        assert_eq!(first.vel_ned_m_s.unwrap()[2], -0.0090);
        assert_eq!(first.sd_ned_m, [0.0098995, 0.0098995, 0.0100]);

        // Cross-check every epoch with the publisher's CSV of the same solution.
        let csv = std::fs::read_to_string(pos_path.with_file_name("gnss_rtk.csv")).unwrap();
        let rows: Vec<Vec<f64>> = csv
            .lines()
            .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
            .map(|l| l.split(',').map(|v| v.trim().parse().unwrap()).collect())
            .collect();
        assert_eq!(rows.len(), file.epochs.len());
        for (e, r) in file.epochs.iter().zip(&rows) {
            assert_eq!(f64::from(e.gps_week), r[0]);
            assert!(
                (e.gps_sow_s - r[1]).abs() < 1e-6,
                "{} vs {}",
                e.gps_sow_s,
                r[1]
            );
            assert!((e.lat_deg - r[2]).abs() < 1e-9 && (e.lon_deg - r[3]).abs() < 1e-9);
            assert!((e.height_m - r[4]).abs() < 1e-6);
            assert_eq!((f64::from(e.quality), f64::from(e.num_sats)), (r[5], r[6]));
            let v = e.vel_ned_m_s.unwrap();
            assert_eq!([v[0], v[1], -v[2]], [r[15], r[16], r[17]]);
        }
    }
}
