//! Model selection with the wavelet information criterion (WIC): every model of a set is
//! fitted by the GMWM to the same wavelet variance and Ω, and ranked by
//! WIC = objective + optimism, where the optimism estimates how much lower the objective is
//! on the data the model was fitted to than it would be, in expectation, on an independent
//! replicate of the data.
//!
//! **Fits.** Models are fitted in waves of increasing number of processes (in parallel within
//! a wave). Besides its own starts, a model starts from the fit of each of its sub-models
//! with one process fewer in the set, with the missing process added (a missing GM at three
//! correlation times: WV peak at the first, middle and last scale). Since the amplitudes are
//! optimal for any φ, such a start is at least as good as the sub-model, so within a ranking
//! a larger model's objective never exceeds a nested smaller one's. The set's common
//! denominator ("largest model", e.g. 5GM+WN+RW+DR for `paper-44`) is fitted too if it is not
//! in the set; it is the reference model for the covariance V of ν̂ and for the bootstrap (if
//! it has more parameters than levels, the set's model with the most parameters is used).
//!
//! **Asymptotic optimism** (default), for a model with estimate θ̂:
//! A = ∂ν/∂θᵀ, B = AᵀΩA, D = Σ_j ∂²ν_j/∂θ∂θᵀ [Ω(ν(θ̂) − ν̂)]_j, and the sensitivity of the
//! fitted WV to the data H = ∂ν(θ̂)/∂ν̂ᵀ = A (B + D)⁺ AᵀΩ (implicit differentiation of the
//! first-order conditions; pseudo-inverse after Jacobi scaling). Optimism = 2 tr(Ω H V)
//! = 2 tr(Ω Cov(ν(θ̂), ν̂)) to first order. V is the covariance of ν̂ under the largest model's
//! fit: a full parametric-bootstrap covariance (B = 50 series, [`CovarianceSource::Bootstrap`],
//! the reference's and this type's default), or its deterministic counterpart, the
//! model-based asymptotic covariance with the correlation between scales
//! ([`CovarianceSource::Analytic`], [`haar_wv_covariance`]: the bootstrap's expectation
//! without its Monte-Carlo noise, ≈ 50× cheaper on a 4 h 100 Hz log, the pipeline default);
//! [`CovarianceSource::Intervals`] uses the diagonal estimated from the intervals (fast, but
//! the eta3 intervals are conservative — on ADIS16405 data they overstate the bootstrap
//! standard deviations ≈ 1.5–2× — and it ignores the strong correlation of adjacent scales,
//! so it over-penalises). Their structure-recovery rates on simulated logs are in
//! docs/wic-selection.md (the ignored test `wic_structure_recovery` reruns the study).
//!
//! The reference (`model_score`) differs in two places, reproduced with [`Compat::Simts`]:
//! it uses B − D (its D is built with Ω(ν(θ̂) − ν̂) but enters with the sign for
//! Ω(ν̂ − ν(θ̂))), and it evaluates 2 tr(A dΘ Ω V) = 2 tr(H Ω V), which equals 2 tr(Ω H V) only
//! when Ω and V commute (here Ω is diagonal and V full). At a good fit D ≈ 0 and the first
//! difference vanishes.
//!
//! **Bootstrap optimism** ([`OptimismMethod::Bootstrap`], slow): H series simulated from the
//! largest model's fit (seeded, [`bootstrap_wvs`]), their WVs recomputed with the data's
//! estimator (classical WV for classical data); every model is re-estimated on each from its
//! own fit (no new starts) with each replicate's own Ω, and
//! Optimism = 2 Σ_j Ω_jj cov_h(ν̂*_j, ν_j(θ̂*)), Ω the data's. The same simulations give V.
//!
//! **Goodness of fit.** T = min_θ (ν̂ − ν(θ))ᵀ V⁻¹ (ν̂ − ν(θ)) (re-minimised from θ̂ with the
//! weight V⁻¹), compared with χ²_{J−p} (J rows, p parameters): p-value = P(χ²_{J−p} > T);
//! none when p = J. When V is a bootstrap estimate from B series, V⁻¹ is multiplied by
//! (B − J − 2)/(B − 1) (Hartlap's correction: the inverse of a sample covariance is biased
//! upwards by (B − 1)/(B − J − 2)). The reference re-minimises with V instead of V⁻¹ as
//! weight (a slip not reproduced) and offers a bootstrap p-value, not provided here.
//!
//! **Ranking and selection.** Ascending WIC, ties by number of parameters then index. Rules:
//! [`SelectionRule::SmallestWic`], or [`SelectionRule::SmallestAdequate`] — the smallest
//! model (fewest parameters, then smallest WIC) whose p-value exceeds α, as the reference's
//! course recommends; if none qualifies, the smallest WIC (flagged). **Per sensor type** (one
//! structure for all axes of a sensor, e.g. all gyros): SmallestWic minimises the sum of the
//! axes' WICs; SmallestAdequate takes the smallest model adequate on every axis (ties by the
//! sum of WICs), falling back to the smallest sum.
//!
//! **Determinism.** Models and axes run in parallel with rayon; every fit is sequential and
//! seeded, results are collected in order and summed in a fixed order, so rankings are bit
//! for bit the same for any thread count.

use std::collections::BTreeMap;

use nalgebra::{DMatrix, DVector, SymmetricEigen};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::imu_log::{ChannelId, Sensor};
use crate::stochastic::distributions::gamma_pq;
use crate::stochastic::gmwm::{
    FitOptions, GmwmError, GmwmFit, WvData, bootstrap_wvs, fit_data, gm_peaking_at, implied_rows,
    natural_jacobian, phi_at_bound, refit_from, residual_vector, sample_covariance,
    weighted_curvature,
};
use crate::stochastic::linalg::{jacobi_scaling, pseudo_inverse};
use crate::stochastic::model::{Model, ModelError, ModelSet, parameter_count};
use crate::stochastic::process::{Process, ProcessKind};
use crate::stochastic::wavelet::WaveletVariance;
use crate::stochastic::wv_covariance::haar_wv_covariance;

/// Why a ranking could not be computed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SelectionError {
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error(transparent)]
    Gmwm(#[from] GmwmError),
    /// No axes were given.
    #[error("no axes to rank")]
    NoAxes,
    /// A bootstrap with fewer than two replicates.
    #[error("a bootstrap needs at least 2 replicates, got {0}")]
    TooFewReplicates(usize),
    /// The caller's cancellation check said stop ([`rank_models_until`]).
    #[error("the ranking was cancelled")]
    Cancelled,
}

/// Where the covariance V of the wavelet variance comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum CovarianceSource {
    /// Diagonal, from the interval widths: V_jj = ((hi − lo)/(2 z_{1−α/2}))².
    Intervals,
    /// Full sample covariance of the WVs of `replicates` series simulated from the largest
    /// model's fit (seed `seed`).
    Bootstrap { replicates: usize, seed: u64 },
    /// Full model-based (asymptotic, Gaussian) covariance under the largest model's fit,
    /// with the correlation between scales and a finite-record correction
    /// ([`haar_wv_covariance`]): the bootstrap's expectation without its Monte-Carlo noise.
    Analytic,
}

/// How the optimism is estimated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum OptimismMethod {
    /// 2 tr(Ω H V) with V from `covariance`.
    Asymptotic { covariance: CovarianceSource },
    /// Parametric bootstrap from the largest model's fit with `replicates` series.
    Bootstrap { replicates: usize, seed: u64 },
}

