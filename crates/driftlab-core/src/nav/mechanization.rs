//! Strapdown inertial navigation in the local NED frame, as KF-GINS' `insmech.cpp`.
//!
//! One step maps the navigation state at t_{k−1} to t_k from the IMU increments of the
//! interval (t_{k−1}, t_k] (Δθ_k [rad], Δv_k [m/s], body FRD) and of the previous interval
//! (for the two-sample coning and sculling terms). The order is fixed — velocity, then
//! position, then attitude — because each update uses the ones before it:
//!
//! * velocity: Δv_f^b = Δv_k + ½ Δθ_k × Δv_k + c (Δθ_{k−1} × Δv_k + Δv_{k−1} × Δθ_k)
//!   (rotation + two-sample sculling), Δv_f^n = [I − ½(ζ×)] C_b^n(k−1) Δv_f^b with
//!   ζ = (ω_ie^n + ω_en^n) Δt, Δv_g^n = [g^n − (2ω_ie^n + ω_en^n) × v^n] Δt; both terms are
//!   evaluated first at t_{k−1} and then again at the extrapolated mid-interval state, and
//!   v_k = v_{k−1} + Δv_f^n + Δv_g^n;
//! * position: with v̄ = (v_{k−1} + v_k)/2, h_k = h_{k−1} − v̄_D Δt and latitude/longitude
//!   advanced by v̄_N/(R_M + h̄) Δt and v̄_E/((R_N + h̄) cos φ̄) Δt with the radii at the
//!   mid-interval position (mid-point rule; KF-GINS integrates the same quantity through the
//!   quaternion q_n^e, which also covers the poles; the geodetic form here is meant for
//!   latitudes away from ±90°, where both agree to third order in Δt);
//! * attitude: q_b^n(k) = q(−ζ) ⊗ q_b^n(k−1) ⊗ q(φ_k), with ζ at the mid-interval position
//!   and velocity and the body rotation vector φ_k = Δθ_k + c Δθ_{k−1} × Δθ_k (two-sample
//!   coning), normalized every step.
//!
//! The two-sample coefficient is c = 1/12 for equal intervals, as in KF-GINS. For unequal
//! intervals T_{k−1} ≠ T_k (jittered time stamps) it is c = T_k² / (6 T_{k−1} (T_k + T_{k−1})),
//! the value that keeps both corrections exact for angular rate and specific force linear in
//! time across the two intervals (it reduces to 1/12 when T_{k−1} = T_k); KF-GINS keeps 1/12
//! and accepts the small violation.
//!
//! Inputs are increments ([`ImuIncrement`]) or an [`ImuLog`] of rates, each rate sample being
//! the mean over the interval ending at its time stamp, so Δθ = ω Δt and Δv = f Δt.

use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use super::attitude::{euler_from_quat, quat_from_euler, quat_from_rotvec};
use super::earth::{Geodetic, WGS84_OMEGA_IE_RAD_S, normal_gravity_from_sin2, radii_from_sin};
use crate::imu_log::{Axis, ChannelId, ImuLog, Sensor, Timebase};

/// Position, velocity and attitude of the IMU (body FRD) frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct NavState {
    /// Geodetic position (latitude, longitude [rad], ellipsoidal height [m]).
    pub pos: Geodetic,
    /// Ground velocity (north, east, down) [m/s].
    pub vel_ned_m_s: Vector3<f64>,
    /// Attitude q_b^n (rotates body FRD coordinates into NED).
    pub att: UnitQuaternion<f64>,
}

impl NavState {
    /// A state from position, NED velocity [m/s] and roll, pitch, yaw [rad] (ZYX).
    pub fn from_euler(pos: Geodetic, vel_ned_m_s: Vector3<f64>, rpy_rad: [f64; 3]) -> Self {
        Self {
            pos,
            vel_ned_m_s,
            att: quat_from_euler(rpy_rad[0], rpy_rad[1], rpy_rad[2]),
        }
    }

    /// Roll, pitch, yaw [rad] (ZYX; yaw in (−π, π]).
    pub fn euler_rad(&self) -> [f64; 3] {
        euler_from_quat(&self.att)
    }
}

