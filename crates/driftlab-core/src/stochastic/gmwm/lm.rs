//! The Levenberg–Marquardt solver of the GMWM (MINPACK column scaling, Nielsen's damping
//! update, geodesic acceleration, steps from one SVD per iteration) and its stopping rules.

use nalgebra::DVector;
use serde::{Deserialize, Serialize};

use super::FitOptions;
use super::objective::Residuals;
use crate::stochastic::linalg::svd;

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

pub(super) struct LmResult {
    pub(super) u: Vec<f64>,
    pub(super) objective: f64,
    pub(super) iterations: usize,
    pub(super) gradient_norm: f64,
    pub(super) converged: bool,
    pub(super) stop: StopReason,
}

/// Minimises ‖r(u)‖² from `u0` (see [`crate::stochastic::gmwm`] for the algorithm and the
/// stopping rules).
pub(super) fn levenberg_marquardt(
    problem: &dyn Residuals,
    u0: &[f64],
    options: &FitOptions,
) -> LmResult {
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
