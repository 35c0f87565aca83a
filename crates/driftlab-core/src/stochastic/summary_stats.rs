//! Summary statistics of Monte-Carlo studies: per-group summaries, a paired comparison of two
//! variants on the same realisations (ratio of means with a bootstrap interval, the share of
//! realisations one wins), binomial rates with Wilson intervals, and the average normalised
//! estimation error squared (ANEES) with its χ² consistency band. Pure: slices in, plain
//! structs out; every random draw comes from a given seed.
//!
//! **Percentiles** are Hyndman & Fan's type 7 (the default of R's `quantile` and numpy's
//! `percentile`): for sorted x_0 ≤ … ≤ x_{n−1} and 0 ≤ p ≤ 1, h = (n − 1) p and
//! Q(p) = x_⌊h⌋ + (h − ⌊h⌋)(x_⌊h⌋+1 − x_⌊h⌋), linear between order statistics.
//!
//! **Paired ratio of means.** For paired samples (a_i, b_i), i = 1..n (variant A and B on
//! realisation i), R = ā/b̄. Its interval is a nonparametric bootstrap over realisations
//! (pairs resampled together, so the pairing's correlation is kept), B resamples drawn from
//! the ChaCha8 stream of `seed` ([`crate::sim::rng::stream`]), deterministic. Intervals:
//! [`BootstrapInterval::Bca`] (default; Efron's bias-corrected and accelerated percentile
//! interval, bias z₀ = Φ⁻¹(share of R* below R, ties counted half), acceleration a from the
//! jackknife, a = Σ(R̄₍.₎ − R₍i₎)³ / (6 [Σ(R̄₍.₎ − R₍i₎)²]^{3/2}), levels
//! Φ(z₀ + (z₀ + z_α)/(1 − a(z₀ + z_α))) of the bootstrap distribution) or
//! [`BootstrapInterval::Percentile`] (the α/2 and 1 − α/2 type-7 percentiles of R*). A ratio
//! of means is skewed at small n, which BCa corrects to second order; the tests measure both
//! intervals' coverage on a known ratio.
//!
//! **Win share**: (#{a_i < b_i} + ½ #{a_i = b_i})/n, with the Wilson score interval of a
//! binomial proportion (ties counted as half a success).
//!
//! **ANEES.** With ε_{i,k} = e_{i,k}ᵀ P_{i,k}⁻¹ e_{i,k} the NEES of realisation i at epoch k
//! (e the error of a dof-dimensional state, P the filter's covariance),
//! ANEES_k = (1/N) Σ_i ε_{i,k}; for a consistent filter N·ANEES_k ~ χ²_{N·dof}, so the
//! two-sided 1 − α band is [χ²_{N·dof}(α/2), χ²_{N·dof}(1 − α/2)]/N (Bar-Shalom, Li &
//! Kirubarajan, *Estimation with Applications to Tracking and Navigation*, §5.4). The
//! overall ANEES, the mean of ANEES_k over the K epochs, has the same mean and, because
//! the epochs of one run are correlated, a variance between the band's / K (independent
//! epochs) and the band's (fully correlated ones): the N·dof band is the conservative test
//! for it, and is what [`anees`] reports. Above the band the filter is optimistic (its P
//! understates the errors), below it pessimistic.

use nalgebra::{DMatrix, DVector};
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::sim::rng;
use crate::stochastic::distributions::{chi2_quantile, normal_cdf, normal_quantile};

/// Why a statistic could not be computed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum StatsError {
    /// No values.
    #[error("no values")]
    Empty,
    /// A value is NaN or infinite.
    #[error("value {index} is not finite ({value})")]
    NonFinite { index: usize, value: f64 },
    /// Paired samples of different lengths.
    #[error("paired samples differ in length: {a} and {b}")]
    Unpaired { a: usize, b: usize },
    /// The mean of the denominator variant is zero.
    #[error("the mean of the second variant is zero: no ratio")]
    ZeroDenominator,
    /// A confidence level outside (0, 1), fewer than 2 resamples, or dof = 0.
    #[error("invalid option: {0}")]
    Option(String),
    /// The NEES rows have different numbers of epochs.
    #[error("realisation {index} has {got} epochs, the first has {expected}")]
    Ragged {
        index: usize,
        expected: usize,
        got: usize,
    },
}

fn check_finite(values: &[f64]) -> Result<(), StatsError> {
    if values.is_empty() {
        return Err(StatsError::Empty);
    }
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(StatsError::NonFinite {
            index,
            value: values[index],
        }),
        None => Ok(()),
    }
}

