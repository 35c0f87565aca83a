//! Model-based covariance of the Haar MODWT wavelet-variance estimator, with the correlation
//! between scales: the deterministic counterpart of the parametric bootstrap
//! ([`crate::stochastic::gmwm::bootstrap_wv_covariance`]), for the optimism of the WIC.
//!
//! **Asymptotic covariance.** For a Gaussian series, ν̂²_j = (1/M_j) Σ_t W²_{j,t} over the
//! M_j = N − 2^j + 1 brick-walled coefficients, and Cov(W²_a, W²_b) = 2 Cov(W_a, W_b)², so
//! Cov(ν̂²_j, ν̂²_k) = 2/(M_j M_k) Σ_{t,s} s_jk(s − t)² with s_jk(h) = Cov(W_{j,t}, W_{k,t+h}).
//! When the coefficients' correlation length is short against M this is
//! 2 C_jk / max(M_j, M_k) with C_jk = Σ_h s_jk(h)² = ∫_{−½}^{½} |H_j(f)|² |H_k(f)|² S(f)² df
//! (Parseval; f in cycles per sample), H_j the level-j Haar MODWT filter,
//! |H_j(f)|² = sin⁴(π f m)/(m² sin²(π f)), m = 2^{j−1}, and S the model's spectral density:
//! WN σ², QN 4Q² sin²(π f), RW γ²/(4 sin²(π f)), AR1 σ²/((1 − φ)² + 4φ sin²(π f)).
//! (Percival 1995's asymptotic variance, here for every pair of levels.)
//!
//! **Quadrature.** C_jk is integrated over [0, ½] (the integrand is even) with 8-point
//! Gauss–Legendre panels: exactly below f = K/m_k (K = 32), where the factors still oscillate
//! slowly (uniform panels of width 1/(2 m_k), the first one graded geometrically towards 0 so
//! a narrow low-frequency peak of S is resolved); above it the fast factor sin⁴(π f m_k) is
//! replaced by its mean 3/8, and above K/m_j both factors by the mean of their product
//! (35/128 for j = k, 7/64 for m_k = 2 m_j, 9/64 otherwise, for dyadic m), on log-spaced
//! panels (8 per octave). The switch points are integer multiples of every 1/m, where the
//! antiderivative of the oscillation vanishes, so the replacement errs by O(K⁻²). The same
//! quadrature of |H_j|² S reproduces the catalogue's implied WV ([`Process::implied_wv`]) to
//! ≈ 1e-6 relative (tested), which checks the spectra, the filters and the integrator.
//!
//! **Finite records.** At the top levels the filter is as long as the record (M_J = 1 when N
//! is a power of two), where 2C/M would overstate the variance by up to the filter length.
//! With ℓ_j = C_jj/(ν²_j)² (about the number of coefficients one coefficient is correlated
//! with), V_jk = 2 C_jk/(max(M_j, M_k) + √(ℓ_j ℓ_k) − 1): the asymptotic value when M ≫ ℓ
//! and, on the diagonal, the exact 2ν⁴_j of a single coefficient when M_j = 1. (The exact
//! sum has the triangular count min(M_j, M_k) − |h|-type weights; this interpolation matched
//! 2000-replicate bootstraps within their sampling error at every level, top levels
//! included, in the tests.) The matrix is then made positive semi-definite on the
//! correlation scale (negative eigenvalues of D^{−½} V D^{−½} set to 0, unit diagonal
//! restored), which keeps every variance.
//!
//! **Drift.** A drift ω t is deterministic: W_{j,t} = c_j + w_{j,t} with c_j = ω m_j/2, and
//! ν̂²_j gains 2 c_j w̄_j, w̄_j the mean of the stochastic coefficients, hence the addition
//! 4 c_j c_k Cov(w̄_j, w̄_k) (Gaussian: w̄ is uncorrelated with the squares). For a random walk
//! (and an AR1 whose correlation time exceeds the record) Σ_t W_{j,t} = Σ_u C_j(u) ε_u with
//! the cumulative weights C_j(u) = Σ_{t∈T_j} tri_j(t − u) (a plateau m_j/2 with S-shaped
//! ramps of width 2m_j; for the single top coefficient, a triangle), so
//! Cov = γ² Σ_u C_j(u) C_k(u)/(M_j M_k), evaluated exactly in closed form on a grid of 4096
//! points (the shapes are smooth on the scale of the record or the filter). Stationary
//! processes only enter through the two ends of the record, (T_end − T_start)/(2m M) with
//! independent triangular-weighted end sums T: a lower-order term, its variance capped at
//! their ν²_j (a mean of coefficients varies no more than one coefficient), correlation √(m_min/m_max)
//! between levels.
//!
//! **Scope.** Gaussian processes: the uniform quantisation noise has a negative excess
//! kurtosis that this ignores (it matters only at the first levels of QN-dominated data).
//! A robust WV is treated as the classical one with its variance divided by the biweight's
//! asymptotic efficiency ([`biweight_scale_efficiency`]). Tested against parametric-bootstrap
//! covariances of several models (variances and adjacent-scale correlations).

