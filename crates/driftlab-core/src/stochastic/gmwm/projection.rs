//! Variable projection: the objective as a function of the GMs' logit φ only, the amplitudes
//! being the exact non-negative least-squares solution for each φ.

use nalgebra::{DMatrix, DVector};

use super::data::WvData;
use super::objective::{Residuals, Weight, rows_of};
use super::params::{LOGIT_BOUND, logistic, logistic_slope};
use crate::stochastic::linalg::svd;
use crate::stochastic::nnls::nnls_from;
use crate::stochastic::process::{Process, ProcessKind};

/// The objective in the GMs' logit φ only ("variable projection", Golub & Pereyra): for given
/// φ the implied WV is linear in the amplitudes a = (σ²_GM…, σ²_WN, Q², γ², ω²), so the best
/// amplitudes are a non-negative least-squares solution, computed exactly; the residual is
/// r(φ) = W^{1/2}(ν̂ − M(φ) a*(φ)), M the components' WVs at unit amplitude.
pub(super) struct Projected<'a> {
    pub(super) kinds: Vec<ProcessKind>,
    pub(super) data: &'a WvData,
    pub(super) weight: &'a Weight,
    pub(super) gms: usize,
    /// The free set of the last inner solution: tried first by the next one (see
    /// [`nnls_from`]). A problem is used by one thread at a time, in a fixed order.
    pub(super) last_free: std::cell::RefCell<Option<Vec<bool>>>,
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
    pub(super) fn new(
        kinds: &[ProcessKind],
        data: &'a WvData,
        weight: &'a Weight,
    ) -> Projected<'a> {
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
    pub(super) fn processes(&self, u: &[f64]) -> Vec<Process> {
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
