//! Haar wavelet variance (WV) of a time series: the classical MODWT estimator and a robust
//! M-estimator (Tukey biweight), each with a confidence interval per level, as computed by
//! the SMAC-Group R packages simts / gmwm / wv (see `../shared/notes/gmwm-wv-av.md` §1–2).
//!
//! **Scales.** Level j ≥ 1 has scale τ_j = 2^j samples, the length of the level-j Haar
//! MODWT wavelet filter (the packages' convention; Percival–Walden's "standardised scale" is
//! 2^{j−1}). The level-j coefficient at time t is
//! W_{j,t} = ½[Ȳ_t(m) − Ȳ_{t−m}(m)] with m = 2^{j−1} and Ȳ_t(m) the mean of x_{t−m+1..t}:
//! half the difference of two adjacent block means of length m.
//!
//! **Boundary.** Brick wall: only the coefficients whose filter lies inside the series are
//! kept, so level j has M_j = N − 2^j + 1 coefficients (t = 2^j − 1, …, N − 1, 0-based).
//!
//! **Units.** Variances and their bounds are in the squared unit of the input (u² if x is
//! in u); scales are in samples (divide by the sampling rate for seconds).
//!
//! **Cost.** The coefficients are produced by the Haar pyramid without periodic wrap-around:
//! V_0 = x, V_{j,t} = ½(V_{j−1,t} + V_{j−1,t−m}) and W_{j,t} = ½(V_{j−1,t} − V_{j−1,t−m}),
//! keeping only valid t. Every level is one streaming pass over ≤ N values, so J levels cost
//! O(N·J) = O(N log N) additions with no convolution. The recursion mixes only neighbouring
//! block means, so unlike prefix sums of x it does not lose precision when x has a large
//! mean or wanders (the published tables are matched to ≤ 1e-9 on raw accelerometer data
//! with a 1 g offset).

use serde::{Deserialize, Serialize};

use crate::stochastic::distributions::{chi2_quantile, normal_quantile};

/// Default 1 − confidence level of the intervals (95 % intervals), as in the packages.
pub const DEFAULT_ALPHA: f64 = 0.05;

/// Default efficiency of the robust estimator, as in the packages (`eff = 0.6`).
pub const DEFAULT_EFFICIENCY: f64 = 0.6;

/// How many levels J to use for a series of N samples.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum LevelConvention {
    /// J = ⌊log₂ N⌋: every level that has at least one brick-walled coefficient. Used for
    /// estimation by simts/gmwm (`gmwm()`, `wvar.imu`, bootstrappers, `rank_models`,
    /// `auto_imu`). The top level can have very few coefficients (M_J = N − 2^J + 1, which is
    /// 1 when N is a power of two) and an enormous interval.
    Estimation,
    /// J = ⌊log₂ N⌋ − 1: the default of `wv::wvar` and therefore of the published `*_wv`
    /// tables (e.g. J = 18 for N = 10⁶).
    WvTables,
}

/// The number of levels J for a series of `n` samples under `convention` (0 if n < 2, or if
/// n < 4 for [`LevelConvention::WvTables`]).
pub fn max_levels(n: usize, convention: LevelConvention) -> u32 {
    if n == 0 {
        return 0;
    }
    let floor_log2 = n.ilog2();
    match convention {
        LevelConvention::Estimation => floor_log2,
        LevelConvention::WvTables => floor_log2.saturating_sub(1),
    }
}

/// How the tuning constant c of the robust (biweight) estimator is chosen from the requested
/// efficiency.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Tuning {
    /// The statistically correct constant: c solves eff(c) = `eff`, where eff(c) = M(c)²/(2Q(c))
    /// is the asymptotic efficiency at the Gaussian of the biweight *scale* M-estimator used
    /// here (the Huber "proposal 2" equation mean ψ_c(W/σ)² = E_Φ ψ_c(Z)², see
    /// [`biweight_scale_efficiency`]) relative to the Gaussian maximum-likelihood estimator of
    /// σ (or σ², the ratio is the same). c = 4.40028 at eff = 0.6. The estimating equation is
    /// solved to machine precision by safeguarded Newton steps from a high-breakdown start
    /// (normalised median |W|), taking the root on the decreasing branch of the estimating
    /// function (the one consistent at the Gaussian) next to that start.
    Correct,
    /// The reference packages' behaviour (simts / gmwm / wv `find_biwc`, `sig_rob_bw`), kept
    /// for reproducing published numbers:
    /// - c minimises (eff_simts(c) − eff)² over c ∈ [0, 100] with R's `optimize` (Brent's
    ///   `fmin`, tol = ε^{1/4}), emulated step by step here, where eff_simts uses Q(c) with
    ///   the sign of its μ₁₈/c¹⁴ term flipped (+8 instead of −8, the packages' bug, see
    ///   [`simts_nominal_efficiency`]). At eff = 0.6 this gives c = 4.97336 instead of
    ///   4.40028, an estimator whose true efficiency is ≈ 0.72.
    /// - The scale is the minimiser of (mean ψ_c(W̃/√s)² − E_Φψ_c²)² over s ∈ [0, 2] by the
    ///   same emulated `optimize` (tol ≈ 1.22e-4 in s), with W̃ = W/sd(W) (mean-centred sample
    ///   standard deviation, n − 1), and the WV is s·var(W). The result therefore agrees with
    ///   the exact root only to ~1e-4 relative, as the packages' numbers do, and is whichever
    ///   local minimum `optimize` reaches (with clusters of gross outliers it can be the
    ///   outliers' root). With one coefficient (top level, N = 2^J) var(W) = 0 and so is
    ///   the estimate, as in the packages.
    /// - Same interval construction as `Correct`.
    ///
    /// This mode reproduces the robust numbers derived in the notes for `cont.imu1` (e.g.
    /// level 1: 9.578376576e-6, ratio to classical 0.6085) to all printed digits.
    Simts,
}

/// Which estimator produced a [`WaveletVariance`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum WvKind {
    /// Mean of the squared coefficients.
    Classical,
    /// Biweight M-estimator of scale with nominal efficiency `eff`, tuning mode `tuning` and
    /// the resulting tuning constant `c` (in units of the coefficients' scale σ).
    Robust { eff: f64, tuning: Tuning, c: f64 },
}

/// Haar wavelet variance of one series at levels 1..=J, with confidence intervals.
///
/// All vectors have one entry per level, level 1 first.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WaveletVariance {
    /// The estimator.
    pub kind: WvKind,
    /// Length N of the input series [samples].
    pub n: usize,
    /// Levels j = 1, …, J.
    pub levels: Vec<u32>,
    /// Scales τ_j = 2^j [samples].
    pub scales: Vec<f64>,
    /// Estimated wavelet variance ν̂²_j [u², the squared unit of the input].
    pub variance: Vec<f64>,
    /// Lower bound of the 1 − α confidence interval [u²].
    pub ci_low: Vec<f64>,
    /// Upper bound of the 1 − α confidence interval [u²].
    pub ci_high: Vec<f64>,
    /// Number of brick-walled coefficients M_j = N − 2^j + 1.
    pub coefficients: Vec<usize>,
    /// "eta3" equivalent degrees of freedom η_j = max(M_j / 2^j, 1) of the chi-square
    /// interval (also used, via the classical interval, by the robust one).
    pub dof: Vec<f64>,
    /// 1 − confidence level of the intervals (0.05 for 95 % intervals).
    pub alpha: f64,
}

impl WaveletVariance {
    /// Number of levels J.
    pub fn len(&self) -> usize {
        self.levels.len()
    }

    /// True when there are no levels.
    pub fn is_empty(&self) -> bool {
        self.levels.is_empty()
    }

    /// Scales in seconds for a sampling interval `dt` [s].
    pub fn scales_seconds(&self, dt: f64) -> Vec<f64> {
        self.scales.iter().map(|tau| tau * dt).collect()
    }
}

/// Classical Haar MODWT wavelet variance of `x` at levels 1..=`levels`, with "eta3"
/// chi-square intervals at 1 − `alpha`.
///
/// ν̂²_j = (1/M_j) Σ_t W²_{j,t} over the M_j = N − 2^j + 1 brick-walled coefficients (no mean
/// removal: the Haar wavelet filter annihilates constants). Interval:
/// [η ν̂²/χ²_η(1 − α/2), η ν̂²/χ²_η(α/2)] with η = max(M_j/2^j, 1) and χ²_η(p) the p-quantile
/// of the chi-square law with η (non-integer) degrees of freedom, as `ci_eta3` in the
/// packages. (This interval is a proper two-sided 1 − α interval; the z_{0.95} quirk of §12.6
/// concerns the packages' GMWM parameter intervals, not these.)
///
/// Time O(N·J), one streaming pass per level; memory 2N values.
///
/// # Panics
/// If 2^`levels` > N (the top level would have no coefficient; use [`max_levels`]) or
/// `alpha` is not in (0, 1).
pub fn classical_wv(x: &[f64], levels: u32, alpha: f64) -> WaveletVariance {
    check_arguments(x.len(), levels, alpha);
    let mut variance = Vec::with_capacity(levels as usize);
    haar_pyramid(x, levels, Keep::Nothing, |_, sum_sq, m| {
        variance.push(sum_sq / m as f64);
    });
    with_eta3_intervals(WvKind::Classical, x.len(), variance, alpha)
}

