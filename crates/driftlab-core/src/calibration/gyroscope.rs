//! Gyroscope calibration: the rate-table test (closed form from ±ω pairs, least squares for
//! the full K = I + S + M and b) and the static bias with optional Earth-rate removal.
//!
//! # Rate-table windows
//!
//! The table's spin axis is vertical and a body axis k lies along it, pointing up or down
//! ([`Orientation::Up`]`(k)` / [`Orientation::Down`]`(k)`). The declared table rate
//! `rate_rad_s` is the angular rate about the *positive body axis* k (right-hand rule), i.e.
//! what an ideal gyro k reads apart from the Earth rate; it must be non-zero (static windows
//! go to [`static_bias`]).
//!
//! The Earth rate seen in such a window: ω_ie^n = ω_ie (cos φ, 0, −sin φ) in NED, so its
//! vertical component ω_ie sin φ (upwards) is constant along the spin axis, while the
//! horizontal component ω_ie cos φ rotates in the body frame and averages to zero over whole
//! revolutions (windows should cover whole revolutions, or many). With
//! [`TableEarthRate::RemoveVertical`] the true input of the window is taken as
//! t = (rate + ω_ie sin φ·(±1)) e_k (+1 when k points up); with [`TableEarthRate::Ignore`],
//! t = rate·e_k and the vertical Earth rate ends up in the bias estimate (and, when "up" and
//! "down" mountings are mixed on one axis, partly in its scale factor).
//!
//! * [`rate_table`]: per axis, the windows are grouped by |rate|; each group needs windows of
//!   both signs. With m± and t± the group's averages of gyro k's means and true inputs,
//!   1 + s = Σ_g (m₊ − m₋)(t₊ − t₋) / Σ_g (t₊ − t₋)² and
//!   b = mean_g[(m₊ + m₋)/2 − (1 + s)(t₊ + t₋)/2]; for one pair without Earth rate,
//!   s = (m₊ − m₋)/(2ω) − 1 and b = (m₊ + m₋)/2, SE(b) = ½√(σ₊²/n₊ + σ₋²/n₋),
//!   SE(s) = SE(b)/ω. No misalignment.
//! * [`rate_table_least_squares`]: the full (K, b) from W ≥ 4 windows whose inputs determine
//!   them (e.g. ±ω about every axis), with window-noise and residual SEs as for the
//!   accelerometers. M is referred to the table/fixture frame of the declared axes; to express
//!   the gyros in the accelerometer frame, rotate the corrected rates by the accelerometer
//!   mounting ([`super::accelerometer::AccelCalibration::triangular`]).
//!
//! Both reject a window whose measured rate on the spin axis has the opposite sign to the
//! declared rate (a sign-convention or labelling error); table rates must therefore exceed
//! the gyro bias by a wide margin.
//!
//! # Static bias
//!
//! [`static_bias`] is the mean of a static window minus the Earth rate it sees:
//! [`EarthRateRemoval::Full`] subtracts C_n^b ω_ie^n given the body → NED rotation C_b^n of
//! the window; [`EarthRateRemoval::VerticalOnly`] (heading unknown) subtracts only the
//! vertical component ω_ie sin φ·up (the up direction in the body frame, e.g. from the
//! accelerometer means via [`Orientation::from_specific_force`]), leaving up to ω_ie cos φ
//! of horizontal Earth rate in the horizontal axes' biases; [`EarthRateRemoval::None`] leaves
//! all of it (up to ω_ie = 15.04 deg/h, comparable to MEMS drifts such as the paper's
//! 0.001–0.0024 deg/s). The Earth rate is subtracted unscaled: a scale error s leaves
//! s·ω_ie (3e-3 × 7.3e-5 = 2e-7 rad/s), negligible beside MEMS biases.

use nalgebra::{Matrix3, Rotation3, Vector3};
use serde::{Deserialize, Serialize};

use super::{
    CalibrationError, Correction, Orientation, PairGroup, TriadFit, WindowStats, latitude, unit,
};
use crate::imu_log::{Axis, Sensor};

/// Earth rotation rate ω_ie [rad/s].
pub const EARTH_RATE_RAD_S: f64 = 7.292115e-5;

/// Rates whose magnitudes agree to this relative tolerance form one ± group.
const PAIR_TOLERANCE: f64 = 1e-6;

