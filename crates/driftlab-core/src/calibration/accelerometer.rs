//! Accelerometer calibration from static positions: the classic six-position test in closed
//! form and the least-squares (more-position) test for the full K = I + S + M and b.
//!
//! Each position is a static window whose declared [`Orientation`] fixes the true specific
//! force t = g·up (m/s², body frame; "x up" → t = (+g, 0, 0), "z down" → (0, 0, −g)); the model
//! is m = K·t + b + noise (see [`crate::calibration`]).
//!
//! * [`six_position`]: each axis once up and once down. Per axis i, with f₊ and f₋ the means of
//!   accel i in the "i up" and "i down" positions: b_i = (f₊ + f₋)/2 and
//!   s_i = (f₊ − f₋)/(2g) − 1. Window-noise SEs: SE(b_i) = ½√(σ₊²/n₊ + σ₋²/n₋),
//!   SE(s_i) = SE(b_i)/g. No misalignment; `residual_rms` is the scatter of all six windows
//!   about this diagonal model, so off-axis readings caused by misalignment show up there.
//! * [`least_squares`]: any W ≥ 4 positions (the six above, twelve or more with tilts) whose
//!   up-vectors are affinely independent (rank 4 of [tᵀ 1]) and that span at least
//!   ±[`SPAN_FRACTION`]·g on every axis: three regressions m_i = K_i·t + b_i sharing one
//!   design, with window-noise and residual SEs. With the six classic positions the design is
//!   orthogonal: K_ij = (m_i(j up) − m_i(j down))/(2g), b_i = the mean of m_i over all six
//!   windows, SE(b_i) = σ/√(6n), SE(K_ij) = σ/(g√(2n)) for equal σ and n.
//!
//! Both check that every declared dominant component (|up_k| ≥ ½) has the sign of the
//! measured mean, which catches swapped up/down labels and sign-convention errors.
//!
//! M is referred to the fixture frame in which the positions are declared;
//! [`AccelCalibration::triangular`] re-expresses the result in the accelerometer-defined frame.

use nalgebra::{Matrix3, Rotation3, Vector3};
use serde::{Deserialize, Serialize};

use super::{
    CalibrationError, Orientation, PairGroup, TriadFit, WindowStats, m_s2_to_mg, positive,
};
use crate::imu_log::{Axis, Sensor};

/// The least-squares positions must reach at least this fraction of +g and of −g on every
/// axis (0.5: within 60° of up and of down), so that each scale factor is well determined.
pub const SPAN_FRACTION: f64 = 0.5;

/// Declared up-vector components at least this large (in magnitude) must have the sign of
/// the measured mean on that axis.
pub const SIGN_CHECK_FRACTION: f64 = 0.5;

/// Up-vectors closer than this (Euclidean) are the same position.
const DUPLICATE_TOLERANCE: f64 = 1e-9;

/// One static position: its declared orientation and the accelerometer statistics [m/s²].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct AccelPosition {
    pub orientation: Orientation,
    pub stats: WindowStats,
}

/// An accelerometer calibration: the triad fit (biases in m/s², dimensionless scale factors
/// and misalignments) and the local gravity it was referred to. Serialised flat: the fit's
/// fields sit beside `gravity_m_s2`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AccelCalibration {
    /// The local gravity the positions were referred to [m/s²].
    pub gravity_m_s2: f64,
    /// Bias [m/s²], scale factors and misalignment with their standard errors, and the
    /// correction K⁻¹(raw − b) of the corrected specific force [m/s²].
    #[serde(flatten)]
    pub fit: TriadFit,
}

/// K factored as T·R in the accelerometer-defined frame (see
/// [`AccelCalibration::triangular`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TriangularForm {
    /// Lower-triangular T, positive diagonal: T_ii = 1 + scale, T_ij (j < i) the
    /// non-orthogonality of sensor i towards the axes before it.
    pub t: Matrix3<f64>,
    /// R: fixture frame → accelerometer frame (x along accel x, y in the accel x–y plane).
    pub mounting: Rotation3<f64>,
}

