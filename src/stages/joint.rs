//! The joint fit `joint` of `[models] joint = ["imu1", …]`: the multi-signal GMWM (per axis
//! one parameter set fitted to the stacked wavelet variances of the listed units, with
//! block-diagonal weights), ranked over the model set and chosen per sensor type. Writes
//! `across-units/joint_selection.json` and `joint_{ranking,selected_model,implied_wv}.csv`.

use rayon::prelude::*;
use serde_json::{Map, Value, json};

use super::select::{ModelSelection, SelectError, gmwm_input, gmwm_reads};
use super::{Ctx, Planner, Scope, StageError, StageId};
use crate::config::pipeline::ModelsSpec;
use crate::engine::{Outputs, Resources};
use crate::imu_log::ChannelId;
use crate::stochastic::selection::{AxisInput, SelectionError, rank_replicates, select_per_sensor};
use crate::stochastic::wavelet::WaveletVariance;

/// The kind's name in stage ids.
pub(super) const NAME: &str = "joint";

/// Version of this stage's algorithm; bump when its outputs would change.
pub(super) const VERSION: u32 = 1;

/// What a cluster job of this kind asks for by default (the stacked fits of several units).
pub(super) const RESOURCES: Resources = Resources {
    cpus: 2,
    memory_mib: 4096,
    time_min: 120,
};

/// The folder of the stages across units.
pub(super) const DIR: &str = "across-units";

/// The units of `[models] joint` that have a GMWM input, in their order.
pub(super) fn joint_units(p: &crate::config::Pipeline) -> Vec<&str> {
    let Some(models) = &p.models else {
        return Vec::new();
    };
    models
        .joint
        .iter()
        .filter(|id| gmwm_reads(p.unit(id)).is_some())
        .map(String::as_str)
        .collect()
}

/// Plan `joint` when at least two units of `[models] joint` have a GMWM input: it reads what
/// their selections read.
pub(super) fn plan(b: &mut Planner<'_>, scope: Scope<'_>) {
    let (Scope::Pipeline, Some(models)) = (scope, &b.p.models) else {
        return;
    };
    let units = joint_units(b.p);
    if units.len() < 2 {
        return;
    }
    let mut reads = Vec::new();
    let mut files = Vec::new();
    let mut wv = Map::new();
    for unit in &units {
        let (r, f, w) = gmwm_reads(b.p.unit(unit)).expect("filtered above");
        reads.extend(r);
        files.extend(f);
        if !w.is_null() {
            wv.insert(format!("select/{unit}"), w);
        }
    }
    let params = json!({ "set": models.set, "options": models.options,
                         "joint": models.joint, "wv": Value::Object(wv) });
    b.push(StageId::Joint {}, (NAME, VERSION), &reads, params, files);
}

/// `joint`: one parameter set per axis fitted to the stacked wavelet variances of the
/// listed units (those with a GMWM input).
pub(super) fn run(ctx: &Ctx<'_>) -> Result<Outputs, StageError> {
    let models = ctx.p.models.as_ref().expect("planned with [models]");
    let mut inputs = Vec::new();
    for unit in joint_units(ctx.p) {
        inputs.push((unit, gmwm_input(ctx, ctx.p.unit(unit))?));
    }
    let replicates: Vec<Replicate<'_>> = inputs
        .iter()
        .map(|(unit, (axes, dt_s))| Replicate {
            unit,
            axes,
            dt_s: *dt_s,
        })
        .collect();
    let joint =
        select_joint(&replicates, models).map_err(|e| StageError::Analysis(e.to_string()))?;
    let text = super::select::text(&joint, &models.set.name);
    let mut out = Outputs::new(&joint).with_text(text);
    out.json_file(format!("{DIR}/joint_selection.json"), &joint);
    for (name, table) in super::select::tables(&joint) {
        out.file(format!("{DIR}/joint_{name}"), table.to_text().into_bytes());
    }
    Ok(out)
}

/// One unit's axes for a joint fit: its id, its axes and their sampling interval [s].
pub(crate) struct Replicate<'a> {
    pub unit: &'a str,
    pub axes: &'a [AxisInput],
    pub dt_s: f64,
}

/// Why units cannot be fitted jointly.
#[derive(Debug, thiserror::Error)]
pub enum JointError {
    #[error(
        "joint fit: unit `{unit}` is sampled every {dt_s} s, unit `{first}` every {first_dt_s} s; replicates must share one rate"
    )]
    Rate {
        unit: String,
        dt_s: f64,
        first: String,
        first_dt_s: f64,
    },
    #[error("joint fit: unit `{unit}` has no wavelet variance for {channel}")]
    MissingAxis { unit: String, channel: ChannelId },
    #[error(transparent)]
    Select(#[from] SelectError),
}

