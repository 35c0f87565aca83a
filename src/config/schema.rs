//! The pipeline file as written: serde structs that keep the TOML spans of every value a later
//! check may need to point at. One table per concept, `deny_unknown_fields` everywhere and no
//! tagged enums or `flatten` (they would lose the spans). Validation into typed structs is in
//! `validate.rs`; the README's pipeline reference documents these fields.

use std::collections::BTreeMap;

use serde::Deserialize;
use toml::Spanned;

/// The whole file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawPipeline {
    pub pipeline: Spanned<RawMeta>,
    #[serde(default)]
    pub unit: Vec<Spanned<RawUnit>>,
    pub analysis: Option<Spanned<RawAnalysis>>,
    pub contamination: Option<Spanned<RawContamination>>,
    pub models: Option<Spanned<RawModels>>,
    /// Source settings every unit inherits (a unit's own keys win).
    pub defaults: Option<Spanned<RawDefaults>>,
    pub trajectory: Option<Spanned<RawTrajectory>>,
    /// `[filter.<name>]`: the filter variants, in name order.
    #[serde(default)]
    pub filter: BTreeMap<String, Spanned<RawFilter>>,
    pub outages: Option<Spanned<RawOutages>>,
    pub report: Option<Spanned<RawReport>>,
    /// `[executor.slurm]`: how `--executor slurm` submits the stage jobs.
    pub executor: Option<Spanned<RawExecutor>>,
    /// `[study]`: the Monte-Carlo navigation study over realisations of the simulated drive.
    pub study: Option<Spanned<RawStudy>>,
}

/// `[study]`: every filter variant on N realisations of each simulated drive.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawStudy {
    pub realisations: Spanned<u32>,
    /// Realisation r simulates with seed `seed + r` (default: the trajectory's seed).
    pub seed: Option<u64>,
    /// Each outage start moved by a uniform draw in ±this per realisation [s] (default 0).
    pub outage_jitter_s: Option<Spanned<f64>>,
    /// Level of the intervals (default 0.95).
    pub confidence: Option<Spanned<f64>>,
    /// Bootstrap resamples of the paired ratios (default 2000).
    pub bootstrap_resamples: Option<Spanned<u32>>,
}

/// `[executor]`: settings of the executors other than the local one.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawExecutor {
    pub slurm: Option<Spanned<RawSlurm>>,
}

/// `[executor.slurm]`: partition, extra `sbatch` options and per-kind resources.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawSlurm {
    pub partition: Option<String>,
    /// Further `sbatch` options for every job, e.g. `["--account=lab"]`.
    pub args: Option<Vec<String>>,
    /// `resources.<kind> = { cpus = 2, memory = "4 GiB", time = "30 min" }`.
    #[serde(default)]
    pub resources: BTreeMap<String, Spanned<RawResources>>,
}

/// One kind's job resources.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawResources {
    pub cpus: Option<Spanned<u32>>,
    /// `"4 GiB"`, `"512 MiB"`.
    pub memory: Option<Spanned<String>>,
    /// `"30 min"`, `"2 h"`.
    pub time: Option<Spanned<String>>,
}

/// `[defaults]`: partial source tables merged key by key into every unit's.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawDefaults {
    #[serde(rename = "static")]
    pub static_log: Option<Spanned<RawImuSource>>,
    pub dynamic: Option<Spanned<RawImuSource>>,
}

/// `[trajectory]`: a simulated drive for the units without a dynamic log.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawTrajectory {
    /// A preset of `sim::trajectory`: `"straight-with-turns"`.
    pub profile: Spanned<String>,
    /// Length of the drive [s] (default: the whole preset; shorter cuts it).
    pub duration_s: Option<Spanned<f64>>,
    pub imu_rate_hz: Spanned<f64>,
    pub gnss_rate_hz: Spanned<f64>,
    /// GNSS position noise σ north, east, down [m].
    pub gnss_sigma_m: Option<Spanned<[f64; 3]>>,
    /// Start `[latitude deg, longitude deg, ellipsoidal height m]`.
    pub start: Option<Spanned<[f64; 3]>>,
    /// Initial heading [deg from north].
    pub heading_deg: Option<f64>,
    /// Body pitch per longitudinal acceleration (squat and dive) [deg per m/s²] (default the
    /// preset's 0.573, i.e. 0.01 rad per m/s²; 0 keeps the body along its velocity, so a
    /// non-holonomic constraint holds exactly).
    pub pitch_per_accel_deg: Option<Spanned<f64>>,
    pub seed: Option<u64>,
    /// A unit whose (calibrated) static log supplies the IMU noise.
    pub noise_from: Option<Spanned<String>>,
}

