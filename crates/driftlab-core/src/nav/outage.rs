//! GNSS outages: the windows in which fixes are withheld from the filter, and the evaluation
//! of a navigation solution against a reference inside them.
//!
//! A window (start, end] withholds every fix with start < t ≤ end. The fix at `start` itself
//! (if any) is used, so the solution inside the window is the unaided prediction from
//! `start`, and the solution at `end` has been unaided for exactly end − start seconds; the
//! evaluation uses the solution epochs with start < t ≤ end.
//!
//! Windows come from an explicit list or from an [`OutageSchedule`]: a first start after the
//! start of the data, one or more lengths (one set of windows per length, each for its own
//! filter run), a spacing (start-to-start period, as KF-GINS' "60 s every 180 s", or a gap
//! between the end of one outage and the start of the next, as rtklibexplorer's drive0708
//! scheme "15 s outages from 40 s after the start to 30 s before the end", with 30 s of GNSS
//! between them) and a margin before the end of the data that no outage may reach into.
//!
//! Evaluation ([`evaluate`]) follows ../shared/notes/ins-gnss.md §6 (KF-GINS Table 2,
//! i2Nav OutageStatistic):
//! * alignment: the reference is interpolated linearly to the solution epochs (positions in
//!   latitude, longitude and height, attitude by slerp), or the solution to the reference
//!   epochs (e.g. withheld 4 Hz RTK fixes), only between epochs at most `max_gap_s` apart;
//! * the compared point is the reference point: the solution's IMU position moved by
//!   C_b^n ℓ (solution attitude) for a reference point ℓ in the body frame (the antenna for
//!   GNSS references, 0 for a truth trajectory of the IMU);
//! * error = solution − reference, in metres along the reference's north, east, down (exact
//!   ECEF offset), attitude errors as wrapped differences of roll, pitch and yaw;
//! * per outage: max horizontal, horizontal at the end, max |height|, max 3D, max |roll|,
//!   |pitch|, |heading| (when the reference has attitude), distance travelled (sum of
//!   horizontal reference increments from the window start); across outages RMS, mean and
//!   max of the per-outage values and the relative horizontal error Σ max_h / Σ d × 100 %;
//! * the drift curve: horizontal error against time since the outage start on a grid, with
//!   mean, RMS, median and max over outages;
//! * consistency, over the evaluated epochs inside outages and over all of them: the share of
//!   epochs with |error| < 3σ per axis and on all three, and the position NEES δᵀ P⁻¹ δ
//!   (3 degrees of freedom) with the share inside its two-sided band
//!   [χ²₃((1 − c)/2), χ²₃((1 + c)/2)] and below its upper bound. P is the solution's IMU
//!   position covariance; the lever-arm term of a non-zero reference point is neglected.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use super::attitude::{euler_from_quat, quat_from_euler, wrap_pi};
use super::earth::{Geodetic, ned_offset, offset_to_geodetic};
use super::ekf::EkfEpoch;
use super::mechanization::{NavEpoch, NavState};
use crate::position_log::{Fix, PositionLog};
use crate::stochastic::distributions::chi2_quantile;

/// A GNSS outage: fixes with `start_s` < t ≤ `end_s` are withheld [s].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct OutageWindow {
    pub start_s: f64,
    pub end_s: f64,
}

impl OutageWindow {
    /// A window (start, end].
    ///
    /// # Errors
    /// Unless both are finite and start < end.
    pub fn new(start_s: f64, end_s: f64) -> Result<Self, OutageError> {
        if start_s.is_finite() && end_s.is_finite() && start_s < end_s {
            Ok(Self { start_s, end_s })
        } else {
            Err(OutageError::InvalidWindow {
                index: 0,
                start_s,
                end_s,
            })
        }
    }

    /// Length end − start [s].
    pub fn length_s(&self) -> f64 {
        self.end_s - self.start_s
    }

    /// Whether `t_s` lies in (start, end].
    pub fn contains(&self, t_s: f64) -> bool {
        t_s > self.start_s && t_s <= self.end_s
    }
}

/// Why windows cannot be made or a solution evaluated.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum OutageError {
    /// A window is not finite with start < end.
    #[error("outage {index} ({start_s} s, {end_s} s] is not a valid window")]
    InvalidWindow {
        index: usize,
        start_s: f64,
        end_s: f64,
    },
    /// Windows overlap or are not in increasing order.
    #[error(
        "outage {index} starts at {start_s} s, before the previous one ends ({previous_end_s} s)"
    )]
    Overlap {
        index: usize,
        start_s: f64,
        previous_end_s: f64,
    },
    /// A schedule parameter is out of range.
    #[error("invalid outage schedule: {0}")]
    InvalidSchedule(String),
    /// An evaluation option is out of range.
    #[error("invalid evaluation option: {0}")]
    InvalidOption(String),
    /// The reference or the solution has no epochs, or their times are not increasing.
    #[error("{0}")]
    BadInput(String),
}

/// Checks that windows are valid, in increasing order and disjoint.
///
/// # Errors
/// The first invalid or overlapping window.
pub fn validate_windows(windows: &[OutageWindow]) -> Result<(), OutageError> {
    for (index, w) in windows.iter().enumerate() {
        if !(w.start_s.is_finite() && w.end_s.is_finite() && w.start_s < w.end_s) {
            return Err(OutageError::InvalidWindow {
                index,
                start_s: w.start_s,
                end_s: w.end_s,
            });
        }
        if index > 0 && w.start_s < windows[index - 1].end_s {
            return Err(OutageError::Overlap {
                index,
                start_s: w.start_s,
                previous_end_s: windows[index - 1].end_s,
            });
        }
    }
    Ok(())
}

/// How scheduled outages follow each other.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Spacing {
    /// Start-to-start period [s] (KF-GINS: 60 s outages every 180 s).
    Period(f64),
    /// GNSS time between the end of one outage and the start of the next [s]
    /// (rtklibexplorer: 15 s outages separated by 30 s).
    Gap(f64),
}

/// Seconds in a GPS week.
pub const GPS_WEEK_S: f64 = 604_800.0;

/// The time [s since the GPS epoch] of GPS seconds of week `sow_s` in the week nearest to
/// `near_s` [s since the GPS epoch]: the candidate within half a week of `near_s`.
pub fn gps_time_from_sow(sow_s: f64, near_s: f64) -> f64 {
    let t = (near_s / GPS_WEEK_S).floor() * GPS_WEEK_S + sow_s;
    if t - near_s > 0.5 * GPS_WEEK_S {
        t - GPS_WEEK_S
    } else if near_s - t > 0.5 * GPS_WEEK_S {
        t + GPS_WEEK_S
    } else {
        t
    }
}

/// What a time in an outage plan is measured from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum TimeOrigin {
    /// Seconds after the start of the data (the overlap of the IMU and GNSS logs).
    #[default]
    DataStart,
    /// GPS seconds of week (data on GPS time, e.g. a recorded drive): the week is that of
    /// the data ([`gps_time_from_sow`]), so windows sit at the same instants whatever the
    /// start of the logs.
    GpsSecondsOfWeek,
}

impl TimeOrigin {
    /// The absolute time [s] of `t_s` in this origin, for data starting at `data_start_s`.
    pub fn absolute(self, t_s: f64, data_start_s: f64) -> f64 {
        match self {
            TimeOrigin::DataStart => data_start_s + t_s,
            TimeOrigin::GpsSecondsOfWeek => gps_time_from_sow(t_s, data_start_s),
        }
    }
}

