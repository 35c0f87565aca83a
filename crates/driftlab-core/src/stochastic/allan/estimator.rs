//! The maximal-overlap Allan variance from prefix sums, its cluster-size grids and its
//! confidence intervals (EDF with identified noise types, conservative, avar's).

use serde::{Deserialize, Serialize};

use super::AllanError;
use crate::stochastic::distributions::chi2_quantile;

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
pub(super) fn cluster_sizes(
    spec: &ClusterSizes,
    n_samples: usize,
) -> Result<Vec<usize>, AllanError> {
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
/// vectorises; with AVX2 where the CPU has it (the same operations in the same order, so the
/// same result bit for bit, about twice as fast).
pub(super) fn sum_of_squared_differences(sums: &[f64], n: usize, terms: usize) -> f64 {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2 (checked on the line above).
        return unsafe { squared_differences_avx2(sums, n, terms) };
    }
    squared_differences(sums, n, terms)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn squared_differences_avx2(sums: &[f64], n: usize, terms: usize) -> f64 {
    squared_differences(sums, n, terms)
}

#[inline(always)]
fn squared_differences(sums: &[f64], n: usize, terms: usize) -> f64 {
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
pub(super) fn local_log_slopes(x: &[f64], y: &[f64]) -> Vec<f64> {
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
