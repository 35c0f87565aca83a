//! The classical Allan-variance noise terms (Q, N, B, K, R): their units, ADEV slopes,
//! catalogue processes and unit-coefficient AVAR.

use serde::{Deserialize, Serialize};

use crate::stochastic::process::{Process, SiUnit};

/// √(2 ln 2/π) ≈ 0.6643: the flat minimum of the ADEV of bias instability (flicker noise of
/// coefficient B) is B·√(2 ln 2/π) (IEEE Std 952; the "0.664" of the AV literature).
pub const BIAS_INSTABILITY_FACTOR: f64 = 0.664_282_470_267_960_1;

/// A classical Allan-variance noise term, with its physical coefficient (u = the rate unit).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum NoiseTerm {
    /// Quantization noise Q [u·s]: ADEV = √3·Q/τ (slope −1).
    QN,
    /// White noise N [u·√s = u/√Hz], angle/velocity random walk: ADEV = N/√τ (slope −½).
    WN,
    /// Bias instability B [u]: ADEV = B·√(2 ln 2/π) on the flat part (slope 0).
    BI,
    /// Random walk K [u/√s], rate/acceleration random walk: ADEV = K·√(τ/3) (slope +½).
    RW,
    /// Rate ramp R [u/s]: ADEV = R·τ/√2 (slope +1).
    DR,
}

impl NoiseTerm {
    /// All five, in order of increasing ADEV slope.
    pub const ALL: [NoiseTerm; 5] = [
        NoiseTerm::QN,
        NoiseTerm::WN,
        NoiseTerm::BI,
        NoiseTerm::RW,
        NoiseTerm::DR,
    ];

    /// The code `QN`, `WN`, `BI`, `RW` or `DR`.
    pub fn code(self) -> &'static str {
        match self {
            NoiseTerm::QN => "QN",
            NoiseTerm::WN => "WN",
            NoiseTerm::BI => "BI",
            NoiseTerm::RW => "RW",
            NoiseTerm::DR => "DR",
        }
    }

    /// The unit of the coefficient relative to the rate unit u.
    pub fn si_unit(self) -> SiUnit {
        match self {
            NoiseTerm::QN => SiUnit::UTimesS,
            NoiseTerm::WN => SiUnit::UTimesSqrtS,
            NoiseTerm::BI => SiUnit::U,
            NoiseTerm::RW => SiUnit::UPerSqrtS,
            NoiseTerm::DR => SiUnit::UPerS,
        }
    }

    /// The log-log slope of the ADEV of this term.
    pub fn adev_slope(self) -> f64 {
        match self {
            NoiseTerm::QN => -1.0,
            NoiseTerm::WN => -0.5,
            NoiseTerm::BI => 0.0,
            NoiseTerm::RW => 0.5,
            NoiseTerm::DR => 1.0,
        }
    }

    /// The catalogue process of coefficient `value` at sampling interval `dt_s` [s] (`None`
    /// for BI, which the catalogue does not model).
    pub fn to_process(self, value: f64, dt_s: f64) -> Option<Process> {
        match self {
            NoiseTerm::QN => Some(Process::quantization_from_coefficient(value, dt_s)),
            NoiseTerm::WN => Some(Process::white_noise_from_density(value, dt_s)),
            NoiseTerm::BI => None,
            NoiseTerm::RW => Some(Process::random_walk_from_coefficient(value, dt_s)),
            NoiseTerm::DR => Some(Process::drift_from_slope(value, dt_s)),
        }
    }

    /// AVAR [u²] at cluster size n [samples] of this term with unit coefficient: the
    /// catalogue's implied AVAR (3/τ², 1/τ, τ/3 + dt/(6n), τ²/2), and 2 ln 2/π for BI (the
    /// flat large-τ asymptote of flicker noise).
    pub fn unit_avar(self, n: f64, dt_s: f64) -> f64 {
        match self.to_process(1.0, dt_s) {
            Some(process) => process.implied_avar(n),
            None => BIAS_INSTABILITY_FACTOR * BIAS_INSTABILITY_FACTOR,
        }
    }
}
