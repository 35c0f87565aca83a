//! Simulated calibration runs: a six-position (or more-position) static test and a
//! rate-table test of one IMU with known deterministic errors, so the calibration stage can
//! run, and be tested, with no data.
//!
//! A run is one [`ImuLog`] (gyro x, y, z then accel x, y, z, uniform timebase from t = 0) in
//! which the windows follow each other without gaps; [`SimulatedRun::windows`] marks each
//! window by its sample range, so a real recording (one file, windows marked by ranges) and a
//! simulated one are summarised the same way, with
//! [`crate::calibration::WindowStats::from_log`].
//!
//! Each sensor triad outputs m = K·t + b + noise, K = I + diag(scale) + M (see
//! [`crate::calibration`]), where the true input t is, per sample:
//!
//! * accelerometers: g·up, the specific force at rest (the table spins about the vertical
//!   through the sensor, so no centripetal term);
//! * gyroscopes: the table rate r about the vertical body axis k (r·e_k, zero for static
//!   windows) plus, when `latitude_rad` is given, the Earth rate C_n^b(t)·ω_ie^n with
//!   C_b^n(t) = C_b^n(0)·Rot(e_k, r·t), C_b^n(0) = [`Orientation::body_to_ned`] at the window's
//!   heading, and t = 0 at the window's first sample (so the horizontal Earth rate rotates in
//!   the body frame and averages out over whole turns).
//!
//! The noise of each channel is white noise of standard deviation `white_noise_sigma` plus
//! the `extra` processes (per-sample parameters at the run's rate), one continuous path over
//! the whole run (a random walk does not restart between windows), from stream
//! [`channel_stream`] (200–205) of `seed`; channels are simulated in parallel with identical
//! results for any thread count.

use std::ops::Range;

use nalgebra::{Matrix3, Rotation3, Vector3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::simulate_model;
use crate::calibration::Orientation;
use crate::calibration::gyroscope::earth_rate_ned;
use crate::imu_log::{Axis, Channel, ChannelId, ImuLog, Sensor, Timebase};
use crate::stochastic::process::Process;

/// The deterministic and stochastic errors of one sensor triad (SI: rad/s or m/s²).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TriadErrors {
    /// b (SI).
    pub bias: [f64; 3],
    /// Scale-factor errors s (K_ii = 1 + s_i) [-].
    pub scale: [f64; 3],
    /// Misalignment M: off-diagonal entries [-, ≈ rad]; the diagonal must be zero.
    pub misalignment: Matrix3<f64>,
    /// Per-sample white-noise standard deviation per axis (SI).
    pub white_noise_sigma: [f64; 3],
    /// Further error processes per axis (per-sample parameters), added to the white noise.
    pub extra: [Vec<Process>; 3],
}

impl TriadErrors {
    /// A perfect triad: K = I, b = 0, no noise.
    pub fn ideal() -> TriadErrors {
        TriadErrors {
            bias: [0.0; 3],
            scale: [0.0; 3],
            misalignment: Matrix3::zeros(),
            white_noise_sigma: [0.0; 3],
            extra: Default::default(),
        }
    }

    /// K = I + diag(scale) + M.
    pub fn k(&self) -> Matrix3<f64> {
        crate::calibration::sensor_matrix(self.scale, Some(&self.misalignment))
    }
}

impl TriadErrors {
    /// Distort the ideal signals of `sensor` in `log` by this triad's deterministic errors,
    /// x ↦ K·x + b (noise is not added): what a unit with these errors would have measured.
    /// Sensors with fewer than three channels in the log are left alone.
    pub fn distort(&self, sensor: Sensor, log: &mut ImuLog) {
        let idx: Vec<usize> = Axis::ALL
            .iter()
            .filter_map(|&axis| {
                log.channels
                    .iter()
                    .position(|c| c.id == ChannelId { sensor, axis })
            })
            .collect();
        let [ix, iy, iz] = idx[..] else { return };
        let k = self.k();
        let b = Vector3::from(self.bias);
        for t in 0..log.len() {
            let x = Vector3::new(
                log.channels[ix].values[t],
                log.channels[iy].values[t],
                log.channels[iz].values[t],
            );
            let y = k * x + b;
            log.channels[ix].values[t] = y.x;
            log.channels[iy].values[t] = y.y;
            log.channels[iz].values[t] = y.z;
        }
    }
}

