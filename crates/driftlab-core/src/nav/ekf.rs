//! Loosely-coupled INS/GNSS error-state extended Kalman filter, KF-GINS conventions.
//!
//! * Frames: NED navigation frame, FRD body frame; the mechanization is
//!   [`crate::nav::mechanization::propagate`] on IMU increments compensated with the current
//!   sensor-error estimates, Δθ = (Δθ̃ − b̂_g Δt)/(1 + ŝ_g), Δv = (Δṽ − b̂_a Δt)/(1 + ŝ_a)
//!   per axis (b̂ the sum of a channel's bias-type states, ŝ its scale-factor state).
//! * State: the layout of [`crate::nav::error_model::ErrorModel`]: δr (NED metres), δv, φ
//!   (Ĉ_b^n = (I − φ×) C_b^n), then the sensor states; δx = estimate − truth for the
//!   navigation part and δx = x − x̂ for the sensor part.
//! * System matrix: the 9 × 9 navigation block of KF-GINS (`insPropagation`, F_rr, F_vr,
//!   F_vv, (f^n ×), F_φr, F_φv, −(ω_in^n ×)) at the previous epoch's position, velocity and
//!   attitude with f^b = Δv/Δt, ω^b = Δθ/Δt of the compensated increments; the sensor block
//!   couples through each channel's sum: C_b^n into δv̇ for accelerometer states, −C_b^n into
//!   φ̇ for gyro states (times the rate for a scale factor).
//! * Discretisation per IMU epoch: Φ_nav = I + F Δt (first order, as KF-GINS); the sensor
//!   states exactly from the catalogue (Φ = e^{−βΔt}, Q = q(1 − e^{−2βΔt})/(2β); ramps
//!   [[1, Δt], [0, 1]]); process noise of the navigation block C diag(q_a) Cᵀ Δt on δv and
//!   C diag(q_g) Cᵀ Δt on φ from each channel's white PSD (WN/QN). The sensor states' driving
//!   noise reaches the navigation errors through Φ in the following epochs (the O(Δt²) cross
//!   terms of Q_d are neglected, as in KF-GINS' first-order form).
//! * Structure: P is kept in blocks (navigation 9 × 9, cross 9 × m, sensor m × m) and
//!   propagated without dense (9 + m)² products: the navigation block sees the sensor states
//!   only through the 6 channel sums T x, so Φ_ns = G T with G (9 × 6) holding ±C_b^n Δt,
//!   and the sensor transition is diagonal except for ramps. One epoch costs about
//!   81 m + 2 m² + 1500 multiply-adds instead of 2 (9 + m)³.
//! * GNSS position update with the antenna lever arm ℓ^b (KF-GINS):
//!   z = D_R (p̂_IMU − p̃_GNSS) + C_b^n ℓ, H = [I, 0, (C_b^n ℓ)×, 0 …], R = diag(σ²) from the
//!   fix's `sd_ned_m` or the configured default. Optional velocity update of the antenna
//!   velocity v + C_b^n (ω_ib^b × ℓ) − ω_in^n × (C_b^n ℓ), whose H also has the gyro-bias
//!   columns −C_b^n (ℓ ×). Joseph form P = (I − KH) P (I − KH)ᵀ + K R Kᵀ (evaluated as
//!   L = P − K (HP), P = L − (L Hᵀ) Kᵀ + K R Kᵀ), then symmetrised.
//! * Closed loop: after each update the navigation state and the sensor estimates are
//!   corrected (p ← p − D_R⁻¹ δr, v ← v − δv, q_b^n ← q(φ) ⊗ q_b^n, x̂ ← x̂ + δx) and δx is
//!   reset to 0, so it never needs propagating; the sensor estimates x̂ themselves follow
//!   their deterministic dynamics between updates (a GM estimate decays as e^{−βΔt}, a ramp
//!   value grows with its slope).
//! * Time alignment (KF-GINS `newImuProcess`): a fix within `time_tolerance_s` of the
//!   previous IMU epoch is applied before propagating, one within the tolerance of the
//!   current epoch after; a fix strictly inside the interval splits the increment at its time
//!   ([`ImuIncrement::split_at`]), propagates to it, updates, and propagates the rest.
//! * Outages only withhold GNSS: fixes with start < t ≤ end of a window are skipped.
//! * Divergence: after every propagation and update the filter checks that the navigation
//!   state is finite, every diagonal element of P is finite and ≥ 0 and every navigation
//!   diagonal element is > 0 (sensor states may legitimately have zero variance at
//!   switch-on, e.g. a random walk); the innovation covariance must be positive definite.
//!   A failure stops the run with [`EkfError::Divergence`] naming the IMU epoch and time.
//!
//! Output ([`EkfEpoch`]): one record at the first epoch, then at every IMU epoch whose time
//! reaches the next multiple of `output.interval_s` after the start (every epoch if 0), at
//! every IMU epoch inside an outage window when `output.every_epoch_in_outages`, and at the
//! last epoch. A record holds the time, the epoch index, the navigation state (after any
//! update at that epoch), the position covariance (NED, m²), velocity and attitude σ, the
//! per-axis bias and scale-factor estimates with the bias σ, and optionally all sensor
//! states.

use nalgebra::{DMatrix, DVector, Matrix3, SMatrix, SVector, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use super::attitude::{quat_from_rotvec, skew};
use super::constraints::{ConstraintOptions, StandstillInterval};
use super::earth::{
    Geodetic, WGS84_OMEGA_IE_RAD_S, normal_gravity_from_sin2, radii, radii_from_sin,
};
use super::error_model::{ATT, ErrorModel, Feed, NAV_STATES, POS, VEL};
use super::mechanization::{ImuIncrement, MechanizationError, NavState, propagate};
use super::outage::OutageWindow;
use crate::imu_log::ImuLog;
use crate::position_log::{Fix, PositionLog};

type Mat9 = SMatrix<f64, 9, 9>;
type Vec9 = SVector<f64, 9>;

/// What the filter records.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct OutputOptions {
    /// Output interval [s] (records at start + k·interval); 0 records every IMU epoch.
    pub interval_s: f64,
    /// Record every IMU epoch inside an outage window.
    pub every_epoch_in_outages: bool,
    /// Include every sensor state's estimate in each record.
    pub sensor_states: bool,
}

impl Default for OutputOptions {
    /// 1 s, every epoch during outages, no per-state estimates.
    fn default() -> Self {
        Self {
            interval_s: 1.0,
            every_epoch_in_outages: true,
            sensor_states: false,
        }
    }
}

/// Measurement side of the filter.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct EkfConfig {
    /// GNSS antenna position in the body FRD frame relative to the IMU [m].
    pub lever_arm_b_m: [f64; 3],
    /// Position σ north, east, down [m] for fixes without `sd_ned_m`.
    pub default_pos_sd_ned_m: [f64; 3],
    /// Also update with the fixes' velocities (when present).
    pub velocity_update: bool,
    /// Velocity σ north, east, down [m/s] of velocity updates.
    pub vel_sd_ned_m_s: [f64; 3],
    /// Time alignment tolerance between GNSS and IMU epochs [s] (KF-GINS: 1 ms).
    pub time_tolerance_s: f64,
    /// What to record.
    pub output: OutputOptions,
    /// Land-vehicle constraints (NHC, ZUPT/ZARU), applied with and without GNSS.
    pub constraints: ConstraintOptions,
}

impl Default for EkfConfig {
    fn default() -> Self {
        Self {
            lever_arm_b_m: [0.0; 3],
            default_pos_sd_ned_m: [1.0, 1.0, 2.0],
            velocity_update: false,
            vel_sd_ned_m_s: [0.1, 0.1, 0.1],
            time_tolerance_s: 1e-3,
            output: OutputOptions::default(),
            constraints: ConstraintOptions::default(),
        }
    }
}

/// The filter's starting point.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Initialisation {
    /// Navigation state at the time of the first IMU increment.
    pub state: NavState,
    /// Position σ north, east, down [m].
    pub pos_sd_ned_m: [f64; 3],
    /// Velocity σ north, east, down [m/s].
    pub vel_sd_ned_m_s: [f64; 3],
    /// Attitude σ of roll, pitch, yaw [rad]; mapped to the φ covariance through the
    /// small-angle relation between Euler-angle and phi-angle errors at the initial attitude.
    pub att_sd_rpy_rad: [f64; 3],
    /// Initial sensor-state estimates (length = sensor states); zeros when `None`. Their σ
    /// come from the layout ([`crate::nav::error_model::SensorState::initial_sd`]).
    pub sensor_estimates: Option<Vec<f64>>,
    /// Initial navigation errors that depend linearly on the sensor errors (e.g. the tilt of
    /// levelling at rest, [`crate::nav::start::levelling_coupling`]); `None`: independent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub coupling: Option<InitialCoupling>,
}

/// Initial navigation errors that are linear in the sensor states, δn₀ = G x₀ + ε with ε
/// independent of x₀ (its covariance the σ of [`Initialisation`]): P0 gains
/// P_nn += G P_xx Gᵀ and P_nx = G P_xx, with P_xx the sensor states' initial (diagonal)
/// covariance, i.e. exactly the covariance of that relation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct InitialCoupling {
    /// Column i of G, ∂δn/∂x_i for sensor state i over the 9 navigation states (δr NED [m],
    /// δv NED [m/s], φ [rad], per unit of the state).
    pub nav_per_sensor_state: Vec<[f64; 9]>,
}

/// Why the filter stopped.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum EkfError {
    /// The configuration or initialisation is out of range.
    #[error("invalid filter configuration: {0}")]
    Config(String),
    /// An IMU increment does not continue the previous one.
    #[error("IMU epoch {epoch} (t = {time_s} s): {reason}")]
    InvalidIncrement {
        epoch: usize,
        time_s: f64,
        reason: String,
    },
    /// A GNSS fix cannot be used.
    #[error("GNSS fix at t = {time_s} s (IMU epoch {epoch}): {reason}")]
    InvalidMeasurement {
        epoch: usize,
        time_s: f64,
        reason: String,
    },
    /// The covariance or the state lost its meaning.
    #[error("filter diverged at IMU epoch {epoch} (t = {time_s} s): {reason}")]
    Divergence {
        epoch: usize,
        time_s: f64,
        reason: String,
    },
    /// The IMU log cannot be turned into increments.
    #[error(transparent)]
    Imu(#[from] MechanizationError),
}

/// One output record.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EkfEpoch {
    /// Time [s].
    pub time_s: f64,
    /// Index of the IMU epoch (of the increment ending at `time_s`; 0 = the start).
    pub epoch: usize,
    /// Navigation state (IMU position, velocity, attitude), after any update at this epoch.
    pub state: NavState,
    /// Covariance of the position error, NED [m²].
    pub pos_cov_ned_m2: Matrix3<f64>,
    /// σ of the velocity error, NED [m/s].
    pub vel_sd_ned_m_s: [f64; 3],
    /// Covariance of the attitude error φ about N, E, D [rad²].
    pub att_cov_rad2: Matrix3<f64>,
    /// Per-axis bias estimates (sum of the bias-type states), gyro x, y, z [rad/s], accel
    /// x, y, z [m/s²].
    pub bias: [f64; 6],
    /// σ of the per-axis bias sums, same units.
    pub bias_sd: [f64; 6],
    /// Per-axis scale-factor estimates [-] (0 without scale states).
    pub scale: [f64; 6],
    /// A GNSS update was applied at this epoch.
    pub gnss_updated: bool,
    /// The epoch lies inside an outage window.
    pub in_outage: bool,
    /// Every sensor state's estimate, if requested.
    pub sensor_states: Option<Vec<f64>>,
}

impl EkfEpoch {
    /// σ of the position error north, east, down [m].
    pub fn pos_sd_ned_m(&self) -> [f64; 3] {
        std::array::from_fn(|i| self.pos_cov_ned_m2[(i, i)].sqrt())
    }

    /// σ of the attitude error φ about N, E, D [rad].
    pub fn att_sd_rad(&self) -> [f64; 3] {
        std::array::from_fn(|i| self.att_cov_rad2[(i, i)].sqrt())
    }

    /// Roll, pitch, yaw [rad].
    pub fn euler_rad(&self) -> [f64; 3] {
        self.state.euler_rad()
    }
}

/// One GNSS update.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct UpdateRecord {
    /// Time of the fix [s].
    pub time_s: f64,
    /// IMU epoch in whose interval (or at whose end) the update was applied.
    pub epoch: usize,
    /// Position innovation INS − GNSS at the antenna, NED [m].
    pub innovation_ned_m: [f64; 3],
    /// Normalised innovation squared zᵀ S⁻¹ z of the position update (χ²(3) if consistent).
    pub nis: f64,
}

