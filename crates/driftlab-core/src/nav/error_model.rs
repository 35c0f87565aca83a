//! The error-state layout of the INS/GNSS filter, built from stochastic error models.
//!
//! The state vector is δx = [δr (3), δv (3), φ (3), sensor states …]:
//!
//! * δr — position error in metres along north, east, down (estimate minus truth),
//! * δv — NED velocity error [m/s] (estimate minus truth),
//! * φ — the phi-angle attitude error [rad] in NED, Ĉ_b^n = (I − φ×) C_b^n (KF-GINS),
//! * then, channel by channel in the order gyro x, y, z, accel x, y, z ([`CHANNELS`]), the
//!   states of that channel's error model, followed by its optional turn-on bias and its
//!   optional scale-factor state.
//!
//! Each process of a channel's model contributes what its catalogue state-space form says
//! ([`Process::state_space`]): WN and QN (and AR1 with φ ≤ 0) add no state but white noise of
//! PSD q [u²·s] that drives δv (accelerometers) or φ (gyroscopes) directly; GM/AR1 and RW add
//! one first-order state (ẋ = −βx + w, β = 0 for RW); DR adds two (the ramp value, which is a
//! sensor error, and its slope, which only drives the value). A turn-on bias is a random
//! constant (ẋ = 0, no noise) of given σ; it is an option of the layout, not a process,
//! because no static log can show it. A scale-factor state s (dimensionless) is a random
//! constant or a Gauss-Markov process; it enters the sensor error as s × (measured rate).
//!
//! The sensor error of a channel is the *sum* of its bias-type states (first-order states,
//! ramp values, turn-on bias) plus its scale-factor state times the rate, so the navigation
//! errors see each channel only through that sum: δf^b = Σ (accel states), δω^b = Σ (gyro
//! states), entering δv̇ as C_b^n δf^b and φ̇ as −C_b^n δω^b. Sensor states are estimated in
//! total (x̂ is the filter's estimate of the process value, compensated from the raw
//! measurement; the error state is δx = x − x̂, the residual error left in the compensated
//! measurement, KF-GINS' convention).
//!
//! Initial standard deviations: a stationary first-order state starts from its stationary σ,
//! √(q/2β); a random walk (and an explosive AR1) starts at 0, its value at switch-on being the
//! turn-on bias's business; a ramp starts at value 0 with slope σ |R|; turn-on biases and
//! scale factors from their given σ. [`ErrorModel::set_initial_sd`] overrides any of them.
//!
//! Two standard inputs: one GM per channel (the ACF fit) gives 9 + 6 = 15 states; 3GM + WN +
//! RW per channel plus a turn-on bias gives 9 + 6 × 5 = 39 (the paper's extended filter).

use std::ops::Range;

use serde::{Deserialize, Serialize};

use crate::imu_log::{ChannelId, Sensor};
use crate::stochastic::process::{
    Process, StateSpace, StateSpaceError, first_order_noise, first_order_transition,
};

/// Number of navigation error states (δr, δv, φ).
pub const NAV_STATES: usize = 9;
/// Index of δr_N (δr = states 0..3, metres N, E, D).
pub const POS: usize = 0;
/// Index of δv_N (δv = states 3..6, m/s N, E, D).
pub const VEL: usize = 3;
/// Index of φ_N (φ = states 6..9, rad about N, E, D).
pub const ATT: usize = 6;

/// The six sensor channels in layout order: gyro x, y, z, accel x, y, z.
pub const CHANNELS: [ChannelId; 6] = ChannelId::ALL;

/// Layout index (0..6) of a channel.
pub fn channel_index(id: ChannelId) -> usize {
    let base = match id.sensor {
        Sensor::Gyro => 0,
        Sensor::Accel => 3,
    };
    base + id.axis.index()
}