/// The Earth rate in NED [rad/s] at latitude φ: ω_ie (cos φ, 0, −sin φ).
pub fn earth_rate_ned(latitude_rad: f64) -> Vector3<f64> {
    let (sin, cos) = latitude_rad.sin_cos();
    EARTH_RATE_RAD_S * Vector3::new(cos, 0.0, -sin)
}

/// The Earth rate in the body frame [rad/s]: C_n^b ω_ie^n = (C_b^n)ᵀ ω_ie^n.
pub fn earth_rate_body(latitude_rad: f64, body_to_ned: &Rotation3<f64>) -> Vector3<f64> {
    body_to_ned.inverse() * earth_rate_ned(latitude_rad)
}

/// The vertical component of the Earth rate in the body frame [rad/s]: ω_ie sin φ·up, where
/// `up_in_body` is the local up unit vector in the body frame.
pub fn vertical_earth_rate_body(latitude_rad: f64, up_in_body: &Vector3<f64>) -> Vector3<f64> {
    EARTH_RATE_RAD_S * latitude_rad.sin() * up_in_body
}

/// rad/s → deg/s.
fn deg_s(v: f64) -> f64 {
    v.to_degrees()
}

/// rad/s → deg/h.
fn deg_h(v: f64) -> f64 {
    v.to_degrees() * 3600.0
}

/// One rate-table window: the mounting (which body axis is on the vertical spin axis, up or
/// down), the declared rate about that positive body axis [rad/s] and the gyro statistics
/// [rad/s].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RateWindow {
    pub orientation: Orientation,
    pub rate_rad_s: f64,
    pub stats: WindowStats,
}

/// What the rate-table test does with the Earth rate.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TableEarthRate {
    /// Leave it in: the vertical Earth rate becomes part of the bias.
    Ignore,
    /// Add ω_ie sin φ·(±1) along the spin axis to the true input (φ = `latitude_rad`).
    RemoveVertical { latitude_rad: f64 },
}

/// A gyroscope calibration: the triad fit (biases in rad/s, dimensionless scale factors and
/// misalignments) and how the Earth rate was handled. Serialised flat: the fit's fields sit
/// beside `earth_rate`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GyroCalibration {
    /// How the Earth rate was handled.
    pub earth_rate: TableEarthRate,
    /// Bias [rad/s], scale factors and misalignment with their standard errors, and the
    /// correction K⁻¹(raw − b) of the corrected angular rate [rad/s].
    #[serde(flatten)]
    pub fit: TriadFit,
}

impl GyroCalibration {
    /// The bias in deg/s.
    pub fn bias_deg_s(&self) -> [f64; 3] {
        self.fit.bias.map(deg_s)
    }

    /// The bias in deg/h.
    pub fn bias_deg_h(&self) -> [f64; 3] {
        self.fit.bias.map(deg_h)
    }

    /// The bias standard error in deg/h.
    pub fn bias_se_deg_h(&self) -> [f64; 3] {
        self.fit.bias_se.map(deg_h)
    }
}

/// How [`static_bias`] treats the Earth rate.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EarthRateRemoval {
    /// Leave it in the bias.
    None,
    /// Heading unknown: remove only the vertical component ω_ie sin φ·up, with up given by
    /// `orientation` (e.g. [`Orientation::from_specific_force`] of the accel means).
    VerticalOnly {
        latitude_rad: f64,
        orientation: Orientation,
    },
    /// Attitude known: remove C_n^b ω_ie^n, `body_to_ned` = C_b^n.
    Full {
        latitude_rad: f64,
        body_to_ned: Rotation3<f64>,
    },
}

/// The static gyro bias of one window.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GyroStaticBias {
    /// b = mean − removed Earth rate [rad/s].
    pub bias: [f64; 3],
    /// σ/√n per axis [rad/s] (white-noise assumption).
    pub bias_se: [f64; 3],
    /// The Earth rate subtracted from the mean [rad/s].
    pub earth_rate_removed: [f64; 3],
    /// Bound on the Earth rate left in any axis' bias [rad/s]: ω_ie (None), ω_ie cos φ
    /// (VerticalOnly), 0 (Full).
    pub unremoved_earth_rate_bound_rad_s: f64,
    pub samples: usize,
}