/// Robust Haar wavelet variance of `x` at levels 1..=`levels`: per level, the biweight
/// M-estimator of scale of the brick-walled coefficients with nominal efficiency `eff` and
/// tuning mode `tuning` (see [`Tuning`]).
///
/// The estimate σ̂²_j solves (1/M_j) Σ_t ψ_c(W_{j,t}/σ)² = a(c) with the biweight
/// ψ_c(r) = r(1 − r²/c²)² for |r| ≤ c (0 beyond) and a(c) = E_Φ ψ_c(Z)², so that it estimates
/// the wavelet variance when the coefficients are Gaussian, while a coefficient further than
/// c·σ̂ from 0 has no influence.
///
/// Interval (the packages' `ci_eta3_robust`): the relative half-widths ℓ_j, u_j of the
/// classical eta3 interval, inflated by k = √(1/eff), are applied to the robust estimate:
/// [σ̂²_j(1 − kℓ_j), σ̂²_j(1 + k u_j)]; a lower bound ≤ 0 is replaced by
/// min(σ̂²_j/2, the smallest lower bound of the previous levels) (at level 1 by σ̂²_1/2; the
/// reference indexes out of range there). With [`Tuning::Correct`] the inflation 1/eff is
/// the true asymptotic variance ratio at the Gaussian; with [`Tuning::Simts`] it is nominal
/// (the estimator is more efficient than `eff`, so the interval is conservative).
///
/// Time: O(N·J) for the coefficients plus, per level, one pass over M_j coefficients per
/// iteration of the scale equation (≈ 3–5 safeguarded Newton steps after a one-pass median
/// for `Correct`, ≈ 10–15 Brent steps for `Simts`); memory 3N values.
///
/// # Panics
/// As [`classical_wv`], and if `eff` is not in (0, 0.99] (see [`tuning_constant`]).
pub fn robust_wv(x: &[f64], levels: u32, alpha: f64, eff: f64, tuning: Tuning) -> WaveletVariance {
    classical_and_robust_wv(x, levels, alpha, eff, tuning).1
}

/// Both the classical and the robust wavelet variance of `x` (see [`classical_wv`] and
/// [`robust_wv`]) from one Haar pyramid; the robust interval needs the classical one anyway.
///
/// # Panics
/// As [`robust_wv`].
pub fn classical_and_robust_wv(
    x: &[f64],
    levels: u32,
    alpha: f64,
    eff: f64,
    tuning: Tuning,
) -> (WaveletVariance, WaveletVariance) {
    check_arguments(x.len(), levels, alpha);
    let c = tuning_constant(eff, tuning);
    let a = biweight_moments(c).a;
    let mut classical = Vec::with_capacity(levels as usize);
    let mut robust = Vec::with_capacity(levels as usize);
    let keep = match tuning {
        Tuning::Correct => Keep::Squares,
        Tuning::Simts => Keep::Coefficients,
    };
    haar_pyramid(x, levels, keep, |w, sum_sq, m| {
        let mean_sq = sum_sq / m as f64;
        classical.push(mean_sq);
        robust.push(match tuning {
            Tuning::Correct => {
                let start = median_scale_start(w);
                biweight_scale_root(w, c, a, if start > 0.0 { start } else { mean_sq })
            }
            Tuning::Simts => biweight_scale_simts(w, c, a),
        });
    });
    let n = x.len();
    let classical = with_eta3_intervals(WvKind::Classical, n, classical, alpha);
    let robust = robust_intervals(&classical, robust, WvKind::Robust { eff, tuning, c });
    (classical, robust)
}

fn check_arguments(n: usize, levels: u32, alpha: f64) {
    assert!(
        levels <= max_levels(n, LevelConvention::Estimation),
        "wavelet variance: {levels} levels need at least 2^{levels} samples, got {n}"
    );
    assert!(
        alpha > 0.0 && alpha < 1.0,
        "wavelet variance: alpha must be in (0, 1), got {alpha}"
    );
}

/// What [`haar_pyramid`] keeps of each level's coefficients.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Keep {
    /// Only their sum of squares.
    Nothing,
    /// W_{j,t} itself.
    Coefficients,
    /// W²_{j,t}.
    Squares,
}

/// Runs the Haar MODWT pyramid on `x` for levels 1..=`levels` without periodic wrap-around
/// and calls `visit(w, Σ W², M_j)` per level, where `w` holds the M_j brick-walled
/// coefficients W_{j,t} (t ascending) or their squares, as `keep` asks, and is empty for
/// [`Keep::Nothing`]. `visit` may overwrite `w`.
fn haar_pyramid(x: &[f64], levels: u32, keep: Keep, mut visit: impl FnMut(&mut [f64], f64, usize)) {
    if levels == 0 {
        return;
    }
    // V_{j−1} lives in `current[..len]`, entry k standing for t = k + 2^{j−1} − 1.
    let n = x.len();
    let mut current = Vec::new();
    let mut next = vec![0.0; n - 1];
    let mut kept = if keep == Keep::Nothing {
        Vec::new()
    } else {
        vec![0.0; n - 1]
    };
    let mut len = n;
    for j in 1..=levels {
        let m = 1usize << (j - 1);
        let src: &[f64] = if j == 1 { x } else { &current[..len] };
        let new_len = len - m;
        let dst = &mut next[..if j == levels { 0 } else { new_len }];
        let w = &mut kept[..if keep == Keep::Nothing { 0 } else { new_len }];
        let sum_d2 = pyramid_step(src, m, dst, w, keep);
        // W = d/2, so Σ W² = Σ d²/4.
        visit(w, 0.25 * sum_d2, new_len);
        if j == 1 {
            current = vec![0.0; n - 1];
        }
        std::mem::swap(&mut current, &mut next);
        len = new_len;
    }
}

/// One pyramid level. For k < src.len() − m, with a = src[k], b = src[k + m] and d = b − a:
/// dst[k] = ½(a + b) (V_j; skipped when `dst` is empty) and w[k] = d/2 or d²/4 (W_j or W_j²,
/// per `keep`). Returns Σ d², accumulated in the same order whatever is stored, so the
/// classical estimate does not depend on which entry point computed it.
fn pyramid_step(src: &[f64], m: usize, dst: &mut [f64], w: &mut [f64], keep: Keep) -> f64 {
    let len = src.len() - m;
    let (a, b) = (&src[..len], &src[m..m + len]);
    match (dst.is_empty(), keep) {
        (true, Keep::Nothing) => step_kernel::<false, 0>(a, b, dst, w),
        (false, Keep::Nothing) => step_kernel::<true, 0>(a, b, dst, w),
        (true, Keep::Coefficients) => step_kernel::<false, 1>(a, b, dst, w),
        (false, Keep::Coefficients) => step_kernel::<true, 1>(a, b, dst, w),
        (true, Keep::Squares) => step_kernel::<false, 2>(a, b, dst, w),
        (false, Keep::Squares) => step_kernel::<true, 2>(a, b, dst, w),
    }
}

/// The loop of [`pyramid_step`], monomorphised on whether V_j is written (`V`) and what is
/// kept of W_j (`K`: 0 nothing, 1 W, 2 W²).
#[inline(always)]
fn step_kernel<const V: bool, const K: u8>(
    a: &[f64],
    b: &[f64],
    dst: &mut [f64],
    w: &mut [f64],
) -> f64 {
    let len = a.len();
    let b = &b[..len];
    let dst = &mut dst[..if V { len } else { 0 }];
    let w = &mut w[..if K > 0 { len } else { 0 }];
    let mut acc = [0.0; LANES];
    let mut put = |k: usize, lane: usize, acc: &mut [f64; LANES]| {
        let (ai, bi) = (a[k], b[k]);
        let d = bi - ai;
        acc[lane] += d * d;
        if V {
            dst[k] = 0.5 * (ai + bi);
        }
        if K == 1 {
            w[k] = 0.5 * d;
        } else if K == 2 {
            w[k] = 0.25 * (d * d);
        }
    };
    let full = len - len % LANES;
    for start in (0..full).step_by(LANES) {
        for lane in 0..LANES {
            put(start + lane, lane, &mut acc);
        }
    }
    for k in full..len {
        put(k, k - full, &mut acc);
    }
    lane_sum(acc)
}