/// What a sensor state is and how it evolves.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum StateKind {
    /// A first-order process of the channel's model, ẋ = −βx + w: β = `beta` [1/s] (> 0 for
    /// GM/AR1, 0 for RW, < 0 for an explosive AR1), driving PSD `psd` [u²/s].
    FirstOrder { beta: f64, psd: f64 },
    /// The value d [u] of a DR ramp: ḋ = s, s being the next state.
    RampValue,
    /// The slope s [u/s] of a DR ramp: ṡ = 0.
    RampSlope,
    /// Turn-on bias [u]: a random constant.
    TurnOnBias,
    /// Scale-factor error [-]: ẋ = −βx + w (β = 0 and psd = 0 for a random constant).
    ScaleFactor { beta: f64, psd: f64 },
}

/// How a state enters its channel's sensor error.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Feed {
    /// Added to the sensor error (coefficient 1).
    Bias,
    /// Multiplied by the measured rate (ω or f of the axis) and added.
    Scale,
    /// Not directly (a ramp slope).
    None,
}

/// One sensor-error state.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SensorState {
    /// Layout index of the channel (0..6, see [`CHANNELS`]).
    pub channel: usize,
    pub kind: StateKind,
    /// Index of the process in the channel's model that created the state (`None` for the
    /// turn-on bias and the scale factor).
    pub process: Option<usize>,
    /// Initial standard deviation [u; u/s for a ramp slope; - for a scale factor].
    pub initial_sd: f64,
}

impl SensorState {
    /// The channel.
    pub fn channel_id(&self) -> ChannelId {
        CHANNELS[self.channel]
    }

    /// How the state enters the sensor error.
    pub fn feed(&self) -> Feed {
        match self.kind {
            StateKind::FirstOrder { .. } | StateKind::RampValue | StateKind::TurnOnBias => {
                Feed::Bias
            }
            StateKind::ScaleFactor { .. } => Feed::Scale,
            StateKind::RampSlope => Feed::None,
        }
    }

    /// The diagonal of the state's transition over `dt` [s] (a ramp value also receives Δt
    /// times its slope, see [`ErrorModel::ramps`]).
    pub fn transition(&self, dt: f64) -> f64 {
        match self.kind {
            StateKind::FirstOrder { beta, .. } | StateKind::ScaleFactor { beta, .. } => {
                first_order_transition(beta, dt)
            }
            StateKind::RampValue | StateKind::RampSlope | StateKind::TurnOnBias => 1.0,
        }
    }

    /// The exact discrete process noise variance over `dt` [s].
    pub fn noise(&self, dt: f64) -> f64 {
        match self.kind {
            StateKind::FirstOrder { beta, psd } | StateKind::ScaleFactor { beta, psd } => {
                first_order_noise(beta, psd, dt)
            }
            StateKind::RampValue | StateKind::RampSlope | StateKind::TurnOnBias => 0.0,
        }
    }

    /// A short label for reports, e.g. `gyro_x GM (τ 100 s)`, `accel_z RW`, `gyro_y turn-on`.
    pub fn label(&self) -> String {
        let id = self.channel_id();
        match self.kind {
            StateKind::FirstOrder { beta, .. } if beta > 0.0 => {
                format!("{id} GM (τ {:.4} s)", 1.0 / beta)
            }
            StateKind::FirstOrder { beta: 0.0, .. } => format!("{id} RW"),
            StateKind::FirstOrder { .. } => format!("{id} AR1 (explosive)"),
            StateKind::RampValue => format!("{id} DR value"),
            StateKind::RampSlope => format!("{id} DR slope"),
            StateKind::TurnOnBias => format!("{id} turn-on bias"),
            StateKind::ScaleFactor { .. } => format!("{id} scale factor"),
        }
    }
}

/// A scale-factor state for the three axes of one sensor type.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScaleFactorOptions {
    /// Standard deviation [-] (e.g. 1000 ppm = 1e-3): initial σ, and the stationary σ of the
    /// Gauss-Markov form.
    pub sd: f64,
    /// Correlation time [s] of a Gauss-Markov scale factor; `None` for a random constant.
    pub corr_time_s: Option<f64>,
}

