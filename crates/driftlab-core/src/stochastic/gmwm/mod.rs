//! The generalised method of wavelet moments (GMWM): fitting an error model
//! ([`Model`]) to a Haar wavelet variance (WV) by matching the model's implied WV.
//!
//! **Objective.** S(θ) = (ν̂ − ν(θ))ᵀ Ω (ν̂ − ν(θ)), where ν̂ is the WV the caller passes
//! (classical or robust — the estimator is the caller's choice), ν(θ) = Σ_k ν_k(θ_k) the sum of
//! the components' implied WVs from the process catalogue, and Ω the reference's default
//! ("fast") weight Ω = diag(1/(ci_high_j − ci_low_j)²). S is dimensionless.
//!
//! **Several replicates** (multi-signal GMWM: several recordings of the same sensor type,
//! fitted with one set of parameters): the objective is the *stacked* sum
//! Σ_r (ν̂_r − ν(θ))ᵀ Ω_r (ν̂_r − ν(θ)). With diagonal Ω this has the same minimiser as a single
//! fit to the precision-weighted mean WV ν̄ = (Σ_r Ω_r)⁻¹ Σ_r Ω_r ν̂_r with the combined weight
//! Σ_r Ω_r (the reference's `gmwm2` averages the WVs and the bounds unweighted instead), and,
//! unlike averaging, it also works when the replicates have different lengths and so
//! different scales. Replicates are independent, so their WV covariances form a block
//! diagonal. The reported objective is the stacked sum.
//!
//! **Parameters.** Per sample, as in the catalogue ([`Process`]), in the canonical order of
//! [`Model`]: every GM as (φ, σ²), then WN σ², QN Q², RW γ², DR ω. φ is kept in (0, 1) (the
//! reference's IMU mode) through logit φ, bounded by |logit φ| ≤ 36; ω is reported ≥ 0 (its
//! sign is unidentifiable from a WV; the reference optimises ln|ω|). **Ordering:** after the
//! fit the GM components are sorted by φ ascending, i.e. by correlation time ascending (GM#1
//! is the fastest), so results never label-switch (the reference's `order_AR1s` is a single
//! adjacent-swap pass that leaves them unsorted).
//!
//! **Optimiser: variable projection + Levenberg–Marquardt.** For fixed φ the implied WV is
//! *linear* in the amplitudes a = (σ²_GM…, σ²_WN, Q², γ², ω²) — ν = M(φ)a with M the
//! components' WVs at unit amplitude — so S is minimised over a ≥ 0 exactly, by a
//! non-negative least squares (Lawson–Hanson) on the weighted columns Ω^{1/2}M. What is left
//! is a least-squares problem in the logit φ of the GMs only (Golub–Pereyra variable
//! projection), solved by Levenberg–Marquardt on the projected residuals
//! r(φ) = Ω^{1/2}(ν̂ − M(φ)a*(φ)) with their analytic Jacobian
//! ∂r/∂φ_k = −[P⊥ d_k a_k + (A_F⁺)ᵀ e_k d_kᵀ r]·φ_k(1 − φ_k) (A_F the free weighted columns,
//! P⊥ the projector orthogonal to them, d_k = Ω^{1/2}∂M_k/∂φ_k from the catalogue gradient
//! [`Process::implied_wv_gradient`]), MINPACK column scaling, Nielsen's damping update,
//! geodesic acceleration (Transtrum & Sethna) and steps from one SVD per iteration. Compared
//! with optimising the log-amplitudes too, this removes the stiff amplitude/φ coupling and
//! puts collapsed components exactly at 0 (a boundary minimum, such as an AR1 that would
//! duplicate WN, is reached in a few iterations instead of being approached forever); models
//! without GM are one exact NNLS. A start stops when ‖∂S/∂logit φ‖_∞ ≤ 1e-9·max(1, S) (the
//! default `gradient_tolerance`; converged), or when no further decrease is possible
//! (relative decrease below 1e-15 on three accepted steps, steps below 1e-12, or damping
//! overflow; converged if ‖∇S‖_∞ ≤ 1e-5·max(1, S)), or after `max_iterations` (not
//! converged). The report also gives ‖∇S‖_∞ in all transformed parameters (logit φ and ln of
//! every amplitude), which vanishes at the solution as well.
//!
//! **Starts** of the φ (deterministic, in this order; `FitOptions::starts` takes a prefix,
//! and a start only replaces the best so far when strictly lower, so more starts can only
//! lower the objective):
//! 1. *greedy*: GMs added one at a time, each at the best of a half-octave grid of WV-peak
//!    positions over the scale range given those already placed (a GM's Haar WV peaks near
//!    τ ≈ 3.8 τ_c), the set re-optimised after each addition;
//! 2. *peel* (twice, with the non-GM processes at their full and at half data level: WN from
//!    the first scale, σ² = ν̂_1τ_1; QN Q² = ν̂_1τ_1²/6; RW and DR from the smallest over the
//!    last three scales of 12ν̂τ/(τ² + 2) and 4√ν̂/τ): GMs placed one by one where the data
//!    exceed the current implied WV the most (largest ν̂_j/ν_j), filling the gap;
//! 3. *spread* (three phases): GM peaks evenly spaced in log-scale over the scale range;
//! 4. *reference* (the rest): the reference's `guess_initial` idea — the best of
//!    `draws_per_start` random draws (its distributions for φ, σ², WN, QN, RW, DR and its
//!    WN/QN/AR1 dominance rule) by the reference's starting objective Σ_j (1 − ν_j/ν̂_j)², from
//!    a seeded ChaCha stream (`seed`, start number); the DR range uses the WV-implied slope in
//!    place of the series' range, which a WV does not carry;
//! 5. caller-given starts (e.g. the fits of sub-models, see the selection module).
//!
//! The reference instead keeps one guess (best of 10⁴–10⁶ draws) and runs R's `optim` CG
//! (100 iterations, numerical gradients) on the starting objective and then on S, which
//! often stops short of the minimum (on `cont.imu1` its published classical 2·AR1 objective
//! is 4.2688 where this fit reaches 0.2068, see the tests).
//!
//! **Inference.** Asymptotic sandwich covariance of θ̂ (natural parameters):
//! Cov = (AᵀΩA)⁺ AᵀΩ V ΩA (AᵀΩA)⁺ with A = ∂ν/∂θᵀ at θ̂ and V the covariance of ν̂. By default
//! V is estimated from the intervals: V = diag(((hi_j − lo_j)/(2z_{1−α/2}))²), the variance
//! of a normal whose central 1 − α interval has the width of the chi-square (or robust) one;
//! a full V (e.g. a parametric bootstrap, [`bootstrap_wv_covariance`]) can be given to
//! [`inference`]. (The reference uses the diagonal of a 100-draw bootstrap.) Pseudo-inverses
//! are taken after Jacobi scaling, so parameters in very different units do not truncate.
//! Intervals ([`CiConvention::Correct`], default): Wald intervals with z_{1−α/2} (1.96 at
//! 95 %) on the optimiser's scale — logit φ, ln of variances and of ω — mapped back, so they
//! stay inside the parameter space; physical parameters (β, τ_c, σ_GM, N, Q, K, R) get
//! delta-method standard errors and log-scale Wald intervals. [`CiConvention::Simts`]
//! reproduces the reference's θ̂ ± z_{1−α}·SE on the natural scale (z = 1.645 for a
//! nominal 95 %, i.e. 90 % intervals).
//!
//! **Units.** ν̂ in u² (u the sensor's SI rate unit), scales in samples; per-sample parameters
//! as in the catalogue; [`GmwmFit::physical`] converts with the sampling interval.

