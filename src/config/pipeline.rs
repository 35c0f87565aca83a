//! The validated pipeline: typed, units resolved to SI, paths absolute. Everything downstream
//! of `config` sees only these types.

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::calibration::{FitMethod, Orientation};
use crate::imu_log::ChannelId;
use crate::io::imu::ImuFileSpec;
use crate::io::position::PositionFileSpec;
use crate::io::wv_table::WvFileSpec;
use crate::nav::constraints::{NhcOptions, StandstillOptions, ZuptOptions};
use crate::nav::error_model::ScaleFactorOptions;
use crate::nav::mechanization::NavState;
use crate::nav::outage::{OutageSchedule, OutageWindow, TimeOrigin};
use crate::sim::calibration::CalibrationRunSpec;
use crate::sim::static_log::StaticSpec;
use crate::sim::trajectory::TrajectorySpec;
use crate::stochastic::acf::GmFitOptions;
use crate::stochastic::allan::ClusterSizes;
use crate::stochastic::model::ModelSet;
use crate::stochastic::physical_model::PhysicalTerm;
use crate::stochastic::process::Process;
use crate::stochastic::selection::SelectionOptions;
use crate::stochastic::wavelet::LevelConvention;

/// Fewest samples of a static log: eight dyadic scales, the least the Allan and wavelet
/// variances can say anything with.
pub const STATIC_MIN_SAMPLES: usize = 256;

/// Fewest samples of a dynamic log.
pub const DYNAMIC_MIN_SAMPLES: usize = 2;

/// A validated pipeline file.
#[derive(Clone, Debug, Serialize)]
pub struct Pipeline {
    /// Where the pipeline came from (a path, or `<embedded demo>`).
    pub source_name: String,
    /// blake3 hex of the pipeline text.
    pub source_blake3: String,
    /// The directory relative paths are resolved against.
    pub base_dir: PathBuf,
    /// The folder data paths were resolved against.
    pub data_dir: PathBuf,
    /// The `--set` overrides applied, in order (recorded in the summary).
    pub overrides: Vec<String>,
    pub name: String,
    pub title: String,
    /// Output folder (absolute).
    pub output: PathBuf,
    pub units: Vec<UnitSpec>,
    pub analysis: AnalysisSpec,
    /// `None`: no GMWM.
    pub models: Option<ModelsSpec>,
    /// `None`: no `[filter.<name>]`, no navigation.
    pub navigation: Option<NavigationSpec>,
    /// `None`: no report.
    pub report: Option<ReportSpec>,
    /// `[executor.slurm]` (defaults when absent).
    pub slurm: SlurmSpec,
    /// `[study]`: `None`, no Monte-Carlo navigation study.
    pub study: Option<StudySpec>,
}

/// The Monte-Carlo navigation study (`[study]`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StudySpec {
    /// Number of realisations N (≥ 2).
    pub realisations: u32,
    /// Realisation r simulates the drive with seed `seed + r`.
    pub seed: u64,
    /// Half-width of the uniform jitter of each outage start per realisation [s].
    pub outage_jitter_s: f64,
    /// Level of the bootstrap intervals and the ANEES band.
    pub confidence: f64,
    pub bootstrap_resamples: u32,
}

/// What one stage job of a cluster run may use: cores, memory and wall time.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, serde::Deserialize)]
pub struct Resources {
    pub cpus: u32,
    /// Memory [MiB].
    pub memory_mib: u64,
    /// Wall-time limit [min].
    pub time_min: u64,
}

/// `[executor.slurm]`: how `--executor slurm` submits the stage jobs.
#[derive(Clone, Debug, Default, Serialize)]
pub struct SlurmSpec {
    pub partition: Option<String>,
    /// Further `sbatch` options for every job.
    pub args: Vec<String>,
    /// Per stage kind name: what to ask for instead of the kind's default; fields not given
    /// keep the default.
    pub resources: std::collections::BTreeMap<String, ResourceOverride>,
}

/// Some of the resources of a kind's jobs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct ResourceOverride {
    pub cpus: Option<u32>,
    pub memory_mib: Option<u64>,
    pub time_min: Option<u64>,
}