use nalgebra::{DMatrix, SymmetricEigen};

use crate::stochastic::process::Process;
use crate::stochastic::wavelet::{WaveletVariance, WvKind, biweight_scale_efficiency};

/// Number of oscillations of a factor below which it is integrated exactly.
const EXACT_OSCILLATIONS: f64 = 32.0;
/// Log-spaced panels per octave above the exact range.
const PANELS_PER_OCTAVE: f64 = 8.0;
/// Geometric sub-panels of the first panel towards f = 0.
const GRADED_PANELS: usize = 40;

/// 8-point Gauss–Legendre nodes (positive half) and weights on [−1, 1].
const GL_NODES: [f64; 4] = [
    0.183_434_642_495_649_8,
    0.525_532_409_916_329,
    0.796_666_477_413_626_7,
    0.960_289_856_497_536_3,
];
const GL_WEIGHTS: [f64; 4] = [
    0.362_683_783_378_362,
    0.313_706_645_877_887_3,
    0.222_381_034_453_374_5,
    0.101_228_536_290_376_3,
];

/// ∫_a^b g by 8-point Gauss–Legendre.
fn gauss_legendre(a: f64, b: f64, g: &impl Fn(f64) -> f64) -> f64 {
    let (mid, half) = ((a + b) / 2.0, (b - a) / 2.0);
    let mut s = 0.0;
    for (x, w) in GL_NODES.iter().zip(&GL_WEIGHTS) {
        s += w * (g(mid - half * x) + g(mid + half * x));
    }
    s * half
}

/// ∫_a^b g on log-spaced panels (a > 0).
fn log_panels(a: f64, b: f64, g: &impl Fn(f64) -> f64) -> f64 {
    if b <= a {
        return 0.0;
    }
    let panels = ((b / a).log2() * PANELS_PER_OCTAVE).ceil().max(1.0) as usize;
    let ratio = (b / a).powf(1.0 / panels as f64);
    let mut lo = a;
    let mut s = 0.0;
    for i in 0..panels {
        let hi = if i + 1 == panels { b } else { lo * ratio };
        s += gauss_legendre(lo, hi, g);
        lo = hi;
    }
    s
}

/// ∫_0^b g on uniform panels of width ≤ `width`, the first graded geometrically towards 0.
fn uniform_panels(b: f64, width: f64, g: &impl Fn(f64) -> f64) -> f64 {
    let panels = (b / width).ceil().max(1.0) as usize;
    let w = b / panels as f64;
    let mut s = 0.0;
    let mut hi = w;
    for _ in 0..GRADED_PANELS {
        s += gauss_legendre(hi / 2.0, hi, g);
        hi /= 2.0;
    }
    for i in 1..panels {
        s += gauss_legendre(i as f64 * w, (i + 1) as f64 * w, g);
    }
    s
}

