//! The stages of one unit: calibration, ingestion of each source (calibrated where asked),
//! characterisation of the static log, the model selection and the models at given
//! parameters. Files go under `<output>/<unit>/`.

use std::sync::Arc;

use super::{Ctx, ImuSourceSummary, LoadedLog, RunError};
use crate::config::pipeline::{ImuSource, ModelsSpec, UnitSpec};
use crate::engine::outputs::Outputs;
use crate::engine::plan::Role;
use crate::imu_log::Sensor;
use crate::io::position::read_positions;
use crate::io::wv_table::read_wv;
use crate::report::{calibration, characterisation, evaluation, selection};
use crate::stages::calibrate::{self as calibrate_stage, CalibrationResult, calibrate as fit};
use crate::stages::characterise::{ChannelResult, characterise as analyse, kalibr_yaml};
use crate::stages::evaluate::evaluate_given;
use crate::stages::ingest::{channel_stats, load_imu};
use crate::stages::select::{axis_inputs, select as rank};
use crate::stochastic::selection::AxisInput;

/// `calibrate/<unit>`: the calibration, as JSON and CSV.
pub(super) fn calibrate(_ctx: &Ctx<'_>, u: &UnitSpec) -> Result<Outputs, RunError> {
    let spec = u
        .calibration
        .as_ref()
        .expect("planned for units with a calibration");
    let result = fit(spec).map_err(|source| RunError::Calibration {
        unit: u.id.clone(),
        source,
    })?;
    let mut out = Outputs::new(&result).with_text(calibration::text(&result));
    out.json_file(format!("{}/calibration.json", u.id), &result);
    out.file(
        format!("{}/calibration.csv", u.id),
        calibration::table(&result).to_text().into_bytes(),
    );
    Ok(out)
}

/// The IMU source of `role` (static or dynamic) of unit `u`.
fn imu_source(u: &UnitSpec, role: Role) -> &ImuSource {
    match role {
        Role::Static => u.static_log.as_ref(),
        _ => u.dynamic.as_ref(),
    }
    .expect("planned for declared sources")
}

/// The IMU log of `role` (static or dynamic) of unit `u`: read or simulated, with the
/// simulated calibration errors of a simulated unit, and calibrated when the pipeline asks;
/// loaded once per run.
pub(super) fn imu_log(ctx: &Ctx<'_>, u: &UnitSpec, role: Role) -> Result<Arc<LoadedLog>, RunError> {
    ctx.logs
        .get_or_try(&format!("{}/{}", u.id, role.name()), || {
            let source = imu_source(u, role);
            tracing::info!(unit = %u.id, role = role.name(), "ingesting");
            let (mut log, checks) = load_imu(source)?;
            // A simulated log of a unit whose calibration run is simulated too has that
            // unit's deterministic errors (the calibration then removes them).
            if let (ImuSource::Simulated(_), Some(run)) = (source, u.simulated_calibration()) {
                run.accel.distort(Sensor::Accel, &mut log);
                run.gyro.distort(Sensor::Gyro, &mut log);
            }
            if u.calibrates(role == Role::Static) {
                let result: CalibrationResult = ctx
                    .maybe(&format!("calibrate/{}", u.id))?
                    .expect("a unit with a calibration has a calibrate stage");
                log = calibrate_stage::apply(&result, &log).map_err(|e| RunError::Calibration {
                    unit: u.id.clone(),
                    source: e.into(),
                })?;
            }
            Ok((log, checks))
        })
}

/// `ingest/<unit>/<role>`: read and check one source; the result is its summary.
pub(super) fn ingest(ctx: &Ctx<'_>, u: &UnitSpec, role: Role) -> Result<Outputs, RunError> {
    match role {
        Role::Static | Role::Dynamic => {
            let loaded = imu_log(ctx, u, role)?;
            let (log, checks) = &*loaded;
            let source = imu_source(u, role);
            let (origin, channels) = match source {
                ImuSource::File {
                    spec,
                    gyro_unit,
                    accel_unit,
                } => (
                    spec.path.display().to_string(),
                    channel_stats(log, gyro_unit.as_ref(), accel_unit.as_ref()),
                ),
                ImuSource::Simulated(spec) => (
                    format!("simulated (seed {})", spec.seed),
                    channel_stats(log, None, None),
                ),
            };
            let calibrated = u.calibrates(role == Role::Static);
            Ok(Outputs::new(&ImuSourceSummary {
                role: role.name().to_owned(),
                origin,
                samples: log.len(),
                rate_hz: 1.0 / log.dt_s,
                duration_s: log.duration_s(),
                checks: checks.clone(),
                channels,
                calibrated,
                characterisation_text: None,
            }))
        }
        Role::Gnss | Role::Reference => {
            let spec = match role {
                Role::Gnss => u.gnss.as_ref(),
                _ => u.reference.as_ref(),
            }
            .expect("planned for declared sources");
            let (_, report) = read_positions(spec)?;
            Ok(Outputs::new(&report))
        }
    }
}

