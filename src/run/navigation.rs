//! Navigation across units: every drive of the pipeline (a unit's recorded dynamic log, or
//! the simulated `[trajectory]`) with every filter variant, whose models may come from
//! another unit's results. Writes per (drive, variant) `solution.csv`, `outages.csv` and `drift.csv`, per
//! drive the variant comparison `navigation.csv`, and `navigation.json` for all drives.

use serde::{Deserialize, Serialize};

use super::RunError;
use super::unit::{Artefact, UnitResults};
use crate::config::Pipeline;
use crate::config::pipeline::{
    DriveSource, DriveSpec, ImuSource, NavigationSpec, OutagePlan, UnitSpec,
};
use crate::nav::outage::{
    Alignment, Consistency, DriftCurve, OutageMetrics, OutageSummary, OutageWindow, Reference,
};
use crate::nav::series::{ErrorSeries, FIGURE_POINTS, PlanarTrack, error_series, reference_track};
use crate::report::navigation as report;
use crate::stages::navigate::{
    DriveData, DriveRun, ModelSource, NavigateError, StartReport, VariantModel, build_model,
    navigate, simulated_drive,
};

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
#[derive(Clone, Debug, Serialize)]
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

/// Run every drive with every variant; `None` when the pipeline does not navigate.
pub(super) fn run(
    results: &[UnitResults],
    p: &Pipeline,
) -> Result<(Vec<Artefact>, Option<Vec<DriveSummary>>), RunError> {
    let Some(nav) = &p.navigation else {
        return Ok((Vec::new(), None));
    };
    let mut artefacts = Vec::new();
    let mut drives = Vec::new();
    for d in &nav.drives {
        let (summary, files) = drive(d, nav, results, p)?;
        artefacts.extend(files);
        drives.push(summary);
    }
    artefacts.push((
        p.output.join("navigation.json"),
        serde_json::to_vec_pretty(&drives).expect("navigation serialises"),
    ));
    Ok((artefacts, Some(drives)))
}

fn unit<'a>(
    p: &'a Pipeline,
    results: &'a [UnitResults],
    id: &str,
) -> (&'a UnitSpec, &'a UnitResults) {
    let spec = p.units.iter().find(|u| u.id == id).expect("validated unit");
    let res = results
        .iter()
        .find(|r| r.id == id)
        .expect("every unit has results");
    (spec, res)
}

/// One drive: its data, its windows, every variant, the artefacts.
fn drive(
    d: &DriveSpec,
    nav: &NavigationSpec,
    results: &[UnitResults],
    p: &Pipeline,
) -> Result<(DriveSummary, Vec<Artefact>), RunError> {
    let (spec, res) = unit(p, results, &d.unit);
    let missing = |what: &str| fail(&d.unit, NavigateError::Drive(format!("no {what} log")));
    let (data, source) = match &d.source {
        DriveSource::Recorded => {
            let gnss = res.gnss.clone().ok_or_else(|| missing("GNSS"))?;
            // A reference with attitude is a truth trajectory of the IMU; one without is an
            // antenna track (the reference point is the lever arm); none: the GNSS itself.
            let reference = match &res.reference {
                Some(r) if r.fixes.iter().all(|f| f.attitude_rad.is_some()) => {
                    Reference::from_fixes(r, [0.0; 3])
                }
                Some(r) => Reference::from_fixes(r, spec.nav.lever_arm_b_m),
                None => Reference::from_fixes(&gnss, spec.nav.lever_arm_b_m),
            };
            let data = DriveData {
                imu: res
                    .dynamic_log
                    .clone()
                    .ok_or_else(|| missing("dynamic IMU"))?,
                gnss,
                reference,
                alignment: Alignment::SolutionToReference,
            };
            (data, "recorded".to_owned())
        }
        DriveSource::SimulatedRecordedNoise { noise_unit } => {
            let (_, noise) = unit(p, results, noise_unit);
            let log = noise.static_log.as_ref().ok_or_else(|| missing("static"))?;
            let cfg = nav.simulated.as_ref().expect("validated trajectory");
            let (data, _) = simulated_drive(cfg, spec.nav.lever_arm_b_m, Some(log), None)
                .map_err(|e| fail(&d.unit, e))?;
            (
                data,
                format!("simulated with the recorded static noise of `{noise_unit}`"),
            )
        }
        DriveSource::SimulatedModelNoise => {
            let Some(ImuSource::Simulated(models)) = &spec.static_log else {
                return Err(missing("simulated static"));
            };
            let cfg = nav.simulated.as_ref().expect("validated trajectory");
            let (data, _) = simulated_drive(cfg, spec.nav.lever_arm_b_m, None, Some(models))
                .map_err(|e| fail(&d.unit, e))?;
            (data, "simulated from the static models".to_owned())
        }
    };
    let windows = windows(&data, nav).map_err(|e| fail(&d.unit, e))?;
    let variants: Vec<VariantModel> = nav
        .filters
        .iter()
        .map(|f| {
            let from = f.models_from.as_deref().unwrap_or(&d.unit);
            let (s, r) = unit(p, results, from);
            let simulated = match &s.static_log {
                Some(ImuSource::Simulated(x)) => Some(x),
                _ => None,
            };
            build_model(
                f,
                &ModelSource {
                    unit: from,
                    characterisation: r.characterisation.as_deref(),
                    selection: r.selection.as_ref(),
                    static_log: r.static_log.as_ref(),
                    simulated,
                },
            )
        })
        .collect::<Result<_, _>>()
        .map_err(|e| fail(&d.unit, e))?;
    let run = navigate(&data, &spec.nav, variants, &windows).map_err(|e| fail(&d.unit, e))?;
    let dir = p.output.join(&d.unit).join("navigation");
    let mut files = Vec::new();
    for v in &run.variants {
        let vdir = dir.join(&v.model.name);
        files.push((
            vdir.join("solution.csv"),
            report::solution_table(v).to_text().into_bytes(),
        ));
        files.push((
            vdir.join("outages.csv"),
            report::outages_table(&v.report).to_text().into_bytes(),
        ));
        files.push((
            vdir.join("drift.csv"),
            report::drift_table(&v.report).to_text().into_bytes(),
        ));
    }
    files.push((
        dir.join("navigation.csv"),
        report::comparison_table(&run).to_text().into_bytes(),
    ));
    let text = report::text(&d.unit, &source, &run);
    let end_s = run
        .variants
        .iter()
        .filter_map(|v| v.solution.epochs.last().map(|e| e.time_s))
        .fold(run.start.time_s, f64::max);
    let track = reference_track(&data.reference, run.start.time_s, end_s, &run.windows);
    Ok((summary(d, source, run, &track, text), files))
}

fn summary(
    d: &DriveSpec,
    source: String,
    run: DriveRun,
    track: &PlanarTrack,
    text: String,
) -> DriveSummary {
    DriveSummary {
        drive: d.unit.clone(),
        source,
        start: run.start,
        windows: run.windows,
        track: track.thinned(FIGURE_POINTS),
        variants: run
            .variants
            .into_iter()
            .map(|v| VariantSummary {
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
            })
            .collect(),
        text,
    }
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