/// Options of the layout beyond the processes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LayoutOptions {
    /// Turn-on bias σ per channel in [`CHANNELS`] order [rad/s for gyros, m/s² for
    /// accelerometers]; `None` adds no state.
    pub turn_on_bias_sd: [Option<f64>; 6],
    /// Scale-factor states of the gyroscopes.
    pub gyro_scale: Option<ScaleFactorOptions>,
    /// Scale-factor states of the accelerometers.
    pub accel_scale: Option<ScaleFactorOptions>,
}

impl LayoutOptions {
    /// A turn-on bias state on every channel: σ `gyro_sd` [rad/s] and `accel_sd` [m/s²].
    pub fn with_turn_on_bias(gyro_sd: f64, accel_sd: f64) -> Self {
        let mut turn_on_bias_sd = [None; 6];
        for (i, sd) in turn_on_bias_sd.iter_mut().enumerate() {
            *sd = Some(if i < 3 { gyro_sd } else { accel_sd });
        }
        Self {
            turn_on_bias_sd,
            ..Self::default()
        }
    }
}

/// Why a layout cannot be built.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ErrorModelError {
    /// A process has no state-space form.
    #[error("{channel} process {index}: {source}")]
    Process {
        channel: ChannelId,
        index: usize,
        source: StateSpaceError,
    },
    /// A process would add a state that can never be non-zero (zero variance and no noise).
    #[error("{channel} process {index} ({process:?}) adds a state with zero variance and no noise")]
    DegenerateState {
        channel: ChannelId,
        index: usize,
        process: Process,
    },
    /// An option is out of range.
    #[error("invalid layout option: {0}")]
    InvalidOption(String),
}

/// The state layout of a filter: 9 navigation states plus the sensor states built from one
/// error model per channel, with the white-noise PSD each channel puts on the navigation
/// block.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ErrorModel {
    dt_sample_s: f64,
    models: [Vec<Process>; 6],
    options: LayoutOptions,
    states: Vec<SensorState>,
    ranges: [Range<usize>; 6],
    white_psd: [f64; 6],
    /// The factor [`ErrorModel::scale_sensor_noise`] applied so far (1 as built).
    #[serde(default = "unit_scale")]
    noise_scale: f64,
}

/// The noise scale of a layout as built.
fn unit_scale() -> f64 {
    1.0
}

impl ErrorModel {
    /// The layout for per-channel models `models` (in [`CHANNELS`] order; per-sample
    /// parameters at sampling interval `dt_sample_s` [s], as the GMWM estimates them) and
    /// `options`.
    ///
    /// # Errors
    /// A process without a state-space form ([`Process::state_space`]), a process whose state
    /// would stay identically zero (GM/RW with zero variance, DR with zero slope), or an
    /// option that is not positive and finite.
    pub fn new(
        models: &[Vec<Process>; 6],
        dt_sample_s: f64,
        options: &LayoutOptions,
    ) -> Result<Self, ErrorModelError> {
        let positive = |x: f64| x.is_finite() && x > 0.0;
        for (c, sd) in options.turn_on_bias_sd.iter().enumerate() {
            if let Some(sd) = sd
                && !positive(*sd)
            {
                return Err(ErrorModelError::InvalidOption(format!(
                    "turn-on bias σ {sd} of {} must be positive and finite",
                    CHANNELS[c]
                )));
            }
        }
        for (name, sf) in [("gyro", options.gyro_scale), ("accel", options.accel_scale)] {
            if let Some(sf) = sf
                && (!positive(sf.sd) || sf.corr_time_s.is_some_and(|t| !positive(t)))
            {
                return Err(ErrorModelError::InvalidOption(format!(
                    "{name} scale factor {sf:?}: σ and correlation time must be positive and finite"
                )));
            }
        }
        let mut states = Vec::new();
        let mut ranges: [Range<usize>; 6] = Default::default();
        let mut white_psd = [0.0; 6];
        for (c, model) in models.iter().enumerate() {
            let channel = CHANNELS[c];
            let begin = states.len();
            for (index, process) in model.iter().enumerate() {
                let form = process.state_space(dt_sample_s).map_err(|source| {
                    ErrorModelError::Process {
                        channel,
                        index,
                        source,
                    }
                })?;
                let degenerate = ErrorModelError::DegenerateState {
                    channel,
                    index,
                    process: *process,
                };
                match form {
                    StateSpace::White { psd } => white_psd[c] += psd,
                    StateSpace::FirstOrder { beta, psd } => {
                        if psd == 0.0 {
                            return Err(degenerate);
                        }
                        let initial_sd = form.stationary_variance().map_or(0.0, f64::sqrt);
                        states.push(SensorState {
                            channel: c,
                            kind: StateKind::FirstOrder { beta, psd },
                            process: Some(index),
                            initial_sd,
                        });
                    }
                    StateSpace::Ramp { slope } => {
                        if slope == 0.0 {
                            return Err(degenerate);
                        }
                        states.push(SensorState {
                            channel: c,
                            kind: StateKind::RampValue,
                            process: Some(index),
                            initial_sd: 0.0,
                        });
                        states.push(SensorState {
                            channel: c,
                            kind: StateKind::RampSlope,
                            process: Some(index),
                            initial_sd: slope.abs(),
                        });
                    }
                }
            }
            if let Some(sd) = options.turn_on_bias_sd[c] {
                states.push(SensorState {
                    channel: c,
                    kind: StateKind::TurnOnBias,
                    process: None,
                    initial_sd: sd,
                });
            }
            let scale = if c < 3 {
                options.gyro_scale
            } else {
                options.accel_scale
            };
            if let Some(sf) = scale {
                let (beta, psd) = match sf.corr_time_s {
                    Some(t) => (1.0 / t, 2.0 * sf.sd * sf.sd / t),
                    None => (0.0, 0.0),
                };
                states.push(SensorState {
                    channel: c,
                    kind: StateKind::ScaleFactor { beta, psd },
                    process: None,
                    initial_sd: sf.sd,
                });
            }
            ranges[c] = begin..states.len();
        }
        Ok(Self {
            dt_sample_s,
            models: models.clone(),
            options: *options,
            states,
            ranges,
            white_psd,
            noise_scale: 1.0,
        })
    }