/// One window of a run to simulate.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimWindow {
    pub orientation: Orientation,
    /// Heading [rad] of the attitude [`Orientation::body_to_ned`] at the window's start
    /// (matters only for the Earth rate).
    pub heading_rad: f64,
    /// Table rate about the positive vertical body axis [rad/s]; 0 for a static window.
    /// Non-zero rates need an axis-up or axis-down orientation.
    pub table_rate_rad_s: f64,
}

/// A calibration run to simulate.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CalibrationRunSpec {
    /// Sampling rate [Hz].
    pub rate_hz: f64,
    /// Samples per window.
    pub window_samples: usize,
    pub seed: u64,
    /// Local gravity [m/s²].
    pub gravity_m_s2: f64,
    /// Latitude [rad] for the Earth rate on the gyros, or `None` for no Earth rate.
    pub latitude_rad: Option<f64>,
    pub accel: TriadErrors,
    pub gyro: TriadErrors,
    pub windows: Vec<SimWindow>,
}

/// One window of a simulated run, as the calibration functions take it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunWindow {
    pub orientation: Orientation,
    pub heading_rad: f64,
    pub table_rate_rad_s: f64,
    /// Its samples in [`SimulatedRun::log`].
    pub samples: Range<usize>,
}

/// A simulated run: one log, windows marked by sample ranges.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimulatedRun {
    pub log: ImuLog,
    pub windows: Vec<RunWindow>,
}

/// The random stream of a channel in calibration runs: gyro x, y, z → 200, 201, 202; accel
/// x, y, z → 203, 204, 205 (clear of the static logs' 0–5).
pub fn channel_stream(id: ChannelId) -> u64 {
    let sensor = match id.sensor {
        Sensor::Gyro => 0,
        Sensor::Accel => 1,
    };
    200 + 3 * sensor + id.axis.index() as u64
}

/// The six static positions of [`Orientation::SIX`] at one heading.
pub fn six_position_windows(heading_rad: f64) -> Vec<SimWindow> {
    Orientation::SIX
        .into_iter()
        .map(|orientation| SimWindow {
            orientation,
            heading_rad,
            table_rate_rad_s: 0.0,
        })
        .collect()
}

/// A rate-table test: +rate and −rate about each axis, the axis pointing up, heading 0.
pub fn rate_table_windows(rate_rad_s: f64) -> Vec<SimWindow> {
    Axis::ALL
        .into_iter()
        .flat_map(|axis| {
            [rate_rad_s, -rate_rad_s].map(|table_rate_rad_s| SimWindow {
                orientation: Orientation::Up(axis),
                heading_rad: 0.0,
                table_rate_rad_s,
            })
        })
        .collect()
}