/// The IMU output over one sampling interval (t − Δt, t], in body FRD.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ImuIncrement {
    /// End of the interval t [s] (the sample's time stamp).
    pub time_s: f64,
    /// Interval length Δt [s].
    pub dt_s: f64,
    /// Angle increment Δθ = ∫ ω_ib^b dt [rad].
    pub dtheta_rad: Vector3<f64>,
    /// Velocity increment Δv = ∫ f^b dt [m/s] (specific force, i.e. including the reaction
    /// to gravity: about (0, 0, −g Δt) for a level unit at rest).
    pub dvel_m_s: Vector3<f64>,
}

impl ImuIncrement {
    /// The increment of mean rates over (t − Δt, t]: Δθ = ω Δt [rad], Δv = f Δt [m/s], from
    /// angular rate `gyro_rad_s` [rad/s] and specific force `accel_m_s2` [m/s²].
    pub fn from_rates(
        time_s: f64,
        dt_s: f64,
        gyro_rad_s: Vector3<f64>,
        accel_m_s2: Vector3<f64>,
    ) -> Self {
        Self {
            time_s,
            dt_s,
            dtheta_rad: gyro_rad_s * dt_s,
            dvel_m_s: accel_m_s2 * dt_s,
        }
    }

    /// Splits the interval at time `t_s` (strictly inside it) into the parts before and after,
    /// assuming constant rates over the interval (KF-GINS' `imuInterpolate`), as needed to
    /// propagate exactly to a GNSS epoch. The two parts sum to the original increment.
    ///
    /// # Panics
    /// If `t_s` is not strictly inside (time_s − dt_s, time_s).
    pub fn split_at(&self, t_s: f64) -> (ImuIncrement, ImuIncrement) {
        let start = self.time_s - self.dt_s;
        assert!(
            t_s > start && t_s < self.time_s,
            "split time {t_s} outside the interval ({start}, {})",
            self.time_s
        );
        let first_dt = t_s - start;
        let lambda = first_dt / self.dt_s;
        let first = ImuIncrement {
            time_s: t_s,
            dt_s: first_dt,
            dtheta_rad: self.dtheta_rad * lambda,
            dvel_m_s: self.dvel_m_s * lambda,
        };
        let second = ImuIncrement {
            time_s: self.time_s,
            dt_s: self.time_s - t_s,
            dtheta_rad: self.dtheta_rad - first.dtheta_rad,
            dvel_m_s: self.dvel_m_s - first.dvel_m_s,
        };
        (first, second)
    }
}

/// A navigation solution at one epoch.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct NavEpoch {
    /// Time [s].
    pub time_s: f64,
    pub state: NavState,
}

/// Why an IMU log cannot be mechanized.
#[derive(Clone, Debug, PartialEq)]
pub enum MechanizationError {
    /// The log lacks one of the six channels.
    MissingChannel(ChannelId),
    /// A channel's length differs from the first channel's.
    LengthMismatch {
        channel: ChannelId,
        len: usize,
        expected: usize,
    },
    /// The time stamps do not match the sample count.
    TimestampCount { stamps: usize, samples: usize },
    /// An interval that is not positive and finite [s] ending at sample `index`.
    BadInterval { index: usize, dt_s: f64 },
}

impl std::fmt::Display for MechanizationError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::MissingChannel(id) => write!(f, "the IMU log has no {id} channel"),
            Self::LengthMismatch {
                channel,
                len,
                expected,
            } => write!(
                f,
                "channel {channel} has {len} samples, expected {expected}"
            ),
            Self::TimestampCount { stamps, samples } => {
                write!(f, "{stamps} time stamps for {samples} samples")
            }
            Self::BadInterval { index, dt_s } => write!(
                f,
                "sampling interval {dt_s} s ending at sample {index} is not positive and finite"
            ),
        }
    }
}

impl std::error::Error for MechanizationError {}

/// Earth-related quantities at one position.
struct Local {
    /// ω_ie^n [rad/s].
    wie: Vector3<f64>,
    /// Normal gravity γ [m/s²] (down).
    gravity: f64,
    /// R_M + h [m].
    rm_h: f64,
    /// R_N + h [m].
    rn_h: f64,
    /// sin φ, tan φ.
    sin_lat: f64,
    tan_lat: f64,
    /// cos φ.
    cos_lat: f64,
}

impl Local {
    #[inline]
    fn new(lat: f64, h: f64) -> Self {
        let (s, c) = lat.sin_cos();
        Self::from_sin_cos(s, c, h)
    }

