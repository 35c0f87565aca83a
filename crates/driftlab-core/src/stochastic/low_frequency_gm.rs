//! A first-order Gauss–Markov estimate of a channel's low-frequency error from its Allan
//! variance, for when the autocorrelation cannot give one (white noise swamps the ACF of a
//! weak correlated error long before it hides that error's Allan-variance bump, because the
//! AV averages the white noise down).
//!
//! **The GM's Allan variance** comes from the process catalogue ([`Process::implied_avar`]):
//! for β = 1/τ_c and σ²_GM, AVAR(T) = σ²_GM g(T/τ_c), with (continuous-time limit)
//! g(x) = (2x − 3 + 4e^{−x} − e^{−2x})/x², which rises like 2x/3, peaks at x* ≈ 1.8926 with
//! g(x*) ≈ 0.38114 (ADEV peak ≈ 0.6174 σ_GM) and then falls like 2/x. [`gm_avar_peak`] finds
//! the peak of the catalogue's sampled form numerically (golden section in ln T), so the
//! estimate is exact for the sampling interval rather than a rule of thumb; the continuous
//! values above are its limit (tested).
//!
//! **Estimate** ([`low_frequency_gm`]), in order of preference:
//! 1. [`LowFrequencyMethod::AvarFit`]: white noise + quantisation + random walk + one GM
//!    fitted to the AV in log space, weighted by the points' EDF
//!    (Σ_i (ν_i/2)(ln model_i − ln AVAR_i)², the objective of [`fit_avlr`], non-negative
//!    amplitudes), with the GM's τ_c profiled over a log grid (8 per octave, from the first
//!    to the last averaging time) and refined by golden section. The GM is kept when it is
//!    significant: its amplitude is positive and it lowers the objective by more than
//!    χ²₂(0.95) = 5.99 against the fit without it (a likelihood-ratio test, approximate
//!    because overlapping AV points are correlated). The white noise and random walk fitted
//!    beside it keep the GM from absorbing the slopes around its bump.
//! 2. [`LowFrequencyMethod::BiasInstability`]: otherwise the classical reading at the ADEV
//!    minimum τ_min (interior, and followed by a point whose lower bound exceeds the
//!    minimum's upper bound, so the rise is not noise): B = ADEV_min/√(2 ln 2/π) =
//!    ADEV_min/0.6643, and the GM whose AV peak touches the minimum, τ_c = τ_min/x*,
//!    σ_GM = ADEV_min/√g(x*) (≈ 1.076 B in the continuous limit).
//! 3. `None` when the ADEV has no significant interior minimum either (white noise only, or
//!    a curve that only rises).
//!
//! Why not the ADEV minimum first: with GM + white noise the ADEV minimum lies where the
//! white-noise slope meets the GM's rising flank, far below τ_c (for the test case below,
//! τ_c = 400 s, at ≈ 60 s), or there is no interior minimum at all (the GM's AV falls like
//! the white noise's beyond its peak); the fit places the bump itself.
//!
//! Units: u is the channel's SI unit (rad/s, m/s²); τ and T in s; the process is per sample
//! at the AV's sampling interval.

use serde::{Deserialize, Serialize};

use crate::stochastic::allan::{
    AllanPoint, AllanVariance, AvlrWeighting, BIAS_INSTABILITY_FACTOR, NoiseTerm, log_space_fit,
    point_weight,
};
use crate::stochastic::distributions::chi2_quantile;
use crate::stochastic::process::Process;
use crate::stochastic::wavelet::maximise;

/// How [`low_frequency_gm`] found its GM.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum LowFrequencyMethod {
    /// From a fit of white noise, quantisation, random walk and one GM to the AV.
    AvarFit,
    /// From the ADEV minimum (bias instability).
    BiasInstability,
}

/// A low-frequency first-order GM estimate.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LowFrequencyGm {
    pub method: LowFrequencyMethod,
    /// Correlation time τ_c = 1/β [s].
    pub correlation_time_s: f64,
    /// Inverse correlation time β [1/s].
    pub beta_per_s: f64,
    /// Stationary standard deviation σ_GM [u].
    pub sigma_gm: f64,
    /// The averaging time T [s] where the GM's AV peak was placed, and the AV it matches
    /// there [u²] (the white-noise-free peak, or the minimum AV).
    pub peak_tau_s: f64,
    pub matched_avar: f64,
    /// The bias instability B = ADEV_min/0.6643 [u] of the curve, when it has an interior
    /// minimum.
    pub bias_instability: Option<f64>,
    /// The GM, per sample at the AV's sampling interval.
    pub process: Process,
}

