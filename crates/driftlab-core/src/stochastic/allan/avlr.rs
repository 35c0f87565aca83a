//! The AVLR-like fit: a non-negative sum of noise terms fitted to the Allan variance in log
//! space (Gauss–Newton steps, each a non-negative least squares).

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use super::AllanError;
use super::estimator::{AllanPoint, AllanVariance};
use super::terms::NoiseTerm;
use crate::stochastic::nnls::nnls;
use crate::stochastic::process::Process;

/// How the points of [`fit_avlr`] are weighted.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AvlrWeighting {
    /// By ν_i/2, the inverse of Var ln AVAR_i ≈ 2/ν_i, with ν_i the point's EDF (or
    /// N/n − 1 when the intervals were not chi-square ones): precise short-τ points count
    /// more than the few-cluster long-τ ones.
    Edf,
    /// Every point alike (as avar's `avlr`).
    Uniform,
}

/// Options of [`fit_avlr`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AvlrOptions {
    /// The terms to fit, each at most once.
    pub terms: Vec<NoiseTerm>,
    /// Closed τ intervals [s] whose points enter the fit; empty = every point.
    pub tau_ranges_s: Vec<(f64, f64)>,
    pub weighting: AvlrWeighting,
}

impl AvlrOptions {
    /// These terms over every point, EDF-weighted.
    pub fn new(terms: &[NoiseTerm]) -> Self {
        AvlrOptions {
            terms: terms.to_vec(),
            tau_ranges_s: Vec::new(),
            weighting: AvlrWeighting::Edf,
        }
    }
}

/// One fitted term.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct AvlrTerm {
    pub term: NoiseTerm,
    /// Coefficient ≥ 0 [unit of the term, see [`NoiseTerm::si_unit`]].
    pub value: f64,
}

/// A sum of noise terms fitted to the Allan variance.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AvlrFit {
    /// The fitted terms, in the order requested.
    pub terms: Vec<AvlrTerm>,
    /// Sampling interval of the series [s].
    pub dt_s: f64,
    /// The points used: τ [s], empirical AVAR [u²] and fitted AVAR [u²].
    pub tau_s: Vec<f64>,
    pub avar: Vec<f64>,
    pub fitted_avar: Vec<f64>,
    /// √(mean (ln fitted − ln empirical)²) over the points used [-].
    pub rms_log_residual: f64,
    /// Gauss–Newton iterations of the log-space refinement.
    pub iterations: usize,
}

impl AvlrFit {
    /// The fitted coefficient of `term`, if it was fitted.
    pub fn value(&self, term: NoiseTerm) -> Option<f64> {
        self.terms.iter().find(|t| t.term == term).map(|t| t.value)
    }

    /// The model AVAR [u²] at averaging time τ [s].
    pub fn avar_at(&self, tau_s: f64) -> f64 {
        let n = tau_s / self.dt_s;
        self.terms
            .iter()
            .map(|t| t.value * t.value * t.term.unit_avar(n, self.dt_s))
            .sum()
    }

    /// The fitted terms as catalogue processes (per-sample parameters at the series' dt);
    /// BI has no catalogue process and is left out.
    pub fn processes(&self) -> Vec<Process> {
        self.terms
            .iter()
            .filter_map(|t| t.term.to_process(t.value, self.dt_s))
            .collect()
    }
}

/// Fits AVAR(τ) = Σ_j c_j² f_j(τ) over the chosen terms and τ ranges, c_j ≥ 0, with f_j the
/// unit-coefficient AVAR of each term ([`NoiseTerm::unit_avar`]: 3/τ², 1/τ, 2 ln 2/π,
/// τ/3 + dt/(6n), τ²/2). The model is linear in the squared coefficients.
///
/// Objective: Σ_i w_i (ln model_i − ln AVAR_i)² (log space, as avar's `avlr` fits log ADEV),
/// w_i by [`AvlrWeighting`]. Start: weighted non-negative least squares in the relative
/// residuals (model_i − AVAR_i)/AVAR_i; then Gauss–Newton on the log residuals, each step a
/// non-negative least-squares problem in the squared coefficients (the log linearised at the
/// current model), with step halving so the objective never increases; stop when it
/// decreases by less than 1e-12 relative (at most 100 steps). The NNLS problems are solved by
/// the Lawson–Hanson active-set algorithm of `stochastic::nnls` (the one the GMWM uses for its
/// amplitudes). Deterministic.
pub fn fit_avlr(av: &AllanVariance, options: &AvlrOptions) -> Result<AvlrFit, AllanError> {
    let terms = &options.terms;
    if terms.is_empty() || (1..terms.len()).any(|i| terms[..i].contains(&terms[i])) {
        return Err(AllanError::InvalidTerms);
    }
    let in_range = |tau: f64| {
        options.tau_ranges_s.is_empty()
            || options
                .tau_ranges_s
                .iter()
                .any(|&(lo, hi)| tau >= lo && tau <= hi)
    };
    let used: Vec<&AllanPoint> = av
        .points
        .iter()
        .filter(|p| p.avar.is_finite() && p.avar > 0.0 && in_range(p.tau_s))
        .collect();
    if used.is_empty() {
        return Err(AllanError::NoPoints);
    }
    let basis: Vec<Vec<f64>> = used
        .iter()
        .map(|p| {
            terms
                .iter()
                .map(|t| t.unit_avar(p.cluster_samples as f64, av.dt_s))
                .collect()
        })
        .collect();
    let avar: Vec<f64> = used.iter().map(|p| p.avar).collect();
    let weights: Vec<f64> = used
        .iter()
        .map(|p| point_weight(av, p, options.weighting))
        .collect();
    let LogSpaceFit {
        coefficients: c,
        iterations,
        ..
    } = log_space_fit(&basis, &avar, &weights);
    let fitted_avar = basis_model(&basis, &c);
    let rms_log_residual = (fitted_avar
        .iter()
        .zip(&avar)
        .map(|(m, y)| (m / y).ln().powi(2))
        .sum::<f64>()
        / avar.len() as f64)
        .sqrt();
    Ok(AvlrFit {
        terms: terms
            .iter()
            .zip(&c)
            .map(|(&term, &c2)| AvlrTerm {
                term,
                value: c2.max(0.0).sqrt(),
            })
            .collect(),
        dt_s: av.dt_s,
        tau_s: used.iter().map(|p| p.tau_s).collect(),
        avar,
        fitted_avar,
        rms_log_residual,
        iterations,
    })
}

