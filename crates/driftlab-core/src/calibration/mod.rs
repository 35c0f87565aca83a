//! Deterministic sensor errors: the six-position (and more-position) accelerometer test, the
//! rate-table gyroscope test and the static gyro bias. Pure numerics: window summaries or
//! samples in, plain structs out; no files, no cache.
//!
//! # Model
//!
//! For each sensor triad (three gyroscopes or three accelerometers),
//!
//! ```text
//! m = (I + S + M)·t + b + noise = K·t + b + noise
//! ```
//!
//! with m the measured output (SI: rad/s or m/s²), t the true input resolved in the frame in
//! which the test positions are declared (the *fixture frame*: the faces of the calibration
//! cube or the rate-table mounting), S = diag(s_x, s_y, s_z) the scale-factor errors
//! (dimensionless; 1000 ppm = 1e-3), M the off-diagonal misalignment matrix (M_ij, i ≠ j, is
//! the sensitivity of sensor i to the input along axis j; dimensionless, ≈ radians for small
//! angles) and b the bias. Row i of K is the sensitive axis of sensor i, scaled by its gain.
//! The corrected output is K⁻¹(m − b) ([`Correction::apply`]).
//!
//! M is the *full* off-diagonal matrix (6 parameters): referred to the fixture frame, it holds
//! both the non-orthogonality of the triad (3 angles) and the rotation of the triad in its
//! mount (3 angles), and the least-squares fit is linear in the 12 parameters of (K, b). When
//! the body frame should instead be defined by the accelerometer axes (x along accel x, y in
//! the accel x–y plane), [`accelerometer::AccelCalibration::triangular`] factors K = T·R into
//! a lower-triangular T (scale and non-orthogonality, 3 + 3 parameters) and the mounting
//! rotation R (fixture → accelerometer frame).
//!
//! # Conventions
//!
//! * Body frame FRD (x forward, y right, z down), as in [`crate::imu_log`]; the navigation
//!   frame is NED.
//! * At rest an accelerometer triad senses the specific force f = −g_vec, the opposite of the
//!   gravity vector, i.e. +g along the local *up* direction. An [`Orientation`] names which
//!   body axis points up or down: [`Orientation::Up`]`(X)` ("x up") means accel x reads +g;
//!   [`Orientation::Down`]`(Z)` ("z down", the unit lying level in FRD) means accel z reads
//!   −g, as in [`crate::sim::static_log`]. [`Orientation::Tilted`] gives any other position by
//!   its up unit vector resolved in the body frame.
//! * Gyroscopes sense the table rate plus the Earth rate ω_ie = [`gyroscope::EARTH_RATE_RAD_S`]
//!   projected on their axes: in NED, ω_ie^n = ω_ie (cos φ, 0, −sin φ) at latitude φ, i.e. a
//!   horizontal component ω_ie cos φ towards north and a vertical component ω_ie sin φ
//!   *upwards*. See [`gyroscope`] for what is removed when.
//!
//! # Inputs and standard errors
//!
//! Each static or constant-rate window is summarised by a [`WindowStats`]: per-axis mean,
//! sample standard deviation σ and sample count n (from the raw samples with
//! [`WindowStats::from_samples`] or from a log range with [`WindowStats::from_log`]). Two
//! kinds of standard error are reported, both in the estimate's SI unit:
//!
//! * *window-noise* SEs (`*_se` fields): the per-window σ/√n propagated exactly through the
//!   (linear) estimator. They assume white noise within a window; correlated noise (bias
//!   instability, random walk) makes them optimistic.
//! * *residual* SEs (`residual_se`, least squares only, when there are more windows than
//!   parameters): s²(XᵀX)⁻¹ from the scatter of the LS residuals with W − 4 degrees of
//!   freedom, which also catches window-to-window bias changes and unmodelled errors (but is
//!   itself uncertain with few degrees of freedom: 2 for the six-position test).
//!
//! Display helpers convert at the edge: mg (1 mg = 1e-3 × 9.80665 m/s², standard gravity,
//! whatever the local g), ppm for scale factors, mrad for misalignments, deg/s and deg/h for
//! gyro biases.

pub mod accelerometer;
pub mod gyroscope;

use std::fmt;
use std::ops::Range;

use nalgebra::{DMatrix, Matrix3, Rotation3, Unit, Vector3};
use serde::{Deserialize, Serialize};

use crate::imu_log::{Axis, Channel, ChannelId, ImuLog, Sensor};
use crate::nav::earth::STANDARD_GRAVITY_M_S2;

/// The fewest samples a window may have: a mean and a standard deviation need two.
pub const MIN_WINDOW_SAMPLES: usize = 2;

/// Singular values of the column-equilibrated least-squares design below this fraction of the
/// largest one count as zero (rank deficiency).
pub const RANK_TOLERANCE: f64 = 1e-9;

/// How far a declared [`Orientation::Tilted`] up-vector may be from unit length before it is
/// rejected as a typo (it is normalised otherwise).
pub const UP_VECTOR_NORM_TOLERANCE: f64 = 1e-3;

/// Converts a value in m/s² to mg.
pub fn m_s2_to_mg(value: f64) -> f64 {
    value / (1e-3 * STANDARD_GRAVITY_M_S2)
}

