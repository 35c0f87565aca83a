//! The navigation stage `navigate/<drive>/<filter>`: one filter variant on one drive — the
//! error-state layout built from a unit's results ([`model`]), the EKF from the drive's
//! start with the outages withholding GNSS and the variant's land-vehicle constraints
//! (NHC, ZUPT/ZARU in the drive's standstills, with GNSS and without), and the evaluation
//! against the reference; once per outage set of the drive, each from its own start.
//! Writes `<dir>/<filter>/solution.csv`, `outages.csv` and `drift.csv` with `<dir>` =
//! `<drive>/navigation`, or `<drive>/navigation/<set>` when the pipeline has several outage
//! sets; the run summary adds per drive and set the variant comparison `<dir>/navigation.csv`
//! ([`tables`]).

mod model;
mod tables;

use serde::{Deserialize, Serialize};
use serde_json::json;

use super::drive::{self, StartReport};
use super::{Ctx, Planner, Role, Scope, StageError, StageId};
use rayon::prelude::*;

use crate::config::pipeline::{FilterErrors, FilterSpec, ImuSource, TuneSpec, UnitNavSpec};
use crate::engine::{Outputs, Resources};
use crate::nav::constraints::{ConstraintOptions, StandstillInterval};
use crate::nav::ekf::{
    ConstraintCounts, EkfConfig, EkfError, EkfSolution, Initialisation, OutputOptions, run_aided,
};
use crate::nav::mechanization::ImuIncrement;
use crate::nav::outage::{
    Alignment, Consistency, DriftCurve, EvalOptions, OutageMetrics, OutageReport, OutageSummary,
    OutageWindow, Reference, SolutionPoint, evaluate,
};
use crate::nav::series::{ErrorSeries, FIGURE_POINTS, PlanarTrack, error_series, reference_track};
use crate::nav::start::levelling_coupling;
use crate::nav::tuning::{TuningPoint, choose_noise_scale};
use crate::position_log::PositionLog;
pub use model::{Constraints, ModelSource, VariantModel, build_model};
pub(crate) use tables::{SUMMARY_STATS, comparison_table};

/// The kind's name in stage ids.
pub(super) const NAME: &str = "navigate";

/// Version of this stage's algorithm; bump when its outputs would change (2: the drive is
/// the `drive` stage's; 3: outage sets, land-vehicle constraints, noise scale; 4: the
/// attitude covariance in the solution, the attitude NEES).
pub(super) const VERSION: u32 = 4;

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
    /// The factor on the σ of its sensor states' driving noise.
    #[serde(default = "one")]
    pub noise_scale: f64,
    /// How the factor was chosen, when the consistency tuning chose it.
    #[serde(default)]
    pub tuning: Option<Tuning>,
    /// The land-vehicle constraints the variant applies.
    #[serde(default)]
    pub constraints: Constraints,
    /// How many NHC, ZUPT and ZARU updates it made.
    #[serde(default)]
    pub constraint_updates: ConstraintCounts,
    /// The variant of the pipeline that is this one without its constraints, if any.
    #[serde(default)]
    pub unconstrained: Option<String>,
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

/// 1 (a summary without a noise scale has none applied).
fn one() -> f64 {
    1.0
}

/// One drive, as summarised.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct DriveSummary {
    /// The unit the drive belongs to.
    pub drive: String,
    /// `recorded`, `simulated with the recorded noise of <unit>` or `simulated from models`.
    pub source: String,
    /// The outage set, when the pipeline has several.
    #[serde(default)]
    pub set: Option<SetLabel>,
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

/// One of several outage sets of a drive.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SetLabel {
    pub id: String,
    pub title: Option<String>,
    /// The first set (the one `[outages] primary` names, the study's).
    pub primary: bool,
}

impl DriveSummary {
    /// The folder of its files: `<drive>/navigation`, with several outage sets
    /// `<drive>/navigation/<set>`.
    pub fn dir(&self) -> String {
        navigation_dir(&self.drive, self.set.as_ref().map(|s| s.id.as_str()))
    }

    /// A name for ids: `<drive>` or `<drive>-<set>`.
    pub fn key(&self) -> String {
        match &self.set {
            Some(s) => format!("{}-{}", self.drive, s.id),
            None => self.drive.clone(),
        }
    }

    /// [`DriveSummary::label`] capitalised, for headings and captions.
    pub fn title(&self) -> String {
        let l = self.label();
        format!("D{}", &l[1..])
    }

    /// How the report names it: drive `<drive>`, with the outage set's title (or id).
    pub fn label(&self) -> String {
        match &self.set {
            Some(s) => format!(
                "drive `{}`, {}",
                self.drive,
                s.title.clone().unwrap_or_else(|| format!("outages `{}`", s.id))
            ),
            None => format!("drive `{}`", self.drive),
        }
    }
}

