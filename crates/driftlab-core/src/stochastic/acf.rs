//! Sample autocorrelation (ACF) and the first-order Gauss-Markov fit on it.
//!
//! # ACF
//! As in simts' `ACF` (biased estimator): with x̄ the sample mean,
//! γ̂(h) = (1/N) Σ_{t=0}^{N−1−h} (x_{t+h} − x̄)(x_t − x̄) [u²] and ρ̂(h) = γ̂(h)/γ̂(0), clipped
//! to [−1, 1]. It is computed by FFT in O(N log N): the de-meaned series is zero-padded to a
//! 2^a·3^b·5^c length M ≥ N + L (L = the largest lag wanted; M ≥ 2N − 1 for all lags), which
//! keeps the circular correlation free of wrap-around for every lag ≤ L, and γ̂ is the inverse
//! transform of |X|² divided by N. The plotting band is the white-noise band ±z_{1−α/2}/√N.
//! simts' default number of lags, ⌊10·log10 N⌋ ([`default_max_lag`]), suits a plot of a short
//! series; the Gauss-Markov fit on IMU data needs far longer lags and chooses its own
//! ([`GmFitOptions`]).
//!
//! # First-order Gauss-Markov fit
//! Model: x = GM(β, σ²_GM) + noise without memory. The GM part has ACF σ²_GM e^{−β h dt}; white
//! noise only adds to lag 0, so lag 0 is never fitted. The biased estimator has expectation
//! ≈ (1 − h/N) γ(h), and that taper is put into the model, so the fitted curve is
//! γ̂(h) ≈ σ²_GM e^{−β h dt} (1 − h/N) for the lags h₁ ≤ h ≤ h₂ of the fit window.
//!
//! 1. Screening: ρ̂(h₁) must lie above the white-noise band z/√N, else the series shows no
//!    (positive) correlation.
//! 2. Start value: the lag at which γ̂, averaged over the lags h..=h + ⌊h/4⌋, first falls
//!    below γ̂(h₁)/e (linearly interpolated) is about one correlation time after h₁, so
//!    β₀ = 1/((h_e − h₁) dt). The average, of constant relative width, keeps estimation noise
//!    from ending the search early at low SNR; it moves the crossing ≈ 11 % early, which the
//!    search below absorbs. No crossing within the search range (default N/20 lags, i.e. a
//!    record of at least 20 correlation times) means no resolvable GM (random walk, drift, or
//!    a correlation time too long for the record).
//! 3. Estimate: unweighted least squares of the model on γ̂(h₁..=h₂). For a given β the best
//!    σ²_GM is linear, σ²(β) = Σ γ̂ e / Σ e² with e_h = e^{−β h dt}(1 − h/N), so the problem
//!    is a 1-D minimisation of the profile residual S(β) = Σ (γ̂ − σ²(β) e)² over ln β: a grid
//!    of 81 points over β_c·[1/100, 100] and a golden-section search in the grid cell around
//!    the best point. Deterministic, no derivatives, no start-value sensitivity within the
//!    grid. A minimum on the grid's edge is reported as no correlation.
//! 4. Window: by default h₂ = 1 correlation time ([`FitWindow::CorrelationTimes`]), i.e. the
//!    lags from h₁ down to the 1/e level: the window is first set from β₀, then from the
//!    fitted β, and the fit repeated until h₂ no longer changes (at most 4 passes). Errors of
//!    γ̂ at neighbouring lags are strongly correlated and of about the same size at every lag
//!    (≈ σ²_GM √(τ_c/T), T = N dt), so lags beyond τ_c add noise faster than information.
//!    Simulations (GM + white noise, 300 τ_c, 40 records each) gave a relative sd of β̂ of
//!    8 %, 10 %, 12 %, 16 % and 20 % for windows of ¼, ½, 1, 2 and 5 τ_c (20 % for
//!    [`FitWindow::UntilBand`]; 11 % over 200 records for 1 τ_c); the AR(1)
//!    maximum-likelihood bound √(2τ_c/T) is 8 %. One τ_c keeps most of that efficiency while
//!    still fitting the decay rather than only its start.
//! 5. Uncertainty and significance: standard errors of (σ²_GM, β) from the linearised LS
//!    sandwich (JᵀJ)⁻¹ Jᵀ Σ J (JᵀJ)⁻¹, with Σ = Cov(γ̂(h), γ̂(j)) from Bartlett's formula,
//!    N Σ_{hj} ≈ Σ_k [γ(k)γ(k + j − h) + γ(k + j)γ(k − h)], evaluated for the fitted GM plus a
//!    white noise carrying the rest of the lag-0 variance (a Gaussian approximation that
//!    ignores the mean-removal bias, which is O(τ_c/T)). In the simulations above these
//!    standard errors matched the observed spread to within ~10 %. σ²_GM and β must each
//!    exceed z_{1−α/2} times their standard error, else the result is
//!    [`GmFit::NoCorrelation`] (carrying the refused fit as `tentative`).
//!
//! All lags are in samples unless a name ends in `_s` [s]; u is the series' unit.

use std::sync::Arc;

use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};
use serde::{Deserialize, Serialize};

use crate::stochastic::distributions::normal_quantile;
use crate::stochastic::process::Process;

/// Default confidence level 1 − α of the white-noise band and of the significance test.
pub const DEFAULT_CONFIDENCE: f64 = 0.95;

/// By default the 1/e crossing is searched up to lag N / `DEFAULT_SEARCH_DIVISOR`, i.e. the
/// record must span at least this many correlation times.
pub const DEFAULT_SEARCH_DIVISOR: usize = 20;

/// Errors of the ACF computation and of the fit's inputs.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum AcfError {
    #[error("the autocorrelation needs at least 2 samples, got {len}")]
    TooShort { len: usize },
    #[error("sample {index} is not finite ({value})")]
    NonFinite { index: usize, value: f64 },
    #[error("the series is constant (zero sample variance): its autocorrelation is undefined")]
    ZeroVariance,
    #[error("invalid {name} = {value}: {expected}")]
    InvalidParameter {
        name: &'static str,
        value: f64,
        expected: &'static str,
    },
    #[error("the fit needs the ACF up to lag {needed} at least, but it has lags up to {available}")]
    TooFewLags { needed: usize, available: usize },
}

/// simts' default number of lags, ⌊10·log10 N⌋, at most N − 1.
pub fn default_max_lag(n: usize) -> usize {
    if n < 2 {
        return 0;
    }
    ((10.0 * (n as f64).log10()).floor() as usize).min(n - 1)
}

/// Half-width z_{1−α/2}/√N of the band that contains ρ̂(h), h ≥ 1, of N white-noise samples
/// with probability `confidence` = 1 − α (asymptotically).
pub fn white_noise_band(n: usize, confidence: f64) -> Result<f64, AcfError> {
    Ok(two_sided_z(confidence)? / (n as f64).sqrt())
}

/// Biased sample autocovariance γ̂(0..=max_lag) [u²] of `x` (mean removed, divided by N) by
/// zero-padded FFT. `max_lag` is clamped to N − 1 (γ̂(h) = 0 beyond).
pub fn autocovariance(x: &[f64], max_lag: usize) -> Result<Vec<f64>, AcfError> {
    check_series(x)?;
    Ok(autocovariance_checked(x, mean(x), max_lag))
}