/// Errors of the calibration numerics: invalid windows, incomplete or inconsistent test
/// designs, degenerate fits, and corrections that cannot be applied.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum CalibrationError {
    #[error(
        "window {window} has {samples} samples; at least {min} are needed (a mean and a standard deviation)"
    )]
    TooFewSamples {
        window: usize,
        samples: usize,
        min: usize,
    },
    #[error("window {window}: {what} is not finite or out of range ({value})")]
    InvalidWindow {
        window: usize,
        what: &'static str,
        value: f64,
    },
    #[error("invalid {name} = {value}: {expected}")]
    InvalidParameter {
        name: &'static str,
        value: f64,
        expected: &'static str,
    },
    #[error(
        "window {window}: the up-vector of `{orientation}` must be finite and of unit length (±{UP_VECTOR_NORM_TOLERANCE})"
    )]
    InvalidOrientation {
        window: usize,
        orientation: Orientation,
    },
    #[error(
        "the `{orientation}` position is missing: the six-position test needs every axis once up and once down"
    )]
    MissingOrientation { orientation: Orientation },
    #[error(
        "windows {first} and {second} both declare `{orientation}`; merge repeated positions into one window"
    )]
    DuplicatedOrientation {
        orientation: Orientation,
        first: usize,
        second: usize,
    },
    #[error(
        "window {window} (`{orientation}`) is not an axis-up or axis-down position, which {test} needs"
    )]
    NotAxisAligned {
        window: usize,
        orientation: Orientation,
        test: &'static str,
    },
    #[error(
        "the positions do not span ±g on the {} axis: its declared specific force ranges over [{min_m_s2:.4}, {max_m_s2:.4}] m/s², and the fit needs at least ±{needed_m_s2:.4} m/s²",
        axis.name()
    )]
    AxisNotSpanned {
        axis: Axis,
        min_m_s2: f64,
        max_m_s2: f64,
        needed_m_s2: f64,
    },
    #[error(
        "window {window} declares `{orientation}`, so accel {} should read about {expected_m_s2:.4} m/s², but its mean is {measured_m_s2:.4} m/s²: a mislabelled position or a sign-convention error?",
        axis.name()
    )]
    WrongOrientationSign {
        window: usize,
        orientation: Orientation,
        axis: Axis,
        expected_m_s2: f64,
        measured_m_s2: f64,
    },
    #[error(
        "window {window}: the table rate about +{} is declared {declared_rad_s} rad/s but gyro {} measures {measured_rad_s} rad/s, of the opposite sign: a sign-convention error?",
        axis.name(), axis.name()
    )]
    WrongRateSign {
        window: usize,
        axis: Axis,
        declared_rad_s: f64,
        measured_rad_s: f64,
    },
    #[error(
        "window {window}: the rate {rate_rad_s} rad/s about {} has no partner of equal magnitude and opposite sign",
        axis.name()
    )]
    UnpairedRate {
        window: usize,
        axis: Axis,
        rate_rad_s: f64,
    },
    #[error(
        "no ±rate pair about the {} axis: the closed-form rate test needs at least one per axis",
        axis.name()
    )]
    MissingRateAxis { axis: Axis },
    #[error(
        "windows {first} and {second} both declare {rate_rad_s} rad/s in the `{orientation}` position; merge repeated windows into one"
    )]
    DuplicatedRate {
        orientation: Orientation,
        rate_rad_s: f64,
        first: usize,
        second: usize,
    },
    #[error(
        "the least-squares fit of K and b has {min} parameters per axis but only {windows} windows"
    )]
    TooFewWindows { windows: usize, min: usize },
    #[error(
        "the least-squares design is rank-deficient (rank {rank} of {parameters}): the declared inputs do not determine K and b; add windows that excite every axis with both signs"
    )]
    RankDeficient { rank: usize, parameters: usize },
    #[error("the sensor matrix K = I + S + M is singular or not finite and cannot be inverted")]
    SingularSensorMatrix,
    #[error("the log has no {channel} channel, which this correction needs")]
    MissingChannel { channel: ChannelId },
    #[error("sample range {start}..{end} is outside the log ({len} samples)")]
    RangeOutOfBounds {
        start: usize,
        end: usize,
        len: usize,
    },
    #[error("channel {channel} has {len} samples where {expected} were expected")]
    ChannelLengthMismatch {
        channel: ChannelId,
        len: usize,
        expected: usize,
    },
}

/// Which body axis points up or down during a window (see the module docs for the sign
/// convention: the up direction is where the accelerometers read +g).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Orientation {
    /// This body axis points up (towards the zenith): its accelerometer reads +g.
    Up(Axis),
    /// This body axis points down: its accelerometer reads −g (`Down(Z)` is level FRD).
    Down(Axis),
    /// Any other position: the local up unit vector resolved in the body frame (normalised
    /// when within [`UP_VECTOR_NORM_TOLERANCE`] of unit length).
    Tilted { up: [f64; 3] },
}

impl Orientation {
    /// The classic six positions, in the order x up, x down, y up, y down, z up, z down.
    pub const SIX: [Orientation; 6] = [
        Orientation::Up(Axis::X),
        Orientation::Down(Axis::X),
        Orientation::Up(Axis::Y),
        Orientation::Down(Axis::Y),
        Orientation::Up(Axis::Z),
        Orientation::Down(Axis::Z),
    ];

    /// The up unit vector in the body frame (a tilted vector is normalised; it is not
    /// validated here: the fits reject non-unit vectors).
    pub fn up_in_body(&self) -> Vector3<f64> {
        match *self {
            Orientation::Up(axis) => unit(axis),
            Orientation::Down(axis) => -unit(axis),
            Orientation::Tilted { up } => Vector3::from(up).normalize(),
        }
    }

    /// The specific force [m/s²] an ideal accelerometer triad senses at rest in this
    /// position: g·up.
    pub fn specific_force(&self, gravity_m_s2: f64) -> Vector3<f64> {
        gravity_m_s2 * self.up_in_body()
    }

    /// The vertical body axis and its sign (+1 up, −1 down), for axis-aligned positions.
    pub fn vertical_axis(&self) -> Option<(Axis, f64)> {
        match *self {
            Orientation::Up(axis) => Some((axis, 1.0)),
            Orientation::Down(axis) => Some((axis, -1.0)),
            Orientation::Tilted { .. } => None,
        }
    }

    /// The position in which an accelerometer triad at rest reads the mean specific force
    /// `mean_m_s2`: `Tilted` with up = f/|f|. Useful to remove the vertical Earth rate from a
    /// static gyro window whose heading is unknown.
    pub fn from_specific_force(mean_m_s2: [f64; 3]) -> Result<Orientation, CalibrationError> {
        let f = Vector3::from(mean_m_s2);
        let norm = f.norm();
        if !(norm.is_finite() && norm > 0.0) {
            return Err(CalibrationError::InvalidParameter {
                name: "specific force norm",
                value: norm,
                expected: "a finite, non-zero mean specific force [m/s²]",
            });
        }
        let up = f / norm;
        Ok(Orientation::Tilted {
            up: [up.x, up.y, up.z],
        })
    }

    /// The body → NED rotation C_b^n of this position at heading `heading_rad`:
    /// C_b^n = R_D(ψ)·R₀, where R₀ is the shortest rotation taking the body up-vector onto
    /// NED up (0, 0, −1) — or a roll by π about x when the body is upside down (up = +z) —
    /// and R_D(ψ) rotates by ψ about NED down. For the level position `Down(Z)` this is the
    /// usual yaw ψ; `Up(X)` is a pitch of +90°.
    pub fn body_to_ned(&self, heading_rad: f64) -> Rotation3<f64> {
        let up = self.up_in_body();
        let ned_up = Vector3::new(0.0, 0.0, -1.0);
        let r0 = Rotation3::rotation_between(&up, &ned_up).unwrap_or_else(|| {
            Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
        });
        Rotation3::from_axis_angle(&Vector3::z_axis(), heading_rad) * r0
    }