/// Which optimism formula: the correct one or the reference's (see the module documentation).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Compat {
    Correct,
    Simts,
}

/// How the selected model is chosen from a ranking.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum SelectionRule {
    /// The smallest WIC.
    SmallestWic,
    /// The smallest model whose goodness-of-fit p-value exceeds `alpha` (e.g. 0.05).
    SmallestAdequate { alpha: f64 },
}

/// Settings of a ranking.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SelectionOptions {
    pub fit: FitOptions,
    pub optimism: OptimismMethod,
    pub rule: SelectionRule,
    pub compat: Compat,
    /// Start every model also from its fitted sub-models (see the module documentation).
    pub warm_starts: bool,
}

impl Default for SelectionOptions {
    fn default() -> Self {
        SelectionOptions {
            fit: FitOptions::default(),
            optimism: OptimismMethod::Asymptotic {
                covariance: CovarianceSource::Bootstrap {
                    replicates: 50,
                    seed: 1337,
                },
            },
            rule: SelectionRule::SmallestWic,
            compat: Compat::Correct,
            warm_starts: true,
        }
    }
}

/// One model of a ranking.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RankingRow {
    /// Index of the model in its set (Table 4's index for `paper-44`).
    pub index: usize,
    pub model: Model,
    pub parameters: usize,
    pub objective: f64,
    pub optimism: f64,
    /// objective + optimism.
    pub wic: f64,
    /// Goodness-of-fit statistic T and its degrees of freedom J − p.
    pub gof_statistic: f64,
    pub gof_dof: usize,
    /// P(χ²_{J−p} > T); `None` when J = p.
    pub p_value: Option<f64>,
    /// 1 for the smallest WIC.
    pub rank: usize,
    /// Whether the fit's optimiser converged.
    pub converged: bool,
}

/// The ranking of a model set on one axis (or on replicates fitted jointly).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Ranking {
    /// The axis, when ranked through [`rank_axes`].
    pub channel: Option<ChannelId>,
    /// The model set's name.
    pub set: String,
    /// One row per model, in the set's order.
    pub rows: Vec<RankingRow>,
    /// The fits, in the set's order.
    pub fits: Vec<GmwmFit>,
    /// Index (in the set) of the selected model.
    pub selected: usize,
    pub rule: SelectionRule,
    /// True if [`SelectionRule::SmallestAdequate`] found no adequate model and fell back to
    /// the smallest WIC.
    pub fallback: bool,
    /// The reference model of the optimism (the set's common denominator) and its fit.
    pub largest: GmwmFit,
    pub optimism: OptimismMethod,
    pub compat: Compat,
}

impl Ranking {
    /// The row of the selected model.
    pub fn selected_row(&self) -> &RankingRow {
        self.row(self.selected)
            .expect("selected model is in the set")
    }

    /// The row of the model with this index.
    pub fn row(&self, index: usize) -> Option<&RankingRow> {
        self.rows.iter().find(|r| r.index == index)
    }

    /// The fit of the model with this index.
    pub fn fit(&self, index: usize) -> Option<&GmwmFit> {
        self.rows
            .iter()
            .position(|r| r.index == index)
            .map(|i| &self.fits[i])
    }

    /// The rows by rank (smallest WIC first).
    pub fn by_rank(&self) -> Vec<&RankingRow> {
        let mut rows: Vec<&RankingRow> = self.rows.iter().collect();
        rows.sort_by_key(|r| r.rank);
        rows
    }
}

/// One axis to rank.
#[derive(Clone, Debug, PartialEq)]
pub struct AxisInput {
    pub channel: ChannelId,
    pub wv: WaveletVariance,
}

/// The structure chosen for all axes of one sensor type.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SensorSelection {
    pub sensor: Sensor,
    /// The axes considered, in the order given.
    pub axes: Vec<ChannelId>,
    /// Index (in the set) and model selected.
    pub index: usize,
    pub model: Model,
    /// Σ_axes WIC of the selected model.
    pub total_wic: f64,
    /// Whether its p-value exceeds α on every axis (always false for SmallestWic).
    pub adequate_on_all_axes: bool,
    pub rule: SelectionRule,
    /// True if SmallestAdequate found no model adequate on every axis.
    pub fallback: bool,
}

/// Ranks `set` on one wavelet variance.
///
/// # Errors
/// [`SelectionError`] when a model is not identifiable from the levels, the data cannot be
/// weighted, or a bootstrap has fewer than 2 replicates.
pub fn rank_models(
    set: &ModelSet,
    wv: &WaveletVariance,
    options: &SelectionOptions,
) -> Result<Ranking, SelectionError> {
    rank_replicates(set, std::slice::from_ref(wv), options)
}

/// [`rank_models`] that calls `cancelled` before every model fit and before the scoring, and
/// stops with [`SelectionError::Cancelled`] once it returns true (for front ends that must
/// stay interruptible: the Python package's `select` and Ctrl-C).
///
/// # Errors
/// As [`rank_models`], and [`SelectionError::Cancelled`].
pub fn rank_models_until(
    set: &ModelSet,
    wv: &WaveletVariance,
    options: &SelectionOptions,
    cancelled: &(dyn Fn() -> bool + Sync),
) -> Result<Ranking, SelectionError> {
    let wvs = std::slice::from_ref(wv);
    check_bootstrap_replicates(options)?;
    let fitted = fit_set(set, wvs, options, cancelled)?;
    if cancelled() {
        return Err(SelectionError::Cancelled);
    }
    score(set, wvs, &fitted, options)
}

/// Ranks `set` on several wavelet variances of the same sensor type fitted jointly
/// (stacked objective, see the gmwm module).
///
/// # Errors
/// As [`rank_models`].
pub fn rank_replicates(
    set: &ModelSet,
    wvs: &[WaveletVariance],
    options: &SelectionOptions,
) -> Result<Ranking, SelectionError> {
    check_bootstrap_replicates(options)?;
    let fitted = fit_set(set, wvs, options, &|| false)?;
    score(set, wvs, &fitted, options)
}

/// [`SelectionError::TooFewReplicates`] for a bootstrap with fewer than 2 replicates.
fn check_bootstrap_replicates(options: &SelectionOptions) -> Result<(), SelectionError> {
    let bootstrap_replicates = match options.optimism {
        OptimismMethod::Asymptotic {
            covariance: CovarianceSource::Bootstrap { replicates, .. },
        }
        | OptimismMethod::Bootstrap { replicates, .. } => Some(replicates),
        OptimismMethod::Asymptotic { .. } => None,
    };
    if let Some(replicates) = bootstrap_replicates.filter(|&b| b < 2) {
        return Err(SelectionError::TooFewReplicates(replicates));
    }
    Ok(())
}

/// Every model of a set fitted to the same data: the part of a ranking that does not depend
/// on the optimism (so that several optimisms can be compared on one set of fits).
struct FittedSet {
    data: WvData,
    /// The set's models, then the reference model if it is not in the set.
    models: Vec<Model>,
    fits: Vec<GmwmFit>,
    /// Index of the reference model in `models`.
    largest: usize,
}