/// The ACF of one series, with its white-noise band, ready for plotting and fitting.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Acf {
    /// Number of samples N.
    pub n: usize,
    /// Sampling interval [s]; lag h is at h·dt seconds.
    pub dt: f64,
    /// Sample mean x̄ [u], removed before the products.
    pub mean: f64,
    /// γ̂(h) [u²] for h = 0..=max_lag.
    pub autocovariance: Vec<f64>,
    /// ρ̂(h) = γ̂(h)/γ̂(0) [-], clipped to [−1, 1].
    pub autocorrelation: Vec<f64>,
    /// Confidence level 1 − α of the band.
    pub confidence: f64,
    /// Band half-width z_{1−α/2}/√N [-] around ρ = 0.
    pub band: f64,
}

impl Acf {
    /// ACF of `x` sampled every `dt` seconds for lags 0..=`max_lag` (clamped to N − 1), with
    /// the white-noise band at `confidence`.
    pub fn compute(x: &[f64], dt: f64, max_lag: usize, confidence: f64) -> Result<Acf, AcfError> {
        check_dt(dt)?;
        let band = white_noise_band(x.len(), confidence)?;
        check_series(x)?;
        let x_mean = mean(x);
        let autocovariance = autocovariance_checked(x, x_mean, max_lag);
        let gamma0 = autocovariance[0];
        if gamma0 <= 0.0 {
            return Err(AcfError::ZeroVariance);
        }
        let autocorrelation = autocovariance
            .iter()
            .map(|g| (g / gamma0).clamp(-1.0, 1.0))
            .collect();
        Ok(Acf {
            n: x.len(),
            dt,
            mean: x_mean,
            autocovariance,
            autocorrelation,
            confidence,
            band,
        })
    }

    /// The largest lag held [samples].
    pub fn max_lag(&self) -> usize {
        self.autocovariance.len() - 1
    }

    /// Lag `h` in seconds.
    pub fn lag_s(&self, h: usize) -> f64 {
        h as f64 * self.dt
    }

    /// A copy holding only lags 0..=`max_lag` (e.g. the part to plot).
    pub fn head(&self, max_lag: usize) -> Acf {
        let len = (max_lag + 1).min(self.autocovariance.len());
        Acf {
            autocovariance: self.autocovariance[..len].to_vec(),
            autocorrelation: self.autocorrelation[..len].to_vec(),
            ..*self
        }
    }
}

/// Which lags the least-squares fit uses. All start at [`GmFitOptions::first_lag`] and hold
/// at least 3 lags (h₂ ≥ h₁ + 2) and at most those of the ACF.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FitWindow {
    /// Up to k correlation times: h₂ = k τ_c/dt rounded, iterated with the fitted τ_c.
    CorrelationTimes(f64),
    /// Up to the last lag before ρ̂ first enters the white-noise band ±z/√N.
    UntilBand,
    /// Up to a fixed lag [s]: h₂ = ⌊t/dt⌋.
    Seconds(f64),
}

/// The single method implemented, recorded in every estimate for provenance.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GmFitMethod {
    /// 1-D search over ln β of the least-squares residual with σ²_GM profiled out in closed
    /// form, on the biased autocovariance at lags ≥ 1 (see the module documentation).
    ProfileLeastSquares,
}

/// Options of the Gauss-Markov fit.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GmFitOptions {
    /// Confidence level 1 − α of the screening band and of the significance test; 0.95.
    pub confidence: f64,
    /// First lag fitted (≥ 1: lag 0 holds the white noise); 1. A larger value skips lags
    /// polluted by other short-memory noise (quantization noise is negative at lag 1).
    pub first_lag: usize,
    /// The lags fitted; 1 correlation time (module docs, step 4).
    pub window: FitWindow,
    /// The longest lag [s] searched for the 1/e crossing; `None` = N/20 samples.
    pub max_search_lag_s: Option<f64>,
}

impl Default for GmFitOptions {
    fn default() -> Self {
        GmFitOptions {
            confidence: DEFAULT_CONFIDENCE,
            first_lag: 1,
            window: FitWindow::CorrelationTimes(1.0),
            max_search_lag_s: None,
        }
    }
}

impl GmFitOptions {
    /// Checks the option values.
    pub fn validate(&self) -> Result<(), AcfError> {
        two_sided_z(self.confidence)?;
        if self.first_lag == 0 {
            return Err(invalid("first_lag", 0.0, "must be at least 1"));
        }
        match self.window {
            FitWindow::CorrelationTimes(k) if !(k.is_finite() && k > 0.0) => {
                return Err(invalid("window correlation times", k, "must be > 0"));
            }
            FitWindow::Seconds(t) if !(t.is_finite() && t > 0.0) => {
                return Err(invalid("window seconds", t, "must be > 0"));
            }
            _ => {}
        }
        if let Some(t) = self.max_search_lag_s
            && !(t.is_finite() && t > 0.0)
        {
            return Err(invalid("max_search_lag_s", t, "must be > 0"));
        }
        Ok(())
    }

    /// The longest lag [samples] searched for the 1/e crossing, for N samples every `dt` s.
    pub fn search_max_lag(&self, n: usize, dt: f64) -> usize {
        let lag = match self.max_search_lag_s {
            Some(t) => lags_in(t, dt),
            None => n / DEFAULT_SEARCH_DIVISOR,
        };
        lag.min(n.saturating_sub(1))
    }

    /// How many lags the ACF passed to [`fit_gauss_markov`] should hold so that no window is
    /// cut short: the search range, times k for [`FitWindow::CorrelationTimes`] (a crossing
    /// at the end of the search range asks for k times that), at most N − 1.
    pub fn required_max_lag(&self, n: usize, dt: f64) -> usize {
        let search = self.search_max_lag(n, dt);
        let lag = match self.window {
            FitWindow::CorrelationTimes(k) => (search as f64 * k.max(1.0)).ceil() as usize,
            FitWindow::UntilBand => search,
            FitWindow::Seconds(t) => search.max(lags_in(t, dt)),
        };
        lag.min(n.saturating_sub(1))
    }
}

/// Why a series was judged to have no (fittable) first-order Gauss-Markov component.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum NoCorrelationReason {
    /// ρ̂ at the first fitted lag is not above the white-noise band.
    NotAboveBand { lag: usize, rho: f64, band: f64 },
    /// γ̂ never fell below γ̂(first_lag)/e within the search range.
    NoOneOverECrossing {
        max_lag: usize,
        max_lag_s: f64,
        rho_at_max_lag: f64,
    },
    /// The least-squares minimum lies on the edge of the β search range around
    /// `search_center` [1/s].
    SearchBoundary { beta: f64, search_center: f64 },
    /// β [1/s] is not above z times its standard error [1/s]: the ACF shows correlation but
    /// not its time scale (typically a correlation time of a few samples at low SNR).
    BetaUndetermined { beta: f64, beta_se: f64, z: f64 },
    /// σ²_GM [u²] is not above z times its standard error [u²].
    VarianceNotSignificant {
        sigma2_gm: f64,
        sigma2_gm_se: f64,
        z: f64,
    },
}

impl std::fmt::Display for NoCorrelationReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            NoCorrelationReason::NotAboveBand { lag, rho, band } => write!(
                f,
                "the autocorrelation at lag {lag} ({rho:.3e}) is not above the white-noise band ({band:.3e})"
            ),
            NoCorrelationReason::NoOneOverECrossing {
                max_lag,
                max_lag_s,
                rho_at_max_lag,
            } => write!(
                f,
                "the autocovariance does not fall below 1/e of its first fitted lag within {max_lag} lags ({max_lag_s} s; ρ there = {rho_at_max_lag:.3})"
            ),
            NoCorrelationReason::SearchBoundary {
                beta,
                search_center,
            } => write!(
                f,
                "the least-squares β ({beta:.3e} 1/s) lies on the edge of the search range around {search_center:.3e} 1/s"
            ),
            NoCorrelationReason::BetaUndetermined { beta, beta_se, z } => write!(
                f,
                "the fitted β ({beta:.3e} 1/s) is not above {z:.2} standard errors ({beta_se:.3e} 1/s)"
            ),
            NoCorrelationReason::VarianceNotSignificant {
                sigma2_gm,
                sigma2_gm_se,
                z,
            } => write!(
                f,
                "the fitted variance {sigma2_gm:.3e} is not above {z:.2} standard errors ({sigma2_gm_se:.3e})"
            ),
        }
    }
}

