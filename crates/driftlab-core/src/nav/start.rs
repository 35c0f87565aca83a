//! Start procedures of a drive, and the initial covariance each one implies.
//!
//! * **Perturbed truth** ([`perturbed_truth`]), for simulated drives: the true initial state
//!   with position, velocity and Euler-angle errors drawn from stated σ, no bias removal, so
//!   the sensor errors under study stay in the data and the filter's P0 (the same σ, and the
//!   sensor states' σ from the model) describes the start exactly.
//! * **Levelling at rest** ([`level_roll_pitch`]): roll = atan2(−f̄_y, −f̄_z),
//!   pitch = atan2(f̄_x, √(f̄_y² + f̄_z²)) from the mean specific force f̄ [m/s², body FRD],
//!   the yaw given (e.g. from the GNSS course). Levelling maps an accelerometer error δf
//!   (bias, scale factor × f) into a tilt, so the initial attitude error and the
//!   accelerometer states are correlated: [`levelling_tilt_jacobian`] gives the exact
//!   linearisation φ = L δf for the filter's phi-angle convention (Ĉ_b^n = (I − φ×) C_b^n,
//!   as in [`crate::nav::ekf`]) and [`levelling_coupling`] turns it into the
//!   [`InitialCoupling`] of the filter's P0.
//!
//! **Derivation of L.** With ψ the n-frame rotation from the true to the levelled attitude,
//! Ĉ = (I + ψ×) C, so φ = −ψ; for ZYX Euler errors (δr, δp, δy), ψ = M (δr, δp, δy) with
//! M = [R_z(y)R_y(p) x̂, R_z(y) ŷ, ẑ] (the roll, pitch and yaw axes in NED). The yaw is held,
//! δy = 0, and (δr, δp) = J δf with the derivatives of the two atan2 (at f̄):
//! ∂r/∂f = (0, f_z, −f_y)/(f_y² + f_z²), ∂p/∂f = (h², −f_x f_y, −f_x f_z)/(h |f|²),
//! h = √(f_y² + f_z²). Hence L = −M[:, 0..2] J. Its horizontal rows are the familiar
//! φ_N = (C δf)_E / g, φ_E = −(C δf)_N / g (the levelled attitude puts the measured specific
//! force on the vertical, Ĉ f̃ ∥ ẑ); φ_D = sin p · δr is what holding the Euler yaw adds on
//! a pitched vehicle. Both are tested against finite differences of the levelling formula.
//!
//! **P0 after levelling.** φ = L Σ_i k_i x_i + ε over the accelerometer states x_i
//! (k_i = 1 for bias-type states, f̄ of the axis for a scale factor), ε the levelling noise
//! (white noise averaged over the rest, carried by the stated attitude σ). With the sensor
//! states independent at the start, P_φx_i = L_{:,axis} k_i P_ii and
//! P_φφ += Σ_i L_{:,axis} k_i² P_ii L_{:,axis}ᵀ — exactly the covariance of that linear
//! relation, so P0 stays positive semi-definite. (The GM states move during the rest; the
//! relation holds for their values averaged over it, taken as their values at the start.)

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::imu_log::Sensor;
use crate::nav::earth::offset_to_geodetic;
use crate::nav::ekf::{InitialCoupling, Initialisation};
use crate::nav::error_model::{ATT, ErrorModel, Feed};
use crate::nav::mechanization::NavState;

/// The stated σ of a start.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StartSd {
    /// Position north, east, down [m].
    pub pos_ned_m: [f64; 3],
    /// Velocity north, east, down [m/s].
    pub vel_ned_m_s: [f64; 3],
    /// Roll, pitch, yaw [rad].
    pub att_rpy_rad: [f64; 3],
}

