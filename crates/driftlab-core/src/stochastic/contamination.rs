//! Robust-vs-classical contamination test: compares the classical and the robust Haar
//! wavelet variance of one series level by level (see [`crate::stochastic::wavelet`]).
//!
//! The reference packages have no formal test: `wv::robust_eda` / `compare_wvar` overlay the
//! two estimates with their confidence intervals and the user judges the difference by eye
//! (`../shared/notes/gmwm-wv-av.md` §2). This module makes that judgement explicit.
//!
//! **Decision rule.** The series is declared *contaminated* when, at one or more levels, the
//! robust 1 − α interval lies entirely below the classical one (robust upper bound <
//! classical lower bound) *and* the robust estimate is more than a relative `tolerance`
//! (default [`DEFAULT_TOLERANCE`] = 5 %) below the classical one; it is *clean* otherwise.
//! The tolerance keeps differences that are significant but immaterial for modelling from
//! counting: on 10⁶ quantised samples the level-1 intervals are only ±0.4 % wide, and a
//! quantised Gaussian series (ADIS16405 gyros) can show a robust/classical ratio of 0.99
//! with disjoint intervals; outliers (MTi-G: 0.61) are far beyond it. The rule is one-sided because outliers
//! and heavy tails inflate the classical estimate relative to the robust one. A robust
//! interval entirely *above* the classical one means light-tailed or discrete coefficients
//! (typically strong quantisation at the first levels, e.g. the ADIS16405 gyro Z at levels
//! 1–2), not contamination; such levels are listed separately and do not make the series
//! contaminated.
//!
//! Only levels with at least 2^j coefficients are tested (η_j = M_j/2^j ≥ 1 unclamped):
//! this excludes just the top level J = ⌊log₂ N⌋ of [`LevelConvention::Estimation`], whose
//! handful of coefficients supports no comparison (with [`Tuning::Simts`] and a single
//! coefficient the packages' robust estimate is even 0). Such levels are still reported.
//!
//! Why disjoint intervals: on Gaussian data the two estimates differ by sampling noise only.
//! The robust estimate's standard error is that of the classical one times √(1/eff), their
//! difference has a standard error of about √(1/eff − 1) classical standard errors, and
//! disjoint 95 % intervals need a difference of ≈ 1.96(1 + √(1/eff)) classical standard
//! errors, i.e. ≈ 5.5 standard errors of the difference at eff = 0.6. So clean Gaussian data
//! is essentially never flagged at any level, while outliers, which inflate the classical WV
//! at the small scales, are (XSens MTi-G `cont.imu1`: robust/classical = 0.61 at level 1 with
//! disjoint intervals; the ADIS16405 gyro X stays within 0.99–1.01 over levels 1–11). Top
//! levels with few coefficients have wide intervals and cannot trigger the rule by chance.
//!
//! **Isolated spikes.** The interval rule averages over the whole series: one corrupted sample
//! of k·σ in N samples of white noise raises the level-1 classical WV by only about k²/N (a
//! 50σ spike in an hour at 100 Hz: 0.7 %), far inside the tolerance. The [`spike_scan`]
//! therefore looks at the samples themselves: the residual of each sample against the mean of
//! its two neighbours, d_t = x_t − (x_{t−1} + x_{t+1})/2 (the difference of the two level-1
//! Haar coefficients that contain x_t), over a robust scale of all d_t (1.4826 × their median
//! absolute value). On a Gaussian series d_t/σ̂ is standard normal, so a sample beyond the
//! Bonferroni bound Φ⁻¹(1 − α_s/(2(N − 2))) with α_s = [`DEFAULT_SPIKE_ALPHA`] occurs by chance
//! in at most 0.1 % of clean series, whatever their correlation. A spike of k·σ on white noise
//! has d/σ̂ ≈ k/√1.5, so it is found with certainty above about 1.22 × the bound (7.3σ for an
//! hour at 100 Hz) — the detection curve is in the README. A series with such a sample is
//! contaminated whatever the intervals say, and its largest residuals are reported with their
//! index and time.
//!
//! The rule tests non-Gaussianity of the coefficients in the direction outliers produce, not
//! outliers as such: the ADIS16405 imu1 accelerometers are flagged too (robust/classical
//! 0.93–0.97 at levels 1–3, where the 3.33 mg quantisation makes the coefficients discrete,
//! and 0.5–0.7 at levels 10–13), while its three gyros are clean.

