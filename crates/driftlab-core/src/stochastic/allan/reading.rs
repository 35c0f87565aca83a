//! The classical reading of the noise terms from the slope regions and the minimum of the
//! log-log ADEV curve.

use serde::{Deserialize, Serialize};

use super::estimator::{AllanVariance, local_log_slopes};
use super::terms::{BIAS_INSTABILITY_FACTOR, NoiseTerm};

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