    /// The validated up unit vector of window `window`.
    pub(crate) fn checked_up(&self, window: usize) -> Result<Vector3<f64>, CalibrationError> {
        if let Orientation::Tilted { up } = *self {
            let norm = Vector3::from(up).norm();
            if !(norm.is_finite() && (norm - 1.0).abs() <= UP_VECTOR_NORM_TOLERANCE) {
                return Err(CalibrationError::InvalidOrientation {
                    window,
                    orientation: *self,
                });
            }
        }
        Ok(self.up_in_body())
    }
}

impl fmt::Display for Orientation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Orientation::Up(axis) => write!(f, "{} up", axis.name()),
            Orientation::Down(axis) => write!(f, "{} down", axis.name()),
            Orientation::Tilted { up } => {
                write!(f, "tilted, up = ({}, {}, {})", up[0], up[1], up[2])
            }
        }
    }
}

/// The unit vector of a body axis.
pub(crate) fn unit(axis: Axis) -> Vector3<f64> {
    let mut v = Vector3::zeros();
    v[axis.index()] = 1.0;
    v
}

/// Summary of one window of one sensor triad: per-axis mean, sample standard deviation
/// (divisor n − 1) and the sample count, in the sensor's SI unit.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct WindowStats {
    pub mean: [f64; 3],
    pub std_dev: [f64; 3],
    pub samples: usize,
}

impl WindowStats {
    /// Mean and standard deviation of the raw samples of the x, y and z sensors (equal
    /// lengths, at least [`MIN_WINDOW_SAMPLES`], all finite). The window index in errors is 0.
    pub fn from_samples(axes: [&[f64]; 3]) -> Result<WindowStats, CalibrationError> {
        let n = axes[0].len();
        if let Some(other) = axes.iter().find(|values| values.len() != n) {
            return Err(CalibrationError::InvalidWindow {
                window: 0,
                what: "the sample count of an axis (all three must equal the x count)",
                value: other.len() as f64,
            });
        }
        if n < MIN_WINDOW_SAMPLES {
            return Err(CalibrationError::TooFewSamples {
                window: 0,
                samples: n,
                min: MIN_WINDOW_SAMPLES,
            });
        }
        let mut mean = [0.0; 3];
        let mut std_dev = [0.0; 3];
        for (i, values) in axes.into_iter().enumerate() {
            if let Some(bad) = values.iter().find(|v| !v.is_finite()) {
                return Err(CalibrationError::InvalidWindow {
                    window: 0,
                    what: "a sample",
                    value: *bad,
                });
            }
            // Two passes: the mean, then the squared deviations from it.
            let m = values.iter().sum::<f64>() / n as f64;
            let ss: f64 = values.iter().map(|v| (v - m) * (v - m)).sum();
            mean[i] = m;
            std_dev[i] = (ss / (n - 1) as f64).sqrt();
        }
        Ok(WindowStats {
            mean,
            std_dev,
            samples: n,
        })
    }

    /// The statistics of samples `range` of the three `sensor` channels of `log`.
    pub fn from_log(
        log: &ImuLog,
        sensor: Sensor,
        range: Range<usize>,
    ) -> Result<WindowStats, CalibrationError> {
        let len = log.len();
        if range.start > range.end || range.end > len {
            return Err(CalibrationError::RangeOutOfBounds {
                start: range.start,
                end: range.end,
                len,
            });
        }
        let mut axes: [&[f64]; 3] = [&[], &[], &[]];
        for axis in Axis::ALL {
            let id = ChannelId { sensor, axis };
            let channel = log
                .channel(id)
                .ok_or(CalibrationError::MissingChannel { channel: id })?;
            if channel.values.len() != len {
                return Err(CalibrationError::ChannelLengthMismatch {
                    channel: id,
                    len: channel.values.len(),
                    expected: len,
                });
            }
            axes[axis.index()] = &channel.values[range.clone()];
        }
        WindowStats::from_samples(axes)
    }

    /// The white-noise standard error of each mean, σ/√n (SI).
    pub fn mean_se(&self) -> [f64; 3] {
        let root_n = (self.samples as f64).sqrt();
        self.std_dev.map(|s| s / root_n)
    }

    /// Checks the sample count and that every number is finite (σ ≥ 0).
    pub(crate) fn validate(&self, window: usize) -> Result<(), CalibrationError> {
        if self.samples < MIN_WINDOW_SAMPLES {
            return Err(CalibrationError::TooFewSamples {
                window,
                samples: self.samples,
                min: MIN_WINDOW_SAMPLES,
            });
        }
        if let Some(bad) = self.mean.iter().find(|v| !v.is_finite()) {
            return Err(CalibrationError::InvalidWindow {
                window,
                what: "a mean",
                value: *bad,
            });
        }
        if let Some(bad) = self.std_dev.iter().find(|v| !(v.is_finite() && **v >= 0.0)) {
            return Err(CalibrationError::InvalidWindow {
                window,
                what: "a standard deviation",
                value: *bad,
            });
        }
        Ok(())
    }

    /// Variance of each mean, σ²/n.
    fn mean_variance(&self) -> Vector3<f64> {
        Vector3::from(self.std_dev.map(|s| s * s / self.samples as f64))
    }
}

/// How an estimate was obtained.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FitMethod {
    /// Per-axis bias and scale factor from ± pairs (no misalignment).
    ClosedForm,
    /// Least squares for the full K (9 parameters) and b (3).
    LeastSquares,
}

/// Standard errors of a calibration, in the units of the estimates (bias: SI rate unit;
/// scale and misalignment: dimensionless).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StandardErrors {
    pub bias: [f64; 3],
    pub scale: [f64; 3],
    /// Off-diagonal entries; `None` when no misalignment was estimated.
    pub misalignment: Option<Matrix3<f64>>,
}

