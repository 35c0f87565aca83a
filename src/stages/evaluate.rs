//! The evaluation `evaluate/<unit>` of models at given parameters (`[[models.evaluate]]`: a
//! datasheet, a publication): on each axis they describe, the GMWM objective and the implied
//! wavelet variance of the given parameters, beside the GMWM fit of the same structure
//! (started from the given parameters too, so its objective is never the larger). Writes
//! `<unit>/evaluation.json`, `evaluation.csv` and `evaluation_wv.csv`.

use std::fmt::Write as _;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use serde_json::json;

use super::select::{gmwm_input, gmwm_reads};
use super::{Ctx, Planner, Scope, StageError, StageId};
use crate::engine::{Outputs, Resources};
use crate::io::artefact::{CsvTable, num};

use crate::config::pipeline::{GivenModel, ModelsSpec};
use crate::imu_log::ChannelId;
use crate::stochastic::gmwm::{self, Evaluation, GmwmError, GmwmFit, WvData};
use crate::stochastic::model::Model;
use crate::stochastic::physical_model::processes;
use crate::stochastic::process::Process;
use crate::stochastic::selection::AxisInput;

/// The kind's name in stage ids.
pub(super) const NAME: &str = "evaluate";

/// Version of this stage's algorithm; bump when its outputs would change.
pub(super) const VERSION: u32 = 1;

/// What a cluster job of this kind asks for by default (a few GMWM fits per axis).
pub(super) const RESOURCES: Resources = Resources {
    cpus: 2,
    memory_mib: 2048,
    time_min: 30,
};

/// Why a given model could not be evaluated.
#[derive(Debug, thiserror::Error)]
#[error("model `{name}` on {channel}: {message}")]
pub struct EvaluateError {
    pub name: String,
    pub channel: ChannelId,
    pub message: String,
}

/// Plan `evaluate/<unit>` for a unit with a GMWM input when `[[models.evaluate]]` is given.
pub(super) fn plan(b: &mut Planner<'_>, scope: Scope<'_>) {
    let (Scope::Unit(u), Some(models)) = (scope, &b.p.models) else {
        return;
    };
    if models.evaluate.is_empty() {
        return;
    }
    let Some((reads, files, wv)) = gmwm_reads(u) else {
        return;
    };
    let params = json!({ "set": models.set, "options": models.options, "wv": wv,
                         "evaluate": models.evaluate });
    b.push(
        StageId::Evaluate { unit: u.id.clone() },
        (NAME, VERSION),
        &reads,
        params,
        files,
    );
}

/// `evaluate/<unit>`: the models at given parameters against the unit's wavelet variance.
pub(super) fn run(ctx: &Ctx<'_>, unit: &str) -> Result<Outputs, StageError> {
    let models = ctx.p.models.as_ref().expect("planned with [models]");
    let (axes, dt_s) = gmwm_input(ctx, ctx.p.unit(unit))?;
    let given = evaluate_given(&axes, dt_s, models)
        .map_err(|e| StageError::analysis(format_args!("unit `{unit}`"), e))?;
    let mut out = Outputs::new(&given).with_text(text(&given));
    out.json_file(format!("{unit}/evaluation.json"), &given);
    for (name, table) in tables(&given, &axes, dt_s) {
        out.file(format!("{unit}/{name}"), table.to_text().into_bytes());
    }
    Ok(out)
}

/// A given model on one axis.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct GivenEvaluation {
    /// The name in the pipeline.
    pub name: String,
    pub channel: ChannelId,
    /// The structure of the given terms.
    pub model: Model,
    /// The given terms as per-sample processes at the log's rate.
    pub processes: Vec<Process>,
    /// Objective and implied WV at the given parameters.
    pub given: Evaluation,
    /// The GMWM fit of the same structure on the same wavelet variance.
    pub fitted: GmwmFit,
}

/// Evaluate every given model on the axes it describes that have a wavelet variance
/// (sampling interval `dt_s` [s]); axes in parallel.
///
/// # Errors
/// [`EvaluateError`] when a structure cannot be fitted from the levels available.
fn evaluate_given(
    axes: &[AxisInput],
    dt_s: f64,
    spec: &ModelsSpec,
) -> Result<Vec<GivenEvaluation>, EvaluateError> {
    let jobs: Vec<(&GivenModel, ChannelId, &Vec<_>, &AxisInput)> = spec
        .evaluate
        .iter()
        .flat_map(|g| {
            g.axes.iter().filter_map(move |(channel, terms)| {
                let axis = axes.iter().find(|a| a.channel == *channel)?;
                Some((g, *channel, terms, axis))
            })
        })
        .collect();
    jobs.par_iter()
        .map(|(g, channel, terms, axis)| {
            let fail = |e: GmwmError| EvaluateError {
                name: g.name.clone(),
                channel: *channel,
                message: e.to_string(),
            };
            let processes = processes(terms, dt_s);
            let kinds: Vec<_> = processes.iter().map(Process::kind).collect();
            let model = Model::from_kinds(&kinds).map_err(|e| fail(e.into()))?;
            let given = gmwm::evaluate(&processes, std::slice::from_ref(&axis.wv)).map_err(fail)?;
            let data = WvData::new(&axis.wv).map_err(fail)?;
            let fitted = gmwm::fit_data(
                &model,
                &data,
                &spec.options.fit,
                std::slice::from_ref(&processes),
            )
            .map_err(fail)?;
            Ok(GivenEvaluation {
                name: g.name.clone(),
                channel: *channel,
                model,
                processes,
                given,
                fitted,
            })
        })
        .collect()
}

