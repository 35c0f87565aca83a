//! Land-vehicle constraints as filter measurements, and the standstill detector they need.
//!
//! * **Non-holonomic constraint (NHC)**: a wheeled vehicle does not slide sideways nor leave
//!   the road, so at a point of its rear axle the velocity has no lateral and no vertical
//!   component in the vehicle frame. The vehicle frame is the body frame rotated by the
//!   mounting `vehicle_rpy_rad` (ZYX Euler angles: the vehicle axes in body coordinates are the
//!   columns of C_v^b = R(roll, pitch, yaw), so v^v = C_b^v v^b with C_b^v = (C_v^b)ᵀ). The
//!   point sits at lever arm ℓ^b from the IMU. With the compensated body rate ω̂ (mean over the
//!   interval since the previous constraint update):
//!   h(x̂) = [0 1 0; 0 0 1] C_b^v (Ĉ_n^b v̂^n + ω̂ × ℓ^b), measured value 0.
//!   The Earth and transport rates in ω_nb^b are neglected (< 1e-4 rad/s: under 0.1 mm/s at a
//!   1 m lever arm).
//! * **Zero-velocity update (ZUPT)**: while standing still h(x̂) = v̂^n, measured 0.
//! * **Zero-angular-rate update (ZARU)**: while standing still the compensated gyro rate is
//!   the Earth rate, h(x̂) = ω̂ − Ĉ_n^b ω_ie^n, measured 0; it observes the gyro residual errors
//!   (the heading error only through the tiny Earth-rate term).
//!
//! Jacobians are with respect to the filter's error state (δr, δv, φ with
//! Ĉ_b^n = (I − φ×) C_b^n, and the residual sensor errors δω, δf of each channel, the
//! compensated rate being ω̂ = ω + δω): Ĉ_n^b = C_n^b (I + φ×), so ∂(Ĉ_n^b v)/∂φ = −C_n^b (v×)
//! and ∂(ω × ℓ)/∂ω = −(ℓ×). Position enters only the ZARU (the Earth rate depends on the
//! latitude).
//!
//! **Standstill detection** ([`detect_standstill`]): engine and road vibration (drive0708:
//! ≈ 31 Hz while parked) make the raw signals of a stopped car about as variable as those of
//! one creeping away, so the rates are first averaged over `smoothing_s` (a boxcar, exact in
//! time from the increments: Σ Δθ / Σ Δt), which keeps the vehicle's own low-frequency motion
//! (pulling away, braking, turning) and suppresses the vibration. A window of `window_s`
//! ending at sample k is *quiet* when the variance of the smoothed specific force (summed over
//! the three axes) is below `accel_sd_m_s2`² and that of the smoothed angular rate below
//! `gyro_sd_rad_s`². Every sample that some quiet window covers (including the smoothing
//! span before it) is stationary; runs of stationary samples lasting at least
//! `min_duration_s` are the standstill intervals.

use nalgebra::{Matrix3, SMatrix, Vector3};
use serde::{Deserialize, Serialize};

use super::attitude::{dcm_from_euler, skew};
use super::earth::{earth_rate_ned, radii};
use super::ekf::Measurement;
use super::error_model::{ATT, POS, VEL};
use super::mechanization::{ImuIncrement, NavState};

/// Settings of the standstill detector (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StandstillOptions {
    /// Boxcar averaging of the rates before the variance [s].
    pub smoothing_s: f64,
    /// Length of the variance window [s].
    pub window_s: f64,
    /// Threshold on the σ of the smoothed specific force, summed over the axes [m/s²].
    pub accel_sd_m_s2: f64,
    /// Threshold on the σ of the smoothed angular rate, summed over the axes [rad/s].
    pub gyro_sd_rad_s: f64,
    /// Shortest standstill reported [s].
    pub min_duration_s: f64,
}

impl Default for StandstillOptions {
    /// 0.2 s smoothing, 2 s window, 0.08 m/s², 0.5 deg/s, 2 s minimum: on drive0708 these find
    /// the parked start and the three stops within 0.4 s of the RTK speed < 0.05 m/s intervals.
    fn default() -> Self {
        Self {
            smoothing_s: 0.2,
            window_s: 2.0,
            accel_sd_m_s2: 0.08,
            gyro_sd_rad_s: 0.5f64.to_radians(),
            min_duration_s: 2.0,
        }
    }
}