//!
//! **Layout.** This file: the entry points ([`fit`], [`fit_replicates`], [`fit_data`],
//! [`refit_from`], [`evaluate`]), their options, result and error types. `data`: the stacked
//! wavelet variances ([`WvData`]); `params`: the transforms between processes and the
//! optimiser's variables (logit φ, ln θ) and the canonical order; `objective`: S, the implied
//! WV, residuals and their Jacobians; `projection`: the variable-projection problem in the GMs'
//! logit φ (the amplitudes by the non-negative least squares of `stochastic::nnls`); `lm`:
//! the Levenberg–Marquardt solver; `starts`: the generated starting values; `inference`:
//! sandwich covariance, Wald and delta-method intervals; `bootstrap`: the parametric-bootstrap
//! covariance of ν̂.

mod bootstrap;
mod data;
mod inference;
mod lm;
mod objective;
mod params;
mod projection;
mod starts;
#[cfg(test)]
mod tests;

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

pub use bootstrap::{bootstrap_wv_covariance, bootstrap_wvs, sample_covariance};
pub use data::WvData;
pub use inference::{
    CiConvention, CiOptions, Inference, ParameterEstimate, PhysicalEstimate, inference,
};
pub use lm::StopReason;
pub use objective::ImpliedWv;
pub(crate) use objective::{implied_rows, natural_jacobian, residual_vector, weighted_curvature};
pub(crate) use params::phi_at_bound;
pub use starts::StartKind;
pub(crate) use starts::gm_peaking_at;