/// The calibration of one sensor triad, shared by the accelerometer and gyroscope tests: the
/// estimates of m = K·t + b with their standard errors, and the correction they define.
///
/// Units: `bias`, `bias_se`, the `residual_se` biases and `residual_rms` are in the sensor's
/// SI unit (m/s² for accelerometers, rad/s for gyroscopes); scale factors and misalignments
/// and their SEs are dimensionless (misalignments ≈ rad). The sensor types
/// ([`accelerometer::AccelCalibration`], [`gyroscope::GyroCalibration`]) add what the test
/// was referred to and the bias in display units.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TriadFit {
    pub method: FitMethod,
    /// b [SI].
    pub bias: [f64; 3],
    /// s_i = K_ii − 1 [-].
    pub scale: [f64; 3],
    /// Off-diagonal M (zero diagonal) [-, ≈ rad]; `None` for the closed form.
    pub misalignment: Option<Matrix3<f64>>,
    /// Window-noise (σ/√n) standard errors of `bias` [SI].
    pub bias_se: [f64; 3],
    /// Window-noise standard errors of `scale` [-].
    pub scale_se: [f64; 3],
    /// Window-noise standard errors of the misalignment entries [-].
    pub misalignment_se: Option<Matrix3<f64>>,
    /// Standard errors from the least-squares residuals (when there are more windows than
    /// parameters).
    pub residual_se: Option<StandardErrors>,
    /// Residual degrees of freedom per sensor (W − 4; 0 for the closed form).
    pub residual_dof: usize,
    /// √(mean over windows of (m − K·t − b)²) per sensor [SI].
    pub residual_rms: [f64; 3],
    /// Number of windows (positions) used.
    pub windows: usize,
    /// The correction K⁻¹(raw − b) of this calibration.
    pub correction: Correction,
}

impl TriadFit {
    /// K = I + S + M.
    pub fn k(&self) -> Matrix3<f64> {
        *self.correction.k()
    }

    /// The corrected triad K⁻¹(raw − b) [SI] of a raw triad [SI]: specific force for
    /// accelerometers, angular rate for gyroscopes.
    pub fn apply(&self, raw: [f64; 3]) -> [f64; 3] {
        self.correction.apply(raw)
    }

    /// `scale` in ppm.
    pub fn scale_ppm(&self) -> [f64; 3] {
        self.scale.map(|s| s * 1e6)
    }

    /// `scale_se` in ppm.
    pub fn scale_se_ppm(&self) -> [f64; 3] {
        self.scale_se.map(|s| s * 1e6)
    }

    /// `misalignment` in mrad.
    pub fn misalignment_mrad(&self) -> Option<Matrix3<f64>> {
        self.misalignment.map(|m| m * 1e3)
    }

    /// `misalignment_se` in mrad.
    pub fn misalignment_se_mrad(&self) -> Option<Matrix3<f64>> {
        self.misalignment_se.map(|m| m * 1e3)
    }

    /// The closed-form test of `sensor`: per axis i, bias and scale factor from the ± groups
    /// `groups[i]` (indices into the windows) by [`closed_form_axis`], no misalignment.
    /// `truth[w]` is the true input of window w [SI] and `stats[w]` its statistics; the
    /// caller has validated both and checked that every group has windows of both signs.
    pub(crate) fn closed_form(
        sensor: Sensor,
        truth: &[Vector3<f64>],
        stats: &[WindowStats],
        groups: &[Vec<PairGroup>; 3],
    ) -> Result<TriadFit, CalibrationError> {
        let mut bias = [0.0; 3];
        let mut scale = [0.0; 3];
        let mut bias_se = [0.0; 3];
        let mut scale_se = [0.0; 3];
        for i in 0..3 {
            let t: Vec<f64> = truth.iter().map(|t| t[i]).collect();
            let m: Vec<f64> = stats.iter().map(|s| s.mean[i]).collect();
            let v: Vec<f64> = stats
                .iter()
                .map(|s| s.std_dev[i].powi(2) / s.samples as f64)
                .collect();
            let r = closed_form_axis(&groups[i], &t, &m, &v);
            bias[i] = r.bias;
            scale[i] = r.scale;
            bias_se[i] = r.bias_se;
            scale_se[i] = r.scale_se;
        }
        let correction = Correction::from_parts(sensor, bias, scale, None)?;
        let rms = residual_rms(correction.k(), correction.bias(), truth, stats);
        Ok(TriadFit {
            method: FitMethod::ClosedForm,
            bias,
            scale,
            misalignment: None,
            bias_se,
            scale_se,
            misalignment_se: None,
            residual_se: None,
            residual_dof: 0,
            residual_rms: rms.into(),
            windows: stats.len(),
            correction,
        })
    }

    /// The least-squares test of `sensor`: the full K = I + S + M and b by [`fit_triad`] from
    /// the true inputs `truth` [SI] and statistics `stats` of the (validated) windows.
    pub(crate) fn least_squares(
        sensor: Sensor,
        truth: &[Vector3<f64>],
        stats: &[WindowStats],
    ) -> Result<TriadFit, CalibrationError> {
        let fit = fit_triad(truth, stats)?;
        let correction = Correction::new(sensor, fit.k, fit.bias)?;
        let diag = |m: &Matrix3<f64>, shift: f64| {
            [m[(0, 0)] - shift, m[(1, 1)] - shift, m[(2, 2)] - shift]
        };
        Ok(TriadFit {
            method: FitMethod::LeastSquares,
            bias: fit.bias.into(),
            scale: diag(&fit.k, 1.0),
            misalignment: Some(off_diagonal(&fit.k)),
            bias_se: fit.bias_se.into(),
            scale_se: diag(&fit.k_se, 0.0),
            misalignment_se: Some(off_diagonal(&fit.k_se)),
            residual_se: fit.residual_se.map(|(k_se, b_se)| StandardErrors {
                bias: b_se.into(),
                scale: diag(&k_se, 0.0),
                misalignment: Some(off_diagonal(&k_se)),
            }),
            residual_dof: fit.dof,
            residual_rms: fit.residual_rms.into(),
            windows: stats.len(),
            correction,
        })
    }
}

/// A correction raw → K⁻¹(raw − b) for one sensor triad, with K⁻¹ computed once.
/// Serialised as `{ sensor, k, bias }`; K⁻¹ is recomputed (and K checked) on deserialisation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(into = "CorrectionParts", try_from = "CorrectionParts")]
pub struct Correction {
    sensor: Sensor,
    k: Matrix3<f64>,
    k_inv: Matrix3<f64>,
    bias: Vector3<f64>,
}