impl GyroStaticBias {
    /// A bias-only correction (K = I) with this bias.
    pub fn correction(&self) -> Correction {
        Correction::bias_only(Sensor::Gyro, self.bias)
    }

    /// `bias` in deg/s.
    pub fn bias_deg_s(&self) -> [f64; 3] {
        self.bias.map(deg_s)
    }

    /// `bias` in deg/h.
    pub fn bias_deg_h(&self) -> [f64; 3] {
        self.bias.map(deg_h)
    }
}

/// The gyro bias of a static window, with the Earth rate removed as `earth` says (see the
/// module docs).
pub fn static_bias(
    stats: &WindowStats,
    earth: &EarthRateRemoval,
) -> Result<GyroStaticBias, CalibrationError> {
    stats.validate(0)?;
    let (removed, bound) = match *earth {
        EarthRateRemoval::None => (Vector3::zeros(), EARTH_RATE_RAD_S),
        EarthRateRemoval::VerticalOnly {
            latitude_rad,
            orientation,
        } => {
            let phi = latitude(latitude_rad)?;
            let up = orientation.checked_up(0)?;
            (
                vertical_earth_rate_body(phi, &up),
                EARTH_RATE_RAD_S * phi.cos(),
            )
        }
        EarthRateRemoval::Full {
            latitude_rad,
            body_to_ned,
        } => {
            let phi = latitude(latitude_rad)?;
            let m = body_to_ned.matrix();
            let orthonormal = m.iter().all(|v| v.is_finite())
                && (m.transpose() * m - Matrix3::identity()).norm() <= 1e-6;
            if !orthonormal {
                return Err(CalibrationError::InvalidParameter {
                    name: "body_to_ned",
                    value: m.determinant(),
                    expected: "a rotation matrix (orthonormal, determinant 1)",
                });
            }
            (earth_rate_body(phi, &body_to_ned), 0.0)
        }
    };
    let bias = Vector3::from(stats.mean) - removed;
    Ok(GyroStaticBias {
        bias: bias.into(),
        bias_se: stats.mean_se(),
        earth_rate_removed: removed.into(),
        unremoved_earth_rate_bound_rad_s: bound,
        samples: stats.samples,
    })
}

/// Validates rate windows; returns each window's spin axis and its true input vector [rad/s].
fn rate_truths(
    windows: &[RateWindow],
    earth: TableEarthRate,
    test: &'static str,
) -> Result<Vec<(Axis, Vector3<f64>)>, CalibrationError> {
    let earth_vertical = match earth {
        TableEarthRate::Ignore => 0.0,
        TableEarthRate::RemoveVertical { latitude_rad } => {
            EARTH_RATE_RAD_S * latitude(latitude_rad)?.sin()
        }
    };
    let mut out: Vec<(Axis, Vector3<f64>)> = Vec::with_capacity(windows.len());
    for (window, w) in windows.iter().enumerate() {
        w.stats.validate(window)?;
        if !(w.rate_rad_s.is_finite() && w.rate_rad_s != 0.0) {
            return Err(CalibrationError::InvalidWindow {
                window,
                what: "the table rate (non-zero and finite; static windows go to static_bias)",
                value: w.rate_rad_s,
            });
        }
        let Some((axis, sign)) = w.orientation.vertical_axis() else {
            return Err(CalibrationError::NotAxisAligned {
                window,
                orientation: w.orientation,
                test,
            });
        };
        if let Some(first) = windows[..window].iter().position(|o| {
            o.orientation == w.orientation
                && (o.rate_rad_s - w.rate_rad_s).abs() <= 1e-9 * w.rate_rad_s.abs()
        }) {
            return Err(CalibrationError::DuplicatedRate {
                orientation: w.orientation,
                rate_rad_s: w.rate_rad_s,
                first,
                second: window,
            });
        }
        let measured = w.stats.mean[axis.index()];
        if measured * w.rate_rad_s <= 0.0 {
            return Err(CalibrationError::WrongRateSign {
                window,
                axis,
                declared_rad_s: w.rate_rad_s,
                measured_rad_s: measured,
            });
        }
        out.push((axis, (w.rate_rad_s + sign * earth_vertical) * unit(axis)));
    }
    Ok(out)
}