use serde::{Deserialize, Serialize};

use crate::stochastic::distributions::normal_quantile;
#[cfg(doc)]
use crate::stochastic::wavelet::LevelConvention;
use crate::stochastic::wavelet::{Tuning, WaveletVariance, WvKind, classical_and_robust_wv};

/// The comparison at one level. Variances in the squared unit of the series.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ContaminationRow {
    /// Level j.
    pub level: u32,
    /// Scale τ_j = 2^j [samples].
    pub scale: f64,
    /// Classical WV and its interval [u²].
    pub classical: f64,
    pub classical_low: f64,
    pub classical_high: f64,
    /// Robust WV and its interval [u²].
    pub robust: f64,
    pub robust_low: f64,
    pub robust_high: f64,
    /// robust / classical [-].
    pub ratio: f64,
    /// Whether the two intervals share at least one point.
    pub overlap: bool,
    /// Whether the robust interval lies entirely below the classical one and the ratio is
    /// below 1 − tolerance (the contamination signature).
    pub robust_below: bool,
    /// Whether the level takes part in the decision (at least 2^j coefficients).
    pub tested: bool,
}

/// Default relative difference below which disjoint intervals do not count (5 %).
pub const DEFAULT_TOLERANCE: f64 = 0.05;

/// Probability that the spike scan flags a clean Gaussian series (family-wise over its
/// samples): 0.1 %.
pub const DEFAULT_SPIKE_ALPHA: f64 = 1e-3;

/// How many of the largest robust residuals a [`SpikeScan`] lists.
pub const SPIKES_LISTED: usize = 5;

/// One sample singled out by its neighbours.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Spike {
    /// 0-based index of the sample in the series.
    pub sample: usize,
    /// Time of the sample after the first one, `sample · dt` [s].
    pub time_s: f64,
    /// Its robust residual d_t/σ̂ [-] (signed: a positive spike is positive).
    pub z: f64,
}

impl std::fmt::Display for Spike {
    /// `sample 777 (t = 7.770 s, +40.8σ)`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "sample {} (t = {:.3} s, {:+.1}σ)",
            self.sample, self.time_s, self.z
        )
    }
}

/// The [`spike_scan`] of one series.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SpikeScan {
    /// Family-wise false-alarm probability on a clean Gaussian series [-].
    pub alpha: f64,
    /// The Bonferroni bound on |d_t|/σ̂ [-].
    pub threshold: f64,
    /// Robust scale σ̂ of the neighbour residuals d_t [unit of the series].
    pub scale: f64,
    /// Samples beyond the threshold.
    pub exceedances: usize,
    /// The largest residuals (at most [`SPIKES_LISTED`]), largest |z| first, beyond the
    /// threshold or not.
    pub largest: Vec<Spike>,
}

impl SpikeScan {
    /// Whether any sample lies beyond the threshold.
    pub fn found(&self) -> bool {
        self.exceedances > 0
    }

    /// The listed spikes beyond the threshold.
    pub fn beyond(&self) -> impl Iterator<Item = &Spike> {
        self.largest.iter().filter(|s| s.z.abs() > self.threshold)
    }
}