/// The serialised form of a [`Correction`].
#[derive(Clone, Debug, Serialize, Deserialize)]
struct CorrectionParts {
    sensor: Sensor,
    k: Matrix3<f64>,
    bias: Vector3<f64>,
}

impl From<Correction> for CorrectionParts {
    fn from(c: Correction) -> Self {
        CorrectionParts {
            sensor: c.sensor,
            k: c.k,
            bias: c.bias,
        }
    }
}

impl TryFrom<CorrectionParts> for Correction {
    type Error = CalibrationError;
    fn try_from(p: CorrectionParts) -> Result<Self, Self::Error> {
        Correction::new(p.sensor, p.k, p.bias)
    }
}

impl Correction {
    /// A correction from the sensor matrix K = I + S + M and the bias b (SI).
    pub fn new(
        sensor: Sensor,
        k: Matrix3<f64>,
        bias: Vector3<f64>,
    ) -> Result<Correction, CalibrationError> {
        if let Some(bad) = bias.iter().find(|v| !v.is_finite()) {
            return Err(CalibrationError::InvalidParameter {
                name: "bias",
                value: *bad,
                expected: "a finite value",
            });
        }
        let k_inv = k
            .iter()
            .all(|v| v.is_finite())
            .then(|| k.try_inverse())
            .flatten()
            .filter(|inv| inv.iter().all(|v| v.is_finite()))
            .ok_or(CalibrationError::SingularSensorMatrix)?;
        Ok(Correction {
            sensor,
            k,
            k_inv,
            bias,
        })
    }

    /// A correction from its parts: bias b (SI), scale factors s (K_ii = 1 + s_i) and the
    /// off-diagonal misalignment M (its diagonal is ignored), as in the calibration results.
    pub fn from_parts(
        sensor: Sensor,
        bias: [f64; 3],
        scale: [f64; 3],
        misalignment: Option<&Matrix3<f64>>,
    ) -> Result<Correction, CalibrationError> {
        Correction::new(
            sensor,
            sensor_matrix(scale, misalignment),
            Vector3::from(bias),
        )
    }

    /// A bias-only correction (K = I).
    pub fn bias_only(sensor: Sensor, bias: [f64; 3]) -> Correction {
        Correction {
            sensor,
            k: Matrix3::identity(),
            k_inv: Matrix3::identity(),
            bias: Vector3::from(bias),
        }
    }

    /// The sensor this correction applies to.
    pub fn sensor(&self) -> Sensor {
        self.sensor
    }

    /// K = I + S + M.
    pub fn k(&self) -> &Matrix3<f64> {
        &self.k
    }

    /// K⁻¹.
    pub fn k_inv(&self) -> &Matrix3<f64> {
        &self.k_inv
    }

    /// b (SI).
    pub fn bias(&self) -> &Vector3<f64> {
        &self.bias
    }

    /// The corrected triad K⁻¹(raw − b) (SI).
    pub fn apply(&self, raw: [f64; 3]) -> [f64; 3] {
        let v = self.k_inv * (Vector3::from(raw) - self.bias);
        [v.x, v.y, v.z]
    }

    /// Corrects, in place, the channels of this correction's sensor among `channels` (other
    /// sensors' channels are left alone). When K is diagonal each axis is corrected on its
    /// own and any subset of the three may be present; otherwise all three are needed.
    pub fn apply_to_channels(&self, channels: &mut [Channel]) -> Result<(), CalibrationError> {
        let mut slots: [Option<usize>; 3] = [None; 3];
        for (i, channel) in channels.iter().enumerate() {
            if channel.id.sensor == self.sensor {
                slots[channel.id.axis.index()] = Some(i);
            }
        }
        let diagonal = (0..3).all(|r| (0..3).all(|c| r == c || self.k_inv[(r, c)] == 0.0));
        if diagonal {
            for (axis, slot) in slots.iter().enumerate() {
                if let Some(i) = *slot {
                    let (gain, offset) = (self.k_inv[(axis, axis)], self.bias[axis]);
                    for v in &mut channels[i].values {
                        *v = gain * (*v - offset);
                    }
                }
            }
            return Ok(());
        }
        let mut idx = [0usize; 3];
        for axis in Axis::ALL {
            idx[axis.index()] = slots[axis.index()].ok_or(CalibrationError::MissingChannel {
                channel: ChannelId {
                    sensor: self.sensor,
                    axis,
                },
            })?;
        }
        let len = channels[idx[0]].values.len();
        for axis in Axis::ALL {
            let channel = &channels[idx[axis.index()]];
            if channel.values.len() != len {
                return Err(CalibrationError::ChannelLengthMismatch {
                    channel: channel.id,
                    len: channel.values.len(),
                    expected: len,
                });
            }
        }
        // Take the three channels out so they can be read and written together.
        let mut columns = idx.map(|i| std::mem::take(&mut channels[i].values));
        for s in 0..len {
            let out = self.apply([columns[0][s], columns[1][s], columns[2][s]]);
            for (column, value) in columns.iter_mut().zip(out) {
                column[s] = value;
            }
        }
        for (i, column) in idx.into_iter().zip(columns) {
            channels[i].values = column;
        }
        Ok(())
    }

    /// A copy of `log` with this correction applied (see [`Correction::apply_to_channels`]).
    pub fn apply_to_log(&self, log: &ImuLog) -> Result<ImuLog, CalibrationError> {
        let mut out = log.clone();
        self.apply_to_channels(&mut out.channels)?;
        Ok(out)
    }
}

/// K = I + diag(scale) + off-diagonal part of `misalignment`.
pub(crate) fn sensor_matrix(scale: [f64; 3], misalignment: Option<&Matrix3<f64>>) -> Matrix3<f64> {
    let mut k = misalignment.copied().unwrap_or_else(Matrix3::zeros);
    for i in 0..3 {
        k[(i, i)] = 1.0 + scale[i];
    }
    k
}

/// The off-diagonal part of K (zero diagonal).
pub(crate) fn off_diagonal(k: &Matrix3<f64>) -> Matrix3<f64> {
    let mut m = *k;
    m.fill_diagonal(0.0);
    m
}

/// The result of [`fit_triad`]: K, b and their standard errors.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct LeastSquaresFit {
    pub k: Matrix3<f64>,
    pub bias: Vector3<f64>,
    /// Window-noise SEs of K's entries and of b.
    pub k_se: Matrix3<f64>,
    pub bias_se: Vector3<f64>,
    /// Residual SEs, when W > 4.
    pub residual_se: Option<(Matrix3<f64>, Vector3<f64>)>,
    pub dof: usize,
    pub residual_rms: Vector3<f64>,
}

