//! Allan variance of a rate series: the maximal-overlap estimator, its confidence intervals,
//! the classical slope reading of the noise terms, an AVLR-like least-squares fit and the
//! Kalibr IMU noise figures.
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
//! space. [`KalibrImu`]: the four figures of Kalibr's `imu.yaml` from per-axis N and K.
//!
//! # Units
//!
//! Rates are in the sensor's unit u (SI: rad/s or m/s²; any unit works, results follow it).
//! AVAR is in u², ADEV in u, τ in s. Noise terms are in SI-style physical units relative to u
//! (see [`NoiseTerm::si_unit`]); the caller renders display units (deg/√h, …).

use serde::{Deserialize, Serialize};

use crate::stochastic::distributions::chi2_quantile;
use crate::stochastic::process::{Process, SiUnit};

/// √(2 ln 2/π) ≈ 0.6643: the flat minimum of the ADEV of bias instability (flicker noise of
/// coefficient B) is B·√(2 ln 2/π) (IEEE Std 952; the "0.664" of the AV literature).
pub const BIAS_INSTABILITY_FACTOR: f64 = 0.664_282_470_267_960_1;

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
    /// The Kalibr figures need at least one axis per sensor.
    NoAxes,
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
            AllanError::NoAxes => write!(f, "the Kalibr figures need at least one axis per sensor"),
        }
    }
}

impl std::error::Error for AllanError {}

/// Which cluster sizes n [samples] to evaluate.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ClusterSizes {
    /// n = 2^i for i = 1, …, J, J = ⌊log2 N⌋ − 1 (the avar/wv convention; 2n ≤ N).
    Octave,
    /// A dense grid: n = round(10^{i/k}) for i = 0, 1, … with k = `per_decade`, duplicates
    /// removed, up to ⌊N/2⌋.
    LogSpaced { per_decade: u32 },
    /// These cluster sizes, sorted and deduplicated; each must satisfy 1 ≤ n ≤ ⌊N/2⌋.
    Explicit(Vec<usize>),
}

/// The divisor convention of the maximal-overlap estimator.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Normalisation {
    /// Textbook: all N − 2n + 1 squared differences, divided by 2(N − 2n + 1)n².
    Correct,
    /// The avar package's: the first N − 2n squared differences, divided by 2(N − 2n + 1)n²
    /// (biased low by the factor (N − 2n)/(N − 2n + 1)).
    AvarCompat,
}

/// A power-law noise of the rate, S(f) ∝ f^α, named by its IMU meaning; the frequency-
/// standards names read "phase" for angle (the integrated rate) and "frequency" for rate.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PowerLawNoise {
    /// α = 2, white phase noise: quantization noise (AVAR ∝ τ⁻²).
    WhiteAngle,
    /// α = 1, flicker phase noise (AVAR ∝ τ⁻², with a log factor).
    FlickerAngle,
    /// α = 0, white frequency noise: white rate noise, angle/velocity random walk (∝ τ⁻¹).
    WhiteRate,
    /// α = −1, flicker frequency noise: bias instability (flat).
    FlickerRate,
    /// α = −2, random-walk frequency noise: rate/acceleration random walk (∝ τ).
    RandomWalkRate,
}

impl PowerLawNoise {
    /// All five, from α = 2 down to α = −2.
    pub const ALL: [PowerLawNoise; 5] = [
        PowerLawNoise::WhiteAngle,
        PowerLawNoise::FlickerAngle,
        PowerLawNoise::WhiteRate,
        PowerLawNoise::FlickerRate,
        PowerLawNoise::RandomWalkRate,
    ];

    /// The exponent α of the rate's power spectral density.
    pub fn alpha(self) -> i32 {
        match self {
            PowerLawNoise::WhiteAngle => 2,
            PowerLawNoise::FlickerAngle => 1,
            PowerLawNoise::WhiteRate => 0,
            PowerLawNoise::FlickerRate => -1,
            PowerLawNoise::RandomWalkRate => -2,
        }
    }

    /// The noise with exponent α, for −2 ≤ α ≤ 2.
    pub fn from_alpha(alpha: i32) -> Option<PowerLawNoise> {
        Self::ALL.into_iter().find(|p| p.alpha() == alpha)
    }

    /// Equivalent degrees of freedom of the maximal-overlap AVAR at cluster size m [samples]
    /// from `n_samples` rate samples, by the simple formulae of Howe, Allan & Barnes (1981) as
    /// tabulated in NIST SP 1065 (Riley 2008), with N = `n_samples` + 1 phase points:
    ///
    /// - white angle: (N + 1)(N − 2m) / (2(N − m))
    /// - flicker angle: exp(√(ln((N − 1)/(2m)) · ln((2m + 1)(N − 1)/4)))
    /// - white rate: [3(N − 1)/(2m) − 2(N − 2)/N] · 4m²/(4m² + 5)
    /// - flicker rate: 2(N − 2)²/(2.3N − 4.9) for m = 1, 5N²/(4m(N + 3m)) for m ≥ 2
    /// - random-walk rate: (N − 2)/m · ((N − 1)² − 3m(N − 1) + 4m²)/(N − 3)²
    ///
    /// (The flicker-rate m = 1 case has (N − 2)² as in other transcriptions of the table;
    /// allantools' `edf_simple` has N − 2, which gives ν ≈ 0.87 for any N, not credible for
    /// N − 2 differences.) Positive for 4 ≤ `n_samples` and 1 ≤ m ≤ ⌊N/2⌋.
    pub fn edf(self, n_samples: usize, m: usize) -> f64 {
        let n = n_samples as f64 + 1.0;
        let m = m as f64;
        match self {
            PowerLawNoise::WhiteAngle => (n + 1.0) * (n - 2.0 * m) / (2.0 * (n - m)),
            PowerLawNoise::FlickerAngle => {
                let a = (n - 1.0) / (2.0 * m);
                let b = (2.0 * m + 1.0) * (n - 1.0) / 4.0;
                (a.ln() * b.ln()).max(0.0).sqrt().exp()
            }
            PowerLawNoise::WhiteRate => {
                (3.0 * (n - 1.0) / (2.0 * m) - 2.0 * (n - 2.0) / n) * (4.0 * m * m)
                    / (4.0 * m * m + 5.0)
            }
            PowerLawNoise::FlickerRate => {
                if m == 1.0 {
                    2.0 * (n - 2.0) * (n - 2.0) / (2.3 * n - 4.9)
                } else {
                    5.0 * n * n / (4.0 * m * (n + 3.0 * m))
                }
            }
            PowerLawNoise::RandomWalkRate => {
                (n - 2.0) / m * ((n - 1.0).powi(2) - 3.0 * m * (n - 1.0) + 4.0 * m * m)
                    / (n - 3.0).powi(2)
            }
        }
    }
}

/// How the noise type behind each EDF is chosen.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NoiseId {
    /// From the local log-log slope μ of the estimated AVAR (central difference over the
    /// neighbouring cluster sizes, one-sided at the ends), α̂ = −μ − 1 clamped to [−2, 2],
    /// and its standard error s from Var ln AVAR ≈ 2/ν at the two neighbours, with ν the
    /// smallest EDF of any type there (pessimistic). The candidate types are the integers α
    /// in [α̂ − 3s − ¼, α̂ + 3s + ¼] ∩ [−2, 2] (or ⌊α̂⌋ and ⌈α̂⌉ when that holds none: a mixture
    /// between two types), with α = 1 and α = 2 always together (an AVAR slope of −2 cannot
    /// tell them apart); ν is the smallest EDF among the candidates (conservative). Where the
    /// estimates are precise this is the nearest type; at long τ, where they are not, it falls
    /// back to the smallest EDF of all types. With a single cluster size, the smallest EDF of
    /// all five types.
    Auto,
    /// The same noise type at every τ.
    Fixed(PowerLawNoise),
}

/// How confidence intervals are computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CiMethod {
    /// Chi-square with the Howe–Allan–Barnes EDF of the overlapping estimator
    /// ([`PowerLawNoise::edf`]).
    Edf(NoiseId),
    /// Chi-square with ν = N/n − 1 degrees of freedom (non-overlapping differences).
    Conservative,
    /// The avar package's bounds ADEV·(1 ∓ 2e), e = 1/√(2(N/n − 1)); α is not used (±2e is a
    /// nominal 95 % normal interval), and the lower bound turns negative once e > ½.
    AvarCompat,
}

/// Options of [`allan_variance`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AllanOptions {
    pub clusters: ClusterSizes,
    pub normalisation: Normalisation,
    pub ci: CiMethod,
    /// The intervals have two-sided level 1 − α (chi-square methods only).
    pub alpha: f64,
}

impl Default for AllanOptions {
    /// Octave clusters, textbook normalisation, 95 % chi-square intervals with automatically
    /// identified noise types.
    fn default() -> Self {
        AllanOptions {
            clusters: ClusterSizes::Octave,
            normalisation: Normalisation::Correct,
            ci: CiMethod::Edf(NoiseId::Auto),
            alpha: 0.05,
        }
    }
}

impl AllanOptions {
    /// What the R package avar's `avar(x, type = "mo")` computes: octave clusters, its
    /// normalisation and its ±2e intervals.
    pub fn avar_compat() -> Self {
        AllanOptions {
            clusters: ClusterSizes::Octave,
            normalisation: Normalisation::AvarCompat,
            ci: CiMethod::AvarCompat,
            alpha: 0.05,
        }
    }
}

/// The Allan variance at one cluster size.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AllanPoint {
    /// Cluster size n [samples].
    pub cluster_samples: usize,
    /// Averaging time τ = n·dt [s].
    pub tau_s: f64,
    /// Allan variance [u²].
    pub avar: f64,
    /// Allan deviation √AVAR [u].
    pub adev: f64,
    /// Number of squared cluster differences summed.
    pub n_terms: usize,
    /// The avar package's relative error of the ADEV, e = 1/√(2(N/n − 1)) [-].
    pub errors: f64,
    /// Degrees of freedom behind the interval (chi-square methods), else `None`.
    pub edf: Option<f64>,
    /// Noise type behind the EDF ([`CiMethod::Edf`] only).
    pub noise: Option<PowerLawNoise>,
    /// Lower and upper confidence bounds of the ADEV [u].
    pub adev_lo: f64,
    pub adev_hi: f64,
}

/// Allan variance of one series.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AllanVariance {
    /// Number of samples N.
    pub n_samples: usize,
    /// Sampling interval [s].
    pub dt_s: f64,
    pub normalisation: Normalisation,
    pub ci: CiMethod,
    /// Two-sided interval level 1 − α (unused by [`CiMethod::AvarCompat`]).
    pub alpha: f64,
    /// One point per cluster size, by increasing τ.
    pub points: Vec<AllanPoint>,
}

impl AllanVariance {
    /// The averaging times [s].
    pub fn taus(&self) -> Vec<f64> {
        self.points.iter().map(|p| p.tau_s).collect()
    }

    /// The Allan deviations [u].
    pub fn adevs(&self) -> Vec<f64> {
        self.points.iter().map(|p| p.adev).collect()
    }
}