/// `[unit.nav]`: mounting and initialisation of a unit's navigation.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawUnitNav {
    /// GNSS antenna in body FRD relative to the IMU [m].
    pub lever_arm_m: Option<Spanned<Vec<f64>>>,
    /// σ north, east, down [m] of fixes that carry none (or of every fix, see
    /// `gnss_sigma_source`).
    pub gnss_sigma_m: Option<Spanned<[f64; 3]>>,
    /// `"file"` (default: a fix's own σ when it has one) or `"config"` (`gnss_sigma_m` for
    /// every fix).
    pub gnss_sigma_source: Option<Spanned<String>>,
    /// Largest distance of a GNSS epoch from an IMU epoch at which it is applied there
    /// instead of splitting the IMU interval [s] (default 0.001, KF-GINS).
    pub time_tolerance_s: Option<Spanned<f64>>,
    /// Also update with the GNSS velocities.
    pub velocity_update: Option<bool>,
    /// Initial attitude σ roll, pitch, yaw [deg] (default [1, 1, 3]).
    pub attitude_sd_deg: Option<Spanned<[f64; 3]>>,
    /// Speed above which the vehicle counts as moving [m/s] (default 1).
    pub moving_speed_m_s: Option<Spanned<f64>>,
    /// Speed above which the vehicle is no longer at rest [m/s] (default 0.1).
    pub rest_speed_m_s: Option<Spanned<f64>>,
    /// An explicit start instead of the automatic one.
    pub initial: Option<Spanned<RawInitial>>,
    /// The start procedure: `{ attitude = "level" | "truth", gyro_bias = "rest" | "none" }`.
    pub start: Option<Spanned<RawStart>>,
    /// A known bias removed from every axis of the dynamic log before filtering, e.g. a data
    /// set's nominal static bias: `{ gyro = "3 deg/s", accel = "50 mg" }`.
    pub bias_correction: Option<Spanned<RawTurnOnBias>>,
    /// The non-holonomic constraint of the variants that ask for it.
    pub nhc: Option<Spanned<RawNhc>>,
    /// The zero-velocity (and zero-rate) update of the variants that ask for it.
    pub zupt: Option<Spanned<RawZupt>>,
    /// The standstill detector the ZUPT uses.
    pub standstill: Option<Spanned<RawStandstill>>,
}

/// `start = { attitude = "level", gyro_bias = "rest" }`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawStart {
    /// `"level"` (roll and pitch levelled at rest) or `"truth"` (a simulated drive's true
    /// attitude perturbed by `attitude_sd_deg`).
    pub attitude: Option<Spanned<String>>,
    /// `"rest"` (the rest-mean gyro bias removed before filtering) or `"none"`.
    pub gyro_bias: Option<Spanned<String>>,
}

/// `nhc = { vehicle_rotation_deg, lever_arm_m, sigma_m_s, rate_hz }`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawNhc {
    /// ZYX Euler angles (roll, pitch, yaw) of the vehicle frame in the body frame [deg].
    pub vehicle_rotation_deg: Option<Spanned<[f64; 3]>>,
    /// The constrained point (rear axle) in body FRD relative to the IMU [m].
    pub lever_arm_m: Option<Spanned<Vec<f64>>>,
    /// σ of the lateral and the vertical velocity [m/s].
    pub sigma_m_s: Option<Spanned<[f64; 2]>>,
    /// Updates per second (0: every IMU epoch).
    pub rate_hz: Option<Spanned<f64>>,
}

/// `zupt = { velocity_sigma_m_s, rate_sigma, rate_hz }`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawZupt {
    pub velocity_sigma_m_s: Option<Spanned<f64>>,
    /// σ of the zero-angular-rate update, e.g. `"0.02 deg/s"`, or `"none"` for no ZARU.
    pub rate_sigma: Option<Spanned<String>>,
    pub rate_hz: Option<Spanned<f64>>,
}

