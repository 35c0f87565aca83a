//! The validated pipeline: typed, units resolved to SI, paths absolute. Everything downstream
//! of `config` sees only these types.

use std::path::PathBuf;

use serde::Serialize;

use crate::calibration::{FitMethod, Orientation};
use crate::io::imu::ImuFileSpec;
use crate::io::position::PositionFileSpec;
use crate::sim::calibration::CalibrationRunSpec;
use crate::sim::static_log::StaticSpec;
use crate::stochastic::acf::GmFitOptions;
use crate::stochastic::allan::ClusterSizes;
use crate::stochastic::model::ModelSet;
use crate::stochastic::selection::SelectionOptions;
use crate::stochastic::wavelet::LevelConvention;

/// Fewest samples of a static log: eight dyadic scales, the least the Allan and wavelet
/// variances can say anything with.
pub const STATIC_MIN_SAMPLES: usize = 256;

/// Fewest samples of a dynamic log.
pub const DYNAMIC_MIN_SAMPLES: usize = 2;

/// A validated pipeline file.
#[derive(Clone, Debug)]
pub struct Pipeline {
    /// Where the pipeline came from (a path, or `<embedded demo>`).
    pub source_name: String,
    /// blake3 hex of the pipeline text.
    pub source_blake3: String,
    /// The directory relative paths are resolved against.
    pub base_dir: PathBuf,
    pub name: String,
    pub title: String,
    /// Output folder (absolute).
    pub output: PathBuf,
    pub units: Vec<UnitSpec>,
    pub analysis: AnalysisSpec,
    /// `None`: no GMWM.
    pub models: Option<ModelsSpec>,
    /// `None`: no report.
    pub report: Option<ReportSpec>,
}

/// The report `driftlab run` renders at its end (`[report]`).
#[derive(Clone, Debug)]
pub struct ReportSpec {
    /// `None`: the pipeline's title.
    pub title: Option<String>,
    /// The documents to render (`report.json` and the table CSVs are always written).
    pub formats: Vec<ReportFormat>,
    /// A folder with replacement templates (absolute).
    pub templates: Option<PathBuf>,
}

/// A rendered document.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ReportFormat {
    /// `report.html`: one self-contained page.
    Html,
    /// `report.pdf`: typeset with typst, fonts embedded.
    Pdf,
}

/// One IMU unit and its sources.
#[derive(Clone, Debug)]
pub struct UnitSpec {
    pub id: String,
    pub label: Option<String>,
    pub static_log: Option<ImuSource>,
    pub dynamic: Option<ImuSource>,
    pub gnss: Option<PositionFileSpec>,
    pub reference: Option<PositionFileSpec>,
    pub calibration: Option<CalibrationSpec>,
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
#[derive(Clone, Debug)]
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
#[derive(Clone, Debug)]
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
#[derive(Clone, Debug)]
pub struct StaticGyroWindow {
    pub window: CalibrationWindow,
    /// Heading [rad] when known (full Earth-rate removal), else only the vertical part.
    pub heading_rad: Option<f64>,
}

/// Where the calibration windows come from.
#[derive(Clone, Debug)]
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
#[derive(Clone, Debug)]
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
#[derive(Clone, Debug)]
pub struct ModelsSpec {
    pub set: ModelSet,
    pub options: SelectionOptions,
}
