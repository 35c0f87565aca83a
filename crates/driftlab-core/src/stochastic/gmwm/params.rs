//! The optimiser's parametrisation: processes ↔ transformed parameters (logit φ of every GM,
//! ln of every amplitude) within their bounds, and the canonical order of the components
//! (kinds GM, WN, QN, RW, DR; GMs by φ ascending after a fit).

use super::GmwmError;
use crate::stochastic::model::Model;
use crate::stochastic::process::{Process, ProcessKind};

/// Bound on |logit φ|: 1 − φ ≥ 2.3e-16, φ ≥ 2.3e-16.
pub(super) const LOGIT_BOUND: f64 = 36.0;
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

pub(super) fn logistic(u: f64) -> f64 {
    1.0 / (1.0 + (-u).exp())
}

/// φ(1 − φ) at φ = logistic(u), without forming 1 − φ.
pub(super) fn logistic_slope(u: f64) -> f64 {
    1.0 / ((1.0 + (-u).exp()) * (1.0 + u.exp()))
}

pub(super) fn clamp_u(kinds: &[ProcessKind], u: &mut [f64]) {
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
pub(super) fn to_u(processes: &[Process]) -> Vec<f64> {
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
pub(super) fn from_u(kinds: &[ProcessKind], u: &[f64]) -> Vec<Process> {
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
pub(super) fn canonical_order(processes: &[Process]) -> Vec<Process> {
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
pub(super) fn sort_gms(processes: Vec<Process>) -> Vec<Process> {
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

pub(super) fn check_processes(model: &Model, processes: &[Process]) -> Result<(), GmwmError> {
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

/// logit φ of the GMs of `processes` (canonical order).
pub(super) fn gm_logits(processes: &[Process]) -> Vec<f64> {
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

pub(super) fn n_params(kind: ProcessKind) -> usize {
    crate::stochastic::model::parameter_count(kind)
}