/// The absolute windows [s] of windows `windows` given in `origin` for data spanning
/// [`data_start_s`, `data_end_s`].
///
/// # Errors
/// A window that is invalid, overlaps its predecessor, or does not lie inside the data
/// (index, and the window in the given origin, in the message).
pub fn absolute_windows(
    windows: &[OutageWindow],
    origin: TimeOrigin,
    data_start_s: f64,
    data_end_s: f64,
) -> Result<Vec<OutageWindow>, OutageError> {
    let abs: Vec<OutageWindow> = windows
        .iter()
        .map(|w| OutageWindow {
            start_s: origin.absolute(w.start_s, data_start_s),
            end_s: origin.absolute(w.start_s, data_start_s) + w.length_s(),
        })
        .collect();
    validate_windows(&abs)?;
    if let Some(i) = abs
        .iter()
        .position(|w| w.start_s < data_start_s - 1e-9 || w.end_s > data_end_s + 1e-9)
    {
        return Err(OutageError::InvalidSchedule(format!(
            "outage {i} ({} s, {} s] ({origin:?}) is not inside the data, which spans {} s from {} s",
            windows[i].start_s,
            windows[i].end_s,
            data_end_s - data_start_s,
            match origin {
                TimeOrigin::DataStart => 0.0,
                TimeOrigin::GpsSecondsOfWeek => data_start_s.rem_euclid(GPS_WEEK_S),
            }
        )));
    }
    Ok(abs)
}

/// A periodic outage schedule.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OutageSchedule {
    /// Start of the first outage [s] in `origin`: after the start of the data (let the
    /// filter converge), or a GPS second of week.
    pub first_start_s: f64,
    /// What `first_start_s` is measured from.
    #[serde(default)]
    pub origin: TimeOrigin,
    /// Outage lengths [s]; one set of windows per length.
    pub lengths_s: Vec<f64>,
    pub spacing: Spacing,
    /// No outage ends later than this before the end of the data [s].
    pub end_margin_s: f64,
    /// At most this many outages per set.
    pub max_count: Option<usize>,
}

/// The windows of one outage length.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OutageSet {
    pub length_s: f64,
    pub windows: Vec<OutageWindow>,
}

impl OutageSchedule {
    /// KF-GINS' evaluation: 60 s outages every 180 s (start to start) from `first_start_s`
    /// after the start, up to the end of the data.
    pub fn kf_gins(first_start_s: f64) -> Self {
        Self {
            first_start_s,
            origin: TimeOrigin::DataStart,
            lengths_s: vec![60.0],
            spacing: Spacing::Period(180.0),
            end_margin_s: 0.0,
            max_count: None,
        }
    }

    /// The drive0708 publisher's scheme (rtklibexplorer GNSS_IMU `start_coast = 40`,
    /// `end_coast = 30`, `coast_len = 15`): 15 s outages from 40 s after the start of the
    /// GNSS data, 30 s of GNSS between them, none reaching into the last 30 s.
    pub fn drive0708() -> Self {
        Self {
            first_start_s: 40.0,
            origin: TimeOrigin::DataStart,
            lengths_s: vec![15.0],
            spacing: Spacing::Gap(30.0),
            end_margin_s: 30.0,
            max_count: None,
        }
    }

    /// The windows for data spanning [`data_start_s`, `data_end_s`] [s]: for each length L,
    /// starts t_k = t_0 + k·P (P the period, or L + gap; t_0 the first start in absolute
    /// time, [`TimeOrigin::absolute`]) for k = 0, 1, … while t_k + L ≤ data_end − end_margin
    /// (to 1 ns), at most `max_count`.
    ///
    /// # Errors
    /// Non-finite or negative parameters, a length ≤ 0, a period shorter than the length,
    /// an empty span, or a first start before the data.
    pub fn windows(
        &self,
        data_start_s: f64,
        data_end_s: f64,
    ) -> Result<Vec<OutageSet>, OutageError> {
        let bad = |what: String| Err(OutageError::InvalidSchedule(what));
        if !(data_start_s.is_finite() && data_end_s.is_finite() && data_start_s < data_end_s) {
            return bad(format!("data span [{data_start_s}, {data_end_s}] s"));
        }
        if !(self.first_start_s.is_finite() && self.first_start_s >= 0.0) {
            return bad(format!("first start {} s", self.first_start_s));
        }
        if !(self.end_margin_s.is_finite() && self.end_margin_s >= 0.0) {
            return bad(format!("end margin {} s", self.end_margin_s));
        }
        if self.lengths_s.is_empty() {
            return bad("no outage length".into());
        }
        let limit = data_end_s - self.end_margin_s + 1e-9;
        let first = self.origin.absolute(self.first_start_s, data_start_s);
        if first < data_start_s - 1e-9 {
            return bad(format!(
                "the first outage starts {} s before the data",
                data_start_s - first
            ));
        }
        let mut sets = Vec::new();
        for &length in &self.lengths_s {
            if !(length.is_finite() && length > 0.0) {
                return bad(format!("length {length} s"));
            }
            let period = match self.spacing {
                Spacing::Period(p) if p.is_finite() && p >= length => p,
                Spacing::Gap(g) if g.is_finite() && g >= 0.0 => length + g,
                other => {
                    return bad(format!("{other:?} for {length} s outages"));
                }
            };
            let mut windows = Vec::new();
            for k in 0u32.. {
                if self.max_count.is_some_and(|n| windows.len() >= n) {
                    break;
                }
                let start = first + f64::from(k) * period;
                if start + length > limit {
                    break;
                }
                windows.push(OutageWindow {
                    start_s: start,
                    end_s: start + length,
                });
            }
            sets.push(OutageSet {
                length_s: length,
                windows,
            });
        }
        Ok(sets)
    }

    /// The same schedule started `offset_s` later (KF-GINS tiles the timeline with copies
    /// shifted by 60 s and 120 s).
    pub fn shifted(&self, offset_s: f64) -> Self {
        Self {
            first_start_s: self.first_start_s + offset_s,
            ..self.clone()
        }
    }
}

/// A reference epoch: position of the reference point and, optionally, attitude.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RefEpoch {
    pub time_s: f64,
    pub pos: Geodetic,
    /// Attitude q_b^n, if the reference has it.
    pub att: Option<UnitQuaternion<f64>>,
}

/// A reference trajectory: epochs in increasing time, and where the reference point sits in
/// the body frame relative to the IMU.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Reference {
    pub epochs: Vec<RefEpoch>,
    /// Reference point in body FRD relative to the IMU [m] (0 for an IMU truth trajectory,
    /// the antenna lever arm for GNSS positions).
    pub point_b_m: [f64; 3],
}

impl Reference {
    /// A truth trajectory of the IMU (position and attitude).
    pub fn from_truth(truth: &[NavEpoch]) -> Self {
        Self {
            epochs: truth
                .iter()
                .map(|e| RefEpoch {
                    time_s: e.time_s,
                    pos: e.state.pos,
                    att: Some(e.state.att),
                })
                .collect(),
            point_b_m: [0.0; 3],
        }
    }

    /// GNSS (e.g. withheld RTK) positions of an antenna at `antenna_b_m` in the body frame;
    /// attitude from the fixes' `attitude_rad` when present.
    pub fn from_fixes(log: &PositionLog, antenna_b_m: [f64; 3]) -> Self {
        Self::from_fixes_where(log, antenna_b_m, |_| true)
    }

    /// As [`Reference::from_fixes`], keeping only the fixes `accept` approves (e.g. RTK-fixed
    /// ones, `|f| f.quality == Some(1)`), so that epochs without a trustworthy reference are
    /// not evaluated.
    pub fn from_fixes_where(
        log: &PositionLog,
        antenna_b_m: [f64; 3],
        accept: impl Fn(&Fix) -> bool,
    ) -> Self {
        Self {
            epochs: log
                .fixes
                .iter()
                .filter(|f| accept(f))
                .map(|f| RefEpoch {
                    time_s: f.time_s,
                    pos: Geodetic::new(f.lat_rad, f.lon_rad, f.height_m),
                    att: f.attitude_rad.map(|[r, p, y]| quat_from_euler(r, p, y)),
                })
                .collect(),
            point_b_m: antenna_b_m,
        }
    }
}