/// Maximal-overlap Allan variance of the rate series `x` [u] sampled every `dt_s` [s].
pub fn allan_variance(
    x: &[f64],
    dt_s: f64,
    options: &AllanOptions,
) -> Result<AllanVariance, AllanError> {
    let n_samples = x.len();
    if n_samples < 4 {
        return Err(AllanError::TooShort { samples: n_samples });
    }
    if !(dt_s.is_finite() && dt_s > 0.0) {
        return Err(AllanError::InvalidDt(dt_s));
    }
    if !(options.alpha > 0.0 && options.alpha < 1.0) {
        return Err(AllanError::InvalidAlpha(options.alpha));
    }
    let clusters = cluster_sizes(&options.clusters, n_samples)?;
    let sums = prefix_sums(x)?;
    let mut points: Vec<AllanPoint> = clusters
        .iter()
        .map(|&n| {
            let all_terms = n_samples - 2 * n + 1;
            let n_terms = match options.normalisation {
                Normalisation::Correct => all_terms,
                Normalisation::AvarCompat => all_terms - 1,
            };
            let nf = n as f64;
            let avar =
                sum_of_squared_differences(&sums, n, n_terms) / (2.0 * all_terms as f64 * nf * nf);
            let adev = avar.sqrt();
            let errors = 1.0 / (2.0 * (n_samples as f64 / nf - 1.0)).sqrt();
            AllanPoint {
                cluster_samples: n,
                tau_s: nf * dt_s,
                avar,
                adev,
                n_terms,
                errors,
                edf: None,
                noise: None,
                adev_lo: f64::NAN,
                adev_hi: f64::NAN,
            }
        })
        .collect();
    add_intervals(&mut points, n_samples, options.ci, options.alpha);
    Ok(AllanVariance {
        n_samples,
        dt_s,
        normalisation: options.normalisation,
        ci: options.ci,
        alpha: options.alpha,
        points,
    })
}

/// The cluster sizes of `spec` for `n_samples` samples, increasing, each in 1..=⌊N/2⌋.
fn cluster_sizes(spec: &ClusterSizes, n_samples: usize) -> Result<Vec<usize>, AllanError> {
    let max = n_samples / 2;
    let sizes = match spec {
        ClusterSizes::Octave => {
            let levels = n_samples.ilog2() - 1;
            (1..=levels).map(|i| 1usize << i).collect()
        }
        ClusterSizes::LogSpaced { per_decade } => {
            if *per_decade == 0 {
                return Err(AllanError::InvalidPerDecade);
            }
            let k = f64::from(*per_decade);
            let mut sizes: Vec<usize> = Vec::new();
            for i in 0.. {
                let n = 10f64.powf(f64::from(i) / k).round() as usize;
                if n > max {
                    break;
                }
                if sizes.last() != Some(&n) {
                    sizes.push(n);
                }
            }
            sizes
        }
        ClusterSizes::Explicit(list) => {
            let mut sizes = list.clone();
            sizes.sort_unstable();
            sizes.dedup();
            if let Some(&n) = sizes.iter().find(|&&n| n == 0 || n > max) {
                return Err(AllanError::InvalidClusterSize { n, max });
            }
            sizes
        }
    };
    if sizes.is_empty() {
        return Err(AllanError::NoClusterSizes);
    }
    Ok(sizes)
}

/// S_0 = 0, S_k = Σ_{i<k} (x_i − x̄), k = 0, …, N; checks that every sample is finite.
///
/// The running sum is a chain of dependent additions; to shorten it the series is cut into
/// four segments summed in one interleaved loop (four independent chains), after which the
/// segment totals are added to the later segments.
fn prefix_sums(x: &[f64]) -> Result<Vec<f64>, AllanError> {
    let len = x.len();
    let total = lane_sum(x);
    if !total.is_finite()
        && let Some(index) = x.iter().position(|v| !v.is_finite())
    {
        return Err(AllanError::NonFinite { index });
    }
    // Finite samples whose sum overflows still have a finite mean.
    let mean = if total.is_finite() {
        total / len as f64
    } else {
        x.iter().map(|v| v / len as f64).sum()
    };
    const SEGMENTS: usize = 4;
    let seg = len.div_ceil(SEGMENTS);
    let mut sums = vec![0.0; len + 1];
    let mut acc = [0.0f64; SEGMENTS];
    {
        let out = &mut sums[1..];
        let full = len / seg; // segments of full length (the last may be shorter)
        let (head_x, tail_x) = x.split_at(full * seg);
        let (head_out, tail_out) = out.split_at_mut(full * seg);
        if full == SEGMENTS {
            let xs: Vec<&[f64]> = head_x.chunks_exact(seg).collect();
            let mut outs = head_out.chunks_exact_mut(seg);
            let (o0, o1, o2, o3) = (
                outs.next().unwrap(),
                outs.next().unwrap(),
                outs.next().unwrap(),
                outs.next().unwrap(),
            );
            for j in 0..seg {
                acc[0] += xs[0][j] - mean;
                acc[1] += xs[1][j] - mean;
                acc[2] += xs[2][j] - mean;
                acc[3] += xs[3][j] - mean;
                o0[j] = acc[0];
                o1[j] = acc[1];
                o2[j] = acc[2];
                o3[j] = acc[3];
            }
        } else {
            // Short or uneven series: one chain per segment, in turn.
            for (s, (xs, os)) in head_x
                .chunks_exact(seg)
                .zip(head_out.chunks_exact_mut(seg))
                .enumerate()
            {
                for (o, v) in os.iter_mut().zip(xs) {
                    acc[s] += v - mean;
                    *o = acc[s];
                }
            }
            for (o, v) in tail_out.iter_mut().zip(tail_x) {
                acc[full] += v - mean;
                *o = acc[full];
            }
        }
        let mut offset = 0.0;
        for (s, part) in out.chunks_mut(seg).enumerate() {
            if s > 0 {
                part.iter_mut().for_each(|v| *v += offset);
            }
            offset += acc[s];
        }
    }
    Ok(sums)
}

/// Σ x with independent accumulators (vectorises).
fn lane_sum(x: &[f64]) -> f64 {
    const LANES: usize = 8;
    let mut acc = [0.0f64; LANES];
    let chunks = x.chunks_exact(LANES);
    let rest: f64 = chunks.remainder().iter().sum();
    for c in chunks {
        for lane in 0..LANES {
            acc[lane] += c[lane];
        }
    }
    let [a0, a1, a2, a3, a4, a5, a6, a7] = acc;
    ((a0 + a1) + (a2 + a3)) + ((a4 + a5) + (a6 + a7)) + rest
}

/// Σ_{k < terms} (S_{k+2n} − 2S_{k+n} + S_k)², with independent accumulators so the loop
/// vectorises.
fn sum_of_squared_differences(sums: &[f64], n: usize, terms: usize) -> f64 {
    const LANES: usize = 8;
    let s0 = &sums[..terms];
    let s1 = &sums[n..n + terms];
    let s2 = &sums[2 * n..2 * n + terms];
    let mut acc = [0.0f64; LANES];
    let chunks = s0
        .chunks_exact(LANES)
        .zip(s1.chunks_exact(LANES))
        .zip(s2.chunks_exact(LANES));
    for ((a, b), c) in chunks {
        for lane in 0..LANES {
            let d = c[lane] - 2.0 * b[lane] + a[lane];
            acc[lane] += d * d;
        }
    }
    let tail = terms - terms % LANES;
    let mut rest = 0.0;
    for k in tail..terms {
        let d = s2[k] - 2.0 * s1[k] + s0[k];
        rest += d * d;
    }
    let [a0, a1, a2, a3, a4, a5, a6, a7] = acc;
    ((a0 + a1) + (a2 + a3)) + ((a4 + a5) + (a6 + a7)) + rest
}

/// Local slopes d ln y / d ln x: central differences over the neighbours, one-sided at the
/// ends; NaN where a value needed is not positive or there is a single point.
fn local_log_slopes(x: &[f64], y: &[f64]) -> Vec<f64> {
    let len = x.len();
    let log = |v: f64| if v > 0.0 { v.ln() } else { f64::NAN };
    (0..len)
        .map(|i| {
            if len < 2 {
                return f64::NAN;
            }
            let lo = i.saturating_sub(1);
            let hi = (i + 1).min(len - 1);
            (log(y[hi]) - log(y[lo])) / (log(x[hi]) - log(x[lo]))
        })
        .collect()
}

/// Fills edf, noise and the ADEV bounds of every point.
fn add_intervals(points: &mut [AllanPoint], n_samples: usize, ci: CiMethod, alpha: f64) {
    if let CiMethod::AvarCompat = ci {
        for p in points.iter_mut() {
            p.adev_lo = p.adev - 2.0 * p.errors * p.adev;
            p.adev_hi = p.adev + 2.0 * p.errors * p.adev;
        }
        return;
    }
    let noises: Vec<Option<PowerLawNoise>> = match ci {
        CiMethod::Edf(NoiseId::Fixed(noise)) => vec![Some(noise); points.len()],
        CiMethod::Edf(NoiseId::Auto) => auto_noise_types(points, n_samples)
            .into_iter()
            .map(Some)
            .collect(),
        _ => vec![None; points.len()],
    };
    for (p, noise) in points.iter_mut().zip(noises) {
        let edf = match noise {
            Some(noise) => noise.edf(n_samples, p.cluster_samples),
            None => n_samples as f64 / p.cluster_samples as f64 - 1.0,
        };
        let lower = chi2_quantile(alpha / 2.0, edf);
        let upper = chi2_quantile(1.0 - alpha / 2.0, edf);
        p.adev_lo = (edf * p.avar / upper).sqrt();
        p.adev_hi = (edf * p.avar / lower).sqrt();
        p.edf = Some(edf);
        p.noise = noise;
    }
}

/// [`NoiseId::Auto`] takes α̂ within this distance of an integer as that integer.
const AUTO_ID_SNAP: f64 = 0.25;

/// The smallest EDF of any noise type: the most pessimistic precision of an AVAR estimate.
fn smallest_edf(n_samples: usize, m: usize) -> f64 {
    PowerLawNoise::ALL
        .into_iter()
        .map(|p| p.edf(n_samples, m))
        .fold(f64::INFINITY, f64::min)
}

/// The noise types of [`NoiseId::Auto`], one per point (see its documentation).
fn auto_noise_types(points: &[AllanPoint], n_samples: usize) -> Vec<PowerLawNoise> {
    let len = points.len();
    (0..len)
        .map(|i| {
            let m = points[i].cluster_samples;
            let pick_min = |candidates: &[PowerLawNoise]| {
                *candidates
                    .iter()
                    .min_by(|a, b| a.edf(n_samples, m).total_cmp(&b.edf(n_samples, m)))
                    .expect("at least one candidate noise type")
            };
            let (lo, hi) = (i.saturating_sub(1), (i + 1).min(len.saturating_sub(1)));
            let (a, b) = (&points[lo], &points[hi]);
            if lo == hi || a.avar <= 0.0 || b.avar <= 0.0 {
                return pick_min(&PowerLawNoise::ALL);
            }
            let run = (b.tau_s / a.tau_s).ln();
            let slope = (b.avar / a.avar).ln() / run;
            // SE of the slope from the most pessimistic EDFs: Var ln AVAR ≈ 2/ν.
            let se = (2.0 / smallest_edf(n_samples, a.cluster_samples)
                + 2.0 / smallest_edf(n_samples, b.cluster_samples))
            .sqrt()
                / run;
            let alpha = (-slope - 1.0).clamp(-2.0, 2.0);
            let (from, to) = (alpha - 3.0 * se, alpha + 3.0 * se);
            let (mut first, mut last) = (
                (from - AUTO_ID_SNAP).ceil() as i32,
                (to + AUTO_ID_SNAP).floor() as i32,
            );
            if first > last {
                // Strictly between two types: both.
                (first, last) = (alpha.floor() as i32, alpha.ceil() as i32);
            }
            let (first, last) = (first.clamp(-2, 2), last.clamp(-2, 2));
            let mut candidates: Vec<PowerLawNoise> = (first..=last)
                .filter_map(PowerLawNoise::from_alpha)
                .collect();
            if last >= 1 {
                candidates.extend([PowerLawNoise::FlickerAngle, PowerLawNoise::WhiteAngle]);
            }
            pick_min(&candidates)
        })
        .collect()
}