/// The artefact tables: (file name, table).
fn tables(
    evaluations: &[GivenEvaluation],
    axes: &[AxisInput],
    dt_s: f64,
) -> Vec<(&'static str, CsvTable)> {
    let mut summary = CsvTable::new(&[
        "name",
        "channel",
        "model",
        "objective_given",
        "objective_fitted",
        "objective_ratio",
    ]);
    let mut wv = CsvTable::new(&[
        "name",
        "channel",
        "scale_samples",
        "scale_s",
        "empirical",
        "implied_given",
        "implied_fitted",
        "unit",
    ]);
    for e in evaluations {
        let ch = e.channel.to_string();
        summary.push(vec![
            e.name.clone(),
            ch.clone(),
            e.model.to_string(),
            num(e.given.objective),
            num(e.fitted.objective),
            num(e.given.objective / e.fitted.objective),
        ]);
        let Some(axis) = axes.iter().find(|a| a.channel == e.channel) else {
            continue;
        };
        let unit = format!("({})^2", e.channel.sensor.si_unit());
        for (k, tau) in e.given.implied.scales.iter().enumerate() {
            let empirical = axis
                .wv
                .scales
                .iter()
                .position(|s| s == tau)
                .map_or(f64::NAN, |j| axis.wv.variance[j]);
            wv.push(vec![
                e.name.clone(),
                ch.clone(),
                num(*tau),
                num(tau * dt_s),
                num(empirical),
                num(e.given.implied.total[k]),
                num(e.fitted.implied.total[k]),
                unit.clone(),
            ]);
        }
    }
    vec![("evaluation.csv", summary), ("evaluation_wv.csv", wv)]
}

/// The text summary: one line per model and axis.
fn text(evaluations: &[GivenEvaluation]) -> String {
    let mut t = String::new();
    let _ = writeln!(t, "    models at given parameters (GMWM objective [-]):");
    for e in evaluations {
        let _ = writeln!(
            t,
            "      {:<12} {:<8} {:<12} given {:.4e}, fitted {:.4e} ({:.3}×)",
            e.name,
            e.channel.to_string(),
            e.model.to_string(),
            e.given.objective,
            e.fitted.objective,
            e.given.objective / e.fitted.objective
        );
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::pipeline::GivenModel;
    use crate::imu_log::{Axis, Sensor};
    use crate::stochastic::model::ModelSet;
    use crate::stochastic::physical_model::PhysicalTerm;
    use crate::stochastic::selection::SelectionOptions;
    use crate::test_data::synthetic_wv;

    fn spec(terms: Vec<PhysicalTerm>) -> ModelsSpec {
        ModelsSpec {
            set: ModelSet::from_strings(&["GM+WN"]).unwrap(),
            options: SelectionOptions::default(),
            joint: Vec::new(),
            evaluate: vec![GivenModel {
                name: "sheet".into(),
                axes: vec![(
                    ChannelId {
                        sensor: Sensor::Gyro,
                        axis: Axis::X,
                    },
                    terms,
                )],
            }],
        }
    }

    #[test]
    fn true_parameters_reach_zero_and_wrong_ones_lose_to_the_fit() {
        let dt = 0.01;
        let truth = [
            PhysicalTerm::WhiteNoise { density: 1e-3 },
            PhysicalTerm::GaussMarkov {
                beta_per_s: 0.05,
                sigma: 2e-4,
            },
        ];
        let channel = ChannelId {
            sensor: Sensor::Gyro,
            axis: Axis::X,
        };
        // A noise-free WV implied by the truth: the objective at the truth is zero.
        let axes = [AxisInput {
            channel,
            wv: synthetic_wv(&processes(&truth, dt), 1 << 20, 16),
        }];
        let exact = evaluate_given(&axes, dt, &spec(truth.to_vec())).unwrap();
        assert_eq!(exact.len(), 1);
        assert_eq!(exact[0].model.to_string(), "GM+WN");
        assert!(
            exact[0].given.objective < 1e-20,
            "{}",
            exact[0].given.objective
        );
        assert!(exact[0].fitted.objective <= 1e-12);
        // A datasheet twice too noisy is worse than the fit of its own structure, and its
        // implied WV is 4× the truth at level 1 where white noise dominates.
        let noisy = [PhysicalTerm::WhiteNoise { density: 2e-3 }, truth[1]];
        let e = &evaluate_given(&axes, dt, &spec(noisy.to_vec())).unwrap()[0];
        assert!(e.given.objective > 1e3 * e.fitted.objective.max(1e-12));
        let ratio = e.given.implied.total[0] / axes[0].wv.variance[0];
        assert!((3.5..4.0).contains(&ratio), "{ratio}");
        // Axes the model does not describe are skipped.
        let other = [AxisInput {
            channel: ChannelId {
                sensor: Sensor::Accel,
                axis: Axis::Y,
            },
            wv: axes[0].wv.clone(),
        }];
        assert!(
            evaluate_given(&other, dt, &spec(noisy.to_vec()))
                .unwrap()
                .is_empty()
        );
    }
}