/// The truth `truth` with errors drawn from `sd` (position NED, velocity NED, then roll,
/// pitch, yaw, each σ·N(0, 1) from `rng`, in that order), as an [`Initialisation`] whose σ
/// are `sd`, without sensor estimates (no bias removal) and without coupling.
pub fn perturbed_truth(truth: &NavState, sd: &StartSd, rng: &mut impl Rng) -> Initialisation {
    let mut normal = || -> f64 { StandardNormal.sample(rng) };
    let dr = Vector3::from(sd.pos_ned_m.map(|s| s * normal()));
    let dv = Vector3::from(sd.vel_ned_m_s.map(|s| s * normal()));
    let [r, p, y] = sd.att_rpy_rad.map(|s| s * normal());
    let [r0, p0, y0] = truth.euler_rad();
    Initialisation {
        state: NavState::from_euler(
            offset_to_geodetic(&truth.pos, &dr),
            truth.vel_ned_m_s + dv,
            [r0 + r, p0 + p, y0 + y],
        ),
        pos_sd_ned_m: sd.pos_ned_m,
        vel_sd_ned_m_s: sd.vel_ned_m_s,
        att_sd_rpy_rad: sd.att_rpy_rad,
        sensor_estimates: None,
        coupling: None,
    }
}

/// Roll and pitch [rad] levelled from the mean specific force `f_b` [m/s², body FRD] at rest.
pub fn level_roll_pitch(f_b: &Vector3<f64>) -> [f64; 2] {
    [(-f_b.y).atan2(-f_b.z), f_b.x.atan2(f_b.y.hypot(f_b.z))]
}

/// L = ∂φ/∂f̃ [rad per m/s²]: the phi-angle error of the attitude levelled from a specific
/// force with error δf (body FRD), the yaw `yaw_rad` held (see the module documentation).
pub fn levelling_tilt_jacobian(f_b: &Vector3<f64>, yaw_rad: f64) -> Matrix3<f64> {
    let [_, pitch] = level_roll_pitch(f_b);
    let (fx, fy, fz) = (f_b.x, f_b.y, f_b.z);
    let h2 = fy * fy + fz * fz;
    let h = h2.sqrt();
    let f2 = h2 + fx * fx;
    let d_roll = Vector3::new(0.0, fz, -fy) / h2;
    let d_pitch = Vector3::new(h2, -fx * fy, -fx * fz) / (h * f2);
    let (sp, cp) = pitch.sin_cos();
    let (sy, cy) = yaw_rad.sin_cos();
    let roll_axis = Vector3::new(cy * cp, sy * cp, -sp);
    let pitch_axis = Vector3::new(-sy, cy, 0.0);
    -(roll_axis * d_roll.transpose() + pitch_axis * d_pitch.transpose())
}

