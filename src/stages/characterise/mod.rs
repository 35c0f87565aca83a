//! The characterisation stage `characterise/<unit>`: every channel of the unit's static log
//! through the ACF / Gauss–Markov fit, the Allan variance with its noise-term readings, the
//! classical and robust Haar wavelet variance and the contamination test — channels in
//! parallel. Writes `<unit>/characterisation.json`, `allan.csv`, `wavelet.csv`, `acf.csv`,
//! `gauss_markov.csv`, `noise_terms.csv` and `kalibr_imu.yaml`.

mod kalibr;
mod tables;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use serde_json::json;

use super::{Ctx, Planner, Role, Scope, StageError, StageId};
use crate::engine::{Outputs, Resources};

use crate::config::pipeline::{AnalysisSpec, Compat, LevelChoice, WvChoice};
use crate::imu_log::{ChannelId, ImuLog};
use crate::stochastic::acf::{GmFit, acf_and_gauss_markov_fit};
use crate::stochastic::allan::{
    AllanOptions, AllanVariance, AvlrFit, AvlrOptions, CiMethod, NoiseId, NoiseReading, NoiseTerm,
    Normalisation, ReadingOptions, allan_variance, fit_avlr, read_noise_terms,
};
use crate::stochastic::contamination::{ContaminationVerdict, verdict};
use crate::stochastic::wavelet::{
    LevelConvention, Tuning, WaveletVariance, classical_and_robust_wv, max_levels,
};

/// The kind's name in stage ids.
pub(super) const NAME: &str = "characterise";

/// Version of this stage's algorithm; bump when its outputs would change (2: the AVLR fit
/// solves its NNLS steps with the shared Lawson–Hanson `stochastic::nnls`, which moves its
/// coefficients by ≤ 3e-13 relative; 3: the spike scan of the contamination test and the
/// refusal of non-finite statistics).
pub(super) const VERSION: u32 = 3;

/// What a cluster job of this kind asks for by default: one core (1.8 s for a 1e6-sample
/// six-axis log on two cores here). Through a cluster the parallelism is across units: with
/// one core per job a 2-core node runs two units' stages at once and overlaps their serial
/// parts (the 16-unit benchmark: 1.30 × the local run with one core, 1.57 × with two;
/// docs/cluster.md). A pipeline of one large unit can ask for more in `[executor.slurm]`.
pub(super) const RESOURCES: Resources = Resources {
    cpus: 1,
    memory_mib: 4096,
    time_min: 30,
};

/// Most ACF points kept for plots and artefacts (all short lags, then log-spaced).
const ACF_POINTS: usize = 400;

/// Why an analysis could not run on a channel.
#[derive(Debug, thiserror::Error)]
#[error("analysis of {channel}: {message}")]
pub struct ChannelError {
    pub channel: String,
    pub message: String,
}

/// The autocorrelation and its first-order Gauss–Markov fit.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct AcfResult {
    pub fit: GmFit,
    /// Half-width of the white-noise band ±z/√N [-].
    pub band: f64,
    /// Lags [s] and autocorrelation ρ̂ [-] at a plotting subset of the lags computed.
    pub lag_s: Vec<f64>,
    pub rho: Vec<f64>,
}

/// The Allan variance and what is read from it.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct AllanResult {
    pub av: AllanVariance,
    /// Slope readings (like the paper's Table 3).
    pub reading: NoiseReading,
    /// Least-squares fit of all five terms over every τ (avar's AVLR, EDF-weighted).
    pub avlr: Option<AvlrFit>,
}

/// Which wavelet variance later stages (the GMWM) use for this channel.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum WvUsed {
    Classical,
    Robust,
}

/// Classical and robust wavelet variance and the contamination verdict.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct WaveletResult {
    pub classical: WaveletVariance,
    pub robust: WaveletVariance,
    pub contamination: ContaminationVerdict,
    pub used: WvUsed,
}

