//! The bodies of the stage kinds the engine ([`crate::engine`]) schedules: each reads its
//! upstream results through a [`Ctx`] and returns its [`Outputs`]; and the run summary
//! (`summary.json`, `summary.txt`, `navigation.json`) assembled from every stage's results.

mod across_units;
mod navigation;
mod report;
mod summary;
mod text;
mod unit;

use std::path::PathBuf;

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::cache::{CacheError, FileHasher};
use crate::config::Pipeline;
use crate::config::pipeline::UnitSpec;
use crate::engine::outputs::{Memo, Outputs, ResultError, Results};
use crate::engine::plan::{Kind, Plan, Stage, Subject};
use crate::imu_log::ImuLog;
use crate::io::error::IoError;
use crate::io::imu::IngestReport;
use crate::io::position::PositionReport;
use crate::report::build::BuildError;
use crate::report::output::RenderError;
use crate::stages::calibrate::CalibrateError;
use crate::stages::characterise::StageError;
use crate::stages::evaluate::EvaluateError;
use crate::stages::ingest::ChannelStats;
use crate::stages::navigate::{DriveData, NavigateError};
use crate::stages::select::{JointError, SelectError};
pub use navigation::{DriveSummary, VariantSummary};
pub use summary::{summary, summary_files};

/// Why a run stopped.
#[derive(Debug, thiserror::Error, miette::Diagnostic)]
pub enum RunError {
    /// An input file is missing, unreadable or fails a check.
    #[error(transparent)]
    Input(#[from] IoError),
    /// An analysis could not run.
    #[error(transparent)]
    Analysis(#[from] StageError),
    /// The model selection failed.
    #[error("unit `{unit}`: {source}")]
    Selection {
        unit: String,
        #[source]
        source: SelectError,
    },
    /// A model at given parameters could not be evaluated.
    #[error("unit `{unit}`: {source}")]
    Evaluation {
        unit: String,
        #[source]
        source: EvaluateError,
    },
    /// The joint fit across units failed.
    #[error(transparent)]
    Joint(#[from] JointError),
    /// The calibration of a unit failed.
    #[error("unit `{unit}`: {source}")]
    Calibration {
        unit: String,
        #[source]
        source: CalibrateError,
    },
    /// A drive could not be navigated (a divergence names the IMU epoch).
    #[error("drive `{drive}`: {source}")]
    Navigation {
        drive: String,
        #[source]
        source: NavigateError,
    },
    /// The report could not be built.
    #[error("report: {0}")]
    ReportBuild(#[from] BuildError),
    /// A report document could not be rendered.
    #[error(transparent)]
    ReportRender(#[from] RenderError),
    /// An output could not be written.
    #[error("cannot write `{path}`: {source}")]
    Output {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The cache could not be read or written.
    #[error(transparent)]
    Cache(#[from] CacheError),
    /// An upstream result could not be read.
    #[error(transparent)]
    Result(#[from] ResultError),
}

/// One IMU source after ingestion.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ImuSourceSummary {
    /// `static` or `dynamic`.
    pub role: String,
    /// The file, or `simulated (seed N)`.
    pub origin: String,
    pub samples: usize,
    /// Nominal rate [Hz].
    pub rate_hz: f64,
    pub duration_s: f64,
    /// What the file checks found and repaired (absent for simulated logs).
    pub checks: Option<IngestReport>,
    pub channels: Vec<ChannelStats>,
    /// Whether the unit's calibration corrected this log.
    pub calibrated: bool,
    /// Text table of the characterisation (static logs), also in the unit's artefacts.
    #[serde(skip)]
    pub characterisation_text: Option<String>,
}

/// One unit's sources.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct UnitSummary {
    pub id: String,
    /// Whether a calibration was estimated and which logs it corrected.
    pub calibrated: Vec<String>,
    #[serde(skip)]
    pub calibration_text: Option<String>,
    /// Text of the model selection (and of models at given parameters), if any.
    #[serde(skip)]
    pub selection_text: Option<String>,
    pub imu: Vec<ImuSourceSummary>,
    /// GNSS and reference logs, with their role.
    pub positions: Vec<(String, PositionReport)>,
}

/// The result of a run.
#[derive(Clone, Debug, Serialize)]
pub struct RunSummary {
    pub pipeline: String,
    pub title: String,
    /// The `--set` overrides applied.
    pub overrides: Vec<String>,
    pub tool_version: &'static str,
    pub ingest_stage_version: u32,
    pub characterise_stage_version: u32,
    pub calibrate_stage_version: u32,
    pub select_stage_version: u32,
    pub evaluate_stage_version: u32,
    pub navigate_stage_version: u32,
    pub units: Vec<UnitSummary>,
    /// Every drive with every filter variant, when the pipeline navigates.
    pub navigation: Option<Vec<DriveSummary>>,
    /// Human-readable rendering (also written as `summary.txt`).
    #[serde(skip)]
    pub text: String,
}

/// A loaded IMU log and what its file checks found (none for a simulated log).
pub(crate) type LoadedLog = (ImuLog, Option<IngestReport>);

/// What a stage body sees: the pipeline, the plan, every result so far, and the values
/// shared in memory by the stages of this run.
pub struct Ctx<'a> {
    pub p: &'a Pipeline,
    pub plan: &'a Plan,
    pub results: &'a Results<'a>,
    /// The run's file hasher (memoised: input files the keys hashed are not read again).
    pub hasher: &'a FileHasher,
    /// Ingested (calibrated) IMU logs by `unit/role`.
    pub(crate) logs: Memo<LoadedLog>,
    /// Drive data (and how it was obtained) by drive unit.
    pub(crate) drives: Memo<(DriveData, String)>,
}

impl<'a> Ctx<'a> {
    /// A context with empty memos.
    pub fn new(
        p: &'a Pipeline,
        plan: &'a Plan,
        results: &'a Results<'a>,
        hasher: &'a FileHasher,
    ) -> Self {
        Ctx {
            p,
            plan,
            results,
            hasher,
            logs: Memo::default(),
            drives: Memo::default(),
        }
    }

    /// The result of stage `id`, `None` when the plan has no such stage.
    pub(crate) fn maybe<T: DeserializeOwned>(&self, id: &str) -> Result<Option<T>, RunError> {
        match self.plan.index(id) {
            Some(i) => Ok(Some(self.results.result(i)?)),
            None => Ok(None),
        }
    }

    /// The text of stage `id`, `None` when the plan has no such stage.
    pub(crate) fn text(&self, id: &str) -> Result<Option<String>, RunError> {
        match self.plan.index(id) {
            Some(i) => Ok(Some(self.results.text(i)?)),
            None => Ok(None),
        }
    }

    /// The unit `id` (validated to exist).
    pub(crate) fn unit(&self, id: &str) -> &'a UnitSpec {
        self.p
            .units
            .iter()
            .find(|u| u.id == id)
            .expect("the plan names only declared units")
    }
}

/// Run the body of `stage`.
pub fn execute(ctx: &Ctx<'_>, stage: &Stage) -> Result<Outputs, RunError> {
    match (&stage.subject, stage.kind) {
        (Subject::Unit(u), Kind::Calibrate) => unit::calibrate(ctx, ctx.unit(u)),
        (Subject::Source(u, role), Kind::Ingest) => unit::ingest(ctx, ctx.unit(u), *role),
        (Subject::Unit(u), Kind::Characterise) => unit::characterise(ctx, ctx.unit(u)),
        (Subject::Unit(u), Kind::Select) => unit::select(ctx, ctx.unit(u)),
        (Subject::Unit(u), Kind::Evaluate) => unit::evaluate(ctx, ctx.unit(u)),
        (Subject::Pipeline, Kind::Joint) => across_units::joint(ctx),
        (Subject::Pipeline, Kind::Compare) => across_units::compare(ctx),
        (Subject::Variant { drive, filter }, Kind::Navigate) => {
            navigation::navigate(ctx, drive, filter)
        }
        (Subject::Pipeline, Kind::Report) => report::report(ctx),
        (subject, kind) => unreachable!("the plan has no {kind:?} stage for {subject:?}"),
    }
}