/// A solution epoch as the evaluation needs it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SolutionPoint {
    pub time_s: f64,
    pub state: NavState,
    /// Covariance of the IMU position error, NED [m²], if known.
    pub pos_cov_ned_m2: Option<Matrix3<f64>>,
    /// Covariance of the attitude error φ about N, E, D [rad²], if known.
    pub att_cov_rad2: Option<Matrix3<f64>>,
}

impl From<&EkfEpoch> for SolutionPoint {
    fn from(e: &EkfEpoch) -> Self {
        Self {
            time_s: e.time_s,
            state: e.state,
            pos_cov_ned_m2: Some(e.pos_cov_ned_m2),
            att_cov_rad2: Some(e.att_cov_rad2),
        }
    }
}

/// Which side is interpolated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Alignment {
    /// Compare at the solution epochs (dense reference, e.g. a 200 Hz truth).
    ReferenceToSolution,
    /// Compare at the reference epochs (sparse reference, e.g. withheld GNSS fixes).
    SolutionToReference,
}

/// Evaluation options.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalOptions {
    pub alignment: Alignment,
    /// Largest gap between the two epochs an interpolation spans [s].
    pub max_gap_s: f64,
    /// Grid step of the drift curve [s].
    pub curve_step_s: f64,
    /// Confidence c of the two-sided NEES band (e.g. 0.95).
    pub nees_confidence: f64,
}

impl Default for EvalOptions {
    /// Reference to solution, 1.5 s gaps, 1 s curve steps, 95 % NEES band.
    fn default() -> Self {
        Self {
            alignment: Alignment::ReferenceToSolution,
            max_gap_s: 1.5,
            curve_step_s: 1.0,
            nees_confidence: 0.95,
        }
    }
}

/// The error at one evaluated epoch.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ErrorSample {
    pub time_s: f64,
    /// Index of the outage window containing the epoch.
    pub outage: Option<usize>,
    /// Solution − reference along north, east, down [m].
    pub ned_m: [f64; 3],
    /// Roll, pitch, yaw errors [rad], wrapped to (−π, π], when the reference has attitude.
    pub att_rad: Option<[f64; 3]>,
    /// Position σ north, east, down [m] of the solution.
    pub sd_ned_m: Option<[f64; 3]>,
    /// Position NEES δᵀ P⁻¹ δ.
    pub nees: Option<f64>,
    /// Attitude NEES φᵀ P_φ⁻¹ φ, when the reference has attitude and the solution an attitude
    /// covariance; φ [rad] is the rotation vector of q_solution ⊗ q_reference⁻¹, the
    /// navigation-frame misalignment the filter's φ states describe (up to sign, which the
    /// quadratic form does not see).
    #[serde(default)]
    pub att_nees: Option<f64>,
}

impl ErrorSample {
    /// Horizontal error [m].
    pub fn horizontal_m(&self) -> f64 {
        self.ned_m[0].hypot(self.ned_m[1])
    }

    /// 3D error [m].
    pub fn norm_m(&self) -> f64 {
        Vector3::from(self.ned_m).norm()
    }
}

/// Metrics of one outage.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct OutageMetrics {
    /// Index of the window in the list given to [`evaluate`].
    pub index: usize,
    pub window: OutageWindow,
    /// Evaluated epochs inside the window.
    pub samples: usize,
    pub max_horizontal_m: f64,
    /// Horizontal error at the last evaluated epoch of the window, and its time [s].
    pub end_horizontal_m: f64,
    pub end_time_s: f64,
    pub max_abs_height_m: f64,
    pub max_3d_m: f64,
    /// Max |roll|, |pitch|, |heading| errors [rad], when the reference has attitude.
    pub max_abs_att_rad: Option<[f64; 3]>,
    /// Horizontal distance travelled by the reference from the window start [m].
    pub distance_m: f64,
}

/// RMS, mean and max of a set of per-outage values.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Stats {
    pub rms: f64,
    pub mean: f64,
    pub max: f64,
}

impl Stats {
    fn of(values: impl Iterator<Item = f64> + Clone) -> Self {
        let n = values.clone().count().max(1) as f64;
        Self {
            rms: (values.clone().map(|v| v * v).sum::<f64>() / n).sqrt(),
            mean: values.clone().sum::<f64>() / n,
            max: values.fold(0.0, f64::max),
        }
    }
}

/// Across-outage summary.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct OutageSummary {
    pub count: usize,
    pub max_horizontal: Stats,
    pub end_horizontal: Stats,
    pub max_abs_height: Stats,
    pub max_3d: Stats,
    /// Of the max |roll|, |pitch|, |heading| errors [rad].
    pub max_abs_att: Option<[Stats; 3]>,
    pub total_distance_m: f64,
    /// Σ max horizontal / Σ distance × 100 [%].
    pub relative_horizontal_percent: f64,
}

/// Horizontal error against time since the outage start, over outages.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DriftCurve {
    /// Time since the outage start [s].
    pub time_s: Vec<f64>,
    /// Number of outages contributing at each time.
    pub count: Vec<usize>,
    pub mean_m: Vec<f64>,
    pub rms_m: Vec<f64>,
    pub median_m: Vec<f64>,
    pub max_m: Vec<f64>,
}

/// Filter consistency over a set of epochs.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Consistency {
    /// Epochs with a covariance.
    pub epochs: usize,
    /// Share of epochs with |error| < 3σ, north, east, down.
    pub share_within_3sigma: [f64; 3],
    /// Share of epochs with all three inside 3σ.
    pub share_all_within_3sigma: f64,
    /// Share of epochs with north and east inside 3σ.
    #[serde(default)]
    pub share_horizontal_within_3sigma: f64,
    pub mean_nees: f64,
    /// Two-sided NEES band [χ²₃((1 − c)/2), χ²₃((1 + c)/2)].
    pub nees_band: [f64; 2],
    pub share_nees_in_band: f64,
    pub share_nees_below_upper: f64,
    /// Independent groups of epochs (outages; 1 over the whole run) the mean NEES is judged
    /// over.
    #[serde(default)]
    pub groups: usize,
    /// Mean over the groups of each group's mean NEES.
    #[serde(default)]
    pub mean_group_nees: f64,
    /// Two-sided band of `mean_group_nees` for G groups, [χ²_{3G}((1 − c)/2), χ²_{3G}((1 + c)/2)] / G:
    /// the epochs of one outage share its unaided drift, so each group's mean counts as one
    /// χ²₃ draw (its variance is at most that of one draw, which makes the band
    /// conservative).
    #[serde(default)]
    pub mean_nees_band: [f64; 2],
}

impl Consistency {
    /// Whether the mean NEES over the groups lies inside its band.
    pub fn mean_nees_in_band(&self) -> bool {
        self.mean_group_nees >= self.mean_nees_band[0]
            && self.mean_group_nees <= self.mean_nees_band[1]
    }
}

/// The evaluation of one run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OutageReport {
    pub outages: Vec<OutageMetrics>,
    /// Windows without evaluated epochs (no reference or solution there).
    pub unevaluated: Vec<usize>,
    pub summary: OutageSummary,
    pub curve: DriftCurve,
    /// Over the evaluated epochs inside outages.
    pub consistency_outages: Option<Consistency>,
    /// Over every evaluated epoch.
    pub consistency_all: Option<Consistency>,
    /// Every evaluated epoch (for plots).
    pub samples: Vec<ErrorSample>,
}