/// A fitted first-order Gauss-Markov process.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GmEstimate {
    /// Inverse correlation time β [1/s].
    pub beta: f64,
    /// Correlation time τ_c = 1/β [s].
    pub correlation_time_s: f64,
    /// Stationary variance σ²_GM [u²].
    pub sigma2_gm: f64,
    /// σ_GM = √σ²_GM [u].
    pub sigma_gm: f64,
    /// Approximate standard error of β [1/s] (Bartlett sandwich, see the module docs).
    pub beta_se: f64,
    /// Approximate standard error of σ²_GM [u²].
    pub sigma2_gm_se: f64,
    /// The start value β₀ from the 1/e crossing [1/s].
    pub beta_start: f64,
    /// γ̂(0) − σ²_GM [u²]: the variance at lag 0 not explained by the GM (white noise and
    /// other memoryless noise).
    pub lag0_excess_variance: f64,
    /// First and last lag fitted [samples].
    pub first_lag: usize,
    pub last_lag: usize,
    /// The same in seconds.
    pub first_lag_s: f64,
    pub last_lag_s: f64,
    /// RMS of γ̂(h) − σ²_GM e^{−β h dt}(1 − h/N) over the fitted lags [u²].
    pub residual_rms: f64,
    pub method: GmFitMethod,
    /// The window rule that chose the lags.
    pub window: FitWindow,
    /// Confidence level of the screening and significance test.
    pub confidence: f64,
    /// Number of samples and sampling interval [s] of the series.
    pub n: usize,
    pub dt: f64,
    /// The same process in the catalogue's per-sample AR(1) form, for the filters.
    pub process: Process,
}

/// Result of the Gauss-Markov fit of one series.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum GmFit {
    Fitted(GmEstimate),
    /// No GM found. When the fit itself succeeded but failed a significance test
    /// (`VarianceNotSignificant` with σ²_GM > 0, `BetaUndetermined`), `tentative` holds it,
    /// so that a caller may still use it knowingly (e.g. to reproduce a published filter
    /// built from an insignificant ACF fit); otherwise `None`.
    NoCorrelation {
        reason: NoCorrelationReason,
        tentative: Option<Box<GmEstimate>>,
    },
}

impl GmFit {
    /// The estimate, if a GM was found.
    pub fn estimate(&self) -> Option<&GmEstimate> {
        match self {
            GmFit::Fitted(estimate) => Some(estimate),
            GmFit::NoCorrelation { .. } => None,
        }
    }

    /// The fitted process (catalogue AR(1) form), if a GM was found.
    pub fn process(&self) -> Option<Process> {
        self.estimate().map(|e| e.process)
    }
}

/// Computes the ACF of `x` (sampled every `dt` s) up to [`GmFitOptions::required_max_lag`]
/// and fits a first-order Gauss-Markov process to it.
pub fn acf_and_gauss_markov_fit(
    x: &[f64],
    dt: f64,
    options: &GmFitOptions,
) -> Result<(Acf, GmFit), AcfError> {
    options.validate()?;
    check_dt(dt)?;
    let max_lag = options.required_max_lag(x.len(), dt);
    let acf = Acf::compute(x, dt, max_lag, options.confidence)?;
    let fit = fit_gauss_markov(&acf, options)?;
    Ok((acf, fit))
}

/// Fits a first-order Gauss-Markov process to a computed ACF (method: module docs). Uses at
/// most the lags `acf` holds; compute it to [`GmFitOptions::required_max_lag`] lags so that
/// no window is cut short.
pub fn fit_gauss_markov(acf: &Acf, options: &GmFitOptions) -> Result<GmFit, AcfError> {
    options.validate()?;
    check_dt(acf.dt)?;
    let (n, dt) = (acf.n, acf.dt);
    let gamma = &acf.autocovariance;
    let available = acf.max_lag();
    let h1 = options.first_lag;
    if h1 + 2 > available {
        return Err(AcfError::TooFewLags {
            needed: h1 + 2,
            available,
        });
    }
    let search_max = options.search_max_lag(n, dt).clamp(h1 + 2, available);
    let z = two_sided_z(options.confidence)?;
    let band = z / (n as f64).sqrt();
    let no_correlation = |reason| {
        Ok(GmFit::NoCorrelation {
            reason,
            tentative: None,
        })
    };

    // 1. Screening.
    let rho1 = acf.autocorrelation[h1];
    if rho1 <= band {
        return no_correlation(NoCorrelationReason::NotAboveBand {
            lag: h1,
            rho: rho1,
            band,
        });
    }

    // 2. Start value from the 1/e crossing, relative to γ̂(h₁), of γ̂ smoothed over the lags
    //    h..=h + ⌊h/SMOOTHING_DIVISOR⌋ (a window of constant relative width, so that noise
    //    at long lags does not end the search early).
    let target = gamma[h1] / std::f64::consts::E;
    let mut prefix = Vec::with_capacity(available + 2);
    prefix.push(0.0);
    for g in gamma {
        prefix.push(prefix.last().unwrap() + g);
    }
    let smoothed = |h: usize| {
        let end = (h + h / SMOOTHING_DIVISOR).min(available);
        (prefix[end + 1] - prefix[h]) / (end + 1 - h) as f64
    };
    let Some(h_e) = (h1 + 1..=search_max).find(|&h| smoothed(h) <= target) else {
        return no_correlation(NoCorrelationReason::NoOneOverECrossing {
            max_lag: search_max,
            max_lag_s: search_max as f64 * dt,
            rho_at_max_lag: acf.autocorrelation[search_max],
        });
    };
    // Interpolated within [h_e − 1, h_e]; the smoothed value at h₁ itself may already be
    // below the target when h₁ ≥ 4, hence the clamps (at least half a lag after h₁).
    let (before, after) = (smoothed(h_e - 1), smoothed(h_e));
    let fraction = if before > after {
        ((before - target) / (before - after)).clamp(0.0, 1.0)
    } else {
        1.0
    };
    let crossing = (h_e - 1) as f64 + fraction;
    let beta_start = 1.0 / ((crossing - h1 as f64).max(0.5) * dt);

    // 3.–4. Profile least squares, re-windowed until the window is stable.
    let mut beta_ref = beta_start;
    let mut fit: Option<(usize, ProfileFit)> = None;
    for _ in 0..MAX_WINDOW_PASSES {
        let h2 = window_end(options.window, beta_ref, acf, h1, band).clamp(h1 + 2, available);
        if fit.as_ref().is_some_and(|(last, _)| *last == h2) {
            break;
        }
        let pass = profile_fit(&gamma[h1..=h2], h1, n, beta_ref * dt);
        if pass.at_boundary {
            return no_correlation(NoCorrelationReason::SearchBoundary {
                beta: pass.b / dt,
                search_center: beta_ref,
            });
        }
        beta_ref = pass.b / dt;
        fit = Some((h2, pass));
        if !matches!(options.window, FitWindow::CorrelationTimes(_)) {
            break;
        }
    }
    let (h2, pass) = fit.expect("at least one window pass runs");
    let len = h2 - h1 + 1;

    // 5. Uncertainty and significance.
    let lag0_excess = gamma[0] - pass.s;
    let cov = sandwich_covariance(h1, len, n, dt, pass.b, pass.s, lag0_excess.max(0.0));
    let (sigma2_gm_se, beta_se) = (cov[0][0].sqrt(), cov[1][1].sqrt());
    let beta = pass.b / dt;
    let estimate = GmEstimate {
        beta,
        correlation_time_s: 1.0 / beta,
        sigma2_gm: pass.s,
        sigma_gm: pass.s.sqrt(),
        beta_se,
        sigma2_gm_se,
        beta_start,
        lag0_excess_variance: lag0_excess,
        first_lag: h1,
        last_lag: h2,
        first_lag_s: h1 as f64 * dt,
        last_lag_s: h2 as f64 * dt,
        residual_rms: (pass.rss / len as f64).sqrt(),
        method: GmFitMethod::ProfileLeastSquares,
        window: options.window,
        confidence: options.confidence,
        n,
        dt,
        process: Process::gauss_markov(beta, pass.s, dt),
    };
    // A NaN standard error (degenerate fit) makes the comparison false: "not significant".
    let significant = |value: f64, se: f64| value > z * se;
    let reason = if !significant(pass.s, sigma2_gm_se) {
        NoCorrelationReason::VarianceNotSignificant {
            sigma2_gm: pass.s,
            sigma2_gm_se,
            z,
        }
    } else if !significant(beta, beta_se) {
        NoCorrelationReason::BetaUndetermined { beta, beta_se, z }
    } else {
        return Ok(GmFit::Fitted(estimate));
    };
    Ok(GmFit::NoCorrelation {
        reason,
        tentative: (pass.s > 0.0).then(|| Box::new(estimate)),
    })
}

