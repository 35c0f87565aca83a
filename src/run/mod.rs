//! `driftlab run`: every unit through its stages (units in parallel: calibration, ingestion,
//! characterisation, model selection), then the stages across units, then one summary written
//! atomically as JSON and text into the output folder.

mod navigation;
mod text;
mod unit;

use std::path::PathBuf;

use rayon::prelude::*;
use serde::Serialize;

use crate::atomic_write::write_atomic;
use crate::cache::timestamp::now_utc;
use crate::config::Pipeline;
use crate::io::error::IoError;
use crate::io::imu::IngestReport;
use crate::io::position::PositionReport;
use crate::report::build::{BuildError, UnitReport, build};
use crate::report::outage_section::section as outage_section;
use crate::report::output::{self as report_output, RenderError};
use crate::report::{across_units as unit_comparison, selection};
use crate::stages::calibrate::{self as calibrate_stage, CalibrateError};
use crate::stages::characterise::{self, StageError};
use crate::stages::evaluate::{self as evaluate_stage, EvaluateError};
use crate::stages::ingest::{self, ChannelStats};
use crate::stages::navigate::{self as navigate_stage, NavigateError};
use crate::stages::select::{self as select_stage, JointError, SelectError};
use crate::stages::select::{ModelSelection, Replicate, select_joint};
use crate::stochastic::selection::AxisInput;
pub use navigation::{DriveSummary, VariantSummary};
use unit::{Artefact, UnitOutcome, UnitResults, run_unit};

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
}

/// One IMU source after ingestion.
#[derive(Clone, Debug, Serialize)]
pub struct ImuSourceSummary {
    /// `static` or `dynamic`.
    pub role: &'static str,
    /// The file, or `simulated (seed N)`.
    pub origin: String,
    pub samples: usize,
    /// Nominal rate [Hz].
    pub rate_hz: f64,
    pub duration_s: f64,
    /// What the file checks found and repaired (absent for simulated logs).
    pub checks: Option<IngestReport>,
    pub channels: Vec<ChannelStats>,
    /// Text table of the characterisation (static logs), also in the unit's artefacts.
    #[serde(skip)]
    pub characterisation_text: Option<String>,
}

/// One unit's sources.
#[derive(Clone, Debug, Serialize)]
pub struct UnitSummary {
    pub id: String,
    /// Whether a calibration was estimated and which logs it corrected.
    pub calibrated: Vec<&'static str>,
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

/// What the stages across units produced: files to write, the comparison's text and the
/// navigation of every drive (when the pipeline navigates).
type AcrossUnits = (Vec<Artefact>, String, Option<Vec<DriveSummary>>);

/// The stages that read several units' results: the comparison of the units' models, then
/// navigation (which may take its models from other units).
fn across_units(results: &[UnitResults], p: &Pipeline) -> Result<AcrossUnits, RunError> {
    let (mut artefacts, text) = compare_units(results, p)?;
    let (navigation_artefacts, navigation) = navigation::run(results, p)?;
    artefacts.extend(navigation_artefacts);
    Ok((artefacts, text, navigation))
}

/// The joint fit of `[models] joint` and the comparison of the units' selections (artefacts
/// under `across-units/`), with their text.
fn compare_units(
    results: &[UnitResults],
    p: &Pipeline,
) -> Result<(Vec<Artefact>, String), RunError> {
    let mut artefacts = Vec::new();
    let Some(models) = &p.models else {
        return Ok((artefacts, String::new()));
    };
    let dir = p.output.join("across-units");
    let inputs: Vec<(&str, &(Vec<AxisInput>, f64))> = results
        .iter()
        .filter(|r| models.joint.contains(&r.id))
        .filter_map(|r| Some((r.id.as_str(), r.gmwm_input.as_ref()?)))
        .collect();
    let joint = if inputs.len() >= 2 {
        let replicates: Vec<Replicate<'_>> = inputs
            .iter()
            .map(|(unit, (axes, dt_s))| Replicate {
                unit,
                axes,
                dt_s: *dt_s,
            })
            .collect();
        let joint = select_joint(&replicates, models)?;
        artefacts.push((
            dir.join("joint_selection.json"),
            serde_json::to_vec_pretty(&joint).expect("selection serialises"),
        ));
        for (name, table) in selection::tables(&joint) {
            artefacts.push((
                dir.join(format!("joint_{name}")),
                table.to_text().into_bytes(),
            ));
        }
        Some(joint)
    } else {
        None
    };
    let selections: Vec<(&str, &ModelSelection)> = results
        .iter()
        .filter_map(|r| Some((r.id.as_str(), r.selection.as_ref()?)))
        .collect();
    if selections.len() < 2 && joint.is_none() {
        return Ok((artefacts, String::new()));
    }
    for (name, table) in unit_comparison::tables(&selections, joint.as_ref()) {
        artefacts.push((dir.join(name), table.to_text().into_bytes()));
    }
    let mut text = unit_comparison::text(&selections, joint.as_ref(), &models.joint);
    if let Some(j) = &joint {
        text.push_str(&selection::text(j, &models.set.name));
    }
    Ok((artefacts, text))
}

/// The report's files, when the pipeline has `[report]`.
fn report(
    results: &[UnitResults],
    navigation: Option<&[DriveSummary]>,
    p: &Pipeline,
) -> Result<Vec<Artefact>, RunError> {
    let Some(spec) = &p.report else {
        return Ok(Vec::new());
    };
    let units: Vec<UnitReport> = results
        .iter()
        .map(|r| UnitReport {
            id: &r.id,
            label: r.label.as_deref(),
            calibration: r.calibration.as_ref(),
            characterisation: r.characterisation.as_deref(),
            selection: r.selection.as_ref(),
        })
        .collect();
    let versions = [
        ("ingest", ingest::VERSION),
        ("calibrate", calibrate_stage::VERSION),
        ("characterise", characterise::VERSION),
        ("select", select_stage::VERSION),
        ("evaluate", evaluate_stage::VERSION),
        ("navigate", navigate_stage::VERSION),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_owned(), v))
    .collect();
    let more = match navigation {
        Some(drives) if !drives.is_empty() => {
            vec![outage_section(drives).map_err(BuildError::from)?]
        }
        _ => Vec::new(),
    };
    let model = build(p, &units, more, now_utc(), versions)?;
    Ok(report_output::files(&model, spec, &p.output)?)
}