use crate::stochastic::linalg::symmetric_sqrt;
use crate::stochastic::model::{Model, ModelError};
use crate::stochastic::process::Process;
use crate::stochastic::wavelet::WaveletVariance;
use inference::{inference_data, physical_estimates};
use lm::{LmResult, levenberg_marquardt};
use objective::{Weight, full_gradient_norm, implied_wv, objective_of};
use params::{canonical_order, check_processes, gm_logits, sort_gms};
use projection::Projected;
use starts::generated_starts;

/// Why a fit could not be computed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum GmwmError {
    /// The model is invalid or not identifiable from this many scales.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// An empty list of wavelet variances.
    #[error("no wavelet variance given")]
    NoData,
    /// A level whose estimate or interval cannot weight the objective.
    #[error(
        "wavelet variance {replicate}, level {level}: estimate {variance:e} with interval \
         [{low:e}, {high:e}] cannot be used (the estimate and the interval width must be \
         positive and finite)"
    )]
    InvalidLevel {
        replicate: usize,
        level: u32,
        variance: f64,
        low: f64,
        high: f64,
    },
    /// Given processes (a start, or parameters to evaluate) that do not form the model.
    #[error("the given processes form `{got}`, not the model `{expected}`")]
    ProcessMismatch { expected: String, got: String },
    /// A covariance matrix of the wrong size.
    #[error("covariance of the wavelet variance is {got}×{got}, expected {expected}×{expected}")]
    CovarianceShape { expected: usize, got: usize },
    /// `starts = 0` and no start given.
    #[error("no starting values: ask for at least one generated start or give one")]
    NoStarts,
}

/// Settings of a fit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FitOptions {
    /// Number of generated starts (a prefix of the fixed sequence described in the module
    /// documentation: greedy, peel, spread, reference, peel, spread, spread, reference, then
    /// reference draws); 0 is allowed when starts are given. Models without GM need one.
    pub starts: usize,
    /// Random draws per "reference" start.
    pub draws_per_start: usize,
    /// Seed of the reference-style random draws.
    pub seed: u64,
    /// Levenberg–Marquardt iterations per start.
    pub max_iterations: usize,
    /// Convergence when ‖∂S/∂logit φ‖_∞ ≤ this · max(1, S).
    pub gradient_tolerance: f64,
    /// Parameter intervals.
    pub ci: CiOptions,
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions {
            starts: 12,
            draws_per_start: 100,
            seed: 1337,
            max_iterations: 500,
            gradient_tolerance: 1e-9,
            ci: CiOptions::default(),
        }
    }
}