/// The rate-table test in closed form: per-axis bias and scale factor from ±rate groups (see
/// the module docs). Every axis needs at least one group with windows of both signs.
pub fn rate_table(
    windows: &[RateWindow],
    earth: TableEarthRate,
) -> Result<GyroCalibration, CalibrationError> {
    let truths = rate_truths(windows, earth, "the rate-table test")?;
    let mut groups: [Vec<PairGroup>; 3] = Default::default();
    for axis in Axis::ALL {
        groups[axis.index()] = rate_groups(windows, &truths, axis)?;
    }
    let truth: Vec<Vector3<f64>> = truths.iter().map(|(_, t)| *t).collect();
    let stats: Vec<WindowStats> = windows.iter().map(|w| w.stats).collect();
    Ok(GyroCalibration {
        earth_rate: earth,
        fit: TriadFit::closed_form(Sensor::Gyro, &truth, &stats, &groups)?,
    })
}

/// The ±rate groups about `axis` for [`rate_table`]: its windows grouped by |rate|, each group
/// with windows of both signs.
fn rate_groups(
    windows: &[RateWindow],
    truths: &[(Axis, Vector3<f64>)],
    axis: Axis,
) -> Result<Vec<PairGroup>, CalibrationError> {
    // Groups of equal |rate| about this axis: (magnitude, group).
    let mut groups: Vec<(f64, PairGroup)> = Vec::new();
    for (w, win) in windows.iter().enumerate() {
        if truths[w].0 != axis {
            continue;
        }
        let magnitude = win.rate_rad_s.abs();
        let slot = match groups
            .iter()
            .position(|(m, _)| (m - magnitude).abs() <= PAIR_TOLERANCE * m)
        {
            Some(slot) => slot,
            None => {
                groups.push((magnitude, PairGroup::default()));
                groups.len() - 1
            }
        };
        let group = &mut groups[slot].1;
        if win.rate_rad_s > 0.0 {
            group.plus.push(w);
        } else {
            group.minus.push(w);
        }
    }
    if groups.is_empty() {
        return Err(CalibrationError::MissingRateAxis { axis });
    }
    for (_, g) in &groups {
        if g.plus.is_empty() || g.minus.is_empty() {
            let window = g.plus.first().or(g.minus.first()).copied().unwrap_or(0);
            return Err(CalibrationError::UnpairedRate {
                window,
                axis,
                rate_rad_s: windows[window].rate_rad_s,
            });
        }
    }
    Ok(groups.into_iter().map(|(_, g)| g).collect())
}