fn check_confidence(confidence: f64) -> Result<(), StatsError> {
    if confidence > 0.0 && confidence < 1.0 {
        Ok(())
    } else {
        Err(StatsError::Option(format!(
            "confidence {confidence} must lie in (0, 1)"
        )))
    }
}

/// The type-7 percentile Q(p) of `sorted` (ascending, non-empty), 0 ≤ p ≤ 1 (clamped).
pub fn percentile_sorted(sorted: &[f64], p: f64) -> f64 {
    let n = sorted.len();
    assert!(n > 0, "percentile of no values");
    let h = (n - 1) as f64 * p.clamp(0.0, 1.0);
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(n - 1);
    sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
}

/// Summary of one group of values (e.g. one outage's maximum horizontal error of one variant
/// over the realisations) [unit of the values].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub count: usize,
    pub mean: f64,
    /// The type-7 50th, 5th and 95th percentiles.
    pub median: f64,
    pub p05: f64,
    pub p95: f64,
    /// √(mean of the squares).
    pub rms: f64,
    pub min: f64,
    pub max: f64,
}

/// The [`Summary`] of `values`.
///
/// # Errors
/// [`StatsError::Empty`], [`StatsError::NonFinite`].
pub fn summarize(values: &[f64]) -> Result<Summary, StatsError> {
    check_finite(values)?;
    let n = values.len() as f64;
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    Ok(Summary {
        count: values.len(),
        mean: values.iter().sum::<f64>() / n,
        median: percentile_sorted(&sorted, 0.5),
        p05: percentile_sorted(&sorted, 0.05),
        p95: percentile_sorted(&sorted, 0.95),
        rms: (values.iter().map(|v| v * v).sum::<f64>() / n).sqrt(),
        min: sorted[0],
        max: sorted[sorted.len() - 1],
    })
}

/// A binomial proportion with its Wilson score interval.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Proportion {
    /// Successes (may be a half-integer when ties count half).
    pub successes: f64,
    pub trials: usize,
    pub share: f64,
    pub ci_low: f64,
    pub ci_high: f64,
    pub confidence: f64,
}

/// The Wilson score interval of `successes` out of `trials` at `confidence` (e.g. 0.95):
/// (p̂ + z²/2n ± z √(p̂(1 − p̂)/n + z²/4n²)) / (1 + z²/n), z = Φ⁻¹(1 − α/2). Unlike the Wald
/// interval it stays inside [0, 1] and keeps its coverage near 0 and 1 (e.g. 0/20 gives
/// [0, 0.161]).
///
/// # Errors
/// [`StatsError::Empty`] for no trials, [`StatsError::Option`] for a confidence outside (0, 1)
/// or successes outside [0, trials].
pub fn wilson_interval(
    successes: f64,
    trials: usize,
    confidence: f64,
) -> Result<Proportion, StatsError> {
    check_confidence(confidence)?;
    if trials == 0 {
        return Err(StatsError::Empty);
    }
    let n = trials as f64;
    if !(0.0..=n).contains(&successes) {
        return Err(StatsError::Option(format!(
            "{successes} successes out of {trials} trials"
        )));
    }
    let z = normal_quantile(0.5 + confidence / 2.0);
    let p = successes / n;
    let d = 1.0 + z * z / n;
    let centre = (p + z * z / (2.0 * n)) / d;
    let half = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt() / d;
    Ok(Proportion {
        successes,
        trials,
        share: p,
        ci_low: (centre - half).max(0.0),
        ci_high: (centre + half).min(1.0),
        confidence,
    })
}

/// Which bootstrap interval.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum BootstrapInterval {
    Percentile,
    Bca,
}

/// Settings of the paired bootstrap.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BootstrapOptions {
    /// Number of resamples B.
    pub resamples: usize,
    /// Confidence level 1 − α of the interval.
    pub confidence: f64,
    pub seed: u64,
    pub interval: BootstrapInterval,
}

impl Default for BootstrapOptions {
    /// 4000 resamples, 95 %, seed 0, BCa.
    fn default() -> Self {
        BootstrapOptions {
            resamples: 4000,
            confidence: 0.95,
            seed: 0,
            interval: BootstrapInterval::Bca,
        }
    }
}

