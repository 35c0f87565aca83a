//! Allan deviations of phase data, on allantools' grids of averaging times: the numerics
//! behind `driftlab.allantools`, a drop-in for allantools' `adev` and `oadev`.
//!
//! # Definitions (NIST SP 1065, eqs. 7 and 11)
//!
//! For phase samples x_0, …, x_{N−1} [s] at rate f [Hz] (τ₀ = 1/f) and an averaging factor
//! m (τ = m·τ₀), the second differences d_k = x_{k+2m} − 2x_{k+m} + x_k give
//!
//! σ(τ) = √(Σ_k d_k² / (2n)) / (m·τ₀), error σ/√n,
//!
//! where k runs over 0, 1, …, N − 2m − 1 (overlapping, n = N − 2m) or over 0, m, 2m, …
//! while k + 2m < N (non-overlapping, n = ⌈(N − 2m)/m⌉). "Error" is allantools' σ/√n, not a
//! confidence interval. Frequency data y_0, …, y_{M−1} (fractional frequency, or any rate)
//! become phase as allantools does: x_0 = 0, x_{k+1} = τ₀·Σ_{i≤k}(y_i − ȳ), N = M + 1
//! (the mean is removed first, which leaves σ unchanged and keeps the sums small). With
//! that conversion the overlapping deviation is, to rounding, [`super::allan_variance`]'s ADEV
//! with [`super::Normalisation::Correct`]: x_k/τ₀ are its prefix sums.
//!
//! # Grids ([`TauGrid`])
//!
//! allantools' `tau_generator`: requested τ are turned into m = round(τ·f) (half to even, as
//! numpy rounds), kept when 0 < m < N, sorted and deduplicated; points with n ≤ 1 are then
//! dropped. "octave": τ = 2^i τ₀, i = 0, …, ⌊log₂ N⌋; "decade": (1, 2, 4)·10^i τ₀,
//! i = 0, …, ⌊log₁₀ N⌋; "all": every m; "log10": τ = 10^{i·L/(K−1)} τ₀, i = 0, …, K − 1,
//! with L = log₁₀ N and K = ⌊10 L⌋. The τ returned are m/f.
//!
//! Cost: O(N) per factor, factors in parallel (the overlapping sum vectorises, ≈ 0.5 ms per
//! factor for N = 10⁶).

use rayon::prelude::*;

use super::AllanError;
use super::estimator::sum_of_squared_differences;

/// Which averaging times to evaluate (allantools' `taus` argument).
#[derive(Clone, Debug, PartialEq)]
pub enum TauGrid {
    /// Every averaging factor m = 1, …, N − 1 (`"all"`).
    All,
    /// m = 1, 2, 4, … (`"octave"`, allantools' default).
    Octave,
    /// m = 1, 2, 4, 10, 20, 40, 100, … (`"decade"`).
    Decade,
    /// About ten log-spaced averaging times per decade (`"log10"`).
    Log10,
    /// These averaging times [s], in any order.
    Taus(Vec<f64>),
}

/// Overlapping (stride 1, `oadev`) or non-overlapping (stride m, `adev`) differences.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Overlap {
    Overlapping,
    NonOverlapping,
}

/// Deviations at the averaging times kept, in allantools' return order and units.
#[derive(Clone, Debug, PartialEq)]
pub struct PhaseDeviation {
    /// Averaging times τ = m/f [s], ascending.
    pub taus_s: Vec<f64>,
    /// Averaging factors m [samples].
    pub factors: Vec<usize>,
    /// σ(τ) [fractional frequency, or the rate unit of frequency data].
    pub devs: Vec<f64>,
    /// σ(τ)/√n, in the unit of `devs`.
    pub errors: Vec<f64>,
    /// Number of second differences n in each sum.
    pub ns: Vec<usize>,
}