/// How the optimiser did.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OptimiserReport {
    /// Iterations of the winning start.
    pub iterations: usize,
    /// Iterations over all starts.
    pub total_iterations: usize,
    /// ‖∇S‖_∞ at the solution with respect to the logit φ of the GMs (the optimiser's
    /// variables; 0 for models without GM, whose fit is an exact non-negative least squares).
    pub gradient_norm: f64,
    /// ‖∇S‖_∞ at the solution with respect to all transformed parameters (logit φ, ln of the
    /// amplitudes), as a check of stationarity in the full parameter space.
    pub full_gradient_norm: f64,
    /// Whether the winning start converged (see the module documentation).
    pub converged: bool,
    pub stop: StopReason,
    /// Index of the winning start in the order tried (generated starts first).
    pub best_start: usize,
    pub start_kind: StartKind,
    /// Final objective of every start, in the order tried.
    pub start_objectives: Vec<f64>,
}

/// A fitted model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GmwmFit {
    pub model: Model,
    /// Per-sample parameters, canonical order, GMs by correlation time ascending.
    pub processes: Vec<Process>,
    /// S(θ̂) (stacked over replicates).
    pub objective: f64,
    pub implied: ImpliedWv,
    pub optimiser: OptimiserReport,
    /// Standard errors and intervals, with V from the intervals of the data.
    pub inference: Inference,
    /// Number of wavelet variances fitted jointly.
    pub replicates: usize,
}

impl GmwmFit {
    /// The physical parameters of every component at sampling interval `dt` [s] (the
    /// catalogue's [`Process::physical`]), with delta-method standard errors from
    /// [`GmwmFit::inference`] and intervals as [`CiOptions`] says (Correct: log-scale Wald,
    /// all these parameters being positive).
    pub fn physical(&self, dt: f64) -> Vec<PhysicalEstimate> {
        physical_estimates(&self.processes, &self.inference, dt)
    }
}

/// The objective and implied WV of given processes on given data.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    pub objective: f64,
    pub implied: ImpliedWv,
}

/// Fits `model` to one wavelet variance.
///
/// # Errors
/// As [`fit_data`].
pub fn fit(
    model: &Model,
    wv: &WaveletVariance,
    options: &FitOptions,
) -> Result<GmwmFit, GmwmError> {
    fit_data(model, &WvData::new(wv)?, options, &[])
}

/// Fits `model` jointly to several wavelet variances of the same sensor type (stacked
/// objective, see the module documentation).
///
/// # Errors
/// As [`fit_data`].
pub fn fit_replicates(
    model: &Model,
    wvs: &[WaveletVariance],
    options: &FitOptions,
) -> Result<GmwmFit, GmwmError> {
    fit_data(model, &WvData::replicates(wvs)?, options, &[])
}