/// Variant A against variant B on the same realisations.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PairedComparison {
    pub realisations: usize,
    pub mean_a: f64,
    pub mean_b: f64,
    /// ā/b̄ and its bootstrap interval.
    pub ratio_of_means: f64,
    pub ratio_ci_low: f64,
    pub ratio_ci_high: f64,
    /// Share of realisations with a_i < b_i (ties half), with its Wilson interval.
    pub a_below_b: Proportion,
    pub options: BootstrapOptions,
}

/// Compares paired samples `a` and `b` (e.g. the maximum horizontal error of the extended
/// and the standard filter on each realisation); see the module documentation.
///
/// # Errors
/// [`StatsError::Unpaired`], [`StatsError::Empty`], [`StatsError::NonFinite`],
/// [`StatsError::ZeroDenominator`], [`StatsError::Option`] (fewer than 2 resamples, a
/// confidence outside (0, 1)).
pub fn paired_ratio_of_means(
    a: &[f64],
    b: &[f64],
    options: &BootstrapOptions,
) -> Result<PairedComparison, StatsError> {
    if a.len() != b.len() {
        return Err(StatsError::Unpaired {
            a: a.len(),
            b: b.len(),
        });
    }
    check_finite(a)?;
    check_finite(b)?;
    check_confidence(options.confidence)?;
    if options.resamples < 2 {
        return Err(StatsError::Option(format!(
            "{} bootstrap resamples (at least 2)",
            options.resamples
        )));
    }
    let n = a.len();
    let (sum_a, sum_b): (f64, f64) = (a.iter().sum(), b.iter().sum());
    if sum_b == 0.0 {
        return Err(StatsError::ZeroDenominator);
    }
    let ratio = sum_a / sum_b;
    let mut rng = rng::stream(options.seed, 0);
    let mut boot: Vec<f64> = (0..options.resamples)
        .map(|_| {
            let (mut sa, mut sb) = (0.0, 0.0);
            for _ in 0..n {
                let i = rng.random_range(0..n);
                sa += a[i];
                sb += b[i];
            }
            sa / sb
        })
        .collect();
    boot.sort_by(f64::total_cmp);
    let alpha = 1.0 - options.confidence;
    let (lo_level, hi_level) = match options.interval {
        BootstrapInterval::Percentile => (alpha / 2.0, 1.0 - alpha / 2.0),
        BootstrapInterval::Bca => {
            let below = boot.iter().filter(|&&r| r < ratio).count() as f64;
            let ties = boot.iter().filter(|&&r| r == ratio).count() as f64;
            let share = ((below + 0.5 * ties) / boot.len() as f64)
                .clamp(0.5 / boot.len() as f64, 1.0 - 0.5 / boot.len() as f64);
            let z0 = normal_quantile(share);
            // Jackknife (leave-one-out) ratios for the acceleration.
            let jack: Vec<f64> = (0..n).map(|i| (sum_a - a[i]) / (sum_b - b[i])).collect();
            let mean_jack = jack.iter().sum::<f64>() / n as f64;
            let (s2, s3) = jack.iter().fold((0.0, 0.0), |(s2, s3), r| {
                let d = mean_jack - r;
                (s2 + d * d, s3 + d * d * d)
            });
            let accel = if s2 > 0.0 && s2.is_finite() && s3.is_finite() {
                s3 / (6.0 * s2.powf(1.5))
            } else {
                0.0
            };
            let level = |z: f64| {
                let w = z0 + z;
                normal_cdf(z0 + w / (1.0 - accel * w))
            };
            (
                level(normal_quantile(alpha / 2.0)),
                level(normal_quantile(1.0 - alpha / 2.0)),
            )
        }
    };
    let wins: f64 = a
        .iter()
        .zip(b)
        .map(|(x, y)| {
            if x < y {
                1.0
            } else if x == y {
                0.5
            } else {
                0.0
            }
        })
        .sum();
    Ok(PairedComparison {
        realisations: n,
        mean_a: sum_a / n as f64,
        mean_b: sum_b / n as f64,
        ratio_of_means: ratio,
        ratio_ci_low: percentile_sorted(&boot, lo_level),
        ratio_ci_high: percentile_sorted(&boot, hi_level),
        a_below_b: wilson_interval(wins, n, options.confidence)?,
        options: *options,
    })
}

