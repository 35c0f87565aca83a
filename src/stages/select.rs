//! The model-selection stage: the GMWM of every model of the set on every axis of a unit (the
//! wavelet variance the contamination test chose), ranked by the WIC per axis, and one model
//! structure per sensor type — the structure the extended filter is built from.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::config::pipeline::ModelsSpec;
use crate::imu_log::{ChannelId, Sensor};
use crate::stages::characterise::{ChannelResult, WvUsed};
use crate::stochastic::gmwm::GmwmFit;
use crate::stochastic::selection::{
    AxisInput, Ranking, SelectionError, SensorSelection, rank_axes, rank_replicates,
    select_per_sensor,
};
use crate::stochastic::wavelet::WaveletVariance;

/// Version of this stage's algorithm; bump when its outputs would change.
pub const VERSION: u32 = 1;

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
pub fn axis_inputs(results: &[ChannelResult]) -> (Vec<AxisInput>, f64) {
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

/// One unit's axes for a joint fit: its id, its axes and their sampling interval [s].
pub struct Replicate<'a> {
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
pub fn select_joint(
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
    use super::*;
    use crate::config::pipeline::ModelsSpec;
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