/// The peak of the catalogue AV of a unit-variance GM with correlation time `tau_c_s` [s]
/// sampled every `dt_s` [s]: (T_peak [s], AVAR(T_peak)/σ²_GM [-]), by golden-section search
/// on ln T over [0.5 τ_c, 8 τ_c] (the cluster size n = T/dt taken continuous, n ≥ 1).
pub fn gm_avar_peak(tau_c_s: f64, dt_s: f64) -> (f64, f64) {
    let gm = Process::gauss_markov(1.0 / tau_c_s, 1.0, dt_s);
    let value = |ln_t: f64| gm.implied_avar((ln_t.exp() / dt_s).max(1.0));
    let (ln_t, peak) = maximise(
        (0.5 * tau_c_s).max(dt_s).ln(),
        (8.0 * tau_c_s).max(dt_s).ln(),
        value,
    );
    (ln_t.exp().max(dt_s), peak)
}

/// The GM whose catalogue AV peaks at `peak_tau_s` [s] with the value `avar` [u²], sampled at
/// `dt_s`: τ_c from the fixed point τ_c ← τ_c T_peak/T_peak(τ_c) (the peak's position relative
/// to τ_c depends weakly on τ_c/dt), then σ²_GM = avar/(AVAR_peak/σ²).
fn gm_peaking_at(peak_tau_s: f64, avar: f64, dt_s: f64) -> (f64, f64) {
    let mut tau_c = peak_tau_s / 1.8926;
    let mut ratio = gm_avar_peak(tau_c, dt_s);
    for _ in 0..20 {
        let next = tau_c * peak_tau_s / ratio.0;
        let converged = (next / tau_c - 1.0).abs() < 1e-10;
        tau_c = next;
        ratio = gm_avar_peak(tau_c, dt_s);
        if converged {
            break;
        }
    }
    (tau_c, avar / ratio.1)
}

/// The low-frequency first-order GM of the channel with Allan variance `av` (see the module
/// documentation); `None` when the AV shows neither a significant GM nor a significant
/// interior minimum.
pub fn low_frequency_gm(av: &AllanVariance) -> Option<LowFrequencyGm> {
    let dt = av.dt_s;
    let points: Vec<&AllanPoint> = av
        .points
        .iter()
        .filter(|p| p.avar.is_finite() && p.avar > 0.0)
        .collect();
    if points.len() < 3 {
        return None;
    }
    // The ADEV minimum, if interior and followed by a significant rise (a later point whose
    // lower bound exceeds the minimum's upper bound).
    let minimum = points
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.avar.total_cmp(&b.1.avar))
        .filter(|&(i, p)| i > 0 && points[i + 1..].iter().any(|q| q.adev_lo > p.adev_hi))
        .map(|(_, p)| (p.tau_s, p.avar));
    let bias_instability = minimum.map(|(_, a)| a.sqrt() / BIAS_INSTABILITY_FACTOR);
    let (method, tau_c, sigma2) = match significant_gm(av, &points) {
        Some((tau_c, sigma2)) => (LowFrequencyMethod::AvarFit, tau_c, sigma2),
        None => {
            let (t, a) = minimum?;
            let (tau_c, sigma2) = gm_peaking_at(t, a, dt);
            (LowFrequencyMethod::BiasInstability, tau_c, sigma2)
        }
    };
    let (peak_tau_s, unit_peak) = gm_avar_peak(tau_c, dt);
    Some(LowFrequencyGm {
        method,
        correlation_time_s: tau_c,
        beta_per_s: 1.0 / tau_c,
        sigma_gm: sigma2.sqrt(),
        peak_tau_s,
        matched_avar: sigma2 * unit_peak,
        bias_instability,
        process: Process::gauss_markov(1.0 / tau_c, sigma2, dt),
    })
}