/// Everything the stage found on one channel.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ChannelResult {
    pub channel: ChannelId,
    pub samples: usize,
    /// Sampling interval [s].
    pub dt_s: f64,
    pub acf: Option<AcfResult>,
    pub allan: Option<AllanResult>,
    pub wavelet: Option<WaveletResult>,
}

/// Plan `characterise/<unit>` for a unit with a static log.
pub(super) fn plan(b: &mut Planner<'_>, scope: Scope<'_>) {
    let Scope::Unit(u) = scope else { return };
    if u.static_log.is_none() {
        return;
    }
    b.push(
        StageId::Characterise { unit: u.id.clone() },
        (NAME, VERSION),
        &[super::ingest_id(&u.id, Role::Static)],
        json!({ "analysis": b.p.analysis }),
        Vec::new(),
    );
}

/// `characterise/<unit>`: ACF, AV, WV and the contamination test of the static log.
pub(super) fn run(ctx: &Ctx<'_>, unit: &str) -> Result<Outputs, StageError> {
    let log = super::ingest::imu_log(ctx, unit, Role::Static)?;
    let results =
        characterise(&log, &ctx.p.analysis).map_err(|e| StageError::Analysis(e.to_string()))?;
    let mut out = Outputs::new(&results).with_text(tables::text(&results));
    out.json_file(format!("{unit}/characterisation.json"), &results);
    for (name, table) in tables::tables(&results) {
        out.file(format!("{unit}/{name}"), table.to_text().into_bytes());
    }
    if let Some(yaml) = kalibr::imu_yaml(&results, 1.0 / log.dt_s) {
        out.file(format!("{unit}/kalibr_imu.yaml"), yaml.into_bytes());
    }
    Ok(out)
}

/// The characterisation of unit `unit` (planned for units with a static log).
pub(crate) fn results(ctx: &Ctx<'_>, unit: &str) -> Result<Option<Vec<ChannelResult>>, StageError> {
    Ok(ctx.maybe(&StageId::Characterise {
        unit: unit.to_owned(),
    })?)
}

/// Characterise every channel of a static log.
pub fn characterise(log: &ImuLog, spec: &AnalysisSpec) -> Result<Vec<ChannelResult>, ChannelError> {
    log.channels
        .par_iter()
        .map(|c| characterise_channel(c.id, &c.values, log.dt_s, spec))
        .collect()
}