/// Ordinary (equal-weight) least squares for m_w = K·t_w + b over the windows w: three
/// regressions (one per sensor, row i of K and b_i) sharing the W × 4 design X = [t_wᵀ 1].
///
/// Rank is tested on X with unit-norm columns (singular values below [`RANK_TOLERANCE`] of
/// the largest). Window-noise SEs: Var θ = A·diag(σ²_w/n_w)·Aᵀ with A = (XᵀX)⁻¹Xᵀ; residual
/// SEs: s²(XᵀX)⁻¹ with s² = RSS/(W − 4). `residual_rms` is √(RSS/W) per sensor.
pub(crate) fn fit_triad(
    truth: &[Vector3<f64>],
    stats: &[WindowStats],
) -> Result<LeastSquaresFit, CalibrationError> {
    const P: usize = 4;
    let w = truth.len();
    debug_assert_eq!(w, stats.len());
    if w < P {
        return Err(CalibrationError::TooFewWindows { windows: w, min: P });
    }
    let x = DMatrix::from_fn(w, P, |r, c| if c < 3 { truth[r][c] } else { 1.0 });
    let norms: Vec<f64> = (0..P).map(|c| x.column(c).norm()).collect();
    if norms.iter().any(|n| !(n.is_finite() && *n > 0.0)) {
        let rank = norms.iter().filter(|n| n.is_finite() && **n > 0.0).count();
        return Err(CalibrationError::RankDeficient {
            rank,
            parameters: P,
        });
    }
    let scaled = DMatrix::from_fn(w, P, |r, c| x[(r, c)] / norms[c]);
    let svd = scaled.svd(true, true);
    let sv = &svd.singular_values;
    let sv_max = sv.max();
    let rank = sv.iter().filter(|s| **s > RANK_TOLERANCE * sv_max).count();
    if rank < P {
        return Err(CalibrationError::RankDeficient {
            rank,
            parameters: P,
        });
    }
    let (Some(u), Some(v_t)) = (svd.u.as_ref(), svd.v_t.as_ref()) else {
        unreachable!("the SVD was computed with U and Vᵀ");
    };
    // Scaled X̃ = U Σ Vᵀ, so X̃⁺ = V Σ⁻¹ Uᵀ and (X̃ᵀX̃)⁻¹ = V Σ⁻² Vᵀ; with X = X̃ D⁻¹ (D the
    // column scaling 1/‖col‖): θ = D X̃⁺ y and (XᵀX)⁻¹ = D (X̃ᵀX̃)⁻¹ D.
    let v = v_t.transpose();
    let mut pinv = DMatrix::zeros(P, w);
    let mut xtx_inv_diag = [0.0; P];
    for p in 0..P {
        for r in 0..w {
            let mut acc = 0.0;
            for k in 0..P {
                acc += v[(p, k)] * u[(r, k)] / sv[k];
            }
            pinv[(p, r)] = acc / norms[p];
        }
        let mut acc = 0.0;
        for k in 0..P {
            acc += (v[(p, k)] / sv[k]).powi(2);
        }
        xtx_inv_diag[p] = acc / (norms[p] * norms[p]);
    }
    let variances: Vec<Vector3<f64>> = stats.iter().map(WindowStats::mean_variance).collect();
    let dof = w - P;
    let mut k = Matrix3::zeros();
    let mut bias = Vector3::zeros();
    let mut k_se = Matrix3::zeros();
    let mut bias_se = Vector3::zeros();
    let mut res_k_se = Matrix3::zeros();
    let mut res_bias_se = Vector3::zeros();
    let mut residual_rms = Vector3::zeros();
    for i in 0..3 {
        let mut theta = [0.0; P];
        let mut var = [0.0; P];
        for p in 0..P {
            for r in 0..w {
                theta[p] += pinv[(p, r)] * stats[r].mean[i];
                var[p] += pinv[(p, r)].powi(2) * variances[r][i];
            }
        }
        let rss: f64 = (0..w)
            .map(|r| {
                let predicted: f64 = (0..P).map(|p| x[(r, p)] * theta[p]).sum();
                (stats[r].mean[i] - predicted).powi(2)
            })
            .sum();
        residual_rms[i] = (rss / w as f64).sqrt();
        let s2 = if dof > 0 { rss / dof as f64 } else { 0.0 };
        for j in 0..3 {
            k[(i, j)] = theta[j];
            k_se[(i, j)] = var[j].sqrt();
            res_k_se[(i, j)] = (s2 * xtx_inv_diag[j]).sqrt();
        }
        bias[i] = theta[3];
        bias_se[i] = var[3].sqrt();
        res_bias_se[i] = (s2 * xtx_inv_diag[3]).sqrt();
    }
    Ok(LeastSquaresFit {
        k,
        bias,
        k_se,
        bias_se,
        residual_se: (dof > 0).then_some((res_k_se, res_bias_se)),
        dof,
        residual_rms,
    })
}

/// Closed-form scale and bias of one sensor axis from groups of ± windows.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct AxisClosedForm {
    pub scale: f64,
    pub bias: f64,
    pub scale_se: f64,
    pub bias_se: f64,
}

/// One group of a closed-form test: windows with the input +|t| and windows with −|t| along
/// the axis (indices into the window list), of equal magnitude.
#[derive(Clone, Debug, Default, PartialEq)]
pub(crate) struct PairGroup {
    pub plus: Vec<usize>,
    pub minus: Vec<usize>,
}