/// Fits every model of `set` (and the reference model) to `wvs`, in waves of increasing
/// size (see the module documentation).
fn fit_set(
    set: &ModelSet,
    wvs: &[WaveletVariance],
    options: &SelectionOptions,
    cancelled: &(dyn Fn() -> bool + Sync),
) -> Result<FittedSet, SelectionError> {
    let data = WvData::replicates(wvs)?;
    if set.is_empty() {
        return Err(ModelError::EmptySet.into());
    }
    set.check_identifiable(data.min_levels())?;
    // The reference model: the common denominator, or, if that has more parameters than
    // levels, the set's model with the most parameters (the first of them).
    let largest = set
        .largest()
        .filter(|m| m.check_identifiable(data.min_levels()).is_ok())
        .unwrap_or_else(|| {
            set.entries
                .iter()
                .map(|e| e.model)
                .reduce(|a, b| {
                    if b.parameter_count() > a.parameter_count() {
                        b
                    } else {
                        a
                    }
                })
                .expect("non-empty set")
        });
    let mut models: Vec<Model> = set.entries.iter().map(|e| e.model).collect();
    let largest_position = match models.iter().position(|m| *m == largest) {
        Some(i) => i,
        None => {
            models.push(largest);
            models.len() - 1
        }
    };
    let mut fits: Vec<Option<GmwmFit>> = vec![None; models.len()];
    let max_components = models.iter().map(Model::component_count).max().unwrap_or(0);
    for components in 1..=max_components {
        let wave: Vec<usize> = (0..models.len())
            .filter(|&i| models[i].component_count() == components)
            .collect();
        let results: Vec<Result<GmwmFit, SelectionError>> = wave
            .par_iter()
            .map(|&i| {
                if cancelled() {
                    return Err(SelectionError::Cancelled);
                }
                let warm = if options.warm_starts {
                    warm_starts(&models[i], &models, &fits, &data)
                } else {
                    Vec::new()
                };
                Ok(fit_data(&models[i], &data, &options.fit, &warm)?)
            })
            .collect();
        for (&i, result) in wave.iter().zip(results) {
            fits[i] = Some(result?);
        }
    }
    Ok(FittedSet {
        data,
        models,
        fits: fits.into_iter().map(|f| f.expect("fitted")).collect(),
        largest: largest_position,
    })
}

/// The optimism, goodness of fit and ranking of fitted models (`options.optimism` must have
/// been checked by the caller).
fn score(
    set: &ModelSet,
    wvs: &[WaveletVariance],
    fitted: &FittedSet,
    options: &SelectionOptions,
) -> Result<Ranking, SelectionError> {
    let FittedSet {
        data,
        models,
        fits,
        largest,
    } = fitted;
    let largest_fit = fits[*largest].clone();

    // Optimism and V.
    let n_set = set.len();
    let omega = data.omega();
    let (optimisms, v, bootstrap_size): (Vec<f64>, DMatrix<f64>, Option<usize>) = match options
        .optimism
    {
        OptimismMethod::Asymptotic { covariance } => {
            let (v, size) = match covariance {
                CovarianceSource::Intervals => (data.interval_covariance(), None),
                CovarianceSource::Analytic => {
                    (analytic_covariance(&largest_fit.processes, wvs, data), None)
                }
                CovarianceSource::Bootstrap { replicates, seed } => {
                    let sims = simulate_replicates(&largest_fit.processes, wvs, replicates, seed);
                    (stacked_covariance(&sims, data), Some(replicates))
                }
            };
            let optimisms = (0..n_set)
                .into_par_iter()
                .map(|i| asymptotic_optimism(&fits[i].processes, data, &v, options.compat))
                .collect();
            (optimisms, v, size)
        }
        OptimismMethod::Bootstrap { replicates, seed } => {
            let sims = simulate_replicates(&largest_fit.processes, wvs, replicates, seed);
            let sim_data: Vec<WvData> = sims
                .iter()
                .map(|wvs_h| WvData::replicates(wvs_h))
                .collect::<Result<_, _>>()?;
            let v = stacked_covariance(&sims, data);
            let optimisms = (0..n_set)
                .into_par_iter()
                .map(|i| bootstrap_optimism(&models[i], &fits[i], &sim_data, &omega, &options.fit))
                .collect::<Result<Vec<f64>, GmwmError>>()?;
            (optimisms, v, Some(replicates))
        }
    };

    // Goodness of fit with V⁻¹ (Hartlap-corrected for a bootstrap V).
    let rows_n = data.len();
    let mut weight = symmetric_pinv(&v);
    if let Some(b) = bootstrap_size {
        let factor = (b as f64 - rows_n as f64 - 2.0) / (b as f64 - 1.0);
        if factor > 0.0 {
            weight *= factor;
        }
    }
    let gofs: Vec<(f64, usize, Option<f64>)> = (0..n_set)
        .into_par_iter()
        .map(|i| {
            let p = models[i].parameter_count();
            let (_, statistic, _) = refit_from(
                &models[i],
                &fits[i].processes,
                data,
                Some(&weight),
                &options.fit,
            )?;
            let dof = rows_n.saturating_sub(p);
            let p_value = (dof > 0).then(|| gamma_pq(dof as f64 / 2.0, statistic / 2.0).1);
            Ok((statistic, dof, p_value))
        })
        .collect::<Result<_, GmwmError>>()?;

    let mut rows: Vec<RankingRow> = set
        .entries
        .iter()
        .enumerate()
        .map(|(i, e)| {
            let (gof_statistic, gof_dof, p_value) = gofs[i];
            RankingRow {
                index: e.index,
                model: e.model,
                parameters: e.model.parameter_count(),
                objective: fits[i].objective,
                optimism: optimisms[i],
                wic: fits[i].objective + optimisms[i],
                gof_statistic,
                gof_dof,
                p_value,
                rank: 0,
                converged: fits[i].optimiser.converged,
            }
        })
        .collect();
    let mut order: Vec<usize> = (0..rows.len()).collect();
    order.sort_by(|&a, &b| {
        let (ra, rb) = (&rows[a], &rows[b]);
        rank_key(ra.wic)
            .total_cmp(&rank_key(rb.wic))
            .then(ra.parameters.cmp(&rb.parameters))
            .then(ra.index.cmp(&rb.index))
    });
    for (rank, &i) in order.iter().enumerate() {
        rows[i].rank = rank + 1;
    }
    let (selected, fallback) = select(&rows, options.rule);
    Ok(Ranking {
        channel: None,
        set: set.name.clone(),
        rows,
        fits: fits[..n_set].to_vec(),
        selected,
        rule: options.rule,
        fallback,
        largest: largest_fit,
        optimism: options.optimism,
        compat: options.compat,
    })
}

/// Ranks `set` on every axis (in parallel); rankings in the order of `axes`.
///
/// # Errors
/// [`SelectionError::NoAxes`], or the first axis' error.
pub fn rank_axes(
    set: &ModelSet,
    axes: &[AxisInput],
    options: &SelectionOptions,
) -> Result<Vec<Ranking>, SelectionError> {
    if axes.is_empty() {
        return Err(SelectionError::NoAxes);
    }
    axes.par_iter()
        .map(|axis| {
            let mut ranking = rank_models(set, &axis.wv, options)?;
            ranking.channel = Some(axis.channel);
            Ok(ranking)
        })
        .collect()
}