/// `standstill = { smoothing_s, window_s, accel_sd, gyro_sd, min_duration_s }`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawStandstill {
    pub smoothing_s: Option<Spanned<f64>>,
    pub window_s: Option<Spanned<f64>>,
    /// Threshold on the σ of the smoothed specific force, e.g. `"0.08 m/s^2"`.
    pub accel_sd: Option<Spanned<String>>,
    /// Threshold on the σ of the smoothed angular rate, e.g. `"0.5 deg/s"`.
    pub gyro_sd: Option<Spanned<String>>,
    pub min_duration_s: Option<Spanned<f64>>,
}

/// `initial = { time_s, position = [lat deg, lon deg, h m], velocity_ned_m_s, rpy_deg }`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawInitial {
    pub time_s: Spanned<f64>,
    pub position: [f64; 3],
    pub velocity_ned_m_s: [f64; 3],
    pub rpy_deg: [f64; 3],
}

/// `[filter.<name>]`: one filter variant.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawFilter {
    /// `"acf"`, `"selected"`, `"explicit"` or `"simulated"`.
    pub errors: Spanned<String>,
    /// The unit whose results supply the models (default: the drive's unit).
    pub models_from: Option<Spanned<String>>,
    /// The drives (unit ids) this variant runs on (default: every drive).
    pub drives: Option<Vec<Spanned<String>>>,
    /// Random-constant turn-on bias σ per sensor type.
    pub turn_on_bias: Option<Spanned<RawTurnOnBias>>,
    /// Scale-factor states per sensor type.
    pub scale_factor: Option<Spanned<RawScaleFactor>>,
    /// `"constant"` (default) or `"tentative"`: what an ACF fit without correlation gives.
    pub no_correlation: Option<Spanned<String>>,
    /// Land-vehicle constraints: any of `"nhc"`, `"zupt"` (settings in `[unit.nav]`).
    pub constraints: Option<Vec<Spanned<String>>>,
    /// Factor on the σ of the sensor states' driving noise (default 1; the consistency
    /// tuning's knob).
    pub noise_scale: Option<Spanned<f64>>,
    /// Choose `noise_scale` by the consistency tuning instead.
    pub tune: Option<Spanned<RawTune>>,
    /// Explicit models (`errors = "explicit"`), the keys of a simulated axis without `bias`:
    /// per sensor, or per axis (`gyro_x`, …; these win over the sensor's).
    pub gyro: Option<Spanned<RawAxisModel>>,
    pub accel: Option<Spanned<RawAxisModel>>,
    pub gyro_x: Option<Spanned<RawAxisModel>>,
    pub gyro_y: Option<Spanned<RawAxisModel>>,
    pub gyro_z: Option<Spanned<RawAxisModel>>,
    pub accel_x: Option<Spanned<RawAxisModel>>,
    pub accel_y: Option<Spanned<RawAxisModel>>,
    pub accel_z: Option<Spanned<RawAxisModel>>,
}

impl RawFilter {
    /// The per-axis model keys, gyro x … accel z.
    pub(crate) fn axis_models(&self) -> [&Option<Spanned<RawAxisModel>>; 6] {
        [
            &self.gyro_x,
            &self.gyro_y,
            &self.gyro_z,
            &self.accel_x,
            &self.accel_y,
            &self.accel_z,
        ]
    }
}

/// `tune = { noise_scale = [1, 2, 5, 10, 20], sets = ["15s"], share = 0.9 }`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawTune {
    /// The factors to try.
    pub noise_scale: Spanned<Vec<f64>>,
    /// The outage sets the factor is chosen on (default: every set).
    pub sets: Option<Vec<Spanned<String>>>,
    /// Share of the outage epochs inside 3σ horizontally each set must reach (default 0.9).
    pub share: Option<Spanned<f64>>,
}

/// `scale_factor = { gyro_ppm = 1000, accel_ppm = 1000, tau_s = 3600 }`: one state per axis of
/// each sensor given, σ in ppm, a Gauss–Markov of correlation time `tau_s` or else constant.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawScaleFactor {
    pub gyro_ppm: Option<Spanned<f64>>,
    pub accel_ppm: Option<Spanned<f64>>,
    pub tau_s: Option<Spanned<f64>>,
}

/// `turn_on_bias = { gyro = "0.05 deg/s", accel = "20 mg" }`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawTurnOnBias {
    pub gyro: Spanned<String>,
    pub accel: Spanned<String>,
}

