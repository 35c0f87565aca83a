//! The objective S(θ) = (ν̂ − ν(θ))ᵀ Ω (ν̂ − ν(θ)): the implied WV, the residuals and their
//! Jacobians, the [`Residuals`] interface the solver minimises, and the problem in all
//! transformed parameters used to check stationarity ([`full_gradient_norm`]).

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use super::data::WvData;
use super::params::{clamp_u, from_u, logistic, logistic_slope, n_params, to_u};
use crate::stochastic::process::{Process, ProcessKind};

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

/// How residuals are weighted: r = Ω^{1/2}(ν̂ − ν) with a diagonal, or r = L(ν̂ − ν) with
/// LᵀL = W.
pub(super) enum Weight {
    Diagonal(Vec<f64>),
    Full(DMatrix<f64>),
}

/// The implied WV of `processes` at `scales`, total and per component.
pub(super) fn implied_wv(processes: &[Process], scales: &[f64]) -> ImpliedWv {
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
pub(super) fn implied_total(processes: &[Process], data: &WvData) -> Vec<f64> {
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
pub(super) fn objective_of(processes: &[Process], data: &WvData) -> f64 {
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

/// Expands a per-distinct-scale matrix to rows.
pub(super) fn rows_of(per_scale: &DMatrix<f64>, data: &WvData) -> DMatrix<f64> {
    let mut out = DMatrix::zeros(data.len(), per_scale.ncols());
    for (i, &d) in data.row_scale.iter().enumerate() {
        out.row_mut(i).copy_from(&per_scale.row(d));
    }
    out
}

/// A least-squares problem for the optimiser: residuals r(u) and their Jacobian ∂r/∂u.
pub(super) trait Residuals {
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
pub(super) fn full_gradient_norm(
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

impl Weight {
    /// W^{1/2} v.
    pub(super) fn apply_vector(&self, v: &DVector<f64>) -> DVector<f64> {
        match self {
            Weight::Diagonal(w) => {
                DVector::from_iterator(v.len(), v.iter().zip(w).map(|(a, b)| a * b))
            }
            Weight::Full(l) => l * v,
        }
    }

    /// W^{1/2} M.
    pub(super) fn apply_matrix(&self, m: &DMatrix<f64>) -> DMatrix<f64> {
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