/// A detected standstill [start, end] [s].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StandstillInterval {
    pub start_s: f64,
    pub end_s: f64,
}

impl StandstillInterval {
    /// Whether `t_s` lies in [start, end].
    pub fn contains(&self, t_s: f64) -> bool {
        t_s >= self.start_s && t_s <= self.end_s
    }

    /// Length [s].
    pub fn duration_s(&self) -> f64 {
        self.end_s - self.start_s
    }
}

/// Why a constraint or the detector cannot be set up.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ConstraintError {
    #[error("invalid constraint option: {0}")]
    InvalidOption(String),
}

fn positive(x: f64) -> bool {
    x.is_finite() && x > 0.0
}

impl StandstillOptions {
    /// Checks that every setting is positive and finite (the minimum duration may be 0).
    ///
    /// # Errors
    /// The first setting out of range.
    pub fn validate(&self) -> Result<(), ConstraintError> {
        let ok = positive(self.smoothing_s)
            && positive(self.window_s)
            && positive(self.accel_sd_m_s2)
            && positive(self.gyro_sd_rad_s)
            && self.min_duration_s.is_finite()
            && self.min_duration_s >= 0.0;
        if ok {
            Ok(())
        } else {
            Err(ConstraintError::InvalidOption(format!(
                "standstill detector {self:?}: every value must be positive and finite"
            )))
        }
    }
}

/// Prefix sums of the increments of one sensor (Δθ or Δv) and of Δt, for exact time
/// averages over runs of increments.
struct Prefix {
    sum: Vec<Vector3<f64>>,
    dt: Vec<f64>,
}

impl Prefix {
    fn new(increments: &[ImuIncrement], pick: impl Fn(&ImuIncrement) -> Vector3<f64>) -> Self {
        let mut sum = Vec::with_capacity(increments.len() + 1);
        let mut dt = Vec::with_capacity(increments.len() + 1);
        sum.push(Vector3::zeros());
        dt.push(0.0);
        for inc in increments {
            sum.push(sum[sum.len() - 1] + pick(inc));
            dt.push(dt[dt.len() - 1] + inc.dt_s);
        }
        Self { sum, dt }
    }

    /// Mean rate over increments lo..hi.
    fn mean(&self, lo: usize, hi: usize) -> Vector3<f64> {
        (self.sum[hi] - self.sum[lo]) / (self.dt[hi] - self.dt[lo])
    }
}

/// Running sums of a vector series for the variance of the samples lo..hi.
struct Moments {
    s1: Vec<Vector3<f64>>,
    s2: Vec<Vector3<f64>>,
}

impl Moments {
    fn new(x: &[Vector3<f64>]) -> Self {
        let mut s1 = vec![Vector3::zeros(); x.len() + 1];
        let mut s2 = vec![Vector3::zeros(); x.len() + 1];
        for (k, v) in x.iter().enumerate() {
            s1[k + 1] = s1[k] + v;
            s2[k + 1] = s2[k] + v.component_mul(v);
        }
        Self { s1, s2 }
    }

    /// Σ over the axes of the (population) variance of samples lo..hi.
    fn variance(&self, lo: usize, hi: usize) -> f64 {
        let n = (hi - lo) as f64;
        let m = (self.s1[hi] - self.s1[lo]) / n;
        let v = (self.s2[hi] - self.s2[lo]) / n - m.component_mul(&m);
        v.iter().map(|x| x.max(0.0)).sum()
    }
}

