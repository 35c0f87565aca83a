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

use nalgebra::{DMatrix, DVector, SymmetricEigen};
use rand::Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::sim::{rng, simulate_model};
use crate::stochastic::distributions::normal_quantile;
use crate::stochastic::model::{Model, ModelError};
use crate::stochastic::process::{PhysicalParam, Process, ProcessKind};
use crate::stochastic::wavelet::{WaveletVariance, WvKind, classical_wv, robust_wv};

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

/// How parameter intervals are built.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum CiConvention {
    /// Wald intervals with z_{1−α/2} on the optimiser's (logit / log) scale, mapped back.
    Correct,
    /// The reference's θ̂ ± z_{1−α}·SE on the natural scale (1.645 at a nominal 95 %).
    Simts,
}

/// Confidence level and convention of parameter intervals.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CiOptions {
    /// Nominal coverage, e.g. 0.95.
    pub level: f64,
    pub convention: CiConvention,
}

impl Default for CiOptions {
    fn default() -> Self {
        CiOptions {
            level: 0.95,
            convention: CiConvention::Correct,
        }
    }
}

impl CiOptions {
    /// The normal quantile used: z_{1−α/2} (Correct) or z_{1−α} (Simts), α = 1 − level.
    pub fn z(&self) -> f64 {
        let alpha = 1.0 - self.level;
        match self.convention {
            CiConvention::Correct => normal_quantile(1.0 - alpha / 2.0),
            CiConvention::Simts => normal_quantile(1.0 - alpha),
        }
    }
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

/// Where the winning start came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum StartKind {
    /// Non-GM processes at data level, GMs placed one by one where the data exceed the fit
    /// (also the kind of the single exact solve of a model without GM).
    Peel,
    /// GM peaks spread evenly over the scales.
    Spread,
    /// Best of random draws as in the reference's `guess_initial`.
    Reference,
    /// Given by the caller.
    Given,
    /// GMs placed one at a time at the best grid position, re-optimising after each.
    Greedy,
}

/// Why the optimiser stopped on the winning start.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum StopReason {
    /// ‖∇S‖_∞ ≤ gradient_tolerance · max(1, S).
    Gradient,
    /// Steps below 1e-12 (relative to the parameters).
    SmallStep,
    /// Relative decrease below 1e-15 on three consecutive accepted steps.
    SmallDecrease,
    /// No step decreased S even with maximal damping.
    NoDescent,
    /// The iteration limit.
    MaxIterations,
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

/// Implied wavelet variance of a model at the scales of the data.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ImpliedWv {
    /// Scales τ [samples], ascending, each once (the union over replicates).
    pub scales: Vec<f64>,
    /// Σ_k ν_k(τ) [u²].
    pub total: Vec<f64>,
    /// ν_k(τ) per component, in the order of the processes [u²].
    pub components: Vec<Vec<f64>>,
}

/// One per-sample parameter with its standard error and interval.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ParameterEstimate {
    /// Index of the component among the processes.
    pub component: usize,
    pub kind: ProcessKind,
    /// `phi`, `sigma2` (AR1 innovation variance, or WN variance), `q2`, `gamma2`, `omega`.
    pub name: String,
    pub value: f64,
    pub se: f64,
    pub ci_low: f64,
    pub ci_high: f64,
}

/// One physical parameter with its delta-method standard error and interval.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PhysicalEstimate {
    pub component: usize,
    pub kind: ProcessKind,
    pub param: PhysicalParam,
    pub se: f64,
    pub ci_low: f64,
    pub ci_high: f64,
}

/// Asymptotic covariance of the estimates and the intervals derived from it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Inference {
    /// Sandwich covariance of the natural (per-sample) parameters, in parameter order.
    pub covariance: DMatrix<f64>,
    pub parameters: Vec<ParameterEstimate>,
    pub ci: CiOptions,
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

/// The stacked data of one or several wavelet variances: one row per (replicate, level).
#[derive(Clone, Debug, PartialEq)]
pub struct WvData {
    /// Scale of each row [samples].
    tau: Vec<f64>,
    /// ν̂ of each row [u²].
    nu_hat: Vec<f64>,
    /// Ω^{1/2} of each row: 1/(hi − lo).
    weight: Vec<f64>,
    /// V_jj estimated from the interval of each row: ((hi − lo)/(2 z_{1−α/2}))².
    interval_variance: Vec<f64>,
    /// Distinct scales, ascending.
    distinct: Vec<f64>,
    /// Index into `distinct` of each row.
    row_scale: Vec<usize>,
    /// Mean ν̂ per distinct scale (for starting values).
    curve: Vec<f64>,
    /// Rows of each replicate.
    blocks: Vec<std::ops::Range<usize>>,
    /// Level 2 interval of the first replicate and level 1 estimate (dominance rule).
    dominance: (f64, f64, f64),
    /// Series length of the first replicate.
    n: usize,
}

impl WvData {
    /// Rows of one wavelet variance.
    ///
    /// # Errors
    /// [`GmwmError::InvalidLevel`] for a non-positive estimate or interval width.
    pub fn new(wv: &WaveletVariance) -> Result<WvData, GmwmError> {
        WvData::replicates(std::slice::from_ref(wv))
    }

    /// Stacked rows of several wavelet variances of the same sensor type.
    ///
    /// # Errors
    /// [`GmwmError::NoData`], [`GmwmError::InvalidLevel`].
    pub fn replicates(wvs: &[WaveletVariance]) -> Result<WvData, GmwmError> {
        let first = wvs.first().ok_or(GmwmError::NoData)?;
        let mut tau = Vec::new();
        let mut nu_hat = Vec::new();
        let mut weight = Vec::new();
        let mut interval_variance = Vec::new();
        let mut blocks = Vec::new();
        for (r, wv) in wvs.iter().enumerate() {
            let z = normal_quantile(1.0 - wv.alpha / 2.0);
            let start = tau.len();
            for j in 0..wv.len() {
                let (v, lo, hi) = (wv.variance[j], wv.ci_low[j], wv.ci_high[j]);
                let width = hi - lo;
                if !(v > 0.0 && v.is_finite() && width > 0.0 && width.is_finite()) {
                    return Err(GmwmError::InvalidLevel {
                        replicate: r,
                        level: wv.levels[j],
                        variance: v,
                        low: lo,
                        high: hi,
                    });
                }
                tau.push(wv.scales[j]);
                nu_hat.push(v);
                weight.push(1.0 / width);
                interval_variance.push((width / (2.0 * z)).powi(2));
            }
            blocks.push(start..tau.len());
        }
        let mut distinct = tau.clone();
        distinct.sort_by(f64::total_cmp);
        distinct.dedup();
        let row_scale: Vec<usize> = tau
            .iter()
            .map(|t| {
                distinct
                    .binary_search_by(|d| d.total_cmp(t))
                    .expect("present")
            })
            .collect();
        let mut sums = vec![0.0; distinct.len()];
        let mut counts = vec![0usize; distinct.len()];
        for (&d, &v) in row_scale.iter().zip(&nu_hat) {
            sums[d] += v;
            counts[d] += 1;
        }
        let curve = sums
            .iter()
            .zip(&counts)
            .map(|(s, &c)| s / c as f64)
            .collect();
        let dominance = if first.len() >= 2 {
            (first.variance[0], first.ci_low[1], first.ci_high[1])
        } else {
            (first.variance[0], first.variance[0], first.variance[0])
        };
        Ok(WvData {
            tau,
            nu_hat,
            weight,
            interval_variance,
            distinct,
            row_scale,
            curve,
            blocks,
            dominance,
            n: first.n,
        })
    }

    /// Number of rows (levels summed over replicates).
    pub fn len(&self) -> usize {
        self.tau.len()
    }

    /// True without rows.
    pub fn is_empty(&self) -> bool {
        self.tau.is_empty()
    }

    /// Scale of each row [samples].
    pub fn scales(&self) -> &[f64] {
        &self.tau
    }

    /// ν̂ of each row [u²].
    pub fn variance(&self) -> &[f64] {
        &self.nu_hat
    }

    /// Ω_jj of each row.
    pub fn omega(&self) -> Vec<f64> {
        self.weight.iter().map(|w| w * w).collect()
    }

    /// The diagonal covariance of ν̂ estimated from the intervals, per row.
    pub fn interval_covariance(&self) -> DMatrix<f64> {
        DMatrix::from_diagonal(&DVector::from_column_slice(&self.interval_variance))
    }

    /// Row ranges of the replicates.
    pub fn blocks(&self) -> &[std::ops::Range<usize>] {
        &self.blocks
    }