/// The weight of an AV point in a log-space fit ([`AvlrWeighting`]).
pub(crate) fn point_weight(av: &AllanVariance, p: &AllanPoint, weighting: AvlrWeighting) -> f64 {
    match weighting {
        AvlrWeighting::Uniform => 1.0,
        AvlrWeighting::Edf => {
            0.5 * p
                .edf
                .unwrap_or(av.n_samples as f64 / p.cluster_samples as f64 - 1.0)
        }
    }
}

/// Σ_j c_j basis_ij for every row i.
pub(crate) fn basis_model(basis: &[Vec<f64>], c: &[f64]) -> Vec<f64> {
    basis
        .iter()
        .map(|row| row.iter().zip(c).map(|(f, c)| f * c).sum())
        .collect()
}

/// The result of [`log_space_fit`].
pub(crate) struct LogSpaceFit {
    /// Coefficients c_j ≥ 0 of the basis columns.
    pub coefficients: Vec<f64>,
    /// Σ_i w_i (ln model_i − ln AVAR_i)² at the solution.
    pub objective: f64,
    pub iterations: usize,
}

/// min over c ≥ 0 of Σ_i w_i (ln Σ_j c_j basis_ij − ln avar_i)², as described at
/// [`fit_avlr`] (start from the relative-residual NNLS, then Gauss–Newton steps in log space,
/// each an NNLS problem, with step halving). `basis` has one row per point and one column per
/// term.
pub(crate) fn log_space_fit(basis: &[Vec<f64>], avar: &[f64], weights: &[f64]) -> LogSpaceFit {
    let model = |c: &[f64]| basis_model(basis, c);
    let objective = |c: &[f64]| -> f64 {
        model(c)
            .iter()
            .zip(avar)
            .zip(weights)
            .map(|((m, y), w)| {
                if *m > 0.0 {
                    w * (m / y).ln().powi(2)
                } else {
                    f64::INFINITY
                }
            })
            .sum()
    };
    // min ‖diag(√w_i / scale_i)·basis·c − diag(√w_i)·rhs‖ over c ≥ 0.
    let columns = basis.first().map_or(0, Vec::len);
    let weighted_nnls = |scales: &[f64], rhs: &[f64]| -> Vec<f64> {
        let a = DMatrix::from_fn(basis.len(), columns, |i, j| {
            basis[i][j] * weights[i].sqrt() / scales[i]
        });
        let y = DVector::from_iterator(
            rhs.len(),
            rhs.iter().zip(weights).map(|(b, w)| b * w.sqrt()),
        );
        nnls(&a, &y).0.iter().copied().collect()
    };
    // Start: relative residuals.
    let mut c = weighted_nnls(avar, &vec![1.0; avar.len()]);
    let mut f = objective(&c);
    let mut iterations = 0;
    while iterations < 100 && f.is_finite() && f > 0.0 {
        iterations += 1;
        // ln m(c') ≈ ln m_i + (A_i c' − m_i)/m_i: minimise Σ w_i (A_i c'/m_i − b_i)² with
        // b_i = 1 + ln(y_i/m_i), c' ≥ 0.
        let m = model(&c);
        let b: Vec<f64> = m
            .iter()
            .zip(avar)
            .map(|(mi, y)| 1.0 + (y / mi).ln())
            .collect();
        let target = weighted_nnls(&m, &b);
        let mut step = 1.0;
        let mut accepted = None;
        for _ in 0..40 {
            let trial: Vec<f64> = c
                .iter()
                .zip(&target)
                .map(|(a, b)| a + step * (b - a))
                .collect();
            let ft = objective(&trial);
            if ft < f {
                accepted = Some((trial, ft));
                break;
            }
            step *= 0.5;
        }
        let Some((trial, ft)) = accepted else { break };
        let decrease = f - ft;
        c = trial;
        f = ft;
        if decrease <= 1e-12 * f {
            break;
        }
    }
    LogSpaceFit {
        coefficients: c,
        objective: f,
        iterations,
    }
}