/// The model set fitted jointly to several units of one sensor type (the multi-signal GMWM:
/// per axis one parameter set for the stacked wavelet variances of all units), ranked per axis
/// and chosen per sensor type. The axes are those of the first unit.
pub(crate) fn select_joint(
    replicates: &[Replicate<'_>],
    spec: &ModelsSpec,
) -> Result<ModelSelection, JointError> {
    let first = &replicates[0];
    for r in replicates {
        if (r.dt_s - first.dt_s).abs() > 1e-9 * first.dt_s {
            return Err(JointError::Rate {
                unit: r.unit.to_owned(),
                dt_s: r.dt_s,
                first: first.unit.to_owned(),
                first_dt_s: first.dt_s,
            });
        }
    }
    let per_axis: Vec<(ChannelId, Vec<WaveletVariance>)> = first
        .axes
        .iter()
        .map(|a| {
            let wvs = replicates
                .iter()
                .map(|r| {
                    r.axes
                        .iter()
                        .find(|b| b.channel == a.channel)
                        .map(|b| b.wv.clone())
                        .ok_or_else(|| JointError::MissingAxis {
                            unit: r.unit.to_owned(),
                            channel: a.channel,
                        })
                })
                .collect::<Result<_, _>>()?;
            Ok((a.channel, wvs))
        })
        .collect::<Result<_, JointError>>()?;
    let rankings = per_axis
        .par_iter()
        .map(|(channel, wvs)| {
            let mut ranking = rank_replicates(&spec.set, wvs, &spec.options)?;
            ranking.channel = Some(*channel);
            Ok(ranking)
        })
        .collect::<Result<Vec<_>, SelectionError>>()
        .map_err(SelectError::from)?;
    let per_sensor = select_per_sensor(&rankings, spec.options.rule);
    Ok(ModelSelection {
        dt_s: first.dt_s,
        rankings,
        per_sensor,
    })
}

#[cfg(test)]
mod tests {
    use super::super::select::select;
    use super::*;
    use crate::imu_log::{Axis, Sensor};
    use crate::stochastic::model::ModelSet;
    use crate::stochastic::process::Process;
    use crate::stochastic::selection::SelectionOptions;
    use crate::test_data::synthetic_wv;

    fn axes() -> Vec<AxisInput> {
        let truth = [
            Process::WhiteNoise { sigma2: 1e-4 },
            Process::gauss_markov(0.02, 4e-6, 0.01),
        ];
        [Axis::X, Axis::Y]
            .into_iter()
            .map(|axis| AxisInput {
                channel: ChannelId {
                    sensor: Sensor::Gyro,
                    axis,
                },
                wv: synthetic_wv(&truth, 1 << 18, 14),
            })
            .collect()
    }

    fn spec() -> ModelsSpec {
        ModelsSpec {
            set: ModelSet::from_strings(&["WN", "GM+WN", "2GM+WN"]).unwrap(),
            options: SelectionOptions::default(),
            joint: Vec::new(),
            evaluate: Vec::new(),
        }
    }

    #[test]
    fn identical_replicates_fit_like_one_with_twice_the_objective() {
        let a = axes();
        let single = select(&a, 0.01, &spec()).unwrap();
        let joint = select_joint(
            &[
                Replicate {
                    unit: "a",
                    axes: &a,
                    dt_s: 0.01,
                },
                Replicate {
                    unit: "b",
                    axes: &a,
                    dt_s: 0.01,
                },
            ],
            &spec(),
        )
        .unwrap();
        assert_eq!(joint.rankings.len(), 2);
        for (s, j) in single.rankings.iter().zip(&joint.rankings) {
            assert_eq!(s.channel, j.channel);
            // Stacking the same data twice doubles the objective at every θ: the same minimiser.
            let (fs, fj) = (s.fit(2).unwrap(), j.fit(2).unwrap());
            assert!((fj.objective - 2.0 * fs.objective).abs() <= 1e-9 * fs.objective.max(1e-12));
            for (ps, pj) in fs.physical(0.01).iter().zip(fj.physical(0.01)) {
                let rel = (ps.param.value_si - pj.param.value_si).abs() / ps.param.value_si.abs();
                assert!(rel < 1e-4, "{ps:?} vs {pj:?}");
            }
        }
        // The noise-free data are GM+WN: every axis and the sensor choose index 2.
        assert!(joint.per_sensor.iter().all(|c| c.index == 2));
    }

    #[test]
    fn replicates_at_other_rates_or_without_an_axis_are_refused() {
        let a = axes();
        let rep = |unit, axes, dt_s| Replicate { unit, axes, dt_s };
        let e = select_joint(&[rep("a", &a, 0.01), rep("b", &a, 0.005)], &spec()).unwrap_err();
        assert!(matches!(e, JointError::Rate { .. }), "{e}");
        assert!(
            e.to_string().contains("unit `b` is sampled every 0.005 s"),
            "{e}"
        );
        let e = select_joint(&[rep("a", &a, 0.01), rep("b", &a[..1], 0.01)], &spec()).unwrap_err();
        assert!(
            e.to_string()
                .contains("unit `b` has no wavelet variance for gyro_y"),
            "{e}"
        );
    }
}