// ------------------------------------------------------------------------------------------
// Noise terms
// ------------------------------------------------------------------------------------------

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

/// A term read from a slope region of the ADEV.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SlopeReading {
    /// The coefficient [unit of the term, see [`NoiseTerm::si_unit`]].
    pub value: f64,
    /// The τ span of the points used [s].
    pub tau_min_s: f64,
    pub tau_max_s: f64,
    /// Number of points used.
    pub n_points: usize,
}

/// Bias instability read from the ADEV minimum.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BiasInstabilityReading {
    /// B = min ADEV / √(2 ln 2/π) [u].
    pub value: f64,
    /// τ of the minimum [s].
    pub tau_s: f64,
    /// The minimum ADEV [u].
    pub adev_min: f64,
}

/// The classical noise terms of one axis (like the paper's Table 3), `None` where the ADEV
/// shows no region of the term's slope.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct NoiseReading {
    /// Quantization Q [u·s]: line of slope −1, Q = its ADEV at τ = √3 s.
    pub quantization: Option<SlopeReading>,
    /// White noise N [u·√s]: line of slope −½, N = its ADEV at τ = 1 s.
    pub white_noise: Option<SlopeReading>,
    /// Bias instability B [u].
    pub bias_instability: Option<BiasInstabilityReading>,
    /// Random walk K [u/√s]: line of slope +½, K = its ADEV at τ = 3 s.
    pub random_walk: Option<SlopeReading>,
    /// Rate ramp R [u/s]: line of slope +1, R = its ADEV at τ = √2 s.
    pub rate_ramp: Option<SlopeReading>,
}

/// Options of [`read_noise_terms`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReadingOptions {
    /// A point belongs to a slope region when its local ADEV log-log slope is within this
    /// distance of the term's slope.
    pub slope_tolerance: f64,
    /// The fewest consecutive points that make a region.
    pub min_points: usize,
}

impl Default for ReadingOptions {
    /// Tolerance 0.15, at least 2 points. (With 0.1, a simulated WN + RW series whose
    /// long-τ slopes came out at 0.37–0.40 showed no +½ region; 0.15 admits a ≤ 26 % share of
    /// a neighbouring term in the AVAR at the edge of a region.)
    fn default() -> Self {
        ReadingOptions {
            slope_tolerance: 0.15,
            min_points: 2,
        }
    }
}

/// Reads the noise terms from an Allan deviation curve.
///
/// Slope terms (Q, N, K, R): the local log-log slope of the ADEV is computed at every point
/// (central difference over the neighbouring cluster sizes, one-sided at the ends). The
/// points within `slope_tolerance` of the term's slope form runs of consecutive points; the
/// longest run (ties: the one whose slopes deviate least on average) of at least
/// `min_points` points is the region. A line of the exact slope s is fitted through it in
/// log-log space, ADEV = A·τ^s with ln A = mean(ln ADEV − s ln τ) (the geometric-mean fit of
/// avar's `avlr`), and the coefficient is read off that line: N = A, K = √3·A, Q = A/√3,
/// R = √2·A.
///
/// Bias instability: the smallest ADEV; `None` when it lies at the first or the last τ
/// (no flat region resolved). B = ADEV_min/√(2 ln 2/π).
pub fn read_noise_terms(av: &AllanVariance, options: &ReadingOptions) -> NoiseReading {
    let taus = av.taus();
    let adevs = av.adevs();
    let slopes = local_log_slopes(&taus, &adevs);
    let read = |term: NoiseTerm| -> Option<SlopeReading> {
        let target = term.adev_slope();
        let region = best_run(&slopes, target, options)?;
        let len = region.len();
        let log_a = region
            .clone()
            .map(|i| adevs[i].ln() - target * taus[i].ln())
            .sum::<f64>()
            / len as f64;
        let a = log_a.exp();
        let value = match term {
            NoiseTerm::QN => a / 3f64.sqrt(),
            NoiseTerm::WN => a,
            NoiseTerm::RW => a * 3f64.sqrt(),
            NoiseTerm::DR => a * 2f64.sqrt(),
            NoiseTerm::BI => unreachable!("bias instability is read from the minimum"),
        };
        Some(SlopeReading {
            value,
            tau_min_s: taus[region.start],
            tau_max_s: taus[region.end - 1],
            n_points: len,
        })
    };
    let bias_instability = adevs
        .iter()
        .enumerate()
        .filter(|(_, a)| a.is_finite() && **a > 0.0)
        .min_by(|a, b| a.1.total_cmp(b.1))
        .filter(|&(i, _)| i > 0 && i + 1 < adevs.len())
        .map(|(i, &adev_min)| BiasInstabilityReading {
            value: adev_min / BIAS_INSTABILITY_FACTOR,
            tau_s: taus[i],
            adev_min,
        });
    NoiseReading {
        quantization: read(NoiseTerm::QN),
        white_noise: read(NoiseTerm::WN),
        bias_instability,
        random_walk: read(NoiseTerm::RW),
        rate_ramp: read(NoiseTerm::DR),
    }
}

/// The longest run of consecutive points whose slope is within tolerance of `target`.
fn best_run(
    slopes: &[f64],
    target: f64,
    options: &ReadingOptions,
) -> Option<std::ops::Range<usize>> {
    let inside = |i: usize| (slopes[i] - target).abs() <= options.slope_tolerance;
    let deviation = |r: &std::ops::Range<usize>| {
        r.clone().map(|i| (slopes[i] - target).abs()).sum::<f64>() / r.len() as f64
    };
    let mut best: Option<std::ops::Range<usize>> = None;
    let mut i = 0;
    while i < slopes.len() {
        if !inside(i) {
            i += 1;
            continue;
        }
        let start = i;
        while i < slopes.len() && inside(i) {
            i += 1;
        }
        let run = start..i;
        if run.len() < options.min_points.max(1) {
            continue;
        }
        let better = match &best {
            None => true,
            Some(b) => {
                run.len() > b.len() || (run.len() == b.len() && deviation(&run) < deviation(b))
            }
        };
        if better {
            best = Some(run);
        }
    }
    best
}

// ------------------------------------------------------------------------------------------
// AVLR-like least squares
// ------------------------------------------------------------------------------------------

/// How the points of [`fit_avlr`] are weighted.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AvlrWeighting {
    /// By ν_i/2, the inverse of Var ln AVAR_i ≈ 2/ν_i, with ν_i the point's EDF (or
    /// N/n − 1 when the intervals were not chi-square ones): precise short-τ points count
    /// more than the few-cluster long-τ ones.
    Edf,
    /// Every point alike (as avar's `avlr`).
    Uniform,
}

/// Options of [`fit_avlr`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AvlrOptions {
    /// The terms to fit, each at most once.
    pub terms: Vec<NoiseTerm>,
    /// Closed τ intervals [s] whose points enter the fit; empty = every point.
    pub tau_ranges_s: Vec<(f64, f64)>,
    pub weighting: AvlrWeighting,
}

impl AvlrOptions {
    /// These terms over every point, EDF-weighted.
    pub fn new(terms: &[NoiseTerm]) -> Self {
        AvlrOptions {
            terms: terms.to_vec(),
            tau_ranges_s: Vec::new(),
            weighting: AvlrWeighting::Edf,
        }
    }
}

/// One fitted term.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct AvlrTerm {
    pub term: NoiseTerm,
    /// Coefficient ≥ 0 [unit of the term, see [`NoiseTerm::si_unit`]].
    pub value: f64,
}

/// A sum of noise terms fitted to the Allan variance.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AvlrFit {
    /// The fitted terms, in the order requested.
    pub terms: Vec<AvlrTerm>,
    /// Sampling interval of the series [s].
    pub dt_s: f64,
    /// The points used: τ [s], empirical AVAR [u²] and fitted AVAR [u²].
    pub tau_s: Vec<f64>,
    pub avar: Vec<f64>,
    pub fitted_avar: Vec<f64>,
    /// √(mean (ln fitted − ln empirical)²) over the points used [-].
    pub rms_log_residual: f64,
    /// Gauss–Newton iterations of the log-space refinement.
    pub iterations: usize,
}

impl AvlrFit {
    /// The fitted coefficient of `term`, if it was fitted.
    pub fn value(&self, term: NoiseTerm) -> Option<f64> {
        self.terms.iter().find(|t| t.term == term).map(|t| t.value)
    }

    /// The model AVAR [u²] at averaging time τ [s].
    pub fn avar_at(&self, tau_s: f64) -> f64 {
        let n = tau_s / self.dt_s;
        self.terms
            .iter()
            .map(|t| t.value * t.value * t.term.unit_avar(n, self.dt_s))
            .sum()
    }

    /// The fitted terms as catalogue processes (per-sample parameters at the series' dt);
    /// BI has no catalogue process and is left out.
    pub fn processes(&self) -> Vec<Process> {
        self.terms
            .iter()
            .filter_map(|t| t.term.to_process(t.value, self.dt_s))
            .collect()
    }
}

/// Fits AVAR(τ) = Σ_j c_j² f_j(τ) over the chosen terms and τ ranges, c_j ≥ 0, with f_j the
/// unit-coefficient AVAR of each term ([`NoiseTerm::unit_avar`]: 3/τ², 1/τ, 2 ln 2/π,
/// τ/3 + dt/(6n), τ²/2). The model is linear in the squared coefficients.
///
/// Objective: Σ_i w_i (ln model_i − ln AVAR_i)² (log space, as avar's `avlr` fits log ADEV),
/// w_i by [`AvlrWeighting`]. Start: weighted non-negative least squares in the relative
/// residuals (model_i − AVAR_i)/AVAR_i; then Gauss–Newton on the log residuals, each step a
/// non-negative least-squares problem in the squared coefficients (the log linearised at the
/// current model), with step halving so the objective never increases; stop when it
/// decreases by less than 1e-12 relative (at most 100 steps). The small NNLS problems are
/// solved exactly by trying every support set (at most 2⁵ − 1) with a column-scaled QR least
/// squares and keeping the best feasible one. Deterministic.
pub fn fit_avlr(av: &AllanVariance, options: &AvlrOptions) -> Result<AvlrFit, AllanError> {
    let terms = &options.terms;
    if terms.is_empty() || (1..terms.len()).any(|i| terms[..i].contains(&terms[i])) {
        return Err(AllanError::InvalidTerms);
    }
    let in_range = |tau: f64| {
        options.tau_ranges_s.is_empty()
            || options
                .tau_ranges_s
                .iter()
                .any(|&(lo, hi)| tau >= lo && tau <= hi)
    };
    let used: Vec<&AllanPoint> = av
        .points
        .iter()
        .filter(|p| p.avar.is_finite() && p.avar > 0.0 && in_range(p.tau_s))
        .collect();
    if used.is_empty() {
        return Err(AllanError::NoPoints);
    }
    let basis: Vec<Vec<f64>> = used
        .iter()
        .map(|p| {
            terms
                .iter()
                .map(|t| t.unit_avar(p.cluster_samples as f64, av.dt_s))
                .collect()
        })
        .collect();
    let avar: Vec<f64> = used.iter().map(|p| p.avar).collect();
    let weights: Vec<f64> = used
        .iter()
        .map(|p| point_weight(av, p, options.weighting))
        .collect();
    let LogSpaceFit {
        coefficients: c,
        iterations,
        ..
    } = log_space_fit(&basis, &avar, &weights);
    let fitted_avar = basis_model(&basis, &c);
    let rms_log_residual = (fitted_avar
        .iter()
        .zip(&avar)
        .map(|(m, y)| (m / y).ln().powi(2))
        .sum::<f64>()
        / avar.len() as f64)
        .sqrt();
    Ok(AvlrFit {
        terms: terms
            .iter()
            .zip(&c)
            .map(|(&term, &c2)| AvlrTerm {
                term,
                value: c2.max(0.0).sqrt(),
            })
            .collect(),
        dt_s: av.dt_s,
        tau_s: used.iter().map(|p| p.tau_s).collect(),
        avar,
        fitted_avar,
        rms_log_residual,
        iterations,
    })
}

