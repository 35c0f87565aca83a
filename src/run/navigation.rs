//! Navigation: one stage per drive (a unit's recorded dynamic log, or the simulated
//! `[trajectory]`) and filter variant, whose models may come from another unit's results.
//! Writes per (drive, variant) `solution.csv`, `outages.csv` and `drift.csv`; the run summary
//! adds per drive the variant comparison `navigation.csv`, and `navigation.json`.

use std::sync::Arc;

use serde::{Deserialize, Serialize};

use super::unit::imu_log;
use super::{Ctx, RunError};
use crate::config::pipeline::{
    DriveSource, DriveSpec, FilterErrors, ImuSource, NavigationSpec, OutagePlan,
};
use crate::engine::outputs::Outputs;
use crate::engine::plan::{Role, Subject};
use crate::io::position::{PositionFileSpec, read_positions};
use crate::nav::outage::{
    Alignment, Consistency, DriftCurve, OutageMetrics, OutageSummary, OutageWindow, Reference,
};
use crate::nav::series::{ErrorSeries, FIGURE_POINTS, PlanarTrack, error_series, reference_track};
use crate::report::navigation as report;
use crate::stages::characterise::ChannelResult;
use crate::stages::navigate::{
    DriveData, ModelSource, NavigateError, StartReport, build_model, navigate as navigate_drive,
    simulated_drive,
};
use crate::stages::select::ModelSelection;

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

fn fail(drive: &str, source: NavigateError) -> RunError {
    RunError::Navigation {
        drive: drive.to_owned(),
        source,
    }
}

/// What one `navigate/<drive>/<filter>` stage produced: the drive's start and windows (the
/// same for every variant of the drive) and the variant's results.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub(super) struct VariantOutcome {
    /// How the drive was obtained (see [`DriveSummary::source`]).
    pub source: String,
    pub start: StartReport,
    pub windows: Vec<OutageWindow>,
    /// The reference's horizontal track over this variant's solution (for figures).
    pub track: PlanarTrack,
    pub variant: VariantSummary,
}

/// The data of drive `d`: its IMU log with its GNSS and reference, recorded or simulated,
/// and how it was obtained; built once per run and shared by the drive's variants.
fn drive_data(ctx: &Ctx<'_>, d: &DriveSpec) -> Result<Arc<(DriveData, String)>, RunError> {
    let nav = ctx.p.navigation.as_ref().expect("planned with navigation");
    let spec = ctx.unit(&d.unit);
    let missing = |what: &str| fail(&d.unit, NavigateError::Drive(format!("no {what} log")));
    let read = |s: Option<&PositionFileSpec>| -> Result<_, RunError> {
        Ok(s.map(read_positions).transpose()?.map(|(log, _)| log))
    };
    ctx.drives.get_or_try(&d.unit, || match &d.source {
        DriveSource::Recorded => {
            let gnss = read(spec.gnss.as_ref())?.ok_or_else(|| missing("GNSS"))?;
            // A reference with attitude is a truth trajectory of the IMU; one without is an
            // antenna track (the reference point is the lever arm); none: the GNSS itself.
            let reference = match read(spec.reference.as_ref())? {
                Some(r) if r.fixes.iter().all(|f| f.attitude_rad.is_some()) => {
                    Reference::from_fixes(&r, [0.0; 3])
                }
                Some(r) => Reference::from_fixes(&r, spec.nav.lever_arm_b_m),
                None => Reference::from_fixes(&gnss, spec.nav.lever_arm_b_m),
            };
            if spec.dynamic.is_none() {
                return Err(missing("dynamic IMU"));
            }
            let imu = imu_log(ctx, spec, Role::Dynamic)?.0.clone();
            let data = DriveData {
                imu,
                gnss,
                reference,
                alignment: Alignment::SolutionToReference,
            };
            Ok((data, "recorded".to_owned()))
        }
        DriveSource::SimulatedRecordedNoise { noise_unit } => {
            let noise = ctx.unit(noise_unit);
            if noise.static_log.is_none() {
                return Err(missing("static"));
            }
            let log = imu_log(ctx, noise, Role::Static)?;
            let cfg = nav.simulated.as_ref().expect("validated trajectory");
            let (data, _) = simulated_drive(cfg, spec.nav.lever_arm_b_m, Some(&log.0), None)
                .map_err(|e| fail(&d.unit, e))?;
            Ok((
                data,
                format!("simulated with the recorded static noise of `{noise_unit}`"),
            ))
        }
        DriveSource::SimulatedModelNoise => {
            let Some(ImuSource::Simulated(models)) = &spec.static_log else {
                return Err(missing("simulated static"));
            };
            let cfg = nav.simulated.as_ref().expect("validated trajectory");
            let (data, _) = simulated_drive(cfg, spec.nav.lever_arm_b_m, None, Some(models))
                .map_err(|e| fail(&d.unit, e))?;
            Ok((data, "simulated from the static models".to_owned()))
        }
    })
}