/// Simulates a calibration run (see the module docs).
///
/// # Panics
/// If `rate_hz` or `gravity_m_s2` is not positive and finite, `window_samples` is 0, a
/// latitude is outside ±π/2, a misalignment diagonal is non-zero, or a rotating window is not
/// axis-aligned.
pub fn simulate_calibration_run(spec: &CalibrationRunSpec) -> SimulatedRun {
    assert!(
        spec.rate_hz.is_finite() && spec.rate_hz > 0.0,
        "rate_hz must be positive and finite, got {}",
        spec.rate_hz
    );
    assert!(
        spec.gravity_m_s2.is_finite() && spec.gravity_m_s2 > 0.0,
        "gravity_m_s2 must be positive and finite, got {}",
        spec.gravity_m_s2
    );
    assert!(spec.window_samples > 0, "window_samples must be > 0");
    if let Some(phi) = spec.latitude_rad {
        assert!(
            phi.is_finite() && phi.abs() <= std::f64::consts::FRAC_PI_2,
            "latitude_rad must be within ±π/2, got {phi}"
        );
    }
    for (name, errors) in [("accel", &spec.accel), ("gyro", &spec.gyro)] {
        assert!(
            (0..3).all(|i| errors.misalignment[(i, i)] == 0.0),
            "{name} misalignment must have a zero diagonal"
        );
    }
    let dt_s = 1.0 / spec.rate_hz;
    let n_w = spec.window_samples;
    let total = n_w * spec.windows.len();
    let earth_n = spec.latitude_rad.map(earth_rate_ned);

    // True inputs of every sample, per sensor.
    let mut gyro_truth = Vec::with_capacity(total);
    let mut accel_truth = Vec::with_capacity(total);
    let mut windows = Vec::with_capacity(spec.windows.len());
    for (w, window) in spec.windows.iter().enumerate() {
        let spin = if window.table_rate_rad_s != 0.0 {
            let (axis, _) = window.orientation.vertical_axis().unwrap_or_else(|| {
                panic!("window {w}: a rotating window needs an axis-up or axis-down orientation")
            });
            Some(axis)
        } else {
            None
        };
        let c0 = window.orientation.body_to_ned(window.heading_rad);
        let f = window.orientation.specific_force(spec.gravity_m_s2);
        for s in 0..n_w {
            let mut omega = Vector3::zeros();
            let mut attitude = c0;
            if let Some(axis) = spin {
                omega[axis.index()] = window.table_rate_rad_s;
                let angle = window.table_rate_rad_s * s as f64 * dt_s;
                attitude =
                    c0 * Rotation3::from_axis_angle(&crate::calibration::unit_axis(axis), angle);
            }
            if let Some(earth) = earth_n {
                omega += attitude.inverse() * earth;
            }
            gyro_truth.push(omega);
            accel_truth.push(f);
        }
        windows.push(RunWindow {
            orientation: window.orientation,
            heading_rad: window.heading_rad,
            table_rate_rad_s: window.table_rate_rad_s,
            samples: w * n_w..(w + 1) * n_w,
        });
    }

    let jobs: Vec<(ChannelId, &TriadErrors, &[Vector3<f64>])> = [Sensor::Gyro, Sensor::Accel]
        .into_iter()
        .flat_map(|sensor| {
            let (errors, truth) = match sensor {
                Sensor::Gyro => (&spec.gyro, gyro_truth.as_slice()),
                Sensor::Accel => (&spec.accel, accel_truth.as_slice()),
            };
            Axis::ALL.map(|axis| (ChannelId { sensor, axis }, errors, truth))
        })
        .collect();
    let channels = jobs
        .par_iter()
        .map(|&(id, errors, truth)| {
            let i = id.axis.index();
            let mut model = Vec::with_capacity(1 + errors.extra[i].len());
            let sigma = errors.white_noise_sigma[i];
            if sigma != 0.0 {
                model.push(Process::WhiteNoise {
                    sigma2: sigma * sigma,
                });
            }
            model.extend_from_slice(&errors.extra[i]);
            let mut values = simulate_model(&model, total, spec.seed, channel_stream(id));
            let row = errors.k().row(i).transpose();
            for (v, t) in values.iter_mut().zip(truth) {
                *v += row.dot(t) + errors.bias[i];
            }
            Channel { id, values }
        })
        .collect();
    SimulatedRun {
        log: ImuLog {
            time: Timebase::Uniform { t0_s: 0.0, dt_s },
            dt_s,
            channels,
        },
        windows,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calibration::WindowStats;
    use crate::calibration::gyroscope::{EARTH_RATE_RAD_S, earth_rate_body};

    fn noisy(sigma: f64) -> TriadErrors {
        let mut m = Matrix3::zeros();
        m[(0, 1)] = 1e-3;
        m[(2, 0)] = -2e-3;
        TriadErrors {
            bias: [0.01, -0.02, 0.03],
            scale: [1e-3, 0.0, -2e-3],
            misalignment: m,
            white_noise_sigma: [sigma; 3],
            extra: [
                vec![Process::RandomWalk { gamma2: 1e-12 }],
                Vec::new(),
                Vec::new(),
            ],
        }
    }

    fn spec(sigma: f64, windows: Vec<SimWindow>) -> CalibrationRunSpec {
        CalibrationRunSpec {
            rate_hz: 100.0,
            window_samples: 400,
            seed: 7,
            gravity_m_s2: 9.8,
            latitude_rad: Some(0.7),
            accel: noisy(sigma),
            gyro: noisy(sigma),
            windows,
        }
    }

    #[test]
    fn noiseless_windows_are_k_times_truth_plus_bias() {
        let mut windows = six_position_windows(0.3);
        windows.extend(rate_table_windows(std::f64::consts::PI));
        let run = simulate_calibration_run(&spec(0.0, windows.clone()));
        let errors = noisy(0.0);
        assert_eq!(run.log.len(), 400 * 12);
        assert_eq!(run.windows[3].samples, 1200..1600);
        assert_eq!(run.log.channels[3].id.to_string(), "accel_x");
        for (w, rw) in run.windows.iter().enumerate() {
            let accel = WindowStats::from_log(&run.log, Sensor::Accel, rw.samples.clone()).unwrap();
            let f = errors.k() * rw.orientation.specific_force(9.8) + Vector3::from(errors.bias);
            for i in 0..3 {
                // The RW of accel x is tiny (γ = 1e-6 per sample; std of a window mean ≲ γ√N ≈ 7e-5) but present.
                assert!((accel.mean[i] - f[i]).abs() < 1e-3, "window {w} accel {i}");
            }
            let gyro = WindowStats::from_log(&run.log, Sensor::Gyro, rw.samples.clone()).unwrap();
            // Static windows see the full Earth rate; rotating ones (π rad/s, 4 s = 2 turns)
            // the table rate plus the vertical Earth rate, the horizontal part averaging out.
            let expected = if rw.table_rate_rad_s == 0.0 {
                earth_rate_body(0.7, &rw.orientation.body_to_ned(0.3))
            } else {
                let (axis, sign) = rw.orientation.vertical_axis().unwrap();
                let mut t = Vector3::zeros();
                t[axis.index()] = rw.table_rate_rad_s + sign * EARTH_RATE_RAD_S * 0.7f64.sin();
                t
            };
            let m = errors.k() * expected + Vector3::from(errors.bias);
            for i in 0..3 {
                assert!((gyro.mean[i] - m[i]).abs() < 1e-3, "window {w} gyro {i}");
                if i != 0 {
                    // No noise at all on y and z: exact up to rounding.
                    assert!((gyro.mean[i] - m[i]).abs() < 1e-12, "window {w} gyro {i}");
                }
            }
        }
    }

    #[test]
    fn reproducible_and_thread_independent() {
        let s = spec(0.01, six_position_windows(0.0));
        let run = |threads| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| simulate_calibration_run(&s))
        };
        let one = run(1);
        assert_eq!(one, run(3));
        let streams: Vec<u64> = one
            .log
            .channels
            .iter()
            .map(|c| channel_stream(c.id))
            .collect();
        assert_eq!(streams, [200, 201, 202, 203, 204, 205]);
        let mut other = s.clone();
        other.seed = 8;
        assert_ne!(simulate_calibration_run(&other).log, one.log);
    }

    #[test]
    #[should_panic(expected = "axis-up or axis-down")]
    fn rotating_tilted_windows_are_rejected() {
        let windows = vec![SimWindow {
            orientation: Orientation::Tilted {
                up: [0.6, 0.8, 0.0],
            },
            heading_rad: 0.0,
            table_rate_rad_s: 1.0,
        }];
        simulate_calibration_run(&spec(0.0, windows));
    }
}