/// The standstill intervals of a drive from its raw body-frame increments (in increasing
/// time), see the module docs. Pure and O(n).
///
/// # Errors
/// Options out of range ([`StandstillOptions::validate`]).
pub fn detect_standstill(
    increments: &[ImuIncrement],
    opts: &StandstillOptions,
) -> Result<Vec<StandstillInterval>, ConstraintError> {
    opts.validate()?;
    let n = increments.len();
    if n == 0 {
        return Ok(Vec::new());
    }
    let t: Vec<f64> = increments.iter().map(|i| i.time_s).collect();
    // First increment of the span (t_k − d, t_k] for every k.
    let first_after = |d: f64| -> Vec<usize> {
        let mut lo = 0;
        t.iter()
            .map(|&tk| {
                while t[lo] <= tk - d {
                    lo += 1;
                }
                lo
            })
            .collect()
    };
    let smooth_lo = first_after(opts.smoothing_s);
    let window_lo = first_after(opts.window_s);
    let gyro = Prefix::new(increments, |i| i.dtheta_rad);
    let accel = Prefix::new(increments, |i| i.dvel_m_s);
    let smoothed =
        |p: &Prefix| -> Vec<Vector3<f64>> { (0..n).map(|k| p.mean(smooth_lo[k], k + 1)).collect() };
    let (ws, fs) = (
        Moments::new(&smoothed(&gyro)),
        Moments::new(&smoothed(&accel)),
    );
    // Coverage count of every sample by quiet windows (a difference array).
    let mut cover = vec![0i64; n + 1];
    let (ta, tg) = (opts.accel_sd_m_s2.powi(2), opts.gyro_sd_rad_s.powi(2));
    for k in 0..n {
        let lo = window_lo[k];
        if k + 1 - lo < 2 {
            continue;
        }
        if fs.variance(lo, k + 1) < ta && ws.variance(lo, k + 1) < tg {
            cover[smooth_lo[lo]] += 1;
            cover[k + 1] -= 1;
        }
    }
    let mut out = Vec::new();
    let mut depth = 0i64;
    let mut run: Option<usize> = None;
    for k in 0..=n {
        let still = k < n && {
            depth += cover[k];
            depth > 0
        };
        match (still, run) {
            (true, None) => run = Some(k),
            (false, Some(s)) => {
                let interval = StandstillInterval {
                    start_s: t[s],
                    end_s: t[k - 1],
                };
                if interval.duration_s() >= opts.min_duration_s {
                    out.push(interval);
                }
                run = None;
            }
            _ => {}
        }
    }
    Ok(out)
}

/// The NHC of a variant (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct NhcOptions {
    /// Mounting: ZYX Euler angles (roll, pitch, yaw) of the vehicle frame in the body frame
    /// [rad].
    pub vehicle_rpy_rad: [f64; 3],
    /// The constrained point (rear axle) in body FRD relative to the IMU [m].
    pub lever_b_m: [f64; 3],
    /// σ of the lateral and of the vertical velocity [m/s].
    pub sd_m_s: [f64; 2],
    /// Time between updates [s] (0: every IMU epoch).
    pub interval_s: f64,
}

/// The ZUPT and ZARU of a variant, applied inside detected standstills.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ZuptOptions {
    /// σ of each velocity component [m/s].
    pub vel_sd_m_s: f64,
    /// σ of each component of the mean compensated angular rate [rad/s]; `None`: no ZARU.
    pub rate_sd_rad_s: Option<f64>,
    /// Time between updates [s] (0: every IMU epoch).
    pub interval_s: f64,
}

/// The constraints a filter variant applies (GNSS or not).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ConstraintOptions {
    pub nhc: Option<NhcOptions>,
    pub zupt: Option<ZuptOptions>,
}

impl ConstraintOptions {
    /// Checks σ > 0 and intervals ≥ 0, all finite.
    ///
    /// # Errors
    /// The first value out of range.
    pub fn validate(&self) -> Result<(), ConstraintError> {
        let interval = |x: f64| x.is_finite() && x >= 0.0;
        if let Some(n) = &self.nhc
            && !(n.sd_m_s.iter().all(|s| positive(*s))
                && interval(n.interval_s)
                && n.vehicle_rpy_rad
                    .iter()
                    .chain(&n.lever_b_m)
                    .all(|x| x.is_finite()))
        {
            return Err(ConstraintError::InvalidOption(format!("NHC {n:?}")));
        }
        if let Some(z) = &self.zupt
            && !(positive(z.vel_sd_m_s)
                && z.rate_sd_rad_s.is_none_or(positive)
                && interval(z.interval_s))
        {
            return Err(ConstraintError::InvalidOption(format!("ZUPT {z:?}")));
        }
        Ok(())
    }
}

/// C_b^v of a mounting given as the vehicle frame's ZYX Euler angles in the body frame.
pub fn body_to_vehicle(vehicle_rpy_rad: &[f64; 3]) -> Matrix3<f64> {
    let [r, p, y] = *vehicle_rpy_rad;
    dcm_from_euler(r, p, y).matrix().transpose()
}

