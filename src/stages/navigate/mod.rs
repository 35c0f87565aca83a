//! The navigation stage `navigate/<drive>/<filter>`: one filter variant on one drive — the
//! error-state layout built from a unit's results ([`model`]), the EKF from the drive's
//! start with the outages withholding GNSS, and the evaluation against the reference.
//! Writes `<drive>/navigation/<filter>/solution.csv`, `outages.csv` and `drift.csv`; the
//! run summary adds per drive the variant comparison `navigation.csv` ([`tables`]).

mod model;
mod tables;

use serde::{Deserialize, Serialize};
use serde_json::json;

use super::drive::{self, StartReport};
use super::{Ctx, Planner, Role, Scope, StageError, StageId};
use crate::config::pipeline::{FilterErrors, FilterSpec, ImuSource, UnitNavSpec};
use crate::engine::{Outputs, Resources};
use crate::nav::ekf::{
    EkfConfig, EkfError, EkfSolution, Initialisation, OutputOptions, run as ekf,
};
use crate::nav::mechanization::ImuIncrement;
use crate::nav::outage::{
    Alignment, Consistency, DriftCurve, EvalOptions, OutageMetrics, OutageReport, OutageSummary,
    OutageWindow, Reference, SolutionPoint, evaluate,
};
use crate::nav::series::{ErrorSeries, FIGURE_POINTS, PlanarTrack, error_series, reference_track};
use crate::nav::start::levelling_coupling;
use crate::position_log::PositionLog;
pub use model::{ModelSource, VariantModel, build_model};
pub(crate) use tables::{SUMMARY_STATS, comparison_table};

/// The kind's name in stage ids.
pub(super) const NAME: &str = "navigate";

/// Version of this stage's algorithm; bump when its outputs would change (2: the drive is
/// the `drive` stage's).
pub(super) const VERSION: u32 = 2;

/// What a cluster job of this kind asks for by default (one filter, single-threaded: 1 s per 360k epochs of 39 states here).
pub(super) const RESOURCES: Resources = Resources {
    cpus: 1,
    memory_mib: 4096,
    time_min: 60,
};

/// Why a variant could not run.
#[derive(Debug, thiserror::Error)]
pub enum NavigateError {
    /// The models a variant needs are missing or unusable.
    #[error("filter `{variant}`: {message}")]
    Model { variant: String, message: String },
    /// The filter stopped (divergence names the IMU epoch and time).
    #[error("filter `{variant}`: {source}")]
    Filter {
        variant: String,
        #[source]
        source: EkfError,
    },
    /// The evaluation against the reference failed.
    #[error("filter `{variant}`: evaluation: {message}")]
    Evaluation { variant: String, message: String },
}

/// One variant on one drive, as summarised.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct VariantSummary {
    pub name: String,
    pub states: usize,
    pub origin: String,
    pub notes: Vec<String>,
    /// CPU time of the filter [s].
    pub filter_s: f64,
    pub outages: Vec<OutageMetrics>,
    pub summary: OutageSummary,
    pub consistency_outages: Option<Consistency>,
    pub consistency_all: Option<Consistency>,
    /// Horizontal error against time since the outage start.
    pub curve: DriftCurve,
    /// Horizontal error against time, at most [`FIGURE_POINTS`] points (for figures).
    pub error: ErrorSeries,
    /// The solution during the outages on the axes of the drive's `track` (for figures).
    pub outage_track: PlanarTrack,
}

/// One drive, as summarised.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct DriveSummary {
    /// The unit the drive belongs to.
    pub drive: String,
    /// `recorded`, `simulated with the recorded noise of <unit>` or `simulated from models`.
    pub source: String,
    pub start: StartReport,
    pub windows: Vec<OutageWindow>,
    /// The reference's horizontal track from the filter start, at most [`FIGURE_POINTS`]
    /// points (for figures).
    pub track: PlanarTrack,
    pub variants: Vec<VariantSummary>,
    /// Text of the variant comparison (also in `summary.txt`).
    #[serde(skip)]
    pub text: String,
}

/// What one `navigate/<drive>/<filter>` stage produced.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct VariantOutcome {
    /// The reference's horizontal track over this variant's solution (for figures).
    track: PlanarTrack,
    variant: VariantSummary,
}

