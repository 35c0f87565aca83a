//! One unit through its stages: calibration, ingestion of its logs (calibrated where asked),
//! characterisation of its static log and the model selection.

use std::path::PathBuf;

use super::{ImuSourceSummary, RunError, UnitSummary};
use crate::config::Pipeline;
use crate::config::pipeline::{CalibrationSource, ImuSource, UnitSpec};
use crate::imu_log::Sensor;
use crate::io::position::read_positions;
use crate::report::{calibration, characterisation, selection};
use crate::stages::calibrate::{self as calibrate_stage, CalibrationResult, calibrate};
use crate::stages::characterise::{ChannelResult, characterise, kalibr_yaml};
use crate::stages::ingest::{channel_stats, load_imu};
use crate::stages::select::{ModelSelection, select};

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
    /// The model selection on the static log, if the pipeline has `[models]`.
    pub selection: Option<ModelSelection>,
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
    let mut selected = None;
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
            let mut text = characterisation::text(&results);
            if let Some(models) = &p.models {
                let chosen = select(&results, models).map_err(|source| RunError::Selection {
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
                text.push_str(&selection::text(&chosen, &models.set.name));
                selected = Some(chosen);
            }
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
    }
    let mut positions = Vec::new();
    for (role, source) in [("gnss", &u.gnss), ("reference", &u.reference)] {
        if let Some(spec) = source {
            let (_, report) = read_positions(spec)?;
            positions.push((role.to_owned(), report));
        }
    }
    Ok(UnitOutcome {
        summary: UnitSummary {
            id: u.id.clone(),
            calibrated,
            calibration_text: calibration.as_ref().map(|(_, r)| calibration::text(r)),
            imu,
            positions,
        },
        artefacts,
        results: UnitResults {
            id: u.id.clone(),
            label: u.label.clone(),
            calibration: calibration.map(|(_, r)| r),
            characterisation: characterised,
            selection: selected,
        },
    })
}