/// One structure per sensor type from per-axis rankings of the same model set (rankings
/// without a channel are ignored), by `rule` (see the module documentation). Sensors in
/// catalogue order (gyro, accel).
pub fn select_per_sensor(rankings: &[Ranking], rule: SelectionRule) -> Vec<SensorSelection> {
    let mut groups: BTreeMap<Sensor, Vec<&Ranking>> = BTreeMap::new();
    for r in rankings {
        if let Some(channel) = r.channel {
            groups.entry(channel.sensor).or_default().push(r);
        }
    }
    groups
        .into_iter()
        .map(|(sensor, group)| {
            let first = group[0];
            // Candidates: the first axis' models (all axes rank the same set).
            let candidates: Vec<(usize, Model, usize, f64, bool)> = first
                .rows
                .iter()
                .filter_map(|row| {
                    let mut total = 0.0;
                    let mut adequate = true;
                    for r in &group {
                        let other = r.row(row.index)?;
                        total += other.wic;
                        adequate &= match rule {
                            SelectionRule::SmallestAdequate { alpha } => {
                                other.p_value.is_some_and(|p| p > alpha)
                            }
                            SelectionRule::SmallestWic => false,
                        };
                    }
                    Some((row.index, row.model, row.parameters, total, adequate))
                })
                .collect();
            let by_total = |a: &&(usize, Model, usize, f64, bool),
                            b: &&(usize, Model, usize, f64, bool)| {
                rank_key(a.3)
                    .total_cmp(&rank_key(b.3))
                    .then(a.2.cmp(&b.2))
                    .then(a.0.cmp(&b.0))
            };
            let smallest_total = candidates.iter().min_by(by_total).expect("candidates");
            let (chosen, fallback) = match rule {
                SelectionRule::SmallestWic => (smallest_total, false),
                SelectionRule::SmallestAdequate { .. } => {
                    match candidates
                        .iter()
                        .filter(|c| c.4)
                        .min_by(|a, b| a.2.cmp(&b.2).then(by_total(a, b)))
                    {
                        Some(c) => (c, false),
                        None => (smallest_total, true),
                    }
                }
            };
            SensorSelection {
                sensor,
                axes: group.iter().filter_map(|r| r.channel).collect(),
                index: chosen.0,
                model: chosen.1,
                total_wic: chosen.3,
                adequate_on_all_axes: chosen.4,
                rule,
                fallback,
            }
        })
        .collect()
}

/// The selected index and whether the rule fell back to the smallest WIC.
fn select(rows: &[RankingRow], rule: SelectionRule) -> (usize, bool) {
    let best = rows.iter().find(|r| r.rank == 1).expect("ranked");
    match rule {
        SelectionRule::SmallestWic => (best.index, false),
        SelectionRule::SmallestAdequate { alpha } => rows
            .iter()
            .filter(|r| r.p_value.is_some_and(|p| p > alpha))
            .min_by(|a, b| {
                a.parameters
                    .cmp(&b.parameters)
                    .then(rank_key(a.wic).total_cmp(&rank_key(b.wic)))
                    .then(a.index.cmp(&b.index))
            })
            .map_or((best.index, true), |r| (r.index, false)),
    }
}

/// Starts for `model` from the fits of its sub-models with one process fewer: the
/// sub-model's processes plus the missing one (a GM at three correlation times).
fn warm_starts(
    model: &Model,
    models: &[Model],
    fits: &[Option<GmwmFit>],
    data: &WvData,
) -> Vec<Vec<Process>> {
    let scales = data.scales();
    let (lo, hi) = scales
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &t| (a.min(t), b.max(t)));
    let mut out = Vec::new();
    for (sub, fit) in models.iter().zip(fits) {
        let Some(fit) = fit else { continue };
        if sub.component_count() + 1 != model.component_count() || !model.contains(sub) {
            continue;
        }
        let missing = ProcessKind::ALL
            .into_iter()
            .find(|&k| model.count(k) > sub.count(k))
            .expect("one process more");
        let additions: Vec<Process> = match missing {
            ProcessKind::GM => [lo, (lo * hi).sqrt(), hi]
                .into_iter()
                .map(gm_peaking_at)
                .collect(),
            ProcessKind::WN => vec![Process::WhiteNoise { sigma2: 0.0 }],
            ProcessKind::QN => vec![Process::Quantization { q2: 0.0 }],
            ProcessKind::RW => vec![Process::RandomWalk { gamma2: 0.0 }],
            ProcessKind::DR => vec![Process::Drift { omega: 0.0 }],
        };
        for add in additions {
            let mut start = fit.processes.clone();
            start.push(add);
            out.push(start);
        }
    }
    out
}

/// 2 tr(Ω H V) (Correct) or 2 tr(H Ω V) with B − D (Simts), H = A (B ± D)⁺ AᵀΩ, over the
/// parameters not on the boundary: a component estimated at zero amplitude (or a φ at the
/// optimiser's bound, a GM turned random walk or white noise) sits on the boundary of the
/// parameter space, where its estimate does not respond to small changes of the data, so it
/// adds nothing to the optimism (a model with a collapsed component then ties with the
/// sub-model without it, and the tie goes to the smaller model).
fn asymptotic_optimism(
    processes: &[Process],
    data: &WvData,
    v: &DMatrix<f64>,
    compat: Compat,
) -> f64 {
    let a_all = natural_jacobian(processes, data);
    let omega = data.omega();
    let resid = residual_vector(processes, data);
    // c = Ω(ν(θ̂) − ν̂).
    let c = DVector::from_iterator(resid.len(), resid.iter().zip(&omega).map(|(r, o)| -r * o));
    let d_all = weighted_curvature(processes, data, &c);
    let mut keep = Vec::new();
    let mut k = 0;
    for q in processes {
        let np = parameter_count(q.kind());
        if amplitude(q) > 0.0 {
            match *q {
                // φ at its bound is on the boundary too; the amplitude still counts.
                Process::Ar1 { phi, .. } if phi_at_bound(phi) => keep.push(k + 1),
                _ => keep.extend(k..k + np),
            }
        }
        k += np;
    }
    if keep.is_empty() {
        return 0.0;
    }
    let a = a_all.select_columns(&keep);
    let d = d_all.select_rows(&keep).select_columns(&keep);
    let mut oa = a.clone();
    for (i, o) in omega.iter().enumerate() {
        oa.row_mut(i).scale_mut(*o);
    }
    let b = a.transpose() * &oa;
    let m = match compat {
        Compat::Correct => &b + &d,
        Compat::Simts => &b - &d,
    };
    // Jacobi scaling from B, or from M where B has a zero diagonal (a parameter whose first
    // derivative vanishes, e.g. a drift estimated at ω = 0, where only the curvature is
    // non-zero): without it the pseudo-inverse's relative threshold would drop everything
    // else.
    let from_b = jacobi_scaling(&b);
    let from_m = jacobi_scaling(&m);
    let s = DMatrix::from_diagonal(&DVector::from_iterator(
        b.nrows(),
        (0..b.nrows()).map(|k| {
            if b[(k, k)] > 0.0 {
                from_b[k]
            } else {
                from_m[k]
            }
        }),
    ));
    let m_inv = &s * pseudo_inverse(&(&s * m * &s)) * &s;
    let h = &a * m_inv * oa.transpose();
    let rows = omega.len();
    let mut trace = 0.0;
    for i in 0..rows {
        for j in 0..rows {
            trace += match compat {
                Compat::Correct => omega[i] * h[(i, j)] * v[(j, i)],
                Compat::Simts => h[(i, j)] * omega[j] * v[(j, i)],
            };
        }
    }
    2.0 * trace
}

/// The amplitude of a process (σ², Q², γ² or ω).
fn amplitude(p: &Process) -> f64 {
    match *p {
        Process::Ar1 { sigma2: v, .. }
        | Process::WhiteNoise { sigma2: v }
        | Process::Quantization { q2: v }
        | Process::RandomWalk { gamma2: v }
        | Process::Drift { omega: v } => v,
    }
}