impl ResourceOverride {
    /// `default` with the fields this gives replaced.
    pub fn apply(&self, default: Resources) -> Resources {
        Resources {
            cpus: self.cpus.unwrap_or(default.cpus),
            memory_mib: self.memory_mib.unwrap_or(default.memory_mib),
            time_min: self.time_min.unwrap_or(default.time_min),
        }
    }
}

impl Pipeline {
    /// The unit `id` (validated to exist wherever a stage names one).
    pub fn unit(&self, id: &str) -> &UnitSpec {
        self.units
            .iter()
            .find(|u| u.id == id)
            .expect("validated unit references")
    }

    /// Every data file the pipeline reads: (unit, role, path), sorted, without repeats;
    /// role is `static`, `dynamic`, `gnss`, `reference` or `calibration`.
    pub fn input_files(&self) -> Vec<(String, &'static str, PathBuf)> {
        let mut out = Vec::new();
        for u in &self.units {
            let mut add = |role, path: &Path| out.push((u.id.clone(), role, path.to_path_buf()));
            for (role, src) in [("static", &u.static_log), ("dynamic", &u.dynamic)] {
                if let Some(ImuSource::File { spec, .. }) = src {
                    add(role, &spec.path);
                }
            }
            for (role, src) in [("gnss", &u.gnss), ("reference", &u.reference)] {
                if let Some(spec) = src {
                    add(role, &spec.path);
                }
            }
            if let Some(c) = &u.calibration
                && let CalibrationSource::File {
                    spec,
                    windows,
                    static_gyro,
                } = &c.source
            {
                add("calibration", &spec.path);
                let own = windows
                    .iter()
                    .chain(static_gyro.as_ref().map(|g| &g.window))
                    .filter_map(|w| w.path.as_deref());
                for path in own {
                    add("calibration", path);
                }
            }
        }
        out.sort_by(|a, b| (&a.0, a.1, &a.2).cmp(&(&b.0, b.1, &b.2)));
        out.dedup();
        out
    }

    /// The files of unit `unit` in role `role` (see [`Pipeline::input_files`]).
    pub fn unit_files(&self, unit: &str, role: &str) -> Vec<PathBuf> {
        self.input_files()
            .into_iter()
            .filter(|(u, r, _)| u == unit && *r == role)
            .map(|(_, _, path)| path)
            .collect()
    }
}

/// The report `driftlab run` renders at its end (`[report]`).
#[derive(Clone, Debug, Serialize)]
pub struct ReportSpec {
    /// `None`: the pipeline's title.
    pub title: Option<String>,
    /// The documents to render (`report.json` and the table CSVs are always written).
    pub formats: Vec<ReportFormat>,
    /// A folder with replacement templates (absolute).
    pub templates: Option<PathBuf>,
}

/// A rendered document.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[value(rename_all = "lowercase")]
pub enum ReportFormat {
    /// `report.html`: one self-contained page.
    Html,
    /// `report.pdf`: typeset with typst, fonts embedded.
    Pdf,
}

/// One IMU unit and its sources.
#[derive(Clone, Debug, Serialize)]
pub struct UnitSpec {
    pub id: String,
    pub label: Option<String>,
    pub static_log: Option<ImuSource>,
    pub dynamic: Option<ImuSource>,
    pub gnss: Option<PositionFileSpec>,
    pub reference: Option<PositionFileSpec>,
    pub calibration: Option<CalibrationSpec>,
    /// A precomputed wavelet variance (instead of a static log).
    pub wv: Option<WvFileSpec>,
    /// `[unit.nav]` (defaults when absent).
    pub nav: UnitNavSpec,
}

/// The unit a file declared for a sensor, for reporting values the way the user knows them.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DeclaredUnit {
    /// As written, e.g. `deg/s`.
    pub text: String,
    /// SI value of one such unit (rates; for increments the rate unit per second).
    pub si_per_unit: f64,
}