/// ∫_a^b g on uniform panels of width ≤ `width`.
fn uniform_between(a: f64, b: f64, width: f64, g: &impl Fn(f64) -> f64) -> f64 {
    if b <= a {
        return 0.0;
    }
    let panels = ((b - a) / width).ceil().max(1.0) as usize;
    let w = (b - a) / panels as f64;
    (0..panels)
        .map(|i| gauss_legendre(a + i as f64 * w, a + (i + 1) as f64 * w, g))
        .sum()
}

/// Spectral density S(f) [u² per cycle/sample] of the stochastic (non-drift) processes at
/// frequency f [cycles/sample], given s = sin(π f).
fn spectrum(processes: &[Process], s: f64) -> f64 {
    let s2 = s * s;
    processes
        .iter()
        .map(|p| match *p {
            Process::WhiteNoise { sigma2 } => sigma2,
            Process::Quantization { q2 } => 4.0 * q2 * s2,
            Process::RandomWalk { gamma2 } => gamma2 / (4.0 * s2),
            Process::Ar1 { phi, sigma2 } => sigma2 / ((1.0 - phi).powi(2) + 4.0 * phi * s2),
            Process::Drift { .. } => 0.0,
        })
        .sum()
}

/// |H_m(f)|² = sin⁴(π f m)/(m² sin²(π f)) of the Haar MODWT filter with half-length m.
fn haar_gain(m: f64, f: f64, s: f64) -> f64 {
    let q = (std::f64::consts::PI * f * m).sin().powi(2) / (m * s);
    q * q
}

/// Mean of sin⁴(x) sin⁴(2^d x) over a period: 35/128, 7/64 and 9/64 for d = 0, 1, ≥ 2.
fn product_mean(d: u32) -> f64 {
    match d {
        0 => 35.0 / 128.0,
        1 => 7.0 / 64.0,
        _ => 9.0 / 64.0,
    }
}

/// C_jk = ∫_{−½}^{½} |H_a|² |H_b|² S² df for half-lengths a ≤ b (powers of two).
fn c_integral(processes: &[Process], a: f64, b: f64) -> f64 {
    let pi = std::f64::consts::PI;
    let f_a = (EXACT_OSCILLATIONS / b).min(0.5);
    let f_b = (EXACT_OSCILLATIONS / a).min(0.5);
    let sp = |f: f64| {
        let s = (pi * f).sin();
        (s, spectrum(processes, s))
    };
    let exact = |f: f64| {
        let (s, sf) = sp(f);
        haar_gain(a, f, s) * haar_gain(b, f, s) * sf * sf
    };
    // b's factor averaged: 3/8 / (b² s²).
    let one_fast = |f: f64| {
        let (s, sf) = sp(f);
        haar_gain(a, f, s) * 0.375 / (b * b * s * s) * sf * sf
    };
    let d = (b / a).log2().round() as u32;
    let both_fast = |f: f64| {
        let (s, sf) = sp(f);
        product_mean(d) / (a * a * b * b * s.powi(4)) * sf * sf
    };
    let mut total = uniform_panels(f_a, 0.5 / b, &exact);
    if f_b > f_a {
        // a's factor varies slowly below 1/a: log panels; above, uniform ones of 1/(2a).
        let knee = (1.0 / a).clamp(f_a, f_b);
        total += log_panels(f_a, knee, &one_fast);
        total += uniform_between(knee, f_b, 0.5 / a, &one_fast);
    }
    if f_b < 0.5 {
        total += log_panels(f_b, 0.5, &both_fast);
    }
    2.0 * total
}