/// Residual of every interior sample against the mean of its two neighbours over their robust
/// scale (see the module documentation): one pass for the residuals, one selection for their
/// median absolute value, one pass for the count and the largest. `None` for fewer than 3
/// samples. A series whose residuals are mostly exactly 0 (coarse quantisation of a quiet
/// sensor) falls back to their standard deviation as the scale.
pub fn spike_scan(x: &[f64], dt: f64, alpha: f64) -> Option<SpikeScan> {
    let n = x.len();
    if n < 3 {
        return None;
    }
    let d: Vec<f64> = x.windows(3).map(|w| w[1] - 0.5 * (w[0] + w[2])).collect();
    let mut abs: Vec<f64> = d.iter().map(|v| v.abs()).collect();
    let mid = abs.len() / 2;
    let (_, &mut median, _) = abs.select_nth_unstable_by(mid, f64::total_cmp);
    let scale = if median > 0.0 {
        1.482_602_218_505_602 * median
    } else {
        let m = d.len() as f64;
        let mean = d.iter().sum::<f64>() / m;
        (d.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / m).sqrt()
    };
    let threshold = -normal_quantile(alpha / (2.0 * d.len() as f64));
    let z = |k: usize| if scale > 0.0 { d[k] / scale } else { 0.0 };
    let exceedances = (0..d.len()).filter(|&k| z(k).abs() > threshold).count();
    let mut order: Vec<usize> = (0..d.len()).collect();
    let listed = SPIKES_LISTED.min(order.len());
    order.select_nth_unstable_by(listed - 1, |&a, &b| z(b).abs().total_cmp(&z(a).abs()));
    order.truncate(listed);
    order.sort_by(|&a, &b| z(b).abs().total_cmp(&z(a).abs()).then(a.cmp(&b)));
    let largest = order
        .into_iter()
        .map(|k| Spike {
            sample: k + 1,
            time_s: (k + 1) as f64 * dt,
            z: z(k),
        })
        .collect();
    Some(SpikeScan {
        alpha,
        threshold,
        scale,
        exceedances,
        largest,
    })
}

/// Outcome of the contamination test of one series.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ContaminationVerdict {
    /// True when the robust interval lies below the classical one at one or more tested
    /// levels (the module's rule).
    pub contaminated: bool,
    /// The tested levels where the robust interval lies below the classical one, ascending.
    pub contaminated_levels: Vec<u32>,
    /// The tested levels where the robust interval lies above the classical one (light-tailed
    /// or discrete coefficients, e.g. quantisation), ascending. Informative only.
    pub light_tailed_levels: Vec<u32>,
    /// Nominal efficiency, tuning mode and tuning constant of the robust estimator.
    pub eff: f64,
    pub tuning: Tuning,
    pub tuning_constant: f64,
    /// 1 − confidence level of the intervals compared.
    pub alpha: f64,
    /// Relative difference below which disjoint intervals do not count [-].
    pub tolerance: f64,
    /// One row per level, level 1 first.
    pub rows: Vec<ContaminationRow>,
    /// The scan for isolated spikes, when the series itself was at hand.
    #[serde(default)]
    pub spikes: Option<SpikeScan>,
}

impl ContaminationVerdict {
    /// The verdict with the spike scan of the same series added: a series with a spike beyond
    /// the scan's threshold is contaminated whatever the intervals say.
    pub fn with_spikes(mut self, scan: Option<SpikeScan>) -> Self {
        self.contaminated |= scan.as_ref().is_some_and(SpikeScan::found);
        self.spikes = scan;
        self
    }
}