/// WIC rounded to a multiple of 1e-6 (the criterion is dimensionless; differences that
/// small are optimiser noise): the ranking key, so that models whose criteria differ only
/// by that (e.g. a model with a collapsed component and its sub-model) tie and the tie goes
/// to fewer parameters.
fn rank_key(wic: f64) -> f64 {
    (wic * 1e6).round()
}

/// 2 Σ_j Ω_jj cov_h(ν̂*_j, ν_j(θ̂*_h)), re-estimating `model` from its fit on every simulated
/// data set.
fn bootstrap_optimism(
    model: &Model,
    fit: &GmwmFit,
    sims: &[WvData],
    omega: &[f64],
    options: &FitOptions,
) -> Result<f64, GmwmError> {
    let mut nu_hat: Vec<Vec<f64>> = Vec::with_capacity(sims.len());
    let mut nu_fit: Vec<Vec<f64>> = Vec::with_capacity(sims.len());
    for sim in sims {
        let (processes, _, _) = refit_from(model, &fit.processes, sim, None, options)?;
        nu_hat.push(sim.variance().to_vec());
        nu_fit.push(implied_rows(&processes, sim));
    }
    let b = sims.len() as f64;
    let mut total = 0.0;
    for (j, o) in omega.iter().enumerate() {
        let mean_hat = nu_hat.iter().map(|v| v[j]).sum::<f64>() / b;
        let mean_fit = nu_fit.iter().map(|v| v[j]).sum::<f64>() / b;
        let cov = nu_hat
            .iter()
            .zip(&nu_fit)
            .map(|(h, f)| (h[j] - mean_hat) * (f[j] - mean_fit))
            .sum::<f64>()
            / (b - 1.0);
        total += o * cov;
    }
    Ok(2.0 * total)
}

/// `replicates` simulated data sets from `processes`, each with one WV per given WV (same
/// length, levels and estimator); replicate r of the data uses seed `seed + r`.
fn simulate_replicates(
    processes: &[Process],
    wvs: &[WaveletVariance],
    replicates: usize,
    seed: u64,
) -> Vec<Vec<WaveletVariance>> {
    let per_wv: Vec<Vec<WaveletVariance>> = wvs
        .iter()
        .enumerate()
        .map(|(r, wv)| bootstrap_wvs(processes, wv, replicates, seed.wrapping_add(r as u64)))
        .collect();
    (0..replicates)
        .map(|h| per_wv.iter().map(|sims| sims[h].clone()).collect())
        .collect()
}

/// Block-diagonal covariance of the stacked rows from simulated data sets (one block per
/// replicate of the data; replicates are independent).
fn stacked_covariance(sims: &[Vec<WaveletVariance>], data: &WvData) -> DMatrix<f64> {
    let mut v = DMatrix::zeros(data.len(), data.len());
    for (r, block) in data.blocks().iter().enumerate() {
        let samples: Vec<WaveletVariance> = sims.iter().map(|s| s[r].clone()).collect();
        let cov = sample_covariance(&samples);
        v.view_mut((block.start, block.start), (block.len(), block.len()))
            .copy_from(&cov);
    }
    v
}

/// Block-diagonal model-based covariance of the stacked rows under `processes`
/// ([`haar_wv_covariance`] per replicate of the data).
fn analytic_covariance(
    processes: &[Process],
    wvs: &[WaveletVariance],
    data: &WvData,
) -> DMatrix<f64> {
    let mut v = DMatrix::zeros(data.len(), data.len());
    for (wv, block) in wvs.iter().zip(data.blocks()) {
        v.view_mut((block.start, block.start), (block.len(), block.len()))
            .copy_from(&haar_wv_covariance(processes, wv));
    }
    v
}