/// Number of independent accumulators in the reductions (lets the compiler vectorise them;
/// the summation order, and so the result, depends only on the data).
const LANES: usize = 4;

fn lane_sum(acc: [f64; LANES]) -> f64 {
    (acc[0] + acc[1]) + (acc[2] + acc[3])
}

/// At level `j` of a series of `n` samples: the number of brick-walled coefficients
/// M_j = n − 2^j + 1 and the "eta3" degrees of freedom η_j = max(M_j / 2^j, 1).
pub fn eta3_dof(n: usize, j: u32) -> (usize, f64) {
    let m = n - (1usize << j) + 1;
    (m, (m as f64 / f64::from(j).exp2()).max(1.0))
}

fn with_eta3_intervals(kind: WvKind, n: usize, variance: Vec<f64>, alpha: f64) -> WaveletVariance {
    let levels: Vec<u32> = (1..=variance.len() as u32).collect();
    let (coefficients, dof): (Vec<usize>, Vec<f64>) =
        levels.iter().map(|&j| eta3_dof(n, j)).unzip();
    let mut ci_low = Vec::with_capacity(variance.len());
    let mut ci_high = Vec::with_capacity(variance.len());
    for (&v, &eta) in variance.iter().zip(&dof) {
        ci_low.push(eta * v / chi2_quantile(1.0 - alpha / 2.0, eta));
        ci_high.push(eta * v / chi2_quantile(alpha / 2.0, eta));
    }
    WaveletVariance {
        kind,
        n,
        scales: levels.iter().map(|&j| f64::from(j).exp2()).collect(),
        levels,
        variance,
        ci_low,
        ci_high,
        coefficients,
        dof,
        alpha,
    }
}

/// The packages' robust interval (`ci_eta3_robust`) around `robust`, from the classical
/// estimate and interval.
fn robust_intervals(
    classical: &WaveletVariance,
    robust: Vec<f64>,
    kind: WvKind,
) -> WaveletVariance {
    let WvKind::Robust { eff, .. } = kind else {
        unreachable!("robust_intervals needs a robust kind")
    };
    let k = (1.0 / eff).sqrt();
    let mut ci_low: Vec<f64> = Vec::with_capacity(robust.len());
    let mut ci_high = Vec::with_capacity(robust.len());
    for (i, &r) in robust.iter().enumerate() {
        let v = classical.variance[i];
        // Relative half-widths of the classical interval (0 for an all-zero level).
        let (lower_rel, upper_rel) = if v > 0.0 {
            (
                (v - classical.ci_low[i]) / v,
                (classical.ci_high[i] - v) / v,
            )
        } else {
            (0.0, 0.0)
        };
        let low = r - lower_rel * k * r;
        let low = if low > 0.0 {
            low
        } else {
            ci_low.iter().copied().fold(r / 2.0, f64::min)
        };
        ci_low.push(low);
        ci_high.push(r + upper_rel * k * r);
    }
    WaveletVariance {
        kind,
        variance: robust,
        ci_low,
        ci_high,
        ..classical.clone()
    }
}

// ---------------------------------------------------------------------------------------
// Biweight tuning constant and Gaussian moments
// ---------------------------------------------------------------------------------------

/// Gaussian moments of the biweight ψ_c(z) = z(1 − z²/c²)² 1{|z| ≤ c} (Z ~ N(0, 1)).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BiweightMoments {
    /// a(c) = E ψ_c(Z)², the right-hand side of the scale equation.
    pub a: f64,
    /// M(c) = E[(Z² − 1) ψ_c(Z)²] = −(d/dσ) E ψ_c(Z/σ)² at σ = 1.
    pub m: f64,
    /// Q(c) = Var ψ_c(Z)² = E ψ_c(Z)⁴ − a(c)².
    pub q: f64,
    /// μ₁₈(c) = E[Z¹⁸ 1{|Z| ≤ c}] (enters the packages' faulty Q).
    pub mu18: f64,
}

/// The moments of [`BiweightMoments`] at tuning constant `c` ≥ 0, by composite 20-point
/// Gauss–Legendre quadrature of the (even) integrands on unit panels of [0, min(c, 40)]
/// (the Gaussian density underflows beyond 38.6): relative accuracy ~1e-15, with none of
/// the cancellation of the closed forms in truncated moments.
pub fn biweight_moments(c: f64) -> BiweightMoments {
    let inv_c2 = 1.0 / (c * c);
    let [psi2, z2psi2, psi4, z18] = truncated_gaussian_integrals(c.min(40.0), |z| {
        let z2 = z * z;
        let q = 1.0 - z2 * inv_c2;
        let q2 = q * q;
        let psi2 = z2 * q2 * q2;
        let z18 = (z2 * z2) * (z2 * z2) * (z2 * z2) * (z2 * z2) * z2;
        [psi2, z2 * psi2, psi2 * psi2, z18]
    });
    BiweightMoments {
        a: psi2,
        m: z2psi2 - psi2,
        q: psi4 - psi2 * psi2,
        mu18: z18,
    }
}

/// Asymptotic efficiency at the Gaussian of the biweight scale M-estimator with tuning
/// constant `c` (the estimator of [`robust_wv`]), relative to the Gaussian MLE:
/// eff(c) = M(c)²/(2Q(c)). The M-estimator's asymptotic variance is Q/M² (σ = 1), the MLE's
/// is ½. M(c) changes sign at c₀ = 2.39498 (below it the Gaussian solution lies on the
/// increasing branch of the estimating function, a different and inefficient estimator);
/// on (c₀, ∞) eff(c) increases from 0 to 1 and equals 0.6 at c = 4.40028.
pub fn biweight_scale_efficiency(c: f64) -> f64 {
    let mo = biweight_moments(c);
    mo.m * mo.m / (2.0 * mo.q)
}

/// The packages' version of [`biweight_scale_efficiency`] (`objFun_find_biwc`): their Q(c)
/// has +8μ₁₈/c¹⁴ where the expansion of E ψ_c⁴ = E[Z⁴(1 − Z²/c²)⁸ 1{|Z| ≤ c}] has −8μ₁₈/c¹⁴,
/// i.e. Q_simts = Q + 16μ₁₈/c¹⁴. It is 0.6 at c = 4.97336, where the true efficiency
/// is ≈ 0.72.
pub fn simts_nominal_efficiency(c: f64) -> f64 {
    let mo = biweight_moments(c);
    let q_simts = mo.q + 16.0 * mo.mu18 / c.powi(14);
    mo.m * mo.m / (2.0 * q_simts)
}

/// The biweight tuning constant c for nominal efficiency `eff` under `tuning`:
/// [`Tuning::Correct`] solves [`biweight_scale_efficiency`]`(c) = eff` (bisection to machine
/// precision), [`Tuning::Simts`] reproduces the packages' `find_biwc` (R `optimize` of
/// ([`simts_nominal_efficiency`]`(c) − eff)²` over [0, 100], emulated).
///
/// | eff  | Correct  | Simts (optimize) | exact root of the faulty equation |
/// |------|----------|------------------|-----------------------------------|
/// | 0.60 | 4.400278 | 4.973361         | 4.973362                          |
/// | 0.80 | 5.448855 | 5.649325         | 5.649312                          |
/// | 0.90 | 6.583979 | 6.622235         | 6.622235                          |
/// | 0.95 | 7.878544 | 7.884634         | 7.884635                          |
///
/// (At 0.6 the emulation returns 4.973360616, the value R's `optimize` is documented to
/// give, to all ten digits; `optimize` stops within its tolerance ≈ 1.2e-4 of the root.)
///
/// # Panics
/// If `eff` is not in (0, 0.99] (the packages refuse eff > 0.99; c grows without bound as
/// eff → 1).
pub fn tuning_constant(eff: f64, tuning: Tuning) -> f64 {
    assert!(
        eff > 0.0 && eff <= 0.99,
        "robust wavelet variance: efficiency must be in (0, 0.99], got {eff}"
    );
    match tuning {
        Tuning::Correct => {
            // On (c₀, 100], eff(c) increases from 0 to > 0.99999; c₀ is where M(c) = 0.
            let c0 = bisect(1.5, 3.0, |c| biweight_moments(c).m < 0.0);
            bisect(c0, 100.0, |c| biweight_scale_efficiency(c) < eff)
        }
        Tuning::Simts => r_optimize(0.0, 100.0, R_OPTIMIZE_TOL, |c| {
            let e = simts_nominal_efficiency(c) - eff;
            e * e
        }),
    }
}