/// (τ_c [s], σ²_GM [u²]) of the WN + QN + RW + GM log-space fit, when the GM is significant.
fn significant_gm(av: &AllanVariance, points: &[&AllanPoint]) -> Option<(f64, f64)> {
    let dt = av.dt_s;
    let avar: Vec<f64> = points.iter().map(|p| p.avar).collect();
    let weights: Vec<f64> = points
        .iter()
        .map(|p| point_weight(av, p, AvlrWeighting::Edf))
        .collect();
    let base: Vec<Vec<f64>> = points
        .iter()
        .map(|p| {
            [NoiseTerm::WN, NoiseTerm::QN, NoiseTerm::RW]
                .map(|t| t.unit_avar(p.cluster_samples as f64, dt))
                .to_vec()
        })
        .collect();
    let fit_with = |ln_tau_c: f64| {
        let gm = Process::gauss_markov((-ln_tau_c).exp(), 1.0, dt);
        let basis: Vec<Vec<f64>> = base
            .iter()
            .zip(points)
            .map(|(row, p)| {
                let mut row = row.clone();
                row.push(gm.implied_avar(p.cluster_samples as f64));
                row
            })
            .collect();
        log_space_fit(&basis, &avar, &weights)
    };
    let without = log_space_fit(&base, &avar, &weights).objective;
    let (lo, hi) = (points[0].tau_s.ln(), points[points.len() - 1].tau_s.ln());
    let steps = ((hi - lo) / std::f64::consts::LN_2 * 8.0).ceil().max(2.0) as usize;
    let grid: Vec<f64> = (0..=steps)
        .map(|i| lo + (hi - lo) * i as f64 / steps as f64)
        .collect();
    let objectives: Vec<f64> = grid.iter().map(|&g| fit_with(g).objective).collect();
    let best = (0..grid.len())
        .min_by(|&a, &b| objectives[a].total_cmp(&objectives[b]))
        .expect("non-empty grid");
    // Golden section between the best point's neighbours.
    let (refined, minus_objective) = maximise(
        grid[best.saturating_sub(1)],
        grid[(best + 1).min(steps)],
        |x| -fit_with(x).objective,
    );
    let ln_tau_c = if objectives[best] < -minus_objective {
        grid[best]
    } else {
        refined
    };
    let fit = fit_with(ln_tau_c);
    let sigma2 = fit.coefficients[3];
    (sigma2 > 0.0 && without - fit.objective > chi2_quantile(0.95, 2.0))
        .then(|| (ln_tau_c.exp(), sigma2))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::simulate_model;
    use crate::stochastic::acf::{GmFit, GmFitOptions, acf_and_gauss_markov_fit};
    use crate::stochastic::allan::{
        AllanOptions, ReadingOptions, allan_variance, read_noise_terms,
    };

    #[test]
    fn the_catalogue_peak_is_the_continuous_one() {
        // g(x) = (2x − 3 + 4e^{−x} − e^{−2x})/x² peaks at x* = 1.892 6 with g* = 0.381 14
        // (solved independently: g'(x) = 0 ⇔ x(2 − 4e^{−x} + 2e^{−2x}) = 2(2x − 3 + 4e^{−x} − e^{−2x})).
        let (t, g) = gm_avar_peak(1000.0, 0.01);
        assert!((t / 1000.0 - 1.8926).abs() < 2e-4, "{t}");
        assert!((g - 0.381_14).abs() < 2e-5, "{g}");
        // Coarsely sampled GMs peak elsewhere relative to τ_c; the inverse follows.
        for (tau_c, dt) in [(0.5, 0.1), (3.0, 0.01), (400.0, 0.005)] {
            let (tp, _) = gm_avar_peak(tau_c, dt);
            let (back, sigma2) = gm_peaking_at(tp, 2.0, dt);
            assert!((back / tau_c - 1.0).abs() < 1e-6, "{tau_c} {dt}: {back}");
            let (_, unit) = gm_avar_peak(tau_c, dt);
            assert!((sigma2 * unit - 2.0).abs() < 1e-6);
        }
    }

    /// `seeds` simulations of `truth` (N samples at `dt`): how often the ACF fit finds no
    /// correlation, and the estimates.
    fn estimates(
        truth: &[Process],
        n: usize,
        dt: f64,
        seeds: u64,
    ) -> (usize, Vec<Option<LowFrequencyGm>>) {
        let mut acf_blind = 0;
        let mut out = Vec::new();
        for seed in 0..seeds {
            let x = simulate_model(truth, n, 300 + seed, 0);
            let (_, fit) = acf_and_gauss_markov_fit(&x, dt, &GmFitOptions::default()).expect("acf");
            acf_blind += usize::from(matches!(fit, GmFit::NoCorrelation { .. }));
            let av = allan_variance(&x, dt, &AllanOptions::default()).unwrap();
            out.push(low_frequency_gm(&av));
        }
        (acf_blind, out)
    }

    /// Range and geometric mean of the estimates' τ_c/τ and σ/σ_GM.
    fn ratios(gms: &[Option<LowFrequencyGm>], tau_c: f64, sigma: f64) -> [f64; 6] {
        let r: Vec<(f64, f64)> = gms
            .iter()
            .map(|g| {
                let g = g.expect("a GM");
                assert_eq!(g.method, LowFrequencyMethod::AvarFit);
                (g.correlation_time_s / tau_c, g.sigma_gm / sigma)
            })
            .collect();
        let range = |k: usize| {
            r.iter().fold((f64::INFINITY, 0.0f64), |(a, b), x| {
                let v = if k == 0 { x.0 } else { x.1 };
                (a.min(v), b.max(v))
            })
        };
        let geo = |k: usize| {
            (r.iter()
                .map(|x| if k == 0 { x.0 } else { x.1 }.ln())
                .sum::<f64>()
                / r.len() as f64)
                .exp()
        };
        let (t, s) = (range(0), range(1));
        [t.0, t.1, geo(0), s.0, s.1, geo(1)]
    }

    /// GM (τ_c 400 s, σ 7e-4 u) + white noise (σ 0.025 u per sample at 100 Hz, i.e.
    /// N = 2.5e-3 u·√s) + `extra`, 4 h, 20 seeds: the GM's lag-1 correlation 7.8e-4 lies below
    /// the ACF's white-noise band 1.96/√N = 1.6e-3, so the ACF cannot see it; the AV bump
    /// sticks out ≈ 20× above the white noise at T ≈ 760 s. Returns how often the ACF was
    /// blind and the ranges of τ̂/τ and σ̂/σ ([`ratios`]).
    fn recovery(label: &str, extra: &[Process]) -> (usize, [f64; 6]) {
        let dt = 0.01;
        let (tau_c, sigma_gm) = (400.0, 7e-4);
        let mut truth = vec![
            Process::gauss_markov(1.0 / tau_c, sigma_gm * sigma_gm, dt),
            Process::WhiteNoise {
                sigma2: 0.025f64.powi(2),
            },
        ];
        truth.extend_from_slice(extra);
        let seeds = 20;
        let (blind, gms) = estimates(&truth, 1_440_000, dt, seeds);
        let r = ratios(&gms, tau_c, sigma_gm);
        eprintln!(
            "{label}: ACF blind in {blind}/{seeds}; τ̂/τ in [{:.3}, {:.3}] (geometric mean \
             {:.3}), σ̂/σ in [{:.3}, {:.3}] (geometric mean {:.3})",
            r[0], r[1], r[2], r[3], r[4], r[5]
        );
        (blind, r)
    }

    #[test]
    fn recovers_a_gm_the_acf_cannot_see() {
        let (blind, r) = recovery("GM+WN", &[]);
        assert_eq!(blind, 20, "the ACF saw the GM");
        // Within a factor 2.5 in τ_c and 1.7 in σ on every seed (observed over 20 seeds:
        // τ̂/τ 0.44–1.55, geometric mean 0.78; σ̂/σ 0.62–1.41, geometric mean 0.92).
        assert!(r[0] > 0.4 && r[1] < 2.5, "{r:?}");
        assert!(r[3] > 0.6 && r[4] < 1.7, "{r:?}");
    }

    /// The same next to a random walk (K = 5e-6 u/√s) whose rise continues beyond the bump:
    /// the fit separates the two.
    #[test]
    fn recovers_a_gm_next_to_a_random_walk() {
        let (_, r) = recovery(
            "GM+WN+RW",
            &[Process::random_walk_from_coefficient(5e-6, 0.01)],
        );
        // Observed over 20 seeds: τ̂/τ 0.53–1.89, geometric mean 0.86; σ̂/σ 0.70–1.52.
        assert!(r[0] > 0.4 && r[1] < 2.5, "{r:?}");
        assert!(r[3] > 0.6 && r[4] < 1.7, "{r:?}");
    }

    #[test]
    fn without_a_gm_the_adev_minimum_is_read() {
        // WN + RW: no bump to fit; the GM is placed at the ADEV minimum, σ = ADEV_min/√g*.
        let dt = 0.01;
        let truth = [
            Process::WhiteNoise { sigma2: 1e-4 },
            Process::RandomWalk { gamma2: 1e-11 },
        ];
        let x = simulate_model(&truth, 1 << 20, 5, 0);
        let av = allan_variance(&x, dt, &AllanOptions::default()).unwrap();
        let reading = read_noise_terms(&av, &ReadingOptions::default());
        let gm = low_frequency_gm(&av).unwrap();
        assert_eq!(gm.method, LowFrequencyMethod::BiasInstability);
        let b = reading.bias_instability.unwrap();
        assert!((gm.bias_instability.unwrap() - b.value).abs() < 1e-15);
        // σ_GM = 0.6643 B / 0.6174 and the GM's AV peaks at τ_min, τ_c ≈ τ_min/1.8926.
        assert!((gm.sigma_gm / b.value - BIAS_INSTABILITY_FACTOR / 0.617_36).abs() < 2e-3);
        assert!((gm.peak_tau_s / b.tau_s - 1.0).abs() < 1e-6);
        assert!((gm.correlation_time_s * 1.8926 / b.tau_s - 1.0).abs() < 1e-3);
        assert!((gm.matched_avar / b.adev_min.powi(2) - 1.0).abs() < 1e-9);
        // White noise alone has neither a GM nor a minimum.
        let w = simulate_model(&[Process::WhiteNoise { sigma2: 1.0 }], 1 << 16, 1, 0);
        let av = allan_variance(&w, dt, &AllanOptions::default()).unwrap();
        assert_eq!(low_frequency_gm(&av), None);
    }
}