/// The weight of an AV point in a log-space fit ([`AvlrWeighting`]).
pub(crate) fn point_weight(av: &AllanVariance, p: &AllanPoint, weighting: AvlrWeighting) -> f64 {
    match weighting {
        AvlrWeighting::Uniform => 1.0,
        AvlrWeighting::Edf => {
            0.5 * p
                .edf
                .unwrap_or(av.n_samples as f64 / p.cluster_samples as f64 - 1.0)
        }
    }
}

/// Σ_j c_j basis_ij for every row i.
pub(crate) fn basis_model(basis: &[Vec<f64>], c: &[f64]) -> Vec<f64> {
    basis
        .iter()
        .map(|row| row.iter().zip(c).map(|(f, c)| f * c).sum())
        .collect()
}

/// The result of [`log_space_fit`].
pub(crate) struct LogSpaceFit {
    /// Coefficients c_j ≥ 0 of the basis columns.
    pub coefficients: Vec<f64>,
    /// Σ_i w_i (ln model_i − ln AVAR_i)² at the solution.
    pub objective: f64,
    pub iterations: usize,
}

/// min over c ≥ 0 of Σ_i w_i (ln Σ_j c_j basis_ij − ln avar_i)², as described at
/// [`fit_avlr`] (start from the relative-residual NNLS, then Gauss–Newton steps in log space,
/// each an NNLS problem, with step halving). `basis` has one row per point, at most 5
/// columns.
pub(crate) fn log_space_fit(basis: &[Vec<f64>], avar: &[f64], weights: &[f64]) -> LogSpaceFit {
    let model = |c: &[f64]| basis_model(basis, c);
    let objective = |c: &[f64]| -> f64 {
        model(c)
            .iter()
            .zip(avar)
            .zip(weights)
            .map(|((m, y), w)| {
                if *m > 0.0 {
                    w * (m / y).ln().powi(2)
                } else {
                    f64::INFINITY
                }
            })
            .sum()
    };
    // Weighted rows r_i·√w_i / scale_i and right-hand sides b_i·√w_i.
    let weighted = |scales: &[f64], rhs: &[f64]| -> (Vec<Vec<f64>>, Vec<f64>) {
        let rows = basis
            .iter()
            .zip(scales)
            .zip(weights)
            .map(|((row, s), w)| row.iter().map(|f| f * w.sqrt() / s).collect())
            .collect();
        let rhs = rhs.iter().zip(weights).map(|(b, w)| b * w.sqrt()).collect();
        (rows, rhs)
    };
    // Start: relative residuals.
    let (rows, rhs) = weighted(avar, &vec![1.0; avar.len()]);
    let mut c = nnls(&rows, &rhs);
    let mut f = objective(&c);
    let mut iterations = 0;
    while iterations < 100 && f.is_finite() && f > 0.0 {
        iterations += 1;
        // ln m(c') ≈ ln m_i + (A_i c' − m_i)/m_i: minimise Σ w_i (A_i c'/m_i − b_i)² with
        // b_i = 1 + ln(y_i/m_i), c' ≥ 0.
        let m = model(&c);
        let b: Vec<f64> = m
            .iter()
            .zip(avar)
            .map(|(mi, y)| 1.0 + (y / mi).ln())
            .collect();
        let (rows, rhs) = weighted(&m, &b);
        let target = nnls(&rows, &rhs);
        let mut step = 1.0;
        let mut accepted = None;
        for _ in 0..40 {
            let trial: Vec<f64> = c
                .iter()
                .zip(&target)
                .map(|(a, b)| a + step * (b - a))
                .collect();
            let ft = objective(&trial);
            if ft < f {
                accepted = Some((trial, ft));
                break;
            }
            step *= 0.5;
        }
        let Some((trial, ft)) = accepted else { break };
        let decrease = f - ft;
        c = trial;
        f = ft;
        if decrease <= 1e-12 * f {
            break;
        }
    }
    LogSpaceFit {
        coefficients: c,
        objective: f,
        iterations,
    }
}

/// min ‖A c − b‖² subject to c ≥ 0, for a few columns (A given by rows), exactly: the optimum
/// is the unconstrained least-squares solution on its own support, so the best feasible
/// support-restricted solution over all supports is it. Rank-deficient supports are skipped;
/// ties keep the earlier support (deterministic).
fn nnls(rows: &[Vec<f64>], b: &[f64]) -> Vec<f64> {
    let p = rows.first().map_or(0, Vec::len);
    let mut best = vec![0.0; p];
    let mut best_residual: f64 = b.iter().map(|v| v * v).sum();
    for mask in 1u32..(1 << p) {
        let support: Vec<usize> = (0..p).filter(|j| mask & (1 << j) != 0).collect();
        let Some(solution) = least_squares(rows, b, &support) else {
            continue;
        };
        if solution.iter().any(|&v| v < 0.0) {
            continue;
        }
        let residual: f64 = rows
            .iter()
            .zip(b)
            .map(|(row, bi)| {
                let fit: f64 = support
                    .iter()
                    .zip(&solution)
                    .map(|(&j, s)| row[j] * s)
                    .sum();
                (fit - bi).powi(2)
            })
            .sum();
        if residual < best_residual {
            best_residual = residual;
            best = vec![0.0; p];
            for (&j, &s) in support.iter().zip(&solution) {
                best[j] = s;
            }
        }
    }
    best
}

/// Least squares on the columns `support` of A (given by rows) by Householder QR of the
/// unit-norm-scaled columns; `None` when there are fewer rows than columns or the scaled
/// matrix is numerically rank deficient.
fn least_squares(rows: &[Vec<f64>], b: &[f64], support: &[usize]) -> Option<Vec<f64>> {
    let (m, k) = (rows.len(), support.len());
    if m < k {
        return None;
    }
    // Column-major copy, scaled to unit norm.
    let mut cols: Vec<Vec<f64>> = support
        .iter()
        .map(|&j| rows.iter().map(|r| r[j]).collect())
        .collect();
    let mut scale = Vec::with_capacity(k);
    for col in &mut cols {
        let norm = col.iter().map(|v| v * v).sum::<f64>().sqrt();
        if !(norm > 0.0 && norm.is_finite()) {
            return None;
        }
        col.iter_mut().for_each(|v| *v /= norm);
        scale.push(norm);
    }
    let mut rhs = b.to_vec();
    for j in 0..k {
        let norm = cols[j][j..].iter().map(|v| v * v).sum::<f64>().sqrt();
        if norm < 1e-12 {
            return None;
        }
        let alpha = if cols[j][j] > 0.0 { -norm } else { norm };
        let mut v: Vec<f64> = cols[j][j..].to_vec();
        v[0] -= alpha;
        let vnorm2: f64 = v.iter().map(|x| x * x).sum();
        let reflect = |col: &mut [f64]| {
            let dot: f64 = v.iter().zip(col.iter()).map(|(a, b)| a * b).sum();
            let f = 2.0 * dot / vnorm2;
            col.iter_mut().zip(&v).for_each(|(c, a)| *c -= f * a);
        };
        if vnorm2 > 0.0 {
            for col in cols.iter_mut().skip(j) {
                reflect(&mut col[j..]);
            }
            reflect(&mut rhs[j..]);
        }
    }
    let mut x = vec![0.0; k];
    for j in (0..k).rev() {
        let mut s = rhs[j];
        for (i, xi) in x.iter().enumerate().skip(j + 1) {
            s -= cols[i][j] * xi;
        }
        x[j] = s / cols[j][j];
    }
    Some(x.iter().zip(&scale).map(|(v, s)| v / s).collect())
}

// ------------------------------------------------------------------------------------------
// Kalibr
// ------------------------------------------------------------------------------------------

/// The two Kalibr figures of one axis, SI: noise density = white noise N [u/√Hz] (gyro
/// rad/s/√Hz, accel m/s²/√Hz); random walk = K [u/s/√Hz] (gyro rad/s²/√Hz, accel m/s³/√Hz).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct AxisNoise {
    pub noise_density: f64,
    pub random_walk: f64,
}

impl NoiseReading {
    /// N and K of the slope reading, when both regions were found.
    pub fn axis_noise(&self) -> Option<AxisNoise> {
        Some(AxisNoise {
            noise_density: self.white_noise?.value,
            random_walk: self.random_walk?.value,
        })
    }
}

impl AvlrFit {
    /// N and K of the fit, when both WN and RW were fitted.
    pub fn axis_noise(&self) -> Option<AxisNoise> {
        Some(AxisNoise {
            noise_density: self.value(NoiseTerm::WN)?,
            random_walk: self.value(NoiseTerm::RW)?,
        })
    }
}

/// How the axes of one sensor are combined into Kalibr's single figure per sensor.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AxisCombine {
    /// The largest axis (conservative; the default).
    Max,
    /// The arithmetic mean of the axes.
    Mean,
}

/// The contents of Kalibr's `imu.yaml`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct KalibrImu {
    /// [m/s²/√Hz]
    pub accelerometer_noise_density: f64,
    /// [m/s³/√Hz]
    pub accelerometer_random_walk: f64,
    /// [rad/s/√Hz]
    pub gyroscope_noise_density: f64,
    /// [rad/s²/√Hz]
    pub gyroscope_random_walk: f64,
    /// The IMU topic, e.g. `/imu0`.
    pub rostopic: String,
    /// Sampling rate [Hz].
    pub update_rate: f64,
}

impl KalibrImu {
    /// Combines per-axis SI figures (gyro axes in rad/s units, accel axes in m/s² units).
    pub fn from_axes(
        gyro: &[AxisNoise],
        accel: &[AxisNoise],
        combine: AxisCombine,
        rostopic: &str,
        update_rate_hz: f64,
    ) -> Result<KalibrImu, AllanError> {
        if gyro.is_empty() || accel.is_empty() {
            return Err(AllanError::NoAxes);
        }
        let reduce = |axes: &[AxisNoise], get: fn(&AxisNoise) -> f64| -> f64 {
            let values = axes.iter().map(get);
            match combine {
                AxisCombine::Max => values.fold(f64::NEG_INFINITY, f64::max),
                AxisCombine::Mean => values.sum::<f64>() / axes.len() as f64,
            }
        };
        Ok(KalibrImu {
            accelerometer_noise_density: reduce(accel, |a| a.noise_density),
            accelerometer_random_walk: reduce(accel, |a| a.random_walk),
            gyroscope_noise_density: reduce(gyro, |a| a.noise_density),
            gyroscope_random_walk: reduce(gyro, |a| a.random_walk),
            rostopic: rostopic.to_string(),
            update_rate: update_rate_hz,
        })
    }