impl AccelCalibration {
    /// The bias in mg.
    pub fn bias_mg(&self) -> [f64; 3] {
        self.fit.bias.map(m_s2_to_mg)
    }

    /// The bias standard error in mg.
    pub fn bias_se_mg(&self) -> [f64; 3] {
        self.fit.bias_se.map(m_s2_to_mg)
    }

    /// K = T·R with T lower-triangular (positive diagonal) and R a rotation: the calibration
    /// in the frame defined by the accelerometers themselves (x along accel x, y in the
    /// accel x–y plane), R taking fixture-frame vectors into it. T⁻¹(raw − b) is then the
    /// specific force in that frame. `None` when det K ≤ 0. Computed as the LQ factorisation
    /// of K (the transpose of the QR factorisation of Kᵀ).
    pub fn triangular(&self) -> Option<TriangularForm> {
        let k = self.fit.k();
        let det = k.determinant();
        if !det.is_finite() || det <= 0.0 {
            return None;
        }
        let qr = k.transpose().qr();
        let (q, r) = (qr.q(), qr.r());
        // Kᵀ = Q·R  ⇒  K = Rᵀ·Qᵀ; flip signs so that T has a positive diagonal.
        let d = Matrix3::from_diagonal(&Vector3::from_fn(|i, _| r[(i, i)].signum()));
        let t = r.transpose() * d;
        let rot = d * q.transpose();
        if rot.determinant() <= 0.0 {
            return None;
        }
        Some(TriangularForm {
            t,
            mounting: Rotation3::from_matrix_unchecked(rot),
        })
    }
}

/// Validates the windows and returns their true specific forces g·up [m/s²].
fn truths(
    positions: &[AccelPosition],
    gravity_m_s2: f64,
) -> Result<Vec<Vector3<f64>>, CalibrationError> {
    let mut ups: Vec<Vector3<f64>> = Vec::with_capacity(positions.len());
    for (window, p) in positions.iter().enumerate() {
        p.stats.validate(window)?;
        let up = p.orientation.checked_up(window)?;
        if let Some(first) = ups
            .iter()
            .position(|u| (u - up).norm() <= DUPLICATE_TOLERANCE)
        {
            return Err(CalibrationError::DuplicatedOrientation {
                orientation: p.orientation,
                first,
                second: window,
            });
        }
        ups.push(up);
    }
    Ok(ups.into_iter().map(|u| gravity_m_s2 * u).collect())
}

/// The declared dominant components must have the sign of the measured means.
fn check_signs(
    positions: &[AccelPosition],
    truth: &[Vector3<f64>],
    gravity_m_s2: f64,
) -> Result<(), CalibrationError> {
    for (window, (p, t)) in positions.iter().zip(truth).enumerate() {
        for axis in Axis::ALL {
            let i = axis.index();
            let expected = t[i];
            let measured = p.stats.mean[i];
            if expected.abs() >= SIGN_CHECK_FRACTION * gravity_m_s2 && expected * measured <= 0.0 {
                return Err(CalibrationError::WrongOrientationSign {
                    window,
                    orientation: p.orientation,
                    axis,
                    expected_m_s2: expected,
                    measured_m_s2: measured,
                });
            }
        }
    }
    Ok(())
}