/// The NEES eᵀ P⁻¹ e of an error `e` with covariance `p` [-]; `None` when P is not positive
/// definite (Cholesky fails) or the sizes differ.
pub fn nees(error: &DVector<f64>, covariance: &DMatrix<f64>) -> Option<f64> {
    if covariance.nrows() != error.len() || covariance.ncols() != error.len() {
        return None;
    }
    let chol = covariance.clone().cholesky()?;
    Some(error.dot(&chol.solve(error)))
}

/// Whether a filter's ANEES lies in its band.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Consistency {
    Consistent,
    /// Above the band: the errors exceed what P claims.
    Optimistic,
    /// Below the band: P is larger than the errors.
    Pessimistic,
}

/// The two-sided band of the ANEES of `realisations` runs of a `dof`-dimensional error at
/// `confidence`: [χ²_{N·dof}((1 − c)/2), χ²_{N·dof}((1 + c)/2)]/N.
///
/// # Errors
/// [`StatsError::Option`] for N = 0, dof = 0 or a confidence outside (0, 1).
pub fn anees_band(
    realisations: usize,
    dof: usize,
    confidence: f64,
) -> Result<(f64, f64), StatsError> {
    check_confidence(confidence)?;
    if realisations == 0 || dof == 0 {
        return Err(StatsError::Option(format!(
            "ANEES of {realisations} realisations of {dof} dimensions"
        )));
    }
    let k = (realisations * dof) as f64;
    let n = realisations as f64;
    Ok((
        chi2_quantile((1.0 - confidence) / 2.0, k) / n,
        chi2_quantile((1.0 + confidence) / 2.0, k) / n,
    ))
}

/// ANEES of a set of realisations.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Anees {
    pub realisations: usize,
    pub epochs: usize,
    pub dof: usize,
    /// ANEES_k per epoch.
    pub per_epoch: Vec<f64>,
    /// Mean of `per_epoch`.
    pub overall: f64,
    /// The N·dof band ([`anees_band`]) and where `overall` lies.
    pub band: (f64, f64),
    pub consistency: Consistency,
    /// Share of epochs whose ANEES_k lies inside the band (≈ the confidence if consistent).
    pub epochs_inside: f64,
}