/// Closed form for one sensor axis: `truth[w]` is the true input along the axis in window w
/// and `mean[w]`, `var[w]` the measured mean and its variance σ²/n.
///
/// Per group g, with m± and t± the averages over its + and − windows: d_g = m₊ − m₋,
/// Δ_g = t₊ − t₋, c_g = (m₊ + m₋)/2, τ_g = (t₊ + t₋)/2. Then 1 + s = Σ d_g Δ_g / Σ Δ_g²
/// (the least-squares slope of the differences) and b = mean_g c_g − (1 + s)·mean_g τ_g.
/// With one ±g pair this is b = (m₊ + m₋)/2, s = (m₊ − m₋)/(2g) − 1. Both are linear in the
/// window means, so their variances Σ c_w² σ²_w/n_w are exact (τ and Δ are known).
pub(crate) fn closed_form_axis(
    groups: &[PairGroup],
    truth: &[f64],
    mean: &[f64],
    var: &[f64],
) -> AxisClosedForm {
    let n = truth.len();
    let g_count = groups.len() as f64;
    let avg = |idx: &[usize], v: &[f64]| idx.iter().map(|&i| v[i]).sum::<f64>() / idx.len() as f64;
    let delta: Vec<f64> = groups
        .iter()
        .map(|g| avg(&g.plus, truth) - avg(&g.minus, truth))
        .collect();
    let tau_mean = groups
        .iter()
        .map(|g| 0.5 * (avg(&g.plus, truth) + avg(&g.minus, truth)))
        .sum::<f64>()
        / g_count;
    let s_dd: f64 = delta.iter().map(|d| d * d).sum();
    // Coefficients of the window means in 1 + s and in mean_g c_g.
    let mut coeff_k = vec![0.0; n];
    let mut coeff_c = vec![0.0; n];
    for (g, d) in groups.iter().zip(&delta) {
        for &w in &g.plus {
            coeff_k[w] += d / (g.plus.len() as f64 * s_dd);
            coeff_c[w] += 0.5 / (g.plus.len() as f64 * g_count);
        }
        for &w in &g.minus {
            coeff_k[w] -= d / (g.minus.len() as f64 * s_dd);
            coeff_c[w] += 0.5 / (g.minus.len() as f64 * g_count);
        }
    }
    let coeff_b: Vec<f64> = coeff_c
        .iter()
        .zip(&coeff_k)
        .map(|(c, k)| c - tau_mean * k)
        .collect();
    let dot = |c: &[f64], v: &[f64]| c.iter().zip(v).map(|(a, b)| a * b).sum::<f64>();
    let var_of = |c: &[f64]| c.iter().zip(var).map(|(a, v)| a * a * v).sum::<f64>();
    AxisClosedForm {
        scale: dot(&coeff_k, mean) - 1.0,
        bias: dot(&coeff_b, mean),
        scale_se: var_of(&coeff_k).sqrt(),
        bias_se: var_of(&coeff_b).sqrt(),
    }
}

/// √(mean over windows of (m − K·t − b)²) per sensor: the residual of a fitted model.
pub(crate) fn residual_rms(
    k: &Matrix3<f64>,
    bias: &Vector3<f64>,
    truth: &[Vector3<f64>],
    stats: &[WindowStats],
) -> Vector3<f64> {
    let mut ss = Vector3::zeros();
    for (t, s) in truth.iter().zip(stats) {
        let r = Vector3::from(s.mean) - k * t - bias;
        ss += r.component_mul(&r);
    }
    (ss / truth.len() as f64).map(f64::sqrt)
}

/// Checks that `value` is finite and > 0.
pub(crate) fn positive(name: &'static str, value: f64) -> Result<f64, CalibrationError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(CalibrationError::InvalidParameter {
            name,
            value,
            expected: "a finite value > 0",
        })
    }
}

/// Checks a latitude [rad]: finite, |φ| ≤ π/2.
pub(crate) fn latitude(value: f64) -> Result<f64, CalibrationError> {
    if value.is_finite() && value.abs() <= std::f64::consts::FRAC_PI_2 {
        Ok(value)
    } else {
        Err(CalibrationError::InvalidParameter {
            name: "latitude_rad",
            value,
            expected: "a latitude in [−π/2, π/2] rad",
        })
    }
}