/// A measurement linearised at the current estimate: the innovation (predicted minus
/// measured value), the Jacobian of the prediction with respect to the navigation errors
/// (δr, δv, φ) and to the residual error of each sensor channel (gyro x, y, z, accel x, y, z;
/// a channel's column is spread over its states by their coefficients: 1 for a bias, the
/// rate for a scale factor), and the σ of each row (R = diag(σ²)).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measurement<const M: usize> {
    pub innovation: SVector<f64, M>,
    pub h_nav: SMatrix<f64, M, 9>,
    pub h_channel: SMatrix<f64, M, 6>,
    pub sd: SVector<f64, M>,
}

/// How many constraint updates a run applied.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ConstraintCounts {
    pub nhc: usize,
    pub zupt: usize,
    pub zaru: usize,
}

impl std::ops::AddAssign for ConstraintCounts {
    fn add_assign(&mut self, o: Self) {
        self.nhc += o.nhc;
        self.zupt += o.zupt;
        self.zaru += o.zaru;
    }
}

/// A filter run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EkfSolution {
    pub epochs: Vec<EkfEpoch>,
    pub updates: Vec<UpdateRecord>,
    /// Fixes not used because they fell inside an outage window.
    pub withheld_fixes: usize,
    /// Constraint updates applied.
    pub constraint_updates: ConstraintCounts,
}

/// The covariance in blocks: navigation (9 × 9), cross (9 × m, by columns), sensor (m × m,
/// column-major, kept symmetric).
#[derive(Clone, Debug)]
struct Covariance {
    m: usize,
    a: Mat9,
    b: Vec<Vec9>,
    s: Vec<f64>,
}

impl Covariance {
    fn to_dense(&self) -> DMatrix<f64> {
        let n = NAV_STATES + self.m;
        let mut p = DMatrix::zeros(n, n);
        p.view_mut((0, 0), (9, 9)).copy_from(&self.a);
        for (j, col) in self.b.iter().enumerate() {
            for i in 0..9 {
                p[(i, 9 + j)] = col[i];
                p[(9 + j, i)] = col[i];
            }
        }
        for j in 0..self.m {
            for i in 0..self.m {
                p[(9 + i, 9 + j)] = self.s[j * self.m + i];
            }
        }
        p
    }

    #[cfg(test)]
    fn assign_dense(&mut self, p: &DMatrix<f64>) {
        self.a.copy_from(&p.view((0, 0), (9, 9)));
        for (j, col) in self.b.iter_mut().enumerate() {
            for i in 0..9 {
                col[i] = p[(i, 9 + j)];
            }
        }
        for j in 0..self.m {
            for i in 0..self.m {
                self.s[j * self.m + i] = p[(9 + i, 9 + j)];
            }
        }
    }
}

/// Per-state quantities of the sensor block that depend only on Δt, cached for the last Δt.
#[derive(Clone, Debug)]
struct TransitionCache {
    dt_bits: u64,
    phi: Vec<f64>,
    q: Vec<f64>,
}

/// The filter, for driving epoch by epoch; [`run`] is the usual entry point.
#[derive(Clone, Debug)]
pub struct Ekf {
    model: ErrorModel,
    config: EkfConfig,
    nav: NavState,
    time_s: f64,
    epoch: usize,
    /// Sensor-state estimates x̂.
    x: Vec<f64>,
    cov: Covariance,
    /// Channel and feed of each sensor state.
    channel: Vec<usize>,
    feed: Vec<Feed>,
    /// Coefficient of each sensor state in its channel's sum (1, the rate, or 0).
    coef: Vec<f64>,
    ramps: Vec<(usize, usize)>,
    cache: TransitionCache,
    /// The previous compensated increment (for the two-sample terms).
    prev: Option<ImuIncrement>,
    /// Compensated body rate of the last interval [rad/s].
    last_rate_b: Vector3<f64>,
    /// Sum of the compensated Δθ [rad] and of Δt [s] since the last constraint update.
    rate_sum_rad: Vector3<f64>,
    rate_dt_s: f64,
    /// C_b^v of the NHC's mounting (identity without an NHC).
    nhc_c_bv: Matrix3<f64>,
    /// Earliest times of the next NHC and ZUPT updates [s].
    next_nhc_s: f64,
    next_zupt_s: f64,
    // Scratch buffers of the propagation.
    u: Vec<f64>,
    y: Vec<Vec9>,
}

impl Ekf {
    /// A filter at time `time_s` [s] from `init`, with layout `model` and `config`.
    ///
    /// # Errors
    /// [`EkfError::Config`] for non-positive or non-finite initial σ of the navigation
    /// states, a sensor-estimate vector of the wrong length, or a bad configuration.
    pub fn new(
        model: &ErrorModel,
        config: &EkfConfig,
        init: &Initialisation,
        time_s: f64,
    ) -> Result<Self, EkfError> {
        let bad = |what: &str, v: &[f64]| {
            if v.iter().all(|x| x.is_finite() && *x > 0.0) {
                Ok(())
            } else {
                Err(EkfError::Config(format!(
                    "{what} {v:?} must be positive and finite"
                )))
            }
        };
        bad("initial position σ", &init.pos_sd_ned_m)?;
        bad("initial velocity σ", &init.vel_sd_ned_m_s)?;
        bad("initial attitude σ", &init.att_sd_rpy_rad)?;
        bad("default GNSS position σ", &config.default_pos_sd_ned_m)?;
        if config.velocity_update {
            bad("GNSS velocity σ", &config.vel_sd_ned_m_s)?;
        }
        if !(config.time_tolerance_s.is_finite() && config.time_tolerance_s >= 0.0) {
            return Err(EkfError::Config(format!(
                "time tolerance {} s",
                config.time_tolerance_s
            )));
        }
        if !(config.output.interval_s.is_finite() && config.output.interval_s >= 0.0) {
            return Err(EkfError::Config(format!(
                "output interval {} s",
                config.output.interval_s
            )));
        }
        config
            .constraints
            .validate()
            .map_err(|e| EkfError::Config(e.to_string()))?;
        if config.lever_arm_b_m.iter().any(|x| !x.is_finite())
            || !time_s.is_finite()
            || !nav_is_finite(&init.state)
        {
            return Err(EkfError::Config(
                "lever arm, start time and initial state must be finite".into(),
            ));
        }
        let m = model.n_sensor_states();
        let x = match &init.sensor_estimates {
            None => vec![0.0; m],
            Some(v) if v.len() == m && v.iter().all(|x| x.is_finite()) => v.clone(),
            Some(v) => {
                return Err(EkfError::Config(format!(
                    "{} finite initial sensor estimates expected, got {}",
                    m,
                    v.len()
                )));
            }
        };
        let mut a = Mat9::zeros();
        for i in 0..3 {
            a[(POS + i, POS + i)] = init.pos_sd_ned_m[i].powi(2);
            a[(VEL + i, VEL + i)] = init.vel_sd_ned_m_s[i].powi(2);
        }
        let m_euler = euler_to_phi_map(&init.state);
        let d = Matrix3::from_diagonal(&Vector3::from(init.att_sd_rpy_rad.map(|s| s * s)));
        a.fixed_view_mut::<3, 3>(ATT, ATT)
            .copy_from(&(m_euler * d * m_euler.transpose()));
        let mut s = vec![0.0; m * m];
        for (i, st) in model.states().iter().enumerate() {
            s[i * m + i] = st.initial_sd * st.initial_sd;
        }
        let mut b = vec![Vec9::zeros(); m];
        if let Some(c) = &init.coupling {
            let g = &c.nav_per_sensor_state;
            if g.len() != m || g.iter().flatten().any(|x| !x.is_finite()) {
                return Err(EkfError::Config(format!(
                    "the initial coupling needs {m} finite columns, got {}",
                    g.len()
                )));
            }
            for (i, col) in g.iter().enumerate() {
                let col = Vec9::from_column_slice(col);
                let var = s[i * m + i];
                b[i] = col * var;
                a += col * col.transpose() * var;
            }
        }
        let states = model.states();
        let feed: Vec<Feed> = states.iter().map(|s| s.feed()).collect();
        let coef = feed
            .iter()
            .map(|f| if *f == Feed::Bias { 1.0 } else { 0.0 })
            .collect();
        Ok(Self {
            model: model.clone(),
            config: *config,
            nav: init.state,
            time_s,
            epoch: 0,
            x,
            cov: Covariance { m, a, b, s },
            channel: states.iter().map(|s| s.channel).collect(),
            feed,
            coef,
            ramps: model.ramps(),
            cache: TransitionCache {
                dt_bits: f64::NAN.to_bits(),
                phi: vec![1.0; m],
                q: vec![0.0; m],
            },
            prev: None,
            last_rate_b: Vector3::zeros(),
            rate_sum_rad: Vector3::zeros(),
            rate_dt_s: 0.0,
            nhc_c_bv: config.constraints.nhc.map_or_else(Matrix3::identity, |n| {
                super::constraints::body_to_vehicle(&n.vehicle_rpy_rad)
            }),
            next_nhc_s: f64::NEG_INFINITY,
            next_zupt_s: f64::NEG_INFINITY,
            u: vec![0.0; 6 * m],
            y: vec![Vec9::zeros(); m],
        })
    }

    /// The navigation state.
    pub fn nav(&self) -> &NavState {
        &self.nav
    }

    /// The filter time [s].
    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    /// The current IMU epoch index: that of the last increment propagated (after the first
    /// part of a split interval, the epoch whose interval is being crossed).
    pub fn epoch(&self) -> usize {
        self.epoch
    }

    /// The sensor-state estimates x̂.
    pub fn sensor_estimates(&self) -> &[f64] {
        &self.x
    }

    /// The full covariance (9 + m square).
    pub fn covariance(&self) -> DMatrix<f64> {
        self.cov.to_dense()
    }

    /// Per-axis bias and scale-factor estimates (see [`EkfEpoch::bias`]).
    pub fn channel_errors(&self) -> ([f64; 6], [f64; 6]) {
        self.model.channel_errors(&self.x)
    }

    /// The increment compensated with the current sensor estimates.
    pub fn compensate(&self, raw: &ImuIncrement) -> ImuIncrement {
        let (bias, scale) = self.channel_errors();
        let mut out = *raw;
        for i in 0..3 {
            out.dtheta_rad[i] = (raw.dtheta_rad[i] - bias[i] * raw.dt_s) / (1.0 + scale[i]);
            out.dvel_m_s[i] = (raw.dvel_m_s[i] - bias[3 + i] * raw.dt_s) / (1.0 + scale[3 + i]);
        }
        out
    }

    /// Sets the previous (raw) increment used by the two-sample terms of the next step, as
    /// for the first increment of a log, which only precedes the first step.
    pub fn set_previous_increment(&mut self, raw: &ImuIncrement) {
        self.prev = Some(self.compensate(raw));
    }

    /// Propagates state and covariance over the raw increment `raw` (all or part of the
    /// interval of IMU epoch `epoch`), which must start at the filter time (within the time
    /// tolerance).
    fn propagate_inner(&mut self, raw: &ImuIncrement, epoch: usize) -> Result<(), EkfError> {
        let start = raw.time_s - raw.dt_s;
        let tol = self.config.time_tolerance_s.max(1e-9 * raw.time_s.abs());
        if !(raw.dt_s.is_finite() && raw.dt_s > 0.0 && (start - self.time_s).abs() <= tol) {
            return Err(EkfError::InvalidIncrement {
                epoch,
                time_s: raw.time_s,
                reason: format!(
                    "interval ({start}, {}] does not continue from t = {} s",
                    raw.time_s, self.time_s
                ),
            });
        }
        if !(raw.dtheta_rad.iter().all(|x| x.is_finite())
            && raw.dvel_m_s.iter().all(|x| x.is_finite()))
        {
            return Err(EkfError::InvalidIncrement {
                epoch,
                time_s: raw.time_s,
                reason: "increment is not finite".into(),
            });
        }
        let cur = self.compensate(raw);
        let prev = self.prev.unwrap_or(cur);
        let dt = cur.dt_s;
        let w_b = cur.dtheta_rad / dt;
        let f_b = cur.dvel_m_s / dt;
        // Covariance with the previous epoch's PVA.
        self.propagate_covariance(dt, &w_b, &f_b);
        self.nav = propagate(&self.nav, &prev, &cur);
        // Sensor estimates follow their deterministic dynamics.
        for (x, phi) in self.x.iter_mut().zip(&self.cache.phi) {
            *x *= phi;
        }
        for &(d, s) in &self.ramps {
            self.x[d] += dt * self.x[s];
        }
        self.rate_sum_rad += cur.dtheta_rad;
        self.rate_dt_s += dt;
        self.prev = Some(cur);
        self.last_rate_b = w_b;
        self.time_s = raw.time_s;
        self.epoch = epoch;
        self.check(epoch, raw.time_s)
    }