/// An IMU log source.
#[derive(Clone, Debug, Serialize)]
pub enum ImuSource {
    /// A file with declared columns.
    File {
        spec: Box<ImuFileSpec>,
        gyro_unit: Option<DeclaredUnit>,
        accel_unit: Option<DeclaredUnit>,
    },
    /// A seeded simulation of a static log.
    Simulated(StaticSpec),
}

impl UnitSpec {
    /// Whether the unit's calibration corrects its static (`true`) or its dynamic log.
    pub fn calibrates(&self, static_log: bool) -> bool {
        self.calibration.as_ref().is_some_and(|c| {
            if static_log {
                c.apply_static
            } else {
                c.apply_dynamic
            }
        })
    }

    /// The unit's simulated calibration run, whose deterministic errors its simulated logs
    /// carry.
    pub fn simulated_calibration(&self) -> Option<&CalibrationRunSpec> {
        match &self.calibration.as_ref()?.source {
            CalibrationSource::Simulated(run) => Some(run),
            CalibrationSource::File { .. } => None,
        }
    }

    /// How many sources (IMU, GNSS, reference) the unit declares.
    pub fn source_count(&self) -> usize {
        usize::from(self.static_log.is_some())
            + usize::from(self.dynamic.is_some())
            + usize::from(self.gnss.is_some())
            + usize::from(self.reference.is_some())
    }
}

/// Reference-package compatibility: which statistics the analyses compute.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Compat {
    /// The correct statistics (default): textbook Allan normalisation with EDF chi-square
    /// intervals, the biweight tuning constant that has the requested efficiency.
    None,
    /// The R packages' numbers (simts/wv/avar): their robust tuning constant (c = 4.97336 at
    /// eff 0.6), avar's Allan normalisation and its ±2e intervals.
    Simts,
}

/// How many wavelet levels J.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub enum LevelChoice {
    Convention(LevelConvention),
    Fixed(u32),
}

/// Which wavelet variance later stages use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum WvChoice {
    /// The robust one where the contamination test fires, else the classical one.
    Auto,
    Classical,
    Robust,
}

/// The contamination test.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ContaminationSpec {
    /// Nominal efficiency of the robust estimator at the Gaussian.
    pub efficiency: f64,
    /// Relative difference below which disjoint intervals do not count [-].
    pub tolerance: f64,
    pub wv: WvChoice,
}

/// The stochastic characterisation of static logs (`[analysis]`, `[contamination]`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AnalysisSpec {
    pub compat: Compat,
    /// 1 − confidence level of every interval.
    pub alpha: f64,
    /// ACF and first-order Gauss–Markov fit (`None`: disabled).
    pub acf: Option<GmFitOptions>,
    /// Allan variance cluster sizes (`None`: disabled).
    pub allan: Option<ClusterSizes>,
    /// Wavelet levels (`None`: wavelet variance and contamination test disabled).
    pub wavelet: Option<LevelChoice>,
    pub contamination: ContaminationSpec,
}

/// One recorded calibration window: in the calibration log, or in a file of its own.
#[derive(Clone, Debug, Serialize)]
pub struct CalibrationWindow {
    pub orientation: Orientation,
    /// Table rate about the positive spin axis [rad/s]; 0 for a static position.
    pub rate_rad_s: f64,
    /// Its own file (read with the calibration log's columns), or `None` for the log.
    pub path: Option<PathBuf>,
    /// [start, end] s from the first sample; `None`: the whole file.
    pub window_s: Option<[f64; 2]>,
}

/// The static gyro-bias window and what is known of its attitude.
#[derive(Clone, Debug, Serialize)]
pub struct StaticGyroWindow {
    pub window: CalibrationWindow,
    /// Heading [rad] when known (full Earth-rate removal), else only the vertical part.
    pub heading_rad: Option<f64>,
}

/// Where the calibration windows come from.
#[derive(Clone, Debug, Serialize)]
pub enum CalibrationSource {
    /// A recorded log (and per-window files) with declared windows.
    File {
        spec: Box<ImuFileSpec>,
        /// Accelerometer positions (rate 0) and rate-table windows.
        windows: Vec<CalibrationWindow>,
        static_gyro: Option<StaticGyroWindow>,
    },
    /// A simulated run with known errors.
    Simulated(Box<CalibrationRunSpec>),
}