/// Run a validated pipeline.
pub fn run_pipeline(p: &Pipeline) -> Result<RunSummary, RunError> {
    let progress = indicatif::ProgressBar::new(p.units.len() as u64).with_message("ingesting");
    progress.set_style(
        indicatif::ProgressStyle::with_template("{spinner} {msg} [{bar:30}] {pos}/{len} units")
            .expect("valid template"),
    );
    let done: Vec<UnitOutcome> = p
        .units
        .par_iter()
        .map(|u| {
            let s = run_unit(u, p);
            progress.inc(1);
            s
        })
        .collect::<Result<_, _>>()?;
    progress.finish_and_clear();
    let mut units = Vec::with_capacity(done.len());
    let mut artefacts: Vec<Artefact> = Vec::new();
    let mut results = Vec::with_capacity(done.len());
    for o in done {
        units.push(o.summary);
        artefacts.extend(o.artefacts);
        results.push(o.results);
    }
    let (across, across_text, navigation) = across_units(&results, p)?;
    artefacts.extend(across);
    artefacts.extend(report(&results, navigation.as_deref(), p)?);
    for (path, bytes) in artefacts {
        write_atomic(&path, &bytes).map_err(|source| RunError::Output { path, source })?;
    }
    let mut summary = RunSummary {
        pipeline: p.name.clone(),
        title: p.title.clone(),
        overrides: p.overrides.clone(),
        tool_version: env!("CARGO_PKG_VERSION"),
        ingest_stage_version: ingest::VERSION,
        characterise_stage_version: characterise::VERSION,
        calibrate_stage_version: calibrate_stage::VERSION,
        select_stage_version: select_stage::VERSION,
        evaluate_stage_version: evaluate_stage::VERSION,
        navigate_stage_version: navigate_stage::VERSION,
        units,
        navigation,
        text: String::new(),
    };
    summary.text = text::render(&summary, p, &across_text);
    let json = serde_json::to_vec_pretty(&summary).expect("summary serialises");
    for (name, bytes) in [
        ("summary.json", json.as_slice()),
        ("summary.txt", summary.text.as_bytes()),
    ] {
        let path = p.output.join(name);
        write_atomic(&path, bytes).map_err(|source| RunError::Output { path, source })?;
    }
    Ok(summary)
}