    /// Propagates over the raw increment `raw` (one IMU epoch).
    ///
    /// # Errors
    /// [`EkfError::InvalidIncrement`] when `raw` does not continue from the filter time or is
    /// not finite, [`EkfError::Divergence`] when the result is not finite or P loses its
    /// positive diagonal.
    pub fn propagate(&mut self, raw: &ImuIncrement) -> Result<(), EkfError> {
        self.propagate_inner(raw, self.epoch + 1)
    }

    fn update_cache(&mut self, dt: f64) {
        if self.cache.dt_bits == dt.to_bits() {
            return;
        }
        for (i, st) in self.model.states().iter().enumerate() {
            self.cache.phi[i] = st.transition(dt);
            self.cache.q[i] = st.noise(dt);
        }
        self.cache.dt_bits = dt.to_bits();
    }

    /// P ← Φ P Φᵀ + Q over `dt` with compensated body rate `w_b` and specific force `f_b`, in
    /// blocks (see the module docs).
    fn propagate_covariance(&mut self, dt: f64, w_b: &Vector3<f64>, f_b: &Vector3<f64>) {
        self.update_cache(dt);
        let c_bn = *self.nav.att.to_rotation_matrix().matrix();
        let f = nav_jacobian(&self.nav, &c_bn, f_b);
        let phi_nn = Mat9::identity() + f * dt;
        let c_dt = c_bn * dt;
        let m = self.cov.m;
        // Channel-sum coefficients (scale factors: the rate of their axis).
        for j in 0..m {
            if self.feed[j] == Feed::Scale {
                let c = self.channel[j];
                self.coef[j] = if c < 3 { w_b[c] } else { f_b[c - 3] };
            }
        }
        // U = T S (6 × m, row c at u[c m ..]), V = T Bᵀ (6 × 9).
        let u = &mut self.u;
        u.fill(0.0);
        let mut v = [Vec9::zeros(); 6];
        for j in 0..m {
            let k = self.coef[j];
            if k == 0.0 {
                continue;
            }
            let c = self.channel[j];
            let col = &self.cov.s[j * m..(j + 1) * m];
            for (ui, si) in u[c * m..(c + 1) * m].iter_mut().zip(col) {
                *ui += k * si;
            }
            v[c] += self.cov.b[j] * k;
        }
        // Y = Φ_nn B + G U (column k: the nav-sensor cross covariance after the step, before
        // the sensor transition).
        for k in 0..m {
            let g = Vector3::new(u[k], u[m + k], u[2 * m + k]);
            let a = Vector3::new(u[3 * m + k], u[4 * m + k], u[5 * m + k]);
            let mut yk = phi_nn * self.cov.b[k];
            let dv = c_dt * a;
            let dphi = c_dt * g;
            yk[3] += dv[0];
            yk[4] += dv[1];
            yk[5] += dv[2];
            yk[6] -= dphi[0];
            yk[7] -= dphi[1];
            yk[8] -= dphi[2];
            self.y[k] = yk;
        }
        // X = Φ_nn A + G V.
        let mut x = phi_nn * self.cov.a;
        {
            let mut vg = SMatrix::<f64, 3, 9>::zeros();
            let mut va = SMatrix::<f64, 3, 9>::zeros();
            for i in 0..3 {
                vg.set_row(i, &v[i].transpose());
                va.set_row(i, &v[3 + i].transpose());
            }
            let dv = c_dt * va;
            let dphi = c_dt * vg;
            for r in 0..3 {
                for col in 0..9 {
                    x[(3 + r, col)] += dv[(r, col)];
                    x[(6 + r, col)] -= dphi[(r, col)];
                }
            }
        }
        // A' = X Φ_nnᵀ + (Y Tᵀ) Gᵀ.
        let mut a_new = x * phi_nn.transpose();
        {
            let mut zg = SMatrix::<f64, 9, 3>::zeros();
            let mut za = SMatrix::<f64, 9, 3>::zeros();
            for j in 0..m {
                let k = self.coef[j];
                if k == 0.0 {
                    continue;
                }
                let c = self.channel[j];
                if c < 3 {
                    let mut col = zg.column_mut(c);
                    col += self.y[j] * k;
                } else {
                    let mut col = za.column_mut(c - 3);
                    col += self.y[j] * k;
                }
            }
            let ct = c_dt.transpose();
            let dv = za * ct;
            let dphi = zg * ct;
            for r in 0..9 {
                for col in 0..3 {
                    a_new[(r, 3 + col)] += dv[(r, col)];
                    a_new[(r, 6 + col)] -= dphi[(r, col)];
                }
            }
        }
        // Navigation process noise from the white sensor noise.
        let qa = Matrix3::from_diagonal(&Vector3::new(
            self.model.white_psd(3),
            self.model.white_psd(4),
            self.model.white_psd(5),
        ));
        let qg = Matrix3::from_diagonal(&Vector3::new(
            self.model.white_psd(0),
            self.model.white_psd(1),
            self.model.white_psd(2),
        ));
        let qv = c_bn * qa * c_bn.transpose() * dt;
        let qp = c_bn * qg * c_bn.transpose() * dt;
        for r in 0..3 {
            for col in 0..3 {
                a_new[(VEL + r, VEL + col)] += qv[(r, col)];
                a_new[(ATT + r, ATT + col)] += qp[(r, col)];
            }
        }
        self.cov.a = (a_new + a_new.transpose()) * 0.5;
        // B' = Y Φ_ssᵀ.
        let phi_s = &self.cache.phi;
        for ((b, y), phi) in self.cov.b.iter_mut().zip(&self.y).zip(phi_s) {
            *b = y * *phi;
        }
        for &(d, s) in &self.ramps {
            let add = self.cov.b[s] * dt;
            self.cov.b[d] += add;
        }
        // S' = Φ_ss S Φ_ssᵀ + Q_s.
        let s = &mut self.cov.s;
        for (col, pj) in s.chunks_exact_mut(m.max(1)).zip(phi_s) {
            for (sij, pi) in col.iter_mut().zip(phi_s) {
                *sij *= pi * pj;
            }
        }
        for &(d, sl) in &self.ramps {
            for k in 0..m {
                s[k * m + d] += dt * s[k * m + sl];
            }
            for i in 0..m {
                s[d * m + i] += dt * s[sl * m + i];
            }
        }
        for (j, q) in self.cache.q.iter().enumerate() {
            s[j * m + j] += q;
        }
    }

    /// Divergence check (see the module docs).
    fn check(&self, epoch: usize, time_s: f64) -> Result<(), EkfError> {
        let diverged = |reason: String| EkfError::Divergence {
            epoch,
            time_s,
            reason,
        };
        if !nav_is_finite(&self.nav) || self.x.iter().any(|x| !x.is_finite()) {
            return Err(diverged("the state is not finite".into()));
        }
        for i in 0..NAV_STATES {
            let p = self.cov.a[(i, i)];
            if !(p.is_finite() && p > 0.0) {
                return Err(diverged(format!(
                    "navigation covariance P[{i},{i}] = {p:e} is not positive and finite"
                )));
            }
        }
        let m = self.cov.m;
        for j in 0..m {
            let p = self.cov.s[j * m + j];
            if !(p.is_finite() && p >= 0.0) {
                return Err(diverged(format!(
                    "sensor covariance of state {} ({}) = {p:e} is negative or not finite",
                    NAV_STATES + j,
                    self.model.states()[j].label()
                )));
            }
        }
        // A NaN or an overflow anywhere in the cross block shows in its sum.
        if !self.cov.b.iter().map(|c| c.sum()).sum::<f64>().is_finite() {
            return Err(diverged("cross covariance is not finite".into()));
        }
        Ok(())
    }

    /// The GNSS position update with the fix `fix` (antenna position), at the filter time.
    /// Returns the record of the update.
    ///
    /// # Errors
    /// [`EkfError::InvalidMeasurement`] for a non-finite position or σ (or a negative σ),
    /// [`EkfError::Divergence`] when the innovation covariance is not positive definite or
    /// the result is not finite.
    pub fn update_position(&mut self, fix: &Fix) -> Result<UpdateRecord, EkfError> {
        let epoch = self.epoch;
        let invalid = |reason: String| EkfError::InvalidMeasurement {
            epoch,
            time_s: fix.time_s,
            reason,
        };
        if !(fix.lat_rad.is_finite() && fix.lon_rad.is_finite() && fix.height_m.is_finite()) {
            return Err(invalid(format!(
                "position ({}, {}, {}) is not finite",
                fix.lat_rad, fix.lon_rad, fix.height_m
            )));
        }
        let sd = fix.sd_ned_m.unwrap_or(self.config.default_pos_sd_ned_m);
        if sd.iter().any(|s| !(s.is_finite() && *s >= 0.0)) {
            return Err(invalid(format!(
                "position σ {sd:?} m is negative or not finite"
            )));
        }
        let c_bn = *self.nav.att.to_rotation_matrix().matrix();
        let lever = c_bn * Vector3::from(self.config.lever_arm_b_m);
        let pos = &self.nav.pos;
        let (rm, rn) = radii(pos.lat_rad);
        let dlon = super::attitude::wrap_pi(pos.lon_rad - fix.lon_rad);
        let z = Vector3::new(
            (pos.lat_rad - fix.lat_rad) * (rm + pos.height_m),
            dlon * (rn + pos.height_m) * pos.lat_rad.cos(),
            -(pos.height_m - fix.height_m),
        ) + lever;
        let mut h_nav = SMatrix::<f64, 3, 9>::zeros();
        h_nav
            .fixed_view_mut::<3, 3>(0, POS)
            .copy_from(&Matrix3::identity());
        h_nav
            .fixed_view_mut::<3, 3>(0, ATT)
            .copy_from(&skew(&lever));
        let nis = self.update(
            &Measurement {
                innovation: z,
                h_nav,
                h_channel: SMatrix::zeros(),
                sd: Vector3::from(sd),
            },
            fix.time_s,
        )?;
        Ok(UpdateRecord {
            time_s: fix.time_s,
            epoch,
            innovation_ned_m: z.into(),
            nis,
        })
    }

    /// The GNSS velocity update with the antenna velocity `vel_ned_m_s` [m/s] of σ
    /// `sd_ned_m_s`, at the filter time `time_s`; returns the NIS.
    ///
    /// # Errors
    /// As [`Ekf::update_position`].
    pub fn update_velocity(
        &mut self,
        time_s: f64,
        vel_ned_m_s: [f64; 3],
        sd_ned_m_s: [f64; 3],
    ) -> Result<f64, EkfError> {
        let epoch = self.epoch;
        if vel_ned_m_s.iter().any(|v| !v.is_finite())
            || sd_ned_m_s.iter().any(|s| !(s.is_finite() && *s >= 0.0))
        {
            return Err(EkfError::InvalidMeasurement {
                epoch,
                time_s,
                reason: format!("velocity {vel_ned_m_s:?} ± {sd_ned_m_s:?} m/s is not valid"),
            });
        }
        let (v_ant, h_nav, h_channel) =
            antenna_velocity(&self.nav, &self.last_rate_b, &self.config.lever_arm_b_m);
        self.update(
            &Measurement {
                innovation: v_ant - Vector3::from(vel_ned_m_s),
                h_nav,
                h_channel,
                sd: Vector3::from(sd_ned_m_s),
            },
            time_s,
        )
    }

    /// The mean compensated body rate since the last constraint update [rad/s] (the last
    /// interval's rate if none has passed).
    fn mean_rate_since_constraint(&self) -> Vector3<f64> {
        if self.rate_dt_s > 0.0 {
            self.rate_sum_rad / self.rate_dt_s
        } else {
            self.last_rate_b
        }
    }