    /// The layout from (channel, model) pairs in any order; channels without an entry get an
    /// empty model (no states, no noise).
    ///
    /// # Errors
    /// A channel given twice, or as [`ErrorModel::new`].
    pub fn from_channel_models(
        models: &[(ChannelId, Vec<Process>)],
        dt_sample_s: f64,
        options: &LayoutOptions,
    ) -> Result<Self, ErrorModelError> {
        let mut by_channel: [Option<Vec<Process>>; 6] = Default::default();
        for (id, model) in models {
            let slot = &mut by_channel[channel_index(*id)];
            if slot.is_some() {
                return Err(ErrorModelError::InvalidOption(format!(
                    "{id} has two models"
                )));
            }
            *slot = Some(model.clone());
        }
        Self::new(
            &by_channel.map(Option::unwrap_or_default),
            dt_sample_s,
            options,
        )
    }

    /// Total number of states, 9 + sensor states.
    pub fn n_states(&self) -> usize {
        NAV_STATES + self.states.len()
    }

    /// Number of sensor states.
    pub fn n_sensor_states(&self) -> usize {
        self.states.len()
    }

    /// The sensor states; sensor state i is filter state 9 + i.
    pub fn states(&self) -> &[SensorState] {
        &self.states
    }

    /// Indices (into [`ErrorModel::states`]) of channel `c`'s states, contiguous.
    pub fn channel_range(&self, c: usize) -> Range<usize> {
        self.ranges[c].clone()
    }

    /// White-noise PSD q [u²·s] of channel `c` (sum over its state-less processes): the
    /// ARW² (rad²/s) or VRW² (m²/s³) that drives φ or δv.
    pub fn white_psd(&self, c: usize) -> f64 {
        self.white_psd[c]
    }

    /// The models the layout was built from, in [`CHANNELS`] order.
    pub fn models(&self) -> &[Vec<Process>; 6] {
        &self.models
    }

    /// The layout options.
    pub fn options(&self) -> &LayoutOptions {
        &self.options
    }

    /// Sampling interval of the models' per-sample parameters [s].
    pub fn dt_sample_s(&self) -> f64 {
        self.dt_sample_s
    }