/// Fits `model` to prepared data, from the generated starts followed by `given` starts
/// (each a list of processes forming `model`, in any GM order; only their φ matter, the
/// amplitudes being optimal for any φ, see the module documentation).
///
/// # Errors
/// [`GmwmError::Model`] if the model has more parameters than the smallest replicate has
/// levels; [`GmwmError::ProcessMismatch`] for a given start of another model;
/// [`GmwmError::NoStarts`].
pub fn fit_data(
    model: &Model,
    data: &WvData,
    options: &FitOptions,
    given: &[Vec<Process>],
) -> Result<GmwmFit, GmwmError> {
    model.check_identifiable(data.min_levels())?;
    let kinds = model.kinds();
    let weight = Weight::Diagonal(data.weight.clone());
    let problem = Projected::new(&kinds, data, &weight);
    let mut starts: Vec<(StartKind, Vec<f64>)> = generated_starts(&problem, options);
    for processes in given {
        check_processes(model, processes)?;
        starts.push((StartKind::Given, gm_logits(&canonical_order(processes))));
    }
    if starts.is_empty() {
        return Err(GmwmError::NoStarts);
    }
    let mut best: Option<(usize, LmResult)> = None;
    let mut total_iterations = 0;
    let mut start_objectives = Vec::with_capacity(starts.len());
    for (i, (_, u0)) in starts.iter().enumerate() {
        let result = levenberg_marquardt(&problem, u0, options);
        total_iterations += result.iterations;
        start_objectives.push(result.objective);
        // Strictly lower wins, so ties keep the earlier start and a prefix of the starts can
        // only give an objective at least as high.
        if best
            .as_ref()
            .is_none_or(|(_, b)| result.objective < b.objective)
        {
            best = Some((i, result));
        }
    }
    let (best_start, result) = best.expect("at least one start");
    let processes = sort_gms(problem.processes(&result.u));
    let objective = objective_of(&processes, data);
    let implied = implied_wv(&processes, &data.distinct);
    let inference = inference_data(&processes, data, &data.interval_covariance(), options.ci)?;
    let full_gradient = full_gradient_norm(&kinds, &processes, data, &weight);
    Ok(GmwmFit {
        model: *model,
        processes,
        objective,
        implied,
        optimiser: OptimiserReport {
            iterations: result.iterations,
            total_iterations,
            gradient_norm: result.gradient_norm,
            full_gradient_norm: full_gradient,
            converged: result.converged,
            stop: result.stop,
            best_start,
            start_kind: starts[best_start].0,
            start_objectives,
        },
        inference,
        replicates: data.blocks.len(),
    })
}

/// Re-minimises S for `model` from one start only (no generated starts), with Ω or, if
/// given, the weight matrix W (rows × rows, symmetric positive semi-definite) in place of Ω:
/// S = (ν̂ − ν)ᵀ W (ν̂ − ν). Returns the processes (canonical, GMs sorted), S and the
/// optimiser's report.
///
/// # Errors
/// [`GmwmError::ProcessMismatch`], [`GmwmError::CovarianceShape`].
pub fn refit_from(
    model: &Model,
    start: &[Process],
    data: &WvData,
    weight_matrix: Option<&DMatrix<f64>>,
    options: &FitOptions,
) -> Result<(Vec<Process>, f64, OptimiserReport), GmwmError> {
    check_processes(model, start)?;
    let weight = match weight_matrix {
        None => Weight::Diagonal(data.weight.clone()),
        Some(w) => {
            if w.nrows() != data.len() || w.ncols() != data.len() {
                return Err(GmwmError::CovarianceShape {
                    expected: data.len(),
                    got: w.nrows(),
                });
            }
            Weight::Full(symmetric_sqrt(w))
        }
    };
    let kinds = model.kinds();
    let problem = Projected::new(&kinds, data, &weight);
    let u0 = gm_logits(&canonical_order(start));
    let result = levenberg_marquardt(&problem, &u0, options);
    let processes = sort_gms(problem.processes(&result.u));
    let full_gradient = full_gradient_norm(&kinds, &processes, data, &weight);
    let report = OptimiserReport {
        iterations: result.iterations,
        total_iterations: result.iterations,
        gradient_norm: result.gradient_norm,
        full_gradient_norm: full_gradient,
        converged: result.converged,
        stop: result.stop,
        best_start: 0,
        start_kind: StartKind::Given,
        start_objectives: vec![result.objective],
    };
    let objective = match weight_matrix {
        None => objective_of(&processes, data),
        Some(w) => {
            let d = residual_vector(&processes, data);
            d.dot(&(w * &d))
        }
    };
    Ok((processes, objective, report))
}

/// The objective and the implied WV of `processes` (any list, e.g. from a datasheet) on
/// the given wavelet variances (stacked when several).
///
/// # Errors
/// [`GmwmError::NoData`], [`GmwmError::InvalidLevel`].
pub fn evaluate(processes: &[Process], wvs: &[WaveletVariance]) -> Result<Evaluation, GmwmError> {
    let data = WvData::replicates(wvs)?;
    Ok(Evaluation {
        objective: objective_of(processes, &data),
        implied: implied_wv(processes, &data.distinct),
    })
}