/// The classic six-position test in closed form: per-axis bias and scale factor from the
/// "axis up" and "axis down" windows (see the module docs). `positions` must hold each of
/// [`Orientation::SIX`] exactly once, in any order; `gravity_m_s2` is the local g [m/s²].
pub fn six_position(
    positions: &[AccelPosition],
    gravity_m_s2: f64,
) -> Result<AccelCalibration, CalibrationError> {
    let g = positive("gravity_m_s2", gravity_m_s2)?;
    // slot 2·axis (+0 up, +1 down) → window index.
    let mut slots: [Option<usize>; 6] = [None; 6];
    for (window, p) in positions.iter().enumerate() {
        p.stats.validate(window)?;
        let Some((axis, sign)) = p.orientation.vertical_axis() else {
            return Err(CalibrationError::NotAxisAligned {
                window,
                orientation: p.orientation,
                test: "the six-position test",
            });
        };
        let slot = 2 * axis.index() + usize::from(sign < 0.0);
        if let Some(first) = slots[slot] {
            return Err(CalibrationError::DuplicatedOrientation {
                orientation: p.orientation,
                first,
                second: window,
            });
        }
        slots[slot] = Some(window);
    }
    let mut filled = [0usize; 6];
    for ((f, slot), orientation) in filled.iter_mut().zip(slots).zip(Orientation::SIX) {
        *f = slot.ok_or(CalibrationError::MissingOrientation { orientation })?;
    }
    let truth: Vec<Vector3<f64>> = positions
        .iter()
        .map(|p| p.orientation.specific_force(g))
        .collect();
    check_signs(positions, &truth, g)?;

    let stats: Vec<WindowStats> = positions.iter().map(|p| p.stats).collect();
    // One ± pair per axis: its "axis up" and "axis down" windows.
    let groups = [0, 1, 2].map(|i| {
        vec![PairGroup {
            plus: vec![filled[2 * i]],
            minus: vec![filled[2 * i + 1]],
        }]
    });
    Ok(AccelCalibration {
        gravity_m_s2: g,
        fit: TriadFit::closed_form(Sensor::Accel, &truth, &stats, &groups)?,
    })
}