    /// Number of levels of the smallest replicate (the identifiability limit).
    pub fn min_levels(&self) -> usize {
        self.blocks.iter().map(|b| b.len()).min().unwrap_or(0)
    }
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

/// Standard errors and intervals of fitted `processes` with a given covariance `v` of the
/// stacked ν̂ (rows × rows; e.g. [`WvData::interval_covariance`], or a bootstrap).
///
/// # Errors
/// [`GmwmError::CovarianceShape`].
pub fn inference(
    processes: &[Process],
    data: &WvData,
    v: &DMatrix<f64>,
    ci: CiOptions,
) -> Result<Inference, GmwmError> {
    inference_data(processes, data, v, ci)
}

/// Covariance of the wavelet variance under `processes`, by parametric bootstrap:
/// `replicates` series of `wv.n` samples simulated with [`simulate_model`] (seed `seed`,
/// stream = replicate number; processes with zero amplitude are left out, they add
/// nothing), each reduced to a WV with the estimator of `wv` (classical, or robust with the
/// same efficiency and tuning) at the same levels; the sample covariance (divisor B − 1) of
/// those WVs. Replicates run in parallel; the result does not depend on the thread count.
pub fn bootstrap_wv_covariance(
    processes: &[Process],
    wv: &WaveletVariance,
    replicates: usize,
    seed: u64,
) -> DMatrix<f64> {
    let samples = bootstrap_wvs(processes, wv, replicates, seed);
    sample_covariance(&samples)
}

/// The WVs of `replicates` series simulated from `processes` (see
/// [`bootstrap_wv_covariance`]), in replicate order.
pub fn bootstrap_wvs(
    processes: &[Process],
    wv: &WaveletVariance,
    replicates: usize,
    seed: u64,
) -> Vec<WaveletVariance> {
    let levels = wv.len() as u32;
    let active: Vec<Process> = processes
        .iter()
        .copied()
        .filter(|p| match *p {
            Process::Ar1 { sigma2: v, .. }
            | Process::WhiteNoise { sigma2: v }
            | Process::Quantization { q2: v }
            | Process::RandomWalk { gamma2: v }
            | Process::Drift { omega: v } => v != 0.0,
        })
        .collect();
    (0..replicates as u64)
        .into_par_iter()
        .map(|h| {
            let x = simulate_model(&active, wv.n, seed, h);
            match wv.kind {
                WvKind::Classical => classical_wv(&x, levels, wv.alpha),
                WvKind::Robust { eff, tuning, .. } => robust_wv(&x, levels, wv.alpha, eff, tuning),
            }
        })
        .collect()
}

/// Sample covariance (divisor B − 1) of the variance vectors of `samples`, summed in a fixed
/// order.
pub fn sample_covariance(samples: &[WaveletVariance]) -> DMatrix<f64> {
    let b = samples.len();
    let j = samples.first().map_or(0, WaveletVariance::len);
    let mut mean = vec![0.0; j];
    for s in samples {
        for (m, v) in mean.iter_mut().zip(&s.variance) {
            *m += v;
        }
    }
    for m in &mut mean {
        *m /= b as f64;
    }
    let mut cov = DMatrix::zeros(j, j);
    for s in samples {
        for a in 0..j {
            let da = s.variance[a] - mean[a];
            for c in 0..j {
                cov[(a, c)] += da * (s.variance[c] - mean[c]);
            }
        }
    }
    cov / ((b.max(2) - 1) as f64)
}

// ---------------------------------------------------------------------------------------
// Parameter transforms.

/// Bound on |logit φ|: 1 − φ ≥ 2.3e-16, φ ≥ 2.3e-16.
const LOGIT_BOUND: f64 = 36.0;
/// Bound on |ln θ| of the variance-type parameters and ω.
const LOG_BOUND: f64 = 690.0;

/// True when φ sits at the optimiser's bound (|logit φ| within 1e-6 of 36): the GM has
/// become a random walk (φ → 1) or white noise (φ → 0) and φ itself no longer responds to
/// the data.
pub(crate) fn phi_at_bound(phi: f64) -> bool {
    if phi <= 0.0 || phi >= 1.0 {
        return true;
    }
    (phi / (1.0 - phi)).ln().abs() >= LOGIT_BOUND - 1e-6
}

fn logistic(u: f64) -> f64 {
    1.0 / (1.0 + (-u).exp())
}

/// φ(1 − φ) at φ = logistic(u), without forming 1 − φ.
fn logistic_slope(u: f64) -> f64 {
    1.0 / ((1.0 + (-u).exp()) * (1.0 + u.exp()))
}

fn clamp_u(kinds: &[ProcessKind], u: &mut [f64]) {
    let mut i = 0;
    for &kind in kinds {
        if kind == ProcessKind::GM {
            u[i] = u[i].clamp(-LOGIT_BOUND, LOGIT_BOUND);
            u[i + 1] = u[i + 1].clamp(-LOG_BOUND, LOG_BOUND);
            i += 2;
        } else {
            u[i] = u[i].clamp(-LOG_BOUND, LOG_BOUND);
            i += 1;
        }
    }
}

/// Processes → transformed parameters (φ clamped into (0, 1), values into the bounds).
fn to_u(processes: &[Process]) -> Vec<f64> {
    let log = |v: f64| {
        v.abs()
            .max(f64::MIN_POSITIVE)
            .ln()
            .clamp(-LOG_BOUND, LOG_BOUND)
    };
    let mut u = Vec::new();
    for p in processes {
        match *p {
            Process::Ar1 { phi, sigma2 } => {
                let logit = if phi <= 0.0 {
                    -LOGIT_BOUND
                } else if phi >= 1.0 {
                    LOGIT_BOUND
                } else {
                    (phi / (1.0 - phi)).ln()
                };
                u.push(logit.clamp(-LOGIT_BOUND, LOGIT_BOUND));
                u.push(log(sigma2));
            }
            Process::WhiteNoise { sigma2: v }
            | Process::Quantization { q2: v }
            | Process::RandomWalk { gamma2: v }
            | Process::Drift { omega: v } => u.push(log(v)),
        }
    }
    u
}

/// Transformed parameters → processes of `kinds`.
fn from_u(kinds: &[ProcessKind], u: &[f64]) -> Vec<Process> {
    let mut out = Vec::with_capacity(kinds.len());
    let mut i = 0;
    for &kind in kinds {
        out.push(match kind {
            ProcessKind::GM => {
                i += 2;
                Process::Ar1 {
                    phi: logistic(u[i - 2]),
                    sigma2: u[i - 1].exp(),
                }
            }
            ProcessKind::WN => Process::WhiteNoise { sigma2: u[i].exp() },
            ProcessKind::QN => Process::Quantization { q2: u[i].exp() },
            ProcessKind::RW => Process::RandomWalk { gamma2: u[i].exp() },
            ProcessKind::DR => Process::Drift { omega: u[i].exp() },
        });
        if kind != ProcessKind::GM {
            i += 1;
        }
    }
    out
}

/// The processes in canonical kind order (GM, WN, QN, RW, DR), keeping the GMs' order.
fn canonical_order(processes: &[Process]) -> Vec<Process> {
    let rank = |p: &Process| match p.kind() {
        ProcessKind::GM => 0,
        ProcessKind::WN => 1,
        ProcessKind::QN => 2,
        ProcessKind::RW => 3,
        ProcessKind::DR => 4,
    };
    let mut out = processes.to_vec();
    out.sort_by_key(rank);
    out
}

/// Canonical order with the GMs sorted by φ ascending (correlation time ascending), ties
/// by σ².
fn sort_gms(processes: Vec<Process>) -> Vec<Process> {
    let mut out = canonical_order(&processes);
    let gm_end = out
        .iter()
        .position(|p| p.kind() != ProcessKind::GM)
        .unwrap_or(out.len());
    out[..gm_end].sort_by(|a, b| {
        let key = |p: &Process| match *p {
            Process::Ar1 { phi, sigma2 } => (phi, sigma2),
            _ => unreachable!(),
        };
        let (ka, kb) = (key(a), key(b));
        ka.0.total_cmp(&kb.0).then(ka.1.total_cmp(&kb.1))
    });
    out
}

fn check_processes(model: &Model, processes: &[Process]) -> Result<(), GmwmError> {
    let kinds: Vec<ProcessKind> = processes.iter().map(Process::kind).collect();
    match Model::from_kinds(&kinds) {
        Ok(m) if m == *model => Ok(()),
        Ok(m) => Err(GmwmError::ProcessMismatch {
            expected: model.name(),
            got: m.name(),
        }),
        Err(_) => Err(GmwmError::ProcessMismatch {
            expected: model.name(),
            got: kinds.iter().map(|k| k.code()).collect::<Vec<_>>().join("+"),
        }),
    }
}

// ---------------------------------------------------------------------------------------
// Objective, residuals and Jacobians.

/// How residuals are weighted: r = Ω^{1/2}(ν̂ − ν) with a diagonal, or r = L(ν̂ − ν) with
/// LᵀL = W.
enum Weight {
    Diagonal(Vec<f64>),
    Full(DMatrix<f64>),
}

/// The implied WV of `processes` at `scales`, total and per component.
fn implied_wv(processes: &[Process], scales: &[f64]) -> ImpliedWv {
    let components: Vec<Vec<f64>> = processes
        .iter()
        .map(|p| scales.iter().map(|&t| p.implied_wv(t)).collect())
        .collect();
    let total = (0..scales.len())
        .map(|j| components.iter().map(|c| c[j]).sum())
        .collect();
    ImpliedWv {
        scales: scales.to_vec(),
        total,
        components,
    }
}

/// Implied total WV per row of `data`.
pub(crate) fn implied_rows(processes: &[Process], data: &WvData) -> Vec<f64> {
    let nu = implied_total(processes, data);
    data.row_scale.iter().map(|&d| nu[d]).collect()
}

/// Total implied WV at the distinct scales of `data`.
fn implied_total(processes: &[Process], data: &WvData) -> Vec<f64> {
    data.distinct
        .iter()
        .map(|&t| processes.iter().map(|p| p.implied_wv(t)).sum())
        .collect()
}

/// ν̂ − ν(θ) per row.
pub(crate) fn residual_vector(processes: &[Process], data: &WvData) -> DVector<f64> {
    let nu = implied_total(processes, data);
    DVector::from_iterator(
        data.len(),
        data.nu_hat
            .iter()
            .zip(&data.row_scale)
            .map(|(v, &d)| v - nu[d]),
    )
}

/// S(θ) with the diagonal Ω of the data, summed over rows in order.
fn objective_of(processes: &[Process], data: &WvData) -> f64 {
    let nu = implied_total(processes, data);
    data.nu_hat
        .iter()
        .zip(&data.row_scale)
        .zip(&data.weight)
        .map(|((v, &d), w)| (w * (v - nu[d])).powi(2))
        .sum()
}

/// ∂ν/∂θ (natural parameters) per row: rows × p.
pub(crate) fn natural_jacobian(processes: &[Process], data: &WvData) -> DMatrix<f64> {
    let p: usize = processes.iter().map(|q| n_params(q.kind())).sum();
    let mut per_scale = DMatrix::zeros(data.distinct.len(), p);
    for (d, &t) in data.distinct.iter().enumerate() {
        let mut k = 0;
        for q in processes {
            let g = q.implied_wv_gradient(t);
            for gi in g.iter().take(n_params(q.kind())) {
                per_scale[(d, k)] = *gi;
                k += 1;
            }
        }
    }
    rows_of(&per_scale, data)
}

/// D = Σ_rows ∂²ν/∂θ∂θᵀ · c_row (natural parameters; components are additive, so D is block
/// diagonal). ∂²/∂σ² = 0 for every variance-type parameter, ∂²ν/∂φ∂σ² = (∂ν/∂φ)/σ²,
/// ∂²ν/∂ω² = τ²/8, and ∂²ν/∂φ² is the divided difference of the analytic ∂ν/∂φ at
/// logit φ ± 1e-4 (relative accuracy ≈ 1e-8).
pub(crate) fn weighted_curvature(
    processes: &[Process],
    data: &WvData,
    c: &DVector<f64>,
) -> DMatrix<f64> {
    let p: usize = processes.iter().map(|q| n_params(q.kind())).sum();
    // Σ over rows of c, per distinct scale.
    let mut c_scale = vec![0.0; data.distinct.len()];
    for (&d, ci) in data.row_scale.iter().zip(c.iter()) {
        c_scale[d] += ci;
    }
    let mut out = DMatrix::zeros(p, p);
    let mut k = 0;
    for q in processes {
        match *q {
            Process::Ar1 { phi, sigma2 } => {
                let u = if phi > 0.0 && phi < 1.0 {
                    (phi / (1.0 - phi)).ln()
                } else {
                    0.0
                };
                let h = 1e-4;
                let (phi_hi, phi_lo) = (logistic(u + h), logistic(u - h));
                // logistic(u + h) − logistic(u − h) without cancellation.
                let dphi =
                    2.0 * (-u).exp() * h.sinh() / ((1.0 + (-u - h).exp()) * (1.0 + (-u + h).exp()));
                let (mut d_pp, mut d_ps) = (0.0, 0.0);
                for (d, &t) in data.distinct.iter().enumerate() {
                    // ∂²ν/∂φ∂σ² = ∂ν/∂φ at σ² = 1 (ν is linear in σ²).
                    let unit = Process::Ar1 { phi, sigma2: 1.0 }.implied_wv_gradient(t)[0];
                    let g_hi = Process::Ar1 {
                        phi: phi_hi,
                        sigma2,
                    }
                    .implied_wv_gradient(t)[0];
                    let g_lo = Process::Ar1 {
                        phi: phi_lo,
                        sigma2,
                    }
                    .implied_wv_gradient(t)[0];
                    d_pp += (g_hi - g_lo) / dphi * c_scale[d];
                    d_ps += unit * c_scale[d];
                }
                out[(k, k)] = d_pp;
                out[(k, k + 1)] = d_ps;
                out[(k + 1, k)] = d_ps;
                k += 2;
            }
            Process::Drift { .. } => {
                out[(k, k)] = data
                    .distinct
                    .iter()
                    .zip(&c_scale)
                    .map(|(t, c)| t * t / 8.0 * c)
                    .sum();
                k += 1;
            }
            _ => k += 1,
        }
    }
    out
}

fn n_params(kind: ProcessKind) -> usize {
    crate::stochastic::model::parameter_count(kind)
}

/// Expands a per-distinct-scale matrix to rows.
fn rows_of(per_scale: &DMatrix<f64>, data: &WvData) -> DMatrix<f64> {
    let mut out = DMatrix::zeros(data.len(), per_scale.ncols());
    for (i, &d) in data.row_scale.iter().enumerate() {
        out.row_mut(i).copy_from(&per_scale.row(d));
    }
    out
}

/// A least-squares problem for the optimiser: residuals r(u) and their Jacobian ∂r/∂u.
trait Residuals {
    /// r(u) and, if asked, ∂r/∂u (rows × dim).
    fn eval(&self, u: &[f64], jacobian: bool) -> (DVector<f64>, Option<DMatrix<f64>>);
    /// Projects u onto the bounds of the transforms.
    fn clamp(&self, u: &mut [f64]);
}

/// The objective in all transformed parameters (logit φ, ln of every amplitude): used to
/// check stationarity of a solution.
struct Full<'a> {
    kinds: &'a [ProcessKind],
    data: &'a WvData,
    weight: &'a Weight,
}