/// Compares a classical and a robust wavelet variance of the same series (as returned by
/// [`classical_and_robust_wv`]) and applies the decision rule of the module documentation.
/// Levels with a non-finite bound (e.g. NaN input) count as overlapping.
///
/// # Panics
/// If `classical` is not classical, `robust` is not robust, or they differ in levels,
/// series length or α.
pub fn compare(
    classical: &WaveletVariance,
    robust: &WaveletVariance,
    tolerance: f64,
) -> ContaminationVerdict {
    assert_eq!(
        classical.kind,
        WvKind::Classical,
        "compare: first WV must be classical"
    );
    let WvKind::Robust { eff, tuning, c } = robust.kind else {
        panic!("compare: second WV must be robust");
    };
    assert!(
        classical.levels == robust.levels
            && classical.n == robust.n
            && classical.alpha == robust.alpha,
        "compare: the two wavelet variances must come from the same series, levels and alpha"
    );
    let rows: Vec<ContaminationRow> = (0..classical.len())
        .map(|i| {
            let (cl, cl_lo, cl_hi) = (
                classical.variance[i],
                classical.ci_low[i],
                classical.ci_high[i],
            );
            let (rb, rb_lo, rb_hi) = (robust.variance[i], robust.ci_low[i], robust.ci_high[i]);
            // Comparisons with NaN are false, so a NaN bound never separates the intervals.
            let (disjoint_below, above) = (rb_hi < cl_lo, rb_lo > cl_hi);
            let below = disjoint_below && rb < (1.0 - tolerance) * cl;
            ContaminationRow {
                level: classical.levels[i],
                scale: classical.scales[i],
                classical: cl,
                classical_low: cl_lo,
                classical_high: cl_hi,
                robust: rb,
                robust_low: rb_lo,
                robust_high: rb_hi,
                ratio: rb / cl,
                overlap: !(disjoint_below || above),
                robust_below: below,
                tested: classical.coefficients[i] >= 1usize << classical.levels[i],
            }
        })
        .collect();
    let levels_where = |pick: fn(&ContaminationRow) -> bool| -> Vec<u32> {
        rows.iter().filter(|r| pick(r)).map(|r| r.level).collect()
    };
    let contaminated_levels = levels_where(|r| r.tested && r.robust_below);
    let light_tailed_levels = levels_where(|r| r.tested && r.robust_low > r.classical_high);
    ContaminationVerdict {
        contaminated: !contaminated_levels.is_empty(),
        contaminated_levels,
        light_tailed_levels,
        eff,
        tuning,
        tuning_constant: c,
        alpha: classical.alpha,
        tolerance,
        rows,
        spikes: None,
    }
}

/// The whole test of series `x` (sampling interval `dt` [s]) given its classical and robust
/// wavelet variance: the interval rule ([`compare`] with `tolerance`) and the [`spike_scan`] at
/// [`DEFAULT_SPIKE_ALPHA`]. What the characterise stage and the Python package both call.
///
/// # Panics
/// As [`compare`].
pub fn verdict(
    x: &[f64],
    dt: f64,
    classical: &WaveletVariance,
    robust: &WaveletVariance,
    tolerance: f64,
) -> ContaminationVerdict {
    compare(classical, robust, tolerance).with_spikes(spike_scan(x, dt, DEFAULT_SPIKE_ALPHA))
}