/// The folder of a drive's navigation files: `<drive>/navigation`, or
/// `<drive>/navigation/<set>` for outage set `set` of a drive with several.
fn navigation_dir(drive: &str, set: Option<&str>) -> String {
    match set {
        Some(id) => format!("{drive}/navigation/{id}"),
        None => format!("{drive}/navigation"),
    }
}

/// What one `navigate/<drive>/<filter>` stage produced, per outage set of the drive.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct VariantOutcome {
    sets: Vec<SetOutcome>,
}

/// One variant on one outage set.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct SetOutcome {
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
        for f in nav.filters.iter().filter(|f| f.runs_on(&d.unit)) {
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

/// What a variant runs on: the drive's start and increments, its GNSS, the reference,
/// the absolute outage windows [s] and the standstills (for the ZUPT).
pub struct FilterInput<'a> {
    pub init: &'a Initialisation,
    pub increments: &'a [ImuIncrement],
    pub gnss: &'a PositionLog,
    pub reference: &'a Reference,
    pub alignment: Alignment,
    pub windows: &'a [OutageWindow],
    pub standstill: &'a [StandstillInterval],
}

/// Run one variant on a drive, with the unit's NHC and ZUPT settings for the constraints
/// it applies, and evaluate it over the outages.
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
        time_tolerance_s: nav.time_tolerance_s,
        constraints: ConstraintOptions {
            nhc: v.constraints.nhc.then_some(nav.nhc),
            zupt: v.constraints.zupt.then_some(nav.zupt),
        },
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
    let solution = run_aided(
        &v.model,
        &config,
        input.init,
        input.increments,
        input.gnss,
        input.windows,
        input.standstill,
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
/// outages of each outage set; writes `solution.csv`, `outages.csv` and `drift.csv` under
/// `<dir>/<filter>/` ([`DriveSummary::dir`]).
pub(super) fn run(ctx: &Ctx<'_>, drive: &str, filter: &str) -> Result<Outputs, StageError> {
    let nav = ctx.p.navigation.as_ref().expect("planned with navigation");
    let f = nav
        .filters
        .iter()
        .find(|f| f.name == filter)
        .expect("a planned filter");
    let fail = |e: NavigateError| StageError::analysis(format_args!("drive `{drive}`"), e);
    let d = drive::load(ctx, drive)?;
    let nav_spec = &ctx.p.unit(drive).nav;
    let mut model = variant_model(ctx, drive, f)?;
    let tuning = match &f.tune {
        Some(t) => Some(tune(&d, nav_spec, &mut model, t).map_err(fail)?),
        None => None,
    };
    let mut files = Vec::new();
    if let Some(t) = &tuning {
        files.push((
            format!("{drive}/navigation/tuning/{filter}.csv"),
            tables::tuning_table(t),
        ));
    }
    let several = d.drive.sets.len() > 1;
    let mut sets = Vec::new();
    for set in &d.drive.sets {
        let v = run_set(&d, set, nav_spec, model.clone()).map_err(fail)?;
        let start_s = set.start.time_s;
        let end_s = v
            .solution
            .epochs
            .last()
            .map_or(start_s, |e| e.time_s.max(start_s));
        let track = reference_track(&d.reference, start_s, end_s, &set.windows);
        let dir = format!(
            "{}/{filter}",
            navigation_dir(drive, several.then_some(set.id.as_str()))
        );
        for (name, table) in [
            ("solution.csv", tables::solution_table(&v)),
            ("outages.csv", tables::outages_table(&v.report)),
            ("drift.csv", tables::drift_table(&v.report)),
        ] {
            files.push((format!("{dir}/{name}"), table));
        }
        sets.push(SetOutcome {
            track: track.thinned(FIGURE_POINTS),
            variant: VariantSummary {
                name: v.model.name,
                states: v.model.model.n_states(),
                origin: v.model.origin,
                notes: v.model.notes,
                filter_s: v.filter_s,
                noise_scale: v.model.model.sensor_noise_scale(),
                tuning: tuning.clone(),
                constraints: v.model.constraints,
                constraint_updates: v.solution.constraint_updates,
                unconstrained: nav.unconstrained_twin(f).map(|t| t.name.clone()),
                outages: v.report.outages,
                summary: v.report.summary,
                consistency_outages: v.report.consistency_outages,
                consistency_all: v.report.consistency_all,
                curve: v.report.curve,
                error: error_series(&v.report.samples, FIGURE_POINTS),
                outage_track: track.solution_in_outages(&v.report.samples, FIGURE_POINTS),
            },
        });
    }
    let mut out = Outputs::new(&VariantOutcome { sets });
    for (name, table) in files {
        out.file(name, table.to_text().into_bytes());
    }
    Ok(out)
}

/// Variant `model` on outage set `set` of drive `d`, from the set's start.
fn run_set(
    d: &drive::Loaded,
    set: &drive::DriveSet,
    nav: &UnitNavSpec,
    model: VariantModel,
) -> Result<VariantRun, NavigateError> {
    let init = initialisation(&set.init, &set.start, &model);
    let increments = drive::from_start(&d.increments, &set.start);
    let input = FilterInput {
        init: &init,
        increments: &increments,
        gnss: &d.gnss,
        reference: &d.reference,
        alignment: d.drive.alignment,
        windows: &set.windows,
        standstill: &d.drive.standstill,
    };
    filter_variant(&input, nav, model)
}

/// The consistency tuning of a variant on a drive (`tune`, [`crate::nav::tuning`]).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Tuning {
    /// The outage sets the factor was chosen on.
    pub sets: Vec<String>,
    /// The share inside 3σ horizontally each set had to reach.
    pub share: f64,
    /// Per factor, per set: the RMS of the per-outage maxima [m] and the consistency.
    pub points: Vec<TuningPoint>,
    /// The point chosen; `None`: every factor was overconfident and the largest is used.
    pub chosen: Option<usize>,
}