/// Linear interpolation between two geodetic positions (fraction `u` of the way).
fn lerp_pos(a: &Geodetic, b: &Geodetic, u: f64) -> Geodetic {
    let dlon = wrap_pi(b.lon_rad - a.lon_rad);
    Geodetic::new(
        a.lat_rad + u * (b.lat_rad - a.lat_rad),
        a.lon_rad + u * dlon,
        a.height_m + u * (b.height_m - a.height_m),
    )
}

/// The bracketing pair (i, u) for time `t` in increasing `times`: t = times[i] + u (times[i+1]
/// − times[i]), or u = 0 on an exact hit; `None` outside or across a gap > `max_gap`.
fn bracket(times: &[f64], t: f64, max_gap: f64) -> Option<(usize, f64)> {
    let i = times.partition_point(|&x| x <= t);
    if i == 0 {
        return None;
    }
    let i = i - 1;
    if times[i] == t {
        return Some((i, 0.0));
    }
    let next = *times.get(i + 1)?;
    let gap = next - times[i];
    (gap <= max_gap).then(|| (i, (t - times[i]) / gap))
}

fn check_increasing(times: impl Iterator<Item = f64>, what: &str) -> Result<(), OutageError> {
    let mut last = f64::NEG_INFINITY;
    let mut n = 0;
    for t in times {
        if !(t.is_finite() && t > last) {
            return Err(OutageError::BadInput(format!(
                "{what} time {t} s at index {n} is not finite and increasing"
            )));
        }
        last = t;
        n += 1;
    }
    if n == 0 {
        return Err(OutageError::BadInput(format!("the {what} is empty")));
    }
    Ok(())
}

/// The error of solution `sol` against reference `reference` (both at the same time).
fn error_at(
    time_s: f64,
    sol: &NavState,
    cov: Covariances,
    ref_pos: &Geodetic,
    ref_att: Option<&UnitQuaternion<f64>>,
    point_b: &Vector3<f64>,
    windows: &[OutageWindow],
) -> ErrorSample {
    let point = if point_b.iter().all(|x| *x == 0.0) {
        sol.pos
    } else {
        offset_to_geodetic(&sol.pos, &(sol.att * point_b))
    };
    let d = ned_offset(ref_pos, &point);
    let att_rad = ref_att.map(|q| {
        let a = euler_from_quat(&sol.att);
        let b = euler_from_quat(q);
        std::array::from_fn(|i| wrap_pi(a[i] - b[i]))
    });
    let (sd_ned_m, nees) = match cov.pos_ned_m2 {
        Some(p) => {
            let sd = std::array::from_fn(|i| p[(i, i)].sqrt());
            (Some(sd), quadratic_form(&p, &d))
        }
        None => (None, None),
    };
    let att_nees = match (ref_att, cov.att_rad2) {
        (Some(q), Some(p)) => quadratic_form(&p, &(sol.att * q.inverse()).scaled_axis()),
        _ => None,
    };
    ErrorSample {
        time_s,
        outage: windows.iter().position(|w| w.contains(time_s)),
        ned_m: d.into(),
        att_rad,
        sd_ned_m,
        nees,
        att_nees,
    }
}

/// The covariances of a solution epoch that the NEES needs.
#[derive(Clone, Copy, Debug)]
struct Covariances {
    /// Position error, NED [m²].
    pos_ned_m2: Option<Matrix3<f64>>,
    /// Attitude error φ, N, E, D [rad²].
    att_rad2: Option<Matrix3<f64>>,
}

impl Covariances {
    fn of(s: &SolutionPoint) -> Self {
        Self {
            pos_ned_m2: s.pos_cov_ned_m2,
            att_rad2: s.att_cov_rad2,
        }
    }

    /// Linear interpolation a fraction `u` of the way to `b` (`None` unless both are known).
    fn lerp(self, b: Self, u: f64) -> Self {
        let mix = |x: Option<Matrix3<f64>>, y: Option<Matrix3<f64>>| Some(x? + (y? - x?) * u);
        Self {
            pos_ned_m2: mix(self.pos_ned_m2, b.pos_ned_m2),
            att_rad2: mix(self.att_rad2, b.att_rad2),
        }
    }
}

/// xᵀ P⁻¹ x, `None` if P is not positive definite.
fn quadratic_form(p: &Matrix3<f64>, x: &Vector3<f64>) -> Option<f64> {
    p.cholesky().map(|c| x.dot(&c.solve(x)))
}

/// The errors of `solution` against `reference` at the aligned epochs.
fn samples(
    solution: &[SolutionPoint],
    reference: &Reference,
    windows: &[OutageWindow],
    opts: &EvalOptions,
) -> Vec<ErrorSample> {
    let point_b = Vector3::from(reference.point_b_m);
    let mut out = Vec::new();
    match opts.alignment {
        Alignment::ReferenceToSolution => {
            let times: Vec<f64> = reference.epochs.iter().map(|e| e.time_s).collect();
            for s in solution {
                let Some((i, u)) = bracket(&times, s.time_s, opts.max_gap_s) else {
                    continue;
                };
                let a = &reference.epochs[i];
                let (pos, att) = if u == 0.0 {
                    (a.pos, a.att)
                } else {
                    let b = &reference.epochs[i + 1];
                    let att = match (a.att, b.att) {
                        (Some(qa), Some(qb)) => Some(qa.slerp(&qb, u)),
                        _ => None,
                    };
                    (lerp_pos(&a.pos, &b.pos, u), att)
                };
                out.push(error_at(
                    s.time_s,
                    &s.state,
                    Covariances::of(s),
                    &pos,
                    att.as_ref(),
                    &point_b,
                    windows,
                ));
            }
        }
        Alignment::SolutionToReference => {
            let times: Vec<f64> = solution.iter().map(|e| e.time_s).collect();
            for r in &reference.epochs {
                let Some((i, u)) = bracket(&times, r.time_s, opts.max_gap_s) else {
                    continue;
                };
                let a = &solution[i];
                let (state, cov) = if u == 0.0 {
                    (a.state, Covariances::of(a))
                } else {
                    let b = &solution[i + 1];
                    let state = NavState {
                        pos: lerp_pos(&a.state.pos, &b.state.pos, u),
                        vel_ned_m_s: a.state.vel_ned_m_s.lerp(&b.state.vel_ned_m_s, u),
                        att: a.state.att.slerp(&b.state.att, u),
                    };
                    (state, Covariances::of(a).lerp(Covariances::of(b), u))
                };
                out.push(error_at(
                    r.time_s,
                    &state,
                    cov,
                    &r.pos,
                    r.att.as_ref(),
                    &point_b,
                    windows,
                ));
            }
        }
    }
    out
}

/// Consistency of a set of samples (those with a covariance); `None` if there are none. The
/// groups for the mean-NEES band are the samples' outages (all samples without one form one
/// group).
pub fn consistency<'a>(
    samples: impl Iterator<Item = &'a ErrorSample>,
    confidence: f64,
) -> Option<Consistency> {
    let lower = chi2_quantile(0.5 * (1.0 - confidence), 3.0);
    let upper = chi2_quantile(0.5 * (1.0 + confidence), 3.0);
    let (mut n, mut within, mut all, mut horizontal, mut nees_sum, mut in_band, mut below) =
        (0usize, [0usize; 3], 0usize, 0usize, 0.0, 0usize, 0usize);
    // (outage, NEES sum, count) per group, in order of appearance.
    let mut groups: Vec<(Option<usize>, f64, usize)> = Vec::new();
    for s in samples {
        let (Some(sd), Some(nees)) = (s.sd_ned_m, s.nees) else {
            continue;
        };
        n += 1;
        let inside: [bool; 3] = std::array::from_fn(|i| s.ned_m[i].abs() < 3.0 * sd[i]);
        for (w, ok) in within.iter_mut().zip(inside) {
            *w += usize::from(ok);
        }
        all += usize::from(inside.iter().all(|x| *x));
        horizontal += usize::from(inside[0] && inside[1]);
        nees_sum += nees;
        in_band += usize::from(nees >= lower && nees <= upper);
        below += usize::from(nees <= upper);
        match groups.iter_mut().find(|g| g.0 == s.outage) {
            Some(g) => {
                g.1 += nees;
                g.2 += 1;
            }
            None => groups.push((s.outage, nees, 1)),
        }
    }
    (n > 0).then(|| {
        let share = |k: usize| k as f64 / n as f64;
        let g = groups.len() as f64;
        let dof = 3.0 * g;
        Consistency {
            epochs: n,
            share_within_3sigma: within.map(share),
            share_all_within_3sigma: share(all),
            share_horizontal_within_3sigma: share(horizontal),
            mean_nees: nees_sum / n as f64,
            nees_band: [lower, upper],
            share_nees_in_band: share(in_band),
            share_nees_below_upper: share(below),
            groups: groups.len(),
            mean_group_nees: groups.iter().map(|(_, s, k)| s / *k as f64).sum::<f64>() / g,
            mean_nees_band: [
                chi2_quantile(0.5 * (1.0 - confidence), dof) / g,
                chi2_quantile(0.5 * (1.0 + confidence), dof) / g,
            ],
        }
    })
}