/// `navigate/<drive>/<filter>`: one filter variant on one drive, evaluated over the
/// outages; writes `solution.csv`, `outages.csv` and `drift.csv` under
/// `<drive>/navigation/<filter>/`.
pub(super) fn navigate(ctx: &Ctx<'_>, drive: &str, filter: &str) -> Result<Outputs, RunError> {
    let nav = ctx.p.navigation.as_ref().expect("planned with navigation");
    let d = nav
        .drives
        .iter()
        .find(|d| d.unit == drive)
        .expect("a planned drive");
    let f = nav
        .filters
        .iter()
        .find(|f| f.name == filter)
        .expect("a planned filter");
    let data = drive_data(ctx, d)?;
    let (data, source) = (&data.0, &data.1);
    let windows = windows(data, nav).map_err(|e| fail(drive, e))?;
    let from = f.models_from.as_deref().unwrap_or(drive);
    let s = ctx.unit(from);
    let characterisation: Option<Vec<ChannelResult>> = match f.errors {
        FilterErrors::Acf(_) => ctx.maybe(&format!("characterise/{from}"))?,
        _ => None,
    };
    let selection: Option<ModelSelection> = match f.errors {
        FilterErrors::Selected => ctx.maybe(&format!("select/{from}"))?,
        _ => None,
    };
    let static_log = match (&f.errors, &s.static_log) {
        (FilterErrors::Acf(_), Some(_)) => Some(imu_log(ctx, s, Role::Static)?),
        _ => None,
    };
    let simulated = match &s.static_log {
        Some(ImuSource::Simulated(x)) => Some(x),
        _ => None,
    };
    let model = build_model(
        f,
        &ModelSource {
            unit: from,
            characterisation: characterisation.as_deref(),
            selection: selection.as_ref(),
            static_log: static_log.as_ref().map(|l| &l.0),
            simulated,
        },
    )
    .map_err(|e| fail(drive, e))?;
    let run = navigate_drive(data, &ctx.unit(drive).nav, vec![model], &windows)
        .map_err(|e| fail(drive, e))?;
    let v = run.variants.into_iter().next().expect("one variant ran");
    let end_s = v
        .solution
        .epochs
        .last()
        .map_or(run.start.time_s, |e| e.time_s.max(run.start.time_s));
    let track = reference_track(&data.reference, run.start.time_s, end_s, &run.windows);
    let dir = format!("{drive}/navigation/{filter}");
    let files = [
        ("solution.csv", report::solution_table(&v)),
        ("outages.csv", report::outages_table(&v.report)),
        ("drift.csv", report::drift_table(&v.report)),
    ];
    let mut out = Outputs::new(&VariantOutcome {
        source: source.clone(),
        start: run.start,
        windows: run.windows,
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

/// Every drive with its variants, in plan order, from the navigate stages' results.
pub(crate) fn drives(ctx: &Ctx<'_>) -> Result<Vec<DriveSummary>, RunError> {
    let mut drives: Vec<DriveSummary> = Vec::new();
    for (i, s) in ctx.plan.stages.iter().enumerate() {
        let Subject::Variant { drive, .. } = &s.subject else {
            continue;
        };
        let o: VariantOutcome = ctx.results.result(i)?;
        match drives.iter_mut().find(|d| &d.drive == drive) {
            Some(d) => d.variants.push(o.variant),
            None => drives.push(DriveSummary {
                drive: drive.clone(),
                source: o.source,
                start: o.start,
                windows: o.windows,
                track: o.track,
                variants: vec![o.variant],
                text: String::new(),
            }),
        }
    }
    for d in &mut drives {
        d.text = report::text(d);
    }
    Ok(drives)
}

/// The absolute outage windows of a drive spanning the overlap of its IMU and GNSS logs;
/// scheduled windows before the convergence time are dropped, explicit ones were checked.
fn windows(data: &DriveData, nav: &NavigationSpec) -> Result<Vec<OutageWindow>, NavigateError> {
    let (Some(f0), Some(f1)) = (data.gnss.fixes.first(), data.gnss.fixes.last()) else {
        return Err(NavigateError::Drive("the GNSS log is empty".into()));
    };
    let t_imu = |first: bool| match &data.imu.time {
        crate::imu_log::Timebase::Uniform { t0_s, dt_s } => {
            if first {
                *t0_s
            } else {
                t0_s + dt_s * (data.imu.len().saturating_sub(1)) as f64
            }
        }
        crate::imu_log::Timebase::Stamped(t) => {
            if first {
                t[0]
            } else {
                t[t.len() - 1]
            }
        }
    };
    let t0 = f0.time_s.max(t_imu(true));
    let t1 = f1.time_s.min(t_imu(false));
    let out = match &nav.outages {
        OutagePlan::None => Vec::new(),
        OutagePlan::Windows(w) => {
            let abs: Vec<OutageWindow> = w
                .iter()
                .map(|w| OutageWindow {
                    start_s: t0 + w.start_s,
                    end_s: t0 + w.end_s,
                })
                .collect();
            if let Some(w) = abs.iter().find(|w| w.end_s > t1) {
                return Err(NavigateError::Drive(format!(
                    "the outage ({} s, {} s] after the start ends after the drive ({} s long)",
                    w.start_s - t0,
                    w.end_s - t0,
                    t1 - t0
                )));
            }
            abs
        }
        OutagePlan::Schedule(s) => s
            .windows(t0, t1)
            .map_err(|e| NavigateError::Drive(e.to_string()))?
            .into_iter()
            .flat_map(|set| set.windows)
            .filter(|w| w.start_s >= t0 + nav.convergence_s - 1e-9)
            .collect(),
    };
    Ok(out)
}