/// The P0 coupling of levelling at rest for the filter layout `model`: φ = L δf with
/// L = [`levelling_tilt_jacobian`] at the levelling's mean specific force `f_b` [m/s²] and
/// the held yaw of `att`, δf of axis a = Σ k_i x_i over that accelerometer's states (k = 1
/// for bias-type states, f_b[a] for a scale factor, 0 for a ramp slope).
pub fn levelling_coupling(
    model: &ErrorModel,
    att: &UnitQuaternion<f64>,
    f_b: &Vector3<f64>,
) -> InitialCoupling {
    let yaw = crate::nav::attitude::euler_from_quat(att)[2];
    let l = levelling_tilt_jacobian(f_b, yaw);
    let nav_per_sensor_state = model
        .states()
        .iter()
        .map(|st| {
            let id = st.channel_id();
            let axis = id.axis.index();
            let k = match (id.sensor, st.feed()) {
                (Sensor::Accel, Feed::Bias) => 1.0,
                (Sensor::Accel, Feed::Scale) => f_b[axis],
                _ => 0.0,
            };
            let mut g = [0.0; 9];
            for r in 0..3 {
                g[ATT + r] = l[(r, axis)] * k;
            }
            g
        })
        .collect();
    InitialCoupling {
        nav_per_sensor_state,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nav::attitude::{quat_from_euler, rotvec_from_quat};
    use crate::nav::earth::Geodetic;
    use crate::nav::ekf::{Ekf, EkfConfig};
    use crate::nav::error_model::LayoutOptions;
    use crate::sim::rng;
    use crate::stochastic::process::Process;

    /// The true specific force at rest for attitude `q` (gravity g down in NED).
    fn specific_force(q: &UnitQuaternion<f64>, g: f64) -> Vector3<f64> {
        q.inverse() * Vector3::new(0.0, 0.0, -g)
    }

    /// φ of the attitude levelled from f_b + δf against the truth `q`: rotvec(C Ĉᵀ), since
    /// Ĉ = (I − φ×) C.
    fn levelled_phi(
        q: &UnitQuaternion<f64>,
        f_b: &Vector3<f64>,
        df: &Vector3<f64>,
    ) -> Vector3<f64> {
        let yaw = crate::nav::attitude::euler_from_quat(q)[2];
        let [r, p] = level_roll_pitch(&(f_b + df));
        let q_hat = quat_from_euler(r, p, yaw);
        rotvec_from_quat(&(q * q_hat.inverse()))
    }

    #[test]
    fn levelling_recovers_the_attitude_and_its_jacobian_matches_finite_differences() {
        let g = 9.79;
        for (roll, pitch, yaw) in [(0.0, 0.0, 0.0), (0.05, -0.03, 1.2), (-0.3, 0.25, -2.5)] {
            let q = quat_from_euler(roll, pitch, yaw);
            let f = specific_force(&q, g);
            let [r, p] = level_roll_pitch(&f);
            assert!((r - roll).abs() < 1e-12 && (p - pitch).abs() < 1e-12);
            let l = levelling_tilt_jacobian(&f, yaw);
            let eps = 1e-6;
            for axis in 0..3 {
                let mut df = Vector3::zeros();
                df[axis] = eps;
                let fd = (levelled_phi(&q, &f, &df) - levelled_phi(&q, &f, &-df)) / (2.0 * eps);
                for row in 0..3 {
                    assert!(
                        (fd[row] - l[(row, axis)]).abs() < 1e-8,
                        "rpy ({roll}, {pitch}, {yaw}), ∂φ_{row}/∂f_{axis}: {} vs {}",
                        fd[row],
                        l[(row, axis)]
                    );
                }
            }
            // Horizontal rows: φ_N = (C δf)_E/g, φ_E = −(C δf)_N/g.
            let c = q.to_rotation_matrix().into_inner();
            for axis in 0..3 {
                let cb = c.column(axis);
                assert!((l[(0, axis)] - cb[1] / g).abs() < 1e-12);
                assert!((l[(1, axis)] + cb[0] / g).abs() < 1e-12);
            }
            // Level: φ ≈ (b_y, −b_x, 0)/g with yaw 0, the "φ ≈ −b/g" of roll/pitch.
            if roll == 0.0 && pitch == 0.0 {
                let expected = Matrix3::new(0.0, 1.0 / g, 0.0, -1.0 / g, 0.0, 0.0, 0.0, 0.0, 0.0);
                assert!((l - expected).abs().max() < 1e-15);
            }
        }
    }

    fn model() -> ErrorModel {
        let dt = 0.01;
        let gm = |sd: f64| Process::gauss_markov(0.01, sd * sd, dt);
        let channel = |c: usize| {
            if c < 3 {
                vec![Process::WhiteNoise { sigma2: 1e-6 }, gm(1e-5)]
            } else {
                vec![Process::WhiteNoise { sigma2: 1e-4 }, gm(3e-3)]
            }
        };
        let models = std::array::from_fn(channel);
        ErrorModel::new(&models, dt, &LayoutOptions::with_turn_on_bias(1e-4, 0.02)).unwrap()
    }

    #[test]
    fn p0_carries_the_levelling_correlation() {
        let model = model();
        let truth = NavState::from_euler(
            Geodetic::from_degrees(30.0, 114.0, 20.0),
            Vector3::zeros(),
            [0.02, -0.04, 0.7],
        );
        let f = specific_force(&truth.att, 9.79);
        let coupling = levelling_coupling(&model, &truth.att, &f);
        let sd = StartSd {
            pos_ned_m: [1.0; 3],
            vel_ned_m_s: [0.05; 3],
            att_rpy_rad: [1e-4, 1e-4, 0.01],
        };
        let plain = perturbed_truth(&truth, &sd, &mut rng::stream(1, 0));
        let coupled = Initialisation {
            coupling: Some(coupling.clone()),
            ..plain.clone()
        };
        let p_plain = Ekf::new(&model, &EkfConfig::default(), &plain, 0.0)
            .unwrap()
            .covariance();
        let p = Ekf::new(&model, &EkfConfig::default(), &coupled, 0.0)
            .unwrap()
            .covariance();
        // Monte Carlo of the relation itself: x ~ N(0, P_xx), φ = L δf(x): the sample
        // covariances of (φ, x) converge to P0's blocks.
        let n9 = 9;
        let m = model.n_sensor_states();
        let sds: Vec<f64> = model.states().iter().map(|s| s.initial_sd).collect();
        let mut rng = rng::stream(2, 0);
        let draws = 20_000;
        let mut cov_phi_x = nalgebra::DMatrix::<f64>::zeros(3, m);
        let mut cov_phi = Matrix3::<f64>::zeros();
        for _ in 0..draws {
            let x: Vec<f64> = sds
                .iter()
                .map(|s| {
                    let z: f64 = StandardNormal.sample(&mut rng);
                    s * z
                })
                .collect();
            let mut df = Vector3::zeros();
            for (st, xi) in model.states().iter().zip(&x) {
                let id = st.channel_id();
                if id.sensor == Sensor::Accel && st.feed() == Feed::Bias {
                    df[id.axis.index()] += xi;
                }
            }
            let phi = levelled_phi(&truth.att, &f, &df);
            cov_phi += phi * phi.transpose();
            for (i, xi) in x.iter().enumerate() {
                for r in 0..3 {
                    cov_phi_x[(r, i)] += phi[r] * xi;
                }
            }
        }
        cov_phi /= draws as f64;
        cov_phi_x /= draws as f64;
        for i in 0..m {
            for r in 0..3 {
                let (mc, p0) = (cov_phi_x[(r, i)], p[(ATT + r, n9 + i)]);
                // Sample covariance error ≈ σ_φ σ_x/√draws.
                let tol = 4.0 * (cov_phi[(r, r)] * sds[i] * sds[i] / draws as f64).sqrt() + 1e-18;
                assert!(
                    (mc - p0).abs() < tol,
                    "φ_{r}, state {i}: MC {mc} vs P0 {p0}"
                );
            }
        }
        for r in 0..3 {
            for c in 0..3 {
                let added = p[(ATT + r, ATT + c)] - p_plain[(ATT + r, ATT + c)];
                let tol = 4.0 * (cov_phi[(r, r)] * cov_phi[(c, c)] / draws as f64).sqrt();
                assert!((cov_phi[(r, c)] - added).abs() < tol, "φφ {r}{c}");
            }
        }
        // Gyro states are not coupled; the accelerometer turn-on bias is, ≈ 0.02/9.79 rad.
        let gyro_states: Vec<usize> = (0..m)
            .filter(|&i| model.states()[i].channel_id().sensor == Sensor::Gyro)
            .collect();
        assert!(
            gyro_states
                .iter()
                .all(|&i| (0..9).all(|r| p[(r, n9 + i)] == 0.0))
        );
        // Positive semi-definite.
        let eig = nalgebra::SymmetricEigen::new(p.clone()).eigenvalues;
        assert!(eig.min() > -1e-12 * eig.max(), "{}", eig.min());
        // Unused, P0 is the diagonal one: the coupling only adds.
        assert!((0..9).all(|r| (0..m).all(|i| p_plain[(r, n9 + i)] == 0.0)));
        // A coupling of the wrong size is refused.
        let wrong = Initialisation {
            coupling: Some(InitialCoupling {
                nav_per_sensor_state: vec![[0.0; 9]; m + 1],
            }),
            ..plain
        };
        assert!(Ekf::new(&model, &EkfConfig::default(), &wrong, 0.0).is_err());
    }
}