/// The 1/e crossing is searched on γ̂ averaged over lags h..=h + ⌊h/SMOOTHING_DIVISOR⌋.
const SMOOTHING_DIVISOR: usize = 4;
/// Window passes of [`FitWindow::CorrelationTimes`] before the last window is kept.
const MAX_WINDOW_PASSES: usize = 4;
/// Grid of the ln β search: this many points over β_c·[1/SPAN, SPAN].
const GRID_POINTS: usize = 81;
const GRID_SPAN: f64 = 100.0;
/// Golden-section iterations inside one grid cell (width ln(100)/40 ≈ 0.115 in ln β per
/// side): 0.618^60 · 0.23 ≈ 7e-14, well below the estimator's noise.
const GOLDEN_ITERATIONS: usize = 60;

/// Last fitted lag of `window` for the current β estimate [1/s].
fn window_end(window: FitWindow, beta: f64, acf: &Acf, h1: usize, band: f64) -> usize {
    match window {
        FitWindow::CorrelationTimes(k) => {
            let lag = (k / (beta * acf.dt)).round();
            if lag.is_finite() && lag < usize::MAX as f64 {
                lag as usize
            } else {
                usize::MAX
            }
        }
        FitWindow::UntilBand => acf.autocorrelation[h1..]
            .iter()
            .position(|&r| r <= band)
            .map_or(acf.max_lag(), |i| h1 + i - 1),
        FitWindow::Seconds(t) => lags_in(t, acf.dt),
    }
}

/// The best (b, σ²) of the profile least squares on one window; b = β dt [1/sample].
struct ProfileFit {
    b: f64,
    s: f64,
    rss: f64,
    at_boundary: bool,
}

/// Model basis e_i = e^{−b h}(1 − h/N), h = h₁ + i, written into `basis`.
fn fill_basis(basis: &mut [f64], h1: usize, n: usize, b: f64) {
    let ratio = (-b).exp();
    let mut decay = (-b * h1 as f64).exp();
    let inv_n = 1.0 / n as f64;
    for (i, e) in basis.iter_mut().enumerate() {
        *e = decay * (1.0 - (h1 + i) as f64 * inv_n);
        decay *= ratio;
    }
}

/// σ²(b) in closed form and the residual sum of squares S(b), given the basis for b.
fn profile_at(gamma: &[f64], basis: &[f64]) -> (f64, f64) {
    let (mut ge, mut ee) = (0.0, 0.0);
    for (g, e) in gamma.iter().zip(basis) {
        ge += g * e;
        ee += e * e;
    }
    // The basis can underflow to zero for huge b: then σ² = 0 and S = Σ γ̂².
    let s = if ee > 0.0 { ge / ee } else { 0.0 };
    let rss = gamma
        .iter()
        .zip(basis)
        .map(|(g, e)| (g - s * e).powi(2))
        .sum();
    (s, rss)
}

/// Minimises S over ln b on the grid around `b_center`, then by golden section.
fn profile_fit(gamma: &[f64], h1: usize, n: usize, b_center: f64) -> ProfileFit {
    let mut basis = vec![0.0; gamma.len()];
    let mut eval = |ln_b: f64| {
        fill_basis(&mut basis, h1, n, ln_b.exp());
        profile_at(gamma, &basis)
    };
    let (lo, hi) = (
        b_center.ln() - GRID_SPAN.ln(),
        b_center.ln() + GRID_SPAN.ln(),
    );
    let step = (hi - lo) / (GRID_POINTS - 1) as f64;
    let grid = |i: usize| lo + step * i as f64;
    let (mut best_i, mut best_rss) = (0, f64::INFINITY);
    for i in 0..GRID_POINTS {
        let (_, rss) = eval(grid(i));
        if rss < best_rss {
            (best_i, best_rss) = (i, rss);
        }
    }
    if best_i == 0 || best_i == GRID_POINTS - 1 {
        let ln_b = grid(best_i);
        let (s, rss) = eval(ln_b);
        return ProfileFit {
            b: ln_b.exp(),
            s,
            rss,
            at_boundary: true,
        };
    }
    // Golden section on [grid(i − 1), grid(i + 1)], keeping the best point seen.
    let inv_phi = (5f64.sqrt() - 1.0) / 2.0;
    let (mut a, mut c) = (grid(best_i - 1), grid(best_i + 1));
    let mut x1 = c - inv_phi * (c - a);
    let mut x2 = a + inv_phi * (c - a);
    let (mut f1, mut f2) = (eval(x1).1, eval(x2).1);
    let (mut best_x, mut best_f) = (grid(best_i), best_rss);
    for _ in 0..GOLDEN_ITERATIONS {
        if f1 < f2 {
            c = x2;
            (x2, f2) = (x1, f1);
            x1 = c - inv_phi * (c - a);
            f1 = eval(x1).1;
        } else {
            a = x1;
            (x1, f1) = (x2, f2);
            x2 = a + inv_phi * (c - a);
            f2 = eval(x2).1;
        }
        for (x, f) in [(x1, f1), (x2, f2)] {
            if f < best_f {
                (best_x, best_f) = (x, f);
            }
        }
    }
    let (s, rss) = eval(best_x);
    ProfileFit {
        b: best_x.exp(),
        s,
        rss,
        at_boundary: false,
    }
}

