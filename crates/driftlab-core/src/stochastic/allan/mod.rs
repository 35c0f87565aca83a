//! Allan variance of a rate series: the maximal-overlap estimator, its confidence intervals,
//! the classical slope reading of the noise terms and an AVLR-like least-squares fit. (The
//! Kalibr `imu.yaml` written from them is an output of the characterise stage.)
//!
//! # Estimator
//!
//! For rate samples x_0, …, x_{N−1} at interval dt [s] and a cluster of n samples
//! (averaging time τ = n·dt), let Ȳ_k(n) = (1/n) Σ_{i=0}^{n−1} x_{k+i} be the overlapping
//! cluster means and S_k = Σ_{i<k} x_i the prefix sums, so that
//! n(Ȳ_{k+n} − Ȳ_k) = S_{k+2n} − 2S_{k+n} + S_k. The maximal-overlap Allan variance is
//!
//! AVAR(n) = 1/(2(N − 2n + 1) n²) · Σ_k (S_{k+2n} − 2S_{k+n} + S_k)²,
//!
//! which costs O(N) per cluster size from one prefix-sum pass (octaves: O(N log N); about
//! 9 ms for N = 10⁶ on one core). The sum runs over k = 0, …, N − 2n
//! ([`Normalisation::Correct`], the textbook estimator, NIST SP 1065 eq. 11, as computed by
//! `allantools.oadev`), or over its first N − 2n terms only with the same divisor
//! ([`Normalisation::AvarCompat`], the R package avar's `avar_mo_cpp`, whose published tables
//! this mode reproduces). The data mean is removed before the prefix sums (AVAR is invariant
//! to it), which keeps S_k small and the differences accurate to ~1e-13 relative on
//! noise-dominated data (a pure ramp, whose S_k grows like N², keeps ~1e-8). The computation
//! is sequential; callers parallelise across channels.
//!
//! Cluster sizes ([`ClusterSizes`]): octaves n = 2^i, i = 1, …, J with J = ⌊log2 N⌋ − 1 (the
//! avar and wv packages' convention, so 2n ≤ N), a dense log-spaced grid, or a given list.
//! At the AV scale used here, AVAR(n) = 2·ν²(2n), twice the Haar wavelet variance at scale
//! 2n (exactly, for [`Normalisation::Correct`] and the brick-wall MODWT estimator).
//!
//! # Confidence intervals
//!
//! [`CiMethod::Edf`] (the default): the AVAR estimate is taken as AVAR·χ²_ν/ν, giving the
//! two-sided 1 − α interval [ν·AVAR/χ²_{1−α/2}(ν), ν·AVAR/χ²_{α/2}(ν)], with the equivalent
//! degrees of freedom ν of the overlapping estimator from the simple per-noise-type formulae
//! of Howe, Allan & Barnes ("Properties of signal sources and measurement methods", 35th
//! Frequency Control Symposium, 1981), as tabulated in NIST SP 1065 (W. J. Riley, *Handbook
//! of Frequency Stability Analysis*, 2008; allantools' `edf_simple` cites it as Table 5); see
//! [`PowerLawNoise::edf`]. The noise type at each τ is either given ([`NoiseId::Fixed`]) or
//! identified from the local log-log slope of the estimated AVAR and its uncertainty
//! ([`NoiseId::Auto`], conservative where the slope is ambiguous or imprecise).
//! [`CiMethod::Conservative`]: ν = N/n − 1, the number of non-overlapping cluster differences.
//! [`CiMethod::AvarCompat`]: the avar package's ADEV·(1 ∓ 2e), e = 1/√(2(N/n − 1)).
//!
//! # Noise terms
//!
//! [`read_noise_terms`]: the classical reading of the log-log ADEV plot (N from the −½
//! line at τ = 1 s, K from the +½ line at τ = 3 s, Q and R from the −1 and +1 lines, B from
//! the minimum), each `None` where its slope region is absent. [`fit_avlr`]: a
//! non-negative least-squares fit of a sum of QN, WN, BI, RW and DR terms to the AVAR in log
//! space.
//!
//! # Units
//!
//! Rates are in the sensor's unit u (SI: rad/s or m/s²; any unit works, results follow it).
//! AVAR is in u², ADEV in u, τ in s. Noise terms are in SI-style physical units relative to u
//! (see [`NoiseTerm::si_unit`]); the caller renders display units (deg/√h, …).

//!
//! # Layout
//!
//! `estimator`: [`allan_variance`], its options and the confidence intervals; `phase`: the
//! Allan deviations of phase or frequency data on allantools' τ grids ([`allan_deviation`], behind
//! `driftlab.allantools`); `terms`: the
//! classical noise terms ([`NoiseTerm`]); `reading`: [`read_noise_terms`]; `avlr`:
//! [`fit_avlr`] and the log-space least squares behind it.

mod avlr;
mod estimator;
mod phase;
mod reading;
mod terms;
#[cfg(test)]
mod tests;

pub use avlr::{AvlrFit, AvlrOptions, AvlrTerm, AvlrWeighting, fit_avlr};
pub(crate) use avlr::{log_space_fit, point_weight};
pub use estimator::{
    AllanOptions, AllanPoint, AllanVariance, CiMethod, ClusterSizes, NoiseId, Normalisation,
    PowerLawNoise, allan_variance,
};
pub use phase::{DataKind, Overlap, PhaseDeviation, TauGrid, allan_deviation};
pub use reading::{
    BiasInstabilityReading, NoiseReading, ReadingOptions, SlopeReading, read_noise_terms,
};
pub use terms::{BIAS_INSTABILITY_FACTOR, NoiseTerm};

/// Errors of the Allan-variance functions.
#[derive(Clone, Debug, PartialEq)]
pub enum AllanError {
    /// Fewer than 4 samples.
    TooShort { samples: usize },
    /// The sampling interval must be finite and > 0 [s].
    InvalidDt(f64),
    /// A sample is NaN or infinite.
    NonFinite { index: usize },
    /// A cluster size outside 1 ≤ n ≤ ⌊N/2⌋.
    InvalidClusterSize { n: usize, max: usize },
    /// The grid density of [`ClusterSizes::LogSpaced`] must be ≥ 1.
    InvalidPerDecade,
    /// No cluster size to evaluate.
    NoClusterSizes,
    /// The CI level parameter α must lie in (0, 1).
    InvalidAlpha(f64),
    /// The fit had no usable point (positive finite AVAR inside the τ ranges).
    NoPoints,
    /// The fit was asked for no term, or for a term twice.
    InvalidTerms,
}

impl std::fmt::Display for AllanError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            AllanError::TooShort { samples } => {
                write!(
                    f,
                    "the Allan variance needs at least 4 samples, got {samples}"
                )
            }
            AllanError::InvalidDt(dt) => write!(f, "invalid sampling interval {dt} s"),
            AllanError::NonFinite { index } => write!(f, "sample {index} is not finite"),
            AllanError::InvalidClusterSize { n, max } => {
                write!(f, "cluster size {n} is outside 1..={max} samples")
            }
            AllanError::InvalidPerDecade => write!(f, "points per decade must be at least 1"),
            AllanError::NoClusterSizes => write!(f, "no cluster size to evaluate"),
            AllanError::InvalidAlpha(a) => write!(f, "alpha must lie in (0, 1), got {a}"),
            AllanError::NoPoints => {
                write!(
                    f,
                    "no Allan-variance point with a positive value in the τ ranges"
                )
            }
            AllanError::InvalidTerms => {
                write!(
                    f,
                    "the fit needs at least one noise term, each at most once"
                )
            }
        }
    }
}

impl std::error::Error for AllanError {}