/// Pseudo-inverse of a symmetric positive semi-definite matrix (eigenvalues below 1e-12 of
/// the largest treated as 0).
fn symmetric_pinv(v: &DMatrix<f64>) -> DMatrix<f64> {
    let sym = (v + v.transpose()) * 0.5;
    let eig = SymmetricEigen::new(sym);
    let max = eig.eigenvalues.iter().fold(0.0f64, |a, &x| a.max(x));
    let inv = eig
        .eigenvalues
        .map(|x| if x > 1e-12 * max { 1.0 / x } else { 0.0 });
    &eig.eigenvectors * DMatrix::from_diagonal(&inv) * eig.eigenvectors.transpose()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::imu_log::Axis;
    use crate::sim::simulate_model;
    use crate::stochastic::distributions::normal_quantile;
    use crate::stochastic::gmwm::fit;
    use crate::stochastic::summary_stats::wilson_interval;
    use crate::stochastic::wavelet::{LevelConvention, classical_wv, max_levels};
    use crate::test_data::{data_file, read_columns, synthetic_wv, three_gm_truth};

    fn m(s: &str) -> Model {
        Model::parse(s).unwrap()
    }

    fn intervals() -> SelectionOptions {
        SelectionOptions {
            optimism: OptimismMethod::Asymptotic {
                covariance: CovarianceSource::Intervals,
            },
            ..SelectionOptions::default()
        }
    }

    fn simulated_wv(processes: &[Process], n: usize, seed: u64) -> WaveletVariance {
        let x = simulate_model(processes, n, seed, 0);
        classical_wv(&x, max_levels(n, LevelConvention::Estimation), 0.05)
    }

    #[test]
    fn optimism_of_linear_models_counts_parameters() {
        // WN, WN+RW, WN+QN+RW are linear in their parameters (D = 0), and with V from the
        // intervals ΩV ≈ 1/(2z)² on every level (exactly, for the symmetric part of the
        // chi-square interval's width), so the optimism is 2p/(2z)²: an AIC.
        let truth = [
            Process::WhiteNoise { sigma2: 1.0 },
            Process::Quantization { q2: 0.2 },
            Process::RandomWalk { gamma2: 1e-6 },
        ];
        let wv = simulated_wv(&truth, 1 << 16, 5);
        let set = ModelSet::from_strings(&["WN", "WN+RW", "WN+QN+RW"]).unwrap();
        let ranking = rank_models(&set, &wv, &intervals()).unwrap();
        let z = normal_quantile(0.975);
        for row in &ranking.rows {
            let expected = 2.0 * row.parameters as f64 / (4.0 * z * z);
            assert!(
                (row.optimism - expected).abs() < 1e-9,
                "{}: {} vs {expected}",
                row.model,
                row.optimism
            );
            assert_eq!(row.wic, row.objective + row.optimism);
        }
        // Same with the reference's formula: D = 0 and a diagonal V make it identical.
        let simts = rank_models(
            &set,
            &wv,
            &SelectionOptions {
                compat: Compat::Simts,
                ..intervals()
            },
        )
        .unwrap();
        for (a, b) in simts.rows.iter().zip(&ranking.rows) {
            assert!((a.optimism - b.optimism).abs() < 1e-12);
        }
        assert_eq!(ranking.selected_row().model, m("WN+QN+RW"));
    }

    #[test]
    fn noise_free_data_fit_perfectly_and_pass_the_gof_test() {
        let truth = three_gm_truth();
        let wv = synthetic_wv(&truth, 1 << 20, 20);
        let set = ModelSet::from_strings(&["3GM+WN+RW", "2GM+WN+RW", "3GM+WN"]).unwrap();
        let ranking = rank_models(&set, &wv, &intervals()).unwrap();
        let row = ranking.row(1).unwrap();
        assert!(
            row.objective < 1e-16 && row.gof_statistic < 1e-12,
            "{row:?}"
        );
        assert_eq!(row.gof_dof, 20 - 8);
        assert!(row.p_value.unwrap() > 0.999_999);
        assert_eq!(ranking.selected, 1);
        for row in &ranking.rows[1..] {
            assert!(row.objective > 0.1 && row.p_value.unwrap() < row_p(&ranking, 1));
        }
    }

    fn row_p(ranking: &Ranking, index: usize) -> f64 {
        ranking.row(index).unwrap().p_value.unwrap()
    }

    /// Invariants of a ranking: WIC = objective + optimism, ranks a permutation, and a model's
    /// objective never above a nested smaller model's.
    fn check_ranking(ranking: &Ranking) {
        let mut ranks: Vec<usize> = ranking.rows.iter().map(|r| r.rank).collect();
        ranks.sort_unstable();
        assert_eq!(ranks, (1..=ranking.rows.len()).collect::<Vec<_>>());
        for a in &ranking.rows {
            assert_eq!(a.wic, a.objective + a.optimism);
            assert!(a.optimism.is_finite() && a.optimism >= 0.0, "{a:?}");
            assert_eq!(a.parameters, a.model.parameter_count());
            if let Some(p) = a.p_value {
                assert!((0.0..=1.0).contains(&p));
            }
            for b in &ranking.rows {
                if a.model.contains(&b.model) {
                    assert!(
                        a.objective <= b.objective * (1.0 + 1e-9) + 1e-12,
                        "{} ({}) above its sub-model {} ({})",
                        a.model,
                        a.objective,
                        b.model,
                        b.objective
                    );
                }
            }
        }
        let best = ranking.by_rank()[0];
        if ranking.rule == SelectionRule::SmallestWic {
            assert_eq!(best.index, ranking.selected);
        }
    }

    #[test]
    fn identical_for_one_and_two_threads() {
        let wv = simulated_wv(&three_gm_truth(), 1 << 16, 8);
        let set =
            ModelSet::from_strings(&["GM+WN", "2GM+WN", "2GM+WN+RW", "3GM+WN+RW", "RW"]).unwrap();
        let options = SelectionOptions {
            optimism: OptimismMethod::Asymptotic {
                covariance: CovarianceSource::Bootstrap {
                    replicates: 20,
                    seed: 3,
                },
            },
            ..SelectionOptions::default()
        };
        let run = |threads| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| rank_models(&set, &wv, &options).unwrap())
        };
        let one = run(1);
        let two = run(2);
        assert_eq!(format!("{one:?}"), format!("{two:?}"));
        check_ranking(&one);
        // And the bootstrap optimism, also parallel inside.
        let bs = SelectionOptions {
            optimism: OptimismMethod::Bootstrap {
                replicates: 10,
                seed: 4,
            },
            ..SelectionOptions::default()
        };
        let run = |threads| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| rank_models(&set, &wv, &bs).unwrap())
        };
        let one = run(1);
        assert_eq!(format!("{one:?}"), format!("{:?}", run(2)));
        check_ranking(&one);
    }

    #[test]
    fn a_cancelled_ranking_stops_before_its_next_fit() {
        use std::sync::atomic::{AtomicUsize, Ordering};
        // One model per wave (1, 2, 3 processes), so the checks come in a fixed order.
        let set = ModelSet::from_strings(&["WN", "GM+WN", "2GM+WN"]).unwrap();
        let wv = simulated_wv(&[Process::WhiteNoise { sigma2: 1.0 }], 1 << 12, 5);
        let options = intervals();
        assert_eq!(
            rank_models_until(&set, &wv, &options, &|| false).unwrap(),
            rank_models(&set, &wv, &options).unwrap()
        );
        assert_eq!(
            rank_models_until(&set, &wv, &options, &|| true),
            Err(SelectionError::Cancelled)
        );
        // Asked before each of the three fits and before the scoring: stop at the second.
        let calls = AtomicUsize::new(0);
        let second = || calls.fetch_add(1, Ordering::Relaxed) >= 1;
        assert_eq!(
            rank_models_until(&set, &wv, &options, &second),
            Err(SelectionError::Cancelled)
        );
        assert_eq!(calls.load(Ordering::Relaxed), 2);
        let calls = AtomicUsize::new(0);
        let scoring = || calls.fetch_add(1, Ordering::Relaxed) >= 3;
        assert_eq!(
            rank_models_until(&set, &wv, &options, &scoring),
            Err(SelectionError::Cancelled)
        );
        assert_eq!(calls.load(Ordering::Relaxed), 4);
    }

    #[test]
    fn reference_model_falls_back_when_the_common_denominator_is_too_big() {
        // 6 levels: 3GM (6 parameters) and WN+QN+RW+DR (4) are identifiable, their common
        // denominator 3GM+WN+QN+RW+DR (10) is not.
        let wv = simulated_wv(&[Process::WhiteNoise { sigma2: 1.0 }], 64, 1);
        assert_eq!(wv.len(), 6);
        let set = ModelSet::from_strings(&["3GM", "WN+QN+RW+DR"]).unwrap();
        let ranking = rank_models(&set, &wv, &intervals()).unwrap();
        assert_eq!(ranking.largest.model, m("3GM"));
        let too_big = ModelSet::from_strings(&["4GM"]).unwrap();
        assert!(matches!(
            rank_models(&too_big, &wv, &intervals()),
            Err(SelectionError::Model(ModelError::NotIdentifiable { .. }))
        ));
        assert!(matches!(
            rank_axes(&set, &[], &intervals()),
            Err(SelectionError::NoAxes)
        ));
        let one = SelectionOptions {
            optimism: OptimismMethod::Bootstrap {
                replicates: 1,
                seed: 0,
            },
            ..SelectionOptions::default()
        };
        assert_eq!(
            rank_models(&set, &wv, &one).unwrap_err(),
            SelectionError::TooFewReplicates(1)
        );
    }

    #[test]
    fn selection_rules() {
        let row = |index, parameters, wic: f64, p: Option<f64>| RankingRow {
            index,
            model: m("GM"),
            parameters,
            objective: wic,
            optimism: 0.0,
            wic,
            gof_statistic: 0.0,
            gof_dof: 1,
            p_value: p,
            rank: 0,
            converged: true,
        };
        let mut rows = vec![
            row(1, 2, 5.0, Some(0.01)),
            row(2, 4, 3.0, Some(0.20)),
            row(3, 6, 2.0, Some(0.50)),
            row(4, 4, 2.5, Some(0.06)),
        ];
        for (r, rank) in rows.iter_mut().zip([4, 3, 1, 2]) {
            r.rank = rank;
        }
        assert_eq!(select(&rows, SelectionRule::SmallestWic), (3, false));
        // Smallest adequate: 4 parameters, of which index 4 has the smaller WIC.
        assert_eq!(
            select(&rows, SelectionRule::SmallestAdequate { alpha: 0.05 }),
            (4, false)
        );
        assert_eq!(
            select(&rows, SelectionRule::SmallestAdequate { alpha: 0.6 }),
            (3, true)
        );
    }

    /// Selection rate of the true 3GM+WN+RW (τ_c = 0.1, 1, 10 s at 100 Hz, N = 2^20) among
    /// `set`, over `replications` seeded simulations, with each options.
    fn selection_rate(
        set: &ModelSet,
        replications: u64,
        options: &[SelectionOptions],
    ) -> Vec<usize> {
        let truth = three_gm_truth();
        let true_model = m("3GM+WN+RW");
        let mut hits = vec![0; options.len()];
        for seed in 0..replications {
            let wv = simulated_wv(&truth, 1 << 20, 100 + seed);
            for (k, o) in options.iter().enumerate() {
                let ranking = rank_models(set, &wv, o).unwrap();
                check_ranking(&ranking);
                hits[k] += usize::from(ranking.selected_row().model == true_model);
            }
        }
        hits
    }

    #[test]
    fn picks_the_true_structure_in_simulations() {
        let set = ModelSet::from_strings(&[
            "3GM+WN+RW",
            "2GM+WN+RW",
            "3GM+WN",
            "3GM+RW",
            "4GM+WN+RW",
            "3GM+WN+RW+DR",
            "4GM+WN",
            "2GM+WN",
        ])
        .unwrap();
        let replications = 10;
        let hits = selection_rate(&set, replications, &[intervals()]);
        eprintln!(
            "true structure selected (V from the intervals): {}/{replications}",
            hits[0]
        );
        assert!(hits[0] * 10 >= 7 * replications as usize, "{hits:?}");
    }

    /// The long version: paper-44, 40 replications, both sources of V. `cargo test --release
    /// -- --ignored --nocapture selection_rate_paper_44`.
    #[test]
    #[ignore]
    fn selection_rate_paper_44() {
        let replications = 40;
        let hits = selection_rate(
            &ModelSet::paper_44(),
            replications,
            &[intervals(), SelectionOptions::default()],
        );
        eprintln!(
            "paper-44, true 3GM+WN+RW selected: {}/{replications} with V from the intervals, \
             {}/{replications} with the bootstrap V",
            hits[0], hits[1]
        );
    }

    /// A simulated log of known structure for [`wic_structure_recovery`].
    struct Truth {
        name: &'static str,
        processes: Vec<Process>,
        model: Model,
        n: usize,
        set: ModelSet,
    }

    /// paper.toml's simulated IMU, gyro x and accel x (3GM + WN + RW, τ_c 0.3, 20, 400 s,
    /// 4 h at 100 Hz); 3GM + WN + RW with correlation times a decade apart
    /// ([`three_gm_truth`]); QN + WN + RW + DR among the 63 sub-models of
    /// 3GM + WN + QN + RW + DR (simts' `auto_imu` default set).
    fn recovery_truths() -> Vec<Truth> {
        use crate::stochastic::physical_model::PhysicalTerm;
        let dt = 0.01;
        let deg = std::f64::consts::PI / 180.0;
        let mg = 9.806_65e-3;
        let paper = |wn: f64, rw: f64, gm: [(f64, f64); 3]| -> Vec<Process> {
            let mut terms = vec![
                PhysicalTerm::WhiteNoise { density: wn },
                PhysicalTerm::RandomWalk { coefficient: rw },
            ];
            terms.extend(gm.map(|(sigma, tau)| PhysicalTerm::GaussMarkov {
                beta_per_s: 1.0 / tau,
                sigma,
            }));
            terms.iter().map(|t| t.process(dt)).collect()
        };
        vec![
            Truth {
                name: "paper.toml gyro x",
                // 0.15 deg/√h, 20 deg/h/√h, GMs 0.003, 0.0015, 0.003 deg/s.
                processes: paper(
                    0.15 * deg / 60.0,
                    20.0 * deg / 3600.0 / 60.0,
                    [
                        (0.003 * deg, 0.3),
                        (0.0015 * deg, 20.0),
                        (0.003 * deg, 400.0),
                    ],
                ),
                model: m("3GM+WN+RW"),
                n: 1_440_000,
                set: ModelSet::paper_44(),
            },
            Truth {
                name: "paper.toml accel x",
                // 0.03 m/s/√h, 0.1 m/s/h^1.5, GMs 0.1, 0.03, 0.06 mg.
                processes: paper(
                    0.03 / 60.0,
                    0.1 / 3600.0 / 60.0,
                    [(0.1 * mg, 0.3), (0.03 * mg, 20.0), (0.06 * mg, 400.0)],
                ),
                model: m("3GM+WN+RW"),
                n: 1_440_000,
                set: ModelSet::paper_44(),
            },
            Truth {
                name: "3GM+WN+RW, τ_c 0.1/1/10 s",
                processes: three_gm_truth(),
                model: m("3GM+WN+RW"),
                n: 1 << 20,
                set: ModelSet::paper_44(),
            },
            Truth {
                name: "QN+WN+RW+DR",
                processes: vec![
                    Process::WhiteNoise { sigma2: 1.0 },
                    Process::Quantization { q2: 0.5 },
                    Process::RandomWalk { gamma2: 1e-6 },
                    Process::Drift { omega: 1e-5 },
                ],
                model: m("QN+WN+RW+DR"),
                n: 1 << 18,
                set: ModelSet::nested(&m("3GM+WN+QN+RW+DR")),
            },
        ]
    }

    /// The WIC structure-recovery study (docs/wic-selection.md): for each truth and seed, one
    /// simulated log, its classical WV, every model of the set fitted once, then ranked with
    /// each source of V; counts how often the true structure ranks first. Rerun with
    /// `WIC_SEEDS=100 WIC_TRUTHS=0,1,2,3 cargo test --release --lib -- --ignored --nocapture
    /// wic_structure_recovery` (truths by index in [`recovery_truths`]).
    #[test]
    #[ignore]
    fn wic_structure_recovery() {
        let seeds: u64 = std::env::var("WIC_SEEDS").map_or(40, |s| s.parse().unwrap());
        let chosen: Option<Vec<usize>> = std::env::var("WIC_TRUTHS")
            .ok()
            .map(|s| s.split(',').map(|x| x.parse().unwrap()).collect());
        let variants = [
            ("intervals", CovarianceSource::Intervals),
            (
                "bootstrap",
                CovarianceSource::Bootstrap {
                    replicates: 50,
                    seed: 1337,
                },
            ),
            ("analytic", CovarianceSource::Analytic),
        ];
        for (t, truth) in recovery_truths().into_iter().enumerate() {
            if chosen.as_ref().is_some_and(|c| !c.contains(&t)) {
                continue;
            }
            let mut hits = vec![vec![false; seeds as usize]; variants.len()];
            let mut winners: Vec<BTreeMap<String, usize>> = vec![BTreeMap::new(); variants.len()];
            let mut score_s = vec![0.0; variants.len()];
            let mut fit_s = 0.0;
            for seed in 0..seeds {
                let x = simulate_model(&truth.processes, truth.n, 5000 + seed, 0);
                let wv = classical_wv(&x, max_levels(truth.n, LevelConvention::Estimation), 0.05);
                let wvs = std::slice::from_ref(&wv);
                let start = std::time::Instant::now();
                let base = SelectionOptions::default();
                let fitted = fit_set(&truth.set, wvs, &base, &|| false).unwrap();
                fit_s += start.elapsed().as_secs_f64();
                let mut line = format!("{} seed {seed}:", truth.name);
                for (k, (name, covariance)) in variants.iter().enumerate() {
                    let options = SelectionOptions {
                        optimism: OptimismMethod::Asymptotic {
                            covariance: *covariance,
                        },
                        ..base.clone()
                    };
                    let start = std::time::Instant::now();
                    let ranking = score(&truth.set, wvs, &fitted, &options).unwrap();
                    score_s[k] += start.elapsed().as_secs_f64();
                    let best = ranking.by_rank()[0].model;
                    hits[k][seed as usize] = best == truth.model;
                    *winners[k].entry(best.to_string()).or_default() += 1;
                    line += &format!(" {name} {best}");
                }
                eprintln!("{line}");
            }
            let n = seeds as usize;
            eprintln!(
                "== {} (N = {} samples, {} models, {seeds} seeds; fits {:.2} s per seed)",
                truth.name,
                truth.n,
                truth.set.len(),
                fit_s / seeds as f64
            );
            for (k, (name, _)) in variants.iter().enumerate() {
                let h = hits[k].iter().filter(|&&x| x).count();
                let rate = wilson_interval(h as f64, n, 0.95).unwrap();
                let mut top: Vec<(&String, &usize)> = winners[k].iter().collect();
                top.sort_by(|a, b| b.1.cmp(a.1));
                eprintln!(
                    "{name}: true structure first {h}/{n} = {:.2} [{:.2}, {:.2}]; ranking {:.3} s per seed; winners {:?}",
                    rate.share,
                    rate.ci_low,
                    rate.ci_high,
                    score_s[k] / seeds as f64,
                    &top[..top.len().min(4)]
                );
            }
            // Discordant pairs (McNemar): seeds where one source is right and the other not.
            for a in 0..variants.len() {
                for b in a + 1..variants.len() {
                    let ab = (0..n).filter(|&i| hits[a][i] && !hits[b][i]).count();
                    let ba = (0..n).filter(|&i| !hits[a][i] && hits[b][i]).count();
                    eprintln!(
                        "{} right and {} wrong: {ab}; the reverse: {ba}",
                        variants[a].0, variants[b].0
                    );
                }
            }
        }
    }

    fn adis(test: &str, file: &str) -> Option<Vec<AxisInput>> {
        let path = data_file(test, &format!("static/adis16405/{file}"))?;
        let names = [
            "gyro_x_deg_per_s",
            "gyro_y_deg_per_s",
            "gyro_z_deg_per_s",
            "accel_x_g",
            "accel_y_g",
            "accel_z_g",
        ];
        let columns = read_columns(&path, &names);
        Some(
            columns
                .into_iter()
                .enumerate()
                .map(|(c, x)| {
                    // deg/s → rad/s, g → m/s².
                    let si: Vec<f64> = if c < 3 {
                        x.into_iter().map(f64::to_radians).collect()
                    } else {
                        x.into_iter().map(|v| v * 9.806_65).collect()
                    };
                    AxisInput {
                        channel: ChannelId {
                            sensor: if c < 3 { Sensor::Gyro } else { Sensor::Accel },
                            axis: Axis::ALL[c % 3],
                        },
                        wv: classical_wv(
                            &si,
                            max_levels(si.len(), LevelConvention::Estimation),
                            0.05,
                        ),
                    }
                })
                .collect(),
        )
    }

    #[test]
    fn paper_44_ranking_on_adis16405_imu1() {
        let Some(axes) = adis("paper_44_ranking_on_adis16405_imu1", "imu1.csv.gz") else {
            return;
        };
        let set = ModelSet::paper_44();
        let start = std::time::Instant::now();
        let rankings = rank_axes(&set, &axes, &SelectionOptions::default()).unwrap();
        eprintln!("paper-44 on 6 axes: {:.1} s", start.elapsed().as_secs_f64());
        assert_eq!(rankings.len(), 6);
        for r in &rankings {
            check_ranking(r);
            assert_eq!(r.rows.len(), 44);
            assert_eq!(r.largest.model, m("5GM+WN+RW+DR"));
            let s = r.selected_row();
            eprintln!(
                "{}: {} {} (objective {:.4}, optimism {:.4}, WIC {:.4}); runner-up {}",
                r.channel.unwrap(),
                s.index,
                s.model,
                s.objective,
                s.optimism,
                s.wic,
                r.by_rank()[1].model
            );
            assert!(r.rows.iter().all(|row| row.converged));
        }
        for rule in [
            SelectionRule::SmallestWic,
            SelectionRule::SmallestAdequate { alpha: 0.05 },
        ] {
            let per_sensor = select_per_sensor(&rankings, rule);
            assert_eq!(per_sensor.len(), 2);
            for s in &per_sensor {
                eprintln!(
                    "{:?} ({rule:?}): {} {} (Σ WIC {:.3}, fallback {})",
                    s.sensor, s.index, s.model, s.total_wic, s.fallback
                );
                assert_eq!(s.axes.len(), 3);
                if rule == SelectionRule::SmallestWic {
                    // The smallest sum of WICs over the sensor's axes.
                    let total = |index: usize| -> f64 {
                        rankings
                            .iter()
                            .filter(|r| r.channel.unwrap().sensor == s.sensor)
                            .map(|r| r.row(index).unwrap().wic)
                            .sum()
                    };
                    assert!((1..=44).all(|i| rank_key(total(i)) >= rank_key(s.total_wic)));
                    assert_eq!(total(s.index), s.total_wic);
                }
            }
        }
    }

    #[test]
    fn joint_fit_of_adis_replicates() {
        // The four ADIS16405 recordings, gyro x, fitted jointly (3GM+WN+RW) and ranked.
        let mut wvs = Vec::new();
        for file in ["imu1.csv.gz", "imu2.csv.gz", "imu3.csv.gz", "imu4.csv.gz"] {
            let Some(axes) = adis("joint_fit_of_adis_replicates", file) else {
                return;
            };
            wvs.push(axes.into_iter().next().unwrap().wv);
        }
        let model = m("3GM+WN+RW");
        let joint =
            crate::stochastic::gmwm::fit_replicates(&model, &wvs, &FitOptions::default()).unwrap();
        let separate: f64 = wvs
            .iter()
            .map(|wv| fit(&model, wv, &FitOptions::default()).unwrap().objective)
            .sum();
        // One parameter set for all cannot beat four.
        assert!(joint.objective >= separate);
        assert_eq!(joint.replicates, 4);
        let set = ModelSet::from_strings(&["2GM+WN", "3GM+WN+RW", "2GM+WN+RW"]).unwrap();
        let ranking = rank_replicates(&set, &wvs, &intervals()).unwrap();
        check_ranking(&ranking);
        eprintln!(
            "ADIS16405 gyro x, 4 replicates: selected {} (objective {:.3})",
            ranking.selected_row().model,
            ranking.selected_row().objective
        );
    }

    /// Self-timing of the full paper-44 ranking on six ADIS16405 axes (not a timed
    /// assertion): `cargo test --release -- --ignored --nocapture timing_paper_44`.
    #[test]
    #[ignore]
    fn timing_paper_44_six_axes() {
        let Some(axes) = adis("timing_paper_44_six_axes", "imu1.csv.gz") else {
            return;
        };
        for (name, options) in [
            ("bootstrap V", SelectionOptions::default()),
            ("interval V", intervals()),
        ] {
            let mut times: Vec<f64> = (0..3)
                .map(|_| {
                    let start = std::time::Instant::now();
                    std::hint::black_box(
                        rank_axes(&ModelSet::paper_44(), &axes, &options).unwrap(),
                    );
                    start.elapsed().as_secs_f64()
                })
                .collect();
            times.sort_by(f64::total_cmp);
            eprintln!(
                "paper-44 × 6 axes, asymptotic optimism with {name}: median {:.2} s",
                times[1]
            );
        }
    }
}