/// Covariance of (σ²_GM, β) of the unweighted LS fit on lags h₁..h₁+len−1: the sandwich
/// A⁻¹BA⁻¹ with A = JᵀJ, B = JᵀΣJ, J = [e, −σ² h dt e] the model's Jacobian, and Σ the
/// Bartlett covariance of γ̂ for γ(k) = w δ_k + s φ^{|k|}, φ = e^{−b}.
///
/// uᵀΣv = (1/N)[Σ_m R_uv(m) g(|m|) + Σ_m C_uv(m) g(m + 2h₁)], with g = γ ⋆ γ in closed form
/// (`bartlett_g`), R_uv the cross-correlation and C_uv the convolution of u and v (local lag
/// indices), both by FFT.
fn sandwich_covariance(
    h1: usize,
    len: usize,
    n: usize,
    dt: f64,
    b: f64,
    s: f64,
    w: f64,
) -> [[f64; 2]; 2] {
    let mut e = vec![0.0; len];
    fill_basis(&mut e, h1, n, b);
    let d: Vec<f64> = e
        .iter()
        .enumerate()
        .map(|(i, ei)| (h1 + i) as f64 * dt * ei)
        .collect();
    let size = fast_fft_len(2 * len - 1);
    let plans = FftPlans::new(size);
    let spectrum = |v: &[f64]| {
        let mut buf: Vec<Complex<f64>> = v.iter().map(|&x| Complex::new(x, 0.0)).collect();
        buf.resize(size, Complex::new(0.0, 0.0));
        plans.forward(&mut buf);
        buf
    };
    let (spec_e, spec_d) = (spectrum(&e), spectrum(&d));
    let g: Vec<f64> = (0..2 * len + 2 * h1)
        .map(|m| bartlett_g(m, b, s, w))
        .collect();
    let quad = |u: &[Complex<f64>], v: &[Complex<f64>]| {
        let mut corr: Vec<Complex<f64>> = u.iter().zip(v).map(|(a, c)| a.conj() * c).collect();
        let mut conv: Vec<Complex<f64>> = u.iter().zip(v).map(|(a, c)| a * c).collect();
        plans.inverse(&mut corr);
        plans.inverse(&mut conv);
        let mut total = 0.0;
        for m in 0..len {
            // R_uv(m) at index m, R_uv(−m) at index size − m.
            total += corr[m].re * g[m];
            if m > 0 {
                total += corr[size - m].re * g[m];
            }
        }
        for (m, c) in conv.iter().enumerate().take(2 * len - 1) {
            total += c.re * g[m + 2 * h1];
        }
        total / (size as f64 * n as f64)
    };
    let (q_ee, q_ed, q_dd) = (
        quad(&spec_e, &spec_e),
        quad(&spec_e, &spec_d),
        quad(&spec_d, &spec_d),
    );
    let (mut a_ee, mut a_ed, mut a_dd) = (0.0, 0.0, 0.0);
    for (ei, di) in e.iter().zip(&d) {
        a_ee += ei * ei;
        a_ed += ei * di;
        a_dd += di * di;
    }
    let a = [[a_ee, -s * a_ed], [-s * a_ed, s * s * a_dd]];
    let bm = [[q_ee, -s * q_ed], [-s * q_ed, s * s * q_dd]];
    let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
    if !(det.is_finite() && det > 0.0) {
        return [[f64::NAN; 2]; 2];
    }
    let inv = [
        [a[1][1] / det, -a[0][1] / det],
        [-a[1][0] / det, a[0][0] / det],
    ];
    let prod = |x: &[[f64; 2]; 2], y: &[[f64; 2]; 2]| {
        let mut out = [[0.0; 2]; 2];
        for (i, row) in out.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = x[i][0] * y[0][j] + x[i][1] * y[1][j];
            }
        }
        out
    };
    prod(&prod(&inv, &bm), &inv)
}

/// g(m) = Σ_k γ(k)γ(k + m), m ≥ 0, for γ(k) = w δ_k + s φ^{|k|}, φ = e^{−b}:
/// w² δ_m + 2ws φ^m + s² φ^m (m + (1 + φ²)/(1 − φ²)).
fn bartlett_g(m: usize, b: f64, s: f64, w: f64) -> f64 {
    let phi_m = (-b * m as f64).exp();
    let phi2 = (-2.0 * b).exp();
    let coth = (1.0 + phi2) / -(-2.0 * b).exp_m1();
    let white = if m == 0 { w * w } else { 0.0 };
    white + 2.0 * w * s * phi_m + s * s * phi_m * (m as f64 + coth)
}

/// A forward FFT plan with its scratch buffer. Inverse transforms reuse it through
/// IFFT(y) = conj(FFT(conj(y))): planning (twiddle tables) costs as much as a transform at
/// these sizes, so one plan instead of two saves about a third of the ACF's run time.
struct FftPlans {
    forward: Arc<dyn Fft<f64>>,
    scratch: std::cell::RefCell<Vec<Complex<f64>>>,
}

impl FftPlans {
    fn new(size: usize) -> FftPlans {
        let forward = FftPlanner::new().plan_fft_forward(size);
        let scratch_len = forward.get_inplace_scratch_len();
        FftPlans {
            forward,
            scratch: std::cell::RefCell::new(vec![Complex::new(0.0, 0.0); scratch_len]),
        }
    }

    /// Unnormalised forward transform in place.
    fn forward(&self, buf: &mut [Complex<f64>]) {
        self.forward
            .process_with_scratch(buf, &mut self.scratch.borrow_mut());
    }

    /// Unnormalised inverse transform in place (divide by the size afterwards).
    fn inverse(&self, buf: &mut [Complex<f64>]) {
        buf.iter_mut().for_each(|c| *c = c.conj());
        self.forward(buf);
        buf.iter_mut().for_each(|c| *c = c.conj());
    }
}

/// γ̂(0..=max_lag) of a checked series with mean `x_mean`.
fn autocovariance_checked(x: &[f64], x_mean: f64, max_lag: usize) -> Vec<f64> {
    let n = x.len();
    let max_lag = max_lag.min(n - 1);
    let size = fast_fft_len(n + max_lag);
    let mut buf: Vec<Complex<f64>> = Vec::with_capacity(size);
    buf.extend(x.iter().map(|&v| Complex::new(v - x_mean, 0.0)));
    buf.resize(size, Complex::new(0.0, 0.0));
    let plans = FftPlans::new(size);
    plans.forward(&mut buf);
    for c in buf.iter_mut() {
        *c = Complex::new(c.norm_sqr(), 0.0);
    }
    // |X|² is real, so its inverse transform is conj(FFT(|X|²)); only the real part is used.
    plans.forward(&mut buf);
    let scale = 1.0 / (size as f64 * n as f64);
    buf[..=max_lag].iter().map(|c| c.re * scale).collect()
}

/// The smallest 2^a·3^b·5^c ≥ `min_len` (sizes rustfft transforms fastest).
fn fast_fft_len(min_len: usize) -> usize {
    let target = min_len.max(1);
    let mut best = target.next_power_of_two();
    let mut p5 = 1;
    while p5 < best {
        let mut p35 = p5;
        while p35 < best {
            let mut m = p35;
            while m < target {
                m *= 2;
            }
            best = best.min(m);
            p35 *= 3;
        }
        p5 *= 5;
    }
    best
}

fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

fn check_series(x: &[f64]) -> Result<(), AcfError> {
    if x.len() < 2 {
        return Err(AcfError::TooShort { len: x.len() });
    }
    if let Some((index, &value)) = x.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(AcfError::NonFinite { index, value });
    }
    Ok(())
}

fn check_dt(dt: f64) -> Result<(), AcfError> {
    if dt.is_finite() && dt > 0.0 {
        Ok(())
    } else {
        Err(invalid("dt", dt, "the sampling interval must be > 0 s"))
    }
}

fn invalid(name: &'static str, value: f64, expected: &'static str) -> AcfError {
    AcfError::InvalidParameter {
        name,
        value,
        expected,
    }
}

/// ⌊t/dt⌋ lags, saturating.
fn lags_in(t: f64, dt: f64) -> usize {
    let lags = (t / dt).floor();
    if lags < usize::MAX as f64 {
        lags as usize
    } else {
        usize::MAX
    }
}