/// `[outages]`: windows without GNSS, explicit or scheduled.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawOutages {
    /// `[[start, end], …]` [s from the start of the drive].
    pub windows_s: Option<Spanned<Vec<Spanned<[f64; 2]>>>>,
    /// `[[start, end], …]` [GPS seconds of week].
    pub windows_gps_sow: Option<Spanned<Vec<Spanned<[f64; 2]>>>>,
    pub schedule: Option<Spanned<RawSchedule>>,
    /// No outage starts earlier than this after the start of the drive [s] (default 0).
    pub convergence_s: Option<Spanned<f64>>,
    /// `[[outages.set]]`: several named outage sets instead of one.
    pub set: Option<Vec<Spanned<RawOutageSet>>>,
    /// The `id` of the set shown where only one is (default: the first).
    pub primary: Option<Spanned<String>>,
}

/// `[[outages.set]]`: one named set of windows.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawOutageSet {
    pub id: Spanned<String>,
    /// A caption, e.g. "15 s outages every 45 s".
    pub title: Option<String>,
    pub windows_s: Option<Spanned<Vec<Spanned<[f64; 2]>>>>,
    pub windows_gps_sow: Option<Spanned<Vec<Spanned<[f64; 2]>>>>,
    pub schedule: Option<Spanned<RawSchedule>>,
}

/// `schedule = { start_s | first_gps_sow, length_s, every_s | gap_s, end_margin_s, count }`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawSchedule {
    /// First start [s after the start of the drive].
    pub start_s: Option<Spanned<f64>>,
    /// First start [GPS seconds of week].
    pub first_gps_sow: Option<Spanned<f64>>,
    pub length_s: Spanned<f64>,
    /// Start-to-start period [s].
    pub every_s: Option<Spanned<f64>>,
    /// GNSS time between one outage's end and the next one's start [s].
    pub gap_s: Option<Spanned<f64>>,
    pub end_margin_s: Option<Spanned<f64>>,
    pub count: Option<Spanned<u32>>,
}

/// `[report]`: render the report at the end of `driftlab run` (absent: no report).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawReport {
    /// Title of the report (default: the pipeline's `title`).
    pub title: Option<String>,
    /// `["html", "pdf"]` (default both).
    pub formats: Option<Vec<Spanned<String>>>,
    /// A folder whose `report.html.j2` / `report.typ` replace the embedded templates,
    /// relative to the pipeline file.
    pub templates: Option<Spanned<String>>,
}

/// `[models]`: the GMWM over a model set and the WIC selection (absent: no GMWM).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawModels {
    /// A preset: `"paper-44"`.
    pub set: Option<Spanned<String>>,
    /// An explicit list of model strings, e.g. `["3GM+WN+RW", "GM+WN"]`.
    pub models: Option<Vec<Spanned<String>>>,
    /// Every non-empty sub-model of this full model, e.g. `"3GM+WN+QN+RW+DR"` (63 models).
    pub nested: Option<Spanned<String>>,
    /// `"smallest-wic"` (default) or `"smallest-adequate"` (smallest model with p > `alpha`).
    pub rule: Option<RawRule>,
    /// Significance level of the goodness-of-fit test of `smallest-adequate` (default 0.05).
    pub adequacy_alpha: Option<Spanned<f64>>,
    /// The optimism of the WIC: `"asymptotic"` (default) or `"bootstrap"` (parametric).
    pub optimism: Option<RawOptimism>,
    /// The WV covariance of the asymptotic optimism: `"analytic"` (default), `"bootstrap"` or
    /// `"intervals"`.
    pub covariance: Option<RawCovariance>,
    /// Replicates of the bootstraps (default 50).
    pub bootstrap_replicates: Option<Spanned<u32>>,
    /// Seed of the starts and the bootstraps.
    pub seed: Option<u64>,
    /// Generated starting points per fit (default 12).
    pub starts: Option<Spanned<u32>>,
    /// Units (at least two, with static logs at one rate) fitted jointly as replicates of one
    /// sensor type, e.g. `["imu1", "imu2", "imu3", "imu4"]`.
    pub joint: Option<Spanned<Vec<Spanned<String>>>>,
    /// Models at given parameters (datasheet, publication) evaluated on every static log.
    pub evaluate: Option<Vec<Spanned<RawEvaluate>>>,
}