/// Run `model` with every factor of `t` on its tuning sets, choose the factor
/// ([`choose_noise_scale`]) and apply it to `model` (the largest when none is honest, with
/// a note).
fn tune(
    d: &drive::Loaded,
    nav: &UnitNavSpec,
    model: &mut VariantModel,
    t: &TuneSpec,
) -> Result<Tuning, NavigateError> {
    let sets: Vec<&drive::DriveSet> = d
        .drive
        .sets
        .iter()
        .filter(|s| t.sets.as_ref().is_none_or(|ids| ids.contains(&s.id)))
        .collect();
    let runs: Vec<(f64, Consistency)> = t
        .noise_scales
        .par_iter()
        .flat_map(|&k| sets.par_iter().map(move |s| (k, *s)))
        .map(|(k, set)| {
            let mut m = model.clone();
            scale_noise(&mut m, k)?;
            let v = run_set(d, set, nav, m)?;
            let c = v.report.consistency_outages.ok_or_else(|| NavigateError::Model {
                variant: model.name.clone(),
                message: format!("outage set `{}` has no outage to tune on", set.id),
            })?;
            Ok((v.report.summary.max_horizontal.rms, c))
        })
        .collect::<Result<_, NavigateError>>()?;
    let points: Vec<TuningPoint> = t
        .noise_scales
        .iter()
        .zip(runs.chunks(sets.len()))
        .map(|(&k, r)| TuningPoint {
            noise_scale: k,
            schemes: r.to_vec(),
        })
        .collect();
    let chosen = choose_noise_scale(&points, t.share);
    let ids: Vec<String> = sets.iter().map(|s| s.id.clone()).collect();
    let k = match chosen {
        Some(i) => {
            model.notes.push(format!(
                "noise scale {} chosen by the consistency tuning on {} (≥ {:.0} % inside 3σ horizontally, mean NEES not above its band)",
                points[i].noise_scale,
                ids.join(", "),
                100.0 * t.share
            ));
            points[i].noise_scale
        }
        None => {
            let k = *t.noise_scales.last().expect("validated non-empty");
            model.notes.push(format!(
                "the consistency tuning found no honest noise scale on its grid; the largest, {k}, is used"
            ));
            k
        }
    };
    scale_noise(model, k)?;
    Ok(Tuning {
        sets: ids,
        share: t.share,
        points,
        chosen,
    })
}

/// `model` with its sensor states' driving noise σ × `k`.
fn scale_noise(model: &mut VariantModel, k: f64) -> Result<(), NavigateError> {
    model
        .model
        .scale_sensor_noise(k)
        .map_err(|e| NavigateError::Model {
            variant: model.name.clone(),
            message: e.to_string(),
        })
}

/// Every drive and outage set with its variants, in plan order, from the drive and
/// navigate stages' results.
pub(crate) fn drives(ctx: &Ctx<'_>) -> Result<Vec<DriveSummary>, StageError> {
    let mut drives: Vec<DriveSummary> = Vec::new();
    for s in ctx.stages() {
        let StageId::Navigate { drive, .. } = &s.id else {
            continue;
        };
        let o: VariantOutcome = ctx.result(&s.id)?;
        if !drives.iter().any(|d| &d.drive == drive) {
            let d: drive::Drive = ctx.result(&StageId::Drive {
                drive: drive.clone(),
            })?;
            let several = d.sets.len() > 1;
            for (k, (set, first)) in d.sets.into_iter().zip(&o.sets).enumerate() {
                drives.push(DriveSummary {
                    drive: drive.clone(),
                    source: d.source.clone(),
                    set: several.then_some(SetLabel {
                        id: set.id,
                        title: set.title,
                        primary: k == 0,
                    }),
                    start: set.start,
                    windows: set.windows,
                    track: first.track.clone(),
                    variants: Vec::new(),
                    text: String::new(),
                });
            }
        }
        let of_drive = drives.iter_mut().filter(|d| &d.drive == drive);
        for (d, set) in of_drive.zip(o.sets) {
            d.variants.push(set.variant);
        }
    }
    for d in &mut drives {
        d.text = tables::text(d);
    }
    Ok(drives)
}
