//! The generated starting values of the GMs' logit φ (greedy, peel, spread, reference draws;
//! the order is in the module documentation of [`crate::stochastic::gmwm`]).

use rand::Rng;
use serde::{Deserialize, Serialize};

use super::FitOptions;
use super::data::WvData;
use super::lm::levenberg_marquardt;
use super::objective::{Residuals, implied_total};
use super::params::{canonical_order, gm_logits};
use super::projection::Projected;
use crate::sim::rng;
use crate::stochastic::process::{Process, ProcessKind};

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
pub(super) fn generated_starts(
    problem: &Projected,
    options: &FitOptions,
) -> Vec<(StartKind, Vec<f64>)> {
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