/// Plan `navigate/<drive>/<filter>` for every drive and filter: each reads its drive and the
/// results its models come from (the characterisation and static ingest of an `acf` filter,
/// the selection of a `selected` one).
pub(super) fn plan(b: &mut Planner<'_>, scope: Scope<'_>) {
    let (Scope::Pipeline, Some(nav)) = (scope, &b.p.navigation) else {
        return;
    };
    for d in &nav.drives {
        for f in &nav.filters {
            let from = f.models_from.as_deref().unwrap_or(&d.unit);
            let mut reads = vec![StageId::Drive {
                drive: d.unit.clone(),
            }];
            let mut params = json!({
                "drive": d.unit,
                "nav": b.p.units.iter().find(|u| u.id == d.unit).map(|u| &u.nav),
                "filter": f,
            });
            let (model_reads, models) = model_inputs(b.p, from, f);
            reads.extend(model_reads);
            if !models.is_null() {
                params["models"] = models;
            }
            b.push(
                StageId::Navigate {
                    drive: d.unit.clone(),
                    filter: f.name.clone(),
                },
                (NAME, VERSION),
                &reads,
                params,
                Vec::new(),
            );
        }
    }
}

/// What the layout of filter `f` with models from unit `from` reads: the stages (the
/// characterisation and static ingest of an `acf` filter, the selection of a `selected` one)
/// and, for a `simulated` filter, the true models as key parameters (else `null`).
pub(super) fn model_inputs(
    p: &crate::config::Pipeline,
    from: &str,
    f: &FilterSpec,
) -> (Vec<StageId>, serde_json::Value) {
    match &f.errors {
        FilterErrors::Acf(_) => (
            vec![
                StageId::Characterise { unit: from.into() },
                super::ingest_id(from, Role::Static),
            ],
            serde_json::Value::Null,
        ),
        FilterErrors::Selected => (
            vec![StageId::Select { unit: from.into() }],
            serde_json::Value::Null,
        ),
        FilterErrors::Simulated => (
            Vec::new(),
            drive::simulated_models(p.units.iter().find(|u| u.id == from)),
        ),
        FilterErrors::Explicit(_) => (Vec::new(), serde_json::Value::Null),
    }
}

/// The layout of filter `f` on drive `drive`, from the results of its model unit.
pub(super) fn variant_model(
    ctx: &Ctx<'_>,
    drive: &str,
    f: &FilterSpec,
) -> Result<VariantModel, StageError> {
    let from = f.models_from.as_deref().unwrap_or(drive);
    let characterisation = match f.errors {
        FilterErrors::Acf(_) => super::characterise::results(ctx, from)?,
        _ => None,
    };
    let selection = match f.errors {
        FilterErrors::Selected => super::select::selection(ctx, from)?,
        _ => None,
    };
    let static_stats = match (&f.errors, &ctx.p.unit(from).static_log) {
        (FilterErrors::Acf(_), Some(_)) => {
            let s: super::ingest::ImuSourceSummary =
                ctx.result(&super::ingest_id(from, Role::Static))?;
            Some(s.channels)
        }
        _ => None,
    };
    let simulated = match &ctx.p.unit(from).static_log {
        Some(ImuSource::Simulated(x)) => Some(x),
        _ => None,
    };
    build_model(
        f,
        &ModelSource {
            unit: from,
            characterisation: characterisation.as_deref(),
            selection: selection.as_ref(),
            static_stats: static_stats.as_deref(),
            simulated,
        },
    )
    .map_err(|e| StageError::analysis(format_args!("drive `{drive}`"), e))
}

/// The result of one variant on one drive.
#[derive(Clone, Debug)]
pub struct VariantRun {
    pub model: VariantModel,
    pub solution: EkfSolution,
    pub report: OutageReport,
    /// CPU time of the filter run [s].
    pub filter_s: f64,
}

/// What a variant runs on: the drive's start and increments, its GNSS, the reference and
/// the absolute outage windows [s].
pub struct FilterInput<'a> {
    pub init: &'a Initialisation,
    pub increments: &'a [ImuIncrement],
    pub gnss: &'a PositionLog,
    pub reference: &'a Reference,
    pub alignment: Alignment,
    pub windows: &'a [OutageWindow],
}

/// Run one variant on a drive and evaluate it over the outages.
///
/// # Errors
/// See [`NavigateError`]; a divergence names the variant, the IMU epoch and its time.
pub fn filter_variant(
    input: &FilterInput<'_>,
    nav: &UnitNavSpec,
    v: VariantModel,
) -> Result<VariantRun, NavigateError> {
    let config = EkfConfig {
        lever_arm_b_m: nav.lever_arm_b_m,
        default_pos_sd_ned_m: nav.gnss_sd_ned_m,
        velocity_update: nav.velocity_update,
        output: OutputOptions {
            interval_s: 1.0,
            every_epoch_in_outages: true,
            sensor_states: true,
        },
        ..EkfConfig::default()
    };
    let opts = EvalOptions {
        alignment: input.alignment,
        ..EvalOptions::default()
    };
    let clock = std::time::Instant::now();
    let solution = ekf(
        &v.model,
        &config,
        input.init,
        input.increments,
        input.gnss,
        input.windows,
    )
    .map_err(|source| NavigateError::Filter {
        variant: v.name.clone(),
        source,
    })?;
    let filter_s = clock.elapsed().as_secs_f64();
    let points: Vec<SolutionPoint> = solution.epochs.iter().map(SolutionPoint::from).collect();
    let report = evaluate(&points, input.reference, input.windows, &opts).map_err(|e| {
        NavigateError::Evaluation {
            variant: v.name.clone(),
            message: e.to_string(),
        }
    })?;
    Ok(VariantRun {
        model: v,
        solution,
        report,
        filter_s,
    })
}