/// ν²_j = ∫_{−½}^{½} |H_m|² S df by the same quadrature (a check of the spectra and panels).
#[cfg(test)]
fn wv_integral(processes: &[Process], m: f64) -> f64 {
    let pi = std::f64::consts::PI;
    let f_a = (EXACT_OSCILLATIONS / m).min(0.5);
    let exact = |f: f64| {
        let s = (pi * f).sin();
        haar_gain(m, f, s) * spectrum(processes, s)
    };
    let fast = |f: f64| {
        let s = (pi * f).sin();
        0.375 / (m * m * s * s) * spectrum(processes, s)
    };
    let mut total = uniform_panels(f_a, 0.5 / m, &exact);
    if f_a < 0.5 {
        total += log_panels(f_a, 0.5, &fast);
    }
    2.0 * total
}

/// Points of the grid on which the cumulative weights of the coefficient means are sampled.
const SHAPE_POINTS: usize = 4096;

/// F(k) = Σ_{i ≤ k} tri(i) for the cumulative Haar filter of half-length m,
/// tri(i) = (i + 1)/(2m) for 0 ≤ i < m, (2m − 1 − i)/(2m) for m ≤ i < 2m (k continuous).
fn triangle_cdf(m: f64, k: f64) -> f64 {
    if k < 0.0 {
        0.0
    } else if k < m {
        (k + 1.0) * (k + 2.0) / (4.0 * m)
    } else if k < 2.0 * m - 1.0 {
        let r = k - m + 1.0;
        (m + 1.0) / 4.0 + (r * (2.0 * m - 1.0) - r * (k + m) / 2.0) / (2.0 * m)
    } else {
        m / 2.0
    }
}

/// The cumulative weight C_j(u) = Σ_{t ∈ T_j} tri(t − u) of the sum of the level's brick-walled
/// coefficients on the increment at sample u (a random walk's Σ_t W_t = Σ_u C(u) ε_u), for
/// half-length m in a record of n samples: a plateau m/2 with S-shaped ramps of width 2m.
fn cumulative_weight(m: f64, n: f64, u: f64) -> f64 {
    triangle_cdf(m, (n - 1.0 - u).min(2.0 * m - 1.0)) - triangle_cdf(m, 2.0 * m - 2.0 - u)
}

/// The random-walk-like (γ² per sample) and stationary (one-sample variance) parts of the
/// processes, for the coefficient means: a random walk, and an AR1 whose correlation time
/// exceeds the record (γ² = its innovation variance), count as random walks; white noise,
/// quantisation and the other AR1s as stationary, with their variance of one sample.
fn walk_and_stationary(processes: &[Process], n: f64) -> (f64, Vec<(Process, f64)>) {
    let mut gamma2 = 0.0;
    let mut stationary = Vec::new();
    for p in processes {
        match *p {
            Process::RandomWalk { gamma2: g } => gamma2 += g,
            Process::Ar1 { phi, sigma2 } if phi >= 1.0 || -1.0 / phi.ln() > n => gamma2 += sigma2,
            Process::WhiteNoise { .. } | Process::Quantization { .. } | Process::Ar1 { .. } => {
                stationary.push((*p, p.stationary_variance().unwrap_or(0.0)));
            }
            Process::Drift { .. } => {}
        }
    }
    (gamma2, stationary)
}

/// Var(T)/m⁴-type end term of the stationary processes for half-length m: the mean of a
/// level's coefficients telescopes to (T_end − T_start)/(2m M), T the triangular-weighted
/// sums (weights summing to m²) at the two ends, independent for a stationary process when
/// M ≫ m. Var(T_end − T_start)/m⁴: white noise 2σ²(2m² + 1)/(3m³), quantisation 4Q²/m³, an
/// AR1 2σ²_GM min(1, 4τ_c/(3m)), τ_c = −1/ln φ (exact for τ_c ≫ m and τ_c ≪ m).
fn stationary_end_variance(stationary: &[(Process, f64)], m: f64) -> f64 {
    stationary
        .iter()
        .map(|&(p, var)| match p {
            Process::WhiteNoise { sigma2 } => {
                2.0 * sigma2 * (2.0 * m * m + 1.0) / (3.0 * m.powi(3))
            }
            Process::Quantization { q2 } => 4.0 * q2 / m.powi(3),
            Process::Ar1 { phi, .. } => 2.0 * var * (-4.0 / (3.0 * m * phi.abs().ln())).min(1.0),
            _ => 0.0,
        })
        .sum()
}