    /// The land-vehicle constraints due at the filter time (see
    /// [`crate::nav::constraints`]): inside a standstill (`standstill`) the ZUPT and, if
    /// configured, the ZARU; otherwise the NHC; each at most once per its interval. Returns
    /// which were applied.
    ///
    /// # Errors
    /// As [`Ekf::update_position`].
    pub fn apply_constraints(&mut self, standstill: bool) -> Result<ConstraintCounts, EkfError> {
        let mut done = ConstraintCounts::default();
        let now = self.time_s;
        let tol = self.config.time_tolerance_s;
        let c = self.config.constraints;
        let w_b = self.mean_rate_since_constraint();
        if standstill && let Some(z) = c.zupt {
            if now + tol >= self.next_zupt_s {
                let m = super::constraints::zero_velocity(&self.nav, z.vel_sd_m_s);
                self.update(&m, now)?;
                done.zupt += 1;
                if let Some(sd) = z.rate_sd_rad_s {
                    let m = super::constraints::zero_rate(&self.nav, &w_b, sd);
                    self.update(&m, now)?;
                    done.zaru += 1;
                }
                self.next_zupt_s = now + z.interval_s;
            }
        } else if let Some(n) = c.nhc
            && now + tol >= self.next_nhc_s
        {
            let m = super::constraints::nhc_mounted(&self.nav, &w_b, &n, &self.nhc_c_bv);
            self.update(&m, now)?;
            done.nhc += 1;
            self.next_nhc_s = now + n.interval_s;
        }
        if done != ConstraintCounts::default() {
            self.rate_sum_rad = Vector3::zeros();
            self.rate_dt_s = 0.0;
        }
        Ok(done)
    }

    /// Joseph-form update with the linearised measurement `m` (innovation = H δx + noise,
    /// H = [h_nav, h_channel T], R = diag(σ²)) and feedback; returns the NIS.
    ///
    /// Evaluated on the covariance blocks without dense products: with U = P Hᵀ over the
    /// non-zero columns of H, S = H U + R, K = U S⁻¹, L Hᵀ = U − K (S − R) for
    /// L = (I − KH) P, the Joseph form P⁺ = (I − KH) P (I − KH)ᵀ + K R Kᵀ
    /// = P − K (U − R K)ᵀ − (L Hᵀ) Kᵀ costs O(n² M) for n states; its upper triangle is
    /// computed and mirrored.
    fn update<const M: usize>(&mut self, m: &Measurement<M>, time_s: f64) -> Result<f64, EkfError> {
        let epoch = self.epoch;
        let diverged = |reason: String| EkfError::Divergence {
            epoch,
            time_s,
            reason,
        };
        let ms = self.cov.m;
        let n = NAV_STATES + ms;
        // The non-zero columns of H: navigation states, and sensor states j (column 9 + j).
        let nonzero = |c: &SVector<f64, M>| c.iter().any(|x| *x != 0.0);
        let nav_cols: Vec<(usize, SVector<f64, M>)> = (0..NAV_STATES)
            .map(|j| (j, m.h_nav.column(j).into_owned()))
            .filter(|(_, c)| nonzero(c))
            .collect();
        let sensor_cols: Vec<(usize, SVector<f64, M>)> = (0..ms)
            .filter(|&j| self.coef[j] != 0.0)
            .map(|j| (j, m.h_channel.column(self.channel[j]) * self.coef[j]))
            .filter(|(_, c)| nonzero(c))
            .collect();
        // U = P Hᵀ, column of H by column, from the blocks (contiguous columns of P:
        // navigation column c is a's column c over the cross columns' entry c; sensor column
        // j is the cross column b[j] over s's column j).
        let (a, b, sb) = (&self.cov.a, &self.cov.b, &self.cov.s);
        let mut u = vec![SVector::<f64, M>::zeros(); n];
        for (c, h) in &nav_cols {
            for (ui, p) in u.iter_mut().zip(a.column(*c).iter()) {
                *ui += h * *p;
            }
            for (ui, col) in u[NAV_STATES..].iter_mut().zip(b) {
                *ui += h * col[*c];
            }
        }
        for (j, h) in &sensor_cols {
            for (ui, p) in u.iter_mut().zip(b[*j].iter()) {
                *ui += h * *p;
            }
            for (ui, p) in u[NAV_STATES..].iter_mut().zip(&sb[j * ms..(j + 1) * ms]) {
                *ui += h * *p;
            }
        }
        let rd = m.sd.map(|x| x * x);
        let r = SMatrix::<f64, M, M>::from_diagonal(&rd);
        let mut s = r;
        for (c, h) in &nav_cols {
            s += h * u[*c].transpose();
        }
        for (j, h) in &sensor_cols {
            s += h * u[NAV_STATES + j].transpose();
        }
        let s = (s + s.transpose()) * 0.5;
        let Some(chol) = s.cholesky() else {
            return Err(diverged(format!(
                "innovation covariance is not positive definite: {s}"
            )));
        };
        let s_inv = chol.inverse();
        let k: Vec<SVector<f64, M>> = u.iter().map(|ui| s_inv * ui).collect();
        let s_minus_r = s - r;
        // Row i of L Hᵀ, and w_j = U_j − R K_j: P⁺_ij = P_ij − K_i·w_j − (L Hᵀ)_i·K_j.
        let lh: Vec<SVector<f64, M>> = u
            .iter()
            .zip(&k)
            .map(|(ui, ki)| ui - s_minus_r * ki)
            .collect();
        let w: Vec<SVector<f64, M>> = u
            .iter()
            .zip(&k)
            .map(|(uj, kj)| uj - kj.component_mul(&rd))
            .collect();
        let cov = &mut self.cov;
        let (kn, ks) = k.split_at(NAV_STATES);
        let (wn, ws) = w.split_at(NAV_STATES);
        let (ln, ls) = lh.split_at(NAV_STATES);
        for j in 0..NAV_STATES {
            for i in 0..=j {
                let v = cov.a[(i, j)] - kn[i].dot(&wn[j]) - ln[i].dot(&kn[j]);
                cov.a[(i, j)] = v;
                cov.a[(j, i)] = v;
            }
        }
        for ((col, kj), wj) in cov.b.iter_mut().zip(ks).zip(ws) {
            for ((x, ki), li) in col.iter_mut().zip(kn).zip(ln) {
                *x -= ki.dot(wj) + li.dot(kj);
            }
        }
        // The sensor block: the upper triangle column by column, then mirrored.
        for (j, (kj, wj)) in ks.iter().zip(ws).enumerate() {
            let col = &mut cov.s[j * ms..j * ms + j + 1];
            for ((x, ki), li) in col.iter_mut().zip(ks).zip(ls) {
                *x -= ki.dot(wj) + li.dot(kj);
            }
        }
        for j in 0..ms {
            for l in 0..j {
                cov.s[l * ms + j] = cov.s[j * ms + l];
            }
        }
        let nis = m.innovation.dot(&(s_inv * m.innovation));
        let dx = DVector::from_iterator(n, k.iter().map(|ki| ki.dot(&m.innovation)));
        self.feedback(&dx);
        self.check(epoch, time_s)?;
        if !nis.is_finite() {
            return Err(diverged("innovation is not finite".into()));
        }
        Ok(nis)
    }

    /// Closed-loop correction with the error estimate `dx`, after which δx = 0.
    fn feedback(&mut self, dx: &DVector<f64>) {
        let pos = self.nav.pos;
        let (rm, rn) = radii(pos.lat_rad);
        let lat = pos.lat_rad - dx[POS] / (rm + pos.height_m);
        let lon = pos.lon_rad - dx[POS + 1] / ((rn + pos.height_m) * pos.lat_rad.cos());
        let h = pos.height_m + dx[POS + 2];
        self.nav.pos = Geodetic::new(lat, lon, h);
        self.nav.vel_ned_m_s -= Vector3::new(dx[VEL], dx[VEL + 1], dx[VEL + 2]);
        let phi = Vector3::new(dx[ATT], dx[ATT + 1], dx[ATT + 2]);
        self.nav.att =
            UnitQuaternion::new_normalize((quat_from_rotvec(&phi) * self.nav.att).into_inner());
        for (x, d) in self.x.iter_mut().zip(dx.iter().skip(NAV_STATES)) {
            *x += d;
        }
    }

    /// The output record of the current epoch.
    pub fn record(&self, gnss_updated: bool, in_outage: bool) -> EkfEpoch {
        let a = &self.cov.a;
        let (bias, scale) = self.channel_errors();
        let m = self.cov.m;
        let mut bias_var = [0.0; 6];
        for (c, var) in bias_var.iter_mut().enumerate() {
            let r = self.model.channel_range(c);
            for i in r.clone() {
                if self.feed[i] != Feed::Bias {
                    continue;
                }
                for j in r.clone() {
                    if self.feed[j] == Feed::Bias {
                        *var += self.cov.s[j * m + i];
                    }
                }
            }
        }
        EkfEpoch {
            time_s: self.time_s,
            epoch: self.epoch,
            state: self.nav,
            pos_cov_ned_m2: a.fixed_view::<3, 3>(POS, POS).into_owned(),
            vel_sd_ned_m_s: std::array::from_fn(|i| a[(VEL + i, VEL + i)].sqrt()),
            att_cov_rad2: a.fixed_view::<3, 3>(ATT, ATT).into_owned(),
            bias,
            bias_sd: bias_var.map(|v| v.max(0.0).sqrt()),
            scale,
            gnss_updated,
            in_outage,
            sensor_states: self.config.output.sensor_states.then(|| self.x.clone()),
        }
    }
}

/// The antenna velocity v + C_b^n (ω_ib^b × ℓ) − ω_in^n × (C_b^n ℓ) [m/s] at `nav` with body
/// rate `w_b` [rad/s] and lever arm `lever_b_m`, with its Jacobians: the navigation part
/// [0, I, (C (ω × ℓ))× − (ω_in ×)(C ℓ ×)] and the per-channel part (gyro channels
/// −C_b^n (ℓ ×), accelerometer channels 0) for the residual sensor errors.
fn antenna_velocity(
    nav: &NavState,
    w_b: &Vector3<f64>,
    lever_b_m: &[f64; 3],
) -> (Vector3<f64>, SMatrix<f64, 3, 9>, SMatrix<f64, 3, 6>) {
    let c_bn = *nav.att.to_rotation_matrix().matrix();
    let lever_b = Vector3::from(*lever_b_m);
    let lever = c_bn * lever_b;
    let pos = &nav.pos;
    let (rm, rn) = radii(pos.lat_rad);
    let v = nav.vel_ned_m_s;
    let (s, c) = pos.lat_rad.sin_cos();
    let w_in = Vector3::new(
        WGS84_OMEGA_IE_RAD_S * c + v.y / (rn + pos.height_m),
        -v.x / (rm + pos.height_m),
        -WGS84_OMEGA_IE_RAD_S * s - v.y * s / c / (rn + pos.height_m),
    );
    let rot = c_bn * w_b.cross(&lever_b);
    let v_ant = v + rot - w_in.cross(&lever);
    let mut h_nav = SMatrix::<f64, 3, 9>::zeros();
    h_nav
        .fixed_view_mut::<3, 3>(0, VEL)
        .copy_from(&Matrix3::identity());
    h_nav
        .fixed_view_mut::<3, 3>(0, ATT)
        .copy_from(&(skew(&rot) - skew(&w_in) * skew(&lever)));
    let mut h6 = SMatrix::<f64, 3, 6>::zeros();
    h6.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&(-c_bn * skew(&lever_b)));
    (v_ant, h_nav, h6)
}

/// True when every component of the state is finite.
fn nav_is_finite(s: &NavState) -> bool {
    s.pos.lat_rad.is_finite()
        && s.pos.lon_rad.is_finite()
        && s.pos.height_m.is_finite()
        && s.vel_ned_m_s.iter().all(|v| v.is_finite())
        && s.att.coords.iter().all(|v| v.is_finite())
}

/// The map M from small Euler-angle errors (roll, pitch, yaw) to the n-frame rotation
/// vector at attitude `state.att`: the columns are the roll axis R_z(ψ) R_y(θ) x̂, the pitch
/// axis R_z(ψ) ŷ and the yaw axis ẑ, expressed in NED. (The sign relating it to φ does not
/// matter for a covariance.)
fn euler_to_phi_map(state: &NavState) -> Matrix3<f64> {
    let [_, pitch, yaw] = state.euler_rad();
    let (sp, cp) = pitch.sin_cos();
    let (sy, cy) = yaw.sin_cos();
    Matrix3::new(cy * cp, -sy, 0.0, sy * cp, cy, 0.0, -sp, 0.0, 1.0)
}