/// The averaging factors allantools evaluates for `grid` on `n_phase` phase points at
/// `rate_hz`: ascending, distinct, each in 1..n_phase (possibly none).
fn averaging_factors(grid: &TauGrid, n_phase: usize, rate_hz: f64) -> Vec<usize> {
    let tau0 = 1.0 / rate_hz;
    let len = n_phase as f64;
    // The τ list in allantools' arithmetic (so that round(τ·f) gives its m).
    let taus: Vec<f64> = match grid {
        TauGrid::All => (1..=n_phase).map(|k| tau0 * k as f64).collect(),
        TauGrid::Octave => {
            let top = len.log2().floor() as i32;
            (0..=top).map(|i| tau0 * 2f64.powi(i)).collect()
        }
        TauGrid::Decade => {
            let top = len.log10().floor() as i32;
            (0..=top)
                .flat_map(|i| [1.0, 2.0, 4.0].map(|c| c * tau0 * 10f64.powi(i)))
                .collect()
        }
        TauGrid::Log10 => {
            let top = len.log10();
            let count = (10.0 * top) as usize;
            let step = top / (count as f64 - 1.0);
            (0..count)
                .map(|i| {
                    let exponent = if i + 1 == count { top } else { i as f64 * step };
                    tau0 * 10f64.powf(exponent)
                })
                .collect()
        }
        TauGrid::Taus(taus) => taus.clone(),
    };
    let mut factors: Vec<usize> = taus
        .iter()
        .map(|tau| (tau * rate_hz).round_ties_even())
        .filter(|m| *m > 0.0 && *m < len)
        .map(|m| m as usize)
        .collect();
    factors.sort_unstable();
    factors.dedup();
    factors
}

/// What the samples are.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DataKind {
    /// Phase (time error) x [s].
    Phase,
    /// Fractional frequency y [-] (or any rate; the deviation is in its unit).
    Frequency,
}

/// allantools' `adev` (non-overlapping) or `oadev` (overlapping) of `data` sampled at
/// `rate_hz`, at the averaging times of `grid`; factors with n ≤ 1 are dropped.
///
/// Frequency data are converted to phase as allantools' `frequency2phase` (see the module
/// documentation), in numpy's order of operations ([`allantools_phase`]).
///
/// # Errors
/// [`AllanError::InvalidDt`] for a rate that is not finite and positive;
/// [`AllanError::NonFinite`] for a non-finite sample (for frequency data, other than the
/// leading and trailing NaNs allantools drops), indexed in `data`; [`AllanError::TooShort`]
/// for fewer than 2 samples; [`AllanError::NoClusterSizes`] when no averaging time is left.
pub fn allan_deviation(
    data: &[f64],
    kind: DataKind,
    rate_hz: f64,
    grid: &TauGrid,
    overlap: Overlap,
) -> Result<PhaseDeviation, AllanError> {
    if !(rate_hz.is_finite() && rate_hz > 0.0) {
        return Err(AllanError::InvalidDt(1.0 / rate_hz));
    }
    let phase = match kind {
        DataKind::Phase => {
            if let Some(index) = first_non_finite(data) {
                return Err(AllanError::NonFinite { index });
            }
            if data.len() < 2 {
                return Err(AllanError::TooShort {
                    samples: data.len(),
                });
            }
            std::borrow::Cow::Borrowed(data)
        }
        DataKind::Frequency => {
            let first = data.iter().position(|v| !v.is_nan()).unwrap_or(data.len());
            let last = data
                .iter()
                .rposition(|v| !v.is_nan())
                .map_or(first, |i| i + 1);
            let kept = &data[first..last];
            if kept.len() < 2 {
                return Err(AllanError::TooShort {
                    samples: kept.len(),
                });
            }
            if let Some(index) = first_non_finite(kept) {
                return Err(AllanError::NonFinite {
                    index: index + first,
                });
            }
            std::borrow::Cow::Owned(allantools_phase(kept, rate_hz))
        }
    };
    let factors = averaging_factors(grid, phase.len(), rate_hz);
    deviations(&phase, rate_hz, &factors, overlap)
}

/// σ = √(s/(2n))/m·rate at each factor of `factors` on `phase` (finite), τ = m/rate.
fn deviations(
    phase: &[f64],
    rate_hz: f64,
    factors: &[usize],
    overlap: Overlap,
) -> Result<PhaseDeviation, AllanError> {
    let len = phase.len();
    let points: Vec<(usize, f64, usize)> = factors
        .par_iter()
        .filter_map(|&m| {
            let n = match overlap {
                Overlap::Overlapping => len.checked_sub(2 * m)?,
                Overlap::NonOverlapping => len.checked_sub(2 * m)?.div_ceil(m),
            };
            if m == 0 || n <= 1 {
                return None;
            }
            let sum = match overlap {
                Overlap::Overlapping => sum_of_squared_differences(phase, m, n),
                Overlap::NonOverlapping => strided_sum_of_squared_differences(phase, m, n),
            };
            Some((m, sum, n))
        })
        .collect();
    if points.is_empty() {
        return Err(AllanError::NoClusterSizes);
    }
    let mut out = PhaseDeviation {
        taus_s: Vec::with_capacity(points.len()),
        factors: Vec::with_capacity(points.len()),
        devs: Vec::with_capacity(points.len()),
        errors: Vec::with_capacity(points.len()),
        ns: Vec::with_capacity(points.len()),
    };
    for (m, sum, n) in points {
        // allantools' order of operations: √(s/(2n)) / m · rate.
        let dev = (sum / (2.0 * n as f64)).sqrt() / m as f64 * rate_hz;
        out.taus_s.push(m as f64 / rate_hz);
        out.factors.push(m);
        out.devs.push(dev);
        out.errors.push(dev / (n as f64).sqrt());
        out.ns.push(n);
    }
    Ok(out)
}