/// The drift curve of the per-outage horizontal error series (time since start, error).
fn drift_curve(series: &[Vec<(f64, f64)>], step: f64, max_len: f64) -> DriftCurve {
    let mut curve = DriftCurve {
        time_s: Vec::new(),
        count: Vec::new(),
        mean_m: Vec::new(),
        rms_m: Vec::new(),
        median_m: Vec::new(),
        max_m: Vec::new(),
    };
    let steps = (max_len / step + 1e-9).floor() as usize;
    for k in 1..=steps {
        let t = k as f64 * step;
        let mut values: Vec<f64> = series
            .iter()
            .filter_map(|s| {
                let i = s.partition_point(|p| p.0 < t);
                let b = s.get(i)?;
                if b.0 == t || i == 0 {
                    return (b.0 == t).then_some(b.1);
                }
                let a = s[i - 1];
                Some(a.1 + (b.1 - a.1) * (t - a.0) / (b.0 - a.0))
            })
            .collect();
        if values.is_empty() {
            continue;
        }
        values.sort_by(f64::total_cmp);
        let n = values.len();
        let median = if n % 2 == 1 {
            values[n / 2]
        } else {
            0.5 * (values[n / 2 - 1] + values[n / 2])
        };
        curve.time_s.push(t);
        curve.count.push(n);
        curve.mean_m.push(values.iter().sum::<f64>() / n as f64);
        curve
            .rms_m
            .push((values.iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt());
        curve.median_m.push(median);
        curve.max_m.push(values[n - 1]);
    }
    curve
}

/// Evaluates `solution` against `reference` in the outage `windows` (see the module docs).
///
/// # Errors
/// Invalid or overlapping windows, an empty or non-increasing solution or reference, or
/// options out of range.
pub fn evaluate(
    solution: &[SolutionPoint],
    reference: &Reference,
    windows: &[OutageWindow],
    opts: &EvalOptions,
) -> Result<OutageReport, OutageError> {
    validate_windows(windows)?;
    check_increasing(solution.iter().map(|s| s.time_s), "solution")?;
    check_increasing(reference.epochs.iter().map(|e| e.time_s), "reference")?;
    let valid = opts.max_gap_s.is_finite()
        && opts.max_gap_s >= 0.0
        && opts.curve_step_s.is_finite()
        && opts.curve_step_s > 0.0
        && opts.nees_confidence > 0.0
        && opts.nees_confidence < 1.0
        && reference.point_b_m.iter().all(|x| x.is_finite());
    if !valid {
        return Err(OutageError::InvalidOption(format!("{opts:?}")));
    }
    let samples = samples(solution, reference, windows, opts);
    let ref_times: Vec<f64> = reference.epochs.iter().map(|e| e.time_s).collect();
    let mut outages = Vec::new();
    let mut unevaluated = Vec::new();
    let mut series = Vec::new();
    for (index, w) in windows.iter().enumerate() {
        let inside: Vec<&ErrorSample> =
            samples.iter().filter(|s| s.outage == Some(index)).collect();
        let Some(last) = inside.last() else {
            unevaluated.push(index);
            continue;
        };
        // Distance: reference positions at the window start (interpolated, if possible)
        // and at the reference epochs inside the window.
        let mut path: Vec<Geodetic> = Vec::new();
        if let Some((i, u)) = bracket(&ref_times, w.start_s, opts.max_gap_s) {
            let a = &reference.epochs[i];
            path.push(match reference.epochs.get(i + 1) {
                Some(b) if u > 0.0 => lerp_pos(&a.pos, &b.pos, u),
                _ => a.pos,
            });
        }
        let lo = ref_times.partition_point(|&t| t <= w.start_s);
        let hi = ref_times.partition_point(|&t| t <= w.end_s);
        path.extend(reference.epochs[lo..hi].iter().map(|e| e.pos));
        let distance_m = path
            .windows(2)
            .map(|p| ned_offset(&p[0], &p[1]).xy().norm())
            .sum();
        let max_abs_att_rad = inside[0].att_rad.map(|_| {
            let mut m = [0.0f64; 3];
            for s in &inside {
                if let Some(a) = s.att_rad {
                    for i in 0..3 {
                        m[i] = m[i].max(a[i].abs());
                    }
                }
            }
            m
        });
        outages.push(OutageMetrics {
            index,
            window: *w,
            samples: inside.len(),
            max_horizontal_m: inside.iter().map(|s| s.horizontal_m()).fold(0.0, f64::max),
            end_horizontal_m: last.horizontal_m(),
            end_time_s: last.time_s,
            max_abs_height_m: inside.iter().map(|s| s.ned_m[2].abs()).fold(0.0, f64::max),
            max_3d_m: inside.iter().map(|s| s.norm_m()).fold(0.0, f64::max),
            max_abs_att_rad,
            distance_m,
        });
        series.push(
            inside
                .iter()
                .map(|s| (s.time_s - w.start_s, s.horizontal_m()))
                .collect::<Vec<_>>(),
        );
    }
    let total_distance_m: f64 = outages.iter().map(|o| o.distance_m).sum();
    let sum_max: f64 = outages.iter().map(|o| o.max_horizontal_m).sum();
    let max_abs_att = (!outages.is_empty() && outages.iter().all(|o| o.max_abs_att_rad.is_some()))
        .then(|| {
            std::array::from_fn(|i| {
                Stats::of(
                    outages
                        .iter()
                        .map(move |o| o.max_abs_att_rad.unwrap_or_default()[i]),
                )
            })
        });
    let summary = OutageSummary {
        count: outages.len(),
        max_horizontal: Stats::of(outages.iter().map(|o| o.max_horizontal_m)),
        end_horizontal: Stats::of(outages.iter().map(|o| o.end_horizontal_m)),
        max_abs_height: Stats::of(outages.iter().map(|o| o.max_abs_height_m)),
        max_3d: Stats::of(outages.iter().map(|o| o.max_3d_m)),
        max_abs_att,
        total_distance_m,
        relative_horizontal_percent: if total_distance_m > 0.0 {
            100.0 * sum_max / total_distance_m
        } else {
            f64::NAN
        },
    };
    let max_len = windows
        .iter()
        .map(OutageWindow::length_s)
        .fold(0.0, f64::max);
    let curve = drift_curve(&series, opts.curve_step_s, max_len);
    Ok(OutageReport {
        outages,
        unevaluated,
        summary,
        curve,
        consistency_outages: consistency(
            samples.iter().filter(|s| s.outage.is_some()),
            opts.nees_confidence,
        ),
        consistency_all: consistency(samples.iter(), opts.nees_confidence),
        samples,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn windows_are_half_open() {
        let w = OutageWindow::new(10.0, 25.0).unwrap();
        assert!(!w.contains(10.0) && w.contains(10.001) && w.contains(25.0) && !w.contains(25.001));
        assert_eq!(w.length_s(), 15.0);
        assert!(OutageWindow::new(5.0, 5.0).is_err());
        assert!(OutageWindow::new(f64::NAN, 5.0).is_err());
        let overlapping = [w, OutageWindow::new(20.0, 30.0).unwrap()];
        assert_eq!(
            validate_windows(&overlapping),
            Err(OutageError::Overlap {
                index: 1,
                start_s: 20.0,
                previous_end_s: 25.0
            })
        );
        let touching = [w, OutageWindow::new(25.0, 30.0).unwrap()];
        assert!(validate_windows(&touching).is_ok());
    }

    #[test]
    fn drive0708_scheme_on_a_548_7_s_log() {
        // rtklibexplorer's coasts: 15 s from 40 s after the start, 30 s of GNSS between,
        // none reaching into the last 30 s: starts 40, 85, …, 490 (the next, 535, would end
        // after 548.7 − 30 = 518.7).
        let t0 = 243_258.25;
        let sets = OutageSchedule::drive0708().windows(t0, t0 + 548.7).unwrap();
        assert_eq!(sets.len(), 1);
        let w = &sets[0].windows;
        assert_eq!(sets[0].length_s, 15.0);
        assert_eq!(w.len(), 11);
        for (k, win) in w.iter().enumerate() {
            let start = 40.0 + 45.0 * k as f64;
            assert!((win.start_s - t0 - start).abs() < 1e-9, "{k}: {win:?}");
            assert!((win.length_s() - 15.0).abs() < 1e-9);
        }
        assert!((w[10].end_s - t0 - 505.0).abs() < 1e-9);
        assert!(validate_windows(w).is_ok());
        // A log ending 1 ns after the last window's limit keeps it; 1 ms earlier drops it.
        assert_eq!(
            OutageSchedule::drive0708().windows(0.0, 535.0).unwrap()[0]
                .windows
                .len(),
            11
        );
        assert_eq!(
            OutageSchedule::drive0708().windows(0.0, 534.999).unwrap()[0]
                .windows
                .len(),
            10
        );
    }

    #[test]
    fn gps_seconds_of_week_resolve_in_the_week_of_the_data() {
        let week = 2374.0 * GPS_WEEK_S;
        assert_eq!(
            gps_time_from_sow(243_298.499, week + 243_258.499),
            week + 243_298.499
        );
        // Across a week boundary, either way.
        assert_eq!(
            gps_time_from_sow(100.0, week + 604_000.0),
            week + GPS_WEEK_S + 100.0
        );
        assert_eq!(
            gps_time_from_sow(604_000.0, week + 100.0),
            week - GPS_WEEK_S + 604_000.0
        );
    }

    #[test]
    fn the_issue_16_schemes_from_an_absolute_first_start() {
        // drive0708: GNSS from SOW 243258.499 to 243807.499 (week 2374); outages of 15, 30 and
        // 60 s from SOW 243298.499 every 45, 90 and 180 s, none in the last 30 s: 11, 5 and 3
        // windows, whatever the start of the logs (the IMU's start is later, 243261.729).
        let week = 2374.0 * GPS_WEEK_S;
        for data_start in [243_258.499, 243_261.729] {
            for (length, every, count, last_start) in [
                (15.0, 45.0, 11, 243_748.499),
                (30.0, 90.0, 5, 243_658.499),
                (60.0, 180.0, 3, 243_658.499),
            ] {
                let s = OutageSchedule {
                    first_start_s: 243_298.499,
                    origin: TimeOrigin::GpsSecondsOfWeek,
                    lengths_s: vec![length],
                    spacing: Spacing::Period(every),
                    end_margin_s: 30.0,
                    max_count: None,
                };
                let w = &s.windows(week + data_start, week + 243_807.499).unwrap()[0].windows;
                assert_eq!(w.len(), count, "{length} s");
                assert!((w[0].start_s - week - 243_298.499).abs() < 1e-6);
                assert!((w[count - 1].start_s - week - last_start).abs() < 1e-6);
            }
        }
        // A first start before the data is refused.
        let early = OutageSchedule {
            first_start_s: 243_200.0,
            origin: TimeOrigin::GpsSecondsOfWeek,
            ..OutageSchedule::drive0708()
        };
        assert!(
            early
                .windows(week + 243_258.499, week + 243_807.499)
                .is_err()
        );
        // Explicit windows in seconds of week: resolved, and refused outside the data.
        let sow = [OutageWindow::new(243_300.0, 243_315.0).unwrap()];
        let abs = absolute_windows(
            &sow,
            TimeOrigin::GpsSecondsOfWeek,
            week + 243_258.5,
            week + 243_807.5,
        )
        .unwrap();
        assert_eq!(
            (abs[0].start_s - week, abs[0].length_s()),
            (243_300.0, 15.0)
        );
        let e = absolute_windows(
            &sow,
            TimeOrigin::GpsSecondsOfWeek,
            week + 243_310.0,
            week + 243_807.5,
        )
        .unwrap_err();
        assert!(e.to_string().contains("not inside the data"), "{e}");
    }

    #[test]
    fn sixty_seconds_every_180_s_and_its_shifted_copies_tile_the_run() {
        // 1800 s run, first outage after 300 s of convergence: starts 300, 480, …, 1740.
        let base = OutageSchedule::kf_gins(300.0);
        let sets = base.windows(0.0, 1800.0).unwrap();
        let w0 = &sets[0].windows;
        assert_eq!(w0.len(), 9);
        assert_eq!((w0[0].start_s, w0[0].end_s), (300.0, 360.0));
        assert_eq!((w0[8].start_s, w0[8].end_s), (1740.0, 1800.0));
        // KF-GINS' two extra schedules shifted by 60 s and 120 s cover the rest exactly once.
        let mut all: Vec<OutageWindow> = w0.clone();
        for offset in [60.0, 120.0] {
            let shifted = base.shifted(offset).windows(0.0, 1800.0).unwrap();
            assert_eq!(shifted[0].windows.len(), 8);
            all.extend(&shifted[0].windows);
        }
        all.sort_by(|a, b| a.start_s.total_cmp(&b.start_s));
        assert!(validate_windows(&all).is_ok());
        for pair in all.windows(2) {
            assert_eq!(pair[0].end_s, pair[1].start_s);
        }
        assert_eq!((all[0].start_s, all[all.len() - 1].end_s), (300.0, 1800.0));
        // Several lengths, a count limit and an end margin.
        let schedule = OutageSchedule {
            first_start_s: 100.0,
            origin: TimeOrigin::DataStart,
            lengths_s: vec![30.0, 60.0],
            spacing: Spacing::Period(180.0),
            end_margin_s: 50.0,
            max_count: Some(5),
        };
        let sets = schedule.windows(0.0, 1000.0).unwrap();
        assert_eq!(sets.len(), 2);
        // Starts 100, 280, 460, 640, (820: 820 + 30 ≤ 950 but the count stops at 5).
        assert_eq!(sets[0].windows.len(), 5);
        // 60 s: 100, 280, 460, 640, 820 + 60 = 880 ≤ 950.
        assert_eq!(sets[1].windows.len(), 5);
        let schedule = OutageSchedule {
            max_count: None,
            ..schedule
        };
        let sets = schedule.windows(0.0, 1000.0).unwrap();
        assert_eq!([sets[0].windows.len(), sets[1].windows.len()], [5, 5]);
        let sets = schedule.windows(0.0, 1100.0).unwrap();
        assert_eq!([sets[0].windows.len(), sets[1].windows.len()], [6, 5]);
    }

    #[test]
    fn schedule_errors() {
        let mut s = OutageSchedule::kf_gins(300.0);
        s.spacing = Spacing::Period(30.0);
        assert!(matches!(
            s.windows(0.0, 1000.0),
            Err(OutageError::InvalidSchedule(_))
        ));
        s.spacing = Spacing::Gap(-1.0);
        assert!(s.windows(0.0, 1000.0).is_err());
        s.spacing = Spacing::Gap(0.0);
        assert!(s.windows(0.0, 1000.0).is_ok());
        s.lengths_s = vec![0.0];
        assert!(s.windows(0.0, 1000.0).is_err());
        s.lengths_s = vec![];
        assert!(s.windows(0.0, 1000.0).is_err());
        assert!(OutageSchedule::kf_gins(-1.0).windows(0.0, 1000.0).is_err());
        assert!(OutageSchedule::kf_gins(0.0).windows(10.0, 10.0).is_err());
        // A run shorter than the first outage has none.
        let sets = OutageSchedule::kf_gins(300.0).windows(0.0, 200.0).unwrap();
        assert!(sets[0].windows.is_empty());
    }

    fn origin() -> Geodetic {
        Geodetic::from_degrees(45.0, 7.0, 250.0)
    }

    /// A straight drive north at 10 m/s, level, heading 0, sampled every `dt` for 100 s.
    fn truth(dt: f64) -> Vec<NavEpoch> {
        let n = (100.0 / dt).round() as usize;
        (0..=n)
            .map(|k| {
                let t = k as f64 * dt;
                NavEpoch {
                    time_s: t,
                    state: NavState::from_euler(
                        offset_to_geodetic(&origin(), &Vector3::new(10.0 * t, 0.0, 0.0)),
                        Vector3::new(10.0, 0.0, 0.0),
                        [0.0, 0.0, 0.0],
                    ),
                }
            })
            .collect()
    }

    fn windows() -> Vec<OutageWindow> {
        vec![
            OutageWindow::new(20.0, 40.0).unwrap(),
            OutageWindow::new(60.0, 70.0).unwrap(),
        ]
    }

    /// The error profile of the synthetic solution: in the first outage δN = 0.01 τ²,
    /// δE = 0.02 τ, δD = −0.005 τ and a heading error 0.001 τ rad (τ = time since the
    /// start); in the second δN = 0.05 τ; zero elsewhere.
    fn profile(t: f64) -> (Vector3<f64>, f64) {
        if t > 20.0 && t <= 40.0 {
            let tau = t - 20.0;
            (
                Vector3::new(0.01 * tau * tau, 0.02 * tau, -0.005 * tau),
                0.001 * tau,
            )
        } else if t > 60.0 && t <= 70.0 {
            (Vector3::new(0.05 * (t - 60.0), 0.0, 0.0), 0.0)
        } else {
            (Vector3::zeros(), 0.0)
        }
    }

    /// The truth moved by the profile, with σ = 1 m on every axis.
    fn solution(truth: &[NavEpoch]) -> Vec<SolutionPoint> {
        truth
            .iter()
            .map(|e| {
                let (d, yaw) = profile(e.time_s);
                SolutionPoint {
                    time_s: e.time_s,
                    state: NavState {
                        pos: offset_to_geodetic(&e.state.pos, &d),
                        att: quat_from_euler(0.0, 0.0, yaw),
                        ..e.state
                    },
                    pos_cov_ned_m2: Some(Matrix3::identity()),
                    att_cov_rad2: None,
                }
            })
            .collect()
    }

    fn close(a: f64, b: f64, tol: f64, what: &str) {
        assert!((a - b).abs() <= tol, "{what}: {a} vs {b}");
    }

    #[test]
    fn attitude_nees_is_the_squared_heading_error_over_its_variance() {
        // The profile's heading error is 0.001 τ rad about D (roll and pitch of both zero), so
        // φ = (0, 0, ±0.001 τ) and with P_φ = diag(1e-6, 1e-6, 4e-6) rad² NEES = τ² / 4.
        let truth = truth(0.1);
        let mut sol = solution(&truth);
        for p in &mut sol {
            p.att_cov_rad2 = Some(Matrix3::from_diagonal(&Vector3::new(1e-6, 1e-6, 4e-6)));
        }
        let report = evaluate(
            &sol,
            &Reference::from_truth(&truth),
            &windows(),
            &EvalOptions::default(),
        )
        .unwrap();
        let mut checked = 0;
        for s in report.samples.iter().filter(|s| s.outage == Some(0)) {
            let tau = s.time_s - 20.0;
            close(
                s.att_nees.unwrap(),
                tau * tau / 4.0,
                1e-9 * (1.0 + tau * tau),
                "NEES",
            );
            checked += 1;
        }
        assert_eq!(checked, 200);
        // Outside the first outage the heading error is zero.
        assert!(
            report
                .samples
                .iter()
                .filter(|s| s.outage != Some(0))
                .all(|s| s.att_nees.unwrap() < 1e-18)
        );
        // Without a reference attitude there is no attitude NEES.
        let fixes = Reference::from_truth(&truth);
        let no_att = Reference {
            epochs: fixes
                .epochs
                .iter()
                .map(|e| RefEpoch { att: None, ..*e })
                .collect(),
            ..fixes
        };
        let report = evaluate(&sol, &no_att, &windows(), &EvalOptions::default()).unwrap();
        assert!(report.samples.iter().all(|s| s.att_nees.is_none()));
    }

    #[test]
    fn metrics_of_a_known_error_profile() {
        let truth = truth(0.1);
        let sol = solution(&truth);
        let report = evaluate(
            &sol,
            &Reference::from_truth(&truth),
            &windows(),
            &EvalOptions::default(),
        )
        .unwrap();
        assert_eq!(report.outages.len(), 2);
        assert!(report.unevaluated.is_empty());
        let (o1, o2) = (&report.outages[0], &report.outages[1]);
        // Outage 1: τ = 0.1 … 20 s (200 epochs); the maxima are at its end, τ = 20.
        assert_eq!(o1.samples, 200);
        let h1 = 4.0f64.hypot(0.4);
        // The exact ECEF offsets differ from the NED profile by ~|δ|²/R and the 10 m/s
        // motion by ~(200 m)²/R ≈ 6 mm: tolerances 1 cm.
        close(o1.max_horizontal_m, h1, 1e-2, "max h");
        close(o1.end_horizontal_m, h1, 1e-2, "end h");
        assert_eq!(o1.end_time_s, 40.0);
        close(o1.max_abs_height_m, 0.1, 1e-2, "height");
        close(o1.max_3d_m, (16.0f64 + 0.16 + 0.01).sqrt(), 1e-2, "3D");
        let att = o1.max_abs_att_rad.unwrap();
        close(att[2], 0.02, 1e-12, "heading");
        assert!(att[0] < 1e-12 && att[1] < 1e-12);
        close(o1.distance_m, 200.0, 1e-3, "distance");
        // Outage 2: max 0.5 m over 100 m.
        close(o2.max_horizontal_m, 0.5, 1e-2, "max h 2");
        close(o2.distance_m, 100.0, 1e-3, "distance 2");
        let s = &report.summary;
        assert_eq!(s.count, 2);
        close(
            s.max_horizontal.rms,
            ((h1 * h1 + 0.25) / 2.0).sqrt(),
            1e-2,
            "RMS",
        );
        close(s.max_horizontal.mean, (h1 + 0.5) / 2.0, 1e-2, "mean");
        close(s.max_horizontal.max, h1, 1e-2, "max");
        close(
            s.relative_horizontal_percent,
            100.0 * (h1 + 0.5) / 300.0,
            1e-2,
            "relative",
        );
        close(s.max_abs_att.unwrap()[2].max, 0.02, 1e-12, "heading max");
        // Drift curve at 1 s steps to 20 s: at τ = k both outages contribute up to 10 s.
        let c = &report.curve;
        assert_eq!(c.time_s.len(), 20);
        for (i, &t) in c.time_s.iter().enumerate() {
            let e1 = (0.01 * t * t).hypot(0.02 * t);
            let e2 = 0.05 * t;
            if t <= 10.0 {
                assert_eq!(c.count[i], 2);
                close(c.mean_m[i], (e1 + e2) / 2.0, 1e-2, "curve mean");
                close(c.max_m[i], e1.max(e2), 1e-2, "curve max");
                close(
                    c.rms_m[i],
                    ((e1 * e1 + e2 * e2) / 2.0).sqrt(),
                    1e-2,
                    "curve rms",
                );
            } else {
                assert_eq!(c.count[i], 1);
                close(c.median_m[i], e1, 1e-2, "curve median");
            }
        }
        // Consistency with σ = 1 m: NEES = |δ|²; δN = 0.01 τ² leaves 3σ after τ = 17.32 s
        // (the 27 epochs τ = 17.4 … 20); the NEES band [0.216, 9.35] holds the epochs with
        // 0.465 m ≤ |δ| ≤ 3.06 m.
        let inside = report.consistency_outages.unwrap();
        assert_eq!(inside.epochs, 300);
        assert_eq!(inside.share_within_3sigma, [1.0 - 27.0 / 300.0, 1.0, 1.0]);
        assert_eq!(inside.share_all_within_3sigma, 1.0 - 27.0 / 300.0);
        let band = inside.nees_band;
        close(band[0], 0.2157952826238981, 1e-9, "χ²₃(0.025)");
        close(band[1], 9.348403604496148, 1e-9, "χ²₃(0.975)");
        let expected_in_band = sol
            .iter()
            .filter(|p| windows().iter().any(|w| w.contains(p.time_s)))
            .filter(|p| {
                let n2 = profile(p.time_s).0.norm_squared();
                n2 >= band[0] && n2 <= band[1]
            })
            .count();
        close(
            inside.share_nees_in_band,
            expected_in_band as f64 / 300.0,
            1.5 / 300.0,
            "in band",
        );
        let all = report.consistency_all.unwrap();
        assert_eq!(all.epochs, 1001);
        // Outside the outages the error is 0: NEES 0, below the band.
        assert!(all.share_nees_in_band < inside.share_nees_in_band);
        assert_eq!(report.samples.len(), 1001);
    }

    #[test]
    fn sparse_references_and_lever_arms() {
        let dense = truth(0.1);
        let sol = solution(&dense);
        // The reference at 1 Hz, interpolated to the 10 Hz solution: a straight line is
        // interpolated exactly (to its curvature, ~1 mm), so the metrics do not change.
        let sparse: Vec<NavEpoch> = dense.iter().step_by(10).copied().collect();
        let a = evaluate(
            &sol,
            &Reference::from_truth(&sparse),
            &windows(),
            &EvalOptions::default(),
        )
        .unwrap();
        close(
            a.outages[0].max_horizontal_m,
            4.0f64.hypot(0.4),
            1e-2,
            "interpolated reference",
        );
        assert_eq!(a.outages[0].samples, 200);
        // Too short a gap allowance leaves nothing to compare between the 1 Hz epochs.
        let strict = EvalOptions {
            max_gap_s: 0.5,
            ..EvalOptions::default()
        };
        let b = evaluate(&sol, &Reference::from_truth(&sparse), &windows(), &strict).unwrap();
        assert_eq!(b.outages[0].samples, 20);
        // The solution interpolated to the reference epochs instead.
        let to_ref = EvalOptions {
            alignment: Alignment::SolutionToReference,
            ..EvalOptions::default()
        };
        let c = evaluate(&sol, &Reference::from_truth(&sparse), &windows(), &to_ref).unwrap();
        assert_eq!(c.outages[0].samples, 20);
        close(
            c.outages[0].max_horizontal_m,
            4.0f64.hypot(0.4),
            1e-2,
            "solution to reference",
        );
        // GNSS antenna positions 1.5 m ahead, 0.3 m right and 1 m above the IMU, without
        // attitude, against the error-free solution: zero errors once the lever arm is used.
        let lever = [1.5, 0.3, -1.0];
        let fixes = PositionLog {
            fixes: sparse
                .iter()
                .map(|e| {
                    let p = offset_to_geodetic(&e.state.pos, &(e.state.att * Vector3::from(lever)));
                    Fix {
                        time_s: e.time_s,
                        lat_rad: p.lat_rad,
                        lon_rad: p.lon_rad,
                        height_m: p.height_m,
                        vel_ned_m_s: None,
                        sd_ned_m: None,
                        quality: Some(1),
                        attitude_rad: None,
                    }
                })
                .collect(),
        };
        let exact: Vec<SolutionPoint> = dense
            .iter()
            .map(|e| SolutionPoint {
                time_s: e.time_s,
                state: e.state,
                pos_cov_ned_m2: None,
                att_cov_rad2: None,
            })
            .collect();
        let r = evaluate(
            &exact,
            &Reference::from_fixes(&fixes, lever),
            &windows(),
            &to_ref,
        )
        .unwrap();
        assert!(r.summary.max_3d.max < 1e-6, "{:?}", r.summary);
        assert!(r.outages[0].max_abs_att_rad.is_none() && r.summary.max_abs_att.is_none());
        assert!(r.consistency_all.is_none());
        // Without it, the 1.8 m offset shows.
        let no_lever = evaluate(
            &exact,
            &Reference::from_fixes(&fixes, [0.0; 3]),
            &windows(),
            &to_ref,
        )
        .unwrap();
        close(
            no_lever.summary.max_3d.max,
            (1.5f64 * 1.5 + 0.09 + 1.0).sqrt(),
            1e-6,
            "lever",
        );
        // Keeping only "RTK-fixed" fixes: mark the fixes inside the first outage as float;
        // that outage then has no reference and is reported as unevaluated.
        let mut degraded = fixes.clone();
        for f in &mut degraded.fixes {
            if windows()[0].contains(f.time_s) {
                f.quality = Some(2);
            }
        }
        let fixed_only = Reference::from_fixes_where(&degraded, lever, |f| f.quality == Some(1));
        assert_eq!(fixed_only.epochs.len(), fixes.fixes.len() - 20);
        let r = evaluate(&exact, &fixed_only, &windows(), &to_ref).unwrap();
        assert_eq!(r.unevaluated, vec![0]);
        assert_eq!(r.outages.len(), 1);
    }

    #[test]
    fn evaluation_input_errors() {
        let truth = truth(1.0);
        let sol = solution(&truth);
        let reference = Reference::from_truth(&truth);
        let opts = EvalOptions::default();
        assert!(matches!(
            evaluate(&[], &reference, &windows(), &opts),
            Err(OutageError::BadInput(_))
        ));
        let mut backwards = sol.clone();
        backwards.swap(3, 4);
        assert!(evaluate(&backwards, &reference, &windows(), &opts).is_err());
        let bad = EvalOptions {
            nees_confidence: 1.0,
            ..opts
        };
        assert!(matches!(
            evaluate(&sol, &reference, &windows(), &bad),
            Err(OutageError::InvalidOption(_))
        ));
        let mut reversed = windows();
        reversed.reverse();
        assert!(matches!(
            evaluate(&sol, &reference, &reversed, &opts),
            Err(OutageError::Overlap { .. })
        ));
        // A window beyond the data is reported as unevaluated.
        let mut extra = windows();
        extra.push(OutageWindow::new(500.0, 560.0).unwrap());
        let r = evaluate(&sol, &reference, &extra, &opts).unwrap();
        assert_eq!(r.unevaluated, vec![2]);
        assert_eq!(r.summary.count, 2);
    }
}
