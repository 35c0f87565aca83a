//! The covariance of the wavelet variance under a fitted model by parametric bootstrap (for
//! [`super::inference`] with a full V, and for the optimism term of the WIC).

use nalgebra::DMatrix;
use rayon::prelude::*;

use crate::sim::simulate_model;
use crate::stochastic::process::Process;
use crate::stochastic::wavelet::{WaveletVariance, WvKind, classical_wv, robust_wv};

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