impl Residuals for Full<'_> {
    fn eval(&self, u: &[f64], with_jacobian: bool) -> (DVector<f64>, Option<DMatrix<f64>>) {
        let (kinds, data) = (self.kinds, self.data);
        let processes = from_u(kinds, u);
        let m = data.distinct.len();
        let p = u.len();
        let mut nu = vec![0.0; m];
        let mut dnu = DMatrix::zeros(m, if with_jacobian { p } else { 0 });
        for (d, &t) in data.distinct.iter().enumerate() {
            let mut k = 0;
            for (q, &kind) in processes.iter().zip(kinds) {
                if with_jacobian {
                    let (value, g) = q.implied_wv_with_gradient(t);
                    nu[d] += value;
                    match *q {
                        Process::Ar1 { sigma2, .. } => {
                            dnu[(d, k)] = g[0] * logistic_slope(u[k]);
                            dnu[(d, k + 1)] = g[1] * sigma2;
                        }
                        Process::WhiteNoise { sigma2: v }
                        | Process::Quantization { q2: v }
                        | Process::RandomWalk { gamma2: v }
                        | Process::Drift { omega: v } => dnu[(d, k)] = g[0] * v,
                    }
                } else {
                    nu[d] += q.implied_wv(t);
                }
                k += n_params(kind);
            }
        }
        let nu_rows = DVector::from_iterator(data.len(), data.row_scale.iter().map(|&d| nu[d]));
        let diff = DVector::from_column_slice(&data.nu_hat) - nu_rows;
        let r = self.weight.apply_vector(&diff);
        let jac = with_jacobian.then(|| -self.weight.apply_matrix(&rows_of(&dnu, data)));
        (r, jac)
    }

    fn clamp(&self, u: &mut [f64]) {
        clamp_u(self.kinds, u);
    }
}

/// ‖∇S‖_∞ of `processes` in all transformed parameters (amplitudes at 0 are placed at the
/// lower bound of their logarithm, where their derivative vanishes).
fn full_gradient_norm(
    kinds: &[ProcessKind],
    processes: &[Process],
    data: &WvData,
    weight: &Weight,
) -> f64 {
    let problem = Full {
        kinds,
        data,
        weight,
    };
    let mut u = to_u(processes);
    clamp_u(kinds, &mut u);
    let (r, jac) = problem.eval(&u, true);
    (2.0 * jac.expect("jacobian").transpose() * r).amax()
}

/// The objective in the GMs' logit φ only ("variable projection", Golub & Pereyra): for given
/// φ the implied WV is linear in the amplitudes a = (σ²_GM…, σ²_WN, Q², γ², ω²), so the best
/// amplitudes are a non-negative least-squares solution, computed exactly; the residual is
/// r(φ) = W^{1/2}(ν̂ − M(φ) a*(φ)), M the components' WVs at unit amplitude.
struct Projected<'a> {
    kinds: Vec<ProcessKind>,
    data: &'a WvData,
    weight: &'a Weight,
    gms: usize,
    /// The free set of the last inner solution: tried first by the next one (see
    /// [`nnls_from`]). A problem is used by one thread at a time, in a fixed order.
    last_free: std::cell::RefCell<Option<Vec<bool>>>,
}

/// One solution of the inner problem.
struct Inner {
    amplitudes: Vec<f64>,
    free: Vec<bool>,
    /// Weighted unit-amplitude columns W^{1/2}M (rows × components).
    a: DMatrix<f64>,
    /// Weighted ∂M/∂φ of each GM column (rows × GMs).
    d: DMatrix<f64>,
    r: DVector<f64>,
}

impl<'a> Projected<'a> {
    fn new(kinds: &[ProcessKind], data: &'a WvData, weight: &'a Weight) -> Projected<'a> {
        Projected {
            kinds: kinds.to_vec(),
            data,
            weight,
            gms: kinds.iter().filter(|&&k| k == ProcessKind::GM).count(),
            last_free: std::cell::RefCell::new(None),
        }
    }

    fn solve(&self, u: &[f64], derivatives: bool) -> Inner {
        let data = self.data;
        let nc = self.kinds.len();
        let mut m = DMatrix::zeros(data.distinct.len(), nc);
        let mut dm = DMatrix::zeros(data.distinct.len(), if derivatives { self.gms } else { 0 });
        for (d, &t) in data.distinct.iter().enumerate() {
            for (c, &kind) in self.kinds.iter().enumerate() {
                m[(d, c)] = match kind {
                    ProcessKind::GM => {
                        let unit = Process::Ar1 {
                            phi: logistic(u[c]),
                            sigma2: 1.0,
                        };
                        if derivatives {
                            let (value, g) = unit.implied_wv_with_gradient(t);
                            dm[(d, c)] = g[0];
                            value
                        } else {
                            unit.implied_wv(t)
                        }
                    }
                    ProcessKind::WN => 1.0 / t,
                    ProcessKind::QN => 6.0 / (t * t),
                    ProcessKind::RW => (t * t + 2.0) / (12.0 * t),
                    ProcessKind::DR => t * t / 16.0,
                };
            }
        }
        let a = self.weight.apply_matrix(&rows_of(&m, data));
        let d = self.weight.apply_matrix(&rows_of(&dm, data));
        let y = self
            .weight
            .apply_vector(&DVector::from_column_slice(&data.nu_hat));
        let hint = self.last_free.borrow().clone();
        let (x, free) = nnls_from(&a, &y, hint.as_deref());
        *self.last_free.borrow_mut() = Some(free.clone());
        let r = &y - &a * &x;
        Inner {
            amplitudes: x.iter().copied().collect(),
            free,
            a,
            d,
            r,
        }
    }

    /// The processes at logit φ `u` with their optimal amplitudes.
    fn processes(&self, u: &[f64]) -> Vec<Process> {
        let inner = self.solve(u, false);
        self.kinds
            .iter()
            .zip(&inner.amplitudes)
            .enumerate()
            .map(|(c, (&kind, &a))| match kind {
                ProcessKind::GM => Process::Ar1 {
                    phi: logistic(u[c]),
                    sigma2: a,
                },
                ProcessKind::WN => Process::WhiteNoise { sigma2: a },
                ProcessKind::QN => Process::Quantization { q2: a },
                ProcessKind::RW => Process::RandomWalk { gamma2: a },
                ProcessKind::DR => Process::Drift { omega: a.sqrt() },
            })
            .collect()
    }
}

impl Residuals for Projected<'_> {
    /// Jacobian (exact for a fixed set of free amplitudes F): with A_F the free weighted
    /// columns, P⊥ = I − A_F A_F⁺ and d_k the weighted ∂M/∂φ_k,
    /// ∂r/∂φ_k = −[P⊥ d_k a_k + (A_F⁺)ᵀ e_k (d_kᵀ r)] (0 if a_k = 0), times φ_k(1 − φ_k).
    fn eval(&self, u: &[f64], jacobian: bool) -> (DVector<f64>, Option<DMatrix<f64>>) {
        let inner = self.solve(u, jacobian);
        if !jacobian {
            return (inner.r, None);
        }
        let rows = self.data.len();
        let mut jac = DMatrix::zeros(rows, self.gms);
        let free: Vec<usize> = (0..self.kinds.len()).filter(|&c| inner.free[c]).collect();
        if !free.is_empty() {
            let mut af = DMatrix::zeros(rows, free.len());
            for (j, &c) in free.iter().enumerate() {
                af.set_column(j, &inner.a.column(c));
            }
            let Some(svd) = svd(af) else {
                return (inner.r, Some(jac));
            };
            let uu = svd.u.expect("u");
            let vt = svd.v_t.expect("v_t");
            let smax = svd.singular_values.iter().fold(0.0f64, |a, &x| a.max(x));
            let inv: Vec<f64> = svd
                .singular_values
                .iter()
                .map(|&x| if x > 1e-13 * smax { 1.0 / x } else { 0.0 })
                .collect();
            for (k, &uk) in u.iter().enumerate().take(self.gms) {
                let Some(pos) = free.iter().position(|&c| c == k) else {
                    continue;
                };
                let dk = inner.d.column(k);
                let v1 = dk * inner.amplitudes[k];
                let proj = &uu * (uu.transpose() * &v1);
                let c = dk.dot(&inner.r);
                // (A_F⁺)ᵀ e_pos = U Σ⁻¹ Vᵀ e_pos.
                let coef = DVector::from_iterator(
                    inv.len(),
                    inv.iter().enumerate().map(|(i, s)| s * vt[(i, pos)]),
                );
                let pinv_t = &uu * coef;
                let column = -((v1 - proj) + pinv_t * c) * logistic_slope(uk);
                jac.set_column(k, &column);
            }
        }
        (inner.r, Some(jac))
    }

    fn clamp(&self, u: &mut [f64]) {
        for x in u.iter_mut() {
            *x = x.clamp(-LOGIT_BOUND, LOGIT_BOUND);
        }
    }
}

