//! The model-selection stage `select/<unit>`: the GMWM of every model of the set on every
//! axis of a unit (the wavelet variance the contamination test chose, or a given WV table),
//! ranked by the WIC per axis, and one model structure per sensor type — the structure the
//! extended filter is built from. Writes `<unit>/selection.json`, `ranking.csv`,
//! `selected_model.csv` and `implied_wv.csv`.

mod tables;

use serde::{Deserialize, Serialize};
use serde_json::{Value, json};

use super::characterise::{ChannelResult, WvUsed};
use super::{Ctx, Planner, Scope, StageError, StageId};
use crate::config::pipeline::{ModelsSpec, UnitSpec};
use crate::engine::{Outputs, Resources};
use crate::imu_log::{ChannelId, Sensor};
use crate::io::wv_table::read_wv;
use crate::stochastic::gmwm::GmwmFit;
use crate::stochastic::selection::{
    AxisInput, Ranking, SelectionError, SensorSelection, rank_axes, select_per_sensor,
};
pub(crate) use tables::{choice_text, tables, text};

/// The kind's name in stage ids.
pub(super) const NAME: &str = "select";

/// Version of this stage's algorithm; bump when its outputs would change.
pub(super) const VERSION: u32 = 1;

/// What a cluster job of this kind asks for by default: one core, as `characterise` (paper-44
/// on six axes in 6–9 s on two cores here; axes × models run in parallel inside the stage
/// when it is given more).
pub(super) const RESOURCES: Resources = Resources {
    cpus: 1,
    memory_mib: 2048,
    time_min: 60,
};

/// Why the selection could not run.
#[derive(Debug, thiserror::Error)]
#[error("model selection: {0}")]
pub struct SelectError(#[from] pub SelectionError);

/// The rankings of a unit and the structure chosen per sensor type.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ModelSelection {
    /// Sampling interval of the static log [s].
    pub dt_s: f64,
    /// One ranking per axis, in channel order.
    pub rankings: Vec<Ranking>,
    /// One model structure per sensor type (gyro, accel).
    pub per_sensor: Vec<SensorSelection>,
}

impl ModelSelection {
    /// The fit, on `channel`, of the structure chosen for its sensor type.
    pub fn sensor_fit(&self, channel: ChannelId) -> Option<&GmwmFit> {
        let choice = self
            .per_sensor
            .iter()
            .find(|s| s.sensor == channel.sensor)?;
        self.rankings
            .iter()
            .find(|r| r.channel == Some(channel))?
            .fit(choice.index)
    }

    /// The structure chosen for `sensor`.
    pub fn sensor_choice(&self, sensor: Sensor) -> Option<&SensorSelection> {
        self.per_sensor.iter().find(|s| s.sensor == sensor)
    }
}

/// The wavelet variance each characterised channel hands to the GMWM (the one the
/// contamination test chose), with the sampling interval [s] of the log.
pub(crate) fn axis_inputs(results: &[ChannelResult]) -> (Vec<AxisInput>, f64) {
    let axes = results
        .iter()
        .filter_map(|r| {
            let w = r.wavelet.as_ref()?;
            Some(AxisInput {
                channel: r.channel,
                wv: match w.used {
                    WvUsed::Classical => w.classical.clone(),
                    WvUsed::Robust => w.robust.clone(),
                },
            })
        })
        .collect();
    (axes, results.first().map_or(f64::NAN, |r| r.dt_s))
}

/// What the GMWM of unit `u` reads: its characterisation, or a given WV table (`None`: the
/// unit has neither). The parameters name the table, which the key also hashes.
pub(super) fn gmwm_reads(u: &UnitSpec) -> Option<(Vec<StageId>, Vec<std::path::PathBuf>, Value)> {
    match (&u.static_log, &u.wv) {
        (Some(_), _) => Some((
            vec![StageId::Characterise { unit: u.id.clone() }],
            Vec::new(),
            Value::Null,
        )),
        (None, Some(spec)) => Some((Vec::new(), vec![spec.path.clone()], json!(spec))),
        (None, None) => None,
    }
}

/// Plan `select/<unit>` for a unit with a GMWM input, when the pipeline has `[models]`.
pub(super) fn plan(b: &mut Planner<'_>, scope: Scope<'_>) {
    let (Scope::Unit(u), Some(models)) = (scope, &b.p.models) else {
        return;
    };
    let Some((reads, files, wv)) = gmwm_reads(u) else {
        return;
    };
    let params = json!({ "set": models.set, "options": models.options, "wv": wv });
    b.push(
        StageId::Select { unit: u.id.clone() },
        (NAME, VERSION),
        &reads,
        params,
        files,
    );
}

/// `select/<unit>`: the GMWM over the model set and the WIC ranking.
pub(super) fn run(ctx: &Ctx<'_>, unit: &str) -> Result<Outputs, StageError> {
    let models = ctx.p.models.as_ref().expect("planned with [models]");
    let u = ctx.p.unit(unit);
    let (axes, dt_s) = gmwm_input(ctx, u)?;
    let chosen = select(&axes, dt_s, models)
        .map_err(|e| StageError::analysis(format_args!("unit `{unit}`"), e))?;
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
    text.push_str(&tables::text(&chosen, &models.set.name));
    let mut out = Outputs::new(&chosen).with_text(text);
    out.json_file(format!("{unit}/selection.json"), &chosen);
    for (name, table) in tables::tables(&chosen) {
        out.file(format!("{unit}/{name}"), table.to_text().into_bytes());
    }
    Ok(out)
}

/// The GMWM's input of unit `u`: the wavelet variance per axis of its characterised static
/// log, or of a given table, and the sampling interval [s].
pub(super) fn gmwm_input(ctx: &Ctx<'_>, u: &UnitSpec) -> Result<(Vec<AxisInput>, f64), StageError> {
    if let Some(results) = super::characterise::results(ctx, &u.id)? {
        return Ok(axis_inputs(&results));
    }
    let spec = u.wv.as_ref().expect("planned for units with a WV input");
    let axes = read_wv(spec)?
        .into_iter()
        .map(|(channel, wv)| AxisInput { channel, wv })
        .collect();
    Ok((axes, spec.dt_s))
}

/// The selection of unit `unit`, if the plan has one.
pub(crate) fn selection(ctx: &Ctx<'_>, unit: &str) -> Result<Option<ModelSelection>, StageError> {
    Ok(ctx.maybe(&StageId::Select {
        unit: unit.to_owned(),
    })?)
}

/// Rank the model set on every axis given (sampling interval `dt_s` [s]).
pub fn select(
    axes: &[AxisInput],
    dt_s: f64,
    spec: &ModelsSpec,
) -> Result<ModelSelection, SelectError> {
    let rankings = rank_axes(&spec.set, axes, &spec.options)?;
    let per_sensor = select_per_sensor(&rankings, spec.options.rule);
    Ok(ModelSelection {
        dt_s,
        rankings,
        per_sensor,
    })
}