    /// At latitude φ + δ, from sin φ, cos φ of a nearby latitude φ and δ [rad]: the angle
    /// addition formulas with Taylor series of sin δ, cos δ (to δ⁵, δ⁴; truncation < 10⁻²¹
    /// for |δ| < 10⁻³ rad, i.e. 6 km), which saves a `sin_cos` per step.
    #[inline]
    fn shifted(&self, delta: f64, h: f64) -> Self {
        let (sd, cd) = if delta.abs() < 1e-3 {
            let d2 = delta * delta;
            (
                delta * (1.0 - d2 / 6.0 * (1.0 - d2 / 20.0)),
                1.0 - d2 / 2.0 * (1.0 - d2 / 12.0),
            )
        } else {
            delta.sin_cos()
        };
        let (s0, c0) = (self.sin_lat, self.cos_lat);
        Self::from_sin_cos(s0 * cd + c0 * sd, c0 * cd - s0 * sd, h)
    }

    #[inline]
    fn from_sin_cos(s: f64, c: f64, h: f64) -> Self {
        let (rm, rn) = radii_from_sin(s);
        Self {
            wie: Vector3::new(WGS84_OMEGA_IE_RAD_S * c, 0.0, -WGS84_OMEGA_IE_RAD_S * s),
            gravity: normal_gravity_from_sin2(s * s, h),
            rm_h: rm + h,
            rn_h: rn + h,
            sin_lat: s,
            tan_lat: s / c,
            cos_lat: c,
        }
    }

    /// Transport rate ω_en^n [rad/s] for ground velocity `v` [m/s] here.
    #[inline]
    fn wen(&self, v: &Vector3<f64>) -> Vector3<f64> {
        Vector3::new(
            v.y / self.rn_h,
            -v.x / self.rm_h,
            -v.y * self.tan_lat / self.rn_h,
        )
    }
}

/// The two-sample coefficient c for intervals T_{k−1} = `prev_dt`, T_k = `dt` [s]
/// (1/12 when equal; 0 when there is no previous interval).
#[inline]
fn two_sample_coefficient(prev_dt: f64, dt: f64) -> f64 {
    if prev_dt == dt {
        1.0 / 12.0
    } else if prev_dt > 0.0 {
        dt * dt / (6.0 * prev_dt * (dt + prev_dt))
    } else {
        0.0
    }
}

/// One mechanization step from t_{k−1} to t_k = `cur.time_s`: `state` is at t_{k−1},
/// `prev` is the increment of the interval before (t_{k−2}, t_{k−1}] and `cur` that of
/// (t_{k−1}, t_k]. Without a previous increment pass `cur` as `prev` (its cross products
/// vanish, leaving first-order corrections).
pub fn propagate(state: &NavState, prev: &ImuIncrement, cur: &ImuIncrement) -> NavState {
    let dt = cur.dt_s;
    let (dth, dv) = (cur.dtheta_rad, cur.dvel_m_s);
    let (dth_p, dv_p) = (prev.dtheta_rad, prev.dvel_m_s);
    let c = two_sample_coefficient(prev.dt_s, dt);

    // Velocity: specific-force increment in the body frame at t_{k−1}.
    let dv_fb = dv + 0.5 * dth.cross(&dv) + c * (dth_p.cross(&dv) + dv_p.cross(&dth));
    let c_bn = state.att.to_rotation_matrix();
    let dv_fn0 = c_bn * dv_fb;
    let v0 = state.vel_ned_m_s;
    let (lat0, h0) = (state.pos.lat_rad, state.pos.height_m);

    let increments = |l: &Local, v: &Vector3<f64>| {
        let wen = l.wen(v);
        let zeta = (l.wie + wen) * dt;
        let dv_fn = dv_fn0 - 0.5 * zeta.cross(&dv_fn0);
        let g = Vector3::new(0.0, 0.0, l.gravity);
        let dv_g = (g - (2.0 * l.wie + wen).cross(v)) * dt;
        (dv_fn, dv_g)
    };

    let l0 = Local::new(lat0, h0);
    let (dv_fn, dv_g) = increments(&l0, &v0);
    // Extrapolate to mid-interval and re-evaluate there.
    let v_half = v0 + 0.5 * (dv_fn + dv_g);
    let h_half = h0 - 0.5 * v_half.z * dt;
    let l_half = l0.shifted(0.5 * v_half.x / l0.rm_h * dt, h_half);
    let (dv_fn, dv_g) = increments(&l_half, &v_half);
    let v1 = v0 + dv_fn + dv_g;

    // Position: mid-point rule with the mean velocity. The mid-interval position differs from
    // the extrapolated one only by O(Δt²·δv/R) (≈ 1e-16 rad at 200 Hz), so the Earth
    // quantities evaluated there are reused for position and attitude.
    let v_mid = 0.5 * (v0 + v1);
    let h1 = h0 - v_mid.z * dt;
    let lat1 = lat0 + v_mid.x / l_half.rm_h * dt;
    let lon1 = state.pos.lon_rad + v_mid.y / (l_half.rn_h * l_half.cos_lat) * dt;

    // Attitude: n-frame rotation at the mid-interval position, body rotation with coning.
    let zeta = (l_half.wie + l_half.wen(&v_mid)) * dt;
    let phi = dth + c * dth_p.cross(&dth);
    let q_nn = quat_from_rotvec(&(-zeta));
    let q_bb = quat_from_rotvec(&phi);
    let att = UnitQuaternion::new_normalize((q_nn * state.att * q_bb).into_inner());

    NavState {
        pos: Geodetic::new(lat1, lon1, h1),
        vel_ned_m_s: v1,
        att,
    }
}