/// [`nnls`], trying the free set `hint` first: if the least-squares solution on it is
/// positive and satisfies the optimality conditions (no bound coefficient would decrease the
/// residual), it is the solution; otherwise the full algorithm runs.
fn nnls_from(
    a: &DMatrix<f64>,
    y: &DVector<f64>,
    hint: Option<&[bool]>,
) -> (DVector<f64>, Vec<bool>) {
    let n = a.ncols();
    if let Some(free) = hint.filter(|h| h.len() == n && h.iter().any(|&f| f)) {
        let cols: Vec<usize> = (0..n).filter(|&j| free[j]).collect();
        let norms: Vec<f64> = (0..n).map(|j| a.column(j).norm()).collect();
        if cols.iter().all(|&j| norms[j] > 0.0) {
            let mut sub = DMatrix::zeros(a.nrows(), cols.len());
            for (k, &j) in cols.iter().enumerate() {
                sub.set_column(k, &(a.column(j) / norms[j]));
            }
            if let Some(sol) = svd(sub).and_then(|d| d.solve(y, 1e-14).ok())
                && sol.iter().all(|&v| v > 0.0)
            {
                let mut x = DVector::zeros(n);
                for (k, &j) in cols.iter().enumerate() {
                    x[j] = sol[k] / norms[j];
                }
                let residual = y - a * &x;
                let tol = 1e-13 * (1.0 + y.norm()) * (n.max(1) as f64);
                let optimal = (0..n).all(|j| {
                    free[j] || norms[j] == 0.0 || a.column(j).dot(&residual) / norms[j] <= tol
                });
                if optimal {
                    return (x, free.to_vec());
                }
            }
        }
    }
    nnls(a, y)
}

/// Non-negative least squares min ‖y − Ax‖ subject to x ≥ 0 (Lawson & Hanson's active-set
/// algorithm on the column-normalised A; least-squares sub-problems by SVD). Returns x and
/// which entries are free (in the passive set).
fn nnls(a: &DMatrix<f64>, y: &DVector<f64>) -> (DVector<f64>, Vec<bool>) {
    let n = a.ncols();
    let norms: Vec<f64> = (0..n).map(|j| a.column(j).norm()).collect();
    let mut an = a.clone();
    for (j, &nj) in norms.iter().enumerate() {
        if nj > 0.0 {
            an.column_mut(j).unscale_mut(nj);
        }
    }
    let mut x = DVector::zeros(n);
    let mut passive = vec![false; n];
    let tol = 1e-13 * (1.0 + y.norm()) * (n.max(1) as f64);
    let sub_solve = |passive: &[bool]| -> DVector<f64> {
        let cols: Vec<usize> = (0..n).filter(|&j| passive[j]).collect();
        let mut sub = DMatrix::zeros(an.nrows(), cols.len());
        for (k, &j) in cols.iter().enumerate() {
            sub.set_column(k, &an.column(j));
        }
        let sol = svd(sub)
            .and_then(|d| d.solve(y, 1e-14).ok())
            .unwrap_or_else(|| DVector::zeros(cols.len()));
        let mut s = DVector::zeros(n);
        for (k, &j) in cols.iter().enumerate() {
            s[j] = sol[k];
        }
        s
    };
    let mut outer = 0;
    loop {
        let w = an.transpose() * (y - &an * &x);
        let pick = (0..n)
            .filter(|&j| !passive[j] && norms[j] > 0.0 && w[j] > tol)
            .max_by(|&i, &j| w[i].total_cmp(&w[j]).then(j.cmp(&i)));
        let Some(t) = pick else { break };
        outer += 1;
        if outer > 3 * n + 3 {
            break;
        }
        passive[t] = true;
        let mut inner = 0;
        loop {
            let s = sub_solve(&passive);
            if (0..n).all(|j| !passive[j] || s[j] > 0.0) {
                x = s;
                break;
            }
            inner += 1;
            // Step from x towards s until the first passive entry reaches 0; it leaves the
            // passive set (with any other that reached 0).
            let mut alpha = f64::INFINITY;
            let mut leaving = usize::MAX;
            for j in 0..n {
                if passive[j] && s[j] <= 0.0 {
                    let denom = x[j] - s[j];
                    let ratio = if denom > 0.0 { x[j] / denom } else { 0.0 };
                    if ratio < alpha {
                        alpha = ratio;
                        leaving = j;
                    }
                }
            }
            for j in 0..n {
                x[j] += alpha * (s[j] - x[j]);
            }
            x[leaving] = 0.0;
            for j in 0..n {
                if passive[j] && x[j] <= 0.0 {
                    passive[j] = false;
                    x[j] = 0.0;
                }
            }
            if inner > 3 * n + 3 {
                break;
            }
        }
    }
    for (j, &nj) in norms.iter().enumerate() {
        if nj > 0.0 {
            x[j] /= nj;
        }
        if !passive[j] {
            x[j] = 0.0;
        }
    }
    (x, passive)
}

impl Weight {
    /// W^{1/2} v.
    fn apply_vector(&self, v: &DVector<f64>) -> DVector<f64> {
        match self {
            Weight::Diagonal(w) => {
                DVector::from_iterator(v.len(), v.iter().zip(w).map(|(a, b)| a * b))
            }
            Weight::Full(l) => l * v,
        }
    }

    /// W^{1/2} M.
    fn apply_matrix(&self, m: &DMatrix<f64>) -> DMatrix<f64> {
        match self {
            Weight::Diagonal(w) => {
                let mut out = m.clone();
                for (i, wi) in w.iter().enumerate() {
                    out.row_mut(i).scale_mut(*wi);
                }
                out
            }
            Weight::Full(l) => l * m,
        }
    }
}

// ---------------------------------------------------------------------------------------
// Levenberg–Marquardt.

struct LmResult {
    u: Vec<f64>,
    objective: f64,
    iterations: usize,
    gradient_norm: f64,
    converged: bool,
    stop: StopReason,
}

/// Minimises ‖r(u)‖² from `u0` (see the module documentation for the algorithm and the
/// stopping rules).
fn levenberg_marquardt(problem: &dyn Residuals, u0: &[f64], options: &FitOptions) -> LmResult {
    let p = u0.len();
    let mut u = u0.to_vec();
    problem.clamp(&mut u);
    let (mut r, first_jacobian) = problem.eval(&u, true);
    let mut jac = first_jacobian.expect("jacobian");
    let mut s = r.norm_squared();
    let mut scale = vec![0.0f64; p];
    let mut lambda = -1.0;
    let mut growth = 2.0;
    let mut small_decreases = 0;
    let mut iterations = 0;
    let loose = 1e-5;
    let (stop, gradient_norm) = loop {
        let gnorm = if p == 0 {
            0.0
        } else {
            (2.0 * jac.transpose() * &r).amax()
        };
        if !gnorm.is_finite() {
            break (StopReason::NoDescent, gnorm);
        }
        if gnorm <= options.gradient_tolerance * s.max(1.0) {
            break (StopReason::Gradient, gnorm);
        }
        if iterations >= options.max_iterations {
            break (StopReason::MaxIterations, gnorm);
        }
        iterations += 1;
        // MINPACK scaling: running maximum of the column norms.
        for (k, d) in scale.iter_mut().enumerate() {
            *d = d.max(jac.column(k).norm());
        }
        let d: Vec<f64> = scale
            .iter()
            .map(|&v| if v > 0.0 && v.is_finite() { v } else { 1.0 })
            .collect();
        let mut js = jac.clone();
        for (k, dk) in d.iter().enumerate() {
            js.column_mut(k).unscale_mut(*dk);
        }
        let Some(decomposition) = svd(js) else {
            break (StopReason::NoDescent, gnorm);
        };
        let (uu, vt) = (decomposition.u.expect("u"), decomposition.v_t.expect("v_t"));
        let sv = decomposition.singular_values;
        let utr = uu.transpose() * &r;
        let max_sv2 = sv.iter().fold(0.0f64, |a, &x| a.max(x * x));
        if lambda < 0.0 {
            lambda = 1e-3 * max_sv2.max(f64::MIN_POSITIVE);
        }
        let mut accepted = false;
        let mut tiny_step = false;
        while !accepted {
            // Scaled step z = −V diag(σ/(σ² + λ)) Uᵀr; δ = D⁻¹ z.
            let coef = DVector::from_iterator(
                sv.len(),
                sv.iter()
                    .zip(utr.iter())
                    .map(|(&sig, &b)| -sig / (sig * sig + lambda) * b),
            );
            let z = vt.transpose() * coef;
            let mut delta: Vec<f64> = z.iter().zip(&d).map(|(zi, di)| zi / di).collect();
            let predicted: f64 = sv
                .iter()
                .zip(utr.iter())
                .map(|(&sig, &b)| {
                    let f = lambda / (sig * sig + lambda);
                    b * b * (1.0 - f * f)
                })
                .sum();
            let step_norm = delta.iter().fold(0.0f64, |a, x| a.max(x.abs()));
            let u_norm = u.iter().fold(0.0f64, |a, x| a.max(x.abs()));
            if step_norm <= 1e-12 * (1.0 + u_norm) {
                tiny_step = true;
                break;
            }
            // Geodesic acceleration (Transtrum & Sethna): the second-order correction
            // δ₂ = −½ (JᵀJ + λD²)⁻¹ Jᵀ r_vv, with r_vv ≈ (2/h)[(r(u + hδ) − r(u))/h − Jδ] the
            // directional second derivative along δ, kept when ‖Dδ₂‖ ≤ 0.375 ‖Dδ‖; it lets
            // steps follow curved valleys.
            {
                let h = 0.1;
                let mut probe: Vec<f64> = u.iter().zip(&delta).map(|(a, b)| a + h * b).collect();
                problem.clamp(&mut probe);
                let (r_h, _) = problem.eval(&probe, false);
                let jd = &jac * DVector::from_column_slice(&delta);
                let r_vv = (r_h - &r - h * jd) * (2.0 / (h * h));
                if r_vv.iter().all(|x| x.is_finite()) {
                    let b2 = uu.transpose() * r_vv;
                    let coef2 = DVector::from_iterator(
                        sv.len(),
                        sv.iter()
                            .zip(b2.iter())
                            .map(|(&sig, &b)| -0.5 * sig / (sig * sig + lambda) * b),
                    );
                    let z2 = vt.transpose() * coef2;
                    if z2.norm() <= 0.375 * z.norm() {
                        for ((dk, z2k), dd) in delta.iter_mut().zip(z2.iter()).zip(&d) {
                            *dk += z2k / dd;
                        }
                    }
                }
            }
            let mut trial: Vec<f64> = u.iter().zip(&delta).map(|(a, b)| a + b).collect();
            problem.clamp(&mut trial);
            let (r_new, _) = problem.eval(&trial, false);
            let s_new = r_new.norm_squared();
            let rho = if predicted > 0.0 {
                (s - s_new) / predicted
            } else {
                -1.0
            };
            if s_new.is_finite() && s_new < s && rho > 0.0 {
                let decrease = s - s_new;
                u = trial;
                let (r_acc, jac_acc) = problem.eval(&u, true);
                r = r_acc;
                jac = jac_acc.expect("jacobian");
                s = r.norm_squared();
                lambda *= (1.0f64 / 3.0).max(1.0 - (2.0 * rho - 1.0).powi(3));
                growth = 2.0;
                accepted = true;
                if decrease <= 1e-15 * s {
                    small_decreases += 1;
                } else {
                    small_decreases = 0;
                }
            } else {
                lambda *= growth;
                growth *= 2.0;
                if !lambda.is_finite() || lambda > 1e20 * max_sv2.max(f64::MIN_POSITIVE) {
                    break;
                }
            }
        }
        if tiny_step || !accepted || small_decreases >= 3 {
            let gnorm = (2.0 * jac.transpose() * &r).amax();
            let reason = if tiny_step {
                StopReason::SmallStep
            } else if !accepted {
                StopReason::NoDescent
            } else {
                StopReason::SmallDecrease
            };
            break (reason, gnorm);
        }
    };
    let converged = match stop {
        StopReason::Gradient => true,
        StopReason::MaxIterations => false,
        _ => gradient_norm <= loose * s.max(1.0),
    };
    LmResult {
        u,
        objective: s,
        iterations,
        gradient_norm,
        converged,
        stop,
    }
}