    /// The YAML text in the layout of Kalibr's `imu.yaml` (accelerometers, gyroscopes, then
    /// topic and rate). Numbers are written as `1.234567e-04`, with a dot and a signed
    /// exponent, so YAML 1.1 parsers (PyYAML, used by Kalibr) read them as floats.
    pub fn to_yaml(&self) -> String {
        format!(
            "#Accelerometers\n\
             accelerometer_noise_density: {}   #Noise density (continuous-time) [m/s^2/sqrt(Hz)]\n\
             accelerometer_random_walk:   {}   #Bias random walk [m/s^3/sqrt(Hz)]\n\
             \n\
             #Gyroscopes\n\
             gyroscope_noise_density:     {}   #Noise density (continuous-time) [rad/s/sqrt(Hz)]\n\
             gyroscope_random_walk:       {}   #Bias random walk [rad/s^2/sqrt(Hz)]\n\
             \n\
             rostopic:                    {}   #the IMU ROS topic\n\
             update_rate:                 {}   #Hz (for discretization of the values above)\n",
            yaml_float(self.accelerometer_noise_density),
            yaml_float(self.accelerometer_random_walk),
            yaml_float(self.gyroscope_noise_density),
            yaml_float(self.gyroscope_random_walk),
            yaml_string(&self.rostopic),
            yaml_rate(self.update_rate),
        )
    }
}

/// `d.dddddde±XX`: seven significant digits, a dot and a signed, two-digit exponent.
fn yaml_float(v: f64) -> String {
    if !v.is_finite() {
        return if v.is_nan() {
            ".nan".to_string()
        } else if v > 0.0 {
            ".inf".to_string()
        } else {
            "-.inf".to_string()
        };
    }
    let text = format!("{v:.6e}");
    let (mantissa, exponent) = text.split_once('e').expect("exponent notation");
    let exponent: i32 = exponent.parse().expect("integer exponent");
    let sign = if exponent < 0 { '-' } else { '+' };
    format!("{mantissa}e{sign}{:02}", exponent.abs())
}

/// A rate with a dot (`100.0`), shortest round-trip digits otherwise.
fn yaml_rate(v: f64) -> String {
    if v.is_finite() && v.fract() == 0.0 && v.abs() < 1e15 {
        format!("{v:.1}")
    } else {
        yaml_float(v)
    }
}