/// `[[models.evaluate]]`: a model at given physical parameters, per sensor or per axis, with
/// the keys of a simulation's axis models.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawEvaluate {
    /// A short name for the outputs, e.g. `"datasheet"`.
    pub name: Spanned<String>,
    /// Per sensor, or per axis (`gyro_x`, …; these win over the sensor's).
    pub gyro: Option<Spanned<RawAxisModel>>,
    pub accel: Option<Spanned<RawAxisModel>>,
    pub gyro_x: Option<Spanned<RawAxisModel>>,
    pub gyro_y: Option<Spanned<RawAxisModel>>,
    pub gyro_z: Option<Spanned<RawAxisModel>>,
    pub accel_x: Option<Spanned<RawAxisModel>>,
    pub accel_y: Option<Spanned<RawAxisModel>>,
    pub accel_z: Option<Spanned<RawAxisModel>>,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub(crate) enum RawRule {
    SmallestWic,
    SmallestAdequate,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "lowercase")]
pub(crate) enum RawOptimism {
    Asymptotic,
    Bootstrap,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "lowercase")]
pub(crate) enum RawCovariance {
    Intervals,
    Bootstrap,
    Analytic,
}

/// `[analysis]`: the stochastic characterisation of every static log.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawAnalysis {
    /// `"none"` (correct statistics, default) or `"simts"` (the reference R packages' quirks).
    pub compat: Option<RawCompat>,
    /// 1 − confidence level of every interval (default 0.05).
    pub alpha: Option<Spanned<f64>>,
    pub acf: Option<Spanned<RawAcf>>,
    pub allan: Option<Spanned<RawAllan>>,
    pub wavelet: Option<Spanned<RawWavelet>>,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "lowercase")]
pub(crate) enum RawCompat {
    None,
    Simts,
}

/// `[analysis.acf]`: autocorrelation and the first-order Gauss–Markov fit.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawAcf {
    pub enabled: Option<bool>,
    /// Longest lag searched for the 1/e crossing [s] (default N/20 samples).
    pub max_search_lag_s: Option<Spanned<f64>>,
    /// The fit uses lags up to this many correlation times (default 1).
    pub fit_correlation_times: Option<Spanned<f64>>,
    /// First lag fitted (default 1; lag 0 holds the white noise).
    pub first_lag: Option<Spanned<u64>>,
}

/// `[analysis.allan]`: overlapping Allan variance.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawAllan {
    pub enabled: Option<bool>,
    /// `"octave"` (default) or `"dense"`.
    pub clusters: Option<RawClusters>,
    /// Points per decade of the dense grid (default 10).
    pub per_decade: Option<Spanned<u32>>,
    /// Explicit cluster sizes [samples] (replaces `clusters`).
    pub cluster_sizes: Option<Spanned<Vec<u64>>>,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "lowercase")]
pub(crate) enum RawClusters {
    Octave,
    Dense,
}

/// `[analysis.wavelet]`: Haar wavelet variance, classical and robust.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawWavelet {
    pub enabled: Option<bool>,
    /// `"estimation"` (J = ⌊log2 N⌋, default) or `"tables"` (⌊log2 N⌋ − 1, the `wv` tables).
    pub levels: Option<RawLevels>,
    /// An explicit number of levels J (replaces `levels`).
    pub max_level: Option<Spanned<u32>>,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "lowercase")]
pub(crate) enum RawLevels {
    Estimation,
    Tables,
}

/// `[contamination]`: the robust-vs-classical wavelet variance test.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawContamination {
    /// Nominal efficiency of the robust estimator at the Gaussian (default 0.6).
    pub efficiency: Option<Spanned<f64>>,
    /// Relative robust/classical difference below which disjoint intervals do not count
    /// (default 0.05).
    pub tolerance: Option<Spanned<f64>>,
    /// Which WV later stages use: `"auto"` (robust where contaminated; default),
    /// `"classical"` or `"robust"`.
    pub wv: Option<RawWvChoice>,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "lowercase")]
pub(crate) enum RawWvChoice {
    Auto,
    Classical,
    Robust,
}