/// The covariance [u⁴] of the wavelet variance `wv` (its levels, N, M_j and estimator) under
/// `processes` (per-sample parameters), levels × levels; see the module documentation.
pub fn haar_wv_covariance(processes: &[Process], wv: &WaveletVariance) -> DMatrix<f64> {
    let levels = wv.len();
    let stochastic: Vec<Process> = processes
        .iter()
        .copied()
        .filter(|p| !matches!(p, Process::Drift { .. }))
        .collect();
    let omega: f64 = processes
        .iter()
        .map(|p| match *p {
            Process::Drift { omega } => omega,
            _ => 0.0,
        })
        .sum();
    let half: Vec<f64> = wv.scales.iter().map(|t| t / 2.0).collect();
    let m: Vec<f64> = wv.coefficients.iter().map(|&c| c as f64).collect();
    let mut c = DMatrix::zeros(levels, levels);
    for j in 0..levels {
        for k in j..levels {
            let (a, b) = if half[j] <= half[k] {
                (half[j], half[k])
            } else {
                (half[k], half[j])
            };
            let v = c_integral(&stochastic, a, b);
            c[(j, k)] = v;
            c[(k, j)] = v;
        }
    }
    let nu: Vec<f64> = wv
        .scales
        .iter()
        .map(|&t| stochastic.iter().map(|p| p.implied_wv(t)).sum())
        .collect();
    // ℓ_j = C_jj/ν⁴_j: about how many coefficients one coefficient is correlated with.
    let length: Vec<f64> = (0..levels).map(|j| c[(j, j)] / (nu[j] * nu[j])).collect();
    let efficiency = match wv.kind {
        WvKind::Classical => 1.0,
        WvKind::Robust { c: tuning, .. } => biweight_scale_efficiency(tuning),
    };
    // The drift's part, 4 c_j c_k Cov(w̄_j, w̄_k): for the random walk from the cumulative
    // weights sampled on a grid, γ² Σ_u C_j(u) C_k(u)/(M_j M_k); for the stationary
    // processes from the two ends, with the variance capped at their ν_j (a mean of coefficients
    // varies no more than one coefficient) and correlation √(m_min/m_max) between levels.
    let n = wv.n as f64;
    let (gamma2, stationary) = walk_and_stationary(&stochastic, n);
    let mean_cov = if omega != 0.0 {
        let step = n / SHAPE_POINTS as f64;
        let shapes: Vec<Vec<f64>> = half
            .iter()
            .map(|&h| {
                (0..SHAPE_POINTS)
                    .map(|i| cumulative_weight(h, n, (i as f64 + 0.5) * step))
                    .collect()
            })
            .collect();
        let ends: Vec<f64> = (0..levels)
            .map(|j| {
                let end = half[j] * half[j] * stationary_end_variance(&stationary, half[j])
                    / (4.0 * m[j] * m[j]);
                let nu_stationary: f64 = stationary
                    .iter()
                    .map(|(p, _)| p.implied_wv(wv.scales[j]))
                    .sum();
                end.min(nu_stationary)
            })
            .collect();
        DMatrix::from_fn(levels, levels, |j, k| {
            let walk = gamma2
                * step
                * shapes[j]
                    .iter()
                    .zip(&shapes[k])
                    .map(|(a, b)| a * b)
                    .sum::<f64>()
                / (m[j] * m[k]);
            let (lo, hi) = (half[j].min(half[k]), half[j].max(half[k]));
            walk + (ends[j] * ends[k]).sqrt() * (lo / hi).sqrt()
        })
    } else {
        DMatrix::zeros(levels, levels)
    };
    let mut v = DMatrix::zeros(levels, levels);
    for j in 0..levels {
        for k in 0..levels {
            let stochastic_part =
                2.0 * c[(j, k)] / (m[j].max(m[k]) + (length[j] * length[k]).sqrt() - 1.0);
            // c_j = ω m_j/2.
            let drift_part = omega * omega * half[j] * half[k] * mean_cov[(j, k)];
            v[(j, k)] = stochastic_part / efficiency + drift_part;
        }
    }
    nearest_positive_semidefinite(&v)
}