/// A plain scalar when it is safe, else single-quoted.
fn yaml_string(s: &str) -> String {
    let plain = !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '/' | '_' | '-' | '.' | '~'))
        && !s.starts_with(['-', '.', '~']);
    if plain {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "''"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::simulate_model;
    use crate::test_data::{read_rows, shared_data};
    use std::path::Path;
    use std::sync::OnceLock;

    fn assert_rel(actual: f64, expected: f64, tol: f64, what: &str) {
        let rel = ((actual - expected) / expected).abs();
        assert!(
            rel <= tol,
            "{what}: {actual:e} vs {expected:e}, relative error {rel:e} > {tol:e}"
        );
    }

    fn options(clusters: ClusterSizes, normalisation: Normalisation, ci: CiMethod) -> AllanOptions {
        AllanOptions {
            clusters,
            normalisation,
            ci,
            alpha: 0.05,
        }
    }

    /// Direct definition: overlapping cluster means, then the squared differences.
    fn brute_force_avar(x: &[f64], n: usize, normalisation: Normalisation) -> f64 {
        let len = x.len();
        let means: Vec<f64> = (0..=len - n)
            .map(|k| x[k..k + n].iter().sum::<f64>() / n as f64)
            .collect();
        let all = len - 2 * n + 1;
        let summed = match normalisation {
            Normalisation::Correct => all,
            Normalisation::AvarCompat => all - 1,
        };
        (0..summed)
            .map(|k| (means[k + n] - means[k]).powi(2))
            .sum::<f64>()
            / (2.0 * all as f64)
    }

    /// OLS slope of ln adev on ln τ over the points `range`.
    fn loglog_slope(av: &AllanVariance, range: std::ops::Range<usize>) -> f64 {
        let pts = &av.points[range];
        let xs: Vec<f64> = pts.iter().map(|p| p.tau_s.ln()).collect();
        let ys: Vec<f64> = pts.iter().map(|p| p.adev.ln()).collect();
        let mx = xs.iter().sum::<f64>() / xs.len() as f64;
        let my = ys.iter().sum::<f64>() / ys.len() as f64;
        let sxy: f64 = xs.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum();
        let sxx: f64 = xs.iter().map(|x| (x - mx).powi(2)).sum();
        sxy / sxx
    }

    // --------------------------------------------------------------------------------------
    // Real data: ../shared/data beside the crate.
    // --------------------------------------------------------------------------------------

    /// Header names and the columns (as text) of a CSV (lines starting with '#' skipped).
    fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
        let (header, rows) = read_rows(path);
        let cols = (0..header.len())
            .map(|j| rows.iter().map(|r| r[j].clone()).collect())
            .collect();
        (header, cols)
    }

    fn numeric(col: &[String]) -> Vec<f64> {
        col.iter().map(|s| s.parse().unwrap()).collect()
    }

    /// Header and numeric columns of a CSV.
    type Columns = (Vec<String>, Vec<Vec<f64>>);

    /// The six columns of static/adis16405/imu1.csv.gz in file units (deg/s, g), read once.
    fn adis_imu1() -> Option<&'static Columns> {
        static DATA: OnceLock<Option<Columns>> = OnceLock::new();
        DATA.get_or_init(|| {
            let data = shared_data("the ADIS16405 imu1 tests")?;
            let (header, cols) = read_csv(&data.join("static/adis16405/imu1.csv.gz"));
            Some((header, cols.iter().map(|c| numeric(c)).collect()))
        })
        .as_ref()
    }

    /// The imu1 column of a published-table axis name ("Gyro.X" → gyro_x_deg_per_s).
    fn adis_column<'a>(data: &'a Columns, axis: &str) -> &'a [f64] {
        let (sensor, letter) = axis.split_once('.').unwrap();
        let prefix = format!("{}_{}_", sensor.to_lowercase(), letter.to_lowercase());
        let idx = data.0.iter().position(|h| h.starts_with(&prefix)).unwrap();
        &data.1[idx]
    }

    #[test]
    fn reproduces_the_avar_package_table_adis_av() {
        let Some(data) = shared_data("reproduces_the_avar_package_table_adis_av") else {
            return;
        };
        let Some(imu1) = adis_imu1() else { return };
        // The table is in file units: level-1 gyro ADEV ≈ 0.26 deg/s, accel ≈ 0.003 g.
        let (header, cols) = read_csv(&data.join("published-tables/adis_av.csv"));
        let col = |name: &str| &cols[header.iter().position(|h| h == name).unwrap()];
        let (axis, level) = (col("axis"), numeric(col("level_i")));
        let (tau, clusters) = (numeric(col("tau_s")), numeric(col("cluster_samples")));
        let fields = ["allan_var", "errors", "adev", "adev_lci", "adev_uci"];
        let table: Vec<Vec<f64>> = fields.iter().map(|f| numeric(col(f))).collect();
        let mut worst = [0.0f64; 5];
        let mut rows = 0;
        for name in [
            "Gyro.X", "Gyro.Y", "Gyro.Z", "Accel.X", "Accel.Y", "Accel.Z",
        ] {
            let x = adis_column(imu1, name);
            let av = allan_variance(x, 0.01, &AllanOptions::avar_compat()).unwrap();
            assert_eq!(av.points.len(), 18, "J = ⌊log2 1e6⌋ − 1 = 18");
            for (r, _) in axis.iter().enumerate().filter(|(_, a)| *a == name) {
                let p = &av.points[level[r] as usize - 1];
                assert_eq!(p.cluster_samples as f64, clusters[r]);
                assert_rel(p.tau_s, tau[r], 1e-12, "tau");
                let ours = [p.avar, p.errors, p.adev, p.adev_lo, p.adev_hi];
                for k in 0..5 {
                    let rel = ((ours[k] - table[k][r]) / table[k][r]).abs();
                    worst[k] = worst[k].max(rel);
                    assert!(
                        rel <= 1e-9,
                        "{name} level {}: {} {:e} vs published {:e} ({rel:e})",
                        level[r],
                        fields[k],
                        ours[k],
                        table[k][r]
                    );
                }
                rows += 1;
            }
        }
        assert_eq!(rows, 108);
        eprintln!("adis_av worst relative differences {fields:?}: {worst:?}");
    }

    #[test]
    fn matches_allantools_oadev_on_adis_gyro_x() {
        let Some(imu1) = adis_imu1() else { return };
        let path = Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tests/fixtures/allantools_oadev_adis_imu1_gyro_x.csv"
        ));
        let (header, cols) = read_csv(path);
        let col = |name: &str| numeric(&cols[header.iter().position(|h| h == name).unwrap()]);
        let (m, terms, adev) = (col("cluster_samples"), col("n_terms"), col("adev"));
        let clusters: Vec<usize> = m.iter().map(|&v| v as usize).collect();
        let x = adis_column(imu1, "Gyro.X");
        let opts = options(
            ClusterSizes::Explicit(clusters.clone()),
            Normalisation::Correct,
            CiMethod::Conservative,
        );
        let av = allan_variance(x, 0.01, &opts).unwrap();
        assert_eq!(av.points.len(), clusters.len());
        let mut worst = 0.0f64;
        for (i, p) in av.points.iter().enumerate() {
            assert_eq!(p.cluster_samples, clusters[i]);
            assert_eq!(
                p.n_terms as f64, terms[i],
                "allantools sums N − 2m + 1 terms"
            );
            let rel = ((p.adev - adev[i]) / adev[i]).abs();
            worst = worst.max(rel);
            // Both are the textbook estimator from mean-removed cumulative sums; they differ
            // only by rounding (~1e-13 here), so 1e-11 is a strict check.
            assert!(
                rel <= 1e-11,
                "m = {}: {:e} vs {:e} ({rel:e})",
                clusters[i],
                p.adev,
                adev[i]
            );
        }
        eprintln!("allantools worst relative ADEV difference {worst:e}");
    }

    #[test]
    fn compat_avar_is_twice_the_published_haar_wavelet_variance() {
        let Some(data) = shared_data("compat_avar_is_twice_the_published_haar_wavelet_variance")
        else {
            return;
        };
        let Some(imu1) = adis_imu1() else { return };
        let (header, cols) = read_csv(&data.join("published-tables/adis_wv.csv"));
        let col = |name: &str| &cols[header.iter().position(|h| h == name).unwrap()];
        let (axis, scale, wv) = (
            col("axis"),
            numeric(col("scale_samples")),
            numeric(col("variance")),
        );
        for name in ["Gyro.X", "Accel.Z"] {
            let av = allan_variance(adis_column(imu1, name), 0.01, &AllanOptions::avar_compat())
                .unwrap();
            for p in &av.points {
                // The table stops at scale 2^18, so the last AV level has no partner.
                let Some(r) = (0..axis.len())
                    .find(|&r| axis[r] == name && scale[r] == 2.0 * p.cluster_samples as f64)
                else {
                    assert_eq!(p.cluster_samples, 1 << 18);
                    continue;
                };
                // AV_compat(n) = 2ν̂²(2n)·(N − 2n)/(N − 2n + 1): within 1e-5 of 2ν̂² here.
                let ratio = p.avar / (2.0 * wv[r]);
                assert!(
                    (0.99999..=1.0 + 1e-12).contains(&ratio),
                    "{name} n {}: {ratio}",
                    p.cluster_samples
                );
            }
        }
    }

    // --------------------------------------------------------------------------------------
    // The estimator
    // --------------------------------------------------------------------------------------

    #[test]
    fn cluster_size_grids() {
        let sizes = |spec: ClusterSizes, len: usize| cluster_sizes(&spec, len);
        let octave = sizes(ClusterSizes::Octave, 1_000_000).unwrap();
        assert_eq!(octave.len(), 18);
        assert_eq!((octave[0], octave[17]), (2, 262_144));
        assert_eq!(sizes(ClusterSizes::Octave, 4).unwrap(), vec![2]);
        assert_eq!(sizes(ClusterSizes::Octave, 7).unwrap(), vec![2]);
        assert_eq!(sizes(ClusterSizes::Octave, 8).unwrap(), vec![2, 4]);
        assert_eq!(
            sizes(ClusterSizes::LogSpaced { per_decade: 4 }, 1000).unwrap(),
            vec![1, 2, 3, 6, 10, 18, 32, 56, 100, 178, 316]
        );
        // Duplicates at the dense start collapse.
        let dense = sizes(ClusterSizes::LogSpaced { per_decade: 20 }, 100).unwrap();
        assert_eq!(&dense[..6], &[1, 2, 3, 4, 5, 6]);
        assert!(dense.windows(2).all(|w| w[0] < w[1]) && *dense.last().unwrap() <= 50);
        assert_eq!(
            sizes(ClusterSizes::Explicit(vec![8, 2, 8, 1]), 16).unwrap(),
            vec![1, 2, 8]
        );
        assert_eq!(
            sizes(ClusterSizes::Explicit(vec![9]), 16),
            Err(AllanError::InvalidClusterSize { n: 9, max: 8 })
        );
        assert_eq!(
            sizes(ClusterSizes::Explicit(vec![0]), 16),
            Err(AllanError::InvalidClusterSize { n: 0, max: 8 })
        );
        assert_eq!(
            sizes(ClusterSizes::Explicit(vec![]), 16),
            Err(AllanError::NoClusterSizes)
        );
        assert_eq!(
            sizes(ClusterSizes::LogSpaced { per_decade: 0 }, 16),
            Err(AllanError::InvalidPerDecade)
        );
    }

    #[test]
    fn hand_computed_values() {
        // x = 1, 3, 2, 6, 4, n = 1: differences 2, −1, 4, −2, squares 4 + 1 + 16 + 4 = 25;
        // Correct 25/(2·4) = 3.125; compat drops the last: 21/(2·4) = 2.625.
        // n = 2: means 2, 2.5, 4, 5; differences 2, 2.5; Correct 10.25/4, compat 4/4.
        let x = [1.0, 3.0, 2.0, 6.0, 4.0];
        let run = |norm| {
            let o = options(
                ClusterSizes::Explicit(vec![1, 2]),
                norm,
                CiMethod::Conservative,
            );
            allan_variance(&x, 0.5, &o).unwrap()
        };
        let correct = run(Normalisation::Correct);
        assert_rel(correct.points[0].avar, 3.125, 1e-15, "n = 1");
        assert_rel(correct.points[1].avar, 10.25 / 4.0, 1e-15, "n = 2");
        assert_eq!(
            (correct.points[0].n_terms, correct.points[1].n_terms),
            (4, 2)
        );
        assert_eq!(correct.points[1].tau_s, 1.0);
        let compat = run(Normalisation::AvarCompat);
        assert_rel(compat.points[0].avar, 2.625, 1e-15, "compat n = 1");
        assert_rel(compat.points[1].avar, 1.0, 1e-15, "compat n = 2");
        assert_eq!((compat.points[0].n_terms, compat.points[1].n_terms), (3, 1));
        // errors = 1/√(2(N/n − 1)): n = 2, N = 5 → 1/√3.
        assert_rel(compat.points[1].errors, 1.0 / 3f64.sqrt(), 1e-15, "errors");
    }

    #[test]
    fn prefix_sums_match_the_direct_definition() {
        // An offset, a trend and noise; every cluster size up to N/2; lengths that split into
        // four equal prefix-sum segments or not, and that are or are not multiples of the
        // accumulator width.
        for len in [1_003, 1_000, 1_024, 4, 5, 6, 7, 9] {
            let noise = simulate_model(&[Process::WhiteNoise { sigma2: 0.3 }], len, 5, 0);
            let x: Vec<f64> = noise
                .iter()
                .enumerate()
                .map(|(i, v)| 7.5 + 1e-3 * i as f64 + v)
                .collect();
            for norm in [Normalisation::Correct, Normalisation::AvarCompat] {
                let all: Vec<usize> = (1..=len / 2).collect();
                let o = options(ClusterSizes::Explicit(all), norm, CiMethod::Conservative);
                let av = allan_variance(&x, 1.0, &o).unwrap();
                for p in &av.points {
                    let direct = brute_force_avar(&x, p.cluster_samples, norm);
                    if direct == 0.0 {
                        // Compat at n = N/2 sums no term.
                        assert_eq!((p.avar, p.n_terms), (0.0, 0));
                    } else {
                        let what = format!("N {len} {norm:?} n {}", p.cluster_samples);
                        assert_rel(p.avar, direct, 1e-10, &what);
                    }
                }
            }
        }
    }

    #[test]
    fn constants_do_not_matter_and_inputs_are_checked() {
        let x = simulate_model(&[Process::WhiteNoise { sigma2: 1.0 }], 4096, 6, 0);
        let shifted: Vec<f64> = x.iter().map(|v| v + 1e3).collect();
        let o = AllanOptions::default();
        let (a, b) = (
            allan_variance(&x, 0.01, &o).unwrap(),
            allan_variance(&shifted, 0.01, &o).unwrap(),
        );
        for (p, q) in a.points.iter().zip(&b.points) {
            // The offset only adds rounding: ~1e3·ε per sample against unit noise.
            assert_rel(q.avar, p.avar, 1e-9, "offset");
        }
        assert_eq!(
            allan_variance(&x[..3], 0.01, &o),
            Err(AllanError::TooShort { samples: 3 })
        );
        assert_eq!(allan_variance(&x, 0.0, &o), Err(AllanError::InvalidDt(0.0)));
        let mut bad = x.clone();
        bad[17] = f64::NAN;
        assert_eq!(
            allan_variance(&bad, 0.01, &o),
            Err(AllanError::NonFinite { index: 17 })
        );
        let o = AllanOptions { alpha: 1.0, ..o };
        assert_eq!(
            allan_variance(&x, 0.01, &o),
            Err(AllanError::InvalidAlpha(1.0))
        );
    }

    /// Haar MODWT wavelet variance by the pyramid algorithm (periodic filtering, the first
    /// 2^j − 1 coefficients dropped), for levels j = 1..=levels: scale τ_j = 2^j.
    fn haar_modwt_wv(x: &[f64], levels: u32) -> Vec<f64> {
        let len = x.len();
        let mut v = x.to_vec();
        let mut out = Vec::new();
        for j in 1..=levels {
            let shift = 1usize << (j - 1);
            let mut w = vec![0.0; len];
            let mut next = vec![0.0; len];
            for t in 0..len {
                let lag = v[(t + len - shift) % len];
                w[t] = 0.5 * v[t] - 0.5 * lag;
                next[t] = 0.5 * v[t] + 0.5 * lag;
            }
            let first = (1usize << j) - 1;
            out.push(w[first..].iter().map(|c| c * c).sum::<f64>() / (len - first) as f64);
            v = next;
        }
        out
    }

    #[test]
    fn allan_variance_is_twice_the_haar_wavelet_variance() {
        let model = [
            Process::WhiteNoise { sigma2: 1.0 },
            Process::RandomWalk { gamma2: 1e-4 },
            Process::Quantization { q2: 0.5 },
        ];
        let x = simulate_model(&model, 50_000, 21, 0);
        let wv = haar_modwt_wv(&x, 14);
        let clusters: Vec<usize> = (0..14).map(|j| 1usize << j).collect();
        let o = options(
            ClusterSizes::Explicit(clusters),
            Normalisation::Correct,
            CiMethod::Conservative,
        );
        let av = allan_variance(&x, 0.01, &o).unwrap();
        for (p, nu2) in av.points.iter().zip(&wv) {
            // AV(n) = 2ν²(2n): the same N − 2n + 1 squared cluster differences, ×¼ in W.
            assert_rel(
                p.avar,
                2.0 * nu2,
                1e-10,
                &format!("n {}", p.cluster_samples),
            );
        }
    }

    // --------------------------------------------------------------------------------------
    // Simulated processes
    // --------------------------------------------------------------------------------------

    const SIM_LEN: usize = 1 << 20;
    const DT: f64 = 0.01;

    fn simulate_av(process: Process, seed: u64, ci: CiMethod, alpha: f64) -> AllanVariance {
        let x = simulate_model(&[process], SIM_LEN, seed, 0);
        let o = AllanOptions {
            clusters: ClusterSizes::Octave,
            normalisation: Normalisation::Correct,
            ci,
            alpha,
        };
        allan_variance(&x, DT, &o).unwrap()
    }

    #[test]
    fn loglog_slopes_of_the_basic_processes() {
        // N = 2^20, octave levels n = 2 … 2^19 (index i ↔ n = 2^{i+1}).
        // Tolerances are ~5 SD of the slope over 20 seeds (SDs: WN 0.005, QN 1e-4, RW 0.01).
        // WN over n = 2 … 2^14, where the EDF is ≥ 1.5N/n ≈ 96: tolerance 0.03.
        let wn = simulate_av(
            Process::WhiteNoise { sigma2: 1.0 },
            101,
            CiMethod::Conservative,
            0.05,
        );
        let s = loglog_slope(&wn, 0..14);
        assert!((s + 0.5).abs() < 0.03, "WN slope {s}");
        // QN over n = 2 … 2^12: white-angle EDF ≈ N/2, so the slope is nearly exact: 0.002.
        let qn = simulate_av(
            Process::Quantization { q2: 1.0 },
            102,
            CiMethod::Conservative,
            0.05,
        );
        let s = loglog_slope(&qn, 0..12);
        assert!((s + 1.0).abs() < 0.002, "QN slope {s}");
        // RW over n = 8 … 2^14 (below n = 8 the (2n² + 1)/(6n) form bends away from n/3),
        // EDF ≈ N/n: tolerance 0.05.
        let rw = simulate_av(
            Process::RandomWalk { gamma2: 1e-6 },
            103,
            CiMethod::Conservative,
            0.05,
        );
        let s = loglog_slope(&rw, 2..14);
        assert!((s - 0.5).abs() < 0.05, "RW slope {s}");
        // DR: deterministic, every cluster difference is exactly ωn: slope 1 up to rounding.
        let dr = simulate_av(
            Process::Drift { omega: 1e-4 },
            104,
            CiMethod::Conservative,
            0.05,
        );
        let s = loglog_slope(&dr, 0..19);
        assert!((s - 1.0).abs() < 1e-7, "DR slope {s}");
        eprintln!(
            "slopes: WN {:.4}, QN {:.4}, RW {:.4}, DR {:.9}",
            loglog_slope(&wn, 0..14),
            loglog_slope(&qn, 0..12),
            loglog_slope(&rw, 2..14),
            s
        );
    }

    #[test]
    fn simulated_avar_matches_the_implied_avar_within_the_intervals() {
        // 99 % intervals with the EDF of the simulated noise type; each of the 19 levels
        // misses with probability ~1 %, so allow one miss per process.
        let cases = [
            (
                Process::WhiteNoise { sigma2: 2.0 },
                PowerLawNoise::WhiteRate,
                201,
            ),
            (
                Process::Quantization { q2: 0.7 },
                PowerLawNoise::WhiteAngle,
                202,
            ),
            (
                Process::RandomWalk { gamma2: 1e-6 },
                PowerLawNoise::RandomWalkRate,
                203,
            ),
        ];
        for (process, noise, seed) in cases {
            let av = simulate_av(process, seed, CiMethod::Edf(NoiseId::Fixed(noise)), 0.01);
            let misses: Vec<usize> = av
                .points
                .iter()
                .filter(|p| {
                    let implied = process.implied_avar(p.cluster_samples as f64).sqrt();
                    !(p.adev_lo..=p.adev_hi).contains(&implied)
                })
                .map(|p| p.cluster_samples)
                .collect();
            assert!(
                misses.len() <= 1,
                "{process:?}: implied ADEV outside the CI at n = {misses:?}"
            );
        }
        // DR is deterministic: the estimate equals ω²n²/2 up to the prefix-sum rounding, which
        // for a ramp grows with N² (S_k ~ ωN²/8): 1e-6 relative.
        let dr = Process::Drift { omega: 3e-5 };
        let av = simulate_av(dr, 204, CiMethod::Conservative, 0.05);
        for p in &av.points {
            assert_rel(
                p.avar,
                dr.implied_avar(p.cluster_samples as f64),
                1e-6,
                "DR",
            );
        }
        // GM (AR1) with automatic noise identification (its AVAR changes slope from −1 to +1
        // through a maximum near the correlation time).
        let gm = Process::gauss_markov(0.5, 1e-2, DT);
        let av = simulate_av(gm, 205, CiMethod::Edf(NoiseId::Auto), 0.01);
        let misses = av
            .points
            .iter()
            .filter(|p| {
                let implied = gm.implied_avar(p.cluster_samples as f64).sqrt();
                !(p.adev_lo..=p.adev_hi).contains(&implied)
            })
            .count();
        assert!(misses <= 1, "GM: {misses} levels outside the CI");
    }

    #[test]
    fn edf_intervals_have_their_nominal_coverage() {
        // 400 independent white-noise and random-walk series of 2^14 samples, 95 % intervals
        // with the matching fixed noise type, 13 octave levels each. With correct EDFs the
        // coverage is 95 %; its SE over 400 replicates is ~1.1 % per level. Accept 90-99 %
        // at every level (the EDF formulae are approximations) and 93-97 % on average.
        let len = 1 << 14;
        for (process, noise) in [
            (
                Process::WhiteNoise { sigma2: 1.0 },
                PowerLawNoise::WhiteRate,
            ),
            (
                Process::RandomWalk { gamma2: 1.0 },
                PowerLawNoise::RandomWalkRate,
            ),
        ] {
            let o = AllanOptions {
                ci: CiMethod::Edf(NoiseId::Fixed(noise)),
                ..AllanOptions::default()
            };
            let replicates = 400;
            let mut inside = [0usize; 13];
            for r in 0..replicates {
                let x = simulate_model(&[process], len, 300, r);
                let av = allan_variance(&x, 1.0, &o).unwrap();
                for (count, p) in inside.iter_mut().zip(&av.points) {
                    let implied = process.implied_avar(p.cluster_samples as f64).sqrt();
                    if (p.adev_lo..=p.adev_hi).contains(&implied) {
                        *count += 1;
                    }
                }
            }
            let coverage: Vec<f64> = inside
                .iter()
                .map(|&c| c as f64 / replicates as f64)
                .collect();
            let mean = coverage.iter().sum::<f64>() / coverage.len() as f64;
            eprintln!("{noise:?} coverage per level {coverage:.3?}, mean {mean:.4}");
            assert!(
                coverage.iter().all(|c| (0.90..=0.99).contains(c)),
                "{noise:?} {coverage:?}"
            );
            assert!(
                (0.93..=0.97).contains(&mean),
                "{noise:?} mean coverage {mean}"
            );
        }
    }

    #[test]
    fn automatic_noise_identification_follows_the_slope() {
        let auto = CiMethod::Edf(NoiseId::Auto);
        let wn = simulate_av(Process::WhiteNoise { sigma2: 1.0 }, 401, auto, 0.05);
        // Where the estimate is precise (n ≤ 2^12) the slope is −1 ± noise: white rate or a
        // neighbour, and the EDF is never above the white-rate one (conservative).
        for p in &wn.points[..12] {
            let white = PowerLawNoise::WhiteRate.edf(SIM_LEN, p.cluster_samples);
            assert!(
                p.edf.unwrap() <= white * (1.0 + 1e-12),
                "n {}",
                p.cluster_samples
            );
            assert!(
                matches!(
                    p.noise,
                    Some(
                        PowerLawNoise::WhiteRate
                            | PowerLawNoise::FlickerRate
                            | PowerLawNoise::FlickerAngle
                            | PowerLawNoise::WhiteAngle
                    )
                ),
                "n {}: {:?}",
                p.cluster_samples,
                p.noise
            );
        }
        let qn = simulate_av(Process::Quantization { q2: 1.0 }, 402, auto, 0.05);
        for p in &qn.points[..12] {
            assert!(
                matches!(
                    p.noise,
                    Some(PowerLawNoise::WhiteAngle | PowerLawNoise::FlickerAngle)
                ),
                "QN n {}: {:?}",
                p.cluster_samples,
                p.noise
            );
        }
        let rw = simulate_av(Process::RandomWalk { gamma2: 1e-6 }, 403, auto, 0.05);
        let rw_hits = rw.points[2..14]
            .iter()
            .filter(|p| matches!(p.noise, Some(PowerLawNoise::RandomWalkRate)))
            .count();
        assert!(rw_hits >= 10, "RW identified at {rw_hits} of 12 levels");
    }

    #[test]
    fn edf_formulae_hand_values() {
        // N = 99 samples → 100 phase points; m = 4.
        let (len, m) = (99, 4);
        let e = |p: PowerLawNoise| p.edf(len, m);
        assert_rel(
            e(PowerLawNoise::WhiteAngle),
            101.0 * 92.0 / (2.0 * 96.0),
            1e-15,
            "WPM",
        );
        let fpm = ((99.0f64 / 8.0).ln() * (9.0f64 * 99.0 / 4.0).ln())
            .sqrt()
            .exp();
        assert_rel(e(PowerLawNoise::FlickerAngle), fpm, 1e-15, "FPM");
        let wfm = (3.0 * 99.0 / 8.0 - 2.0 * 98.0 / 100.0) * 64.0 / 69.0;
        assert_rel(e(PowerLawNoise::WhiteRate), wfm, 1e-15, "WFM");
        assert_rel(
            e(PowerLawNoise::FlickerRate),
            5e4 / (16.0 * 112.0),
            1e-15,
            "FFM",
        );
        let rwfm = 98.0 / 4.0 * (99.0f64.powi(2) - 12.0 * 99.0 + 64.0) / 97.0f64.powi(2);
        assert_rel(e(PowerLawNoise::RandomWalkRate), rwfm, 1e-15, "RWFM");
        assert_rel(
            PowerLawNoise::FlickerRate.edf(len, 1),
            2.0 * 98.0 * 98.0 / (230.0 - 4.9),
            1e-15,
            "FFM m = 1",
        );
        // Positive and finite over the whole range of cluster sizes.
        for len in [4usize, 5, 100, 1_000_001] {
            for m in 1..=len / 2 {
                for p in PowerLawNoise::ALL {
                    let v = p.edf(len, m);
                    assert!(v.is_finite() && v > 0.0, "{p:?} N {len} m {m}: {v}");
                }
                if m > 64 && len > 1000 {
                    break;
                }
            }
        }
        for p in PowerLawNoise::ALL {
            assert_eq!(PowerLawNoise::from_alpha(p.alpha()), Some(p));
        }
    }

    #[test]
    fn interval_constructions() {
        let x = simulate_model(&[Process::WhiteNoise { sigma2: 1.0 }], 10_000, 7, 0);
        // Conservative: chi-square with N/n − 1 dof.
        let o = options(
            ClusterSizes::Octave,
            Normalisation::Correct,
            CiMethod::Conservative,
        );
        let av = allan_variance(&x, 1.0, &o).unwrap();
        for p in &av.points {
            let dof = 10_000.0 / p.cluster_samples as f64 - 1.0;
            assert_eq!(p.edf, Some(dof));
            assert_eq!(p.noise, None);
            let lo = (dof * p.avar / chi2_quantile(0.975, dof)).sqrt();
            let hi = (dof * p.avar / chi2_quantile(0.025, dof)).sqrt();
            assert_rel(p.adev_lo, lo, 1e-15, "lo");
            assert_rel(p.adev_hi, hi, 1e-15, "hi");
            assert!(p.adev_lo < p.adev && p.adev < p.adev_hi);
        }
        // avar's: adev(1 ∓ 2e).
        let av = allan_variance(&x, 1.0, &AllanOptions::avar_compat()).unwrap();
        for p in &av.points {
            assert_eq!((p.edf, p.noise), (None, None));
            assert_rel(
                p.adev_lo,
                p.adev * (1.0 - 2.0 * p.errors),
                1e-14,
                "compat lo",
            );
            assert_rel(
                p.adev_hi,
                p.adev * (1.0 + 2.0 * p.errors),
                1e-14,
                "compat hi",
            );
        }
    }

    // --------------------------------------------------------------------------------------
    // Noise-term reading and AVLR
    // --------------------------------------------------------------------------------------

    /// An AllanVariance whose AVAR is exactly `f(n)` at the octave sizes of `len` samples.
    fn exact_curve(len: usize, dt: f64, f: impl Fn(f64) -> f64) -> AllanVariance {
        let x = vec![0.0; len];
        let o = options(
            ClusterSizes::Octave,
            Normalisation::Correct,
            CiMethod::Conservative,
        );
        let mut av = allan_variance(&x, dt, &o).unwrap();
        for p in &mut av.points {
            p.avar = f(p.cluster_samples as f64);
            p.adev = p.avar.sqrt();
        }
        av
    }

    #[test]
    fn reading_exact_single_term_curves() {
        let dt = 0.01;
        let len = 1 << 20;
        let reading = |process: Process| {
            read_noise_terms(
                &exact_curve(len, dt, |n| process.implied_avar(n)),
                &ReadingOptions::default(),
            )
        };
        // WN: ADEV = N/√τ exactly, every point on the −½ line.
        let r = reading(Process::white_noise_from_density(2e-3, dt));
        let wn = r.white_noise.unwrap();
        assert_rel(wn.value, 2e-3, 1e-12, "N");
        assert_eq!(wn.n_points, 19);
        assert!(r.random_walk.is_none() && r.quantization.is_none() && r.rate_ramp.is_none());
        assert!(r.bias_instability.is_none(), "monotone curve: no flat part");
        // QN: ADEV = √3Q/τ.
        let r = reading(Process::quantization_from_coefficient(5e-5, dt));
        assert_rel(r.quantization.unwrap().value, 5e-5, 1e-12, "Q");
        assert!(r.white_noise.is_none());
        // DR: ADEV = Rτ/√2.
        let r = reading(Process::drift_from_slope(4e-6, dt));
        assert_rel(r.rate_ramp.unwrap().value, 4e-6, 1e-12, "R");
        // RW: ADEV² = K²τ/3 + K²dt²/(6τ), which is on the +½ line to < 1e-3 for n ≥ 8.
        let r = reading(Process::random_walk_from_coefficient(3e-5, dt));
        let rw = r.random_walk.unwrap();
        assert_rel(rw.value, 3e-5, 0.01, "K");
        assert!(rw.n_points >= 17);
        // A U-shaped WN + RW curve: the minimum is interior, B = min/0.6643.
        let model = [
            Process::white_noise_from_density(1e-3, dt),
            Process::random_walk_from_coefficient(1e-5, dt),
        ];
        let av = exact_curve(len, dt, |n| model.iter().map(|p| p.implied_avar(n)).sum());
        let r = read_noise_terms(&av, &ReadingOptions::default());
        let bi = r.bias_instability.unwrap();
        let (i_min, min) = av
            .points
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.adev.total_cmp(&b.1.adev))
            .map(|(i, p)| (i, p.adev))
            .unwrap();
        assert_eq!(bi.tau_s, av.points[i_min].tau_s);
        assert_rel(bi.value, min / BIAS_INSTABILITY_FACTOR, 1e-15, "B");
        assert_rel(
            BIAS_INSTABILITY_FACTOR,
            (2.0 * std::f64::consts::LN_2 / std::f64::consts::PI).sqrt(),
            1e-15,
            "0.664",
        );
    }

    /// WN + RW at 100 Hz, 2^22 samples (11.7 h): N = 1e-3 u·√s, K = 1e-4 u/√s, so the
    /// curves cross at τ = √3 N/K ≈ 17 s, with 9 octaves of −½ slope below and 7 of +½ above.
    fn wn_rw_series(seed: u64) -> (Vec<f64>, f64, f64) {
        let (n_true, k_true) = (1e-3, 1e-4);
        let model = [
            Process::white_noise_from_density(n_true, DT),
            Process::random_walk_from_coefficient(k_true, DT),
        ];
        (simulate_model(&model, 1 << 22, seed, 0), n_true, k_true)
    }

    #[test]
    fn reading_recovers_white_noise_and_random_walk() {
        let (x, n_true, k_true) = wn_rw_series(501);
        let av = allan_variance(&x, DT, &AllanOptions::default()).unwrap();
        let r = read_noise_terms(&av, &ReadingOptions::default());
        let wn = r.white_noise.unwrap();
        let rw = r.random_walk.unwrap();
        eprintln!("reading: {wn:?}\n         {rw:?}");
        // Over 40 seeds: N −½ region of ~9 precise points, relative error +0.6 % on average
        // (the RW share at its upper end biases it up), at most 0.9 %: tolerance 3 %.
        assert_rel(wn.value, n_true, 0.03, "N");
        // K: the +½ region is the last few octaves, EDF ≈ N/n down to ~4 and strongly
        // correlated along one RW path: SD 7 %, at most 24 % over 40 seeds: tolerance 30 %.
        assert_rel(rw.value, k_true, 0.30, "K");
        assert!(rw.tau_min_s > 17.0 && wn.tau_max_s < 17.0);
    }

    #[test]
    fn avlr_recovers_exact_coefficients() {
        let dt = 0.005;
        let (q, n, b, k, r) = (2e-6, 3e-4, 5e-5, 2e-6, 1e-8);
        let bi = (BIAS_INSTABILITY_FACTOR * b).powi(2);
        let procs = [
            Process::quantization_from_coefficient(q, dt),
            Process::white_noise_from_density(n, dt),
            Process::random_walk_from_coefficient(k, dt),
            Process::drift_from_slope(r, dt),
        ];
        let av = exact_curve(1 << 24, dt, |m| {
            bi + procs.iter().map(|p| p.implied_avar(m)).sum::<f64>()
        });
        let fit = fit_avlr(&av, &AvlrOptions::new(&NoiseTerm::ALL)).unwrap();
        for (term, want) in [
            (NoiseTerm::QN, q),
            (NoiseTerm::WN, n),
            (NoiseTerm::BI, b),
            (NoiseTerm::RW, k),
            (NoiseTerm::DR, r),
        ] {
            assert_rel(fit.value(term).unwrap(), want, 1e-6, term.code());
        }
        assert!(fit.rms_log_residual < 1e-9, "{}", fit.rms_log_residual);
        assert_rel(
            fit.avar_at(av.points[3].tau_s),
            av.points[3].avar,
            1e-9,
            "avar_at",
        );
        // A term that is absent comes out as 0 (the constraint is active), the others exact.
        let model = [procs[1], procs[2]];
        let av = exact_curve(1 << 20, dt, |m| {
            model.iter().map(|p| p.implied_avar(m)).sum()
        });
        let fit = fit_avlr(
            &av,
            &AvlrOptions {
                tau_ranges_s: vec![(0.0, 1e9)],
                weighting: AvlrWeighting::Uniform,
                ..AvlrOptions::new(&[NoiseTerm::WN, NoiseTerm::RW, NoiseTerm::DR])
            },
        )
        .unwrap();
        assert_rel(fit.value(NoiseTerm::WN).unwrap(), n, 1e-9, "WN");
        assert_rel(fit.value(NoiseTerm::RW).unwrap(), k, 1e-9, "RW");
        assert!(
            fit.value(NoiseTerm::DR).unwrap() < 1e-3 * r,
            "DR {:?}",
            fit.value(NoiseTerm::DR)
        );
        assert_eq!(fit.value(NoiseTerm::QN), None);
        let ps = fit.processes();
        assert_eq!(ps.len(), 3);
        assert_rel(
            ps[0].implied_avar(4.0),
            model[0].implied_avar(4.0),
            1e-9,
            "process WN",
        );
        // Errors.
        let bad = |terms: Vec<NoiseTerm>, ranges: Vec<(f64, f64)>| {
            fit_avlr(
                &av,
                &AvlrOptions {
                    tau_ranges_s: ranges,
                    ..AvlrOptions::new(&terms)
                },
            )
        };
        assert_eq!(bad(vec![], vec![]), Err(AllanError::InvalidTerms));
        assert_eq!(
            bad(vec![NoiseTerm::WN, NoiseTerm::WN], vec![]),
            Err(AllanError::InvalidTerms)
        );
        assert_eq!(
            bad(vec![NoiseTerm::WN], vec![(1e6, 1e7)]),
            Err(AllanError::NoPoints)
        );
    }

    #[test]
    fn avlr_recovers_white_noise_and_random_walk_from_simulation() {
        let (x, n_true, k_true) = wn_rw_series(501);
        let av = allan_variance(&x, DT, &AllanOptions::default()).unwrap();
        let fit = fit_avlr(&av, &AvlrOptions::new(&[NoiseTerm::WN, NoiseTerm::RW])).unwrap();
        eprintln!(
            "avlr: {:?}, rms log residual {:.4}",
            fit.terms, fit.rms_log_residual
        );
        // EDF-weighted log-space least squares over all 21 levels. Over 20 seeds: N SD 0.05 %,
        // at most 0.1 %; K SD 2.5 %, at most 4.5 % (unweighted: N 1.5 %, K 15 % SD).
        // Tolerances 0.5 % and 12 %.
        assert_rel(fit.value(NoiseTerm::WN).unwrap(), n_true, 0.005, "N");
        assert_rel(fit.value(NoiseTerm::RW).unwrap(), k_true, 0.12, "K");
    }

    #[test]
    fn adis_noise_terms_are_plausible() {
        let Some(imu1) = adis_imu1() else { return };
        // Gyro X in deg/s: ARW ≈ 0.036 deg/s at τ = 1.28 s on the −½ line, so N ≈ 0.04
        // deg/√s (≈ 2.4 deg/√h); the minimum ADEV ≈ 0.0052 deg/s at τ ≈ 1311 s.
        let av =
            allan_variance(adis_column(imu1, "Gyro.X"), 0.01, &AllanOptions::default()).unwrap();
        let r = read_noise_terms(&av, &ReadingOptions::default());
        eprintln!("ADIS gyro x reading: {r:?}");
        let wn = r.white_noise.unwrap();
        assert!((0.035..0.045).contains(&wn.value), "N {}", wn.value);
        let bi = r.bias_instability.unwrap();
        assert_rel(bi.adev_min, 0.005_213, 1e-3, "min ADEV");
        assert_eq!(bi.tau_s, 1310.72);
    }

    // --------------------------------------------------------------------------------------
    // Kalibr
    // --------------------------------------------------------------------------------------

    #[test]
    fn kalibr_yaml_layout_and_values() {
        let gyro = [
            AxisNoise {
                noise_density: 1.0e-4,
                random_walk: 2.0e-6,
            },
            AxisNoise {
                noise_density: 3.0e-4,
                random_walk: 1.0e-6,
            },
            AxisNoise {
                noise_density: 2.0e-4,
                random_walk: 3.0e-6,
            },
        ];
        let accel = [AxisNoise {
            noise_density: 1.5e-3,
            random_walk: 4.5e-5,
        }];
        let k = KalibrImu::from_axes(&gyro, &accel, AxisCombine::Max, "/imu0", 200.0).unwrap();
        assert_eq!(
            (k.gyroscope_noise_density, k.gyroscope_random_walk),
            (3.0e-4, 3.0e-6)
        );
        let m = KalibrImu::from_axes(&gyro, &accel, AxisCombine::Mean, "/imu0", 200.0).unwrap();
        assert_rel(m.gyroscope_noise_density, 2.0e-4, 1e-15, "mean");
        assert_rel(m.gyroscope_random_walk, 2.0e-6, 1e-15, "mean");
        let yaml = k.to_yaml();
        // Every key once, in Kalibr's order, each value parseable.
        let keys = [
            "accelerometer_noise_density",
            "accelerometer_random_walk",
            "gyroscope_noise_density",
            "gyroscope_random_walk",
            "rostopic",
            "update_rate",
        ];
        let mut values = Vec::new();
        for line in yaml
            .lines()
            .filter(|l| !l.is_empty() && !l.starts_with('#'))
        {
            let (key, rest) = line.split_once(':').unwrap();
            let value = rest.split('#').next().unwrap().trim();
            values.push((key.to_string(), value.to_string()));
        }
        assert_eq!(
            values.iter().map(|(k, _)| k.as_str()).collect::<Vec<_>>(),
            keys
        );
        assert_eq!(values[0].1, "1.500000e-03");
        assert_eq!(values[3].1, "3.000000e-06");
        assert_eq!(values[4].1, "/imu0");
        assert_eq!(values[5].1, "200.0");
        for (_, v) in &values[..4] {
            // PyYAML's float pattern wants a dot and a signed exponent.
            assert!(
                v.contains('.') && (v.contains("e-") || v.contains("e+")),
                "{v}"
            );
        }
        let parsed: f64 = values[2].1.parse().unwrap();
        assert_eq!(parsed, 3.0e-4);
        assert_eq!(yaml_float(12345.0), "1.234500e+04");
        assert_eq!(yaml_string("my topic"), "'my topic'");
        assert_eq!(
            KalibrImu::from_axes(&[], &accel, AxisCombine::Max, "/imu0", 200.0),
            Err(AllanError::NoAxes)
        );
    }

    #[test]
    fn kalibr_figures_from_a_simulated_reading() {
        let (x, n_true, k_true) = wn_rw_series(502);
        let av = allan_variance(&x, DT, &AllanOptions::default()).unwrap();
        let axis = read_noise_terms(&av, &ReadingOptions::default())
            .axis_noise()
            .unwrap();
        let k = KalibrImu::from_axes(&[axis], &[axis], AxisCombine::Max, "/imu0", 100.0).unwrap();
        // Tolerances of reading_recovers_white_noise_and_random_walk.
        assert_rel(k.gyroscope_noise_density, n_true, 0.03, "noise density");
        assert_rel(k.accelerometer_random_walk, k_true, 0.30, "random walk");
    }

    #[test]
    fn results_round_trip_through_the_cache_format() {
        fn round_trip<T: Serialize + serde::de::DeserializeOwned + PartialEq + std::fmt::Debug>(
            v: &T,
        ) {
            let mut bytes = Vec::new();
            ciborium::into_writer(v, &mut bytes).unwrap();
            let back: T = ciborium::from_reader(bytes.as_slice()).unwrap();
            assert_eq!(&back, v);
        }
        let x = simulate_model(&[Process::WhiteNoise { sigma2: 1.0 }], 256, 9, 0);
        let av = allan_variance(&x, 0.01, &AllanOptions::default()).unwrap();
        assert!(av.points.iter().all(|p| p.avar.is_finite() && p.avar > 0.0));
        round_trip(&av);
        round_trip(&read_noise_terms(&av, &ReadingOptions::default()));
        round_trip(&AllanOptions::avar_compat());
    }
}