/// A drive's initial state `init` (started as `start` says) for the layout of `model`:
/// after levelling at rest, P0 carries the tilt–accelerometer-error correlation levelling
/// creates ([`levelling_coupling`]).
pub(super) fn initialisation(
    init: &Initialisation,
    start: &StartReport,
    model: &VariantModel,
) -> Initialisation {
    let mut init = init.clone();
    if let Some(f) = start.levelled_specific_force {
        init.coupling = Some(levelling_coupling(
            &model.model,
            &init.state.att,
            &nalgebra::Vector3::from(f),
        ));
    }
    init
}

/// `navigate/<drive>/<filter>`: one filter variant on one drive, evaluated over the
/// outages; writes `solution.csv`, `outages.csv` and `drift.csv` under
/// `<drive>/navigation/<filter>/`.
pub(super) fn run(ctx: &Ctx<'_>, drive: &str, filter: &str) -> Result<Outputs, StageError> {
    let nav = ctx.p.navigation.as_ref().expect("planned with navigation");
    let f = nav
        .filters
        .iter()
        .find(|f| f.name == filter)
        .expect("a planned filter");
    let fail = |e: NavigateError| StageError::analysis(format_args!("drive `{drive}`"), e);
    let d = drive::load(ctx, drive)?;
    let model = variant_model(ctx, drive, f)?;
    let init = initialisation(&d.drive.init, &d.drive.start, &model);
    let input = FilterInput {
        init: &init,
        increments: &d.increments,
        gnss: &d.gnss,
        reference: &d.reference,
        alignment: d.drive.alignment,
        windows: &d.drive.windows,
    };
    let v = filter_variant(&input, &ctx.p.unit(drive).nav, model).map_err(fail)?;
    let start_s = d.drive.start.time_s;
    let end_s = v
        .solution
        .epochs
        .last()
        .map_or(start_s, |e| e.time_s.max(start_s));
    let track = reference_track(&d.reference, start_s, end_s, &d.drive.windows);
    let dir = format!("{drive}/navigation/{filter}");
    let files = [
        ("solution.csv", tables::solution_table(&v)),
        ("outages.csv", tables::outages_table(&v.report)),
        ("drift.csv", tables::drift_table(&v.report)),
    ];
    let mut out = Outputs::new(&VariantOutcome {
        track: track.thinned(FIGURE_POINTS),
        variant: VariantSummary {
            name: v.model.name,
            states: v.model.model.n_states(),
            origin: v.model.origin,
            notes: v.model.notes,
            filter_s: v.filter_s,
            outages: v.report.outages,
            summary: v.report.summary,
            consistency_outages: v.report.consistency_outages,
            consistency_all: v.report.consistency_all,
            curve: v.report.curve,
            error: error_series(&v.report.samples, FIGURE_POINTS),
            outage_track: track.solution_in_outages(&v.report.samples, FIGURE_POINTS),
        },
    });
    for (name, table) in files {
        out.file(format!("{dir}/{name}"), table.to_text().into_bytes());
    }
    Ok(out)
}

/// Every drive with its variants, in plan order, from the drive and navigate stages'
/// results.
pub(crate) fn drives(ctx: &Ctx<'_>) -> Result<Vec<DriveSummary>, StageError> {
    let mut drives: Vec<DriveSummary> = Vec::new();
    for s in ctx.stages() {
        let StageId::Navigate { drive, .. } = &s.id else {
            continue;
        };
        let o: VariantOutcome = ctx.result(&s.id)?;
        match drives.iter_mut().find(|d| &d.drive == drive) {
            Some(d) => d.variants.push(o.variant),
            None => {
                let d: drive::Drive = ctx.result(&StageId::Drive {
                    drive: drive.clone(),
                })?;
                drives.push(DriveSummary {
                    drive: drive.clone(),
                    source: d.source,
                    start: d.start,
                    windows: d.windows,
                    track: o.track,
                    variants: vec![o.variant],
                    text: String::new(),
                });
            }
        }
    }
    for d in &mut drives {
        d.text = tables::text(d);
    }
    Ok(drives)
}
