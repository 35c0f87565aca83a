//! Error models in continuous-time physical units, independent of any sampling rate — the
//! form of a datasheet or a publication — turned into the catalogue's per-sample processes
//! once the sampling interval is known.

use serde::{Deserialize, Serialize};

use crate::stochastic::process::Process;

/// One error term with physical parameters (SI, u the sensor's rate unit: rad/s or m/s²).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum PhysicalTerm {
    /// White noise of density N [u·√s] (ARW in rad/√s, VRW in m/s/√s).
    WhiteNoise { density: f64 },
    /// Quantization noise of coefficient Q [u·s] (rad, m/s).
    Quantization { coefficient: f64 },
    /// Random walk of coefficient K [u/√s] (RRW in rad/s/√s, AccRW in m/s²/√s).
    RandomWalk { coefficient: f64 },
    /// Drift (rate ramp) of slope R [u/s].
    Drift { slope: f64 },
    /// First-order Gauss–Markov process: inverse correlation time β [1/s], stationary σ [u].
    GaussMarkov { beta_per_s: f64, sigma: f64 },
}

impl PhysicalTerm {
    /// The catalogue process of this term sampled every `dt` [s].
    pub fn process(&self, dt: f64) -> Process {
        match *self {
            Self::WhiteNoise { density } => Process::white_noise_from_density(density, dt),
            Self::Quantization { coefficient } => {
                Process::quantization_from_coefficient(coefficient, dt)
            }
            Self::RandomWalk { coefficient } => {
                Process::random_walk_from_coefficient(coefficient, dt)
            }
            Self::Drift { slope } => Process::drift_from_slope(slope, dt),
            Self::GaussMarkov { beta_per_s, sigma } => {
                Process::gauss_markov(beta_per_s, sigma * sigma, dt)
            }
        }
    }
}

/// The processes of `terms` sampled every `dt` [s], in the order given.
pub fn processes(terms: &[PhysicalTerm], dt: f64) -> Vec<Process> {
    terms.iter().map(|t| t.process(dt)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn values(p: &Process) -> Vec<f64> {
        match *p {
            Process::WhiteNoise { sigma2 } => vec![sigma2],
            Process::Quantization { q2 } => vec![q2],
            Process::RandomWalk { gamma2 } => vec![gamma2],
            Process::Drift { omega } => vec![omega],
            Process::Ar1 { phi, sigma2 } => vec![phi, sigma2],
        }
    }

    #[test]
    fn per_sample_parameters_follow_the_sampling_interval() {
        // Hand values at dt = 0.01 s: WN σ² = N²/dt, RW γ² = K² dt, DR ω = R dt,
        // QN per-sample coefficient Q/dt, GM φ = e^{−β dt}, innovation σ²(1 − φ²).
        let dt = 0.01;
        let terms = [
            PhysicalTerm::WhiteNoise { density: 2e-3 },
            PhysicalTerm::RandomWalk { coefficient: 3e-5 },
            PhysicalTerm::Drift { slope: 4e-7 },
            PhysicalTerm::Quantization { coefficient: 5e-6 },
            PhysicalTerm::GaussMarkov {
                beta_per_s: 0.5,
                sigma: 1e-3,
            },
        ];
        let p = processes(&terms, dt);
        let expected = [
            Process::WhiteNoise { sigma2: 4e-6 / dt },
            Process::RandomWalk { gamma2: 9e-10 * dt },
            Process::Drift { omega: 4e-9 },
            Process::Quantization {
                q2: (5e-6 / dt) * (5e-6 / dt),
            },
            Process::Ar1 {
                phi: (-0.005f64).exp(),
                sigma2: 1e-6 * (1.0 - (-0.01f64).exp()),
            },
        ];
        for (got, want) in p.iter().zip(&expected) {
            let (g, w) = (values(got), values(want));
            assert_eq!(g.len(), w.len(), "{got:?} vs {want:?}");
            for (a, b) in g.iter().zip(&w) {
                assert!((a - b).abs() <= 1e-12 * b.abs(), "{got:?} vs {want:?}");
            }
        }
    }
}