/// Thin SVD with an iteration limit; `None` for non-finite input or no convergence (which
/// nalgebra's unbounded `svd` would turn into an endless loop).
fn svd(m: DMatrix<f64>) -> Option<nalgebra::SVD<f64, nalgebra::Dyn, nalgebra::Dyn>> {
    if m.iter().any(|x| !x.is_finite()) {
        return None;
    }
    m.try_svd(true, true, f64::EPSILON, 10_000)
}

/// W^{1/2} of a symmetric positive semi-definite W (eigenvalues below 1e-14 of the largest
/// set to 0).
fn symmetric_sqrt(w: &DMatrix<f64>) -> DMatrix<f64> {
    let sym = (w + w.transpose()) * 0.5;
    let eig = SymmetricEigen::new(sym);
    let max = eig.eigenvalues.iter().fold(0.0f64, |a, &x| a.max(x));
    let root = eig
        .eigenvalues
        .map(|x| if x > 1e-14 * max { x.sqrt() } else { 0.0 });
    &eig.eigenvectors * DMatrix::from_diagonal(&root) * eig.eigenvectors.transpose()
}

/// Pseudo-inverse of a square matrix by SVD (singular values below 1e-12 of the largest
/// treated as 0).
pub(crate) fn pseudo_inverse(m: &DMatrix<f64>) -> DMatrix<f64> {
    let Some(svd) = svd(m.clone()) else {
        return DMatrix::from_element(m.ncols(), m.nrows(), f64::NAN);
    };
    let max = svd.singular_values.iter().fold(0.0f64, |a, &x| a.max(x));
    let inv = svd
        .singular_values
        .map(|x| if x > 1e-12 * max { 1.0 / x } else { 0.0 });
    svd.v_t.expect("v_t").transpose() * DMatrix::from_diagonal(&inv) * svd.u.expect("u").transpose()
}

/// Jacobi scaling S = diag(1/√M_kk) (1 where M_kk is 0 or not finite).
pub(crate) fn jacobi_scaling(m: &DMatrix<f64>) -> DVector<f64> {
    DVector::from_iterator(
        m.nrows(),
        (0..m.nrows()).map(|k| {
            let d = m[(k, k)].abs();
            if d > 0.0 && d.is_finite() {
                1.0 / d.sqrt()
            } else {
                1.0
            }
        }),
    )
}

// ---------------------------------------------------------------------------------------
// Inference.

fn inference_data(
    processes: &[Process],
    data: &WvData,
    v: &DMatrix<f64>,
    ci: CiOptions,
) -> Result<Inference, GmwmError> {
    if v.nrows() != data.len() || v.ncols() != data.len() {
        return Err(GmwmError::CovarianceShape {
            expected: data.len(),
            got: v.nrows(),
        });
    }
    let a = natural_jacobian(processes, data);
    let omega = data.omega();
    // ΩA: scale rows.
    let mut oa = a.clone();
    for (i, o) in omega.iter().enumerate() {
        oa.row_mut(i).scale_mut(*o);
    }
    let b = a.transpose() * &oa;
    let s = jacobi_scaling(&b);
    let sm = DMatrix::from_diagonal(&s);
    let b_inv = &sm * pseudo_inverse(&(&sm * &b * &sm)) * &sm;
    let meat = oa.transpose() * v * &oa;
    let cov = &b_inv * meat * &b_inv;
    let cov = (&cov + cov.transpose()) * 0.5;
    let z = ci.z();
    let mut parameters = Vec::new();
    let mut k = 0;
    for (c, q) in processes.iter().enumerate() {
        let entries: Vec<(&str, f64, bool)> = match *q {
            // (name, value, logit-scaled)
            Process::Ar1 { phi, sigma2 } => vec![("phi", phi, true), ("sigma2", sigma2, false)],
            Process::WhiteNoise { sigma2 } => vec![("sigma2", sigma2, false)],
            Process::Quantization { q2 } => vec![("q2", q2, false)],
            Process::RandomWalk { gamma2 } => vec![("gamma2", gamma2, false)],
            Process::Drift { omega } => vec![("omega", omega, false)],
        };
        for (name, value, logit) in entries {
            let se = cov[(k, k)].max(0.0).sqrt();
            let (lo, hi) = match ci.convention {
                CiConvention::Simts => (value - z * se, value + z * se),
                CiConvention::Correct if logit => {
                    let u = (value / (1.0 - value)).ln();
                    let se_u = se / (value * (1.0 - value));
                    (logistic(u - z * se_u), logistic(u + z * se_u))
                }
                CiConvention::Correct => log_wald(value, se, z),
            };
            parameters.push(ParameterEstimate {
                component: c,
                kind: q.kind(),
                name: name.to_owned(),
                value,
                se,
                ci_low: lo,
                ci_high: hi,
            });
            k += 1;
        }
    }
    Ok(Inference {
        covariance: cov,
        parameters,
        ci,
    })
}

/// value·exp(∓z·SE/value): the Wald interval of ln(value), for positive values.
/// A zero estimate (a collapsed component) gets [0, z·SE].
fn log_wald(value: f64, se: f64, z: f64) -> (f64, f64) {
    if value <= 0.0 {
        return (0.0, z * se);
    }
    let rel = se / value;
    (value * (-z * rel).exp(), value * (z * rel).exp())
}

fn physical_estimates(
    processes: &[Process],
    inference: &Inference,
    dt: f64,
) -> Vec<PhysicalEstimate> {
    let z = inference.ci.z();
    let mut out = Vec::new();
    let mut k = 0;
    for (c, q) in processes.iter().enumerate() {
        let np = n_params(q.kind());
        let block = inference.covariance.view((k, k), (np, np)).clone_owned();
        let natural = &inference.parameters[k..k + np];
        // The process with its first (or only) parameter at a given value.
        let with_first = |v: f64| match *q {
            Process::Ar1 { sigma2, .. } => Process::Ar1 { phi: v, sigma2 },
            Process::WhiteNoise { .. } => Process::WhiteNoise { sigma2: v },
            Process::Quantization { .. } => Process::Quantization { q2: v },
            Process::RandomWalk { .. } => Process::RandomWalk { gamma2: v },
            Process::Drift { .. } => Process::Drift { omega: v },
        };
        for (i, param) in q.physical(dt).into_iter().enumerate() {
            let value = param.value_si;
            // Gradient of the physical value with respect to the component's parameters.
            let grad: Vec<f64> = match (*q, param.symbol) {
                (Process::WhiteNoise { sigma2: v }, _)
                | (Process::Quantization { q2: v }, _)
                | (Process::RandomWalk { gamma2: v }, _) => vec![value / (2.0 * v)],
                (Process::Drift { .. }, _) => vec![1.0 / dt],
                (Process::Ar1 { phi, .. }, "β") => vec![-1.0 / (phi * dt), 0.0],
                (Process::Ar1 { phi, .. }, "τ_c") => vec![value * value / (phi * dt), 0.0],
                (Process::Ar1 { phi, sigma2 }, _) => vec![
                    value * phi / ((1.0 - phi) * (1.0 + phi)),
                    value / (2.0 * sigma2),
                ],
            };
            let g = DVector::from_vec(grad);
            let mut se = g.dot(&(&block * &g)).max(0.0).sqrt();
            let depends_on_first_only = !(q.kind() == ProcessKind::GM && param.symbol == "σ_GM");
            let (lo, hi) = match inference.ci.convention {
                CiConvention::Simts => (value - z * se, value + z * se),
                CiConvention::Correct if depends_on_first_only => {
                    // A monotone function of one parameter: map that parameter's interval.
                    let at = |v: f64| with_first(v).physical(dt)[i].value_si;
                    let (a, b) = (at(natural[0].ci_low), at(natural[0].ci_high));
                    (a.min(b), a.max(b))
                }
                CiConvention::Correct => {
                    if value > 0.0 {
                        log_wald(value, se, z)
                    } else {
                        // Collapsed: σ_GM at the upper bound of σ².
                        let upper = match *q {
                            Process::Ar1 { phi, .. } => Process::Ar1 {
                                phi,
                                sigma2: natural[1].ci_high,
                            },
                            _ => unreachable!(),
                        };
                        (0.0, upper.physical(dt)[i].value_si)
                    }
                }
            };
            if !se.is_finite() {
                // The delta method breaks down at a zero estimate of a square root: use the
                // half-width of the interval instead.
                se = (hi - lo) / (2.0 * z);
            }
            out.push(PhysicalEstimate {
                component: c,
                kind: q.kind(),
                param,
                se,
                ci_low: lo,
                ci_high: hi,
            });
        }
        k += np;
    }
    out
}

// ---------------------------------------------------------------------------------------
// Starting values.

/// The Haar WV of a Gauss-Markov process peaks near τ ≈ 3.8 τ_c: its Allan variance peaks
/// at T ≈ 1.89 τ_c and AVar(T) = 2ν²(2T).
const WV_PEAK_PER_TAU_C: f64 = 3.78;

/// Data-implied levels of the non-GM processes (each as if it alone explained the WV where
/// it dominates).
struct Levels {
    wn: f64,
    qn: f64,
    rw: f64,
    dr: f64,
}

fn data_levels(data: &WvData) -> Levels {
    let (t, v) = (&data.distinct, &data.curve);
    let last = t.len().saturating_sub(3);
    let min_over = |f: &dyn Fn(f64, f64) -> f64| {
        (last..t.len())
            .map(|j| f(t[j], v[j]))
            .fold(f64::INFINITY, f64::min)
    };
    Levels {
        wn: v[0] * t[0],
        qn: v[0] * t[0] * t[0] / 6.0,
        rw: min_over(&|t, v| 12.0 * v * t / (t * t + 2.0)),
        dr: min_over(&|t, v| 4.0 * v.sqrt() / t),
    }
}

/// ν̂ interpolated log-log at ln τ = `lt` (clamped to the scale range).
fn curve_at(data: &WvData, lt: f64) -> f64 {
    let t = &data.distinct;
    let v = &data.curve;
    if t.len() == 1 || lt <= t[0].ln() {
        return v[0];
    }
    for j in 1..t.len() {
        let (a, b) = (t[j - 1].ln(), t[j].ln());
        if lt <= b {
            let w = (lt - a) / (b - a);
            return (v[j - 1].ln() * (1.0 - w) + v[j].ln() * w).exp();
        }
    }
    v[v.len() - 1]
}

/// A GM (σ² = 1) whose Haar WV peaks at scale `tau` [samples].
pub(crate) fn gm_peaking_at(tau: f64) -> Process {
    gm_at(tau.ln(), 1.0)
}

/// A GM whose WV peaks at scale e^`lt` with value `level` there.
fn gm_at(lt: f64, level: f64) -> Process {
    let tau_peak = lt.exp().max(2.0);
    let b = (WV_PEAK_PER_TAU_C / tau_peak).min(20.0);
    let phi = (-b).exp();
    let unit = Process::Ar1 { phi, sigma2: 1.0 }.implied_wv(tau_peak);
    Process::Ar1 {
        phi,
        sigma2: level / unit,
    }
}