/// `[pipeline]`: identity of the study and where its outputs go.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawMeta {
    pub name: Spanned<String>,
    pub title: Option<String>,
    /// Output folder, relative to the pipeline file (default `out/<name>`).
    pub output: Option<Spanned<String>>,
    /// Folder that data paths are relative to, itself relative to the pipeline file (default:
    /// the pipeline's folder); `--data-root` or `DRIFTLAB_DATA_ROOT` override it.
    pub data_root: Option<Spanned<String>>,
}

/// `[[unit]]`: one IMU unit and its sources.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawUnit {
    /// The unit's id; with `glob`, the default is each file's stem (`imu1` for `imu1.csv.gz`).
    pub id: Option<Spanned<String>>,
    /// One unit per static log matching this pattern (`*` and `?` in the file name), e.g.
    /// `"static/adis16405/imu*.csv.gz"`; the unit's `[unit.static]` table gives the rest.
    pub glob: Option<Spanned<String>>,
    pub label: Option<String>,
    #[serde(rename = "static")]
    pub static_log: Option<Spanned<RawImuSource>>,
    pub dynamic: Option<Spanned<RawImuSource>>,
    pub gnss: Option<Spanned<RawPositionSource>>,
    pub reference: Option<Spanned<RawPositionSource>>,
    pub calibration: Option<Spanned<RawCalibration>>,
    pub nav: Option<Spanned<RawUnitNav>>,
    /// A precomputed wavelet variance (instead of a static log), e.g. from the R packages.
    pub wv: Option<Spanned<RawWvInput>>,
}

/// `[unit.wv]`: a wavelet-variance table (columns `variance`, `ci_low`, `ci_high` and a scale).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawWvInput {
    pub path: Spanned<String>,
    /// Sampling rate of the series the WV was computed from [Hz].
    pub rate_hz: Spanned<f64>,
    /// Length of that series [samples] (degrees of freedom, bootstraps).
    pub samples: Spanned<u64>,
    /// The scale column (default `scale_s`) and its unit: `"s"` (default) or `"samples"`.
    pub scale_column: Option<String>,
    pub scale_unit: Option<Spanned<String>>,
    /// Confidence level of the intervals in the table (default 0.95).
    pub confidence: Option<Spanned<f64>>,
    /// A text column naming each row's axis, when the table holds several axes.
    pub axis_column: Option<String>,
    /// Channel → its value in `axis_column` (or, without it, the one channel of the table),
    /// e.g. `{ gyro_x = "Gyro.X" }`.
    pub axes: Spanned<std::collections::BTreeMap<String, Spanned<String>>>,
    /// The signal's unit per sensor; the variances are in its square, e.g. `{ gyro = "deg/s" }`.
    pub unit: RawSensorUnits,
}

/// A unit per sensor type.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawSensorUnits {
    pub gyro: Option<Spanned<String>>,
    pub accel: Option<Spanned<String>>,
}

/// `[unit.calibration]`: six-position accelerometer and rate-table gyroscope tests, from a log
/// with declared windows or simulated.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawCalibration {
    /// `"normal"` (normal gravity at `latitude_deg`/`height_m`) or a quantity like
    /// `"9.80665 m/s^2"`; default normal gravity when the latitude is given, else standard.
    pub gravity: Option<Spanned<String>>,
    pub latitude_deg: Option<Spanned<f64>>,
    pub height_m: Option<Spanned<f64>>,
    pub method: Option<RawCalMethod>,
    /// Remove the vertical Earth rate in the rate test (`"remove"`, default when the latitude
    /// is given) or leave it in the bias (`"ignore"`).
    pub earth_rate: Option<RawEarthRate>,
    /// Which logs of the unit get corrected: any of `"static"`, `"dynamic"` (default both).
    pub apply: Option<Spanned<Vec<Spanned<String>>>>,
    /// The calibration log: the keys of an IMU file source.
    pub log: Option<Spanned<RawImuSource>>,
    /// Accelerometer positions: orientation and window in the log.
    pub positions: Option<Vec<Spanned<RawPosition>>>,
    /// Rate-table windows: orientation (spin axis up or down), table rate and window.
    pub rates: Option<Vec<Spanned<RawRate>>>,
    /// A static window for the gyro bias alone (with the Earth rate removed when the latitude
    /// is given: fully with `heading_deg`, else only its vertical part).
    pub static_gyro: Option<Spanned<RawStaticGyro>>,
    pub simulate: Option<Spanned<RawCalSimulate>>,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub(crate) enum RawCalMethod {
    ClosedForm,
    LeastSquares,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "lowercase")]