/// `Unit` x, y, z axis of nalgebra for a body axis.
pub(crate) fn unit_axis(axis: Axis) -> Unit<Vector3<f64>> {
    Unit::new_unchecked(unit(axis))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::imu_log::Timebase;

    /// Asserts |a_i − b_i| ≤ `tol` on each axis (shared by the sensor modules' tests).
    pub(crate) fn assert_close(a: [f64; 3], b: [f64; 3], tol: f64, what: &str) {
        for i in 0..3 {
            assert!(
                (a[i] - b[i]).abs() <= tol,
                "{what}[{i}]: {} vs {}",
                a[i],
                b[i]
            );
        }
    }

    #[test]
    fn orientation_conventions() {
        // x up: accel x reads +g; z down (level FRD): accel z reads −g.
        assert_eq!(
            Orientation::Up(Axis::X).specific_force(9.8),
            Vector3::new(9.8, 0.0, 0.0)
        );
        assert_eq!(
            Orientation::Down(Axis::Z).specific_force(9.8),
            Vector3::new(0.0, 0.0, -9.8)
        );
        assert_eq!(Orientation::Up(Axis::Y).to_string(), "y up");
        assert_eq!(Orientation::Down(Axis::Z).to_string(), "z down");
        // Level at heading 0 is the identity; x up is a +90° pitch: body x → NED up.
        let level = Orientation::Down(Axis::Z).body_to_ned(0.0);
        assert!((level.matrix() - Matrix3::identity()).norm() < 1e-15);
        let x_up = Orientation::Up(Axis::X).body_to_ned(0.3);
        assert!((x_up * Vector3::x() - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-15);
        // Upside down: body z → NED up, and the heading rotates about the vertical.
        for o in Orientation::SIX {
            for psi in [0.0, 1.0, -2.5] {
                let c = o.body_to_ned(psi);
                assert!((c * o.up_in_body() - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-14);
            }
        }
        let f = Orientation::from_specific_force([0.0, 3.0, -4.0]).unwrap();
        assert!((f.up_in_body() - Vector3::new(0.0, 0.6, -0.8)).norm() < 1e-15);
        assert!(Orientation::from_specific_force([0.0; 3]).is_err());
    }

    #[test]
    fn tilted_up_vectors_are_checked() {
        let ok = Orientation::Tilted {
            up: [0.6, 0.0, 0.8001], // norm 1.00008: a rounded unit vector
        };
        assert!((ok.checked_up(0).unwrap().norm() - 1.0).abs() < 1e-15);
        let bad = Orientation::Tilted {
            up: [1.0, 1.0, 0.0],
        };
        assert_eq!(
            bad.checked_up(3),
            Err(CalibrationError::InvalidOrientation {
                window: 3,
                orientation: bad
            })
        );
    }

    #[test]
    fn window_stats_of_samples_and_logs() {
        // Mean of (1, 2, 3, 6) = 3, deviations (−2, −1, 0, 3), SS = 14, σ = √(14/3).
        let x = [1.0, 2.0, 3.0, 6.0];
        let y = [0.0; 4];
        let z = [-1.0, -1.0, -1.0, -1.0];
        let s = WindowStats::from_samples([&x, &y, &z]).unwrap();
        assert_eq!(s.mean, [3.0, 0.0, -1.0]);
        assert!((s.std_dev[0] - (14.0f64 / 3.0).sqrt()).abs() < 1e-15);
        assert_eq!(s.samples, 4);
        assert!((s.mean_se()[0] - (14.0f64 / 3.0).sqrt() / 2.0).abs() < 1e-15);
        assert!(matches!(
            WindowStats::from_samples([&x[..1], &y[..1], &z[..1]]),
            Err(CalibrationError::TooFewSamples { samples: 1, .. })
        ));
        assert!(matches!(
            WindowStats::from_samples([&x, &y[..3], &z]),
            Err(CalibrationError::InvalidWindow { value: 3.0, .. })
        ));
        let nan = [1.0, f64::NAN];
        assert!(matches!(
            WindowStats::from_samples([&nan, &nan, &nan]),
            Err(CalibrationError::InvalidWindow { .. })
        ));

        let log = ImuLog {
            time: Timebase::Uniform {
                t0_s: 0.0,
                dt_s: 0.01,
            },
            dt_s: 0.01,
            channels: Axis::ALL
                .iter()
                .zip([&x, &y, &z])
                .map(|(&axis, v)| Channel {
                    id: ChannelId {
                        sensor: Sensor::Gyro,
                        axis,
                    },
                    values: v.to_vec(),
                })
                .collect(),
        };
        let s = WindowStats::from_log(&log, Sensor::Gyro, 1..3).unwrap();
        assert_eq!(s.mean, [2.5, 0.0, -1.0]);
        assert_eq!(
            WindowStats::from_log(&log, Sensor::Gyro, 2..5),
            Err(CalibrationError::RangeOutOfBounds {
                start: 2,
                end: 5,
                len: 4
            })
        );
        assert!(matches!(
            WindowStats::from_log(&log, Sensor::Accel, 0..4),
            Err(CalibrationError::MissingChannel { .. })
        ));
    }

    fn triad_log(sensor: Sensor, columns: [Vec<f64>; 3]) -> ImuLog {
        ImuLog {
            time: Timebase::Uniform {
                t0_s: 0.0,
                dt_s: 0.1,
            },
            dt_s: 0.1,
            channels: Axis::ALL
                .into_iter()
                .zip(columns)
                .map(|(axis, values)| Channel {
                    id: ChannelId { sensor, axis },
                    values,
                })
                .collect(),
        }
    }

    #[test]
    fn correction_inverts_the_model() {
        let mut m = Matrix3::zeros();
        m[(0, 1)] = 1e-3;
        m[(2, 0)] = -2e-3;
        m[(1, 2)] = 5e-4;
        let c = Correction::from_parts(
            Sensor::Accel,
            [0.1, -0.2, 0.3],
            [1e-3, -2e-3, 3e-3],
            Some(&m),
        )
        .unwrap();
        let truth = Vector3::new(1.0, -9.0, 4.0);
        let raw = c.k() * truth + c.bias();
        let back = c.apply([raw.x, raw.y, raw.z]);
        assert!((Vector3::from(back) - truth).norm() < 1e-13);

        // Applied to a log: every sample corrected, the other sensor untouched.
        let mut log = triad_log(
            Sensor::Accel,
            [vec![raw.x; 3], vec![raw.y; 3], vec![raw.z; 3]],
        );
        log.channels.push(Channel {
            id: ChannelId {
                sensor: Sensor::Gyro,
                axis: Axis::X,
            },
            values: vec![7.0; 3],
        });
        let out = c.apply_to_log(&log).unwrap();
        for (i, axis) in Axis::ALL.into_iter().enumerate() {
            for v in &out.channels[i].values {
                assert!((v - truth[i]).abs() < 1e-13, "{axis:?}");
            }
        }
        assert_eq!(out.channels[3].values, vec![7.0; 3]);

        // A full K needs all three channels; a diagonal one does not.
        log.channels.remove(1);
        assert!(matches!(
            c.apply_to_log(&log),
            Err(CalibrationError::MissingChannel { .. })
        ));
        let diag =
            Correction::from_parts(Sensor::Accel, [1.0, 2.0, 3.0], [1.0, 0.0, 0.0], None).unwrap();
        let out = diag.apply_to_log(&log).unwrap();
        assert_eq!(out.channels[0].values, vec![(raw.x - 1.0) / 2.0; 3]);
        assert_eq!(out.channels[1].values, vec![raw.z - 3.0; 3]);

        let singular = Correction::new(Sensor::Gyro, Matrix3::zeros(), Vector3::zeros());
        assert_eq!(singular, Err(CalibrationError::SingularSensorMatrix));
    }

    #[test]
    fn correction_serialises_as_parts() {
        let c = Correction::from_parts(Sensor::Gyro, [1e-4, 0.0, -1e-4], [1e-3, 0.0, 0.0], None)
            .unwrap();
        let json = serde_json::to_string(&c).unwrap();
        assert!(!json.contains("k_inv"));
        let back: Correction = serde_json::from_str(&json).unwrap();
        assert_eq!(back, c);
    }

    #[test]
    fn closed_form_with_offsets_in_the_truth() {
        // Axis truth +2 + 0.5 and −2 + 0.5 (an offset such as a vertical Earth rate), with
        // m = 1.1·t + 0.3: m₊ = 3.05, m₋ = −1.35. d = 4.4, Δ = 4, 1 + s = 1.1;
        // c = 0.85, τ = 0.5, b = 0.85 − 1.1·0.5 = 0.3.
        let groups = [PairGroup {
            plus: vec![0],
            minus: vec![1],
        }];
        let r = closed_form_axis(&groups, &[2.5, -1.5], &[3.05, -1.35], &[0.04, 0.04]);
        assert!((r.scale - 0.1).abs() < 1e-14);
        assert!((r.bias - 0.3).abs() < 1e-14);
        // SE(1 + s) = √(2·0.04)/4; b = (1/2 − τ/4) m₊ + (1/2 + τ/4) m₋ → √(0.04(0.375² + 0.625²)).
        assert!((r.scale_se - 0.08f64.sqrt() / 4.0).abs() < 1e-15);
        assert!((r.bias_se - (0.04 * (0.375f64.powi(2) + 0.625f64.powi(2))).sqrt()).abs() < 1e-15);
    }
}