/// allantools' phase of finite frequency samples `y` at `rate_hz`: x_0 = 0,
/// x_{k+1} = (Σ_{i≤k}(y_i − ȳ))·(1/f), with numpy's arithmetic — ȳ by its pairwise
/// summation, the cumulative sum sequential, then the product — so that the phase, and the
/// deviations of real data with a large mean (an accelerometer's 1 g), agree with
/// allantools' to rounding of the final sums (≈ 1e-14) instead of the ≈ 3e-12 of another
/// summation order.
fn allantools_phase(y: &[f64], rate_hz: f64) -> Vec<f64> {
    let mean = numpy_pairwise_sum(y) / y.len() as f64;
    let tau0 = 1.0 / rate_hz;
    let mut phase = Vec::with_capacity(y.len() + 1);
    phase.push(0.0);
    let mut sum = 0.0;
    for v in y {
        sum += v - mean;
        phase.push(sum * tau0);
    }
    phase
}

/// Σ x in numpy's order (`pairwise_sum` of its float loops): fewer than 8 values in
/// sequence; up to 128 in 8 interleaved partial sums, combined as
/// ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7)), then the remainder in sequence;
/// longer arrays split at n/2 rounded down to a multiple of 8, each half summed so.
fn numpy_pairwise_sum(x: &[f64]) -> f64 {
    let n = x.len();
    if n < 8 {
        x.iter().fold(0.0, |acc, v| acc + v)
    } else if n <= 128 {
        let mut r = [0.0f64; 8];
        r.copy_from_slice(&x[..8]);
        let full = n - n % 8;
        for chunk in x[8..full].chunks_exact(8) {
            for (acc, v) in r.iter_mut().zip(chunk) {
                *acc += v;
            }
        }
        let head = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        x[full..].iter().fold(head, |acc, v| acc + v)
    } else {
        let half = n / 2;
        let half = half - half % 8;
        numpy_pairwise_sum(&x[..half]) + numpy_pairwise_sum(&x[half..])
    }
}

/// The index of the first non-finite value: v − v is 0 for a finite v and NaN otherwise, so
/// one vectorised lane sum decides, and only a failing series is searched.
fn first_non_finite(x: &[f64]) -> Option<usize> {
    const LANES: usize = 8;
    let mut acc = [0.0f64; LANES];
    let chunks = x.chunks_exact(LANES);
    let rest = chunks.remainder().iter().fold(0.0, |a, v| a + (v - v));
    for c in chunks {
        for lane in 0..LANES {
            acc[lane] += c[lane] - c[lane];
        }
    }
    if acc.iter().sum::<f64>() + rest == 0.0 {
        None
    } else {
        x.iter().position(|v| !v.is_finite())
    }
}

/// Σ_{i < terms} (x_{(i+2)m} − 2x_{(i+1)m} + x_{im})², in 8 interleaved partial sums (a
/// single running sum over 10⁶ squares of quantised real data drifts by ~4e-12 relative,
/// ten times the rounding of the phase itself).
fn strided_sum_of_squared_differences(x: &[f64], m: usize, terms: usize) -> f64 {
    const LANES: usize = 8;
    let square = |i: usize| {
        let k = i * m;
        let d = x[k + 2 * m] - 2.0 * x[k + m] + x[k];
        d * d
    };
    let mut acc = [0.0f64; LANES];
    let full = terms - terms % LANES;
    for i in (0..full).step_by(LANES) {
        for (lane, a) in acc.iter_mut().enumerate() {
            *a += square(i + lane);
        }
    }
    let rest: f64 = (full..terms).map(square).sum();
    let [a0, a1, a2, a3, a4, a5, a6, a7] = acc;
    ((a0 + a1) + (a2 + a3)) + ((a4 + a5) + (a6 + a7)) + rest
}