/// The non-GM processes of `kinds` at `fraction` of their data levels.
fn singles_at(kinds: &[ProcessKind], levels: &Levels, fraction: f64) -> Vec<Process> {
    kinds
        .iter()
        .filter_map(|&k| match k {
            ProcessKind::GM => None,
            ProcessKind::WN => Some(Process::WhiteNoise {
                sigma2: fraction * levels.wn,
            }),
            ProcessKind::QN => Some(Process::Quantization {
                q2: fraction * levels.qn,
            }),
            ProcessKind::RW => Some(Process::RandomWalk {
                gamma2: fraction * levels.rw,
            }),
            ProcessKind::DR => Some(Process::Drift {
                omega: fraction.sqrt() * levels.dr,
            }),
        })
        .collect()
}

/// Non-GM processes at `fraction` of their levels, then GMs one by one at the scale where
/// ν̂/ν is largest, filling the gap there.
fn peel_start(
    kinds: &[ProcessKind],
    data: &WvData,
    levels: &Levels,
    fraction: f64,
) -> Vec<Process> {
    let gms = kinds.iter().filter(|&&k| k == ProcessKind::GM).count();
    let mut processes = singles_at(kinds, levels, fraction);
    for _ in 0..gms {
        let nu = implied_total(&processes, data);
        let mut best = 0;
        let mut best_ratio = f64::NEG_INFINITY;
        for (j, (&v, &m)) in data.curve.iter().zip(&nu).enumerate() {
            let ratio = if m > 0.0 { v / m } else { f64::INFINITY };
            if ratio > best_ratio {
                best_ratio = ratio;
                best = j;
            }
        }
        let v = data.curve[best];
        let gap = (v - nu[best]).max(0.1 * v);
        processes.push(gm_at(data.distinct[best].ln(), gap));
    }
    processes
}

/// GM peaks at ln τ_1 + (i + phase)/k · (ln τ_J − ln τ_1), everything at `fraction` of the
/// data level.
fn spread_start(
    kinds: &[ProcessKind],
    data: &WvData,
    levels: &Levels,
    phase: f64,
    fraction: f64,
) -> Vec<Process> {
    let gms = kinds.iter().filter(|&&k| k == ProcessKind::GM).count();
    let (lo, hi) = (
        data.distinct[0].ln(),
        data.distinct[data.distinct.len() - 1].ln(),
    );
    let mut processes = singles_at(kinds, levels, fraction);
    for i in 0..gms {
        let lt = lo + (i as f64 + phase) / gms as f64 * (hi - lo);
        processes.push(gm_at(lt, fraction * curve_at(data, lt)));
    }
    processes
}

/// Stream id of the reference-style draws (distinct from the simulators' channel streams).
const DRAW_STREAM: u64 = 0x6d77_6d00;

/// The best of `draws` random parameter sets drawn as the reference's `guess_initial`
/// ("imu" model type) does, scored by Σ_j (1 − ν_j/ν̂_j)².
fn reference_start(
    kinds: &[ProcessKind],
    data: &WvData,
    draws: usize,
    seed: u64,
    index: u64,
) -> Vec<Process> {
    let mut rng = rng::stream(seed, DRAW_STREAM + index);
    let total: f64 = data.curve.iter().sum();
    let n = data.n.max(1) as f64;
    let levels = data_levels(data);
    let ranged = levels.dr.max(f64::MIN_POSITIVE);
    // Dominance rule on the first two levels: slopes (in log₂ per octave, halved).
    let (v1, lo2, hi2) = data.dominance;
    let s_hi = (hi2 / v1).log2() / 2.0;
    let s_lo = (lo2 / v1).log2() / 2.0;
    #[derive(PartialEq)]
    enum Dom {
        Qn,
        Ar1,
        Wn,
    }
    let dom = if s_hi.max(s_lo) < -0.5 {
        Dom::Qn
    } else if s_hi.min(s_lo) > -0.5 {
        Dom::Ar1
    } else {
        Dom::Wn
    };
    let only = kinds.len() == 1;
    let mut best: Option<(f64, Vec<Process>)> = None;
    let uniform =
        |rng: &mut rand_chacha::ChaCha8Rng, a: f64, b: f64| a + (b - a) * rng.random::<f64>();
    for _ in 0..draws.max(1) {
        let mut counter = match dom {
            Dom::Wn => 1,
            Dom::Qn if rng.random::<f64>() < 0.75 => 1,
            _ => 0,
        };
        let mut phi_prev = 0.0f64;
        let mut processes = Vec::with_capacity(kinds.len());
        for &kind in kinds {
            let p = match kind {
                ProcessKind::GM => {
                    counter += 1;
                    let (phi, sigma2) = if counter == 1 {
                        let u = uniform(&mut rng, 0.0, 1.0 / 3.0);
                        let phi = (1.0 - (1.0 - 3.0 * u).sqrt()) / 5.0;
                        let s = total * (1.0 - phi * phi);
                        (phi, uniform(&mut rng, 0.5 * s, s))
                    } else if counter == 2 {
                        let phi = uniform(&mut rng, phi_prev.max(0.9), 0.999995);
                        (
                            phi,
                            uniform(&mut rng, 0.0, 0.01 * total * (1.0 - phi * phi)),
                        )
                    } else {
                        let u = uniform(&mut rng, 0.0, 1.0 / 3.0);
                        let y = 1.0 - (1.0 - 3.0 * u).sqrt();
                        let phi = (0.999995 - phi_prev) * (1.0 - y) + phi_prev;
                        (
                            phi,
                            uniform(&mut rng, 0.0, 0.01 * total * (1.0 - phi * phi)),
                        )
                    };
                    phi_prev = phi;
                    Process::Ar1 { phi, sigma2 }
                }
                ProcessKind::WN => Process::WhiteNoise {
                    sigma2: if only || dom == Dom::Wn {
                        uniform(&mut rng, total / 2.0, total)
                    } else {
                        uniform(&mut rng, 1e-5 * total, 0.1 * total)
                    },
                },
                ProcessKind::QN => Process::Quantization {
                    q2: if only || dom == Dom::Qn {
                        uniform(&mut rng, total / 8.0, total / 3.0)
                    } else {
                        uniform(&mut rng, 5e-6 * total, total / 100.0)
                    },
                },
                ProcessKind::RW => Process::RandomWalk {
                    gamma2: uniform(&mut rng, 1e-5 * total / n, total / n),
                },
                ProcessKind::DR => Process::Drift {
                    omega: uniform(&mut rng, ranged / 100.0, ranged / 2.0),
                },
            };
            processes.push(p);
        }
        let nu = implied_total(&processes, data);
        let score: f64 = nu
            .iter()
            .zip(&data.curve)
            .map(|(m, v)| (1.0 - m / v).powi(2))
            .sum();
        if score.is_finite() && best.as_ref().is_none_or(|(b, _)| score < *b) {
            best = Some((score, processes));
        }
    }
    best.map_or_else(|| singles_at(kinds, &levels, 0.5), |(_, p)| p)
}

/// logit φ of the GMs of `processes` (canonical order).
fn gm_logits(processes: &[Process]) -> Vec<f64> {
    processes
        .iter()
        .filter_map(|p| match *p {
            Process::Ar1 { phi, .. } => Some(if phi <= 0.0 {
                -LOGIT_BOUND
            } else if phi >= 1.0 {
                LOGIT_BOUND
            } else {
                (phi / (1.0 - phi)).ln().clamp(-LOGIT_BOUND, LOGIT_BOUND)
            }),
            _ => None,
        })
        .collect()
}

/// logit φ of a GM whose Haar WV peaks at scale e^`lt` [samples].
fn logit_peaking_at(lt: f64) -> f64 {
    gm_logits(&[gm_at(lt, 1.0)])[0]
}

/// Greedy forward placement: GMs added one at a time, each at the best of a grid of peak
/// scales (every half octave of the data's scale range) given the ones already placed, and
/// the set re-optimised after each addition.
fn greedy_start(problem: &Projected, options: &FitOptions) -> Vec<f64> {
    let data = problem.data;
    let (lo, hi) = (
        data.distinct[0].ln(),
        data.distinct[data.distinct.len() - 1].ln(),
    );
    let steps = (2.0 * (hi - lo) / std::f64::consts::LN_2).round().max(1.0) as usize;
    let grid: Vec<f64> = (0..=steps)
        .map(|i| logit_peaking_at(lo + (hi - lo) * i as f64 / steps as f64))
        .collect();
    let singles: Vec<ProcessKind> = problem
        .kinds
        .iter()
        .copied()
        .filter(|&k| k != ProcessKind::GM)
        .collect();
    let mut placed: Vec<f64> = Vec::new();
    for i in 1..=problem.gms {
        let mut kinds = vec![ProcessKind::GM; i];
        kinds.extend(&singles);
        let sub = Projected::new(&kinds, data, problem.weight);
        let mut best = (f64::INFINITY, grid[0]);
        for &g in &grid {
            let mut u = placed.clone();
            u.push(g);
            let s = sub.eval(&u, false).0.norm_squared();
            if s < best.0 {
                best = (s, g);
            }
        }
        placed.push(best.1);
        placed = levenberg_marquardt(&sub, &placed, options).u;
    }
    placed
}