/// The calibration of one unit (`[unit.calibration]`).
#[derive(Clone, Debug, Serialize)]
pub struct CalibrationSpec {
    /// Local gravity [m/s²].
    pub gravity_m_s2: f64,
    /// Latitude [rad], for the Earth rate.
    pub latitude_rad: Option<f64>,
    pub method: FitMethod,
    /// Remove the vertical Earth rate in the rate test.
    pub remove_earth_rate: bool,
    pub apply_static: bool,
    pub apply_dynamic: bool,
    pub source: CalibrationSource,
}

/// The GMWM over a model set and the WIC selection (`[models]`).
#[derive(Clone, Debug, Serialize)]
pub struct ModelsSpec {
    pub set: ModelSet,
    pub options: SelectionOptions,
    /// Units fitted jointly as replicates of one sensor type (empty: none).
    pub joint: Vec<String>,
    /// Models at given parameters, evaluated on every static log.
    pub evaluate: Vec<GivenModel>,
}

/// A model at given physical parameters (`[[models.evaluate]]`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GivenModel {
    pub name: String,
    /// The axes it describes, with their terms.
    pub axes: Vec<(ChannelId, Vec<PhysicalTerm>)>,
}

/// Mounting and initialisation of one unit's navigation (`[unit.nav]`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct UnitNavSpec {
    /// GNSS antenna in body FRD relative to the IMU [m].
    pub lever_arm_b_m: [f64; 3],
    /// Position σ north, east, down [m] of fixes without their own.
    pub gnss_sd_ned_m: [f64; 3],
    /// Use `gnss_sd_ned_m` for every fix, ignoring the σ in the GNSS file.
    pub gnss_sd_from_config: bool,
    /// GNSS-to-IMU time alignment tolerance [s].
    pub time_tolerance_s: f64,
    /// Also update with the fixes' velocities.
    pub velocity_update: bool,
    /// Initial attitude σ roll, pitch, yaw [rad].
    pub attitude_sd_rad: [f64; 3],
    /// Speed above which the vehicle counts as moving [m/s] (the heading's GNSS velocity).
    pub moving_speed_m_s: f64,
    /// Speed above which the vehicle is no longer at rest [m/s] (the end of the levelling).
    pub rest_speed_m_s: f64,
    /// An explicit start; `None`: the automatic initialisation.
    pub initial: Option<InitialState>,
    /// A known bias [gyro rad/s, accel m/s²] removed from every axis before filtering.
    pub bias_correction: Option<[f64; 2]>,
    /// The NHC of the variants that ask for it.
    pub nhc: NhcOptions,
    /// The ZUPT/ZARU of the variants that ask for it.
    pub zupt: ZuptOptions,
    /// The standstill detector of the ZUPT.
    pub standstill: StandstillOptions,
    /// The start procedure; `None`: the default of the drive's kind
    /// ([`StartSpec::default_for`]).
    pub start: Option<StartSpec>,
}

/// How a drive's filters start, the same for every variant.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct StartSpec {
    pub attitude: StartAttitude,
    /// Remove the rest-mean gyro bias (less the Earth rate) from the increments.
    pub remove_rest_gyro_bias: bool,
}

/// Where the initial attitude comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum StartAttitude {
    /// Roll and pitch levelled over the rest at the start (heading from the GNSS velocity);
    /// the filter's P0 carries the tilt–accelerometer-error correlation levelling creates.
    Level,
    /// The reference's (a simulated drive's truth) attitude, position and velocity at the
    /// start, perturbed by their stated σ (seeded): the sensor errors stay in the data and
    /// P0 describes the start exactly.
    Truth,
}

impl StartSpec {
    /// The default: a simulated drive starts from its perturbed truth with no bias removal,
    /// so the errors under study stay in the data; a recorded drive levels at rest and
    /// removes the rest-mean gyro bias (its only source of a gyro bias estimate).
    pub fn default_for(simulated: bool) -> Self {
        if simulated {
            StartSpec {
                attitude: StartAttitude::Truth,
                remove_rest_gyro_bias: false,
            }
        } else {
            StartSpec {
                attitude: StartAttitude::Level,
                remove_rest_gyro_bias: true,
            }
        }
    }
}