#[cfg(test)]
mod tests {
    use super::super::{AllanOptions, CiMethod, ClusterSizes, Normalisation, allan_variance};
    use super::*;

    fn rel(a: f64, b: f64) -> f64 {
        ((a - b) / b).abs()
    }

    #[test]
    fn grids_follow_allantools_tau_generator() {
        // 1000 phase points at 1 Hz: 2^9 = 512 < 1000; 10^3 is not < 1000.
        let octave = averaging_factors(&TauGrid::Octave, 1000, 1.0);
        assert_eq!(octave, vec![1, 2, 4, 8, 16, 32, 64, 128, 256, 512]);
        let decade = averaging_factors(&TauGrid::Decade, 1000, 1.0);
        assert_eq!(decade, vec![1, 2, 4, 10, 20, 40, 100, 200, 400]);
        assert_eq!(
            averaging_factors(&TauGrid::All, 6, 1.0),
            vec![1, 2, 3, 4, 5]
        );
        // At 100 Hz the same factors, τ = m/100.
        assert_eq!(averaging_factors(&TauGrid::Octave, 1000, 100.0), octave);
        // Explicit τ: m = round half to even, sorted, deduplicated, 0 < m < N.
        let taus = TauGrid::Taus(vec![0.25, 2.5, 3.5, 0.004, 1.0, 1.0, 7.0, -1.0, f64::NAN]);
        assert_eq!(averaging_factors(&taus, 7, 1.0), vec![1, 2, 4]);
        // log10 for N = 100: L = 2, K = 20 points τ = 10^(2i/19) s: 1, 1.27, 1.62, 2.07, 2.64,
        // 3.36, 4.28, 5.46, 6.95, … → m = 1, 1, 2, 2, 3, 3, 4, 5, 7, …
        let log10 = averaging_factors(&TauGrid::Log10, 100, 1.0);
        assert_eq!(log10[..6], [1, 2, 3, 4, 5, 7]);
        assert_eq!(*log10.last().unwrap(), 78); // 10^(36/19) = 78.48; 10^2 is not < 100
    }

    #[test]
    fn quadratic_phase_has_the_analytic_deviation() {
        // x_k = a k² (a linear frequency drift): every second difference is 2a m², so
        // σ = √((2am²)²/2)/(m τ₀) = √2 a m f, for either stride.
        let (a, rate) = (3e-9, 10.0);
        let phase: Vec<f64> = (0..1000).map(|k| a * (k * k) as f64).collect();
        for overlap in [Overlap::Overlapping, Overlap::NonOverlapping] {
            let d =
                allan_deviation(&phase, DataKind::Phase, rate, &TauGrid::Octave, overlap).unwrap();
            assert_eq!(d.factors, [1, 2, 4, 8, 16, 32, 64, 128, 256]);
            for (i, &m) in d.factors.iter().enumerate() {
                let expected = 2f64.sqrt() * a * m as f64 * rate;
                assert!(rel(d.devs[i], expected) < 1e-9, "{overlap:?} m = {m}");
                assert!(rel(d.errors[i], expected / (d.ns[i] as f64).sqrt()) < 1e-9);
                assert_eq!(d.taus_s[i], m as f64 / rate);
            }
        }
    }

    #[test]
    fn difference_counts() {
        // N = 10, m = 3: overlapping k = 0..3 (n = 4); non-overlapping k = 0, 3 (n = 2).
        // m = 4: overlapping n = 2, non-overlapping k = 0 only (n = 1, dropped); m = 5: n = 0.
        let phase: Vec<f64> = (0..10).map(|k| f64::from(k * k)).collect();
        let taus = TauGrid::Taus(vec![3.0, 4.0, 5.0]);
        let dev = |overlap| allan_deviation(&phase, DataKind::Phase, 1.0, &taus, overlap);
        let over = dev(Overlap::Overlapping).unwrap();
        assert_eq!((over.factors, over.ns), (vec![3, 4], vec![4, 2]));
        let non = dev(Overlap::NonOverlapping).unwrap();
        assert_eq!((non.factors, non.ns), (vec![3], vec![2]));
        let five = TauGrid::Taus(vec![5.0]);
        assert_eq!(
            allan_deviation(&phase, DataKind::Phase, 1.0, &five, Overlap::Overlapping),
            Err(AllanError::NoClusterSizes)
        );
    }