/// ANEES from `nees[i][k]`, the NEES of realisation i at epoch k (the same epochs in every
/// realisation, e.g. the IMU epochs inside one outage), of a `dof`-dimensional error.
///
/// # Errors
/// [`StatsError::Empty`], [`StatsError::Ragged`], [`StatsError::NonFinite`] and those of
/// [`anees_band`].
pub fn anees(nees: &[Vec<f64>], dof: usize, confidence: f64) -> Result<Anees, StatsError> {
    let first = nees.first().ok_or(StatsError::Empty)?;
    let epochs = first.len();
    for (index, row) in nees.iter().enumerate() {
        if row.len() != epochs {
            return Err(StatsError::Ragged {
                index,
                expected: epochs,
                got: row.len(),
            });
        }
        check_finite(row)?;
    }
    let band = anees_band(nees.len(), dof, confidence)?;
    let n = nees.len() as f64;
    let per_epoch: Vec<f64> = (0..epochs)
        .map(|k| nees.iter().map(|row| row[k]).sum::<f64>() / n)
        .collect();
    let overall = per_epoch.iter().sum::<f64>() / epochs as f64;
    let consistency = if overall > band.1 {
        Consistency::Optimistic
    } else if overall < band.0 {
        Consistency::Pessimistic
    } else {
        Consistency::Consistent
    };
    let inside = per_epoch
        .iter()
        .filter(|&&e| e >= band.0 && e <= band.1)
        .count();
    Ok(Anees {
        realisations: nees.len(),
        epochs,
        dof,
        overall,
        band,
        consistency,
        epochs_inside: inside as f64 / epochs as f64,
        per_epoch,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_distr::{Distribution, Gamma, StandardNormal};

    #[test]
    fn type_7_percentiles_and_summary() {
        // R: quantile(1:10, c(.05, .5, .95)) = 1.45, 5.5, 9.55.
        let x: Vec<f64> = (1..=10).rev().map(f64::from).collect();
        let s = summarize(&x).unwrap();
        assert!((s.p05 - 1.45).abs() < 1e-12);
        assert!((s.median - 5.5).abs() < 1e-12);
        assert!((s.p95 - 9.55).abs() < 1e-12);
        assert_eq!((s.count, s.min, s.max), (10, 1.0, 10.0));
        assert!((s.mean - 5.5).abs() < 1e-12);
        // √(Σ k²/10) = √(385/10).
        assert!((s.rms - 38.5f64.sqrt()).abs() < 1e-12);
        assert_eq!(summarize(&[]), Err(StatsError::Empty));
        assert!(matches!(
            summarize(&[1.0, f64::NAN]),
            Err(StatsError::NonFinite { index: 1, .. })
        ));
        assert_eq!(summarize(&[3.0]).unwrap().p95, 3.0);
    }

    #[test]
    fn wilson_intervals_match_hand_values() {
        // (p̂ + z²/2n ± z√(p̂q̂/n + z²/4n²))/(1 + z²/n), computed by hand.
        let p = wilson_interval(35.0, 40, 0.95).unwrap();
        assert!((p.ci_low - 0.738_878_8).abs() < 1e-6, "{p:?}");
        assert!((p.ci_high - 0.945_405_0).abs() < 1e-6, "{p:?}");
        let zero = wilson_interval(0.0, 20, 0.95).unwrap();
        assert!(zero.ci_low.abs() < 1e-15);
        assert!((zero.ci_high - 0.161_125_2).abs() < 1e-6);
        let all = wilson_interval(20.0, 20, 0.95).unwrap();
        assert!((all.ci_low - 0.838_874_8).abs() < 1e-6 && all.ci_high == 1.0);
        assert!(wilson_interval(21.0, 20, 0.95).is_err());
        assert!(wilson_interval(1.0, 20, 1.0).is_err());
    }

    #[test]
    fn anees_band_matches_tabulated_chi_square_quantiles() {
        // χ²_100(0.025) = 74.222, χ²_100(0.975) = 129.561; χ²_10: 3.247, 20.483 (tables).
        let (lo, hi) = anees_band(50, 2, 0.95).unwrap();
        assert!((lo * 50.0 - 74.222).abs() < 1e-3, "{lo}");
        assert!((hi * 50.0 - 129.561).abs() < 1e-3, "{hi}");
        let (lo, hi) = anees_band(10, 1, 0.95).unwrap();
        assert!((lo * 10.0 - 3.247).abs() < 1e-3 && (hi * 10.0 - 20.483).abs() < 1e-3);
        assert!(anees_band(0, 3, 0.95).is_err());
    }

    /// NEES of `n` realisations × `epochs` epochs of a 3-D Gaussian error with covariance
    /// P = L Lᵀ, the filter claiming `claimed_scale`·P.
    fn simulated_nees(seed: u64, n: usize, epochs: usize, claimed_scale: f64) -> Vec<Vec<f64>> {
        let l = DMatrix::from_row_slice(3, 3, &[2.0, 0.0, 0.0, 0.5, 1.0, 0.0, -0.3, 0.2, 0.1]);
        let p = &l * l.transpose();
        let mut rng = rng::stream(seed, 1);
        (0..n)
            .map(|_| {
                (0..epochs)
                    .map(|_| {
                        let z = DVector::from_iterator(
                            3,
                            (0..3).map(|_| StandardNormal.sample(&mut rng)),
                        );
                        nees(&(&l * z), &(&p * claimed_scale)).unwrap()
                    })
                    .collect()
            })
            .collect()
    }

    #[test]
    fn anees_of_a_consistent_filter_lies_in_its_band_at_the_nominal_rate() {
        // One epoch per run: N·ANEES ~ χ²_{3N} exactly, so the band covers 95 %.
        let seeds = 400;
        let inside = (0..seeds)
            .filter(|&s| {
                let a = anees(&simulated_nees(s, 30, 1, 1.0), 3, 0.95).unwrap();
                a.consistency == Consistency::Consistent
            })
            .count();
        let rate = wilson_interval(inside as f64, seeds as usize, 0.95).unwrap();
        eprintln!("ANEES band coverage: {inside}/{seeds}, {rate:?}");
        assert!(rate.ci_low < 0.95 && rate.ci_high > 0.95, "{rate:?}");
        // A filter claiming half the covariance is optimistic, twice pessimistic.
        let opt = anees(&simulated_nees(1, 30, 20, 0.5), 3, 0.95).unwrap();
        assert_eq!(opt.consistency, Consistency::Optimistic);
        assert!((opt.overall - 6.0).abs() < 0.5, "{}", opt.overall);
        let pes = anees(&simulated_nees(1, 30, 20, 2.0), 3, 0.95).unwrap();
        assert_eq!(pes.consistency, Consistency::Pessimistic);
        assert!(matches!(
            anees(&[vec![1.0, 2.0], vec![1.0]], 3, 0.95),
            Err(StatsError::Ragged { index: 1, .. })
        ));
    }

    #[test]
    fn nees_of_a_known_error() {
        let p = DMatrix::from_row_slice(2, 2, &[4.0, 1.0, 1.0, 2.0]);
        let e = DVector::from_row_slice(&[1.0, -1.0]);
        // P⁻¹ = [2, −1; −1, 4]/7: eᵀP⁻¹e = (2 + 2 + 4)/7.
        assert!((nees(&e, &p).unwrap() - 8.0 / 7.0).abs() < 1e-12);
        assert_eq!(nees(&e, &DMatrix::zeros(2, 2)), None);
        assert_eq!(nees(&e, &DMatrix::identity(3, 3)), None);
    }

    /// Paired samples with a known ratio of means r, shaped like per-outage maximum errors
    /// (positive, coefficient of variation 0.5): b_i ~ Gamma(4, mean 3), a_i = r b_i u_i with
    /// u_i ~ Gamma(4, mean 1) independent, so E a / E b = r and the pairs are correlated.
    fn paired_sample(seed: u64, n: usize, r: f64) -> (Vec<f64>, Vec<f64>) {
        let mut rng = rng::stream(seed, 7);
        let gb = Gamma::new(4.0, 0.75).unwrap();
        let gu = Gamma::new(4.0, 0.25).unwrap();
        let b: Vec<f64> = (0..n).map(|_| gb.sample(&mut rng)).collect();
        let a = b.iter().map(|x| r * x * gu.sample(&mut rng)).collect();
        (a, b)
    }

    #[test]
    fn bootstrap_ratio_interval_covers_at_the_nominal_rate() {
        // 400 data sets of n = 50 pairs, true ratio 0.6, 2000 resamples each.
        let (seeds, n, r) = (400u64, 50, 0.6);
        for interval in [BootstrapInterval::Bca, BootstrapInterval::Percentile] {
            let mut covered = 0;
            for s in 0..seeds {
                let (a, b) = paired_sample(s, n, r);
                let c = paired_ratio_of_means(
                    &a,
                    &b,
                    &BootstrapOptions {
                        resamples: 2000,
                        seed: 1000 + s,
                        interval,
                        ..BootstrapOptions::default()
                    },
                )
                .unwrap();
                assert!(c.ratio_ci_low < c.ratio_of_means && c.ratio_of_means < c.ratio_ci_high);
                covered += usize::from(c.ratio_ci_low <= r && r <= c.ratio_ci_high);
            }
            let rate = wilson_interval(covered as f64, seeds as usize, 0.95).unwrap();
            eprintln!(
                "{interval:?} interval of the ratio of means: coverage {covered}/{seeds}, 95 % interval [{:.3}, {:.3}]",
                rate.ci_low, rate.ci_high
            );
            // The nominal 0.95 lies inside the coverage's 95 % interval.
            assert!(
                rate.ci_low < 0.95 && rate.ci_high > 0.95,
                "{interval:?}: {rate:?}"
            );
        }
    }

    #[test]
    fn paired_comparison_is_seeded_and_counts_wins() {
        let (a, b) = paired_sample(3, 40, 0.6);
        let o = BootstrapOptions::default();
        let one = paired_ratio_of_means(&a, &b, &o).unwrap();
        assert_eq!(one, paired_ratio_of_means(&a, &b, &o).unwrap());
        let other = paired_ratio_of_means(&a, &b, &BootstrapOptions { seed: 1, ..o }).unwrap();
        assert_ne!(one.ratio_ci_low, other.ratio_ci_low);
        assert_eq!(one.ratio_of_means, other.ratio_of_means);
        let expected = a.iter().zip(&b).filter(|(x, y)| x < y).count() as f64 / 40.0;
        assert_eq!(one.a_below_b.share, expected);
        // Ties count half; errors.
        let t = paired_ratio_of_means(&[1.0, 2.0], &[1.0, 3.0], &o).unwrap();
        assert_eq!(t.a_below_b.share, 0.75);
        assert_eq!(t.ratio_of_means, 0.75);
        assert!(matches!(
            paired_ratio_of_means(&[1.0], &[1.0, 2.0], &o),
            Err(StatsError::Unpaired { .. })
        ));
        assert_eq!(
            paired_ratio_of_means(&[1.0], &[0.0], &o),
            Err(StatsError::ZeroDenominator)
        );
    }
}