/// The 9 × 9 navigation block of the continuous system matrix F (KF-GINS), at `nav` with
/// C_b^n = `c_bn` and body specific force `f_b` [m/s²].
fn nav_jacobian(nav: &NavState, c_bn: &Matrix3<f64>, f_b: &Vector3<f64>) -> Mat9 {
    let lat = nav.pos.lat_rad;
    let h = nav.pos.height_m;
    let (s, c) = lat.sin_cos();
    let t = s / c;
    let (rm, rn) = radii_from_sin(s);
    let (rmh, rnh) = (rm + h, rn + h);
    let g = normal_gravity_from_sin2(s * s, h);
    let w = WGS84_OMEGA_IE_RAD_S;
    let v = nav.vel_ned_m_s;
    let (vn, ve, vd) = (v.x, v.y, v.z);
    let mut f = Mat9::zeros();
    // δṙ
    f[(0, 0)] = -vd / rmh;
    f[(0, 2)] = vn / rmh;
    f[(1, 0)] = ve * t / rnh;
    f[(1, 1)] = -(vd + vn * t) / rnh;
    f[(1, 2)] = ve / rnh;
    f[(0, 3)] = 1.0;
    f[(1, 4)] = 1.0;
    f[(2, 5)] = 1.0;
    // δv̇: F_vr
    f[(3, 0)] = -2.0 * ve * w * c / rmh - ve * ve / (rmh * rnh * c * c);
    f[(3, 2)] = vn * vd / (rmh * rmh) - ve * ve * t / (rnh * rnh);
    f[(4, 0)] = 2.0 * w * (vn * c - vd * s) / rmh + vn * ve / (rmh * rnh * c * c);
    f[(4, 2)] = (ve * vd + vn * ve * t) / (rnh * rnh);
    f[(5, 0)] = 2.0 * w * ve * s / rmh;
    f[(5, 2)] = -ve * ve / (rnh * rnh) - vn * vn / (rmh * rmh) + 2.0 * g / ((rm * rn).sqrt() + h);
    // F_vv
    f[(3, 3)] = vd / rmh;
    f[(3, 4)] = -2.0 * (w * s + ve * t / rnh);
    f[(3, 5)] = vn / rmh;
    f[(4, 3)] = 2.0 * w * s + ve * t / rnh;
    f[(4, 4)] = (vd + vn * t) / rnh;
    f[(4, 5)] = 2.0 * w * c + ve / rnh;
    f[(5, 3)] = -2.0 * vn / rmh;
    f[(5, 4)] = -2.0 * (w * c + ve / rnh);
    // (f^n ×)
    f.fixed_view_mut::<3, 3>(3, 6)
        .copy_from(&skew(&(c_bn * f_b)));
    // φ̇: F_φr, F_φv, −(ω_in ×)
    f[(6, 0)] = -w * s / rmh;
    f[(6, 2)] = ve / (rnh * rnh);
    f[(7, 2)] = -vn / (rmh * rmh);
    f[(8, 0)] = -w * c / rmh - ve / (rmh * rnh * c * c);
    f[(8, 2)] = -ve * t / (rnh * rnh);
    f[(6, 4)] = 1.0 / rnh;
    f[(7, 3)] = -1.0 / rmh;
    f[(8, 4)] = -t / rnh;
    let w_in = Vector3::new(w * c + ve / rnh, -vn / rmh, -w * s - ve * t / rnh);
    f.fixed_view_mut::<3, 3>(6, 6).copy_from(&(-skew(&w_in)));
    f
}

/// True when `t` lies in one of the windows (start < t ≤ end).
fn in_windows(windows: &[OutageWindow], t: f64) -> bool {
    windows.iter().any(|w| w.contains(t))
}

/// The GNSS side of [`run`]: the fixes, the next one to look at, the outage windows and
/// what has been done with them.
struct FixQueue<'a> {
    fixes: &'a [Fix],
    next: usize,
    outages: &'a [OutageWindow],
    tol: f64,
    velocity_update: bool,
    vel_sd: [f64; 3],
    updates: Vec<UpdateRecord>,
    withheld: usize,
}

impl FixQueue<'_> {
    /// Applies every pending fix with time ≤ filter time + tolerance: fixes earlier than the
    /// filter time by more than the tolerance are stale (before the start) and skipped,
    /// outage fixes are withheld. Returns whether an update happened.
    fn apply_due(&mut self, ekf: &mut Ekf) -> Result<bool, EkfError> {
        let mut updated = false;
        let now = ekf.time_s();
        while let Some(fix) = self.fixes.get(self.next) {
            if fix.time_s > now + self.tol {
                break;
            }
            self.next += 1;
            if fix.time_s < now - self.tol {
                continue;
            }
            if in_windows(self.outages, fix.time_s) {
                self.withheld += 1;
                continue;
            }
            self.updates.push(ekf.update_position(fix)?);
            if self.velocity_update
                && let Some(v) = fix.vel_ned_m_s
            {
                ekf.update_velocity(fix.time_s, v, self.vel_sd)?;
            }
            updated = true;
        }
        Ok(updated)
    }

    /// The next usable fix strictly inside (filter time, `end`), withholding outage fixes on
    /// the way.
    fn next_inside(&mut self, end: f64) -> Option<f64> {
        while let Some(fix) = self.fixes.get(self.next) {
            if fix.time_s >= end - self.tol {
                return None;
            }
            if in_windows(self.outages, fix.time_s) {
                self.next += 1;
                self.withheld += 1;
                continue;
            }
            return Some(fix.time_s);
        }
        None
    }
}

/// Runs the filter over `increments` (body FRD, raw), starting from `init` at the time of
/// the first increment (which only serves as the previous increment of the first step, as
/// in [`crate::nav::mechanization::run_increments`]), with the GNSS fixes of `gnss` (in
/// increasing time) except those inside `outages`. Fixes before the first increment are
/// ignored. No constraint is applied at standstill (see [`run_aided`]).
///
/// # Errors
/// See [`EkfError`]; the error names the IMU epoch and time where the run stopped.
pub fn run(
    model: &ErrorModel,
    config: &EkfConfig,
    init: &Initialisation,
    increments: &[ImuIncrement],
    gnss: &PositionLog,
    outages: &[OutageWindow],
) -> Result<EkfSolution, EkfError> {
    run_aided(model, config, init, increments, gnss, outages, &[])
}

/// [`run`] with the standstill intervals `standstill` (in increasing time, e.g. from
/// [`crate::nav::constraints::detect_standstill`]) for the ZUPT/ZARU of
/// `config.constraints`; the NHC applies outside them. Constraints are applied at IMU epochs
/// after any GNSS update there, inside outages too.
///
/// # Errors
/// As [`run`].
pub fn run_aided(
    model: &ErrorModel,
    config: &EkfConfig,
    init: &Initialisation,
    increments: &[ImuIncrement],
    gnss: &PositionLog,
    outages: &[OutageWindow],
    standstill: &[StandstillInterval],
) -> Result<EkfSolution, EkfError> {
    let Some(first) = increments.first() else {
        return Err(EkfError::Config("no IMU increments".into()));
    };
    let mut last = f64::NEG_INFINITY;
    for (i, fix) in gnss.fixes.iter().enumerate() {
        if !(fix.time_s.is_finite() && fix.time_s >= last) {
            return Err(EkfError::Config(format!(
                "GNSS fix {i} at t = {} s is not finite or not in increasing time",
                fix.time_s
            )));
        }
        last = fix.time_s;
    }
    let mut ekf = Ekf::new(model, config, init, first.time_s)?;
    ekf.set_previous_increment(first);
    let tol = config.time_tolerance_s;
    let out = config.output;
    let mut queue = FixQueue {
        fixes: &gnss.fixes,
        next: 0,
        outages,
        tol,
        velocity_update: config.velocity_update,
        vel_sd: config.vel_sd_ned_m_s,
        updates: Vec::new(),
        withheld: 0,
    };
    let mut epochs = Vec::new();
    let mut next_output = first.time_s;
    let mut emit = |ekf: &Ekf, updated: bool, last: bool, epochs: &mut Vec<EkfEpoch>| {
        let t = ekf.time_s();
        let in_outage = in_windows(outages, t);
        let due = out.interval_s == 0.0
            || t >= next_output - tol
            || (in_outage && out.every_epoch_in_outages)
            || last;
        if due {
            epochs.push(ekf.record(updated, in_outage));
        }
        if out.interval_s > 0.0 {
            while next_output <= t + tol {
                next_output += out.interval_s;
            }
        }
    };

    let mut counts = ConstraintCounts::default();
    let mut still = 0;
    let mut constrain = |ekf: &mut Ekf| -> Result<(), EkfError> {
        let t = ekf.time_s();
        while standstill.get(still).is_some_and(|s| s.end_s < t) {
            still += 1;
        }
        let at_rest = standstill.get(still).is_some_and(|s| s.contains(t));
        counts += ekf.apply_constraints(at_rest)?;
        Ok(())
    };
    let updated = queue.apply_due(&mut ekf)?;
    constrain(&mut ekf)?;
    emit(&ekf, updated, increments.len() == 1, &mut epochs);
    for (k, raw) in increments.iter().enumerate().skip(1) {
        let mut cur = *raw;
        let mut updated = false;
        // Fixes strictly inside the interval: split, propagate to the fix, update.
        while let Some(t_fix) = queue.next_inside(cur.time_s) {
            if t_fix <= ekf.time_s() + tol {
                // Due now (only possible after a split at an earlier fix).
                updated |= queue.apply_due(&mut ekf)?;
                continue;
            }
            let (a, b) = cur.split_at(t_fix);
            ekf.propagate_inner(&a, k)?;
            updated |= queue.apply_due(&mut ekf)?;
            cur = b;
        }
        ekf.propagate_inner(&cur, k)?;
        updated |= queue.apply_due(&mut ekf)?;
        constrain(&mut ekf)?;
        emit(&ekf, updated, k + 1 == increments.len(), &mut epochs);
    }
    Ok(EkfSolution {
        epochs,
        updates: queue.updates,
        withheld_fixes: queue.withheld,
        constraint_updates: counts,
    })
}