/// The point in [`lo`, `hi`] where `below` switches from true to false, by bisection to
/// machine precision (`below(lo)` is assumed true and `below(hi)` false).
fn bisect(mut lo: f64, mut hi: f64, below: impl Fn(f64) -> bool) -> f64 {
    while hi - lo > 4.0 * f64::EPSILON * hi {
        let mid = 0.5 * (lo + hi);
        if below(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// E[g(Z) 1{|Z| ≤ c}] for an even vector-valued g and Z ~ N(0, 1), i.e.
/// 2 ∫₀^c g(z) φ(z) dz, by 20-point Gauss–Legendre on unit panels.
fn truncated_gaussian_integrals<const K: usize>(c: f64, g: impl Fn(f64) -> [f64; K]) -> [f64; K] {
    let (nodes, weights) = gauss_legendre_20();
    let mut total = [0.0; K];
    if c <= 0.0 {
        return total;
    }
    let panels = c.ceil() as usize;
    let norm = 2.0 / (2.0 * std::f64::consts::PI).sqrt();
    for p in 0..panels {
        let lo = p as f64;
        let hi = (lo + 1.0).min(c);
        let (mid, half) = (0.5 * (lo + hi), 0.5 * (hi - lo));
        for (&x, &w) in nodes.iter().zip(weights) {
            let z = mid + half * x;
            let weight = w * half * norm * (-0.5 * z * z).exp();
            for (t, v) in total.iter_mut().zip(g(z)) {
                *t += weight * v;
            }
        }
    }
    total
}

/// Nodes and weights of the 20-point Gauss–Legendre rule on [−1, 1] (Newton iterations on
/// the Legendre recurrence, computed once).
fn gauss_legendre_20() -> &'static ([f64; 20], [f64; 20]) {
    static RULE: std::sync::OnceLock<([f64; 20], [f64; 20])> = std::sync::OnceLock::new();
    RULE.get_or_init(|| {
        const N: usize = 20;
        let mut nodes = [0.0; N];
        let mut weights = [0.0; N];
        for i in 0..N / 2 {
            let mut x = (std::f64::consts::PI * (i as f64 + 0.75) / (N as f64 + 0.5)).cos();
            let mut derivative = 0.0;
            for _ in 0..100 {
                let (mut p0, mut p1) = (1.0, x);
                for k in 2..=N {
                    let kf = k as f64;
                    let p2 = ((2.0 * kf - 1.0) * x * p1 - (kf - 1.0) * p0) / kf;
                    p0 = p1;
                    p1 = p2;
                }
                derivative = N as f64 * (x * p1 - p0) / (x * x - 1.0);
                let step = p1 / derivative;
                x -= step;
                if step.abs() < 1e-16 {
                    break;
                }
            }
            let w = 2.0 / ((1.0 - x * x) * derivative * derivative);
            nodes[i] = -x;
            nodes[N - 1 - i] = x;
            weights[i] = w;
            weights[N - 1 - i] = w;
        }
        (nodes, weights)
    })
}

// ---------------------------------------------------------------------------------------
// Scale equation
// ---------------------------------------------------------------------------------------

/// For squared coefficients `u` = W² and k = 1/(c²σ²): with s = u·k = r²/c² and
/// z = (1 − s)₊, returns (mean s z⁴, mean s z³(z − 4s)). Then mean ψ_c(W/σ)² = c²·mean s z⁴
/// and its derivative in t = ln σ² is −c²·mean s z³(z − 4s).
fn biweight_sums(u: &[f64], k: f64) -> (f64, f64) {
    let mut f = [0.0; LANES];
    let mut d = [0.0; LANES];
    let chunks = u.chunks_exact(LANES);
    let rest = chunks.remainder();
    let term = |ui: f64| {
        let s = ui * k;
        let z = if s < 1.0 { 1.0 - s } else { 0.0 };
        let sz3 = s * z * z * z;
        (sz3 * z, sz3 * (z - 4.0 * s))
    };
    for chunk in chunks {
        for i in 0..LANES {
            let (fi, di) = term(chunk[i]);
            f[i] += fi;
            d[i] += di;
        }
    }
    for (i, &ui) in rest.iter().enumerate() {
        let (fi, di) = term(ui);
        f[i] += fi;
        d[i] += di;
    }
    let n = u.len() as f64;
    (lane_sum(f) / n, lane_sum(d) / n)
}

/// The first value of [`biweight_sums`] alone (mean s z⁴), about twice as fast; with
/// `SQUARE` the input holds W rather than W² and is squared on the fly.
fn biweight_sum_value<const SQUARE: bool>(u: &[f64], k: f64) -> f64 {
    let mut f = [0.0; LANES];
    let chunks = u.chunks_exact(LANES);
    let rest = chunks.remainder();
    let term = |ui: f64| {
        let s = if SQUARE { ui * ui * k } else { ui * k };
        let z = if s < 1.0 { 1.0 - s } else { 0.0 };
        let z2 = z * z;
        s * z2 * z2
    };
    for chunk in chunks {
        for i in 0..LANES {
            f[i] += term(chunk[i]);
        }
    }
    for (i, &ui) in rest.iter().enumerate() {
        f[i] += term(ui);
    }
    lane_sum(f) / u.len() as f64
}

/// Solves mean ψ_c(W/σ)² = a for σ² by safeguarded Newton iterations in t = ln σ², from
/// `start` (see [`median_scale_start`]); `u` holds the squared coefficients W².
///
/// g(t) = mean ψ_c(W/σ)² vanishes as σ → 0 and as σ → ∞, so the equation has (at least)
/// two roots; the consistent one is on the decreasing branch, above the maximum of g. With
/// gross outliers g can have a second hump at large σ (outlier clusters entering the window
/// cσ), whose roots describe the outliers; starting from a high-breakdown scale selects the
/// decreasing-branch root of the hump that holds the bulk of the data (the nearest root
/// above the start if g(start) > a, else the nearest below), as a local M-step from a
/// robust start does.
///
/// Every evaluated point is classified as *lo* (g > a: a root is above), *hi* (g < a on the
/// decreasing branch, or anywhere above a lo: a root is below) or *floor* (g < a on the
/// increasing branch: below the hump). With a bracket lo < hi, Newton steps are taken when
/// they stay inside it and bisection otherwise. Without one, the search moves by at most a factor 2 (down) or 16
/// (up) in σ² per step, so it does not jump over the hump; a floor below a hi with no lo in
/// between means the hump was stepped over, and its top is then found by golden-section
/// search. If g never reaches a (e.g. nearly all coefficients exactly 0), the maximiser of
/// g is returned, the point the packages' minimisation of (g − a)² would find.
fn biweight_scale_root(u: &[f64], c: f64, a: f64, start: f64) -> f64 {
    if !(start > 0.0 && start.is_finite()) {
        return start;
    }
    let c2 = c * c;
    // (mean ψ_c(W/σ)², its derivative in t) at σ² = e^t.
    let eval = |t: f64| {
        let (f, d) = biweight_sums(u, (-t).exp() / c2);
        (c2 * f, -c2 * d)
    };
    let ln2 = std::f64::consts::LN_2;
    let (mut lo, mut hi, mut floor): (Option<f64>, Option<f64>, Option<f64>) = (None, None, None);
    let mut t = start.ln();
    for _ in 0..200 {
        let (f, slope) = eval(t);
        let g = f - a;
        if g == 0.0 {
            return t.exp();
        }
        if g > 0.0 {
            lo = Some(t);
        } else if slope < 0.0 || lo.is_some() {
            // Once a lo is known every iterate lies above it, so g < a closes a bracket.
            hi = Some(t);
        } else {
            floor = Some(t);
        }
        let newton = (slope < 0.0).then(|| t - g / slope);
        let step = match (lo, hi) {
            (Some(l), Some(h)) => match newton {
                Some(n) if n > l && n < h => Step::Newton(n),
                _ => Step::Safe(0.5 * (l + h)),
            },
            (Some(_), None) => match newton {
                Some(n) if n <= t + 4.0 * ln2 => Step::Newton(n),
                _ => Step::Safe(t + ln2),
            },
            (None, Some(h)) => match floor {
                Some(fl) if fl < h => {
                    let (t_max, f_max) = maximise(fl, h, |t| {
                        c2 * biweight_sum_value::<false>(u, (-t).exp() / c2)
                    });
                    if f_max <= a {
                        return t_max.exp();
                    }
                    lo = Some(t_max);
                    Step::Safe(0.5 * (t_max + h))
                }
                _ => match newton {
                    Some(n) if n >= t - ln2 => Step::Newton(n),
                    _ => Step::Safe(t - ln2),
                },
            },
            // Only floors so far: the hump is above.
            (None, None) => Step::Safe(t + ln2),
        };
        let tol = 1e-10 * t.abs().max(1.0);
        match step {
            // Quadratic convergence: after a Newton step of ≤ 1e-10 the error is ~1e-20.
            Step::Newton(n) if (n - t).abs() <= tol => return n.exp(),
            Step::Newton(n) | Step::Safe(n) => t = n,
        }
        if let (Some(l), Some(h)) = (lo, hi)
            && h - l <= tol
        {
            return t.exp();
        }
    }
    t.exp()
}

/// A high-breakdown starting value for the scale equation from squared coefficients `u`:
/// the normalised median absolute coefficient squared, (median|W|/Φ⁻¹(¾))² = 2.198·median W²
/// (W is centred at 0 for the Haar filter). The median is located, in one pass, in a
/// histogram of the exponent and leading three mantissa bits of W², i.e. to within a factor
/// 2^{1/8}, which is all a starting value needs. 0 when at least half of the coefficients
/// are (sub-normal or) 0.
fn median_scale_start(u: &[f64]) -> f64 {
    // Bits 49..63 of a non-negative double: 11 exponent bits and 3 mantissa bits.
    const SHIFT: u32 = 49;
    let mut counts = vec![0u32; 1 << (63 - SHIFT)];
    for &ui in u {
        counts[(ui.abs().to_bits() >> SHIFT) as usize] += 1;
    }
    let half = u.len().div_ceil(2);
    let mut seen = 0usize;
    let bucket = counts
        .iter()
        .position(|&k| {
            seen += k as usize;
            seen >= half
        })
        .unwrap_or(0) as u64;
    if bucket < 1 << (52 - SHIFT) {
        return 0.0; // the zero / sub-normal bucket
    }
    let low = f64::from_bits(bucket << SHIFT);
    let high = f64::from_bits((bucket + 1) << SHIFT);
    let q3 = normal_quantile(0.75);
    (low * high).sqrt() / (q3 * q3)
}

/// Golden-section search for the maximum of a unimodal `f` on [`lo`, `hi`]; returns
/// (argmax, max).
pub(crate) fn maximise(mut lo: f64, mut hi: f64, f: impl Fn(f64) -> f64) -> (f64, f64) {
    let inv_phi = (5f64.sqrt() - 1.0) / 2.0;
    let mut x1 = hi - inv_phi * (hi - lo);
    let mut x2 = lo + inv_phi * (hi - lo);
    let (mut f1, mut f2) = (f(x1), f(x2));
    while hi - lo > 1e-9 * hi.abs().max(1.0) {
        if f1 > f2 {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - inv_phi * (hi - lo);
            f1 = f(x1);
        } else {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + inv_phi * (hi - lo);
            f2 = f(x2);
        }
    }
    if f1 > f2 { (x1, f1) } else { (x2, f2) }
}

/// A proposed iterate of [`biweight_scale_root`].
enum Step {
    /// A Newton step (accepted as converged when it is small).
    Newton(f64),
    /// A bisection or bounded step.
    Safe(f64),
}

/// The packages' `sig_rob_bw`: s minimises (mean ψ_c(W̃/√s)² − a)² over [0, 2] by R's
/// `optimize` (emulated), W̃ = W/sd(W); returns s·var(W). var and sd are the mean-centred
/// sample variance (n − 1) and its root; with fewer than two coefficients or var = 0 the
/// estimate is 0 (Armadillo's var of one value is 0, and s·0 = 0). The reference sorts the
/// coefficients first, which only changes the summation order.
fn biweight_scale_simts(w: &[f64], c: f64, a: f64) -> f64 {
    let n = w.len();
    if n < 2 {
        return 0.0;
    }
    let mean = w.iter().sum::<f64>() / n as f64;
    let var = w.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1) as f64;
    if var == 0.0 {
        return 0.0;
    }
    let c2 = c * c;
    let s = r_optimize(0.0, 2.0, R_OPTIMIZE_TOL, |s| {
        // r² = (W/sd)²/s, so r²/c² = W²/(var·s·c²).
        let f = c2 * biweight_sum_value::<true>(w, 1.0 / (var * s * c2));
        (f - a) * (f - a)
    });
    s * var
}

/// R's default `optimize` tolerance, `.Machine$double.eps^0.25`.
const R_OPTIMIZE_TOL: f64 = 1.220_703_125e-4;

/// Brent's `localmin` (golden section + successive parabolic interpolation) exactly as R's
/// `optimize` runs it (`Brent_fmin`): the minimiser of `f` on [`ax`, `bx`] to within about
/// 3√ε|x| + `tol`. Non-finite function values are replaced by `f64::MAX`, as R does.
/// Written from the published algorithm (Brent 1973, ch. 5) to emulate the reference
/// packages' choices step for step.
fn r_optimize(ax: f64, bx: f64, tol: f64, mut f: impl FnMut(f64) -> f64) -> f64 {
    let mut eval = |x: f64| {
        let v = f(x);
        if v.is_finite() { v } else { f64::MAX }
    };
    let golden = (3.0 - 5f64.sqrt()) * 0.5;
    let eps = f64::EPSILON.sqrt();
    let (mut a, mut b) = (ax, bx);
    let mut v = a + golden * (b - a);
    let mut w = v;
    let mut x = v;
    let (mut d, mut e) = (0.0f64, 0.0f64);
    let mut fx = eval(x);
    let mut fv = fx;
    let mut fw = fx;
    let tol3 = tol / 3.0;
    loop {
        let xm = (a + b) * 0.5;
        let tol1 = eps * x.abs() + tol3;
        let t2 = tol1 * 2.0;
        if (x - xm).abs() <= t2 - (b - a) * 0.5 {
            break;
        }
        let (mut p, mut q, mut r) = (0.0f64, 0.0f64, 0.0f64);
        if e.abs() > tol1 {
            r = (x - w) * (fx - fv);
            q = (x - v) * (fx - fw);
            p = (x - v) * q - (x - w) * r;
            q = (q - r) * 2.0;
            if q > 0.0 {
                p = -p;
            } else {
                q = -q;
            }
            r = e;
            e = d;
        }
        if p.abs() >= (q * 0.5 * r).abs() || p <= q * (a - x) || p >= q * (b - x) {
            // Golden-section step.
            e = if x < xm { b - x } else { a - x };
            d = golden * e;
        } else {
            // Parabolic-interpolation step, kept away from the ends.
            d = p / q;
            let u = x + d;
            if u - a < t2 || b - u < t2 {
                d = if x >= xm { -tol1 } else { tol1 };
            }
        }
        // Never evaluate closer than tol1 to x.
        let u = if d.abs() >= tol1 {
            x + d
        } else if d > 0.0 {
            x + tol1
        } else {
            x - tol1
        };
        let fu = eval(u);
        if fu <= fx {
            if u < x {
                b = x;
            } else {
                a = x;
            }
            v = w;
            w = x;
            x = u;
            fv = fw;
            fw = fx;
            fx = fu;
        } else {
            if u < x {
                a = u;
            } else {
                b = u;
            }
            if fu <= fw || w == x {
                v = w;
                fv = fw;
                w = u;
                fw = fu;
            } else if fu <= fv || v == x || v == w {
                v = u;
                fv = fu;
            }
        }
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::simulate_model;
    use crate::stochastic::process::Process;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn rel_err(actual: f64, expected: f64) -> f64 {
        ((actual - expected) / expected).abs()
    }

    fn assert_rel(actual: f64, expected: f64, tol: f64, what: &str) {
        let rel = rel_err(actual, expected);
        assert!(
            rel <= tol,
            "{what}: {actual:e} vs {expected:e}, relative error {rel:e} > {tol:e}"
        );
    }

    fn gaussian(n: usize, seed: u64) -> Vec<f64> {
        simulate_model(&[Process::WhiteNoise { sigma2: 1.0 }], n, seed, 0)
    }

    /// W_{j,t} straight from the definition: half the difference of the means of the two
    /// adjacent blocks of length 2^{j−1} ending at t, for t = 2^j − 1, …, N − 1. O(N·2^j).
    fn naive_coefficients(x: &[f64], j: u32) -> Vec<f64> {
        let m = 1usize << (j - 1);
        (2 * m - 1..x.len())
            .map(|t| {
                let recent: f64 = x[t + 1 - m..=t].iter().sum();
                let earlier: f64 = x[t + 1 - 2 * m..=t - m].iter().sum();
                0.5 * (recent - earlier) / m as f64
            })
            .collect()
    }

    #[test]
    fn level_conventions() {
        let both = |n| {
            (
                max_levels(n, LevelConvention::Estimation),
                max_levels(n, LevelConvention::WvTables),
            )
        };
        assert_eq!(both(1_000_000), (19, 18)); // ADIS16405 replicates: published J = 18
        assert_eq!(both(500_000), (18, 17));
        assert_eq!(both(3_105_250), (21, 20)); // navchip: wv uses 20, gmwm 21
        assert_eq!(both(1024), (10, 9));
        assert_eq!(both(1023), (9, 8));
        assert_eq!(both(2), (1, 0));
        assert_eq!(both(1), (0, 0));
        assert_eq!(both(0), (0, 0));
    }

    #[test]
    fn pyramid_matches_the_naive_definition() {
        // Odd length, a large offset and a trend: the pyramid must not lose precision.
        let mut rng = ChaCha8Rng::seed_from_u64(42);
        for n in [777usize, 1024] {
            let x: Vec<f64> = (0..n)
                .map(|i| 1e3 + 1e-3 * i as f64 + rng.random::<f64>() - 0.5)
                .collect();
            let levels = max_levels(n, LevelConvention::Estimation);
            let wv = classical_wv(&x, levels, DEFAULT_ALPHA);
            assert_eq!(wv.len(), levels as usize);
            for (i, j) in (1..=levels).enumerate() {
                let w = naive_coefficients(&x, j);
                assert_eq!(wv.coefficients[i], w.len());
                assert_eq!(wv.coefficients[i], n - (1 << j) + 1);
                let naive = w.iter().map(|v| v * v).sum::<f64>() / w.len() as f64;
                // Block sums of 1e3-sized values: the naive reference itself carries ~1e-13.
                assert_rel(wv.variance[i], naive, 1e-10, &format!("N = {n}, level {j}"));
                assert_eq!(wv.scales[i], f64::from(1u32 << j));
                assert_eq!(wv.levels[i], j);
            }
            // Both entry points give the identical classical estimate, and the robust
            // estimate of the pyramid's coefficients is that of the naive ones.
            for tuning in [Tuning::Correct, Tuning::Simts] {
                let (classical, robust) =
                    classical_and_robust_wv(&x, levels, DEFAULT_ALPHA, 0.6, tuning);
                assert_eq!(classical, wv);
                let c = tuning_constant(0.6, tuning);
                let a = biweight_moments(c).a;
                for (i, j) in (1..=levels).enumerate() {
                    let w = naive_coefficients(&x, j);
                    let expected = match tuning {
                        Tuning::Correct => {
                            let u: Vec<f64> = w.iter().map(|v| v * v).collect();
                            let start = u.iter().sum::<f64>() / u.len() as f64;
                            biweight_scale_root(&u, c, a, start)
                        }
                        Tuning::Simts => biweight_scale_simts(&w, c, a),
                    };
                    // Simts: a last-bit difference can move R's optimize by up to its tol.
                    let tol = if tuning == Tuning::Simts { 2e-4 } else { 1e-9 };
                    if expected == 0.0 {
                        // Simts with one coefficient: var(W) = 0, hence 0 (as the packages).
                        assert_eq!(robust.variance[i], 0.0, "{tuning:?} {j}");
                    } else {
                        let what = format!("{tuning:?} {j}");
                        assert_rel(robust.variance[i], expected, tol, &what);
                    }
                }
            }
        }
    }

    #[test]
    fn eta3_intervals() {
        let n = 4096;
        let x = gaussian(n, 3);
        let wv = classical_wv(&x, 12, 0.1);
        for i in 0..12 {
            let j = i as i32 + 1;
            let m = (n - (1 << j) + 1) as f64;
            let eta = (m / 2f64.powi(j)).max(1.0);
            assert_eq!(wv.dof[i], eta);
            let v = wv.variance[i];
            assert_rel(
                wv.ci_low[i],
                eta * v / chi2_quantile(0.95, eta),
                1e-15,
                "low",
            );
            assert_rel(
                wv.ci_high[i],
                eta * v / chi2_quantile(0.05, eta),
                1e-15,
                "high",
            );
            assert!(wv.ci_low[i] < v && v < wv.ci_high[i]);
        }
        // N = 2^12: the top level has one coefficient and η = 1.
        assert_eq!(wv.coefficients[11], 1);
        assert_eq!(wv.dof[11], 1.0);
        assert_eq!(wv.alpha, 0.1);
    }

    #[test]
    fn drift_wavelet_variance_is_exact() {
        // X_t = ωt: every coefficient equals ωm/2, so ν̂² = ω²τ²/16 up to rounding.
        let dr = Process::Drift { omega: 1e-3 };
        let x = simulate_model(&[dr], 1 << 14, 1, 0);
        let wv = classical_wv(&x, 13, DEFAULT_ALPHA);
        for (tau, v) in wv.scales.iter().zip(&wv.variance) {
            assert_rel(*v, dr.implied_wv(*tau), 1e-9, "drift");
        }
    }

    /// Classical WV of simulated processes against `Process::implied_wv`. Rule, per model,
    /// pooled over 4 seeds × 16 levels (N = 2^17, J = ⌊log₂N⌋ − 1): at least 90 % of the
    /// 95 % intervals contain the implied WV, and at every level |ln(ν̂²/ν²)| is within 5
    /// approximate standard errors √(2/η_j) (floored at 0.02 for the deterministic drift).
    #[test]
    fn simulated_processes_match_implied_wv() {
        let n = 1 << 17;
        let levels = max_levels(n, LevelConvention::WvTables);
        let models: [(&str, Vec<Process>); 7] = [
            ("WN", vec![Process::WhiteNoise { sigma2: 2.0 }]),
            ("QN", vec![Process::Quantization { q2: 0.5 }]),
            ("RW", vec![Process::RandomWalk { gamma2: 1e-4 }]),
            ("DR", vec![Process::Drift { omega: 1e-4 }]),
            (
                "AR1 0.9",
                vec![Process::Ar1 {
                    phi: 0.9,
                    sigma2: 1.0,
                }],
            ),
            (
                "AR1 0.999",
                vec![Process::Ar1 {
                    phi: 0.999,
                    sigma2: 1e-2,
                }],
            ),
            (
                "QN+WN+AR1+RW",
                vec![
                    Process::Quantization { q2: 0.1 },
                    Process::WhiteNoise { sigma2: 1.0 },
                    Process::Ar1 {
                        phi: 0.99,
                        sigma2: 1e-3,
                    },
                    Process::RandomWalk { gamma2: 1e-7 },
                ],
            ),
        ];
        for (name, model) in &models {
            let (mut inside, mut total) = (0, 0);
            for seed in 1..=4 {
                let x = simulate_model(model, n, seed, 0);
                let wv = classical_wv(&x, levels, DEFAULT_ALPHA);
                for i in 0..wv.len() {
                    let implied: f64 = model.iter().map(|p| p.implied_wv(wv.scales[i])).sum();
                    total += 1;
                    if wv.ci_low[i] <= implied && implied <= wv.ci_high[i] {
                        inside += 1;
                    }
                    let log_ratio = (wv.variance[i] / implied).ln().abs();
                    let bound = (5.0 * (2.0 / wv.dof[i]).sqrt()).max(0.02);
                    assert!(
                        log_ratio <= bound,
                        "{name} seed {seed} level {}: ν̂² = {:e}, ν² = {implied:e}",
                        i + 1,
                        wv.variance[i]
                    );
                }
            }
            let coverage = inside as f64 / total as f64;
            eprintln!("{name}: {inside}/{total} intervals contain the implied WV");
            assert!(coverage >= 0.9, "{name}: coverage {coverage}");
        }
    }

    /// Truncated-normal moments in closed form (the packages' route), with Φ from its series
    /// Φ(c) − ½ = φ(c) Σ_k c^{2k+1}/(2k+1)!! and μ_{2k} = (2k − 1)μ_{2k−2} − 2c^{2k−1}φ(c).
    fn closed_form_moments(c: f64) -> BiweightMoments {
        let phi = (-0.5 * c * c).exp() / (2.0 * std::f64::consts::PI).sqrt();
        let (mut term, mut series) = (c, 0.0);
        for k in 0..400 {
            series += term;
            term *= c * c / f64::from(2 * k + 3);
        }
        let mut mu = vec![2.0 * phi * series]; // μ₀ = 2Φ(c) − 1
        for k in 1..=10 {
            let prev = mu[k - 1];
            mu.push(f64::from(2 * k as u32 - 1) * prev - 2.0 * c.powi(2 * k as i32 - 1) * phi);
        }
        let m = |k: usize| mu[k / 2];
        let c2 = c * c;
        let a = m(10) / c2.powi(4) - 4.0 * m(8) / c2.powi(3) + 6.0 * m(6) / c2.powi(2)
            - 4.0 * m(4) / c2
            + m(2);
        let e_z2psi2 = m(12) / c2.powi(4) - 4.0 * m(10) / c2.powi(3) + 6.0 * m(8) / c2.powi(2)
            - 4.0 * m(6) / c2
            + m(4);
        // E ψ⁴ = E[Z⁴(1 − Z²/c²)⁸]: binomial coefficients 1, −8, 28, −56, 70, −56, 28, −8, 1.
        let binom = [1.0, -8.0, 28.0, -56.0, 70.0, -56.0, 28.0, -8.0, 1.0];
        let e_psi4: f64 = (0..=8)
            .map(|i| binom[i] * m(4 + 2 * i) / c2.powi(i as i32))
            .sum();
        BiweightMoments {
            a,
            m: e_z2psi2 - a,
            q: e_psi4 - a * a,
            mu18: m(18),
        }
    }

    #[test]
    fn quadrature_moments_match_independent_references() {
        // (c, [a, M, Q, μ18]) from 40-digit adaptive quadrature (mpmath), an independent
        // computation of the same integrals.
        let reference: [(f64, [f64; 4]); 5] = [
            (
                1.0,
                [
                    0.026338670179613836,
                    -0.020562437033318875,
                    0.0009208694048029521,
                    0.026738412859917782,
                ],
            ),
            (
                2.5,
                [
                    0.2477512801641519,
                    0.015928678064148993,
                    0.03316893234144597,
                    94285.5129023645,
                ],
            ),
            (
                4.400278,
                [
                    0.5691688525417149,
                    0.5656855474738519,
                    0.26666678877160976,
                    19510356.530486484,
                ],
            ),
            (
                4.973361,
                [
                    0.6367235594185832,
                    0.7452407662405778,
                    0.3819700180992897,
                    28619430.42125233,
                ],
            ),
            (
                8.0,
                [
                    0.8329268097877502,
                    1.3695818185806272,
                    0.984221631471037,
                    34459394.44122268,
                ],
            ),
        ];
        for (c, [a, m, q, mu18]) in reference {
            let ours = biweight_moments(c);
            assert_rel(ours.a, a, 1e-14, &format!("a({c})"));
            assert_rel(ours.m, m, 1e-13, &format!("M({c})"));
            assert_rel(ours.q, q, 1e-13, &format!("Q({c})"));
            assert_rel(ours.mu18, mu18, 1e-14, &format!("μ18({c})"));
        }
        // The packages' closed forms agree where they are used (c ≈ 4–8); for small c their
        // alternating sums cancel (Q(1) is off by 1e-5 relative there).
        for c in [4.400278, 4.973361, 6.0, 8.0] {
            let (quad, closed) = (biweight_moments(c), closed_form_moments(c));
            assert_rel(quad.a, closed.a, 1e-12, &format!("a({c})"));
            assert_rel(quad.m, closed.m, 1e-11, &format!("M({c})"));
            assert_rel(quad.q, closed.q, 1e-11, &format!("Q({c})"));
            assert_rel(quad.mu18, closed.mu18, 1e-12, &format!("μ18({c})"));
        }
        // Untruncated limit: E Z¹⁸ = 17!! = 34 459 425.
        assert_rel(biweight_moments(40.0).mu18, 34_459_425.0, 1e-13, "E Z^18");
    }

    #[test]
    fn tuning_constants_match_the_reference_table() {
        // Correct constants (notes §2, confirmed by quadrature there), to the printed digits.
        for (eff, c) in [
            (0.6, 4.40028),
            (0.8, 5.44886),
            (0.9, 6.58398),
            (0.95, 7.87854),
        ] {
            let ours = tuning_constant(eff, Tuning::Correct);
            assert!((ours - c).abs() < 5e-6, "Correct eff {eff}: {ours} vs {c}");
            assert!((biweight_scale_efficiency(ours) - eff).abs() < 1e-12);
        }
        // The packages' constant: R's optimize on [0, 100] returns 4.973360616 at eff 0.6;
        // the emulation reproduces all ten printed digits (the exact root of the faulty
        // equation, 4.9733621, differs in the seventh).
        let simts = tuning_constant(0.6, Tuning::Simts);
        assert_rel(simts, 4.973_360_616, 2e-10, "Simts c(0.6)");
        assert!((simts_nominal_efficiency(simts) - 0.6).abs() < 1e-5);
        // Its true efficiency is ≈ 0.72 (notes: "≈ 0.72").
        let true_eff = biweight_scale_efficiency(simts);
        assert!(
            (true_eff - 0.727).abs() < 1e-3,
            "true efficiency {true_eff}"
        );
        // Other rows of the notes' table, within R's optimize tolerance (1.2e-4).
        for (eff, c) in [(0.8, 5.64931), (0.9, 6.62224), (0.95, 7.88464)] {
            let ours = tuning_constant(eff, Tuning::Simts);
            assert!((ours - c).abs() < 1.3e-4, "Simts eff {eff}: {ours} vs {c}");
        }
    }

    #[test]
    fn r_optimize_finds_minima() {
        let x = r_optimize(0.0, 1.0, R_OPTIMIZE_TOL, |x| (x - 1.0 / 3.0).powi(2));
        assert!((x - 1.0 / 3.0).abs() < 1e-4);
        // Boundary minimum: approaches the end to within ~tol.
        let x = r_optimize(0.0, 2.0, R_OPTIMIZE_TOL, |x| x);
        assert!(x < 2e-4);
        // Non-finite values count as f64::MAX.
        let x = r_optimize(-1.0, 1.0, 1e-8, |x| {
            if x < 0.0 { f64::NAN } else { (x - 0.5).powi(2) }
        });
        assert!((x - 0.5).abs() < 1e-6);
    }

    /// Monte-Carlo check of the efficiency claims on iid N(0, 1) samples (R = 4000 samples
    /// of n = 400): Var(σ̂²_robust)/Var(mean square) ≈ 1/eff, with eff = 0.6 for `Correct`
    /// and the true ≈ 0.727 for the packages' constant. The ratio's sampling error is ≈ 3 %;
    /// allow 10 %.
    #[test]
    fn robust_estimator_has_the_stated_efficiency() {
        let (replicates, n) = (4000, 400);
        let mut rng = ChaCha8Rng::seed_from_u64(2024);
        let c_correct = tuning_constant(0.6, Tuning::Correct);
        let c_simts = tuning_constant(0.6, Tuning::Simts);
        let (a_correct, a_simts) = (biweight_moments(c_correct).a, biweight_moments(c_simts).a);
        let mut estimates = [Vec::new(), Vec::new(), Vec::new()];
        for _ in 0..replicates {
            let w: Vec<f64> = (0..n)
                .map(|_| rng.sample(rand_distr::StandardNormal))
                .collect();
            let u: Vec<f64> = w.iter().map(|v| v * v).collect();
            let ms = u.iter().sum::<f64>() / n as f64;
            estimates[0].push(ms);
            estimates[1].push(biweight_scale_root(&u, c_correct, a_correct, ms));
            // The exact root with the packages' constant (Brent's 1e-4 tolerance would add
            // its own noise).
            estimates[2].push(biweight_scale_root(&u, c_simts, a_simts, ms));
        }
        let var = |v: &[f64]| {
            let mean = v.iter().sum::<f64>() / v.len() as f64;
            v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (v.len() - 1) as f64
        };
        let (v_cl, v_correct, v_simts) =
            (var(&estimates[0]), var(&estimates[1]), var(&estimates[2]));
        let expected_correct = 1.0 / 0.6;
        let expected_simts = 1.0 / biweight_scale_efficiency(c_simts);
        eprintln!(
            "variance ratios: Correct {:.4} (expected {expected_correct:.4}), Simts {:.4} \
             (expected {expected_simts:.4})",
            v_correct / v_cl,
            v_simts / v_cl
        );
        assert_rel(
            v_correct / v_cl,
            expected_correct,
            0.1,
            "Correct efficiency",
        );
        assert_rel(v_simts / v_cl, expected_simts, 0.1, "Simts efficiency");
    }

    #[test]
    fn robust_matches_classical_on_clean_gaussian_data() {
        let n = 1 << 17;
        let x = simulate_model(
            &[
                Process::WhiteNoise { sigma2: 1.0 },
                Process::RandomWalk { gamma2: 1e-6 },
            ],
            n,
            7,
            0,
        );
        let levels = max_levels(n, LevelConvention::WvTables);
        for tuning in [Tuning::Correct, Tuning::Simts] {
            let (classical, robust) =
                classical_and_robust_wv(&x, levels, DEFAULT_ALPHA, 0.6, tuning);
            for i in 0..levels as usize {
                // The difference of the two estimates has a relative standard error of about
                // √(2/η)·√(1/eff − 1); allow 5 of them (plus Brent's 1e-4 for Simts).
                let se = (2.0 / robust.dof[i]).sqrt() * (1.0f64 / 0.6 - 1.0).sqrt();
                let ratio = robust.variance[i] / classical.variance[i];
                assert!(
                    (ratio - 1.0).abs() <= 5.0 * se + 2e-4,
                    "{tuning:?} level {}: ratio {ratio}",
                    i + 1
                );
                if i == 0 {
                    assert!(
                        (ratio - 1.0).abs() < 0.02,
                        "{tuning:?} level 1: ratio {ratio}"
                    );
                }
            }
        }
    }

    /// White noise with 1 % of samples shifted by ±30σ. The outliers inflate the classical WV
    /// at the small scales more than fivefold; the robust one stays near the truth σ²/τ (an
    /// outlier touches 2^j coefficients, a fraction ε = 2^j % of them get zero weight, and
    /// the estimate is biased by ≈ −ε·a/|g′| ≈ −2ε, i.e. −4 % to −16 % at levels 1–3; allow
    /// 25 %). At level 3 each outlier
    /// spreads over 8 coefficients of ≈ 3.75 (10 clean standard deviations), a cluster that
    /// gives the estimating function a second hump at large σ: the packages' optimize lands
    /// on that hump's root there (ratio 1.83), while the `Correct` mode, started from the
    /// median, keeps the bulk's root.
    #[test]
    fn outliers_inflate_the_classical_but_not_the_robust_estimate() {
        let n = 1 << 16;
        let mut x = gaussian(n, 4);
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        for _ in 0..n / 100 {
            let t = rng.random_range(0..n);
            x[t] += if rng.random::<bool>() { 30.0 } else { -30.0 };
        }
        let truth = |i: usize| Process::WhiteNoise { sigma2: 1.0 }.implied_wv(f64::from(2u32 << i));
        let (classical, robust) =
            classical_and_robust_wv(&x, 10, DEFAULT_ALPHA, 0.6, Tuning::Correct);
        for i in 0..3 {
            assert!(
                classical.variance[i] > 5.0 * truth(i),
                "{}",
                classical.variance[i]
            );
            assert_rel(
                robust.variance[i],
                truth(i),
                0.25,
                &format!("Correct level {}", i + 1),
            );
            assert!(robust.ci_high[i] < classical.ci_low[i]);
        }
        let simts = robust_wv(&x, 10, DEFAULT_ALPHA, 0.6, Tuning::Simts);
        for i in [0, 1] {
            assert_rel(
                simts.variance[i],
                truth(i),
                0.25,
                &format!("Simts level {}", i + 1),
            );
        }
        assert!(
            simts.variance[2] > classical.variance[2],
            "the packages' outlier root"
        );
    }

    #[test]
    fn robust_interval_construction() {
        // N = 2^10 and J = 10: the top level has η = 1, whose lower bound falls back.
        let x = gaussian(1024, 9);
        let eff = 0.6;
        let (classical, robust) =
            classical_and_robust_wv(&x, 10, DEFAULT_ALPHA, eff, Tuning::Correct);
        assert_eq!(
            robust.kind,
            WvKind::Robust {
                eff,
                tuning: Tuning::Correct,
                c: tuning_constant(eff, Tuning::Correct)
            }
        );
        let k = (1.0 / eff).sqrt();
        for i in 0..10 {
            let (v, r) = (classical.variance[i], robust.variance[i]);
            let lower_rel = (v - classical.ci_low[i]) / v;
            let upper_rel = (classical.ci_high[i] - v) / v;
            assert_rel(robust.ci_high[i], r * (1.0 + k * upper_rel), 1e-15, "high");
            let low = r * (1.0 - k * lower_rel);
            if low > 0.0 {
                assert_rel(robust.ci_low[i], low, 1e-13, "low");
            } else {
                let previous = robust.ci_low[..i]
                    .iter()
                    .copied()
                    .fold(f64::INFINITY, f64::min);
                assert_eq!(robust.ci_low[i], previous.min(r / 2.0));
            }
        }
        // η = 1 ⇒ χ²₁(0.975) = 5.02, ℓ = 0.80 and kℓ > 1: the fallback is exercised.
        assert!(robust.variance[9] * (1.0 - k * (1.0 - 1.0 / chi2_quantile(0.975, 1.0))) <= 0.0);
        assert_eq!(robust.coefficients, classical.coefficients);
        assert_eq!(robust.dof, classical.dof);
    }

    #[test]
    fn degenerate_inputs() {
        // A constant series: every coefficient is 0.
        let x = vec![3.0; 64];
        let wv = classical_wv(&x, 6, DEFAULT_ALPHA);
        assert!(wv.variance.iter().all(|&v| v == 0.0));
        for tuning in [Tuning::Correct, Tuning::Simts] {
            let r = robust_wv(&x, 6, DEFAULT_ALPHA, 0.6, tuning);
            assert!(
                r.variance.iter().all(|&v| v == 0.0),
                "{tuning:?}: {:?}",
                r.variance
            );
        }
        // No levels.
        assert!(classical_wv(&[1.0], 0, DEFAULT_ALPHA).is_empty());
        // Mostly exact zeros (a heavily quantised series): the robust estimate is finite.
        let mut x = vec![0.0; 4096];
        for i in (0..4096).step_by(97) {
            x[i] = 1.0;
        }
        let r = robust_wv(&x, 8, DEFAULT_ALPHA, 0.6, Tuning::Correct);
        assert!(
            r.variance.iter().all(|v| v.is_finite() && *v > 0.0),
            "{:?}",
            r.variance
        );
    }

    #[test]
    #[should_panic(expected = "need at least 2^11 samples")]
    fn too_many_levels_panics() {
        classical_wv(&[0.0; 2047], 11, DEFAULT_ALPHA);
    }

    #[test]
    fn serialises() {
        let wv = robust_wv(&gaussian(256, 1), 3, DEFAULT_ALPHA, 0.6, Tuning::Simts);
        // serde_json is not a dependency of these numerics; check the derive compiles and the
        // value round-trips through Clone/PartialEq.
        fn is_serialize<T: Serialize + for<'de> Deserialize<'de>>(_: &T) {}
        is_serialize(&wv);
        assert_eq!(wv.clone(), wv);
    }

    /// Reproduces the published `wv::adis_wv` table (classical WV of ADIS16405 imu1, all six
    /// axes, J = 18, in the file's units deg/s and g) to ≤ 1e-9 relative.
    #[test]
    fn reproduces_published_adis_wv() {
        let test = "reproduces_published_adis_wv";
        let (Some(log), Some(table)) = (
            crate::test_data::data_file(test, "static/adis16405/imu1.csv.gz"),
            crate::test_data::data_file(test, "published-tables/adis_wv.csv"),
        ) else {
            return;
        };
        let axes = [
            ("Gyro.X", "gyro_x_deg_per_s"),
            ("Gyro.Y", "gyro_y_deg_per_s"),
            ("Gyro.Z", "gyro_z_deg_per_s"),
            ("Accel.X", "accel_x_g"),
            ("Accel.Y", "accel_y_g"),
            ("Accel.Z", "accel_z_g"),
        ];
        let columns = crate::test_data::read_columns(&log, &axes.map(|(_, c)| c));
        let (header, rows) = crate::test_data::read_rows(&table);
        let col = |name: &str| header.iter().position(|h| h == name).unwrap();
        let (c_axis, c_level, c_var, c_lo, c_hi, c_scale) = (
            col("axis"),
            col("level_j"),
            col("variance"),
            col("ci_low"),
            col("ci_high"),
            col("scale_samples"),
        );
        let mut worst = 0.0f64;
        for ((axis, _), x) in axes.iter().zip(&columns) {
            assert_eq!(x.len(), 1_000_000);
            let levels = max_levels(x.len(), LevelConvention::WvTables);
            let wv = classical_wv(x, levels, DEFAULT_ALPHA);
            let published: Vec<&Vec<String>> = rows.iter().filter(|r| r[c_axis] == *axis).collect();
            assert_eq!(published.len(), levels as usize, "{axis}");
            for row in published {
                let j: usize = row[c_level].parse().unwrap();
                let i = j - 1;
                assert_eq!(row[c_scale].parse::<f64>().unwrap(), wv.scales[i]);
                for (ours, column, what) in [
                    (wv.variance[i], c_var, "variance"),
                    (wv.ci_low[i], c_lo, "ci_low"),
                    (wv.ci_high[i], c_hi, "ci_high"),
                ] {
                    let theirs: f64 = row[column].parse().unwrap();
                    let rel = rel_err(ours, theirs);
                    worst = worst.max(rel);
                    assert!(
                        rel <= 1e-9,
                        "{axis} level {j} {what}: {ours:e} vs {theirs:e}"
                    );
                }
            }
        }
        eprintln!("adis_wv: worst relative error {worst:e}");
    }
}