/// The least-squares (more-position) test: the full K = I + S + M and b from W ≥ 4 distinct
/// positions that span ±[`SPAN_FRACTION`]·g on every axis and determine all 12 parameters
/// (see the module docs). `gravity_m_s2` is the local g [m/s²].
pub fn least_squares(
    positions: &[AccelPosition],
    gravity_m_s2: f64,
) -> Result<AccelCalibration, CalibrationError> {
    let g = positive("gravity_m_s2", gravity_m_s2)?;
    let truth = truths(positions, g)?;
    if positions.len() < 4 {
        return Err(CalibrationError::TooFewWindows {
            windows: positions.len(),
            min: 4,
        });
    }
    let needed = SPAN_FRACTION * g;
    for axis in Axis::ALL {
        let i = axis.index();
        let min = truth.iter().map(|t| t[i]).fold(f64::INFINITY, f64::min);
        let max = truth.iter().map(|t| t[i]).fold(f64::NEG_INFINITY, f64::max);
        if max < needed || min > -needed {
            return Err(CalibrationError::AxisNotSpanned {
                axis,
                min_m_s2: min,
                max_m_s2: max,
                needed_m_s2: needed,
            });
        }
    }
    check_signs(positions, &truth, g)?;
    let stats: Vec<WindowStats> = positions.iter().map(|p| p.stats).collect();
    Ok(AccelCalibration {
        gravity_m_s2: g,
        fit: TriadFit::least_squares(Sensor::Accel, &truth, &stats)?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calibration::tests::assert_close;
    use crate::calibration::{Correction, FitMethod};
    use crate::imu_log::Axis::{X, Y, Z};
    use crate::nav::earth::STANDARD_GRAVITY_M_S2;
    use crate::sim::calibration::{
        CalibrationRunSpec, TriadErrors, simulate_calibration_run, six_position_windows,
    };

    fn exact(orientation: Orientation, mean: [f64; 3]) -> AccelPosition {
        AccelPosition {
            orientation,
            stats: WindowStats {
                mean,
                std_dev: [0.0; 3],
                samples: 100,
            },
        }
    }

    /// The hand-computed case, g = 10 m/s², true b = (0.1, −0.2, 0.05) m/s²,
    /// s = (0.01, −0.02, 0.005), no misalignment, so each off-axis reading is its bias:
    ///   x up:   f_x = 1.01·10 + 0.1 = 10.2      x down: f_x = −10.1 + 0.1 = −10.0
    ///   y up:   f_y = 0.98·10 − 0.2 = 9.6       y down: f_y = −9.8 − 0.2 = −10.0
    ///   z up:   f_z = 1.005·10 + 0.05 = 10.1    z down: f_z = −10.05 + 0.05 = −10.0
    /// Closed form: b_x = (10.2 − 10.0)/2 = 0.1, s_x = (10.2 + 10.0)/20 − 1 = 0.01;
    /// b_y = (9.6 − 10.0)/2 = −0.2, s_y = 19.6/20 − 1 = −0.02;
    /// b_z = (10.1 − 10.0)/2 = 0.05, s_z = 20.1/20 − 1 = 0.005.
    fn hand_positions() -> Vec<AccelPosition> {
        vec![
            exact(Orientation::Up(X), [10.2, -0.2, 0.05]),
            exact(Orientation::Down(X), [-10.0, -0.2, 0.05]),
            exact(Orientation::Up(Y), [0.1, 9.6, 0.05]),
            exact(Orientation::Down(Y), [0.1, -10.0, 0.05]),
            exact(Orientation::Up(Z), [0.1, -0.2, 10.1]),
            exact(Orientation::Down(Z), [0.1, -0.2, -10.0]),
        ]
    }

    #[test]
    fn hand_computed_six_positions() {
        let mut positions = hand_positions();
        positions.reverse(); // order does not matter
        let cal = six_position(&positions, 10.0).unwrap();
        assert_eq!(cal.fit.method, FitMethod::ClosedForm);
        assert_close(cal.fit.bias, [0.1, -0.2, 0.05], 1e-14, "bias");
        assert_close(cal.fit.scale, [0.01, -0.02, 0.005], 1e-15, "scale");
        assert_eq!(cal.fit.bias_se, [0.0; 3]);
        assert_close(cal.fit.residual_rms, [0.0; 3], 1e-14, "residual");
        // mg and ppm: 0.1 m/s² = 0.1/(9.80665e-3) mg; 0.01 = 10 000 ppm.
        assert!((cal.bias_mg()[0] - 0.1 / (1e-3 * STANDARD_GRAVITY_M_S2)).abs() < 1e-12);
        assert!((cal.fit.scale_ppm()[0] - 1e4).abs() < 1e-9);
        // Applying the correction returns ±g exactly.
        let up_x = cal.fit.apply([10.2, -0.2, 0.05]);
        assert_close(up_x, [10.0, 0.0, 0.0], 1e-13, "corrected x up");

        // The least-squares fit of the same six windows agrees and finds M = 0.
        let ls = least_squares(&hand_positions(), 10.0).unwrap();
        assert_close(ls.fit.bias, cal.fit.bias, 1e-13, "LS bias");
        assert_close(ls.fit.scale, cal.fit.scale, 1e-13, "LS scale");
        assert!(ls.fit.misalignment.unwrap().norm() < 1e-14);
        assert_eq!(ls.fit.residual_dof, 2);
        assert!(ls.fit.residual_rms.iter().all(|r| *r < 1e-13));
    }

    #[test]
    fn window_noise_standard_errors() {
        // σ = 0.02 m/s², n = 400 in every window: SE(b) = ½√(2σ²/n) = σ/√(2n) = 7.07e-4,
        // SE(s) = SE(b)/g; LS: SE(b) = σ/√(6n), SE(K_ij) = σ/(g√(2n)).
        let mut positions = hand_positions();
        for p in &mut positions {
            p.stats.std_dev = [0.02; 3];
            p.stats.samples = 400;
        }
        let cal = six_position(&positions, 10.0).unwrap();
        let se_b = 0.02 / 800f64.sqrt();
        assert_close(cal.fit.bias_se, [se_b; 3], 1e-16, "closed-form SE(b)");
        assert_close(
            cal.fit.scale_se,
            [se_b / 10.0; 3],
            1e-17,
            "closed-form SE(s)",
        );
        let ls = least_squares(&positions, 10.0).unwrap();
        assert_close(
            ls.fit.bias_se,
            [0.02 / 2400f64.sqrt(); 3],
            1e-16,
            "LS SE(b)",
        );
        assert_close(ls.fit.scale_se, [se_b / 10.0; 3], 1e-17, "LS SE(s)");
        let m_se = ls.fit.misalignment_se.unwrap();
        assert!((m_se[(0, 1)] - se_b / 10.0).abs() < 1e-17);
        assert_eq!(m_se[(1, 1)], 0.0);
    }

    /// Twelve positions: the six classic ones and six 45° tilts in the coordinate planes.
    fn twelve_orientations() -> Vec<Orientation> {
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let mut v = Orientation::SIX.to_vec();
        for up in [
            [h, h, 0.0],
            [-h, -h, 0.0],
            [0.0, h, -h],
            [0.0, -h, h],
            [h, 0.0, h],
            [-h, 0.0, -h],
        ] {
            v.push(Orientation::Tilted { up });
        }
        v
    }

    #[test]
    fn least_squares_recovers_an_exact_full_model() {
        // Means generated exactly from a known K (scale and all six misalignments) and b.
        let g = 9.80665;
        let mut m = Matrix3::zeros();
        for (r, c, v) in [
            (0, 1, 1e-3),
            (0, 2, -5e-4),
            (1, 0, 2e-3),
            (1, 2, 7e-4),
            (2, 0, -1e-3),
            (2, 1, 3e-4),
        ] {
            m[(r, c)] = v;
        }
        let truth_c = Correction::from_parts(
            Sensor::Accel,
            [-0.0264, -0.0091, 0.0133],
            [5e-4, -1.2e-3, 3e-3],
            Some(&m),
        )
        .unwrap();
        let positions: Vec<AccelPosition> = twelve_orientations()
            .into_iter()
            .map(|o| {
                let f = truth_c.k() * o.specific_force(g) + truth_c.bias();
                exact(o, [f.x, f.y, f.z])
            })
            .collect();
        let cal = least_squares(&positions, g).unwrap();
        assert!((cal.fit.k() - truth_c.k()).norm() < 1e-14);
        assert_close(cal.fit.bias, [-0.0264, -0.0091, 0.0133], 1e-14, "bias");
        assert_eq!(cal.fit.residual_dof, 8);
        assert!((cal.fit.misalignment_mrad().unwrap()[(0, 1)] - 1.0).abs() < 1e-10);
    }

    #[test]
    fn calibrations_serialise_flat_and_round_trip() {
        // The fit's fields sit beside `gravity_m_s2` (no nested "fit" object).
        for cal in [
            six_position(&hand_positions(), 10.0).unwrap(),
            least_squares(&hand_positions(), 10.0).unwrap(),
        ] {
            let json: serde_json::Value = serde_json::to_value(&cal).unwrap();
            assert_eq!(json["gravity_m_s2"], 10.0);
            assert_eq!(json["bias"][1].as_f64(), Some(cal.fit.bias[1]));
            assert_eq!(json["correction"]["sensor"], "accel");
            assert!(json.get("fit").is_none());
            let back: AccelCalibration = serde_json::from_value(json).unwrap();
            assert_eq!(back, cal);
        }
    }

    #[test]
    fn triangular_form_separates_mounting_from_non_orthogonality() {
        // K = T·R with a known lower-triangular T and a small mounting rotation R.
        let mut t = Matrix3::identity();
        t[(0, 0)] = 1.0 + 1e-3;
        t[(1, 1)] = 1.0 - 2e-3;
        t[(2, 2)] = 1.0 + 5e-4;
        t[(1, 0)] = 8e-4;
        t[(2, 0)] = -6e-4;
        t[(2, 1)] = 1.1e-3;
        let r = Rotation3::from_euler_angles(2e-3, -1e-3, 3e-3);
        let k = t * r.matrix();
        let positions: Vec<AccelPosition> = Orientation::SIX
            .into_iter()
            .map(|o| {
                let f = k * o.specific_force(9.8) + Vector3::new(0.01, 0.02, -0.03);
                exact(o, [f.x, f.y, f.z])
            })
            .collect();
        let cal = least_squares(&positions, 9.8).unwrap();
        let tri = cal.triangular().unwrap();
        assert!((tri.t - t).norm() < 1e-13, "{}", tri.t);
        assert!((tri.mounting.matrix() - r.matrix()).norm() < 1e-13);
        assert_eq!(tri.t[(0, 1)], 0.0);
    }

    /// Paper Table 7 accelerometer biases, 500–3000 ppm scale factors, ~1 mrad misalignments.
    fn paper_like_errors(sigma: f64) -> TriadErrors {
        let mut m = Matrix3::zeros();
        for (r, c, v) in [
            (0, 1, 1e-3),
            (0, 2, -8e-4),
            (1, 0, 1.2e-3),
            (1, 2, 6e-4),
            (2, 0, -1e-3),
            (2, 1, 9e-4),
        ] {
            m[(r, c)] = v;
        }
        TriadErrors {
            bias: [-0.0264, -0.0091, 0.0133],
            scale: [5e-4, -1.5e-3, 3e-3],
            misalignment: m,
            white_noise_sigma: [sigma; 3],
            extra: Default::default(),
        }
    }

    fn run_positions(seed: u64, sigma: f64, n: usize, tilted: bool) -> Vec<AccelPosition> {
        let windows = if tilted {
            twelve_orientations()
                .into_iter()
                .map(|orientation| crate::sim::calibration::SimWindow {
                    orientation,
                    heading_rad: 0.4,
                    table_rate_rad_s: 0.0,
                })
                .collect()
        } else {
            six_position_windows(0.4)
        };
        let spec = CalibrationRunSpec {
            rate_hz: 100.0,
            window_samples: n,
            seed,
            gravity_m_s2: 9.80665,
            latitude_rad: Some(0.52),
            accel: paper_like_errors(sigma),
            gyro: TriadErrors::ideal(),
            windows,
        };
        let run = simulate_calibration_run(&spec);
        run.windows
            .iter()
            .map(|w| AccelPosition {
                orientation: w.orientation,
                stats: WindowStats::from_log(&run.log, Sensor::Accel, w.samples.clone()).unwrap(),
            })
            .collect()
    }

    #[test]
    fn six_position_recovery_from_simulated_runs() {
        // σ = 0.02 m/s² per sample, n = 6000 (60 s at 100 Hz). Predicted closed-form SEs:
        // SE(b) = σ/√(2n) = 1.83e-4 m/s² (0.019 mg), SE(s) = SE(b)/g = 18.6 ppm. The
        // misalignment does not bias the closed form (in the ±i positions t_j = 0, j ≠ i).
        let (sigma, n, g) = (0.02, 6000, 9.80665);
        let se_b = sigma / (2.0 * n as f64).sqrt();
        let se_s = se_b / g;
        let truth = paper_like_errors(sigma);
        let mut sum_z2 = 0.0;
        for seed in 0..8 {
            let cal = six_position(&run_positions(seed, sigma, n, false), g).unwrap();
            for i in 0..3 {
                // The reported SE matches the prediction (σ̂ from 6000 samples: ±2%).
                assert!((cal.fit.bias_se[i] / se_b - 1.0).abs() < 0.05);
                let zb = (cal.fit.bias[i] - truth.bias[i]) / se_b;
                let zs = (cal.fit.scale[i] - truth.scale[i]) / se_s;
                assert!(zb.abs() < 4.5, "seed {seed} axis {i}: bias z = {zb}");
                assert!(zs.abs() < 4.5, "seed {seed} axis {i}: scale z = {zs}");
                sum_z2 += zb * zb + zs * zs;
            }
        }
        // 48 standardised errors: their mean square is 1 ± 0.2 (χ²₄₈/48); allow 0.4–1.8.
        let ms = sum_z2 / 48.0;
        assert!((0.4..1.8).contains(&ms), "mean square z = {ms}");
    }

    #[test]
    fn least_squares_recovery_from_simulated_runs() {
        // Twelve positions (six classic + six 45° tilts), σ = 0.02 m/s², n = 3000. The design
        // is not orthogonal, so the prediction is the window-noise SE the fit reports,
        // A·diag(σ²/n)·Aᵀ, checked here against the orthogonal six-position values it must
        // beat: SE(b) < σ/√(6n), SE(K_ij) < σ/(g√(2n)).
        let (sigma, n, g) = (0.02, 3000, 9.80665);
        let truth = paper_like_errors(sigma);
        let k_true = crate::calibration::sensor_matrix(truth.scale, Some(&truth.misalignment));
        let mut sum_z2 = 0.0;
        let mut count = 0.0;
        for seed in 10..16 {
            let cal = least_squares(&run_positions(seed, sigma, n, true), g).unwrap();
            let k = cal.fit.k();
            let k_se = cal.fit.misalignment_se.unwrap()
                + Matrix3::from_diagonal(&Vector3::from(cal.fit.scale_se));
            for i in 0..3 {
                assert!(cal.fit.bias_se[i] < sigma / (6.0 * n as f64).sqrt());
                let zb = (cal.fit.bias[i] - truth.bias[i]) / cal.fit.bias_se[i];
                assert!(zb.abs() < 4.5, "seed {seed}: bias {i} z = {zb}");
                sum_z2 += zb * zb;
                count += 1.0;
                for j in 0..3 {
                    assert!(k_se[(i, j)] < 1.0001 * sigma / (g * (2.0 * n as f64).sqrt()));
                    let z = (k[(i, j)] - k_true[(i, j)]) / k_se[(i, j)];
                    assert!(z.abs() < 4.5, "seed {seed}: K[{i}][{j}] z = {z}");
                    sum_z2 += z * z;
                    count += 1.0;
                }
            }
            // Residual SEs exist (8 dof) and agree with the window-noise ones within the
            // χ² scatter of 8 dof (s/σ within 0.3–1.7 here).
            let res = cal.fit.residual_se.as_ref().unwrap();
            for i in 0..3 {
                let ratio = res.bias[i] / cal.fit.bias_se[i];
                assert!(
                    (0.3..1.7).contains(&ratio),
                    "seed {seed}: residual/noise SE {ratio}"
                );
            }
        }
        let ms = sum_z2 / count;
        assert!((0.5..1.6).contains(&ms), "mean square z = {ms}");
    }

    #[test]
    fn six_position_input_errors() {
        let g = 10.0;
        // Missing: drop "z down".
        let mut p = hand_positions();
        p.pop();
        assert_eq!(
            six_position(&p, g),
            Err(CalibrationError::MissingOrientation {
                orientation: Orientation::Down(Z)
            })
        );
        // Duplicated: "x up" twice.
        let mut p = hand_positions();
        p[5] = p[0];
        assert_eq!(
            six_position(&p, g),
            Err(CalibrationError::DuplicatedOrientation {
                orientation: Orientation::Up(X),
                first: 0,
                second: 5
            })
        );
        // Tilted positions are not part of the six-position test.
        let mut p = hand_positions();
        p[2].orientation = Orientation::Tilted {
            up: [0.0, 1.0, 0.0],
        };
        assert!(matches!(
            six_position(&p, g),
            Err(CalibrationError::NotAxisAligned { window: 2, .. })
        ));
        // Up and down swapped on y: the means contradict the labels.
        let mut p = hand_positions();
        p[2].orientation = Orientation::Down(Y);
        p[3].orientation = Orientation::Up(Y);
        assert!(matches!(
            six_position(&p, g),
            Err(CalibrationError::WrongOrientationSign {
                window: 2,
                axis: Y,
                ..
            })
        ));
        // Too few samples, non-finite means, bad gravity.
        let mut p = hand_positions();
        p[1].stats.samples = 1;
        assert_eq!(
            six_position(&p, g),
            Err(CalibrationError::TooFewSamples {
                window: 1,
                samples: 1,
                min: 2
            })
        );
        let mut p = hand_positions();
        p[4].stats.mean[0] = f64::NAN;
        assert!(matches!(
            six_position(&p, g),
            Err(CalibrationError::InvalidWindow { window: 4, .. })
        ));
        assert!(matches!(
            six_position(&hand_positions(), 0.0),
            Err(CalibrationError::InvalidParameter { .. })
        ));
    }

    #[test]
    fn least_squares_input_errors() {
        let g = 10.0;
        // Four positions that do not span −g on z (no "z down").
        let p: Vec<AccelPosition> = hand_positions().into_iter().take(5).collect();
        assert!(matches!(
            least_squares(&p, g),
            Err(CalibrationError::AxisNotSpanned { axis: Z, .. })
        ));
        // Fewer than four windows.
        assert_eq!(
            least_squares(&hand_positions()[..3], g),
            Err(CalibrationError::TooFewWindows { windows: 3, min: 4 })
        );
        // Duplicates, also between an axis label and the same tilted vector.
        let mut p = hand_positions();
        p.push(exact(
            Orientation::Tilted {
                up: [1.0, 0.0, 0.0],
            },
            [10.2, -0.2, 0.05],
        ));
        assert!(matches!(
            least_squares(&p, g),
            Err(CalibrationError::DuplicatedOrientation {
                first: 0,
                second: 6,
                ..
            })
        ));
        // Rank-deficient but spanning: eight up-vectors on the small circle u·n = 0.1,
        // n = (1, 1, 1)/√3 (an affine plane, so [tᵀ 1] has rank 3); each axis still reaches
        // beyond ±g/2 (0.058 ± 0.81).
        let n = Vector3::new(1.0, 1.0, 1.0).normalize();
        let e1 = Vector3::new(1.0, -1.0, 0.0).normalize();
        let e2 = n.cross(&e1);
        let c: f64 = 0.1;
        let radius = (1.0 - c * c).sqrt();
        let p: Vec<AccelPosition> = (0..8)
            .map(|k| {
                let a = k as f64 * std::f64::consts::FRAC_PI_4;
                let u = c * n + radius * (a.cos() * e1 + a.sin() * e2);
                exact(
                    Orientation::Tilted {
                        up: [u.x, u.y, u.z],
                    },
                    [g * u.x, g * u.y, g * u.z],
                )
            })
            .collect();
        assert!(matches!(
            least_squares(&p, g),
            Err(CalibrationError::RankDeficient {
                rank: 3,
                parameters: 4
            })
        ));
        // A tilted vector that is not a unit vector.
        let mut p = hand_positions();
        p.push(exact(
            Orientation::Tilted {
                up: [1.0, 1.0, 0.0],
            },
            [7.0, 7.0, 0.0],
        ));
        assert!(matches!(
            least_squares(&p, g),
            Err(CalibrationError::InvalidOrientation { window: 6, .. })
        ));
        // A mislabelled position.
        let mut p = hand_positions();
        p[4].orientation = Orientation::Down(Z);
        p[5].orientation = Orientation::Up(Z);
        assert!(matches!(
            least_squares(&p, g),
            Err(CalibrationError::WrongOrientationSign {
                window: 4,
                axis: Z,
                ..
            })
        ));
    }
}
