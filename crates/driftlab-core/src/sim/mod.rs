//! Seeded simulators: sample paths of stochastic error models and static IMU logs.
//!
//! All randomness comes from [`rng`], keyed by a seed and stream identifiers, so every
//! simulation is reproducible bit for bit for any thread count.

pub mod calibration;
pub mod rng;
pub mod static_log;
pub mod trajectory;

use crate::stochastic::process::Process;

/// One sample path [u] of length `n` of the model `model` (a sum of independent processes,
/// per-sample parameters), from stream `stream` of `seed`.
///
/// Process `i` draws from part `i` of the stream ([`rng::part`]), so each component's
/// realisation depends only on (seed, stream, i) and not on the other components.
pub fn simulate_model(model: &[Process], n: usize, seed: u64, stream: u64) -> Vec<f64> {
    let mut out = vec![0.0; n];
    for (index, process) in (0u64..).zip(model) {
        process.simulate_into(&mut out, &mut rng::part(seed, stream, index));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Unbiased sample variance.
    fn variance(x: &[f64]) -> f64 {
        let n = x.len() as f64;
        let mean = x.iter().sum::<f64>() / n;
        x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)
    }

    /// Sample lag-1 autocorrelation (biased autocovariances, as in simts' ACF).
    fn lag1_autocorrelation(x: &[f64]) -> f64 {
        let mean = x.iter().sum::<f64>() / x.len() as f64;
        let c0: f64 = x.iter().map(|v| (v - mean).powi(2)).sum();
        let c1: f64 = x.windows(2).map(|w| (w[0] - mean) * (w[1] - mean)).sum();
        c1 / c0
    }

    /// Mean over `paths` independent paths of length `len` of X_t², for each t (the processes
    /// have mean 0, so this estimates Var X_t).
    fn second_moments(process: Process, paths: usize, len: usize, seed: u64) -> Vec<f64> {
        let mut rng = rng::stream(seed, 0);
        let mut sums = vec![0.0; len];
        let mut path = vec![0.0; len];
        for _ in 0..paths {
            path.fill(0.0);
            process.simulate_into(&mut path, &mut rng);
            for (s, x) in sums.iter_mut().zip(&path) {
                *s += x * x;
            }
        }
        sums.iter().map(|s| s / paths as f64).collect()
    }

    fn assert_within(actual: f64, expected: f64, tol: f64, what: &str) {
        assert!(
            (actual - expected).abs() <= tol,
            "{what}: {actual} vs {expected} (tolerance {tol})"
        );
    }

    const N: usize = 200_000;

    #[test]
    fn white_noise_variance() {
        let sigma2 = 2.5;
        let x = simulate_model(&[Process::WhiteNoise { sigma2 }], N, 11, 0);
        // Var(s²) = 2σ⁴/(N − 1) for Gaussian data: SE = σ²√(2/N) ≈ 0.0079; allow 5 SE.
        let se = sigma2 * (2.0 / N as f64).sqrt();
        assert_within(variance(&x), sigma2, 5.0 * se, "WN variance");
    }

    #[test]
    fn random_walk_variance_grows_linearly() {
        let gamma2 = 0.5;
        let (paths, len) = (20_000, 64);
        let m2 = second_moments(Process::RandomWalk { gamma2 }, paths, len, 12);
        // X_t ~ N(0, γ² t): the mean of X_t² over M paths has SE γ² t √(2/M) (1% here);
        // allow 5 SE. X_1 = γ Z_1 (start at 0) is the t = 1 case.
        for t in [1, 2, 8, 64] {
            let expected = gamma2 * t as f64;
            let se = expected * (2.0 / paths as f64).sqrt();
            assert_within(m2[t - 1], expected, 5.0 * se, "RW Var X_t");
        }
    }

    #[test]
    fn ar1_autocorrelation_and_variance() {
        let (phi, sigma2) = (0.9, 1.0);
        let x = simulate_model(&[Process::Ar1 { phi, sigma2 }], N, 13, 0);
        let gamma0 = sigma2 / (1.0 - phi * phi);
        // Bartlett: Var(γ̂(0)) ≈ (2γ(0)²/N)(1 + φ²)/(1 − φ²), SE ≈ 1% of γ(0); allow 5 SE.
        let se_var = gamma0 * (2.0 * (1.0 + phi * phi) / ((1.0 - phi * phi) * N as f64)).sqrt();
        assert_within(variance(&x), gamma0, 5.0 * se_var, "AR1 variance");
        // Var(ρ̂(1)) ≈ (1 − φ²)/N: SE ≈ 0.001; allow 5 SE.
        let se_rho = ((1.0 - phi * phi) / N as f64).sqrt();
        assert_within(lag1_autocorrelation(&x), phi, 5.0 * se_rho, "AR1 lag-1 ACF");
    }

    #[test]
    fn ar1_starts_stationary() {
        // Over many short paths, Var X_1 must already be σ²/(1 − φ²) (≈ 50 here), not σ² as
        // a start from 0 would give. SE of the mean of X_1² is γ(0)√(2/M) (1%); allow 5 SE.
        let (phi, sigma2, paths) = (0.99, 1.0, 20_000);
        let m2 = second_moments(Process::Ar1 { phi, sigma2 }, paths, 2, 14);
        let gamma0 = sigma2 / (1.0 - phi * phi);
        let se = gamma0 * (2.0 / paths as f64).sqrt();
        for v in m2 {
            assert_within(v, gamma0, 5.0 * se, "AR1 Var X_t at t = 1, 2");
        }
    }

    #[test]
    fn quantization_variance_and_correlation() {
        let q2 = 0.5;
        let x = simulate_model(&[Process::Quantization { q2 }], N, 15, 0);
        // X_t = √(12Q²)(U_t − U_{t−1}): Var = 12Q²·2/12 = 2Q², ρ(1) = −½, ρ(h > 1) = 0.
        // Bartlett for this MA(1): N·Var(γ̂(0)) ≤ 2Σ_h γ(h)² = 3γ(0)² (the uniform's negative
        // excess kurtosis only lowers it), so SE ≤ γ(0)√(3/N) ≈ 0.4%; allow 5 SE.
        let gamma0 = 2.0 * q2;
        let se_var = gamma0 * (3.0 / N as f64).sqrt();
        assert_within(variance(&x), gamma0, 5.0 * se_var, "QN variance");
        // Bartlett: N·Var(ρ̂(1)) = 1 − 3ρ1² + 4ρ1⁴ = 0.5 for ρ1 = −½; allow 5 SE.
        let se_rho = (0.5 / N as f64).sqrt();
        assert_within(lag1_autocorrelation(&x), -0.5, 5.0 * se_rho, "QN lag-1 ACF");
    }

    #[test]
    fn drift_is_an_exact_ramp() {
        let omega = 3e-4;
        let x = simulate_model(&[Process::Drift { omega }], 1000, 16, 0);
        assert_eq!(x[0], omega);
        assert_eq!(x[999], omega * 1000.0);
        // Least-squares slope against t: exact up to rounding.
        let n = x.len() as f64;
        let t_mean = (n + 1.0) / 2.0;
        let x_mean = x.iter().sum::<f64>() / n;
        let (mut sxy, mut sxx) = (0.0, 0.0);
        for (t, v) in (1..).map(f64::from).zip(&x) {
            sxy += (t - t_mean) * (v - x_mean);
            sxx += (t - t_mean).powi(2);
        }
        assert!((sxy / sxx - omega).abs() <= 1e-12 * omega);
    }

    #[test]
    fn same_seed_same_series_and_streams_differ() {
        let model = [
            Process::WhiteNoise { sigma2: 1.0 },
            Process::Quantization { q2: 0.1 },
            Process::RandomWalk { gamma2: 0.01 },
            Process::Ar1 {
                phi: 0.5,
                sigma2: 0.2,
            },
        ];
        let a = simulate_model(&model, 1000, 42, 3);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&a), bits(&simulate_model(&model, 1000, 42, 3)));
        let other_stream = simulate_model(&model, 1000, 42, 4);
        let other_seed = simulate_model(&model, 1000, 43, 3);
        assert!(a.iter().zip(&other_stream).all(|(x, y)| x != y));
        assert!(a.iter().zip(&other_seed).all(|(x, y)| x != y));
    }

    #[test]
    fn components_draw_from_their_own_parts() {
        // The model path is the sum of each component drawn from part i of the stream, so a
        // component's realisation does not depend on the others.
        let wn = Process::WhiteNoise { sigma2: 1.0 };
        let rw = Process::RandomWalk { gamma2: 0.1 };
        let both = simulate_model(&[wn, rw], 500, 8, 2);
        let mut rebuilt = simulate_model(&[wn], 500, 8, 2);
        rw.simulate_into(&mut rebuilt, &mut rng::part(8, 2, 1));
        assert_eq!(both, rebuilt);
    }
}
