//! Inference for a GMWM fit: the asymptotic sandwich covariance of the natural parameters,
//! Wald intervals on the optimiser's scale (or the reference's natural-scale ones) and the
//! delta-method standard errors of the physical parameters (see the module documentation of
//! [`crate::stochastic::gmwm`]).

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use super::GmwmError;
use super::data::WvData;
use super::objective::natural_jacobian;
use super::params::{logistic, n_params};
use crate::stochastic::distributions::normal_quantile;
use crate::stochastic::linalg::{jacobi_scaling, pseudo_inverse};
use crate::stochastic::process::{PhysicalParam, Process, ProcessKind};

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

pub(super) fn inference_data(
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

pub(super) fn physical_estimates(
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