/// V made positive semi-definite on the correlation scale (the variances span many orders of
/// magnitude): R = D^{−½} V D^{−½}, its negative eigenvalues set to 0, rescaled to unit
/// diagonal, V' = D^{½} R' D^{½}. Leaves a positive semi-definite V unchanged.
fn nearest_positive_semidefinite(v: &DMatrix<f64>) -> DMatrix<f64> {
    let n = v.nrows();
    let d: Vec<f64> = (0..n).map(|i| v[(i, i)].max(0.0).sqrt()).collect();
    if d.iter().any(|&x| x == 0.0 || !x.is_finite()) {
        return v.clone();
    }
    let r = DMatrix::from_fn(n, n, |i, j| 0.5 * (v[(i, j)] + v[(j, i)]) / (d[i] * d[j]));
    let eig = SymmetricEigen::new(r.clone());
    if eig.eigenvalues.iter().all(|&x| x >= 0.0) {
        return v.clone();
    }
    let clipped = eig.eigenvalues.map(|x| x.max(0.0));
    let r = &eig.eigenvectors * DMatrix::from_diagonal(&clipped) * eig.eigenvectors.transpose();
    DMatrix::from_fn(n, n, |i, j| {
        r[(i, j)] / (r[(i, i)] * r[(j, j)]).sqrt() * d[i] * d[j]
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stochastic::gmwm::bootstrap_wv_covariance;
    use crate::stochastic::wavelet::{LevelConvention, classical_wv, max_levels};

    fn relative(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs()
    }

    #[test]
    fn quadrature_reproduces_the_implied_wavelet_variance() {
        let cases = [
            Process::WhiteNoise { sigma2: 2.0 },
            Process::Quantization { q2: 0.3 },
            Process::RandomWalk { gamma2: 1e-4 },
            Process::Ar1 {
                phi: 0.2,
                sigma2: 1.0,
            },
            Process::Ar1 {
                phi: 0.999,
                sigma2: 1e-3,
            },
            Process::Ar1 {
                phi: 1.0 - 1e-7,
                sigma2: 1e-6,
            },
        ];
        for p in cases {
            for j in 1..=22 {
                let tau = 2f64.powi(j);
                let q = wv_integral(&[p], tau / 2.0);
                let e = p.implied_wv(tau);
                assert!(relative(q, e) < 2e-6, "{p:?} τ = {tau}: {q} vs {e}");
            }
        }
    }

    #[test]
    fn white_noise_variance_of_the_first_level() {
        // W_1 = (x_t − x_{t−1})/2: s(0) = σ²/2, s(±1) = −σ²/4, so C_11 = 3σ⁴/8 and
        // Var ν̂²_1 = 3σ⁴/(4M) (up to O(1/M²)).
        let sigma2 = 1.7;
        let x = vec![0.0; 1 << 12];
        let wv = classical_wv(&x, 8, 0.05);
        let v = haar_wv_covariance(&[Process::WhiteNoise { sigma2 }], &wv);
        let m = wv.coefficients[0] as f64;
        assert!(relative(v[(0, 0)], 3.0 * sigma2 * sigma2 / (4.0 * m)) < 1e-3);
        // Level 2, h = (1, 1, −1, −1)/4: s(0) = σ²/4, s(±1) = σ²/16, s(±2) = −σ²/8,
        // s(±3) = −σ²/16, so C = σ⁴(16 + 2 + 8 + 2)/256 = 7σ⁴/64 and ℓ = C/(σ²/4)² = 1.75.
        let m2 = wv.coefficients[1] as f64;
        let expected = 2.0 * 7.0 * sigma2 * sigma2 / 64.0 / (m2 + 1.75 - 1.0);
        assert!(relative(v[(1, 1)], expected) < 1e-3, "{}", v[(1, 1)]);
    }

    /// Compares the analytic covariance with a bootstrap of `replicates` series: every
    /// level's variance within `tol_var` (relative), adjacent-level correlations within
    /// `tol_rho`.
    fn against_bootstrap(processes: &[Process], n: usize, replicates: usize, tol_var: f64) {
        let x = vec![0.0; n];
        let wv = classical_wv(&x, max_levels(n, LevelConvention::Estimation), 0.05);
        let analytic = haar_wv_covariance(processes, &wv);
        let boot = bootstrap_wv_covariance(processes, &wv, replicates, 11);
        // Relative sd of a sample variance from B Gaussian-ish replicates ≈ √(2/B); the
        // tolerance must exceed a few of those.
        for j in 0..wv.len() {
            let (a, b) = (analytic[(j, j)], boot[(j, j)]);
            eprintln!(
                "level {}: analytic {a:.4e}, bootstrap {b:.4e}, ratio {:.3}",
                j + 1,
                a / b
            );
            assert!((a / b).ln().abs() < tol_var, "level {}: {a} vs {b}", j + 1);
        }
        // Correlations of every pair; a sample correlation from B replicates errs by
        // ≈ (1 − ρ²)/√B ≈ 0.02.
        let rho = |v: &DMatrix<f64>, j: usize, k: usize| v[(j, k)] / (v[(j, j)] * v[(k, k)]).sqrt();
        let mut worst = (0.0f64, 0, 0);
        for j in 0..wv.len() {
            for k in j + 1..wv.len() {
                let d = (rho(&analytic, j, k) - rho(&boot, j, k)).abs();
                if d > worst.0 {
                    worst = (d, j + 1, k + 1);
                }
            }
        }
        for j in 0..wv.len() - 1 {
            eprintln!(
                "levels {}–{}: ρ analytic {:.3}, bootstrap {:.3}",
                j + 1,
                j + 2,
                rho(&analytic, j, j + 1),
                rho(&boot, j, j + 1)
            );
        }
        eprintln!(
            "largest correlation difference {:.3} (levels {}, {})",
            worst.0, worst.1, worst.2
        );
        assert!(worst.0 < 0.15, "{worst:?}");
    }

    #[test]
    fn matches_the_bootstrap_for_gm_wn_rw() {
        // 2GM + WN + RW, N = 2^14 (J = 14, M_14 = 1), 2000 replicates.
        let truth = [
            Process::WhiteNoise { sigma2: 1.0 },
            Process::Ar1 {
                phi: 0.9,
                sigma2: 0.05,
            },
            Process::Ar1 {
                phi: 0.995,
                sigma2: 0.002,
            },
            Process::RandomWalk { gamma2: 1e-5 },
        ];
        against_bootstrap(&truth, 1 << 14, 2000, 0.25);
    }

    #[test]
    fn matches_the_bootstrap_for_qn_wn_rw_dr() {
        let truth = [
            Process::WhiteNoise { sigma2: 1.0 },
            Process::Quantization { q2: 0.5 },
            Process::RandomWalk { gamma2: 1e-5 },
            Process::Drift { omega: 1e-4 },
        ];
        against_bootstrap(&truth, 1 << 14, 2000, 0.25);
    }
}