/// Computes the classical and robust wavelet variance of `x` at levels 1..=`levels` and
/// applies the whole test ([`verdict`]) with the default tolerance (times in samples:
/// `dt` = 1).
///
/// # Panics
/// As [`classical_and_robust_wv`].
pub fn contamination_test(
    x: &[f64],
    levels: u32,
    alpha: f64,
    eff: f64,
    tuning: Tuning,
) -> ContaminationVerdict {
    let (classical, robust) = classical_and_robust_wv(x, levels, alpha, eff, tuning);
    verdict(x, 1.0, &classical, &robust, DEFAULT_TOLERANCE)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::simulate_model;
    use crate::stochastic::process::Process;
    use crate::stochastic::wavelet::{DEFAULT_ALPHA, LevelConvention, max_levels};
    use crate::test_data::{data_file, read_columns};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    const BOTH: [Tuning; 2] = [Tuning::Simts, Tuning::Correct];

    #[test]
    fn clean_gaussian_data_is_clean() {
        let n = 1 << 17;
        let model = [
            Process::WhiteNoise { sigma2: 1.0 },
            Process::Ar1 {
                phi: 0.99,
                sigma2: 1e-3,
            },
            Process::RandomWalk { gamma2: 1e-7 },
        ];
        let levels = max_levels(n, LevelConvention::Estimation);
        for seed in 1..=3 {
            let x = simulate_model(&model, n, seed, 0);
            for tuning in BOTH {
                let v = contamination_test(&x, levels, DEFAULT_ALPHA, 0.6, tuning);
                assert!(
                    !v.contaminated,
                    "seed {seed} {tuning:?}: {:?}",
                    v.contaminated_levels
                );
                let tested = v.rows.iter().filter(|r| r.tested);
                assert!(tested.clone().all(|r| r.overlap), "seed {seed} {tuning:?}");
                assert_eq!(
                    tested.count(),
                    levels as usize - 1,
                    "the top level is untested"
                );
                assert_eq!(v.rows.len(), levels as usize);
            }
        }
    }

    #[test]
    fn outliers_are_detected_at_the_first_level() {
        let n = 1 << 16;
        let mut x = simulate_model(&[Process::WhiteNoise { sigma2: 1.0 }], n, 4, 0);
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        for _ in 0..n / 100 {
            let t = rng.random_range(0..n);
            x[t] += if rng.random::<bool>() { 30.0 } else { -30.0 };
        }
        for tuning in BOTH {
            let v = contamination_test(&x, 12, DEFAULT_ALPHA, 0.6, tuning);
            assert!(v.contaminated);
            assert_eq!(v.contaminated_levels[0], 1);
            assert!(v.rows[0].robust_below && !v.rows[0].overlap);
            assert!(v.rows[0].ratio < 0.2, "{tuning:?}: {}", v.rows[0].ratio);
        }
    }

    /// An hour at 100 Hz of unit white noise with one sample moved by `k` σ at 0-based index
    /// 123,456 (seed `seed`).
    fn spiked_hour(k: f64, seed: u64) -> Vec<f64> {
        let mut x = simulate_model(&[Process::WhiteNoise { sigma2: 1.0 }], 360_000, seed, 0);
        x[123_456] += k;
        x
    }

    #[test]
    fn a_single_50_sigma_spike_is_contamination_and_is_located() {
        let x = spiked_hour(50.0, 7);
        // The interval rule alone misses it: the level-1 classical WV rises by ≈ k²/N = 0.7 %.
        let (classical, robust) =
            classical_and_robust_wv(&x, 16, DEFAULT_ALPHA, 0.6, Tuning::Correct);
        let intervals_only = compare(&classical, &robust, DEFAULT_TOLERANCE);
        assert!(!intervals_only.contaminated, "{:?}", intervals_only.rows[0]);
        let v = intervals_only.with_spikes(spike_scan(&x, 0.01, DEFAULT_SPIKE_ALPHA));
        assert!(v.contaminated);
        let scan = v.spikes.as_ref().unwrap();
        // Bonferroni bound over N − 2 residuals at α = 1e-3: Φ⁻¹(1 − 1e-3/(2 · 359,998)) = 5.94.
        assert!((scan.threshold - 5.94).abs() < 0.01, "{}", scan.threshold);
        // σ_d = √1.5 σ for white noise; the spike's residual is 50/√1.5 = 40.8 ± 1 (its own noise).
        assert!((scan.scale - 1.5f64.sqrt()).abs() < 0.01, "{}", scan.scale);
        let top = scan.largest[0];
        assert_eq!(top.sample, 123_456);
        assert!((top.time_s - 1234.56).abs() < 1e-9);
        assert!((top.z - 50.0 / 1.5f64.sqrt()).abs() < 4.0, "{}", top.z);
        // Its neighbours see it at half the size, with the opposite sign; nothing else is beyond.
        assert_eq!(scan.exceedances, 3, "{:?}", scan.largest);
        let mut beyond: Vec<usize> = scan.beyond().map(|s| s.sample).collect();
        beyond.sort_unstable();
        assert_eq!(beyond, [123_455, 123_456, 123_457]);
    }

    #[test]
    fn clean_series_pass_the_spike_scan() {
        // White, Gauss–Markov + random walk and uniform noise: no sample beyond the bound in
        // 20 seeds each (the nominal false-alarm rate is 0.1 % per series).
        let models: [&[Process]; 2] = [
            &[Process::WhiteNoise { sigma2: 1.0 }],
            &[
                Process::WhiteNoise { sigma2: 1.0 },
                Process::Ar1 {
                    phi: 0.99,
                    sigma2: 1e-3,
                },
                Process::RandomWalk { gamma2: 1e-7 },
            ],
        ];
        for model in models {
            for seed in 1..=20 {
                let x = simulate_model(model, 100_000, seed, 0);
                let scan = spike_scan(&x, 0.01, DEFAULT_SPIKE_ALPHA).unwrap();
                assert!(!scan.found(), "seed {seed}: {:?}", scan.largest);
            }
        }
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let u: Vec<f64> = (0..100_000).map(|_| rng.random::<f64>()).collect();
        assert!(!spike_scan(&u, 0.01, DEFAULT_SPIKE_ALPHA).unwrap().found());
        assert!(spike_scan(&[1.0, 2.0], 0.01, DEFAULT_SPIKE_ALPHA).is_none());
    }

    /// The detection curve of a single k·σ spike in an hour of white noise at 100 Hz, over 100
    /// seeds per k (`cargo test --release -p driftlab-core spike_detection_curve -- --nocapture`
    /// prints it; README "Contamination"). The residual is ≈ N(k/√1.5, 1) against the bound 5.94,
    /// so the flag share is ≈ Φ(k/√1.5 − 5.94): 50 % at k ≈ 7.3; asserted with 4-σ binomial slack.
    #[test]
    fn spike_detection_curve() {
        let seeds = 100;
        let mut curve = Vec::new();
        for k in [5.0, 6.0, 7.0, 7.5, 8.0, 9.0, 10.0] {
            let flagged = (0..seeds)
                .filter(|&s| {
                    spike_scan(&spiked_hour(k, 1000 + s), 0.01, DEFAULT_SPIKE_ALPHA)
                        .unwrap()
                        .found()
                })
                .count();
            let share = flagged as f64 / seeds as f64;
            let expected = crate::stochastic::distributions::normal_cdf(k / 1.5f64.sqrt() - 5.94);
            let slack = 4.0 * (expected * (1.0 - expected) / seeds as f64).sqrt() + 0.03;
            eprintln!("spike of {k} σ: flagged in {flagged}/{seeds} (expected {expected:.3})");
            assert!(
                (share - expected).abs() <= slack,
                "k = {k}: {share} vs {expected}"
            );
            curve.push(share);
        }
        assert!(curve.windows(2).all(|w| w[0] <= w[1] + 0.05), "{curve:?}");
    }

    #[test]
    fn a_robust_interval_above_the_classical_one_is_not_contamination() {
        // Uniform noise: the level-1 coefficients are triangular, lighter-tailed than the
        // Gaussian, and the robust estimate exceeds the classical one.
        let n = 1 << 16;
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let x: Vec<f64> = (0..n).map(|_| rng.random::<f64>() - 0.5).collect();
        let v = contamination_test(&x, 10, DEFAULT_ALPHA, 0.6, Tuning::Correct);
        assert!(v.rows[0].ratio > 1.0, "ratio {}", v.rows[0].ratio);
        assert!(!v.contaminated, "{:?}", v.contaminated_levels);
        assert!(v.light_tailed_levels.contains(&1), "{:?}", v.rows[0]);
    }

    #[test]
    fn the_top_estimation_level_is_reported_but_not_tested() {
        // N = 2^12 and J = 12: one coefficient at the top level, where the packages' robust
        // estimate is 0 and its interval lies below the classical one.
        let x = simulate_model(&[Process::WhiteNoise { sigma2: 1.0 }], 1 << 12, 3, 0);
        let v = contamination_test(&x, 12, DEFAULT_ALPHA, 0.6, Tuning::Simts);
        let top = v.rows[11];
        assert!(!top.tested && top.robust == 0.0 && top.robust_below);
        assert!(v.rows[..11].iter().all(|r| r.tested));
        assert!(!v.contaminated, "{:?}", v.contaminated_levels);
    }

    #[test]
    fn verdict_records_the_estimator() {
        let x = simulate_model(&[Process::WhiteNoise { sigma2: 1.0 }], 4096, 1, 0);
        let v = contamination_test(&x, 8, 0.1, 0.8, Tuning::Correct);
        assert_eq!((v.eff, v.tuning, v.alpha), (0.8, Tuning::Correct, 0.1));
        assert_eq!(
            v.tuning_constant,
            crate::stochastic::wavelet::tuning_constant(0.8, Tuning::Correct)
        );
        assert_eq!(v.rows[2].level, 3);
        assert_eq!(v.rows[2].scale, 8.0);
    }

    /// XSens MTi-G gyro X (`imudata::cont.imu1`, 500,000 samples, rad/s), J = ⌊log₂N⌋ = 18 as
    /// gmwm uses: contaminated. With the packages' tuning the robust/classical ratios are
    /// the derived reference of the notes (§2): 0.6085 at level 1, with robust interval
    /// [9.5101e-6, 9.6472e-6] and classical [1.56530e-5, 1.58275e-5]. The correct constant
    /// (c = 4.40) downweights more: ratio 0.45 at level 1; both flag levels 1–6.
    #[test]
    fn mtig_gyro_is_contaminated() {
        let Some(path) = data_file(
            "mtig_gyro_is_contaminated",
            "static/mtig-contaminated/gyro_x.csv.gz",
        ) else {
            return;
        };
        let x = &read_columns(&path, &["gyro_x_rad_per_s"])[0];
        assert_eq!(x.len(), 500_000);
        let levels = max_levels(x.len(), LevelConvention::Estimation);
        let reference = [
            0.6085, 0.7695, 0.8328, 0.8628, 0.8794, 0.904, 0.924, 0.951, 0.9959, 1.0029, 1.0054,
            1.0036, 0.9505, 1.03, 1.0011, 1.0594, 1.0535, 0.6363,
        ];
        let simts = contamination_test(x, levels, DEFAULT_ALPHA, 0.6, Tuning::Simts);
        assert!(simts.contaminated);
        assert_eq!(simts.contaminated_levels, [1, 2, 3, 4, 5, 6]);
        for (row, r) in simts.rows.iter().zip(reference) {
            // Reference printed to 4 significant digits.
            assert!(
                (row.ratio - r).abs() <= 6e-4 * r,
                "level {}: {} vs {r}",
                row.level,
                row.ratio
            );
        }
        let first = &simts.rows[0];
        let close = |a: f64, b: f64, digits: f64| ((a - b) / b).abs() <= 0.5 * 10f64.powf(-digits);
        assert!(close(first.classical, 1.573985438e-5, 9.0), "{first:?}");
        assert!(close(first.robust, 9.578376576e-6, 9.0), "{first:?}");
        assert!(
            close(first.robust_low, 9.5101e-6, 4.0) && close(first.robust_high, 9.6472e-6, 4.0)
        );
        assert!(close(first.classical_low, 1.56530e-5, 5.0));
        assert!(close(first.classical_high, 1.58275e-5, 5.0));

        let correct = contamination_test(x, levels, DEFAULT_ALPHA, 0.6, Tuning::Correct);
        assert!(correct.contaminated);
        assert_eq!(correct.contaminated_levels, [1, 2, 3, 4, 5, 6]);
        assert!(
            (correct.rows[0].ratio - 0.4545).abs() < 1e-3,
            "{}",
            correct.rows[0].ratio
        );
    }

    /// ADIS16405 imu1 gyro X (10⁶ samples, deg/s), J = 18 as the published tables: clean, with
    /// robust/classical within 0.99–1.01 over levels 1–11 with the packages' tuning (notes:
    /// 0.994–1.003) and within 0.985–1.015 with the correct constant.
    #[test]
    fn adis_gyro_x_is_clean() {
        let Some(path) = data_file("adis_gyro_x_is_clean", "static/adis16405/imu1.csv.gz") else {
            return;
        };
        let x = &read_columns(&path, &["gyro_x_deg_per_s"])[0];
        let levels = max_levels(x.len(), LevelConvention::WvTables);
        for (tuning, band) in [(Tuning::Simts, 0.01), (Tuning::Correct, 0.015)] {
            let v = contamination_test(x, levels, DEFAULT_ALPHA, 0.6, tuning);
            assert!(!v.contaminated, "{tuning:?}: {:?}", v.contaminated_levels);
            assert!(v.light_tailed_levels.is_empty(), "{tuning:?}");
            for row in &v.rows[..11] {
                assert!(
                    (row.ratio - 1.0).abs() <= band,
                    "{tuning:?} level {}: ratio {}",
                    row.level,
                    row.ratio
                );
            }
        }
    }
}