/// The NHC at `nav` with mean compensated body rate `w_b` [rad/s] (module docs).
pub fn nhc(nav: &NavState, w_b: &Vector3<f64>, opts: &NhcOptions) -> Measurement<2> {
    nhc_mounted(nav, w_b, opts, &body_to_vehicle(&opts.vehicle_rpy_rad))
}

/// [`nhc`] with the mounting's C_b^v ([`body_to_vehicle`] of `opts.vehicle_rpy_rad`) given,
/// for a filter that applies it at every epoch.
pub fn nhc_mounted(
    nav: &NavState,
    w_b: &Vector3<f64>,
    opts: &NhcOptions,
    c_bv: &Matrix3<f64>,
) -> Measurement<2> {
    let c_nb = nav.att.to_rotation_matrix().matrix().transpose();
    let lever = Vector3::from(opts.lever_b_m);
    let v_b = c_nb * nav.vel_ned_m_s + w_b.cross(&lever);
    let v_v = c_bv * v_b;
    let a = c_bv * c_nb;
    let d_att = -a * skew(&nav.vel_ned_m_s);
    let d_gyro = -c_bv * skew(&lever);
    let mut h_nav = SMatrix::<f64, 2, 9>::zeros();
    let mut h_channel = SMatrix::<f64, 2, 6>::zeros();
    for r in 0..2 {
        for c in 0..3 {
            h_nav[(r, VEL + c)] = a[(r + 1, c)];
            h_nav[(r, ATT + c)] = d_att[(r + 1, c)];
            h_channel[(r, c)] = d_gyro[(r + 1, c)];
        }
    }
    Measurement {
        innovation: nalgebra::Vector2::new(v_v.y, v_v.z),
        h_nav,
        h_channel,
        sd: nalgebra::Vector2::from(opts.sd_m_s),
    }
}

/// The ZUPT at `nav` with velocity σ `sd_m_s` (module docs).
pub fn zero_velocity(nav: &NavState, sd_m_s: f64) -> Measurement<3> {
    let mut h_nav = SMatrix::<f64, 3, 9>::zeros();
    h_nav
        .fixed_view_mut::<3, 3>(0, VEL)
        .copy_from(&Matrix3::identity());
    Measurement {
        innovation: nav.vel_ned_m_s,
        h_nav,
        h_channel: SMatrix::zeros(),
        sd: Vector3::repeat(sd_m_s),
    }
}

