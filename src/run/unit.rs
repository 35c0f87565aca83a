//! One unit through its stages: calibration, ingestion of its logs (calibrated where asked),
//! characterisation of its static log and the model selection.

use std::path::{Path, PathBuf};

use super::{ImuSourceSummary, RunError, UnitSummary};
use crate::config::Pipeline;
use crate::config::pipeline::{CalibrationSource, ImuSource, ModelsSpec, UnitSpec};
use crate::imu_log::{ImuLog, Sensor};
use crate::io::position::read_positions;
use crate::io::wv_table::read_wv;
use crate::position_log::PositionLog;
use crate::report::{calibration, characterisation, evaluation, selection};
use crate::stages::calibrate::{self as calibrate_stage, CalibrationResult, calibrate};
use crate::stages::characterise::{ChannelResult, characterise, kalibr_yaml};
use crate::stages::evaluate::evaluate_given;
use crate::stages::ingest::{channel_stats, load_imu};
use crate::stages::select::{ModelSelection, axis_inputs, select};
use crate::stochastic::selection::AxisInput;

/// A file to write: path and bytes.
pub(super) type Artefact = (PathBuf, Vec<u8>);

/// What one unit produced: its summary, the files to write and the results later stages use.
pub(super) struct UnitOutcome {
    pub summary: UnitSummary,
    pub artefacts: Vec<Artefact>,
    pub results: UnitResults,
}

/// The results of one unit that the stages across units and the report read.
pub(super) struct UnitResults {
    /// The unit's id.
    pub id: String,
    /// Its label, if the pipeline gives one.
    pub label: Option<String>,
    /// The calibration, if the unit has one.
    pub calibration: Option<CalibrationResult>,
    /// The characterisation of the static log, if the unit has one.
    pub characterisation: Option<Vec<ChannelResult>>,
    /// The wavelet variance per axis the GMWM used and the sampling interval [s], if any.
    pub gmwm_input: Option<(Vec<AxisInput>, f64)>,
    /// The model selection on the static log, if the pipeline has `[models]`.
    pub selection: Option<ModelSelection>,
    /// The (calibrated) static and dynamic logs, kept when the pipeline navigates.
    pub static_log: Option<ImuLog>,
    pub dynamic_log: Option<ImuLog>,
    /// The GNSS and reference logs, kept when the pipeline navigates.
    pub gnss: Option<PositionLog>,
    pub reference: Option<PositionLog>,
}