    #[test]
    fn frequency_data_are_integrated_by_hand() {
        // y = (1, 2, 6) at 2 Hz: ȳ = 3, phase (0, −1, −1.5, 0) s; at m = 1 the second
        // differences are 0.5 and 2, so σ = √((0.25 + 4)/4)·2 = 2.0616 (n = 2). Leading and
        // trailing NaNs are dropped first.
        let y = [f64::NAN, 1.0, 2.0, 6.0, f64::NAN];
        let one = TauGrid::Taus(vec![0.5]);
        let d = allan_deviation(&y, DataKind::Frequency, 2.0, &one, Overlap::Overlapping).unwrap();
        assert_eq!((d.factors, d.ns.clone()), (vec![1], vec![2]));
        assert!(rel(d.devs[0], 2.0 * 1.0625f64.sqrt()) < 1e-15);
        assert!(rel(d.errors[0], 2.0 * 1.0625f64.sqrt() / 2f64.sqrt()) < 1e-15);
        let octave = |data: &[f64], kind| {
            allan_deviation(data, kind, 1.0, &TauGrid::Octave, Overlap::Overlapping)
        };
        assert_eq!(
            octave(&[1.0, f64::NAN, 2.0], DataKind::Frequency),
            Err(AllanError::NonFinite { index: 1 })
        );
        assert_eq!(
            octave(&[0.0, 1.0, f64::INFINITY, 2.0], DataKind::Phase),
            Err(AllanError::NonFinite { index: 2 })
        );
        assert_eq!(
            octave(&[f64::NAN, 1.0], DataKind::Frequency),
            Err(AllanError::TooShort { samples: 1 })
        );
        assert!(matches!(
            allan_deviation(&y, DataKind::Frequency, 0.0, &one, Overlap::Overlapping),
            Err(AllanError::InvalidDt(_))
        ));
    }

    #[test]
    fn numpy_pairwise_sum_order() {
        let ints: Vec<f64> = (1..=1000).map(f64::from).collect();
        assert_eq!(numpy_pairwise_sum(&ints), 500_500.0);
        assert_eq!(numpy_pairwise_sum(&ints[..5]), 15.0);
        assert_eq!(numpy_pairwise_sum(&ints[..100]), 5050.0);
        // Values where the order shows, with numpy 2.4's np.sum as the reference: exact sum
        // 318.5, in sequence 12.5, numpy 308.0.
        let mut x = vec![1e16];
        x.extend([1.0; 7]);
        x.push(3.0);
        x.extend([1.0; 300]);
        x.push(-1e16);
        x.extend([0.5; 17]);
        assert_eq!(x.len(), 327);
        assert_eq!(numpy_pairwise_sum(&x), 308.0);
        assert_eq!(x.iter().sum::<f64>(), 12.5);
        // (−1)^k (1e8 + 0.1k) + 1e-3 k, k < 1000: numpy 449.49999499320984 (exact 449.5).
        let y: Vec<f64> = (0..1000)
            .map(|k| {
                let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
                sign * (1e8 + f64::from(k) * 0.1) + 1e-3 * f64::from(k)
            })
            .collect();
        assert_eq!(numpy_pairwise_sum(&y), 449.49999499320984);
    }

    #[test]
    fn overlapping_frequency_deviation_is_the_allan_variance_adev() {
        let y: Vec<f64> = (0..5000u64)
            .map(|k| ((k * 7919 % 1009) as f64 / 1009.0 - 0.5) + 1e-4 * k as f64)
            .collect();
        let rate = 50.0;
        let factors: Vec<usize> = (1..=11).map(|i| 1usize << i).collect();
        let taus = TauGrid::Taus(factors.iter().map(|&m| m as f64 / rate).collect());
        let d =
            allan_deviation(&y, DataKind::Frequency, rate, &taus, Overlap::Overlapping).unwrap();
        let options = AllanOptions {
            clusters: ClusterSizes::Explicit(factors.clone()),
            normalisation: Normalisation::Correct,
            ci: CiMethod::Conservative,
            alpha: 0.05,
        };
        let av = allan_variance(&y, 1.0 / rate, &options).unwrap();
        assert_eq!(d.factors, factors);
        for ((dev, n), point) in d.devs.iter().zip(&d.ns).zip(&av.points) {
            assert!(rel(*dev, point.adev) < 1e-12, "{dev} vs {}", point.adev);
            assert_eq!(*n, point.n_terms);
        }
    }
}