    /// The DR ramps as (value, slope) pairs of sensor-state indices.
    pub fn ramps(&self) -> Vec<(usize, usize)> {
        (0..self.states.len().saturating_sub(1))
            .filter(|&i| {
                self.states[i].kind == StateKind::RampValue
                    && self.states[i + 1].kind == StateKind::RampSlope
            })
            .map(|i| (i, i + 1))
            .collect()
    }

    /// Overrides the initial standard deviation of sensor state `index`.
    ///
    /// # Errors
    /// If `index` is out of range or `sd` is negative or not finite.
    pub fn set_initial_sd(&mut self, index: usize, sd: f64) -> Result<(), ErrorModelError> {
        if !(sd.is_finite() && sd >= 0.0) {
            return Err(ErrorModelError::InvalidOption(format!(
                "initial σ {sd} of sensor state {index} must be finite and ≥ 0"
            )));
        }
        let n = self.states.len();
        let state = self.states.get_mut(index).ok_or_else(|| {
            ErrorModelError::InvalidOption(format!("sensor state {index} of {n}"))
        })?;
        state.initial_sd = sd;
        Ok(())
    }

    /// Multiplies the σ of every sensor state's driving noise by `k` (its PSD by k²) and,
    /// for the stationary ones (GM, Gauss-Markov scale factor), their initial σ with it;
    /// random walks start at 0 still, and random constants (turn-on biases, constant scale
    /// factors, ramp slopes) and the white noise on the navigation block keep their values.
    /// The knob of the consistency tuning on real data.
    ///
    /// # Errors
    /// Unless `k` is positive and finite.
    pub fn scale_sensor_noise(&mut self, k: f64) -> Result<(), ErrorModelError> {
        if !(k.is_finite() && k > 0.0) {
            return Err(ErrorModelError::InvalidOption(format!(
                "sensor noise scale {k} must be positive and finite"
            )));
        }
        for s in &mut self.states {
            match &mut s.kind {
                StateKind::FirstOrder { beta, psd } | StateKind::ScaleFactor { beta, psd } => {
                    *psd *= k * k;
                    if *beta > 0.0 {
                        s.initial_sd *= k;
                    }
                }
                StateKind::RampValue | StateKind::RampSlope | StateKind::TurnOnBias => {}
            }
        }
        self.noise_scale *= k;
        Ok(())
    }

    /// The product of the factors [`ErrorModel::scale_sensor_noise`] applied (1 as built).
    pub fn sensor_noise_scale(&self) -> f64 {
        self.noise_scale
    }

    /// Per-channel bias (sum of the bias-type states) and scale factor (sum of the scale
    /// states) of the sensor-state values `x` (length [`ErrorModel::n_sensor_states`]).
    pub fn channel_errors(&self, x: &[f64]) -> ([f64; 6], [f64; 6]) {
        let mut bias = [0.0; 6];
        let mut scale = [0.0; 6];
        for (s, v) in self.states.iter().zip(x) {
            match s.feed() {
                Feed::Bias => bias[s.channel] += v,
                Feed::Scale => scale[s.channel] += v,
                Feed::None => {}
            }
        }
        (bias, scale)
    }
}

/// The first-order (single Gauss-Markov) approximation of a model's correlated part: one GM
/// whose stationary variance is the sum of the stationary variances σ²_i of the model's
/// GM/AR1 components (0 < φ < 1) and whose correlation time is their variance-weighted mean,
/// τ = Σ σ²_i τ_i / Σ σ²_i, so that it also has the same integral of the autocovariance
/// (the same PSD at zero frequency, which is what sets the long-term growth of the
/// navigation errors). Per-sample parameters at `dt_sample_s` [s]. `None` when the model has
/// no GM component.
pub fn equivalent_gauss_markov(model: &[Process], dt_sample_s: f64) -> Option<Process> {
    let (mut var, mut var_tau) = (0.0, 0.0);
    for p in model {
        if let Process::Ar1 { phi, sigma2 } = *p
            && phi > 0.0
            && phi < 1.0
        {
            let v = sigma2 / ((1.0 - phi) * (1.0 + phi));
            let tau = -dt_sample_s / phi.ln();
            var += v;
            var_tau += v * tau;
        }
    }
    (var > 0.0).then(|| Process::gauss_markov(var / var_tau, var, dt_sample_s))
}