/// Run one unit's stages.
pub(super) fn run_unit(u: &UnitSpec, p: &Pipeline) -> Result<UnitOutcome, RunError> {
    let mut imu = Vec::new();
    let mut artefacts = Vec::new();
    let dir = p.output.join(&u.id);
    let calibration = match &u.calibration {
        Some(spec) => {
            let fail = |source| RunError::Calibration {
                unit: u.id.clone(),
                source,
            };
            let result = calibrate(spec).map_err(fail)?;
            artefacts.push((
                dir.join("calibration.json"),
                serde_json::to_vec_pretty(&result).expect("calibration serialises"),
            ));
            artefacts.push((
                dir.join("calibration.csv"),
                calibration::table(&result).to_text().into_bytes(),
            ));
            Some((spec, result))
        }
        None => None,
    };
    let mut calibrated = Vec::new();
    let mut characterised = None;
    let keep = p.navigation.is_some();
    let (mut static_log, mut dynamic_log) = (None, None);
    for (role, source) in [("static", &u.static_log), ("dynamic", &u.dynamic)] {
        let Some(source) = source else { continue };
        tracing::info!(unit = %u.id, role, "ingesting");
        let (mut log, checks) = load_imu(source)?;
        // A simulated static log of a unit whose calibration run is simulated too has that
        // unit's deterministic errors (the calibration then removes them).
        if let (ImuSource::Simulated(_), Some(spec)) = (source, &u.calibration)
            && let CalibrationSource::Simulated(run) = &spec.source
        {
            run.accel.distort(Sensor::Accel, &mut log);
            run.gyro.distort(Sensor::Gyro, &mut log);
        }
        if let Some((spec, result)) = &calibration
            && (if role == "static" {
                spec.apply_static
            } else {
                spec.apply_dynamic
            })
        {
            log = calibrate_stage::apply(result, &log).map_err(|e| RunError::Calibration {
                unit: u.id.clone(),
                source: e.into(),
            })?;
            calibrated.push(role);
        }
        let (origin, channels) = match source {
            ImuSource::File {
                spec,
                gyro_unit,
                accel_unit,
            } => (
                spec.path.display().to_string(),
                channel_stats(&log, gyro_unit.as_ref(), accel_unit.as_ref()),
            ),
            ImuSource::Simulated(spec) => (
                format!("simulated (seed {})", spec.seed),
                channel_stats(&log, None, None),
            ),
        };
        let characterisation_text = if role == "static" {
            let results = characterise(&log, &p.analysis)?;
            artefacts.push((
                dir.join("characterisation.json"),
                serde_json::to_vec_pretty(&results).expect("results serialise"),
            ));
            for (name, table) in characterisation::tables(&results) {
                artefacts.push((dir.join(name), table.to_text().into_bytes()));
            }
            if let Some(yaml) = kalibr_yaml(&results, 1.0 / log.dt_s) {
                artefacts.push((dir.join("kalibr_imu.yaml"), yaml.into_bytes()));
            }
            let text = characterisation::text(&results);
            characterised = Some(results);
            Some(text)
        } else {
            None
        };
        imu.push(ImuSourceSummary {
            role,
            origin,
            samples: log.len(),
            rate_hz: 1.0 / log.dt_s,
            duration_s: log.duration_s(),
            checks,
            channels,
            characterisation_text,
        });
        if keep {
            if role == "static" {
                static_log = Some(log);
            } else {
                dynamic_log = Some(log);
            }
        }
    }
    // The GMWM's input: the characterised static log, or a given wavelet-variance table.
    let gmwm_input = match (&characterised, &u.wv) {
        (Some(results), _) => Some(axis_inputs(results)),
        (None, Some(spec)) => {
            let axes = read_wv(spec)?
                .into_iter()
                .map(|(channel, wv)| AxisInput { channel, wv })
                .collect();
            Some((axes, spec.dt_s))
        }
        (None, None) => None,
    };
    let (selected, selection_text) = match (&p.models, &gmwm_input) {
        (Some(models), Some((axes, dt_s))) => {
            let (chosen, mut text) =
                select_and_evaluate(u, models, axes, *dt_s, &dir, &mut artefacts)?;
            if let Some(spec) = &u.wv {
                text.insert_str(
                    0,
                    &format!(
                        "  wavelet variance given: {} ({} axes, {} samples at {:.3} Hz)\n",
                        spec.path.display(),
                        axes.len(),
                        spec.samples,
                        1.0 / spec.dt_s
                    ),
                );
            }
            (Some(chosen), Some(text))
        }
        _ => (None, None),
    };
    let mut positions = Vec::new();
    let mut logs = [None, None];
    for ((role, source), kept) in [("gnss", &u.gnss), ("reference", &u.reference)]
        .into_iter()
        .zip(&mut logs)
    {
        if let Some(spec) = source {
            let (log, report) = read_positions(spec)?;
            positions.push((role.to_owned(), report));
            if keep {
                *kept = Some(log);
            }
        }
    }
    let [gnss, reference] = logs;
    Ok(UnitOutcome {
        summary: UnitSummary {
            id: u.id.clone(),
            calibrated,
            calibration_text: calibration.as_ref().map(|(_, r)| calibration::text(r)),
            selection_text,
            imu,
            positions,
        },
        artefacts,
        results: UnitResults {
            id: u.id.clone(),
            label: u.label.clone(),
            calibration: calibration.map(|(_, r)| r),
            characterisation: characterised,
            gmwm_input,
            selection: selected,
            static_log,
            dynamic_log,
            gnss,
            reference,
        },
    })
}

/// The model selection on a unit's wavelet variances and the evaluation of the given models,
/// their artefacts pushed; returns the selection and its text.
fn select_and_evaluate(
    u: &UnitSpec,
    models: &ModelsSpec,
    axes: &[AxisInput],
    dt_s: f64,
    dir: &Path,
    artefacts: &mut Vec<Artefact>,
) -> Result<(ModelSelection, String), RunError> {
    let chosen = select(axes, dt_s, models).map_err(|source| RunError::Selection {
        unit: u.id.clone(),
        source,
    })?;
    artefacts.push((
        dir.join("selection.json"),
        serde_json::to_vec_pretty(&chosen).expect("selection serialises"),
    ));
    for (name, table) in selection::tables(&chosen) {
        artefacts.push((dir.join(name), table.to_text().into_bytes()));
    }
    let mut text = selection::text(&chosen, &models.set.name);
    if !models.evaluate.is_empty() {
        let given = evaluate_given(axes, dt_s, models).map_err(|source| RunError::Evaluation {
            unit: u.id.clone(),
            source,
        })?;
        artefacts.push((
            dir.join("evaluation.json"),
            serde_json::to_vec_pretty(&given).expect("evaluation serialises"),
        ));
        for (name, table) in evaluation::tables(&given, axes, dt_s) {
            artefacts.push((dir.join(name), table.to_text().into_bytes()));
        }
        text.push_str(&evaluation::text(&given));
    }
    Ok((chosen, text))
}