fn characterise_channel(
    id: ChannelId,
    x: &[f64],
    dt: f64,
    spec: &AnalysisSpec,
) -> Result<ChannelResult, ChannelError> {
    let fail = |message: String| ChannelError {
        channel: id.to_string(),
        message,
    };
    let acf = match &spec.acf {
        Some(options) => {
            let (acf, fit) =
                acf_and_gauss_markov_fit(x, dt, options).map_err(|e| fail(e.to_string()))?;
            let keep = plot_lags(acf.autocorrelation.len());
            Some(AcfResult {
                fit,
                band: acf.band,
                lag_s: keep.iter().map(|&h| h as f64 * dt).collect(),
                rho: keep.iter().map(|&h| acf.autocorrelation[h]).collect(),
            })
        }
        None => None,
    };
    let allan = match &spec.allan {
        Some(clusters) => {
            let options = match spec.compat {
                Compat::None => AllanOptions {
                    clusters: clusters.clone(),
                    normalisation: Normalisation::Correct,
                    ci: CiMethod::Edf(NoiseId::Auto),
                    alpha: spec.alpha,
                },
                Compat::Simts => AllanOptions {
                    clusters: clusters.clone(),
                    ..AllanOptions::avar_compat()
                },
            };
            let av = allan_variance(x, dt, &options).map_err(|e| fail(e.to_string()))?;
            let reading = read_noise_terms(&av, &ReadingOptions::default());
            let avlr = fit_avlr(&av, &AvlrOptions::new(&NoiseTerm::ALL)).ok();
            Some(AllanResult { av, reading, avlr })
        }
        None => None,
    };
    let wavelet = match spec.wavelet {
        Some(choice) => {
            let available = max_levels(x.len(), LevelConvention::Estimation);
            let levels = match choice {
                LevelChoice::Convention(c) => max_levels(x.len(), c),
                LevelChoice::Fixed(j) if j <= available => j,
                LevelChoice::Fixed(j) => {
                    return Err(fail(format!(
                        "{j} wavelet levels asked for, but {} samples allow at most {available}",
                        x.len()
                    )));
                }
            };
            let tuning = match spec.compat {
                Compat::None => Tuning::Correct,
                Compat::Simts => Tuning::Simts,
            };
            let (classical, robust) = classical_and_robust_wv(
                x,
                levels,
                spec.alpha,
                spec.contamination.efficiency,
                tuning,
            );
            let contamination =
                verdict(x, dt, &classical, &robust, spec.contamination.tolerance);
            let used = match spec.contamination.wv {
                WvChoice::Classical => WvUsed::Classical,
                WvChoice::Robust => WvUsed::Robust,
                WvChoice::Auto if contamination.contaminated => WvUsed::Robust,
                WvChoice::Auto => WvUsed::Classical,
            };
            Some(WaveletResult {
                classical,
                robust,
                contamination,
                used,
            })
        }
        None => None,
    };
    let result = ChannelResult {
        channel: id,
        samples: x.len(),
        dt_s: dt,
        acf,
        allan,
        wavelet,
    };
    super::finite::check(&id.to_string(), id.sensor, x, dt, statistics(&result))
        .map_err(|message| ChannelError {
            channel: id.to_string(),
            message,
        })?;
    Ok(result)
}

/// Every statistic of a channel's result that reaches a table, named.
fn statistics(r: &ChannelResult) -> impl Iterator<Item = (String, &f64)> {
    let allan = r.allan.iter().flat_map(|a| {
        a.av.points
            .iter()
            .map(|p| (format!("Allan variance at τ = {} s", p.tau_s), &p.avar))
    });
    let wavelet = r.wavelet.iter().flat_map(|w| {
        [("classical", &w.classical), ("robust", &w.robust)]
            .into_iter()
            .flat_map(|(kind, wv)| {
                wv.levels
                    .iter()
                    .zip(&wv.variance)
                    .map(move |(j, v)| (format!("{kind} wavelet variance at level {j}"), v))
            })
    });
    let acf = r.acf.iter().flat_map(|a| {
        let fit = a.fit.estimate().into_iter().flat_map(|e| {
            [
                ("Gauss–Markov β of the ACF fit".to_owned(), &e.beta),
                ("Gauss–Markov σ² of the ACF fit".to_owned(), &e.sigma2_gm),
            ]
        });
        a.lag_s
            .iter()
            .zip(&a.rho)
            .map(|(l, rho)| (format!("autocorrelation at lag {l} s"), rho))
            .chain(fit)
    });
    allan.chain(wavelet).chain(acf)
}

/// Lags kept for plotting out of `len`: every lag up to 100, then log-spaced, always the last.
fn plot_lags(len: usize) -> Vec<usize> {
    let mut lags: Vec<usize> = (0..len.min(101)).collect();
    if len > 101 {
        let rest = ACF_POINTS - lags.len();
        let (a, b) = (100f64.ln(), ((len - 1) as f64).ln());
        for k in 1..=rest {
            let h = (a + (b - a) * k as f64 / rest as f64).exp().round() as usize;
            if h > *lags.last().expect("non-empty") {
                lags.push(h.min(len - 1));
            }
        }
    }
    lags
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plot_lags_are_increasing_and_end_at_the_last_lag() {
        let l = plot_lags(100_000);
        assert!(l.windows(2).all(|w| w[0] < w[1]));
        assert_eq!(*l.last().unwrap(), 99_999);
        assert!(l.len() <= ACF_POINTS);
        assert_eq!(plot_lags(50), (0..50).collect::<Vec<_>>());
    }
}