impl Default for UnitNavSpec {
    /// No lever arm, fixes σ 1 m / 1 m / 2 m, position updates only, attitude σ 1°, 1°, 3°,
    /// moving above 1 m/s, automatic initialisation.
    fn default() -> Self {
        Self {
            lever_arm_b_m: [0.0; 3],
            gnss_sd_ned_m: [1.0, 1.0, 2.0],
            gnss_sd_from_config: false,
            time_tolerance_s: 1e-3,
            velocity_update: false,
            attitude_sd_rad: [1f64.to_radians(), 1f64.to_radians(), 3f64.to_radians()],
            moving_speed_m_s: 1.0,
            rest_speed_m_s: 0.1,
            initial: None,
            start: None,
            bias_correction: None,
            nhc: DEFAULT_NHC,
            zupt: DEFAULT_ZUPT,
            standstill: StandstillOptions::default(),
        }
    }
}

/// The NHC without `[unit.nav] nhc`: body = vehicle frame, the constraint at the IMU,
/// σ 0.1 m/s on both axes, 10 updates per second.
pub const DEFAULT_NHC: NhcOptions = NhcOptions {
    vehicle_rpy_rad: [0.0; 3],
    lever_b_m: [0.0; 3],
    sd_m_s: [0.1, 0.1],
    interval_s: 0.1,
};

/// The ZUPT without `[unit.nav] zupt`: velocity σ 0.02 m/s, ZARU σ 0.1 deg/s (the mean
/// rate over the 0.1 s between updates of a car whose engine shakes the IMU by ±1 deg/s is
/// not better known: drive0708's heading drifts with 0.01 deg/s), 10 updates per second.
pub const DEFAULT_ZUPT: ZuptOptions = ZuptOptions {
    vel_sd_m_s: 0.02,
    rate_sd_rad_s: Some(0.1 * std::f64::consts::PI / 180.0),
    interval_s: 0.1,
};

/// A start given in the pipeline.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct InitialState {
    /// Time of the start on the IMU log's time base [s].
    pub time_s: f64,
    pub state: NavState,
}

/// Per-sample interval of explicit filter models [s]: the filter's layout converts them to
/// continuous time, so any fixed value serves.
pub const EXPLICIT_DT_S: f64 = 1.0;

/// What an ACF fit that found no correlation turns into in the standard filter.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum NoCorrelationPolicy {
    /// The low-frequency first-order GM of the channel's Allan variance
    /// ([`crate::stochastic::low_frequency_gm`]: a fit of the AV, else the bias-instability
    /// reading), with white noise of the sample variance; white noise only when the AV shows
    /// neither. Never a bias of the per-sample σ (white-noise dominated).
    Allan,
    /// The refused (insignificant) ACF GM fit when there is one, else as `Allan`.
    Tentative,
}

/// Where a filter variant's sensor models come from.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum FilterErrors {
    /// One ACF-fitted first-order GM (plus the lag-0 white noise) per channel.
    Acf(NoCorrelationPolicy),
    /// The WIC-selected structure per sensor type, fitted per axis by the GMWM.
    Selected,
    /// Per-channel processes from the pipeline, per-sample at 1 s.
    Explicit(Box<[Vec<Process>; 6]>),
    /// The true models of the source unit's simulated static log.
    Simulated,
}