pub(crate) enum RawEarthRate {
    Remove,
    Ignore,
}

/// `{ orientation = "z down", window_s = [0, 60] }`, or a file of its own:
/// `{ orientation = "z down", path = "zdown.csv" }` (read with the log's columns; the whole
/// file unless `window_s` is given).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawPosition {
    pub orientation: Spanned<String>,
    pub window_s: Option<Spanned<[f64; 2]>>,
    pub path: Option<Spanned<String>>,
}

/// `{ orientation = "z up", rate = "90 deg/s", window_s = [0, 60] }` (or with `path`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawRate {
    pub orientation: Spanned<String>,
    pub rate: Spanned<String>,
    pub window_s: Option<Spanned<[f64; 2]>>,
    pub path: Option<Spanned<String>>,
}

/// `{ orientation = "z down", window_s = [0, 600], heading_deg = 30 }` (or with `path`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawStaticGyro {
    pub orientation: Spanned<String>,
    pub window_s: Option<Spanned<[f64; 2]>>,
    pub path: Option<Spanned<String>>,
    pub heading_deg: Option<f64>,
}

/// A simulated calibration run: the six positions, then ±`table_rate` about each axis.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawCalSimulate {
    pub rate_hz: Spanned<f64>,
    /// Length of every window [s].
    pub window_s: Spanned<f64>,
    pub seed: Option<u64>,
    /// Table rate of the gyro test (default `"90 deg/s"`).
    pub table_rate: Option<Spanned<String>>,
    pub accel: Option<Spanned<RawTriad>>,
    pub gyro: Option<Spanned<RawTriad>>,
}

/// Known errors of one sensor triad.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawTriad {
    /// Biases per axis, e.g. `["-0.0264 m/s^2", "-0.0091 m/s^2", "0.0133 m/s^2"]`.
    pub bias: Option<[Spanned<String>; 3]>,
    /// Scale-factor errors per axis [ppm].
    pub scale_ppm: Option<[f64; 3]>,
    /// Misalignment matrix [mrad] (off-diagonal entries; the diagonal must be 0).
    pub misalignment_mrad: Option<Spanned<[[f64; 3]; 3]>>,
    /// White-noise density, e.g. `"0.2 m/s/√h"` or `"2 deg/√h"`.
    pub wn: Option<Spanned<String>>,
}

/// An IMU log: a file with declared columns, or a `simulate` block.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawImuSource {
    pub path: Option<Spanned<String>>,
    pub simulate: Option<Spanned<RawSimulate>>,
    pub rate_hz: Option<Spanned<f64>>,
    pub time: Option<Spanned<RawTime>>,
    pub time_offset_s: Option<Spanned<f64>>,
    pub gyro: Option<Spanned<RawSensorColumns>>,
    pub accel: Option<Spanned<RawSensorColumns>>,
    pub rotation: Option<Spanned<RawRotation>>,
    pub duplicates: Option<RawDuplicates>,
    pub nonfinite: Option<RawNonFinite>,
    /// Samples beyond the sensor's plausible `range`: `"error"` (default), `"drop"`, `"flag"`.
    pub out_of_range: Option<RawOutOfRange>,
    pub gaps: Option<RawGaps>,
}

/// `time = { column = "t_s" }` or `time = { week = "gps_week", seconds = "gps_sow_s" }`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawTime {
    pub column: Option<Spanned<String>>,
    pub week: Option<Spanned<String>>,
    pub seconds: Option<Spanned<String>>,
}

/// `gyro = { columns = [...], unit = "deg/s", axes = ["x", "y", "z"] }`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawSensorColumns {
    pub columns: Spanned<Vec<Spanned<String>>>,
    pub unit: Spanned<String>,
    pub axes: Option<Spanned<Vec<Spanned<String>>>>,
    /// Plausible range of a sample, e.g. `"±35 rad/s"` or `"±2000 deg/s"` (a rate or
    /// acceleration even when the file holds increments).
    pub range: Option<Spanned<String>>,
}

/// IMU → body FRD: `euler_deg = [roll, pitch, yaw]` or a 3×3 `matrix` (rows).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawRotation {
    pub euler_deg: Option<Spanned<[f64; 3]>>,
    pub matrix: Option<Spanned<[[f64; 3]; 3]>>,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "lowercase")]