/// The standard (15-state) model of a channel from its full model: the state-less white
/// processes (WN, QN) kept as they are, plus [`equivalent_gauss_markov`] of the GM components;
/// RW, DR and everything else dropped.
pub fn first_order_approximation(model: &[Process], dt_sample_s: f64) -> Vec<Process> {
    let mut out: Vec<Process> = model
        .iter()
        .filter(|p| matches!(p, Process::WhiteNoise { .. } | Process::Quantization { .. }))
        .copied()
        .collect();
    out.extend(equivalent_gauss_markov(model, dt_sample_s));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 0.005;

    fn gm(tau: f64, sd: f64) -> Process {
        Process::gauss_markov(1.0 / tau, sd * sd, DT)
    }

    fn extended_model(scale: f64) -> Vec<Process> {
        vec![
            Process::white_noise_from_density(1e-4 * scale, DT),
            gm(10.0, 2e-5 * scale),
            gm(100.0, 1e-5 * scale),
            gm(1000.0, 5e-6 * scale),
            Process::random_walk_from_coefficient(1e-7 * scale, DT),
        ]
    }

    fn all(model: Vec<Process>) -> [Vec<Process>; 6] {
        std::array::from_fn(|_| model.clone())
    }

    #[test]
    fn standard_layout_has_15_states() {
        let layout =
            ErrorModel::new(&all(vec![gm(300.0, 1e-4)]), DT, &LayoutOptions::default()).unwrap();
        assert_eq!(layout.n_states(), 15);
        for c in 0..6 {
            assert_eq!(layout.channel_range(c), c..c + 1);
            assert_eq!(layout.states()[c].channel, c);
            assert_eq!(layout.white_psd(c), 0.0);
            let s = layout.states()[c];
            assert!((s.initial_sd - 1e-4).abs() < 1e-15);
            assert_eq!(s.feed(), Feed::Bias);
        }
        // One GM + WN: still 15.
        let with_wn = all(vec![Process::WhiteNoise { sigma2: 1e-6 }, gm(300.0, 1e-4)]);
        let layout = ErrorModel::new(&with_wn, DT, &LayoutOptions::default()).unwrap();
        assert_eq!(layout.n_states(), 15);
        assert!((layout.white_psd(4) - 1e-6 * DT).abs() < 1e-22);
    }

    #[test]
    fn extended_layout_has_39_states() {
        let models: [Vec<Process>; 6] =
            std::array::from_fn(|c| extended_model(if c < 3 { 1.0 } else { 100.0 }));
        let options = LayoutOptions::with_turn_on_bias(5e-5, 0.01);
        let layout = ErrorModel::new(&models, DT, &options).unwrap();
        assert_eq!(layout.n_states(), 39);
        for c in 0..6 {
            let r = layout.channel_range(c);
            assert_eq!(r, 5 * c..5 * c + 5);
            let states = &layout.states()[r];
            assert!(
                states
                    .iter()
                    .all(|s| s.channel == c && s.feed() == Feed::Bias)
            );
            assert_eq!(states[0].process, Some(1));
            assert_eq!(states[3].process, Some(4));
            assert_eq!(states[4].kind, StateKind::TurnOnBias);
            // RW starts at 0, GMs at their stationary σ.
            assert_eq!(states[3].initial_sd, 0.0);
            let scale = if c < 3 { 1.0 } else { 100.0 };
            assert!((states[1].initial_sd - 1e-5 * scale).abs() < 1e-12 * scale);
            // WN adds its PSD N² to the navigation block.
            let n = 1e-4 * scale;
            assert!((layout.white_psd(c) - n * n).abs() < 1e-12 * n * n);
        }
        assert_eq!(layout.states()[4].initial_sd, 5e-5);
        assert_eq!(layout.states()[29].initial_sd, 0.01);
        // With scale factors on both sensor types: 45.
        let options = LayoutOptions {
            gyro_scale: Some(ScaleFactorOptions {
                sd: 1e-3,
                corr_time_s: None,
            }),
            accel_scale: Some(ScaleFactorOptions {
                sd: 1e-3,
                corr_time_s: Some(3600.0),
            }),
            ..options
        };
        let layout = ErrorModel::new(&models, DT, &options).unwrap();
        assert_eq!(layout.n_states(), 45);
        let sf = layout.states()[5];
        assert_eq!(sf.feed(), Feed::Scale);
        assert_eq!(sf.transition(1.0), 1.0);
        assert_eq!(sf.noise(1.0), 0.0);
        let sf = layout.states()[35];
        assert!((sf.noise(1.0) - 1e-6 * (1.0 - (-2.0f64 / 3600.0).exp())).abs() < 1e-18);
    }

    #[test]
    fn a_model_fitted_at_another_rate_gives_the_same_filter() {
        // The extended model estimated at 200 Hz (DT) and the same model carried to 100 Hz:
        // the layout is built in continuous time, so both give the same states, β, driving
        // PSDs, initial σ and white-noise PSDs — the filter does not depend on the rate of
        // the static log its models come from.
        let at_200: [Vec<Process>; 6] =
            std::array::from_fn(|c| extended_model(if c < 3 { 1.0 } else { 100.0 }));
        let at_100 = at_200
            .clone()
            .map(|m| m.iter().map(|p| p.resampled(DT, 0.01).unwrap()).collect());
        let options = LayoutOptions::with_turn_on_bias(5e-5, 0.01);
        let a = ErrorModel::new(&at_200, DT, &options).unwrap();
        let b = ErrorModel::new(&at_100, 0.01, &options).unwrap();
        assert_eq!(a.n_states(), 39);
        assert_eq!(a.n_states(), b.n_states());
        // β = −ln φ/dt recovers to ε/(β dt) ≈ 2e-11 for the 1000 s GM at 200 Hz, so the
        // first-order quantities agree to 1e-9; the white-noise PSDs (σ²·dt) to 1e-12.
        let close = |x: f64, y: f64, tol: f64| (x - y).abs() <= tol * x.abs().max(y.abs());
        for (x, y) in a.states().iter().zip(b.states()) {
            assert!(close(x.initial_sd, y.initial_sd, 1e-9), "{x:?} vs {y:?}");
            match (x.kind, y.kind) {
                (
                    StateKind::FirstOrder { beta: b1, psd: q1 },
                    StateKind::FirstOrder { beta: b2, psd: q2 },
                ) => {
                    assert!(close(b1, b2, 1e-9), "{b1} vs {b2}");
                    assert!(close(q1, q2, 1e-9), "{q1} vs {q2}");
                }
                (k1, k2) => assert_eq!(k1, k2),
            }
        }
        for c in 0..6 {
            assert!(close(a.white_psd(c), b.white_psd(c), 1e-12), "channel {c}");
        }
    }

    #[test]
    fn per_channel_constructor() {
        let gm = gm(100.0, 1e-4);
        let pairs = vec![
            (CHANNELS[4], vec![gm]),
            (CHANNELS[0], vec![Process::WhiteNoise { sigma2: 1e-6 }, gm]),
        ];
        let layout =
            ErrorModel::from_channel_models(&pairs, DT, &LayoutOptions::default()).unwrap();
        assert_eq!(layout.n_states(), 11);
        assert_eq!(layout.channel_range(0), 0..1);
        assert_eq!(layout.channel_range(4), 1..2);
        assert!(layout.channel_range(2).is_empty());
        assert_eq!(layout.states()[1].channel_id(), CHANNELS[4]);
        assert_eq!(channel_index(CHANNELS[4]), 4);
        let twice = vec![(CHANNELS[1], vec![gm]), (CHANNELS[1], vec![gm])];
        assert!(ErrorModel::from_channel_models(&twice, DT, &LayoutOptions::default()).is_err());
    }

    #[test]
    fn white_processes_add_no_states() {
        let wn = all(vec![
            Process::WhiteNoise { sigma2: 1e-6 },
            Process::Quantization { q2: 1e-8 },
            Process::Ar1 {
                phi: -0.3,
                sigma2: 1e-7,
            },
        ]);
        let layout = ErrorModel::new(&wn, DT, &LayoutOptions::default()).unwrap();
        assert_eq!(layout.n_states(), 9);
        let expected = (1e-6 + 2e-8 + 1e-7 / 0.91) * DT;
        assert!((layout.white_psd(0) - expected).abs() < 1e-12 * expected);
        assert!(layout.ramps().is_empty());
    }

    #[test]
    fn drift_adds_a_ramp_pair() {
        let models = all(vec![Process::drift_from_slope(2e-7, DT), gm(50.0, 1e-4)]);
        let layout = ErrorModel::new(&models, DT, &LayoutOptions::default()).unwrap();
        assert_eq!(layout.n_states(), 9 + 18);
        assert_eq!(layout.ramps().len(), 6);
        assert_eq!(layout.ramps()[1], (3, 4));
        let (value, slope) = (layout.states()[3], layout.states()[4]);
        assert_eq!(value.kind, StateKind::RampValue);
        assert_eq!(value.feed(), Feed::Bias);
        assert_eq!(slope.feed(), Feed::None);
        assert!((slope.initial_sd - 2e-7).abs() < 1e-20);
        let (bias, _) = layout.channel_errors(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]);
        assert_eq!(bias[0], 1.0 + 3.0);
        assert_eq!(bias[1], 4.0 + 6.0);
    }

    #[test]
    fn invalid_inputs_are_rejected() {
        let mut models = all(vec![gm(100.0, 1e-4)]);
        models[4] = vec![Process::WhiteNoise { sigma2: -1.0 }];
        let err = ErrorModel::new(&models, DT, &LayoutOptions::default()).unwrap_err();
        assert!(matches!(err, ErrorModelError::Process { index: 0, .. }));
        assert!(err.to_string().starts_with("accel_y process 0"), "{err}");
        models[4] = vec![Process::RandomWalk { gamma2: 0.0 }];
        assert!(matches!(
            ErrorModel::new(&models, DT, &LayoutOptions::default()),
            Err(ErrorModelError::DegenerateState { index: 0, .. })
        ));
        models[4] = vec![gm(100.0, 1e-4)];
        let mut options = LayoutOptions::with_turn_on_bias(1e-5, 0.0);
        assert!(matches!(
            ErrorModel::new(&models, DT, &options),
            Err(ErrorModelError::InvalidOption(_))
        ));
        options.turn_on_bias_sd[3] = Some(1e-3);
        options.turn_on_bias_sd[4] = Some(1e-3);
        options.turn_on_bias_sd[5] = Some(1e-3);
        let mut layout = ErrorModel::new(&models, DT, &options).unwrap();
        assert!(layout.set_initial_sd(99, 1.0).is_err());
        assert!(layout.set_initial_sd(0, f64::NAN).is_err());
        layout.set_initial_sd(0, 2e-4).unwrap();
        assert_eq!(layout.states()[0].initial_sd, 2e-4);
    }

    #[test]
    fn equivalent_gm_matches_variance_and_correlation_integral() {
        let model = extended_model(1.0);
        let Some(Process::Ar1 { phi, sigma2 }) = equivalent_gauss_markov(&model, DT) else {
            panic!("no GM")
        };
        let var = sigma2 / (1.0 - phi * phi);
        let expected_var = 4e-10 + 1e-10 + 2.5e-11;
        assert!((var - expected_var).abs() < 1e-9 * expected_var);
        let tau = -DT / phi.ln();
        let expected_tau = (4e-10 * 10.0 + 1e-10 * 100.0 + 2.5e-11 * 1000.0) / expected_var;
        assert!((tau - expected_tau).abs() < 1e-6 * expected_tau, "{tau}");
        let standard = first_order_approximation(&model, DT);
        assert_eq!(standard.len(), 2);
        assert_eq!(standard[0], model[0]);
        assert_eq!(equivalent_gauss_markov(&[model[0]], DT), None);
    }
}