/// z_{1−α/2} for `confidence` = 1 − α ∈ (0, 1), as −Φ⁻¹(α/2) (accurate for α → 0).
fn two_sided_z(confidence: f64) -> Result<f64, AcfError> {
    if confidence > 0.0 && confidence < 1.0 {
        Ok(-normal_quantile((1.0 - confidence) / 2.0))
    } else {
        Err(invalid(
            "confidence",
            confidence,
            "must lie strictly between 0 and 1",
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::simulate_model;

    fn assert_rel(actual: f64, expected: f64, tol: f64, what: &str) {
        let rel = ((actual - expected) / expected).abs();
        assert!(
            rel <= tol,
            "{what}: actual {actual:e}, expected {expected:e}, relative error {rel:e} > {tol:e}"
        );
    }

    /// Direct O(N·L) biased autocovariance, the definition written out.
    fn naive_autocovariance(x: &[f64], max_lag: usize) -> Vec<f64> {
        let n = x.len();
        let m = x.iter().sum::<f64>() / n as f64;
        (0..=max_lag)
            .map(|h| (0..n - h).map(|t| (x[t + h] - m) * (x[t] - m)).sum::<f64>() / n as f64)
            .collect()
    }

    #[test]
    fn hand_computed_acf() {
        // x = 1, 2, 3, 4, 5: x̄ = 3, deviations d = −2, −1, 0, 1, 2, N = 5.
        // γ̂(0) = (4 + 1 + 0 + 1 + 4)/5 = 2
        // γ̂(1) = (d₀d₁ + d₁d₂ + d₂d₃ + d₃d₄)/5 = (2 + 0 + 0 + 2)/5 = 0.8
        // γ̂(2) = (d₀d₂ + d₁d₃ + d₂d₄)/5 = (0 − 1 + 0)/5 = −0.2
        // γ̂(3) = (d₀d₃ + d₁d₄)/5 = (−2 − 2)/5 = −0.8
        // γ̂(4) = d₀d₄/5 = −4/5 = −0.8
        // ρ̂ = 1, 0.4, −0.1, −0.4, −0.4.
        let x = [1.0, 2.0, 3.0, 4.0, 5.0];
        let acf = Acf::compute(&x, 0.5, 10, 0.95).unwrap();
        assert_eq!(acf.max_lag(), 4, "max_lag is clamped to N − 1");
        let gamma = [2.0, 0.8, -0.2, -0.8, -0.8];
        let rho = [1.0, 0.4, -0.1, -0.4, -0.4];
        for h in 0..5 {
            assert!((acf.autocovariance[h] - gamma[h]).abs() < 1e-15, "γ̂({h})");
            assert!((acf.autocorrelation[h] - rho[h]).abs() < 1e-15, "ρ̂({h})");
        }
        assert_eq!(acf.mean, 3.0);
        assert_eq!(acf.lag_s(3), 1.5);
        // Band: z_{0.975}/√5.
        assert_rel(acf.band, 1.959_963_984_540_054 / 5f64.sqrt(), 1e-14, "band");
        let head = acf.head(2);
        assert_eq!(head.autocovariance.len(), 3);
        assert_eq!(head.autocorrelation[2], acf.autocorrelation[2]);
    }

    #[test]
    fn fft_matches_naive_on_random_data() {
        // Random data with a large mean (as an accelerometer's −g): both the mean removal
        // and the FFT must stay accurate. Several lengths exercise different FFT sizes.
        for (len, seed) in [(2usize, 1u64), (3, 2), (97, 3), (1000, 4), (2049, 5)] {
            let x: Vec<f64> = simulate_model(
                &[
                    Process::WhiteNoise { sigma2: 1.0 },
                    Process::Ar1 {
                        phi: 0.9,
                        sigma2: 0.5,
                    },
                ],
                len,
                seed,
                0,
            )
            .iter()
            .map(|v| v - 9.8)
            .collect();
            let naive = naive_autocovariance(&x, len - 1);
            for max_lag in [0, len / 3, len - 1] {
                let fft = autocovariance(&x, max_lag).unwrap();
                assert_eq!(fft.len(), max_lag + 1);
                for h in 0..=max_lag {
                    assert!(
                        (fft[h] - naive[h]).abs() <= 1e-12 * naive[0],
                        "N = {len}, lag {h}: {} vs {}",
                        fft[h],
                        naive[h]
                    );
                }
            }
        }
    }

    #[test]
    fn default_lags_band_and_errors() {
        assert_eq!(default_max_lag(1_000), 30);
        assert_eq!(default_max_lag(1_000_000), 60);
        assert_eq!(default_max_lag(5), 4); // ⌊10·log10 5⌋ = 6, clamped to N − 1
        assert_eq!(default_max_lag(1), 0);
        assert_rel(
            white_noise_band(10_000, 0.99).unwrap(),
            2.575_829_303_548_900_4 / 100.0,
            1e-14,
            "99 % band",
        );
        assert_eq!(
            autocovariance(&[1.0], 0),
            Err(AcfError::TooShort { len: 1 })
        );
        assert!(matches!(
            autocovariance(&[1.0, f64::NAN, 2.0], 1),
            Err(AcfError::NonFinite { index: 1, .. })
        ));
        assert_eq!(
            Acf::compute(&[2.0; 8], 0.01, 3, 0.95),
            Err(AcfError::ZeroVariance)
        );
        assert!(Acf::compute(&[1.0, 2.0], 0.0, 1, 0.95).is_err());
        assert!(Acf::compute(&[1.0, 2.0], 0.01, 1, 1.0).is_err());
        let bad = GmFitOptions {
            first_lag: 0,
            ..GmFitOptions::default()
        };
        assert!(bad.validate().is_err());
        let bad = GmFitOptions {
            window: FitWindow::CorrelationTimes(-1.0),
            ..GmFitOptions::default()
        };
        assert!(bad.validate().is_err());
    }

    #[test]
    fn fast_fft_lengths() {
        assert_eq!(fast_fft_len(0), 1);
        assert_eq!(fast_fft_len(7), 8);
        assert_eq!(fast_fft_len(11), 12);
        assert_eq!(fast_fft_len(1_000_001), 1_012_500); // 2^2·3^4·5^5
        assert_eq!(fast_fft_len(1 << 20), 1 << 20);
        let smooth = |k: usize| {
            let mut r = k;
            for p in [2, 3, 5] {
                while r.is_multiple_of(p) {
                    r /= p;
                }
            }
            r == 1
        };
        for target in 1..2000 {
            let m = fast_fft_len(target);
            assert!(m >= target && smooth(m), "{target} → {m}");
            // No 5-smooth number lies in [target, m).
            assert!((target..m).all(|k| !smooth(k)), "{target} → {m}");
        }
    }

    #[test]
    fn two_sided_normal_quantiles() {
        // z_{1−α/2}; reference values from scipy.stats.norm.isf(α/2).
        let cases = [
            (0.5, 0.674_489_750_196_081_7),
            (0.9, 1.644_853_626_951_472_2),
            (0.95, 1.959_963_984_540_054),
            (0.99, 2.575_829_303_548_900_4),
            (0.998, 3.090_232_306_167_813_5),
            (1.0 - 2e-10, 6.361_340_889_697_422), // for the double nearest 1 − 2e-10
        ];
        for (confidence, z) in cases {
            assert_rel(two_sided_z(confidence).unwrap(), z, 1e-12, "z");
        }
        assert!(two_sided_z(0.0).is_err() && two_sided_z(1.0).is_err());
        assert!(two_sided_z(f64::NAN).is_err());
    }

    /// An ACF holding exactly the expectation of the model: γ(h) = w δ_h + s e^{−βh dt}(1 − h/N).
    fn exact_acf(n: usize, dt: f64, beta: f64, s: f64, w: f64, max_lag: usize) -> Acf {
        let autocovariance: Vec<f64> = (0..=max_lag)
            .map(|h| {
                let white = if h == 0 { w } else { 0.0 };
                white + s * (-beta * h as f64 * dt).exp() * (1.0 - h as f64 / n as f64)
            })
            .collect();
        let autocorrelation = autocovariance
            .iter()
            .map(|g| g / autocovariance[0])
            .collect();
        Acf {
            n,
            dt,
            mean: 0.0,
            autocovariance,
            autocorrelation,
            confidence: 0.95,
            band: white_noise_band(n, 0.95).unwrap(),
        }
    }

    #[test]
    fn exact_model_acf_is_fitted_exactly() {
        let (n, dt, beta, s, w) = (1_000_000, 0.01, 0.5, 4e-6, 1e-5);
        let options = GmFitOptions::default();
        let acf = exact_acf(n, dt, beta, s, w, options.required_max_lag(n, dt));
        let fit = fit_gauss_markov(&acf, &options).unwrap();
        let est = fit.estimate().expect("a GM is found");
        assert_rel(est.beta, beta, 1e-9, "β");
        assert_rel(est.sigma2_gm, s, 1e-9, "σ²_GM");
        assert_rel(est.lag0_excess_variance, w, 1e-7, "lag-0 excess");
        assert!(est.residual_rms < 1e-12 * s);
        // Window: 1 correlation time = 2 s / 0.01 s = 200 lags.
        assert_eq!((est.first_lag, est.last_lag), (1, 200));
        assert_rel(est.correlation_time_s, 2.0, 1e-9, "τ_c");
        assert_rel(est.sigma_gm, 2e-3, 1e-9, "σ_GM");
        assert_eq!(
            fit.process(),
            Some(Process::gauss_markov(est.beta, est.sigma2_gm, dt))
        );
        // The start value: the crossing of γ̂ averaged over [h, 1.25h] comes ≈ 12 % early
        // (∫ e^{−u} over [x, 1.25x] / (0.25x) = e^{−1} at x ≈ 0.89), so β₀ ≈ 1.12 β.
        assert!(
            est.beta_start > beta && est.beta_start < 1.2 * beta,
            "{est:?}"
        );

        // The other windows also give the exact answer on exact data.
        for window in [FitWindow::UntilBand, FitWindow::Seconds(4.0)] {
            let options = GmFitOptions {
                window,
                ..GmFitOptions::default()
            };
            let est = fit_gauss_markov(&acf, &options).unwrap();
            let est = est.estimate().unwrap();
            assert_rel(est.beta, beta, 1e-9, "β");
            assert_rel(est.sigma2_gm, s, 1e-9, "σ²_GM");
            if window == FitWindow::Seconds(4.0) {
                assert_eq!(est.last_lag, 400);
            }
        }
        // Skipping lag 1 (e.g. for quantization noise) changes nothing on exact data.
        let options = GmFitOptions {
            first_lag: 3,
            ..GmFitOptions::default()
        };
        let est = fit_gauss_markov(&acf, &options).unwrap();
        assert_rel(est.estimate().unwrap().beta, beta, 1e-9, "β from lag 3");
    }

    /// The FFT evaluation of the Bartlett sandwich against the definition: Σ_{hj} summed
    /// over k directly, then A⁻¹BA⁻¹ by hand, on a small window.
    #[test]
    fn sandwich_covariance_matches_direct_sums() {
        let (h1, len, n, dt, b, s, w) = (2usize, 40usize, 5000usize, 0.1, 0.15, 2.0, 3.0);
        let gamma = |k: i64| {
            let white = if k == 0 { w } else { 0.0 };
            white + s * (-b * k.abs() as f64).exp()
        };
        // φ^k < 1e-30 beyond |k| = 500: truncating the sum there is exact to rounding.
        let bartlett = |h: i64, j: i64| {
            (-500i64..=500)
                .map(|k| gamma(k) * gamma(k + j - h) + gamma(k + j) * gamma(k - h))
                .sum::<f64>()
                / n as f64
        };
        let lags: Vec<i64> = (h1 as i64..(h1 + len) as i64).collect();
        let e: Vec<f64> = lags
            .iter()
            .map(|&h| (-b * h as f64).exp() * (1.0 - h as f64 / n as f64))
            .collect();
        let jac: Vec<[f64; 2]> = lags
            .iter()
            .zip(&e)
            .map(|(&h, &ei)| [ei, -s * h as f64 * dt * ei])
            .collect();
        let (mut a, mut bm) = ([[0.0; 2]; 2], [[0.0; 2]; 2]);
        for (i, &hi) in lags.iter().enumerate() {
            for p in 0..2 {
                for q in 0..2 {
                    a[p][q] += jac[i][p] * jac[i][q];
                    for (j, &hj) in lags.iter().enumerate() {
                        bm[p][q] += jac[i][p] * bartlett(hi, hj) * jac[j][q];
                    }
                }
            }
        }
        let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
        let inv = [
            [a[1][1] / det, -a[0][1] / det],
            [-a[1][0] / det, a[0][0] / det],
        ];
        let mut expected = [[0.0; 2]; 2];
        for p in 0..2 {
            for q in 0..2 {
                for r in 0..2 {
                    for t in 0..2 {
                        expected[p][q] += inv[p][r] * bm[r][t] * inv[t][q];
                    }
                }
            }
        }
        let got = sandwich_covariance(h1, len, n, dt, b, s, w);
        for p in 0..2 {
            for q in 0..2 {
                assert_rel(got[p][q], expected[p][q], 1e-9, "sandwich entry");
            }
        }
    }

    #[test]
    fn serialises_with_status_tags() {
        let (n, dt) = (100_000, 0.01);
        let acf = exact_acf(n, dt, 1.0, 1.0, 1.0, 5000);
        let fit = fit_gauss_markov(&acf, &GmFitOptions::default()).unwrap();
        let json = serde_json::to_string(&fit).unwrap();
        assert!(json.contains("\"status\":\"fitted\""), "{json}");
        assert!(
            json.contains("\"method\":\"profile_least_squares\""),
            "{json}"
        );
        let none = GmFit::NoCorrelation {
            reason: NoCorrelationReason::NotAboveBand {
                lag: 1,
                rho: 0.0,
                band: 0.1,
            },
            tentative: None,
        };
        let json = serde_json::to_string(&none).unwrap();
        assert!(json.contains("\"status\":\"no_correlation\""), "{json}");
        assert!(json.contains("\"kind\":\"not_above_band\""), "{json}");
        assert!(none.process().is_none());
    }

    /// Monte-Carlo recovery: GM(β = 0.01 1/s, σ_GM = 0.01) + white noise (σ = 0.02 per
    /// sample) at 100 Hz over 300 correlation times (N = 3e6, 30 000 s), default options.
    ///
    /// Tolerances come from 200 simulations of this set-up (seeds 1000–1199, scratch study):
    /// β̂/β has mean 1.013 and sd 0.107, σ̂²/σ² mean 0.992 and sd 0.074; the Bartlett standard
    /// errors reported by the fit average 0.116 and 0.082 (relative), i.e. they are right to
    /// ~10 %. Hence per seed: within 4 reported SE, and within ±45 % (β) / ±30 % (σ²), about
    /// 4 sd; the mean of the 4 seeds (sd 5.4 % and 3.7 %) within ±20 % and ±15 %, about 4 sd.
    /// The white-noise variance γ̂(0) − σ̂²_GM had sd 0.30 % (60 of those simulations): ±2 %.
    #[test]
    fn recovers_gauss_markov_from_simulated_data() {
        let (dt, beta, sigma2_gm, sigma2_wn) = (0.01, 0.01, 1e-4, 4e-4);
        let model = [
            Process::gauss_markov(beta, sigma2_gm, dt),
            Process::WhiteNoise { sigma2: sigma2_wn },
        ];
        let n = 3_000_000;
        let seeds = [1, 2, 3, 4];
        let (mut beta_sum, mut sigma2_sum) = (0.0, 0.0);
        for seed in seeds {
            let x = simulate_model(&model, n, seed, 0);
            let (_, fit) = acf_and_gauss_markov_fit(&x, dt, &GmFitOptions::default()).unwrap();
            let est = fit.estimate().expect("GM found");
            let (rb, rs) = (est.beta / beta, est.sigma2_gm / sigma2_gm);
            assert!((rb - 1.0).abs() < 0.45, "seed {seed}: β = {}", est.beta);
            assert!(
                (rs - 1.0).abs() < 0.30,
                "seed {seed}: σ² = {}",
                est.sigma2_gm
            );
            assert!(
                (est.beta - beta).abs() < 4.0 * est.beta_se,
                "seed {seed}: {est:?}"
            );
            assert!(
                (est.sigma2_gm - sigma2_gm).abs() < 4.0 * est.sigma2_gm_se,
                "seed {seed}: {est:?}"
            );
            assert_rel(
                est.lag0_excess_variance,
                sigma2_wn,
                0.02,
                "white noise variance",
            );
            beta_sum += rb;
            sigma2_sum += rs;
        }
        let k = seeds.len() as f64;
        assert!(
            (beta_sum / k - 1.0).abs() < 0.20,
            "mean β ratio {}",
            beta_sum / k
        );
        assert!(
            (sigma2_sum / k - 1.0).abs() < 0.15,
            "mean σ² ratio {}",
            sigma2_sum / k
        );
    }

    /// Pure white noise: in 1000 simulations (N = 1e5, scratch study) 20 passed the one-sided
    /// screening (≈ 2.5 % expected) and none gave a significant GM. These five seeds include
    /// one (seed 50) that passes the screening, so the significance test is exercised too.
    #[test]
    fn white_noise_has_no_correlation() {
        for seed in [10, 11, 12, 13, 50] {
            let x = simulate_model(&[Process::WhiteNoise { sigma2: 2.0 }], 100_000, seed, 0);
            let (_, fit) = acf_and_gauss_markov_fit(&x, 0.01, &GmFitOptions::default()).unwrap();
            assert!(
                matches!(fit, GmFit::NoCorrelation { .. }),
                "seed {seed}: {fit:?}"
            );
        }
        // Quantization noise is correlated, but negatively at lag 1: not a GM.
        let x = simulate_model(&[Process::Quantization { q2: 1.0 }], 100_000, 30, 0);
        let (_, fit) = acf_and_gauss_markov_fit(&x, 0.01, &GmFitOptions::default()).unwrap();
        assert!(
            matches!(
                fit,
                GmFit::NoCorrelation {
                    reason: NoCorrelationReason::NotAboveBand { lag: 1, .. },
                    ..
                }
            ),
            "{fit:?}"
        );
    }

    /// A GM (τ_c = 100 s) on a record of 5 correlation times: correlation is visible, its time
    /// scale is not determined. The fit is refused but kept as `tentative`.
    #[test]
    fn short_record_gives_a_tentative_estimate() {
        let dt = 0.01;
        let model = [
            Process::gauss_markov(0.01, 1e-4, dt),
            Process::WhiteNoise { sigma2: 4e-4 },
        ];
        let x = simulate_model(&model, 50_000, 40, 0);
        let options = GmFitOptions {
            max_search_lag_s: Some(400.0),
            ..GmFitOptions::default()
        };
        let (_, fit) = acf_and_gauss_markov_fit(&x, dt, &options).unwrap();
        let GmFit::NoCorrelation {
            reason,
            tentative: Some(tentative),
        } = &fit
        else {
            panic!("{fit:?}");
        };
        assert!(
            matches!(
                reason,
                NoCorrelationReason::BetaUndetermined { .. }
                    | NoCorrelationReason::VarianceNotSignificant { .. }
            ),
            "{reason}"
        );
        assert!(tentative.sigma2_gm > 0.0 && tentative.beta > 0.0);
        assert!(fit.estimate().is_none() && fit.process().is_none());
    }

    #[test]
    fn random_walk_has_no_one_over_e_crossing() {
        let x = simulate_model(&[Process::RandomWalk { gamma2: 1.0 }], 200_000, 20, 0);
        let (_, fit) = acf_and_gauss_markov_fit(&x, 0.01, &GmFitOptions::default()).unwrap();
        assert!(
            matches!(
                fit,
                GmFit::NoCorrelation {
                    reason: NoCorrelationReason::NoOneOverECrossing { .. },
                    ..
                }
            ),
            "{fit:?}"
        );
    }

    /// Real data: ADIS16405 imu1 (1e6 samples at 100 Hz, ../shared/data). With the default
    /// options (lags from 1) the gyroscopes show no resolvable GM (ρ̂ ≈ 0.17 at lag 1, ≈ 0
    /// beyond: a sub-sample correlation) and the accelerometers a short one (τ_c of a few
    /// samples, from the lag-1 correlation); their slow component (ρ̂ ≈ 0.05–0.15 over
    /// hundreds of seconds) needs `first_lag` ≥ 2 and a longer search range. Skipped, with a
    /// message, when the data folder is absent.
    #[test]
    fn adis16405_static_log() {
        let Some(path) =
            crate::test_data::data_file("adis16405_static_log", "static/adis16405/imu1.csv.gz")
        else {
            return;
        };
        let header: Vec<&str> = vec![
            "gyro_x_deg_per_s",
            "gyro_y_deg_per_s",
            "gyro_z_deg_per_s",
            "accel_x_g",
            "accel_y_g",
            "accel_z_g",
        ];
        let columns = crate::test_data::read_columns(&path, &header);
        assert_eq!(columns[0].len(), 1_000_000);
        let dt = 0.01;
        for (name, raw) in header.iter().zip(&columns) {
            // deg/s → rad/s, g → m/s².
            let scale = if name.starts_with("gyro") {
                std::f64::consts::PI / 180.0
            } else {
                9.80665
            };
            let x: Vec<f64> = raw.iter().map(|v| v * scale).collect();
            let (acf, fit) = acf_and_gauss_markov_fit(&x, dt, &GmFitOptions::default()).unwrap();
            assert_eq!(acf.max_lag(), 50_000);
            eprintln!("{name}: ρ̂(1) = {:.3}: {fit:?}", acf.autocorrelation[1]);
            if name.starts_with("gyro") {
                assert!(fit.estimate().is_none(), "{name}: {fit:?}");
            } else {
                let est = fit.estimate().unwrap_or_else(|| panic!("{name}: {fit:?}"));
                assert!(est.correlation_time_s > 0.0 && est.correlation_time_s < 0.1);
                assert!(est.last_lag <= acf.max_lag() && est.first_lag == 1);
                assert!(est.sigma2_gm > 0.0 && est.sigma2_gm < acf.autocovariance[0]);
                let stationary = est.process.stationary_variance().unwrap();
                assert_rel(stationary, est.sigma2_gm, 1e-9, "process σ²_GM");
            }
        }
    }
}