pub(crate) enum RawDuplicates {
    Keep,
    Drop,
    Error,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "lowercase")]
pub(crate) enum RawNonFinite {
    Drop,
    Error,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "lowercase")]
pub(crate) enum RawOutOfRange {
    Error,
    Drop,
    Flag,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "lowercase")]
pub(crate) enum RawGaps {
    Keep,
    Error,
}

/// `simulate = { ... }`: a seeded static log from one error model per axis.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawSimulate {
    pub rate_hz: Spanned<f64>,
    pub duration_s: Option<Spanned<f64>>,
    pub samples: Option<Spanned<u64>>,
    pub seed: Option<Spanned<u64>>,
    /// Magnitude of gravity on the down accelerometer, e.g. `"9.80665 m/s^2"`; `"none"` for none.
    pub gravity: Option<Spanned<String>>,
    pub gyro: Option<Spanned<RawAxisModel>>,
    pub accel: Option<Spanned<RawAxisModel>>,
    pub gyro_x: Option<Spanned<RawAxisModel>>,
    pub gyro_y: Option<Spanned<RawAxisModel>>,
    pub gyro_z: Option<Spanned<RawAxisModel>>,
    pub accel_x: Option<Spanned<RawAxisModel>>,
    pub accel_y: Option<Spanned<RawAxisModel>>,
    pub accel_z: Option<Spanned<RawAxisModel>>,
}

/// The error model of one axis (or of every axis of a sensor), in physical units.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawAxisModel {
    /// Constant bias, e.g. `"0.2 deg/s"`, `"5 mg"`.
    pub bias: Option<Spanned<String>>,
    /// White noise density (ARW/VRW), e.g. `"0.3 deg/√h"`, `"0.05 m/s/√h"`.
    pub wn: Option<Spanned<String>>,
    /// Quantisation noise coefficient Q, e.g. `"2e-4 deg"` (gyro) or `"1e-4 m/s"` (accel).
    pub qn: Option<Spanned<String>>,
    /// Rate random walk (RRW/AccRW), e.g. `"3 deg/h/√h"`, `"0.02 m/s/h^1.5"`.
    pub rw: Option<Spanned<String>>,
    /// Drift / rate ramp slope, e.g. `"1 deg/h/h"`, `"1e-6 m/s^3"`.
    pub dr: Option<Spanned<String>>,
    /// First-order Gauss–Markov terms.
    pub gm: Option<Vec<Spanned<RawGaussMarkov>>>,
}

/// One Gauss–Markov term: stationary σ and correlation time τ_c = 1/β.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawGaussMarkov {
    pub sigma: Spanned<String>,
    pub tau: Spanned<String>,
}

/// A GNSS or reference position log.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawPositionSource {
    pub path: Spanned<String>,
    /// `"rtklib-pos"` or `"csv"` (default from the extension: `.pos` → rtklib-pos).
    pub format: Option<Spanned<String>>,
    /// Worst RTKLIB quality kept: `fix` (Q=1), `float` (2), `sbas` (3), `dgps` (4), `single` (5),
    /// `ppp` (6).
    pub min_quality: Option<Spanned<String>>,
    pub time: Option<Spanned<RawTime>>,
    pub time_offset_s: Option<Spanned<f64>>,
    pub lat_deg: Option<Spanned<String>>,
    pub lon_deg: Option<Spanned<String>>,
    pub height_m: Option<Spanned<String>>,
    pub quality: Option<Spanned<String>>,
    /// Velocity columns in m/s: `{ north = .., east = .., down = .. }` or `up = ..`.
    pub velocity: Option<Spanned<RawNedColumns>>,
    /// Position standard deviations in m: `{ north = .., east = .., up = .. }`.
    pub sigma: Option<Spanned<RawNedColumns>>,
    /// Attitude columns in degrees (roll, pitch, yaw; ZYX) for reference trajectories.
    pub attitude_deg: Option<Spanned<[Spanned<String>; 3]>>,
}

/// Column names of a north/east/vertical triple; exactly one of `down` and `up`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawNedColumns {
    pub north: Spanned<String>,
    pub east: Spanned<String>,
    pub down: Option<Spanned<String>>,
    pub up: Option<Spanned<String>>,
}