/// Runs the mechanization INS-only over `increments`, starting from `initial`, the state at
/// `increments[0].time_s`. The first increment only serves as the previous one for the
/// two-sample terms of the first step. Returns one epoch per increment (the first is
/// `initial`), so the output has `increments.len()` epochs.
pub fn run_increments(initial: &NavState, increments: &[ImuIncrement]) -> Vec<NavEpoch> {
    let mut out = Vec::with_capacity(increments.len());
    let Some(first) = increments.first() else {
        return out;
    };
    out.push(NavEpoch {
        time_s: first.time_s,
        state: *initial,
    });
    let mut state = *initial;
    for pair in increments.windows(2) {
        state = propagate(&state, &pair[0], &pair[1]);
        out.push(NavEpoch {
            time_s: pair[1].time_s,
            state,
        });
    }
    out
}

/// The six channels of an IMU log, in order gyro x, y, z, accel x, y, z, checked for equal
/// length.
fn six_channels(log: &ImuLog) -> Result<[&[f64]; 6], MechanizationError> {
    let mut out: [&[f64]; 6] = [&[]; 6];
    let expected = log.len();
    for (i, (sensor, axis)) in [Sensor::Gyro, Sensor::Accel]
        .into_iter()
        .flat_map(|s| Axis::ALL.map(|a| (s, a)))
        .enumerate()
    {
        let id = ChannelId { sensor, axis };
        let channel = log
            .channel(id)
            .ok_or(MechanizationError::MissingChannel(id))?;
        if channel.values.len() != expected {
            return Err(MechanizationError::LengthMismatch {
                channel: id,
                len: channel.values.len(),
                expected,
            });
        }
        out[i] = &channel.values;
    }
    Ok(out)
}

/// Iterates the increments of a rate log: sample k is the mean rate over (t_{k−1}, t_k], so
/// Δθ = ω (t_k − t_{k−1}) and Δv = f (t_k − t_{k−1}); the first sample's interval is the
/// log's nominal `dt_s`. Uniform timebases give t_k = t0 + k·dt and Δt = dt exactly.
fn log_increments(
    log: &ImuLog,
) -> Result<impl Iterator<Item = Result<ImuIncrement, MechanizationError>> + '_, MechanizationError>
{
    let ch = six_channels(log)?;
    let n = log.len();
    if let Timebase::Stamped(t) = &log.time
        && t.len() != n
    {
        return Err(MechanizationError::TimestampCount {
            stamps: t.len(),
            samples: n,
        });
    }
    Ok((0..n).map(move |k| {
        let (time_s, dt_s) = match &log.time {
            Timebase::Uniform { t0_s, dt_s } => (t0_s + k as f64 * dt_s, *dt_s),
            Timebase::Stamped(t) => (t[k], if k == 0 { log.dt_s } else { t[k] - t[k - 1] }),
        };
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return Err(MechanizationError::BadInterval { index: k, dt_s });
        }
        Ok(ImuIncrement::from_rates(
            time_s,
            dt_s,
            Vector3::new(ch[0][k], ch[1][k], ch[2][k]),
            Vector3::new(ch[3][k], ch[4][k], ch[5][k]),
        ))
    }))
}