/// The rate-table test by least squares: the full K = I + S + M and b from W ≥ 4 windows
/// whose declared inputs determine all 12 parameters (see the module docs).
pub fn rate_table_least_squares(
    windows: &[RateWindow],
    earth: TableEarthRate,
) -> Result<GyroCalibration, CalibrationError> {
    let truths = rate_truths(windows, earth, "the rate-table test")?;
    let truth: Vec<Vector3<f64>> = truths.iter().map(|(_, t)| *t).collect();
    let stats: Vec<WindowStats> = windows.iter().map(|w| w.stats).collect();
    Ok(GyroCalibration {
        earth_rate: earth,
        fit: TriadFit::least_squares(Sensor::Gyro, &truth, &stats)?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calibration::tests::assert_close;
    use crate::imu_log::Axis::{X, Y, Z};
    use crate::sim::calibration::{
        CalibrationRunSpec, SimWindow, TriadErrors, rate_table_windows, simulate_calibration_run,
    };

    fn exact(orientation: Orientation, rate_rad_s: f64, mean: [f64; 3]) -> RateWindow {
        RateWindow {
            orientation,
            rate_rad_s,
            stats: WindowStats {
                mean,
                std_dev: [0.0; 3],
                samples: 100,
            },
        }
    }

    /// Hand-computed case: ω = 1 rad/s, every axis up, b = (0.001, −0.002, 0.003) rad/s,
    /// s = (0.01, 0.02, −0.01), no misalignment and no Earth rate in the means:
    ///   +x: m_x = 1.01·1 + 0.001 = 1.011     −x: m_x = −1.01 + 0.001 = −1.009
    ///   +y: m_y = 1.02 − 0.002 = 1.018       −y: m_y = −1.02 − 0.002 = −1.022
    ///   +z: m_z = 0.99 + 0.003 = 0.993       −z: m_z = −0.99 + 0.003 = −0.987
    /// b_x = (1.011 − 1.009)/2 = 0.001, s_x = (1.011 + 1.009)/2 − 1 = 0.01;
    /// b_y = (1.018 − 1.022)/2 = −0.002, s_y = 2.04/2 − 1 = 0.02;
    /// b_z = (0.993 − 0.987)/2 = 0.003, s_z = 1.98/2 − 1 = −0.01.
    fn hand_windows() -> Vec<RateWindow> {
        vec![
            exact(Orientation::Up(X), 1.0, [1.011, -0.002, 0.003]),
            exact(Orientation::Up(X), -1.0, [-1.009, -0.002, 0.003]),
            exact(Orientation::Up(Y), 1.0, [0.001, 1.018, 0.003]),
            exact(Orientation::Up(Y), -1.0, [0.001, -1.022, 0.003]),
            exact(Orientation::Up(Z), 1.0, [0.001, -0.002, 0.993]),
            exact(Orientation::Up(Z), -1.0, [0.001, -0.002, -0.987]),
        ]
    }

    #[test]
    fn hand_computed_rate_pairs() {
        let cal = rate_table(&hand_windows(), TableEarthRate::Ignore).unwrap();
        assert_close(cal.fit.bias, [0.001, -0.002, 0.003], 1e-15, "bias");
        assert_close(cal.fit.scale, [0.01, 0.02, -0.01], 1e-15, "scale");
        assert_close(cal.fit.residual_rms, [0.0; 3], 1e-15, "residual");
        assert_close(
            cal.fit.apply([1.011, -0.002, 0.003]),
            [1.0, 0.0, 0.0],
            1e-15,
            "apply",
        );
        let ls = rate_table_least_squares(&hand_windows(), TableEarthRate::Ignore).unwrap();
        assert_close(ls.fit.bias, cal.fit.bias, 1e-15, "LS bias");
        assert_close(ls.fit.scale, cal.fit.scale, 1e-15, "LS scale");
        assert!(ls.fit.misalignment.unwrap().norm() < 1e-15);
        // 0.001 rad/s = 0.0573 deg/s = 206.3 deg/h.
        assert!((cal.bias_deg_h()[0] - 0.001f64.to_degrees() * 3600.0).abs() < 1e-12);
    }

    #[test]
    fn calibrations_serialise_flat_and_round_trip() {
        // The fit's fields sit beside `earth_rate` (no nested "fit" object).
        let earth = TableEarthRate::RemoveVertical { latitude_rad: 0.5 };
        for cal in [
            rate_table(&hand_windows(), earth).unwrap(),
            rate_table_least_squares(&hand_windows(), earth).unwrap(),
        ] {
            let json: serde_json::Value = serde_json::to_value(&cal).unwrap();
            assert_eq!(json["earth_rate"]["remove_vertical"]["latitude_rad"], 0.5);
            assert_eq!(json["scale"][2].as_f64(), Some(cal.fit.scale[2]));
            assert_eq!(json["correction"]["sensor"], "gyro");
            assert!(json.get("fit").is_none());
            let back: GyroCalibration = serde_json::from_value(json).unwrap();
            assert_eq!(back, cal);
        }
    }

    #[test]
    fn vertical_earth_rate_is_removed_or_left_in_the_bias() {
        // Same sensor at φ = 30°, every axis up: the spin axis also senses
        // e = ω_ie sin 30° = 3.6460575e-5 rad/s, so m = (1 + s)(±1 + e) + b.
        let phi = 30f64.to_radians();
        let e = EARTH_RATE_RAD_S * phi.sin();
        let (b, s) = ([0.001, -0.002, 0.003], [0.01, 0.02, -0.01]);
        let mut windows = Vec::new();
        for axis in Axis::ALL {
            for rate in [1.0, -1.0] {
                let i = axis.index();
                let mut mean = b;
                mean[i] += (1.0 + s[i]) * (rate + e);
                windows.push(exact(Orientation::Up(axis), rate, mean));
            }
        }
        let removed = rate_table(
            &windows,
            TableEarthRate::RemoveVertical { latitude_rad: phi },
        )
        .unwrap();
        assert_close(removed.fit.bias, b, 1e-15, "bias, Earth rate removed");
        assert_close(removed.fit.scale, s, 1e-15, "scale, Earth rate removed");
        let ignored = rate_table(&windows, TableEarthRate::Ignore).unwrap();
        let with_earth = [0, 1, 2].map(|i| b[i] + (1.0 + s[i]) * e);
        assert_close(
            ignored.fit.bias,
            with_earth,
            1e-15,
            "bias, Earth rate ignored",
        );
        let ls = rate_table_least_squares(
            &windows,
            TableEarthRate::RemoveVertical { latitude_rad: phi },
        )
        .unwrap();
        assert_close(ls.fit.bias, b, 1e-15, "LS bias, Earth rate removed");
        // An up/down pair at the same table sense cancels the vertical Earth rate in the bias
        // even when it is ignored: x up at +1, x down at −1 (the same physical table sense).
        let pair = [
            exact(
                Orientation::Up(X),
                1.0,
                [b[0] + (1.0 + s[0]) * (1.0 + e), 0.0, 0.0],
            ),
            exact(
                Orientation::Down(X),
                -1.0,
                [b[0] + (1.0 + s[0]) * (-1.0 - e), 0.0, 0.0],
            ),
        ];
        let mut w = windows[2..].to_vec();
        w.extend(pair);
        let ignored = rate_table(&w, TableEarthRate::Ignore).unwrap();
        assert!((ignored.fit.bias[0] - b[0]).abs() < 1e-15);
    }

    /// Paper Table 7 gyro drifts (deg/s), 500–3000 ppm scale factors, ~1 mrad misalignments.
    fn paper_like_gyro(sigma: f64) -> TriadErrors {
        let mut m = Matrix3::zeros();
        for (r, c, v) in [
            (0, 1, 1e-3),
            (0, 2, -7e-4),
            (1, 0, 9e-4),
            (1, 2, 1.1e-3),
            (2, 0, -1.2e-3),
            (2, 1, 5e-4),
        ] {
            m[(r, c)] = v;
        }
        TriadErrors {
            bias: [-0.0024, 0.00101, 0.001139].map(f64::to_radians),
            scale: [2e-3, -5e-4, 3e-3],
            misalignment: m,
            white_noise_sigma: [sigma; 3],
            extra: Default::default(),
        }
    }

    fn rate_spec(seed: u64, sigma: f64, windows: Vec<SimWindow>) -> CalibrationRunSpec {
        CalibrationRunSpec {
            rate_hz: 100.0,
            window_samples: 6000,
            seed,
            gravity_m_s2: 9.80665,
            latitude_rad: Some(0.52),
            accel: TriadErrors::ideal(),
            gyro: paper_like_gyro(sigma),
            windows,
        }
    }

    fn rate_windows_of(spec: &CalibrationRunSpec) -> Vec<RateWindow> {
        let run = simulate_calibration_run(spec);
        run.windows
            .iter()
            .map(|w| RateWindow {
                orientation: w.orientation,
                rate_rad_s: w.table_rate_rad_s,
                stats: WindowStats::from_log(&run.log, Sensor::Gyro, w.samples.clone()).unwrap(),
            })
            .collect()
    }

    #[test]
    fn rate_table_recovery_from_simulated_runs() {
        // ±90 deg/s about each axis (axis up), 60 s windows at 100 Hz (exactly 15 turns, so
        // the rotating horizontal Earth rate averages out), σ = 1e-3 rad/s per sample,
        // φ = 0.52 rad, vertical Earth rate removed. Predicted closed-form SEs:
        // SE(b) = σ/√(2n) = 9.13e-6 rad/s (1.9 deg/h), SE(s) = SE(b)/ω = 5.8 ppm. LS:
        // SE(b) = σ/√(6n) = 5.3e-6 rad/s, SE(K_ij) = σ/(ω√(2n)) = 5.8e-6.
        let (sigma, n): (f64, f64) = (1e-3, 6000.0);
        let omega = std::f64::consts::FRAC_PI_2;
        let se_b = sigma / (2.0 * n).sqrt();
        let se_s = se_b / omega;
        let se_b_ls = sigma / (6.0 * n).sqrt();
        let truth = paper_like_gyro(sigma);
        let k_true = crate::calibration::sensor_matrix(truth.scale, Some(&truth.misalignment));
        let earth = TableEarthRate::RemoveVertical { latitude_rad: 0.52 };
        let (mut sum_z2, mut count) = (0.0, 0.0);
        for seed in 0..6 {
            let windows = rate_windows_of(&rate_spec(seed, sigma, rate_table_windows(omega)));
            let cal = rate_table(&windows, earth).unwrap();
            let ls = rate_table_least_squares(&windows, earth).unwrap();
            for i in 0..3 {
                assert!((cal.fit.bias_se[i] / se_b - 1.0).abs() < 0.05);
                assert!((ls.fit.bias_se[i] / se_b_ls - 1.0).abs() < 0.05);
                let zs = [
                    (cal.fit.bias[i] - truth.bias[i]) / se_b,
                    (cal.fit.scale[i] - truth.scale[i]) / se_s,
                    (ls.fit.bias[i] - truth.bias[i]) / se_b_ls,
                ];
                for z in zs {
                    assert!(z.abs() < 4.5, "seed {seed} axis {i}: z = {z:?}");
                    sum_z2 += z * z;
                    count += 1.0;
                }
                for j in 0..3 {
                    let z = (ls.fit.k()[(i, j)] - k_true[(i, j)])
                        / (sigma / (omega * (2.0 * n).sqrt()));
                    assert!(z.abs() < 4.5, "seed {seed}: K[{i}][{j}] z = {z}");
                    sum_z2 += z * z;
                    count += 1.0;
                }
            }
        }
        // 108 standardised errors (b_closed and b_LS correlated): mean square ≈ 1.
        let ms = sum_z2 / count;
        assert!((0.5..1.6).contains(&ms), "mean square z = {ms}");
    }

    #[test]
    fn static_bias_with_and_without_earth_rate() {
        // One static window, level at heading 40°, φ = 0.52 rad, with the paper's drifts;
        // σ = 1e-3 rad/s, n = 6000: SE = σ/√n = 1.29e-5 rad/s. The Earth rate (7.3e-5 rad/s)
        // is several SEs, so leaving it in is detectable.
        let (sigma, phi, psi) = (1e-3, 0.52, 40f64.to_radians());
        let level = Orientation::Down(Z);
        let windows = vec![SimWindow {
            orientation: level,
            heading_rad: psi,
            table_rate_rad_s: 0.0,
        }];
        let truth = paper_like_gyro(sigma);
        let k_true = crate::calibration::sensor_matrix(truth.scale, Some(&truth.misalignment));
        let se = sigma / 6000f64.sqrt();
        for seed in 20..24 {
            let spec = rate_spec(seed, sigma, windows.clone());
            let run = simulate_calibration_run(&spec);
            let stats = WindowStats::from_log(&run.log, Sensor::Gyro, 0..6000).unwrap();
            let full = static_bias(
                &stats,
                &EarthRateRemoval::Full {
                    latitude_rad: phi,
                    body_to_ned: level.body_to_ned(psi),
                },
            )
            .unwrap();
            // The unscaled removal leaves (K − I)·ω_ie ≤ 3e-3 × 7.3e-5 ≈ 2e-7, ≪ SE.
            let earth_b = earth_rate_body(phi, &level.body_to_ned(psi));
            let scaled_left = (k_true - Matrix3::identity()) * earth_b;
            for i in 0..3 {
                let z = (full.bias[i] - truth.bias[i] - scaled_left[i]) / se;
                assert!(z.abs() < 4.5, "seed {seed} axis {i}: z = {z}");
                assert!((full.bias_se[i] / se - 1.0).abs() < 0.05);
            }
            assert_eq!(full.unremoved_earth_rate_bound_rad_s, 0.0);
            // Vertical only: the horizontal part (ω cos φ cos ψ, −ω cos φ sin ψ, 0) stays.
            let vertical = static_bias(
                &stats,
                &EarthRateRemoval::VerticalOnly {
                    latitude_rad: phi,
                    orientation: level,
                },
            )
            .unwrap();
            let horizontal =
                EARTH_RATE_RAD_S * phi.cos() * Vector3::new(psi.cos(), -psi.sin(), 0.0);
            for i in 0..3 {
                let left = vertical.bias[i] - full.bias[i];
                assert!((left - horizontal[i]).abs() < 1e-18, "axis {i}");
            }
            assert!(
                (vertical.unremoved_earth_rate_bound_rad_s - EARTH_RATE_RAD_S * phi.cos()).abs()
                    < 1e-20
            );
            let none = static_bias(&stats, &EarthRateRemoval::None).unwrap();
            assert_eq!(none.bias, stats.mean);
            assert!((Vector3::from(none.bias) - Vector3::from(full.bias) - earth_b).norm() < 1e-18);
        }
        // The vertical component from the accelerometer means of a level unit is (0, 0, −ω sin φ).
        let up = Orientation::from_specific_force([0.01, -0.02, -9.8]).unwrap();
        let r = static_bias(
            &WindowStats {
                mean: [0.0; 3],
                std_dev: [0.0; 3],
                samples: 10,
            },
            &EarthRateRemoval::VerticalOnly {
                latitude_rad: phi,
                orientation: up,
            },
        )
        .unwrap();
        assert!((r.earth_rate_removed[2] + EARTH_RATE_RAD_S * phi.sin()).abs() < 1e-10);
    }

    #[test]
    fn rate_table_input_errors() {
        let ignore = TableEarthRate::Ignore;
        // A measured rate of the opposite sign to the declared one.
        let mut w = hand_windows();
        w[2].rate_rad_s = -1.0;
        w[3].rate_rad_s = 1.0;
        assert_eq!(
            rate_table(&w, ignore),
            Err(CalibrationError::WrongRateSign {
                window: 2,
                axis: Y,
                declared_rad_s: -1.0,
                measured_rad_s: 1.018
            })
        );
        assert!(matches!(
            rate_table_least_squares(&w, ignore),
            Err(CalibrationError::WrongRateSign { window: 2, .. })
        ));
        // Unpaired: +1 about z has only a −2 partner.
        let mut w = hand_windows();
        w[5].rate_rad_s = -2.0;
        w[5].stats.mean[2] = -1.977;
        assert!(matches!(
            rate_table(&w, ignore),
            Err(CalibrationError::UnpairedRate {
                window: 4,
                axis: Z,
                ..
            })
        ));
        // Missing axis: no z windows (the LS design is then rank-deficient).
        let w = hand_windows()[..4].to_vec();
        assert_eq!(
            rate_table(&w, ignore),
            Err(CalibrationError::MissingRateAxis { axis: Z })
        );
        assert_eq!(
            rate_table_least_squares(&w, ignore),
            Err(CalibrationError::RankDeficient {
                rank: 3,
                parameters: 4
            })
        );
        // Too few windows for the LS.
        assert_eq!(
            rate_table_least_squares(&hand_windows()[..3], ignore),
            Err(CalibrationError::TooFewWindows { windows: 3, min: 4 })
        );
        // Duplicated window.
        let mut w = hand_windows();
        w.push(w[0]);
        assert!(matches!(
            rate_table(&w, ignore),
            Err(CalibrationError::DuplicatedRate {
                first: 0,
                second: 6,
                ..
            })
        ));
        // Tilted mounting, zero rate, too few samples, bad latitude.
        let mut w = hand_windows();
        w[0].orientation = Orientation::Tilted {
            up: [1.0, 0.0, 0.0],
        };
        assert!(matches!(
            rate_table(&w, ignore),
            Err(CalibrationError::NotAxisAligned { window: 0, .. })
        ));
        let mut w = hand_windows();
        w[1].rate_rad_s = 0.0;
        assert!(matches!(
            rate_table(&w, ignore),
            Err(CalibrationError::InvalidWindow { window: 1, .. })
        ));
        let mut w = hand_windows();
        w[3].stats.samples = 0;
        assert!(matches!(
            rate_table_least_squares(&w, ignore),
            Err(CalibrationError::TooFewSamples { window: 3, .. })
        ));
        assert!(matches!(
            rate_table(
                &hand_windows(),
                TableEarthRate::RemoveVertical { latitude_rad: 2.0 }
            ),
            Err(CalibrationError::InvalidParameter {
                name: "latitude_rad",
                ..
            })
        ));
        assert!(matches!(
            static_bias(
                &hand_windows()[0].stats,
                &EarthRateRemoval::Full {
                    latitude_rad: 0.5,
                    body_to_ned: Rotation3::from_matrix_unchecked(Matrix3::identity() * 2.0),
                }
            ),
            Err(CalibrationError::InvalidParameter {
                name: "body_to_ned",
                ..
            })
        ));
    }
}