/// `characterise/<unit>`: ACF, AV, WV and the contamination test of the static log.
pub(super) fn characterise(ctx: &Ctx<'_>, u: &UnitSpec) -> Result<Outputs, RunError> {
    let loaded = imu_log(ctx, u, Role::Static)?;
    let log = &loaded.0;
    let results = analyse(log, &ctx.p.analysis)?;
    let mut out = Outputs::new(&results).with_text(characterisation::text(&results));
    out.json_file(format!("{}/characterisation.json", u.id), &results);
    for (name, table) in characterisation::tables(&results) {
        out.file(format!("{}/{name}", u.id), table.to_text().into_bytes());
    }
    if let Some(yaml) = kalibr_yaml(&results, 1.0 / log.dt_s) {
        out.file(format!("{}/kalibr_imu.yaml", u.id), yaml.into_bytes());
    }
    Ok(out)
}

/// The GMWM's input of unit `u`: the wavelet variance per axis of its characterised static
/// log, or of a given table, and the sampling interval [s].
pub(super) fn gmwm_input(ctx: &Ctx<'_>, u: &UnitSpec) -> Result<(Vec<AxisInput>, f64), RunError> {
    if let Some(results) = ctx.maybe::<Vec<ChannelResult>>(&format!("characterise/{}", u.id))? {
        return Ok(axis_inputs(&results));
    }
    let spec = u.wv.as_ref().expect("planned for units with a WV input");
    let axes = read_wv(spec)?
        .into_iter()
        .map(|(channel, wv)| AxisInput { channel, wv })
        .collect();
    Ok((axes, spec.dt_s))
}

fn models<'a>(ctx: &Ctx<'a>) -> &'a ModelsSpec {
    ctx.p
        .models
        .as_ref()
        .expect("planned for pipelines with [models]")
}

/// `select/<unit>`: the GMWM over the model set and the WIC ranking.
pub(super) fn select(ctx: &Ctx<'_>, u: &UnitSpec) -> Result<Outputs, RunError> {
    let models = models(ctx);
    let (axes, dt_s) = gmwm_input(ctx, u)?;
    let chosen = rank(&axes, dt_s, models).map_err(|source| RunError::Selection {
        unit: u.id.clone(),
        source,
    })?;
    let mut text = String::new();
    if let Some(spec) = &u.wv {
        text = format!(
            "  wavelet variance given: {} ({} axes, {} samples at {:.3} Hz)\n",
            spec.path.display(),
            axes.len(),
            spec.samples,
            1.0 / spec.dt_s
        );
    }
    text.push_str(&selection::text(&chosen, &models.set.name));
    let mut out = Outputs::new(&chosen).with_text(text);
    out.json_file(format!("{}/selection.json", u.id), &chosen);
    for (name, table) in selection::tables(&chosen) {
        out.file(format!("{}/{name}", u.id), table.to_text().into_bytes());
    }
    Ok(out)
}

/// `evaluate/<unit>`: the models at given parameters against the unit's wavelet variance.
pub(super) fn evaluate(ctx: &Ctx<'_>, u: &UnitSpec) -> Result<Outputs, RunError> {
    let (axes, dt_s) = gmwm_input(ctx, u)?;
    let given =
        evaluate_given(&axes, dt_s, models(ctx)).map_err(|source| RunError::Evaluation {
            unit: u.id.clone(),
            source,
        })?;
    let mut out = Outputs::new(&given).with_text(evaluation::text(&given));
    out.json_file(format!("{}/evaluation.json", u.id), &given);
    for (name, table) in evaluation::tables(&given, &axes, dt_s) {
        out.file(format!("{}/{name}", u.id), table.to_text().into_bytes());
    }
    Ok(out)
}