/// The increments of a rate log (gyro rad/s, accel m/s², body FRD), see [`run_log`] for the
/// time convention.
pub fn increments_from_log(log: &ImuLog) -> Result<Vec<ImuIncrement>, MechanizationError> {
    log_increments(log)?.collect()
}

/// Runs the mechanization INS-only over a rate log from `initial`, the state at the time of
/// the log's first sample. Sample k is taken as the mean rate over the interval ending at its
/// stamp t_k, that interval being t_k − t_{k−1} (the nominal `dt_s` for the first sample,
/// which only serves as the previous increment of the first step). Returns one epoch per
/// sample, like [`run_increments`], without materialising the increments.
pub fn run_log(initial: &NavState, log: &ImuLog) -> Result<Vec<NavEpoch>, MechanizationError> {
    let mut increments = log_increments(log)?;
    let mut out = Vec::with_capacity(log.len());
    let Some(first) = increments.next() else {
        return Ok(out);
    };
    let mut prev = first?;
    out.push(NavEpoch {
        time_s: prev.time_s,
        state: *initial,
    });
    let mut state = *initial;
    for cur in increments {
        let cur = cur?;
        state = propagate(&state, &prev, &cur);
        out.push(NavEpoch {
            time_s: cur.time_s,
            state,
        });
        prev = cur;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::imu_log::Channel;
    use crate::nav::earth::{earth_rate_ned, ned_offset, normal_gravity};

    /// Increments of a unit at rest with attitude `att` at `pos`: the Earth rate and the
    /// reaction to gravity, exactly.
    fn stationary_increment(
        pos: &Geodetic,
        att: &UnitQuaternion<f64>,
        time_s: f64,
        dt: f64,
    ) -> ImuIncrement {
        let c_nb = att.inverse();
        ImuIncrement::from_rates(
            time_s,
            dt,
            c_nb * earth_rate_ned(pos.lat_rad),
            c_nb * Vector3::new(0.0, 0.0, -normal_gravity(pos.lat_rad, pos.height_m)),
        )
    }

    #[test]
    fn stationary_level_unit_stays_put_for_an_hour() {
        // 1 h at 200 Hz, level, heading 30°. Measured: 4e-10 m horizontal, 2.2e-5 m down.
        // The height drift is the second-order residual −¼ ζ × (ζ × C_b^n Δv) ≈ 1.6e-15 m/s
        // per step of the first-order frame-rotation term [I − ½(ζ×)] (as in KF-GINS),
        // amplified by the unstable vertical channel (cosh(t/570 s) ≈ 270 after 1 h).
        // The bound is 1 mm.
        let pos = Geodetic::from_degrees(30.528, 114.356, 22.0);
        let initial = NavState::from_euler(pos, Vector3::zeros(), [0.0, 0.0, 30f64.to_radians()]);
        let dt = 0.005;
        let n = 720_001;
        let incs: Vec<ImuIncrement> = (0..n)
            .map(|k| stationary_increment(&pos, &initial.att, k as f64 * dt, dt))
            .collect();
        let traj = run_increments(&initial, &incs);
        assert_eq!(traj.len(), n);
        let last = traj.last().unwrap();
        assert!((last.time_s - 3600.0).abs() < 1e-9);
        let drift = ned_offset(&pos, &last.state.pos);
        let max_drift = traj
            .iter()
            .map(|e| ned_offset(&pos, &e.state.pos).norm())
            .fold(0.0, f64::max);
        eprintln!(
            "stationary 1 h: final drift {drift:?} m, max {max_drift:e} m, |v| {:e} m/s, attitude {:e} rad",
            last.state.vel_ned_m_s.norm(),
            last.state.att.angle_to(&initial.att)
        );
        assert!(max_drift < 1e-3, "drift {max_drift} m");
        assert!(last.state.att.angle_to(&initial.att) < 1e-9);
    }

    #[test]
    fn level_unit_without_earth_rate_signals_drifts_like_a_pendulum() {
        // Sanity of signs: omitting the Earth rate from the gyros makes the unit think it is
        // rotating at −ω_ie; the horizontal error then grows, so the test above is not vacuous.
        let pos = Geodetic::from_degrees(45.0, 0.0, 0.0);
        let initial = NavState::from_euler(pos, Vector3::zeros(), [0.0, 0.0, 0.0]);
        let dt = 0.01;
        let incs: Vec<ImuIncrement> = (0..60_001)
            .map(|k| {
                let mut inc = stationary_increment(&pos, &initial.att, k as f64 * dt, dt);
                inc.dtheta_rad = Vector3::zeros();
                inc
            })
            .collect();
        let last = *run_increments(&initial, &incs).last().unwrap();
        let drift = ned_offset(&pos, &last.state.pos);
        assert!(drift.xy().norm() > 100.0, "drift {drift}");
    }

    #[test]
    fn constant_velocity_on_the_equator_heading_east() {
        // Moving east along the equator at 10 m/s and constant height, the unit turns with the
        // transport rate about north; exact signals give a great-circle arc of 10 m/s · t.
        let v = 10.0;
        let h = 0.0;
        let pos0 = Geodetic::new(0.0, 0.0, h);
        let r = crate::nav::earth::WGS84_A_M + h;
        let dt = 0.01;
        let n = 60_001; // 10 min
        // Body: x east (yaw 90°) level; in NED the attitude rotates about north at v/r.
        let omega_n = v / r + WGS84_OMEGA_IE_RAD_S; // ω_in^n north component
        let initial = NavState::from_euler(
            pos0,
            Vector3::new(0.0, v, 0.0),
            [0.0, 0.0, 90f64.to_radians()],
        );
        // In the body frame (x = east, y = south, z = down) ω_ib^b = C_n^b ω_in^n with no
        // rotation relative to n: (0, −ω_N, 0); specific force: centripetal + Coriolis − g.
        let g = normal_gravity(0.0, h);
        // v̇ = 0 needs f^n = −g^n + (2ω_ie + ω_en) × v, whose down component is
        // −g + (2ω_ie + v/r) v (the unit weighs less moving east).
        let f_d = -g + (2.0 * WGS84_OMEGA_IE_RAD_S + v / r) * v;
        let incs: Vec<ImuIncrement> = (0..n)
            .map(|k| {
                ImuIncrement::from_rates(
                    k as f64 * dt,
                    dt,
                    Vector3::new(0.0, -omega_n, 0.0),
                    Vector3::new(0.0, 0.0, f_d),
                )
            })
            .collect();
        let last = *run_increments(&initial, &incs).last().unwrap();
        let t = (n - 1) as f64 * dt;
        assert!(
            (last.state.pos.lon_rad * r - v * t).abs() < 1e-3,
            "{:?}",
            last.state.pos
        );
        assert!(last.state.pos.lat_rad.abs() * r < 1e-3);
        assert!((last.state.pos.height_m - h).abs() < 1e-3);
        assert!((last.state.vel_ned_m_s - Vector3::new(0.0, v, 0.0)).norm() < 1e-6);
    }

    #[test]
    fn two_sample_coefficient_generalises_one_twelfth() {
        assert_eq!(two_sample_coefficient(0.005, 0.005), 1.0 / 12.0);
        let (a, b) = (0.004, 0.006);
        assert!((two_sample_coefficient(a, b) - b * b / (6.0 * a * (a + b))).abs() < 1e-15);
        assert!((two_sample_coefficient(0.005 * (1.0 + 1e-12), 0.005) - 1.0 / 12.0).abs() < 1e-12);
        assert_eq!(two_sample_coefficient(0.0, 0.005), 0.0);
    }

    #[test]
    fn coning_correction_is_exact_for_linear_rates_with_unequal_intervals() {
        // ω(t) = a + b t on (−T1, T]: the exact rotation vector over (0, T] to third order is
        // Δθ + (T³/12) a × b; the generalised coefficient must reproduce that.
        let a = Vector3::new(0.3, -0.1, 0.2);
        let b = Vector3::new(-0.5, 0.8, 0.4);
        let (t1, t) = (0.004, 0.0065);
        let dth_p = a * t1 - b * (t1 * t1 / 2.0);
        let dth = a * t + b * (t * t / 2.0);
        let c = two_sample_coefficient(t1, t);
        let coning = c * dth_p.cross(&dth);
        let expected = a.cross(&b) * (t.powi(3) / 12.0);
        assert!((coning - expected).norm() < 1e-18 * (1.0 + expected.norm()) + 1e-22);
    }

    #[test]
    fn split_increments_sum_back() {
        let inc = ImuIncrement {
            time_s: 10.0,
            dt_s: 0.01,
            dtheta_rad: Vector3::new(1e-3, -2e-3, 3e-4),
            dvel_m_s: Vector3::new(0.01, 0.02, -0.098),
        };
        let (a, b) = inc.split_at(9.9975);
        assert!((a.dt_s - 0.0075).abs() < 1e-12 && (b.dt_s - 0.0025).abs() < 1e-12);
        assert_eq!(a.time_s, 9.9975);
        assert_eq!(b.time_s, 10.0);
        assert!((a.dtheta_rad + b.dtheta_rad - inc.dtheta_rad).norm() < 1e-18);
        assert!((a.dvel_m_s + b.dvel_m_s - inc.dvel_m_s).norm() < 1e-17);
        assert!((a.dtheta_rad - inc.dtheta_rad * 0.75).norm() < 1e-15);
    }

    fn rate_log(incs: &[ImuIncrement], time: Timebase, dt: f64) -> ImuLog {
        let mut channels = Vec::new();
        for sensor in [Sensor::Gyro, Sensor::Accel] {
            for axis in Axis::ALL {
                let values = incs
                    .iter()
                    .map(|i| {
                        let v = match sensor {
                            Sensor::Gyro => i.dtheta_rad,
                            Sensor::Accel => i.dvel_m_s,
                        };
                        v[axis.index()] / i.dt_s
                    })
                    .collect();
                channels.push(Channel {
                    id: ChannelId { sensor, axis },
                    values,
                });
            }
        }
        ImuLog {
            time,
            dt_s: dt,
            channels,
        }
    }

    #[test]
    fn log_and_increment_inputs_agree() {
        let pos = Geodetic::from_degrees(30.0, 114.0, 20.0);
        let initial = NavState::from_euler(pos, Vector3::new(1.0, 2.0, 0.0), [0.01, -0.02, 1.0]);
        let dt = 0.01;
        let incs: Vec<ImuIncrement> = (0..500)
            .map(|k| {
                let t = k as f64 * dt;
                ImuIncrement::from_rates(
                    t,
                    dt,
                    Vector3::new(0.01 * t.sin(), 0.02, -0.05 * t.cos()),
                    Vector3::new(0.2, -0.1 * t, -9.79),
                )
            })
            .collect();
        let direct = run_increments(&initial, &incs);
        let log = rate_log(
            &incs,
            Timebase::Uniform {
                t0_s: 0.0,
                dt_s: dt,
            },
            dt,
        );
        let from_log = run_log(&initial, &log).unwrap();
        assert_eq!(direct.len(), from_log.len());
        for (a, b) in direct.iter().zip(&from_log) {
            assert!((a.time_s - b.time_s).abs() < 1e-12);
            assert!(ned_offset(&a.state.pos, &b.state.pos).norm() < 1e-9);
            assert!(a.state.att.angle_to(&b.state.att) < 1e-12);
        }
        // Stamped timebase with the same times gives the same result.
        let stamps = incs.iter().map(|i| i.time_s).collect();
        let stamped = run_log(&initial, &rate_log(&incs, Timebase::Stamped(stamps), dt)).unwrap();
        let (a, b) = (direct.last().unwrap(), stamped.last().unwrap());
        assert!(ned_offset(&a.state.pos, &b.state.pos).norm() < 1e-9);
    }

    #[test]
    fn log_errors() {
        let incs = vec![ImuIncrement::from_rates(0.0, 0.01, Vector3::zeros(), Vector3::zeros()); 3];
        let mut log = rate_log(&incs, Timebase::Stamped(vec![0.0, 0.01, 0.01]), 0.01);
        let initial =
            NavState::from_euler(Geodetic::new(0.0, 0.0, 0.0), Vector3::zeros(), [0.0; 3]);
        assert_eq!(
            run_log(&initial, &log).unwrap_err(),
            MechanizationError::BadInterval {
                index: 2,
                dt_s: 0.0
            }
        );
        log.time = Timebase::Stamped(vec![0.0, 0.01]);
        assert!(matches!(
            run_log(&initial, &log),
            Err(MechanizationError::TimestampCount {
                stamps: 2,
                samples: 3
            })
        ));
        log.channels.remove(4);
        let missing = ChannelId {
            sensor: Sensor::Accel,
            axis: Axis::Y,
        };
        assert_eq!(
            increments_from_log(&log).unwrap_err(),
            MechanizationError::MissingChannel(missing)
        );
        assert_eq!(
            MechanizationError::MissingChannel(missing).to_string(),
            "the IMU log has no accel_y channel"
        );
    }
}