/// The generated starts (logit φ of the GMs), in the documented order, truncated to
/// `options.starts`.
fn generated_starts(problem: &Projected, options: &FitOptions) -> Vec<(StartKind, Vec<f64>)> {
    if options.starts == 0 {
        return Vec::new();
    }
    let (kinds, data) = (problem.kinds.as_slice(), problem.data);
    if problem.gms == 0 {
        // The fit is one exact non-negative least squares: one start is enough.
        return vec![(StartKind::Peel, Vec::new())];
    }
    let levels = data_levels(data);
    let recipe: [(StartKind, f64, f64); 8] = [
        (StartKind::Greedy, 0.0, 0.0),
        (StartKind::Peel, 0.0, 1.0),
        (StartKind::Spread, 0.5, 0.5),
        (StartKind::Reference, 0.0, 0.0),
        (StartKind::Peel, 0.0, 0.5),
        (StartKind::Spread, 0.25, 0.5),
        (StartKind::Spread, 0.75, 0.5),
        (StartKind::Reference, 0.0, 0.0),
    ];
    let mut out = Vec::with_capacity(options.starts);
    let mut reference_index = 0u64;
    let mut i = 0;
    while out.len() < options.starts {
        let (kind, phase, fraction) =
            recipe
                .get(i)
                .copied()
                .unwrap_or((StartKind::Reference, 0.0, 0.0));
        let u = match kind {
            StartKind::Greedy => greedy_start(problem, options),
            StartKind::Peel => gm_logits(&canonical_order(&peel_start(
                kinds, data, &levels, fraction,
            ))),
            StartKind::Spread => gm_logits(&canonical_order(&spread_start(
                kinds, data, &levels, phase, fraction,
            ))),
            StartKind::Reference | StartKind::Given => {
                reference_index += 1;
                gm_logits(&canonical_order(&reference_start(
                    kinds,
                    data,
                    options.draws_per_start,
                    options.seed,
                    reference_index - 1,
                )))
            }
        };
        out.push((kind, u));
        i += 1;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stochastic::wavelet::{LevelConvention, Tuning, max_levels};
    use crate::test_data::{data_file, read_columns, synthetic_wv, three_gm_truth};

    fn m(s: &str) -> Model {
        Model::parse(s).unwrap()
    }

    fn values(processes: &[Process]) -> Vec<f64> {
        processes
            .iter()
            .flat_map(|p| match *p {
                Process::Ar1 { phi, sigma2 } => vec![phi, sigma2],
                Process::WhiteNoise { sigma2: v }
                | Process::Quantization { q2: v }
                | Process::RandomWalk { gamma2: v }
                | Process::Drift { omega: v } => vec![v],
            })
            .collect()
    }

    #[test]
    fn noise_free_wv_is_fitted_exactly() {
        // The implied WV of a model as data: the fit must return the model (objective ≈ 0).
        for (model, truth) in [
            ("3GM+WN+RW", three_gm_truth()),
            (
                "WN+QN+RW+DR",
                vec![
                    Process::WhiteNoise { sigma2: 2e-6 },
                    Process::Quantization { q2: 1e-6 },
                    Process::RandomWalk { gamma2: 1e-12 },
                    Process::Drift { omega: 1e-9 },
                ],
            ),
            (
                "2GM",
                vec![
                    Process::Ar1 {
                        phi: 0.5,
                        sigma2: 1.0,
                    },
                    Process::Ar1 {
                        phi: 0.999,
                        sigma2: 1e-3,
                    },
                ],
            ),
        ] {
            let wv = synthetic_wv(&truth, 1 << 20, 20);
            let fit = fit(&m(model), &wv, &FitOptions::default()).unwrap();
            assert!(
                fit.objective < 1e-16,
                "{model}: objective {}",
                fit.objective
            );
            assert!(fit.optimiser.converged, "{model}");
            for (got, want) in values(&fit.processes)
                .iter()
                .zip(values(&sort_gms(truth.clone())))
            {
                assert!(
                    ((got - want) / want).abs() < 1e-6,
                    "{model}: {got:e} vs {want:e}"
                );
            }
            // The implied WV equals the data, per component as well.
            for (j, v) in wv.variance.iter().enumerate() {
                assert!(((fit.implied.total[j] - v) / v).abs() < 1e-8);
                let sum: f64 = fit.implied.components.iter().map(|c| c[j]).sum();
                assert!(((sum - fit.implied.total[j]) / v).abs() < 1e-14);
            }
        }
    }

    #[test]
    fn gms_are_sorted_by_correlation_time() {
        let wv = synthetic_wv(&three_gm_truth(), 1 << 20, 20);
        let fit = fit(&m("RW+3GM+WN"), &wv, &FitOptions::default()).unwrap();
        let phis: Vec<f64> = fit
            .processes
            .iter()
            .filter_map(|p| match *p {
                Process::Ar1 { phi, .. } => Some(phi),
                _ => None,
            })
            .collect();
        assert_eq!(phis.len(), 3);
        assert!(phis.windows(2).all(|w| w[0] <= w[1]), "{phis:?}");
        assert_eq!(fit.processes[3].kind(), ProcessKind::WN);
        assert_eq!(fit.processes[4].kind(), ProcessKind::RW);
        // Physical correlation times ascending.
        let tau_c: Vec<f64> = fit
            .physical(0.01)
            .iter()
            .filter(|p| p.param.symbol == "τ_c")
            .map(|p| p.param.value_si)
            .collect();
        assert!(
            (tau_c[0] - 0.1).abs() < 1e-6 && (tau_c[2] - 10.0).abs() < 1e-4,
            "{tau_c:?}"
        );
    }

    fn simulated_wv(processes: &[Process], n: usize, seed: u64) -> WaveletVariance {
        let x = simulate_model(processes, n, seed, 0);
        classical_wv(&x, max_levels(n, LevelConvention::Estimation), 0.05)
    }

    #[test]
    fn more_starts_never_increase_the_objective_and_fits_repeat_bit_for_bit() {
        let wv = simulated_wv(&three_gm_truth(), 1 << 18, 3);
        let model = m("4GM+WN+RW");
        let mut previous = f64::INFINITY;
        for starts in 1..=16 {
            let options = FitOptions {
                starts,
                ..FitOptions::default()
            };
            let fit = fit(&model, &wv, &options).unwrap();
            assert!(
                fit.objective <= previous,
                "{starts} starts: {} > {previous}",
                fit.objective
            );
            previous = fit.objective;
        }
        let a = fit(&model, &wv, &FitOptions::default()).unwrap();
        let b = fit(&model, &wv, &FitOptions::default()).unwrap();
        assert_eq!(format!("{a:?}"), format!("{b:?}"));
        // The objective is what `evaluate` says for the fitted processes, bit for bit.
        let e = evaluate(&a.processes, std::slice::from_ref(&wv)).unwrap();
        assert_eq!(e.objective.to_bits(), a.objective.to_bits());
        assert_eq!(e.implied, a.implied);
    }

    #[test]
    fn given_starts_can_only_help() {
        // Starting from the truth too: the result is at least as good as the truth.
        let truth = three_gm_truth();
        let wv = simulated_wv(&truth, 1 << 18, 9);
        let at_truth = evaluate(&truth, std::slice::from_ref(&wv))
            .unwrap()
            .objective;
        let data = WvData::new(&wv).unwrap();
        let options = FitOptions {
            starts: 0,
            ..FitOptions::default()
        };
        let fit = fit_data(
            &m("3GM+WN+RW"),
            &data,
            &options,
            std::slice::from_ref(&truth),
        )
        .unwrap();
        assert!(fit.objective <= at_truth);
        assert_eq!(fit.optimiser.start_kind, StartKind::Given);
        // Errors: a start of another model, and no start at all.
        assert!(matches!(
            fit_data(
                &m("2GM+WN+RW"),
                &data,
                &options,
                std::slice::from_ref(&truth)
            ),
            Err(GmwmError::ProcessMismatch { .. })
        ));
        assert_eq!(
            fit_data(&m("GM"), &data, &options, &[]).unwrap_err(),
            GmwmError::NoStarts
        );
    }

    #[test]
    fn errors() {
        let wv = synthetic_wv(&[Process::WhiteNoise { sigma2: 1.0 }], 64, 4);
        assert!(matches!(
            fit(&m("2GM+WN"), &wv, &FitOptions::default()),
            Err(GmwmError::Model(ModelError::NotIdentifiable { .. }))
        ));
        let mut bad = wv.clone();
        bad.ci_high[2] = bad.ci_low[2];
        assert!(matches!(
            fit(&m("WN"), &bad, &FitOptions::default()),
            Err(GmwmError::InvalidLevel { level: 3, .. })
        ));
        assert_eq!(
            fit_replicates(&m("WN"), &[], &FitOptions::default()).unwrap_err(),
            GmwmError::NoData
        );
        let data = WvData::new(&wv).unwrap();
        assert!(matches!(
            inference(&[], &data, &DMatrix::zeros(3, 3), CiOptions::default()),
            Err(GmwmError::CovarianceShape {
                expected: 4,
                got: 3
            })
        ));
    }

    #[test]
    fn nnls_solves_constrained_least_squares() {
        // y = A·(1, 0, 2) + a residual pushing the second coefficient negative.
        let a = DMatrix::from_row_slice(
            4,
            3,
            &[
                1.0, 0.5, 0.0, //
                0.0, 1.0, 1.0, //
                1.0, 0.0, 1.0, //
                0.5, 1.0, 0.0,
            ],
        );
        let y = &a * DVector::from_column_slice(&[1.0, 0.0, 2.0])
            - DVector::from_column_slice(&[0.1, 0.3, 0.0, 0.4]);
        let (x, free) = nnls(&a, &y);
        assert!(x.iter().all(|&v| v >= 0.0));
        assert_eq!(free, vec![true, false, true]);
        // KKT: the gradient Aᵀ(y − Ax) is 0 on the free set and ≤ 0 on the bound one.
        let w = a.transpose() * (&y - &a * &x);
        assert!(
            w[0].abs() < 1e-12 && w[2].abs() < 1e-12 && w[1] < 0.0,
            "{w}"
        );
        // Unconstrained case: the ordinary least-squares solution.
        let y = &a * DVector::from_column_slice(&[1.0, 2.0, 3.0]);
        let (x, free) = nnls(&a, &y);
        assert!(free.iter().all(|&f| f));
        assert!((x - DVector::from_column_slice(&[1.0, 2.0, 3.0])).amax() < 1e-12);
    }

    #[test]
    fn multi_replicate_objective_is_stacked() {
        let truth = three_gm_truth();
        let wv_a = simulated_wv(&truth, 1 << 17, 1);
        let wv_b = simulated_wv(&truth, 1 << 16, 2); // shorter: one level fewer
        let model = m("3GM+WN+RW");
        let joint = fit_replicates(
            &model,
            &[wv_a.clone(), wv_b.clone()],
            &FitOptions::default(),
        )
        .unwrap();
        assert_eq!(joint.replicates, 2);
        let e_a = evaluate(&joint.processes, std::slice::from_ref(&wv_a))
            .unwrap()
            .objective;
        let e_b = evaluate(&joint.processes, std::slice::from_ref(&wv_b))
            .unwrap()
            .objective;
        assert!((joint.objective - (e_a + e_b)).abs() <= 1e-12 * joint.objective);
        // Implied WV at the union of the scales.
        assert_eq!(joint.implied.scales.len(), wv_a.len());
        // The same data twice: the same fit as once, with twice the objective.
        let once = fit(&model, &wv_a, &FitOptions::default()).unwrap();
        let twice = fit_replicates(
            &model,
            &[wv_a.clone(), wv_a.clone()],
            &FitOptions::default(),
        )
        .unwrap();
        assert!((twice.objective - 2.0 * once.objective).abs() <= 1e-8 * once.objective);
        for (a, b) in values(&once.processes).iter().zip(values(&twice.processes)) {
            assert!((a - b).abs() <= 1e-4 * a.abs().max(b.abs()), "{a} vs {b}");
        }
        // Its standard errors shrink by about √2.
        let se_once = once.inference.parameters[6].se;
        let se_twice = twice.inference.parameters[6].se;
        assert!(
            (se_once / se_twice - 2f64.sqrt()).abs() < 0.05,
            "{se_once} {se_twice}"
        );
    }

    #[test]
    fn intervals_and_delta_method() {
        let truth = three_gm_truth();
        let wv = simulated_wv(&truth, 1 << 18, 4);
        let model = m("3GM+WN+RW");
        let fit = fit(&model, &wv, &FitOptions::default()).unwrap();
        let z = 1.959_963_984_540_054;
        assert!((fit.inference.ci.z() - z).abs() < 1e-12);
        for p in &fit.inference.parameters {
            assert!(
                p.se > 0.0 && p.ci_low <= p.value && p.value <= p.ci_high,
                "{p:?}"
            );
            // Wald on the optimiser's scale: ln(hi/value) = z·SE/value for variances.
            if p.name != "phi" {
                assert!(((p.ci_high / p.value).ln() - z * p.se / p.value).abs() < 1e-12);
            } else {
                assert!(p.ci_high < 1.0 && p.ci_low > 0.0);
            }
        }
        let dt = 0.01;
        let physical = fit.physical(dt);
        assert_eq!(physical.len(), 3 * 3 + 2);
        // Delta method against central differences of the catalogue's conversion.
        let cov = &fit.inference.covariance;
        for est in &physical {
            let c = est.component;
            let k: usize = fit.processes[..c].iter().map(|q| n_params(q.kind())).sum();
            let np = n_params(fit.processes[c].kind());
            let value_at = |delta: &[f64]| {
                let mut v = values(&fit.processes[c..=c]);
                for (vi, d) in v.iter_mut().zip(delta) {
                    *vi += d;
                }
                let q = match fit.processes[c] {
                    Process::Ar1 { .. } => Process::Ar1 {
                        phi: v[0],
                        sigma2: v[1],
                    },
                    Process::WhiteNoise { .. } => Process::WhiteNoise { sigma2: v[0] },
                    Process::RandomWalk { .. } => Process::RandomWalk { gamma2: v[0] },
                    _ => unreachable!(),
                };
                q.physical(dt)
                    .into_iter()
                    .find(|x| x.symbol == est.param.symbol)
                    .unwrap()
                    .value_si
            };
            let mut grad = Vec::new();
            for i in 0..np {
                let h = 1e-6
                    * values(&fit.processes[c..=c])[i].abs().max(1e-12)
                    * if i == 0 && np == 2 { 1e-3 } else { 1.0 };
                let mut plus = vec![0.0; np];
                plus[i] = h;
                let mut minus = vec![0.0; np];
                minus[i] = -h;
                grad.push((value_at(&plus) - value_at(&minus)) / (2.0 * h));
            }
            let g = DVector::from_vec(grad);
            let block = cov.view((k, k), (np, np)).clone_owned();
            let se = g.dot(&(&block * &g)).sqrt();
            assert!(
                (se - est.se).abs() <= 1e-5 * est.se,
                "{}: {se} vs {}",
                est.param.symbol,
                est.se
            );
            assert!(est.ci_low <= est.param.value_si && est.param.value_si <= est.ci_high);
        }
        // β's interval is the image of φ's.
        let phi0 = &fit.inference.parameters[0];
        let beta0 = physical.iter().find(|p| p.param.symbol == "β").unwrap();
        assert!((beta0.ci_low - (-phi0.ci_high.ln() / dt)).abs() < 1e-12 * beta0.ci_low);
        // The reference's convention: symmetric natural-scale intervals with z_{0.95}.
        let simts = inference(
            &fit.processes,
            &WvData::new(&wv).unwrap(),
            &WvData::new(&wv).unwrap().interval_covariance(),
            CiOptions {
                level: 0.95,
                convention: CiConvention::Simts,
            },
        )
        .unwrap();
        for (a, b) in simts.parameters.iter().zip(&fit.inference.parameters) {
            assert_eq!(a.se, b.se);
            assert!(
                (a.ci_high - a.value - 1.644_853_626_951_472_2 * a.se).abs()
                    <= 1e-12 * a.value.abs().max(a.se)
            );
        }
    }

    #[test]
    fn bootstrap_covariance_is_seeded() {
        let truth = [
            Process::WhiteNoise { sigma2: 1.0 },
            Process::Ar1 {
                phi: 0.9,
                sigma2: 0.1,
            },
        ];
        let wv = simulated_wv(&truth, 1 << 12, 1);
        let a = bootstrap_wv_covariance(&truth, &wv, 20, 5);
        let b = bootstrap_wv_covariance(&truth, &wv, 20, 5);
        let c = bootstrap_wv_covariance(&truth, &wv, 20, 6);
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert_eq!(a.nrows(), wv.len());
        // Symmetric with a positive diagonal; level 1's variance ≈ 2ν²/M-ish (order check).
        assert_eq!(a, a.transpose());
        assert!((0..wv.len()).all(|j| a[(j, j)] > 0.0));
    }

    /// Coverage of the 95 % intervals over seeded replications of known models.
    fn coverage(
        truth: &[Process],
        model: &str,
        n: usize,
        replications: u64,
    ) -> (Vec<usize>, usize) {
        let model = m(model);
        let truth_values = values(&sort_gms(truth.to_vec()));
        let fits: Vec<GmwmFit> = (0..replications)
            .into_par_iter()
            .map(|seed| {
                fit(
                    &model,
                    &simulated_wv(truth, n, 1000 + seed),
                    &FitOptions::default(),
                )
                .unwrap()
            })
            .collect();
        let mut covered = vec![0; truth_values.len()];
        let mut converged = 0;
        for f in &fits {
            converged += usize::from(f.optimiser.converged);
            for (k, p) in f.inference.parameters.iter().enumerate() {
                covered[k] +=
                    usize::from(p.ci_low <= truth_values[k] && truth_values[k] <= p.ci_high);
            }
        }
        (covered, converged)
    }

    #[test]
    fn recovery_three_gm_wn_rw_coverage() {
        // 3GM+WN+RW at 100 Hz, τ_c = 0.1, 1, 10 s, N = 2^20, 40 replications.
        let reps = 40;
        let (covered, converged) = coverage(&three_gm_truth(), "3GM+WN+RW", 1 << 20, reps);
        eprintln!(
            "3GM+WN+RW coverage of 95 % intervals over {reps}: {covered:?}, converged {converged}"
        );
        assert_eq!(converged, reps as usize);
        assert!(
            covered.iter().all(|&c| c * 10 >= 9 * reps as usize),
            "{covered:?}"
        );
    }

    #[test]
    fn recovery_qn_wn_rw_dr_coverage() {
        let truth = [
            Process::WhiteNoise { sigma2: 1.0 },
            Process::Quantization { q2: 0.5 },
            Process::RandomWalk { gamma2: 1e-6 },
            Process::Drift { omega: 1e-5 },
        ];
        let reps = 40;
        let (covered, converged) = coverage(&truth, "QN+WN+RW+DR", 1 << 18, reps);
        eprintln!(
            "QN+WN+RW+DR coverage of 95 % intervals over {reps}: {covered:?}, converged {converged}"
        );
        assert_eq!(converged, reps as usize);
        assert!(
            covered.iter().all(|&c| c * 10 >= 9 * reps as usize),
            "{covered:?}"
        );
    }

    fn cont_imu1(test: &str) -> Option<(WaveletVariance, WaveletVariance, WaveletVariance)> {
        let path = data_file(test, "static/mtig-contaminated/gyro_x.csv.gz")?;
        let x = read_columns(&path, &["gyro_x_rad_per_s"]).remove(0);
        let levels = max_levels(x.len(), LevelConvention::Estimation);
        assert_eq!(levels, 18);
        Some((
            classical_wv(&x, levels, 0.05),
            robust_wv(&x, levels, 0.05, 0.6, Tuning::Simts),
            robust_wv(&x, levels, 0.05, 0.6, Tuning::Correct),
        ))
    }

    /// The reference's published `cont.imu1` fits (SMAC-Group course, chapter 5): its
    /// estimates reproduce its objectives on our WV and Ω, and our fits go lower.
    #[test]
    fn beats_published_cont_imu1_objectives() {
        let Some((classical, robust, _)) = cont_imu1("beats_published_cont_imu1_objectives") else {
            return;
        };
        let ar = |phi, sigma2| Process::Ar1 { phi, sigma2 };
        let cases = [
            (
                &classical,
                "2GM",
                vec![
                    ar(9.939795e-01, 1.176002e-09),
                    ar(1.607737e-02, 3.154224e-05),
                ],
                4.2688,
            ),
            (
                &robust,
                "2GM",
                vec![
                    ar(9.946183e-01, 1.214890e-09),
                    ar(1.382817e-01, 2.199745e-05),
                ],
                4.5557,
            ),
            (
                &robust,
                "3GM",
                vec![
                    ar(9.582837e-01, 5.476432e-10),
                    ar(9.957771e-01, 8.927788e-10),
                    ar(1.385728e-01, 2.200131e-05),
                ],
                4.4208,
            ),
        ];
        for (wv, model, published, objective) in cases {
            let at_published = evaluate(&published, std::slice::from_ref(wv))
                .unwrap()
                .objective;
            // Printed to 4 decimals, from estimates printed to 7 digits.
            assert!(
                (at_published - objective).abs() < 1e-3,
                "{model}: {at_published}"
            );
            let ours = fit(&m(model), wv, &FitOptions::default()).unwrap();
            eprintln!(
                "cont.imu1 {model} ({:?}): reference {objective}, ours {:.6}",
                wv.kind, ours.objective
            );
            assert!(ours.objective < objective);
            assert!(ours.optimiser.converged);
        }
    }

    #[test]
    fn robust_fit_does_not_collapse_a_component() {
        let Some((classical, robust_simts, robust)) =
            cont_imu1("robust_fit_does_not_collapse_a_component")
        else {
            return;
        };
        let phis = |f: &GmwmFit| -> Vec<f64> {
            f.processes
                .iter()
                .filter_map(|p| match *p {
                    Process::Ar1 { phi, .. } => Some(phi),
                    _ => None,
                })
                .collect()
        };
        for model in ["2GM", "2GM+WN"] {
            let c = fit(&m(model), &classical, &FitOptions::default()).unwrap();
            let pc = phis(&c);
            // The outliers inflate the small scales: the classical fit spends an AR1 on them
            // as near-white noise.
            assert!(pc[0] < 0.02, "classical {model}: {pc:?}");
            for wv in [&robust, &robust_simts] {
                let r = fit(&m(model), wv, &FitOptions::default()).unwrap();
                let pr = phis(&r);
                eprintln!(
                    "{model}: classical φ {pc:?}, robust ({:?}) φ {pr:?}",
                    wv.kind
                );
                assert!(pr[0] > 0.1 && pr[1] > 0.99, "robust {model}: {pr:?}");
                for p in &r.processes[..2] {
                    let Process::Ar1 { sigma2, .. } = *p else {
                        unreachable!()
                    };
                    assert!(sigma2 > 0.0);
                }
            }
        }
    }

    /// Self-timing (not a timed assertion): `cargo test --release -- --ignored --nocapture
    /// timing_one_fit`.
    #[test]
    #[ignore]
    fn timing_one_fit() {
        let test = "timing_one_fit";
        let Some(path) = data_file(test, "static/adis16405/imu1.csv.gz") else {
            return;
        };
        let x: Vec<f64> = read_columns(&path, &["gyro_x_deg_per_s"])
            .remove(0)
            .into_iter()
            .map(f64::to_radians)
            .collect();
        let wv = classical_wv(&x, max_levels(x.len(), LevelConvention::Estimation), 0.05);
        for model in ["3GM+WN+RW", "5GM+WN+RW+DR"] {
            let mut times: Vec<f64> = (0..21)
                .map(|_| {
                    let start = std::time::Instant::now();
                    std::hint::black_box(fit(&m(model), &wv, &FitOptions::default()).unwrap());
                    start.elapsed().as_secs_f64() * 1e3
                })
                .collect();
            times.sort_by(f64::total_cmp);
            eprintln!(
                "{model} on 1e6 samples (J = {}): median {:.1} ms",
                wv.len(),
                times[10]
            );
        }
    }
}