/// One `[filter.<name>]`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FilterSpec {
    pub name: String,
    pub errors: FilterErrors,
    /// The unit whose results supply the models; `None`: the drive's unit.
    pub models_from: Option<String>,
    /// The drives (unit ids) the variant runs on; `None`: every drive.
    pub drives: Option<Vec<String>>,
    /// Turn-on bias σ (gyro [rad/s], accel [m/s²]), one random constant per channel.
    pub turn_on_bias_sd: Option<[f64; 2]>,
    /// Scale-factor states of the gyros and of the accelerometers.
    pub scale_factor: [Option<ScaleFactorOptions>; 2],
    /// Factor on the σ of the sensor states' driving noise
    /// ([`crate::nav::error_model::ErrorModel::scale_sensor_noise`]).
    pub noise_scale: f64,
    /// Choose the factor by the consistency tuning instead (`noise_scale` is then 1).
    pub tune: Option<TuneSpec>,
    /// Apply the unit's NHC.
    pub nhc: bool,
    /// Apply the unit's ZUPT (and ZARU) in detected standstills.
    pub zupt: bool,
}

/// The consistency tuning of a variant ([`crate::nav::tuning`]): the smallest factor of
/// `noise_scales` whose runs on the outage sets `sets` are not overconfident.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TuneSpec {
    /// The factors tried, increasing.
    pub noise_scales: Vec<f64>,
    /// The outage sets the factor is chosen on; `None`: every set.
    pub sets: Option<Vec<String>>,
    /// The share of the outage epochs inside 3σ horizontally every tuning set must reach.
    pub share: f64,
}

impl FilterSpec {
    /// Whether the variant runs on drive `unit` (its `drives`, default every drive).
    pub fn runs_on(&self, unit: &str) -> bool {
        self.drives
            .as_ref()
            .is_none_or(|d| d.iter().any(|x| x == unit))
    }
}

/// How outages are placed.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum OutagePlan {
    /// No outage.
    None,
    /// Windows in s from the start of the drive, or in GPS seconds of week.
    Windows {
        windows: Vec<OutageWindow>,
        origin: TimeOrigin,
    },
    /// A schedule over the drive.
    Schedule(OutageSchedule),
}

/// One named outage set (`[[outages.set]]`, or the single set of `[outages]`, id
/// `outages`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct OutageSetSpec {
    pub id: String,
    pub title: Option<String>,
    pub plan: OutagePlan,
}

/// A simulated drive (`[trajectory]`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SimulatedDrive {
    pub trajectory: TrajectorySpec,
    /// IMU rate [Hz].
    pub imu_rate_hz: f64,
    /// GNSS rate [Hz].
    pub gnss_rate_hz: f64,
    /// GNSS position noise σ north, east, down [m].
    pub gnss_sd_ned_m: [f64; 3],
    pub seed: u64,
}

/// What a drive's IMU log is.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum DriveSource {
    /// The unit's `[unit.dynamic]` log with its `[unit.gnss]` (and `[unit.reference]`).
    Recorded,
    /// The `[trajectory]` drive with the recorded static noise of a unit.
    SimulatedRecordedNoise { noise_unit: String },
    /// The `[trajectory]` drive with noise simulated from the unit's static models.
    SimulatedModelNoise,
}

/// One drive every filter variant runs on.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DriveSpec {
    /// The unit (its id names the drive and is the default model source).
    pub unit: String,
    pub source: DriveSource,
}

/// Navigation: drives, filter variants and outages.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct NavigationSpec {
    pub drives: Vec<DriveSpec>,
    pub simulated: Option<SimulatedDrive>,
    /// In name order.
    pub filters: Vec<FilterSpec>,
    /// The primary outage set's plan (what a single-set view evaluates).
    pub outages: OutagePlan,
    /// Every outage set, the primary one first.
    pub outage_sets: Vec<OutageSetSpec>,
    /// No outage starts earlier than this after the start of the drive [s].
    pub convergence_s: f64,
}

impl NavigationSpec {
    /// The variant that is `f` without its land-vehicle constraints (same settings
    /// otherwise), if `f` has constraints and the pipeline has it.
    pub fn unconstrained_twin(&self, f: &FilterSpec) -> Option<&FilterSpec> {
        if !(f.nhc || f.zupt) {
            return None;
        }
        let bare = FilterSpec {
            name: String::new(),
            nhc: false,
            zupt: false,
            ..f.clone()
        };
        self.filters.iter().find(|g| {
            FilterSpec {
                name: String::new(),
                ..(*g).clone()
            } == bare
        })
    }
}