/// The ZARU at `nav` with mean compensated body rate `w_b` [rad/s] and σ `sd_rad_s`
/// (module docs).
pub fn zero_rate(nav: &NavState, w_b: &Vector3<f64>, sd_rad_s: f64) -> Measurement<3> {
    let lat = nav.pos.lat_rad;
    let c_nb = nav.att.to_rotation_matrix().matrix().transpose();
    let w_ie = earth_rate_ned(lat);
    let mut h_nav = SMatrix::<f64, 3, 9>::zeros();
    h_nav
        .fixed_view_mut::<3, 3>(0, ATT)
        .copy_from(&(c_nb * skew(&w_ie)));
    // ∂ω_ie/∂lat = ω_e (−sin φ, 0, −cos φ); δlat = δr_N / (R_M + h).
    let (rm, _) = radii(lat);
    let d_lat = Vector3::new(-lat.sin(), 0.0, -lat.cos())
        * (super::earth::WGS84_OMEGA_IE_RAD_S / (rm + nav.pos.height_m));
    h_nav
        .fixed_view_mut::<3, 1>(0, POS)
        .copy_from(&(-c_nb * d_lat));
    let mut h_channel = SMatrix::<f64, 3, 6>::zeros();
    h_channel
        .fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&Matrix3::identity());
    Measurement {
        innovation: w_b - c_nb * w_ie,
        h_nav,
        h_channel,
        sd: Vector3::repeat(sd_rad_s),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nav::attitude::quat_from_rotvec;
    use crate::nav::earth::{Geodetic, offset_to_geodetic};

    fn nav() -> NavState {
        NavState::from_euler(
            Geodetic::from_degrees(40.1, -105.1, 1600.0),
            Vector3::new(8.0, -5.0, 0.7),
            [0.1, -0.2, 2.4],
        )
    }

    /// The navigation state with error `e` on state `i` of (δr, δv, φ): estimate = truth +
    /// error, Ĉ_b^n = (I − φ×) C_b^n.
    fn perturbed(nav: &NavState, i: usize, e: f64) -> NavState {
        let mut d = Vector3::zeros();
        d[i % 3] = e;
        match i / 3 {
            0 => NavState {
                pos: offset_to_geodetic(&nav.pos, &d),
                ..*nav
            },
            1 => NavState {
                vel_ned_m_s: nav.vel_ned_m_s + d,
                ..*nav
            },
            _ => NavState {
                att: quat_from_rotvec(&(-d)) * nav.att,
                ..*nav
            },
        }
    }

    /// Central differences of `h` against the analytic Jacobian, column by column.
    fn check<const M: usize>(
        what: &str,
        h: impl Fn(&NavState, &Vector3<f64>) -> Measurement<M>,
        w_b: Vector3<f64>,
        accel_independent: bool,
    ) {
        let nav = nav();
        let lin = h(&nav, &w_b);
        for i in 0..9 {
            // Position steps of 1 m, the others 1e-6.
            let eps = if i < 3 { 1.0 } else { 1e-6 };
            let d = (h(&perturbed(&nav, i, eps), &w_b).innovation
                - h(&perturbed(&nav, i, -eps), &w_b).innovation)
                / (2.0 * eps);
            let col = lin.h_nav.column(i).into_owned();
            let scale = 1.0 + col.norm();
            assert!(
                (d - col).norm() < 1e-7 * scale,
                "{what} column {i}: {d} vs {col}"
            );
        }
        for c in 0..3 {
            let eps = 1e-6;
            let mut dw = Vector3::zeros();
            dw[c] = eps;
            let d =
                (h(&nav, &(w_b + dw)).innovation - h(&nav, &(w_b - dw)).innovation) / (2.0 * eps);
            let col = lin.h_channel.column(c).into_owned();
            assert!((d - col).norm() < 1e-7, "{what} gyro {c}: {d} vs {col}");
        }
        if accel_independent {
            assert_eq!(lin.h_channel.fixed_columns::<3>(3).norm(), 0.0);
        }
    }

    #[test]
    fn nhc_jacobian_matches_finite_differences() {
        let opts = NhcOptions {
            vehicle_rpy_rad: [0.02, -0.05, 0.03],
            lever_b_m: [-1.4, 0.3, 0.65],
            sd_m_s: [0.1, 0.1],
            interval_s: 0.1,
        };
        check(
            "NHC",
            |n, w| nhc(n, w, &opts),
            Vector3::new(0.05, -0.1, 0.3),
            true,
        );
    }

    #[test]
    fn zupt_and_zaru_jacobians_match_finite_differences() {
        check(
            "ZUPT",
            |n, _| zero_velocity(n, 0.02),
            Vector3::zeros(),
            true,
        );
        check(
            "ZARU",
            |n, w| zero_rate(n, w, 1e-3),
            Vector3::new(1e-4, -2e-4, 5e-5),
            true,
        );
    }

    #[test]
    fn a_vehicle_moving_straight_ahead_satisfies_the_nhc() {
        // Body and vehicle aligned, moving along the body x axis at 12 m/s with the vehicle
        // pitched 3° and yawed 70°: the constraint is exactly zero; a mounting yaw of 1°
        // shows the forward speed leaking into the lateral axis, −12 sin 1°.
        let att = crate::nav::attitude::quat_from_euler(0.0, 3f64.to_radians(), 70f64.to_radians());
        let v = att * Vector3::new(12.0, 0.0, 0.0);
        let nav = NavState {
            pos: Geodetic::from_degrees(40.0, -105.0, 1600.0),
            vel_ned_m_s: v,
            att,
        };
        let mut opts = NhcOptions {
            vehicle_rpy_rad: [0.0; 3],
            lever_b_m: [0.0; 3],
            sd_m_s: [0.1, 0.1],
            interval_s: 0.0,
        };
        let z = nhc(&nav, &Vector3::zeros(), &opts).innovation;
        assert!(z.norm() < 1e-12, "{z}");
        opts.vehicle_rpy_rad = [0.0, 0.0, 1f64.to_radians()];
        let z = nhc(&nav, &Vector3::zeros(), &opts).innovation;
        assert!((z.x + 12.0 * 1f64.to_radians().sin()).abs() < 1e-12, "{z}");
        assert!(z.y.abs() < 1e-12, "{z}");
        // Turning right at 0.5 rad/s with the rear axle 1.5 m behind the IMU: the axle moves
        // relative to the IMU by ω × ℓ = (0, −0.75, 0) m/s (to the left).
        opts.vehicle_rpy_rad = [0.0; 3];
        opts.lever_b_m = [-1.5, 0.0, 0.0];
        let z = nhc(&nav, &Vector3::new(0.0, 0.0, 0.5), &opts).innovation;
        assert!((z.x + 0.75).abs() < 1e-12, "{z}");
    }

    /// Increments at 100 Hz with 8–11 ms jitter: at rest (vibration of 0.1 m/s² and 1 deg/s
    /// at 31 Hz plus white noise) for [0, 20) s, then pulling away at 0.5 m/s² with a
    /// 0.05 rad/s turn and the road's body motion (0.3 m/s² at 2 Hz, 2 deg/s at 1.5 Hz), and
    /// stopping again over [40, 50) s, moving after that. (A perfectly steady motion would
    /// look like rest: the detector sees changes, as any variance test does.)
    fn vibrating_drive() -> (Vec<ImuIncrement>, Vec<(f64, f64)>) {
        use rand::SeedableRng;
        use rand_distr::{Distribution, Normal};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let noise = Normal::new(0.0, 1.0).unwrap();
        let mut t = 0.0;
        let mut out = Vec::new();
        while t < 60.0 {
            let dt = 0.008 + 0.003 * (out.len() % 4) as f64 / 3.0;
            t += dt;
            let moving = (20.0..40.0).contains(&t) || t >= 50.0;
            let vib = (2.0 * std::f64::consts::PI * 31.0 * t).sin();
            let mut f = Vector3::new(0.0, 0.0, -9.8) + Vector3::repeat(0.1 * vib);
            let mut w = Vector3::repeat(1f64.to_radians() * vib);
            for i in 0..3 {
                f[i] += 0.02 * noise.sample(&mut rng);
                w[i] += 0.002 * noise.sample(&mut rng);
            }
            if moving {
                // Pulling away and turning, with the road's low-frequency body motion.
                let tau = 2.0 * std::f64::consts::PI * t;
                f.x += 0.5 + 0.3 * (2.0 * tau).sin();
                w.z += 0.05 + 2f64.to_radians() * (1.5 * tau).sin();
            }
            out.push(ImuIncrement {
                time_s: t,
                dt_s: dt,
                dtheta_rad: w * dt,
                dvel_m_s: f * dt,
            });
        }
        (out, vec![(0.0, 20.0), (40.0, 50.0)])
    }

    #[test]
    fn standstills_of_a_vibrating_car_are_found_to_the_smoothing_span() {
        let (inc, truth) = vibrating_drive();
        let found = detect_standstill(&inc, &StandstillOptions::default()).unwrap();
        assert_eq!(found.len(), 2, "{found:?}");
        for (f, (a, b)) in found.iter().zip(truth) {
            // A window may hold a few tens of ms of motion and still pass (its variance
            // grows with the share p of moving samples as p (1 − p) × step²), and the
            // smoothing spreads a step over 0.2 s: the ends are good to 0.3 s.
            let a = a.max(inc[0].time_s);
            assert!((f.start_s - a).abs() < 0.3, "{f:?} vs ({a}, {b})");
            assert!((f.end_s - b).abs() < 0.3, "{f:?} vs ({a}, {b})");
        }
        // The raw vibration alone (no smoothing) is far above the threshold: a detector
        // without the boxcar would find nothing.
        let raw = StandstillOptions {
            smoothing_s: 0.005,
            ..StandstillOptions::default()
        };
        assert!(detect_standstill(&inc, &raw).unwrap().is_empty());
    }

    /// drive0708 (../shared/data): the detector with its default settings on the IMU log
    /// (publisher's rotation and −0.125 s offset, repeats dropped) against the intervals in
    /// which the RTK speed stays below 0.05 m/s for at least 2 s, within the IMU's span.
    #[test]
    fn drive0708_standstills_match_the_rtk_speed_within_half_a_second() {
        use crate::test_data::{data_file, read_columns, read_rows};
        let Some(imu_path) = data_file(
            "drive0708_standstills_match_the_rtk_speed_within_half_a_second",
            "dynamic/drive0708/imu_raw_gpst.csv.gz",
        ) else {
            return;
        };
        let rtk_path = imu_path.with_file_name("gnss_rtk.csv");
        // The publisher's mounting (180°, −6.79°, 185.35°) in its reference→body form (the
        // transpose of the body→reference ZYX matrix; `config::validate` checks it against
        // the README's matrix).
        let c = nalgebra::Rotation3::from_euler_angles(
            180f64.to_radians(),
            (-6.79f64).to_radians(),
            185.35f64.to_radians(),
        )
        .matrix()
        .transpose();
        let cols = read_columns(
            &imu_path,
            &[
                "gps_sow_s",
                "acc_x_mps2",
                "acc_y_mps2",
                "acc_z_mps2",
                "gyro_x_radps",
                "gyro_y_radps",
                "gyro_z_radps",
            ],
        );
        let mut inc: Vec<ImuIncrement> = Vec::new();
        let mut last: Option<(f64, [f64; 6])> = None;
        for (k, stamp) in cols[0].iter().enumerate() {
            let row: [f64; 6] = std::array::from_fn(|i| cols[i + 1][k]);
            let t = stamp - 0.125;
            if let Some((t0, prev)) = last {
                if prev == row {
                    continue;
                }
                let f = c * Vector3::new(row[0], row[1], row[2]);
                let w = c * Vector3::new(row[3], row[4], row[5]);
                inc.push(ImuIncrement {
                    time_s: t,
                    dt_s: t - t0,
                    dtheta_rad: w * (t - t0),
                    dvel_m_s: f * (t - t0),
                });
            }
            last = Some((t, row));
        }
        let found = detect_standstill(&inc, &StandstillOptions::default()).unwrap();
        // Its header names the quality column `Q(1=fix,2=float,5=single)`, commas included:
        // read by position (gps_sow_s 1, vn_mps 15, ve_mps 16).
        let (_, rows) = read_rows(&rtk_path);
        let at = |r: &Vec<String>, i: usize| r[i].parse::<f64>().unwrap();
        let rtk: [Vec<f64>; 3] = [1, 15, 16].map(|i| rows.iter().map(|r| at(r, i)).collect());
        let (t_lo, t_hi) = (
            inc[0].time_s,
            inc[inc.len() - 1].time_s.min(rtk[0][rtk[0].len() - 1]),
        );
        let mut stops: Vec<(f64, f64)> = Vec::new();
        let mut run: Option<(f64, f64)> = None;
        for (k, &t) in rtk[0].iter().enumerate() {
            let still = rtk[1][k].hypot(rtk[2][k]) < 0.05;
            run = match (run, still) {
                (None, true) => Some((t, t)),
                (Some((a, _)), true) => Some((a, t)),
                (Some(r), false) => {
                    stops.push(r);
                    None
                }
                (None, false) => None,
            };
        }
        stops.extend(run);
        let stops: Vec<(f64, f64)> = stops
            .into_iter()
            .map(|(a, b)| (a.max(t_lo), b.min(t_hi)))
            .filter(|(a, b)| b - a >= 2.0)
            .collect();
        // The parked start (≈ 34 s inside the IMU log), stops of 9 s and 3.5 s, and the
        // final stop.
        assert_eq!(stops.len(), 4, "{stops:?}");
        assert_eq!(found.len(), stops.len(), "{found:?} vs {stops:?}");
        for (f, (a, b)) in found.iter().zip(&stops) {
            let end = f.end_s.min(t_hi);
            eprintln!(
                "standstill [{:.2}, {:.2}] s vs RTK [{a:.2}, {b:.2}] s: {:+.2} s, {:+.2} s",
                f.start_s,
                end,
                f.start_s - a,
                end - b
            );
            assert!(
                (f.start_s - a).abs() <= 0.5 && (end - b).abs() <= 0.5,
                "{f:?} vs ({a}, {b})"
            );
        }
    }

    #[test]
    fn invalid_detector_and_constraint_options_are_refused() {
        let bad = StandstillOptions {
            window_s: 0.0,
            ..StandstillOptions::default()
        };
        assert!(detect_standstill(&[], &bad).is_err());
        let c = ConstraintOptions {
            nhc: None,
            zupt: Some(ZuptOptions {
                vel_sd_m_s: -1.0,
                rate_sd_rad_s: None,
                interval_s: 0.0,
            }),
        };
        assert!(c.validate().is_err());
    }
}