/// [`run`] on a rate log (gyro rad/s, accel m/s², body FRD), through
/// [`crate::nav::mechanization::increments_from_log`].
///
/// # Errors
/// As [`run`], plus [`EkfError::Imu`] for a log that cannot be turned into increments.
pub fn run_log(
    model: &ErrorModel,
    config: &EkfConfig,
    init: &Initialisation,
    log: &ImuLog,
    gnss: &PositionLog,
    outages: &[OutageWindow],
) -> Result<EkfSolution, EkfError> {
    let increments = super::mechanization::increments_from_log(log)?;
    run(model, config, init, &increments, gnss, outages)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::OnceLock;

    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, StandardNormal};

    use crate::nav::attitude::rotvec_from_quat;
    use crate::nav::constraints::NhcOptions;
    use crate::nav::error_model::{
        CHANNELS, LayoutOptions, ScaleFactorOptions, first_order_approximation,
    };
    use crate::nav::mechanization::increments_from_log;
    use crate::nav::outage::{EvalOptions, OutageReport, Reference, SolutionPoint, evaluate};
    use crate::sim::trajectory::{
        AxisError, GnssSpec, ImuErrors, ImuSampling, Segment, SimulatedDrive, TrajectorySpec,
        simulate_drive,
    };
    use crate::stochastic::process::Process;

    const DT: f64 = 0.005;
    const DEG_H: f64 = std::f64::consts::PI / 180.0 / 3600.0;
    const UG: f64 = 9.80665e-6;

    fn normal(rng: &mut ChaCha8Rng) -> f64 {
        StandardNormal.sample(rng)
    }

    fn start() -> Geodetic {
        Geodetic::from_degrees(30.528, 114.356, 22.0)
    }

    /// The true error model of channel `c` (per-sample parameters at 200 Hz) and its turn-on
    /// σ: an industrial MEMS IMU (ADIS16465 class), 3GM + WN + RW with correlation times a
    /// decade apart (5 s, 50 s, 500 s):
    /// gyro ARW 0.15 deg/√h, GMs 3, 2, 1.5 deg/h, RRW 2 deg/h/√h, turn-on 30 deg/h;
    /// accel VRW 0.05 m/s/√h, GMs 100, 60, 40 µg, AccRW 1 µg/√s (60 µg/√h), turn-on 3 mg.
    fn true_model(c: usize) -> (Vec<Process>, f64) {
        let (density, sd, rw, turn_on) = if c < 3 {
            (
                0.15 * std::f64::consts::PI / 180.0 / 60.0,
                [3.0, 2.0, 1.5].map(|x| x * DEG_H),
                2.0 * DEG_H / 60.0,
                30.0 * DEG_H,
            )
        } else {
            (
                0.05 / 60.0,
                [100.0, 60.0, 40.0].map(|x| x * UG),
                UG,
                3000.0 * UG,
            )
        };
        let model = vec![
            Process::white_noise_from_density(density, DT),
            Process::gauss_markov(1.0 / 5.0, sd[0] * sd[0], DT),
            Process::gauss_markov(1.0 / 50.0, sd[1] * sd[1], DT),
            Process::gauss_markov(1.0 / 500.0, sd[2] * sd[2], DT),
            Process::random_walk_from_coefficient(rw, DT),
        ];
        (model, turn_on)
    }

    /// `spec` at 200 Hz with the true model on every axis (turn-on biases drawn from `rng`),
    /// 1 Hz GNSS with σ 0.5, 0.5, 1.0 m at `lever` [m]: the drive, its increments and a
    /// perturbed start.
    fn simulated(
        spec: &TrajectorySpec,
        lever: [f64; 3],
        seed: u64,
        rng: &mut ChaCha8Rng,
    ) -> (SimulatedDrive, Vec<ImuIncrement>, Initialisation) {
        let axes = drawn_axes(rng);
        let gnss = GnssSpec {
            rate_hz: 1.0,
            sd_ned_m: [0.5, 0.5, 1.0],
            vel_sd_ned_m_s: None,
            lever_arm_b_m: lever,
            seed,
        };
        let drive = simulate_drive(
            spec,
            &ImuSampling::uniform(200.0),
            ImuErrors::Model { axes: &axes, seed },
            &gnss,
        )
        .unwrap();
        let increments = increments_from_log(&drive.imu).unwrap();
        let init = perturbed_initialisation(&drive.truth[0].state, rng);
        (drive, increments, init)
    }

    /// Three 60 s outages after 10 min of convergence, each over a turn.
    fn three_outages() -> Vec<OutageWindow> {
        [(610.0, 670.0), (1020.0, 1080.0), (1390.0, 1450.0)]
            .map(|(a, b)| OutageWindow::new(a, b).unwrap())
            .into()
    }

    /// The true-model (39-state) layout: the true models plus turn-on bias states.
    fn true_layout() -> ErrorModel {
        let models: [Vec<Process>; 6] = std::array::from_fn(|c| true_model(c).0);
        ErrorModel::new(
            &models,
            DT,
            &LayoutOptions::with_turn_on_bias(30.0 * DEG_H, 3000.0 * UG),
        )
        .unwrap()
    }

    /// The true model on every channel with a turn-on bias drawn from its σ.
    fn drawn_axes(rng: &mut ChaCha8Rng) -> Vec<AxisError> {
        CHANNELS
            .iter()
            .enumerate()
            .map(|(c, id)| {
                let (model, turn_on) = true_model(c);
                AxisError {
                    id: *id,
                    bias: turn_on * normal(rng),
                    model,
                }
            })
            .collect()
    }

    /// Initial σ: position as the GNSS, 0.05 m/s, roll and pitch 0.1°, yaw 2°.
    fn initial_sd() -> ([f64; 3], [f64; 3], [f64; 3]) {
        (
            [0.5, 0.5, 1.0],
            [0.05; 3],
            [0.1f64.to_radians(), 0.1f64.to_radians(), 2f64.to_radians()],
        )
    }

    /// `truth` with errors drawn from the initial σ.
    fn perturbed_initialisation(truth: &NavState, rng: &mut ChaCha8Rng) -> Initialisation {
        let (pos_ned_m, vel_ned_m_s, att_rpy_rad) = initial_sd();
        crate::nav::start::perturbed_truth(
            truth,
            &crate::nav::start::StartSd {
                pos_ned_m,
                vel_ned_m_s,
                att_rpy_rad,
            },
            rng,
        )
    }

    /// The 30-minute straight-with-turns drive at 200 Hz with the true model on every axis
    /// (turn-on biases drawn from their σ), 1 Hz GNSS with σ 0.5, 0.5, 1.0 m and a lever arm,
    /// three 60 s outages (after 10 min of convergence, each over a turn), and the three
    /// filters: extended (the true 3GM + WN + RW + turn-on bias, 39 states), standard (the
    /// true WN plus one equivalent GM per sensor, 15 states; see
    /// `error_model::equivalent_gauss_markov`) and WN only (9 states).
    struct Scenario {
        drive: SimulatedDrive,
        outages: Vec<OutageWindow>,
        extended: (EkfSolution, OutageReport),
        standard: (EkfSolution, OutageReport),
        wn_only: (EkfSolution, OutageReport),
    }

    fn scenario() -> &'static Scenario {
        static SCENARIO: OnceLock<Scenario> = OnceLock::new();
        SCENARIO.get_or_init(|| {
            let seed = 7;
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let lever = [0.4, -0.2, -1.1];
            let (drive, increments, init) = simulated(
                &TrajectorySpec::straight_with_turns(0.0, start()),
                lever,
                seed,
                &mut rng,
            );
            let config = EkfConfig {
                lever_arm_b_m: lever,
                ..EkfConfig::default()
            };
            let outages = three_outages();
            let models: [Vec<Process>; 6] = std::array::from_fn(|c| true_model(c).0);
            let extended = true_layout();
            let standard = ErrorModel::new(
                &std::array::from_fn(|c| first_order_approximation(&models[c], DT)),
                DT,
                &LayoutOptions::default(),
            )
            .unwrap();
            let wn_only = ErrorModel::new(
                &std::array::from_fn(|c| vec![models[c][0]]),
                DT,
                &LayoutOptions::default(),
            )
            .unwrap();
            assert_eq!(
                [extended.n_states(), standard.n_states(), wn_only.n_states()],
                [39, 15, 9]
            );
            let reference = Reference::from_truth(&drive.truth);
            let solve = |layout: &ErrorModel| {
                let solution =
                    run(layout, &config, &init, &increments, &drive.gnss, &outages).unwrap();
                let points: Vec<SolutionPoint> =
                    solution.epochs.iter().map(SolutionPoint::from).collect();
                let report =
                    evaluate(&points, &reference, &outages, &EvalOptions::default()).unwrap();
                (solution, report)
            };
            Scenario {
                extended: solve(&extended),
                standard: solve(&standard),
                wn_only: solve(&wn_only),
                drive,
                outages,
            }
        })
    }

    fn describe(name: &str, (solution, report): &(EkfSolution, OutageReport)) {
        let nis =
            solution.updates.iter().map(|u| u.nis).sum::<f64>() / solution.updates.len() as f64;
        eprintln!(
            "{name}: mean NIS {nis:.2} over {} updates",
            solution.updates.len()
        );
        for o in &report.outages {
            eprintln!(
                "  outage {} ({}, {}]: max horizontal {:.2} m, at end {:.2} m, max |height| {:.2} m, \
                 max 3D {:.2} m, distance {:.0} m",
                o.index,
                o.window.start_s,
                o.window.end_s,
                o.max_horizontal_m,
                o.end_horizontal_m,
                o.max_abs_height_m,
                o.max_3d_m,
                o.distance_m
            );
        }
        eprintln!(
            "  RMS of max horizontal {:.2} m, relative {:.2} %",
            report.summary.max_horizontal.rms, report.summary.relative_horizontal_percent
        );
        for (what, c) in [
            ("outages", report.consistency_outages),
            ("all", report.consistency_all),
        ] {
            let c = c.unwrap();
            eprintln!(
                "  {what}: {} epochs, within 3σ {:.3?} (all three {:.3}), mean NEES {:.2}, \
                 NEES in [{:.3}, {:.3}] {:.3}, below upper {:.3}",
                c.epochs,
                c.share_within_3sigma,
                c.share_all_within_3sigma,
                c.mean_nees,
                c.nees_band[0],
                c.nees_band[1],
                c.share_nees_in_band,
                c.share_nees_below_upper
            );
        }
    }

    #[test]
    fn extended_filter_given_the_true_model_is_consistent() {
        let s = scenario();
        describe("extended (39 states)", &s.extended);
        let (solution, report) = &s.extended;
        // NIS of the 1621 position updates: χ²(3) has mean 3 and SD √6, so the mean has SE
        // 0.06 for independent updates; allow ±0.4.
        let nis =
            solution.updates.iter().map(|u| u.nis).sum::<f64>() / solution.updates.len() as f64;
        assert!((nis - 3.0).abs() < 0.4, "mean NIS {nis}");
        // Position NEES over every evaluated epoch (1 Hz outside outages, 200 Hz inside):
        // most epochs inside the two-sided 95 % band [0.216, 9.35] of χ²(3). The errors are
        // strongly correlated in time, so one run's share scatters (0.84 to 1.0 over 8
        // seeds, measured); the bound is 0.8, and 0.95 below the upper limit.
        for c in [report.consistency_all, report.consistency_outages] {
            let c = c.unwrap();
            assert!(c.share_nees_in_band > 0.8, "{c:?}");
            assert!(c.share_nees_below_upper > 0.95, "{c:?}");
            assert!(c.share_all_within_3sigma > 0.9, "{c:?}");
            assert!(c.mean_nees > 1.0 && c.mean_nees < 6.0, "{c:?}");
        }
    }

    #[test]
    fn extended_filter_beats_the_standard_one_in_outages() {
        let s = scenario();
        describe("extended (39 states)", &s.extended);
        describe("standard (15 states)", &s.standard);
        let (ext, std) = (&s.extended.1, &s.standard.1);
        assert_eq!(ext.outages.len(), 3);
        for (e, st) in ext.outages.iter().zip(&std.outages) {
            assert!(
                e.max_horizontal_m < st.max_horizontal_m,
                "outage {}: {} m vs {} m",
                e.index,
                e.max_horizontal_m,
                st.max_horizontal_m
            );
        }
        // Measured over 8 seeds: RMS ratios 0.15 to 0.25.
        assert!(
            ext.summary.max_horizontal.rms < 0.5 * std.summary.max_horizontal.rms,
            "{} m vs {} m",
            ext.summary.max_horizontal.rms,
            std.summary.max_horizontal.rms
        );
        // The standard filter, which cannot hold the turn-on biases, is not consistent.
        let c = std.consistency_all.unwrap();
        assert!(c.share_nees_in_band < 0.5, "{c:?}");
    }

    #[test]
    fn the_true_model_is_not_beaten_by_a_white_noise_only_model() {
        let s = scenario();
        describe("WN only (9 states)", &s.wn_only);
        let (ext, wn) = (&s.extended.1, &s.wn_only.1);
        for (e, w) in ext.outages.iter().zip(&wn.outages) {
            assert!(e.max_horizontal_m <= w.max_horizontal_m);
            assert!(e.max_3d_m <= w.max_3d_m);
        }
        assert!(ext.summary.max_horizontal.rms <= wn.summary.max_horizontal.rms);
        assert!(ext.summary.max_3d.rms <= wn.summary.max_3d.rms);
    }

    /// The scenario's drive without pitching under acceleration (k_p = 0), so that the
    /// vehicle truly has no lateral and no vertical velocity in the body frame, and the
    /// extended (true-model) filter without and with the NHC (σ 0.05 m/s, 10 Hz, at the IMU).
    fn nhc_scenario() -> [(EkfSolution, OutageReport); 2] {
        let seed = 11;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let spec = TrajectorySpec {
            pitch_per_accel_rad: 0.0,
            ..TrajectorySpec::straight_with_turns(0.0, start())
        };
        let (drive, increments, init) = simulated(&spec, [0.0; 3], seed, &mut rng);
        let outages = three_outages();
        let layout = true_layout();
        let reference = Reference::from_truth(&drive.truth);
        [
            None,
            Some(NhcOptions {
                vehicle_rpy_rad: [0.0; 3],
                lever_b_m: [0.0; 3],
                sd_m_s: [0.05, 0.05],
                interval_s: 0.1,
            }),
        ]
        .map(|nhc| {
            let config = EkfConfig {
                constraints: ConstraintOptions { nhc, zupt: None },
                ..EkfConfig::default()
            };
            let solution =
                run(&layout, &config, &init, &increments, &drive.gnss, &outages).unwrap();
            let points: Vec<SolutionPoint> =
                solution.epochs.iter().map(SolutionPoint::from).collect();
            let report = evaluate(&points, &reference, &outages, &EvalOptions::default()).unwrap();
            (solution, report)
        })
    }

    #[test]
    fn the_nhc_cuts_the_outage_drift_of_a_car_that_obeys_it_and_stays_consistent() {
        let [free, nhc] = nhc_scenario();
        describe("true model", &free);
        describe("true model + NHC", &nhc);
        // 10 Hz over 1800 s, less the stops (which the NHC also holds: v = 0 obeys it).
        assert!(
            nhc.0.constraint_updates.nhc > 17_000,
            "{:?}",
            nhc.0.constraint_updates
        );
        assert_eq!(free.0.constraint_updates, ConstraintCounts::default());
        let (f, n) = (
            &free.1.summary.max_horizontal,
            &nhc.1.summary.max_horizontal,
        );
        // The cross-track drift from the heading error and the lateral accelerometer errors
        // is gone; what is left is along the track.
        assert!(n.rms < 0.5 * f.rms, "{} m vs {} m", n.rms, f.rms);
        for (a, b) in nhc.1.outages.iter().zip(&free.1.outages) {
            assert!(a.max_horizontal_m < b.max_horizontal_m, "{a:?} vs {b:?}");
        }
        // Consistent as the unconstrained true-model filter is (same bounds as
        // `extended_filter_given_the_true_model_is_consistent`).
        for c in [nhc.1.consistency_all, nhc.1.consistency_outages] {
            let c = c.unwrap();
            assert!(c.share_nees_in_band > 0.8, "{c:?}");
            assert!(c.share_nees_below_upper > 0.95, "{c:?}");
            assert!(c.mean_nees > 1.0 && c.mean_nees < 6.0, "{c:?}");
        }
        let nis = nhc.0.updates.iter().map(|u| u.nis).sum::<f64>() / nhc.0.updates.len() as f64;
        assert!((nis - 3.0).abs() < 0.4, "mean NIS {nis}");
    }

    #[test]
    fn records_follow_the_output_schedule_and_outages_withhold_fixes() {
        let s = scenario();
        let (solution, _) = &s.extended;
        // 1801 fixes, 60 withheld in each (start, end] window.
        assert_eq!(s.drive.gnss.fixes.len(), 1801);
        assert_eq!(solution.withheld_fixes, 180);
        assert_eq!(solution.updates.len(), 1621);
        assert!(
            solution
                .updates
                .iter()
                .all(|u| !s.outages.iter().any(|w| w.contains(u.time_s)))
        );
        // 1 Hz records outside the outages (1621) plus every 200 Hz epoch inside (36 000).
        assert_eq!(solution.epochs.len(), 1621 + 36_000);
        for e in &solution.epochs {
            let inside = s.outages.iter().any(|w| w.contains(e.time_s));
            assert_eq!(e.in_outage, inside);
            assert_eq!(e.gnss_updated, !inside, "t = {}", e.time_s);
            assert_eq!(s.drive.truth[e.epoch].time_s, e.time_s);
        }
        let last = solution.epochs.last().unwrap();
        assert_eq!(last.epoch, s.drive.truth.len() - 1);
        assert!(last.bias_sd.iter().all(|s| *s > 0.0));
    }

    /// A layout with every kind of state, a moving state, and a random covariance.
    fn rich_filter() -> (Ekf, NavState) {
        let models: [Vec<Process>; 6] = std::array::from_fn(|c| {
            vec![
                Process::WhiteNoise {
                    sigma2: 1e-6 * (c + 1) as f64,
                },
                Process::gauss_markov(0.1, 1e-6, DT),
                Process::random_walk_from_coefficient(1e-5, DT),
                Process::drift_from_slope(1e-6, DT),
            ]
        });
        let options = LayoutOptions {
            gyro_scale: Some(ScaleFactorOptions {
                sd: 1e-3,
                corr_time_s: Some(100.0),
            }),
            accel_scale: Some(ScaleFactorOptions {
                sd: 1e-3,
                corr_time_s: None,
            }),
            ..LayoutOptions::with_turn_on_bias(1e-4, 1e-2)
        };
        let model = ErrorModel::new(&models, DT, &options).unwrap();
        assert_eq!(model.n_states(), 9 + 6 * 6);
        let nav = NavState::from_euler(
            Geodetic::from_degrees(40.0, 10.0, 300.0),
            Vector3::new(12.0, -7.0, 0.5),
            [0.1, -0.05, 2.0],
        );
        let init = Initialisation {
            state: nav,
            pos_sd_ned_m: [1.0; 3],
            vel_sd_ned_m_s: [0.1; 3],
            att_sd_rpy_rad: [0.01; 3],
            sensor_estimates: None,
            coupling: None,
        };
        let config = EkfConfig {
            lever_arm_b_m: [0.5, -0.3, -1.2],
            ..EkfConfig::default()
        };
        let mut ekf = Ekf::new(&model, &config, &init, 0.0).unwrap();
        let n = model.n_states();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let l = DMatrix::from_fn(n, n, |_, _| 0.1 * normal(&mut rng));
        let p = &l * l.transpose() + DMatrix::identity(n, n) * 1e-3;
        ekf.cov.assign_dense(&p);
        (ekf, nav)
    }

    #[test]
    fn block_propagation_matches_dense_products() {
        let (mut ekf, nav) = rich_filter();
        let model = ekf.model.clone();
        let n = model.n_states();
        let p0 = ekf.covariance();
        let dt = 0.01;
        let w_b = Vector3::new(0.02, -0.01, 0.3);
        let f_b = Vector3::new(1.5, -0.8, -9.7);
        ekf.propagate_covariance(dt, &w_b, &f_b);
        let got = ekf.covariance();
        // Dense Φ and Q, written out independently of the block algebra.
        let c = *nav.att.to_rotation_matrix().matrix();
        let f = nav_jacobian(&nav, &c, &f_b);
        let mut phi = DMatrix::<f64>::identity(n, n);
        for i in 0..9 {
            for j in 0..9 {
                phi[(i, j)] += f[(i, j)] * dt;
            }
        }
        let mut q = DMatrix::<f64>::zeros(n, n);
        for (j, st) in model.states().iter().enumerate() {
            let ch = st.channel;
            let coef = match st.feed() {
                Feed::Bias => 1.0,
                Feed::Scale if ch < 3 => w_b[ch],
                Feed::Scale => f_b[ch - 3],
                Feed::None => 0.0,
            };
            for r in 0..3 {
                if ch < 3 {
                    phi[(ATT + r, 9 + j)] = -c[(r, ch)] * coef * dt;
                } else {
                    phi[(VEL + r, 9 + j)] = c[(r, ch - 3)] * coef * dt;
                }
            }
            phi[(9 + j, 9 + j)] = st.transition(dt);
            q[(9 + j, 9 + j)] = st.noise(dt);
        }
        assert_eq!(model.ramps().len(), 6);
        for (d, s) in model.ramps() {
            phi[(9 + d, 9 + s)] = dt;
        }
        for r in 0..3 {
            for k in 0..3 {
                for a in 0..3 {
                    q[(VEL + r, VEL + k)] += c[(r, a)] * model.white_psd(3 + a) * c[(k, a)] * dt;
                    q[(ATT + r, ATT + k)] += c[(r, a)] * model.white_psd(a) * c[(k, a)] * dt;
                }
            }
        }
        let expected = &phi * &p0 * phi.transpose() + q;
        let scale = expected.amax();
        let diff = (&got - &expected).amax();
        assert!(
            diff <= 1e-13 * scale,
            "max difference {diff:e} of {scale:e}"
        );
        assert_eq!(got, got.transpose());
    }

    #[test]
    fn joseph_update_matches_the_textbook_form() {
        let (mut ekf, _) = rich_filter();
        ekf.last_rate_b = Vector3::new(0.1, -0.2, 0.3);
        let p = ekf.covariance();
        let n = p.nrows();
        let (_, h_nav, h6) =
            antenna_velocity(&ekf.nav, &ekf.last_rate_b, &ekf.config.lever_arm_b_m);
        let z = Vector3::new(0.3, -0.2, 0.1);
        let r = Matrix3::from_diagonal(&Vector3::new(0.01, 0.02, 0.04));
        let mut h = DMatrix::<f64>::zeros(3, n);
        h.view_mut((0, 0), (3, 9)).copy_from(&h_nav);
        for j in 0..ekf.cov.m {
            if ekf.feed[j] == Feed::Bias {
                h.view_mut((0, 9 + j), (3, 1))
                    .copy_from(&h6.column(ekf.channel[j]));
            }
        }
        let r_d = DMatrix::from_column_slice(3, 3, r.as_slice());
        let s = &h * &p * h.transpose() + &r_d;
        let k = &p * h.transpose() * s.clone().try_inverse().unwrap();
        let i_kh = DMatrix::<f64>::identity(n, n) - &k * &h;
        let expected = &i_kh * &p * i_kh.transpose() + &k * &r_d * k.transpose();
        let dx = &k * DVector::from_column_slice(z.as_slice());
        let x_before = ekf.x.clone();
        let m = Measurement {
            innovation: z,
            h_nav,
            h_channel: h6,
            sd: r.diagonal().map(f64::sqrt),
        };
        let nis = ekf.update(&m, 0.0).unwrap();
        let got = ekf.covariance();
        let diff = (&got - &expected).amax();
        assert!(diff <= 1e-12 * expected.amax(), "{diff:e}");
        let zv = DVector::from_column_slice(z.as_slice());
        let expected_nis = (zv.transpose() * s.try_inverse().unwrap() * &zv)[(0, 0)];
        assert!((nis - expected_nis).abs() < 1e-10 * expected_nis);
        // Feedback of the sensor part: x̂ ← x̂ + δx.
        for (j, x) in ekf.x.iter().enumerate() {
            assert!((x - x_before[j] - dx[9 + j]).abs() < 1e-15 + 1e-9 * dx[9 + j].abs());
        }
    }

    /// Linearised error of `est` relative to `truth`: δr = D_R (p̂ − p) [m NED], δv = v̂ − v,
    /// φ with Ĉ = (I − φ×) C.
    fn nav_error(est: &NavState, truth: &NavState) -> [Vector3<f64>; 3] {
        let (rm, rn) = radii(truth.pos.lat_rad);
        let p = &truth.pos;
        let dr = Vector3::new(
            (est.pos.lat_rad - p.lat_rad) * (rm + p.height_m),
            (est.pos.lon_rad - p.lon_rad) * (rn + p.height_m) * p.lat_rad.cos(),
            -(est.pos.height_m - p.height_m),
        );
        let phi = -rotvec_from_quat(&(est.att * truth.att.inverse()));
        [dr, est.vel_ned_m_s - truth.vel_ned_m_s, phi]
    }

    #[test]
    fn error_dynamics_match_perturbed_mechanization() {
        // A turning, accelerating vehicle for 10 s at 100 Hz; the "estimate" starts with
        // errors δr, δv, φ and its increments carry residual sensor errors δω, δf. The
        // linear prediction δx ← (I + FΔt) δx + Γ Δt (δω, δf), with Γ = [0; C; −C] as the
        // filter couples the bias states, must follow the difference of the two
        // mechanizations.
        let dt = 0.01;
        let w_b = Vector3::new(0.01, -0.02, 0.1);
        let f_b = Vector3::new(0.5, 0.3, -9.8);
        let (dw, df) = (
            Vector3::new(1e-4, -2e-4, 5e-5),
            Vector3::new(0.01, -0.02, 0.005),
        );
        let mut truth = NavState::from_euler(
            Geodetic::from_degrees(35.0, 120.0, 50.0),
            Vector3::new(10.0, 5.0, 0.2),
            [0.05, -0.03, 0.7],
        );
        let (dr0, dv0, phi0) = (
            Vector3::new(3.0, -2.0, 1.0),
            Vector3::new(0.05, -0.03, 0.02),
            Vector3::new(2e-4, -1e-4, 5e-4),
        );
        let (rm, rn) = radii(truth.pos.lat_rad);
        let p = truth.pos;
        let mut est = NavState {
            pos: Geodetic::new(
                p.lat_rad + dr0.x / (rm + p.height_m),
                p.lon_rad + dr0.y / ((rn + p.height_m) * p.lat_rad.cos()),
                p.height_m - dr0.z,
            ),
            vel_ned_m_s: truth.vel_ned_m_s + dv0,
            att: quat_from_rotvec(&(-phi0)) * truth.att,
        };
        let mut x = SVector::<f64, 9>::zeros();
        x.fixed_rows_mut::<3>(0).copy_from(&dr0);
        x.fixed_rows_mut::<3>(3).copy_from(&dv0);
        x.fixed_rows_mut::<3>(6).copy_from(&phi0);
        let inc = |t: f64, w: Vector3<f64>, f: Vector3<f64>| ImuIncrement::from_rates(t, dt, w, f);
        let (mut prev_t, mut prev_e) = (inc(0.0, w_b, f_b), inc(0.0, w_b + dw, f_b + df));
        for k in 1..=1000 {
            let t = k as f64 * dt;
            let c = *truth.att.to_rotation_matrix().matrix();
            let f = nav_jacobian(&truth, &c, &f_b);
            let mut dx = f * x;
            let (acc, gyr) = (c * df, c * dw);
            for i in 0..3 {
                dx[3 + i] += acc[i];
                dx[6 + i] -= gyr[i];
            }
            x += dx * dt;
            let (cur_t, cur_e) = (inc(t, w_b, f_b), inc(t, w_b + dw, f_b + df));
            truth = propagate(&truth, &prev_t, &cur_t);
            est = propagate(&est, &prev_e, &cur_e);
            (prev_t, prev_e) = (cur_t, cur_e);
        }
        let actual = nav_error(&est, &truth);
        for (g, name) in ["δr", "δv", "φ"].iter().enumerate() {
            let predicted = x.fixed_rows::<3>(3 * g).into_owned();
            let err = (predicted - actual[g]).norm();
            eprintln!("{name}: predicted {predicted:?}, actual {:?}", actual[g]);
            // Second-order terms (φ², δv·φ) and the first-order discretisation: 1 %.
            assert!(
                err < 0.01 * actual[g].norm(),
                "{name}: {predicted} vs {}",
                actual[g]
            );
        }
    }

    #[test]
    fn velocity_measurement_jacobian_matches_finite_differences() {
        let nav = NavState::from_euler(
            Geodetic::from_degrees(-20.0, 40.0, 500.0),
            Vector3::new(10.0, 3.0, -0.5),
            [0.2, -0.1, 1.2],
        );
        let w_b = Vector3::new(0.2, -0.1, 0.5);
        let lever = [1.0, -0.7, -1.5];
        let (v0, h_nav, h6) = antenna_velocity(&nav, &w_b, &lever);
        let eps = 1e-6;
        for i in 0..3 {
            let mut e = Vector3::zeros();
            e[i] = eps;
            // Attitude error φ: Ĉ = (I − φ×) C.
            let perturbed = NavState {
                att: quat_from_rotvec(&(-e)) * nav.att,
                ..nav
            };
            let d = (antenna_velocity(&perturbed, &w_b, &lever).0 - v0) / eps;
            let h = h_nav.fixed_view::<3, 1>(0, ATT + i).into_owned();
            assert!((d - h).norm() < 1e-5 * (1.0 + h.norm()), "φ{i}: {d} vs {h}");
            // Velocity error.
            let perturbed = NavState {
                vel_ned_m_s: nav.vel_ned_m_s + e,
                ..nav
            };
            let d = (antenna_velocity(&perturbed, &w_b, &lever).0 - v0) / eps;
            let h = h_nav.fixed_view::<3, 1>(0, VEL + i).into_owned();
            assert!((d - h).norm() < 1e-5, "δv{i}: {d} vs {h}");
            // Residual gyro error δω (the compensated rate is ω + δω).
            let d = (antenna_velocity(&nav, &(w_b + e), &lever).0 - v0) / eps;
            let h = h6.fixed_view::<3, 1>(0, i).into_owned();
            assert!((d - h).norm() < 1e-5, "δω{i}: {d} vs {h}");
            assert_eq!(h6.fixed_view::<3, 1>(0, 3 + i).norm(), 0.0);
        }
    }

    /// A 100 s drive (stop, acceleration, two turns, slowing down) at 100 Hz with jittered
    /// stamps and 1.3 Hz GNSS with velocity, so that most fixes fall inside IMU intervals.
    fn short_drive(seed: u64) -> (SimulatedDrive, ErrorModel, Vec<ImuIncrement>) {
        let deg = |d: f64| d.to_radians();
        let spec = TrajectorySpec {
            start_time_s: 100.0,
            start: start(),
            initial_heading_rad: 0.3,
            initial_speed_m_s: 0.0,
            segments: vec![
                Segment::Stop { duration_s: 5.0 },
                Segment::Speed {
                    duration_s: 10.0,
                    to_speed_m_s: 10.0,
                },
                Segment::Cruise { duration_s: 20.0 },
                Segment::Turn {
                    duration_s: 8.0,
                    angle_rad: deg(90.0),
                },
                Segment::Cruise { duration_s: 20.0 },
                Segment::Turn {
                    duration_s: 8.0,
                    angle_rad: deg(-60.0),
                },
                Segment::Speed {
                    duration_s: 10.0,
                    to_speed_m_s: 5.0,
                },
                Segment::Cruise { duration_s: 19.0 },
            ],
            ramp_s: 1.0,
            pitch_per_accel_rad: 0.01,
            roll_per_lateral_accel_rad: 0.01,
        };
        let dt = 0.01;
        let model = |c: usize| {
            if c < 3 {
                vec![
                    Process::white_noise_from_density(0.2 * DEG_H * 60.0, dt),
                    Process::gauss_markov(1.0 / 50.0, (5.0 * DEG_H).powi(2), dt),
                ]
            } else {
                vec![
                    Process::white_noise_from_density(0.1 / 60.0, dt),
                    Process::gauss_markov(1.0 / 50.0, (200.0 * UG).powi(2), dt),
                ]
            }
        };
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let axes: Vec<AxisError> = CHANNELS
            .iter()
            .enumerate()
            .map(|(c, id)| AxisError {
                id: *id,
                bias: if c < 3 { 20.0 * DEG_H } else { 2000.0 * UG } * normal(&mut rng),
                model: model(c),
            })
            .collect();
        let drive = simulate_drive(
            &spec,
            &ImuSampling {
                rate_hz: 100.0,
                jitter_fraction: 0.3,
                seed,
            },
            ImuErrors::Model { axes: &axes, seed },
            &GnssSpec {
                // 1.3 Hz: most fixes fall strictly inside an IMU interval.
                rate_hz: 1.3,
                sd_ned_m: [0.3, 0.3, 0.6],
                vel_sd_ned_m_s: Some([0.05; 3]),
                lever_arm_b_m: [0.2, 0.1, -1.0],
                seed,
            },
        )
        .unwrap();
        let layout = ErrorModel::new(
            &std::array::from_fn(model),
            dt,
            &LayoutOptions::with_turn_on_bias(20.0 * DEG_H, 2000.0 * UG),
        )
        .unwrap();
        let increments = increments_from_log(&drive.imu).unwrap();
        (drive, layout, increments)
    }

    fn short_config() -> EkfConfig {
        EkfConfig {
            lever_arm_b_m: [0.2, 0.1, -1.0],
            velocity_update: true,
            vel_sd_ned_m_s: [0.05; 3],
            output: OutputOptions {
                interval_s: 0.5,
                every_epoch_in_outages: false,
                sensor_states: true,
            },
            ..EkfConfig::default()
        }
    }

    #[test]
    fn fixes_between_imu_epochs_split_the_interval_and_velocity_updates_work() {
        let (drive, layout, increments) = short_drive(11);
        let stamps: Vec<f64> = increments.iter().map(|i| i.time_s).collect();
        let off_stamp = drive
            .gnss
            .fixes
            .iter()
            .filter(|f| {
                let i = stamps.partition_point(|&t| t < f.time_s);
                let near = |j: usize| {
                    stamps
                        .get(j)
                        .map_or(f64::INFINITY, |t| (t - f.time_s).abs())
                };
                near(i).min(if i > 0 { near(i - 1) } else { f64::INFINITY }) > 1e-3
            })
            .count();
        assert!(
            off_stamp > 80,
            "only {off_stamp} of {} fixes fall between IMU stamps",
            drive.gnss.fixes.len()
        );
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let init = perturbed_initialisation(&drive.truth[0].state, &mut rng);
        let config = short_config();
        let solution = run(&layout, &config, &init, &increments, &drive.gnss, &[]).unwrap();
        // Every fix is used, at its own time.
        assert_eq!(solution.updates.len(), drive.gnss.fixes.len());
        for (u, f) in solution.updates.iter().zip(&drive.gnss.fixes) {
            assert_eq!(u.time_s, f.time_s);
            assert!(stamps[u.epoch] >= f.time_s - 1e-3);
            assert!(stamps[u.epoch.saturating_sub(1)] <= f.time_s + 1e-3 || u.epoch == 0);
        }
        let nis =
            solution.updates.iter().map(|u| u.nis).sum::<f64>() / solution.updates.len() as f64;
        assert!(nis > 1.5 && nis < 5.0, "mean NIS {nis}");
        // Records every 0.5 s at IMU epochs, with all sensor states; errors within 4σ.
        assert!(solution.epochs.len() >= 200);
        for e in &solution.epochs {
            assert_eq!(e.sensor_states.as_ref().unwrap().len(), 12);
            let truth = &drive.truth[e.epoch];
            assert_eq!(truth.time_s, e.time_s);
            let d = crate::nav::earth::ned_offset(&truth.state.pos, &e.state.pos);
            let sd = e.pos_sd_ned_m();
            for i in 0..3 {
                assert!(d[i].abs() < 4.0 * sd[i], "t {}: {d} vs σ {sd:?}", e.time_s);
            }
        }
        // Without the velocity updates the run is less accurate in velocity.
        let no_vel = run(
            &layout,
            &EkfConfig {
                velocity_update: false,
                ..config
            },
            &init,
            &increments,
            &drive.gnss,
            &[],
        )
        .unwrap();
        let vel_sd = |s: &EkfSolution| s.epochs.last().unwrap().vel_sd_ned_m_s[0];
        assert!(vel_sd(&solution) < vel_sd(&no_vel));
    }

    #[test]
    fn broken_inputs_stop_with_an_error_naming_the_epoch() {
        let (drive, layout, increments) = short_drive(12);
        let init =
            perturbed_initialisation(&drive.truth[0].state, &mut ChaCha8Rng::seed_from_u64(1));
        let config = short_config();
        // A NaN measurement.
        let mut gnss = drive.gnss.clone();
        gnss.fixes[30].lat_rad = f64::NAN;
        let t_fix = gnss.fixes[30].time_s;
        let err = run(&layout, &config, &init, &increments, &gnss, &[]).unwrap_err();
        let EkfError::InvalidMeasurement { epoch, time_s, .. } = &err else {
            panic!("{err}")
        };
        assert_eq!(*time_s, t_fix);
        // The fix lies in (or within the 1 ms tolerance of) the interval of that epoch.
        assert!(increments[*epoch].time_s >= t_fix - 1e-3);
        assert!(increments[*epoch - 1].time_s <= t_fix + 1e-3);
        assert!(
            err.to_string().contains(&format!("IMU epoch {epoch}")),
            "{err}"
        );
        // The NaN fix inside an outage is never looked at.
        let outage = [OutageWindow::new(t_fix - 0.5, t_fix + 0.5).unwrap()];
        assert!(run(&layout, &config, &init, &increments, &gnss, &outage).is_ok());
        // A negative variance of a fix.
        let mut gnss = drive.gnss.clone();
        gnss.fixes[40].sd_ned_m = Some([0.3, -0.3, 0.6]);
        let err = run(&layout, &config, &init, &increments, &gnss, &[]).unwrap_err();
        assert!(
            matches!(err, EkfError::InvalidMeasurement { time_s, .. } if time_s == gnss.fixes[40].time_s),
            "{err}"
        );
        // An initial attitude σ whose variance overflows: the covariance is not finite and the
        // filter stops at the first epoch.
        let mut bad = init.clone();
        bad.att_sd_rpy_rad = [1e-3, 1e-3, 1e160];
        let err = run(&layout, &config, &bad, &increments, &drive.gnss, &[]).unwrap_err();
        let EkfError::Divergence { epoch, time_s, .. } = &err else {
            panic!("{err}")
        };
        assert!(*epoch <= 1 && *time_s <= increments[1].time_s, "{err}");
        assert!(
            err.to_string()
                .starts_with(&format!("filter diverged at IMU epoch {epoch}"))
        );
        // A gap in the increments.
        let mut gappy = increments.clone();
        gappy.remove(500);
        let err = run(&layout, &config, &init, &gappy, &drive.gnss, &[]).unwrap_err();
        assert!(
            matches!(err, EkfError::InvalidIncrement { epoch: 500, .. }),
            "{err}"
        );
        // Fixes out of order.
        let mut gnss = drive.gnss.clone();
        gnss.fixes.swap(10, 11);
        assert!(matches!(
            run(&layout, &config, &init, &increments, &gnss, &[]),
            Err(EkfError::Config(_))
        ));
        // Configuration errors.
        let mut bad = init.clone();
        bad.pos_sd_ned_m[1] = 0.0;
        assert!(matches!(
            run(&layout, &config, &bad, &increments, &drive.gnss, &[]),
            Err(EkfError::Config(_))
        ));
        let mut bad = init;
        bad.sensor_estimates = Some(vec![0.0; 3]);
        assert!(matches!(
            Ekf::new(&layout, &config, &bad, 0.0),
            Err(EkfError::Config(_))
        ));
    }
}
