//! The process catalogue: every stochastic error process driftlab models, defined once.
//!
//! A [`Process`] carries its parameters at the GMWM's native *per-sample* scale (as in the R
//! package simts): variances are those of one sample of the sensor output, in u², where u is
//! the sensor's SI rate unit (rad/s for gyroscopes, m/s² for accelerometers). Everything the
//! rest of the crate needs to know about a process lives here: its implied Haar wavelet
//! variance and Allan variance, its stationary variance, the conversion to and from the
//! physical (continuous-time, SI) coefficients quoted in datasheets, and its simulation.
//!
//! Time is counted in samples throughout: a scale τ or a cluster size n is a number of
//! samples, and the sampling interval `dt` [s] only enters the physical conversions.

use rand::Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use crate::stochastic::physical_model::PhysicalTerm;

/// The kind of a process, without its parameter values: the codes of model strings such as
/// `3GM+WN+RW`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub enum ProcessKind {
    /// White noise (angle / velocity random walk).
    WN,
    /// Quantization noise.
    QN,
    /// Random walk (rate / acceleration random walk).
    RW,
    /// Drift (rate ramp).
    DR,
    /// First-order Gauss-Markov process, i.e. an AR(1) process with 0 < φ < 1.
    GM,
}

impl ProcessKind {
    /// Every kind, in catalogue order.
    pub const ALL: [ProcessKind; 5] = [
        ProcessKind::WN,
        ProcessKind::QN,
        ProcessKind::RW,
        ProcessKind::DR,
        ProcessKind::GM,
    ];

    /// The code used in model strings and reports (`WN`, `QN`, `RW`, `DR`, `GM`).
    pub fn code(self) -> &'static str {
        match self {
            ProcessKind::WN => "WN",
            ProcessKind::QN => "QN",
            ProcessKind::RW => "RW",
            ProcessKind::DR => "DR",
            ProcessKind::GM => "GM",
        }
    }

    /// Parses a code, ignoring ASCII case. `AR1` is accepted as a synonym of `GM`: the GMWM
    /// always works with the AR(1) form of a Gauss-Markov process.
    pub fn parse(code: &str) -> Option<ProcessKind> {
        if code.eq_ignore_ascii_case("AR1") {
            return Some(ProcessKind::GM);
        }
        Self::ALL
            .into_iter()
            .find(|kind| code.eq_ignore_ascii_case(kind.code()))
    }

    /// Human-readable name for reports.
    pub fn long_name(self) -> &'static str {
        match self {
            ProcessKind::WN => "white noise",
            ProcessKind::QN => "quantization noise",
            ProcessKind::RW => "random walk",
            ProcessKind::DR => "drift",
            ProcessKind::GM => "Gauss-Markov",
        }
    }
}

/// A stochastic error process with per-sample parameters (u = the sensor's SI rate unit).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Process {
    /// X_t ~ N(0, σ²) independent; `sigma2` = σ², the variance of one sample [u²].
    WhiteNoise { sigma2: f64 },
    /// X_t = √(12 Q²)(U_t − U_{t−1}) with U_t ~ U(0, 1) independent; `q2` = Q² [u²].
    Quantization { q2: f64 },
    /// X_t = Σ_{s≤t} γ Z_s with Z_s ~ N(0, 1); `gamma2` = γ², the innovation variance per
    /// sample [u²].
    RandomWalk { gamma2: f64 },
    /// X_t = ω t for t = 1, …, N; `omega` = ω [u per sample].
    Drift { omega: f64 },
    /// X_t = φ X_{t−1} + ε_t with ε_t ~ N(0, σ²); `phi` = φ [-], `sigma2` = σ², the innovation
    /// variance [u²]. A Gauss-Markov process is the case 0 < φ < 1.
    Ar1 { phi: f64, sigma2: f64 },
}

/// The unit of a physical parameter, relative to the sensor's SI rate unit u (rad/s or m/s²)
/// and the second, so that a report can render it in any display unit (deg/√h, m/s/√h,
/// deg/h/√h, …).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum SiUnit {
    /// u: rad/s (gyro) or m/s² (accel).
    U,
    /// u·√s = u/√Hz: a noise density (ARW in rad/√s, VRW in m/s/√s).
    UTimesSqrtS,
    /// u/√s: a rate random walk (rad/s/√s) or acceleration random walk (m/s²/√s).
    UPerSqrtS,
    /// u/s: a ramp slope (rad/s², m/s³).
    UPerS,
    /// u·s: a quantization coefficient (rad for gyros, m/s for accels).
    UTimesS,
    /// 1/s: an inverse correlation time.
    PerS,
    /// s: a time.
    S,
}

impl SiUnit {
    /// The unit as u^a · s^b, returned as (a, b); b is a multiple of ½.
    pub fn exponents(self) -> (i32, f64) {
        match self {
            SiUnit::U => (1, 0.0),
            SiUnit::UTimesSqrtS => (1, 0.5),
            SiUnit::UPerSqrtS => (1, -0.5),
            SiUnit::UPerS => (1, -1.0),
            SiUnit::UTimesS => (1, 1.0),
            SiUnit::PerS => (0, -1.0),
            SiUnit::S => (0, 1.0),
        }
    }
}

/// One parameter of a process in physical (continuous-time, SI) terms.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PhysicalParam {
    /// What the parameter is, e.g. "noise density", "correlation time".
    #[serde(deserialize_with = "crate::static_str::deserialize")]
    pub name: crate::static_str::StaticStr,
    /// Its conventional symbol: "N", "K", "R", "Q", "β", "τ_c", "σ_GM".
    #[serde(deserialize_with = "crate::static_str::deserialize")]
    pub symbol: crate::static_str::StaticStr,
    /// Its value in `si_unit`.
    pub value_si: f64,
    /// Its unit relative to the sensor rate unit.
    pub si_unit: SiUnit,
}

impl Process {
    /// The kind of this process.
    pub fn kind(&self) -> ProcessKind {
        match self {
            Process::WhiteNoise { .. } => ProcessKind::WN,
            Process::Quantization { .. } => ProcessKind::QN,
            Process::RandomWalk { .. } => ProcessKind::RW,
            Process::Drift { .. } => ProcessKind::DR,
            Process::Ar1 { .. } => ProcessKind::GM,
        }
    }

    /// Implied Haar wavelet variance ν²(τ) [u²] at scale τ [samples] (τ = 2^j, j ≥ 1):
    /// WN σ²/τ, QN 6Q²/τ², RW γ²(τ² + 2)/(12τ), DR ω²τ²/16, and for AR1
    /// σ²[(φ² − 1)τ + 2φ(φ^τ − 4φ^{τ/2} + 3)] / [(φ − 1)³(φ + 1)τ²].
    ///
    /// The AR1 closed form cancels catastrophically as φ → 1 (numerator and denominator both
    /// vanish like (1 − φ)³); for φ > ½ it is evaluated in a rearranged form without
    /// cancellation, which is continuous up to φ = 1, where it equals the random-walk value
    /// with γ² = σ². The form is valid for −1 < φ ≤ 1 (for φ < 0, τ must be a power of two).
    pub fn implied_wv(&self, tau: f64) -> f64 {
        match *self {
            Process::WhiteNoise { sigma2 } => sigma2 / tau,
            Process::Quantization { q2 } => 6.0 * q2 / (tau * tau),
            Process::RandomWalk { gamma2 } => gamma2 * (tau * tau + 2.0) / (12.0 * tau),
            Process::Drift { omega } => omega * omega * tau * tau / 16.0,
            Process::Ar1 { phi, sigma2 } => ar1_wv(phi, sigma2, tau),
        }
    }

    /// Gradient of [`Process::implied_wv`] at scale τ [samples] with respect to the per-sample
    /// parameters, in field order: WN [∂/∂σ²], QN [∂/∂Q²], RW [∂/∂γ²], DR [∂/∂ω],
    /// AR1 [∂/∂φ, ∂/∂σ²]; the second entry is 0 for the one-parameter processes.
    ///
    /// WN 1/τ, QN 6/τ², RW (τ² + 2)/(12τ), DR ωτ²/8, AR1 ∂/∂σ² = ν²/σ². The AR1 ∂/∂φ is
    /// evaluated without cancellation in the same two regimes as the value: for φ ≤ ½ by
    /// differentiating σ²D/[2n²(1 − φ)³(1 + φ)] (n = τ/2) directly; for φ > ½ through
    /// b = −ln φ as −(ν²/φ)·∂ln ν²/∂b, where every factor of the rearranged value is
    /// differentiated in its well-conditioned form (see [`ar1_wv_and_dphi`]). At φ = 1 it is
    /// the finite limit of the derivative.
    pub fn implied_wv_gradient(&self, tau: f64) -> [f64; 2] {
        self.implied_wv_with_gradient(tau).1
    }

    /// [`Process::implied_wv`] (bit for bit) and [`Process::implied_wv_gradient`] together,
    /// sharing the work of the AR1 case (for optimisers that need both).
    pub fn implied_wv_with_gradient(&self, tau: f64) -> (f64, [f64; 2]) {
        match *self {
            Process::WhiteNoise { .. }
            | Process::Quantization { .. }
            | Process::RandomWalk { .. } => {
                // Linear in the parameter: the gradient is the value at unit parameter.
                let unit = match *self {
                    Process::WhiteNoise { .. } => 1.0 / tau,
                    Process::Quantization { .. } => 6.0 / (tau * tau),
                    _ => (tau * tau + 2.0) / (12.0 * tau),
                };
                (self.implied_wv(tau), [unit, 0.0])
            }
            Process::Drift { omega } => (self.implied_wv(tau), [omega * tau * tau / 8.0, 0.0]),
            Process::Ar1 { phi, sigma2 } => {
                let (value, dphi) = ar1_wv_and_dphi(phi, sigma2, tau);
                let dsigma2 = if sigma2 != 0.0 && value.is_finite() {
                    value / sigma2
                } else {
                    ar1_wv(phi, 1.0, tau)
                };
                (value, [dphi, dsigma2])
            }
        }
    }

    /// Implied Allan variance σ²_AV(n) [u²] at cluster size n [samples], from the relation
    /// AVar(n) = 2 ν²(2n) between the Allan variance and the Haar wavelet variance.
    ///
    /// Closed forms: WN σ²/n, QN 3Q²/n², RW γ²(2n² + 1)/(6n), DR ω²n²/2, AR1
    /// σ²[n(1 − φ²) − φ(1 − φⁿ)(3 − φⁿ)] / [n²(1 − φ)³(1 + φ)].
    pub fn implied_avar(&self, n: f64) -> f64 {
        2.0 * self.implied_wv(2.0 * n)
    }

    /// Variance of one sample [u²] for the stationary processes: WN σ², QN 2Q²,
    /// AR1 σ²/(1 − φ²) when |φ| < 1; `None` for RW, DR and non-stationary AR1.
    pub fn stationary_variance(&self) -> Option<f64> {
        match *self {
            Process::WhiteNoise { sigma2 } => Some(sigma2),
            Process::Quantization { q2 } => Some(2.0 * q2),
            Process::Ar1 { phi, sigma2 } if phi.abs() < 1.0 => {
                Some(sigma2 / ((1.0 - phi) * (1.0 + phi)))
            }
            Process::RandomWalk { .. } | Process::Drift { .. } | Process::Ar1 { .. } => None,
        }
    }

    /// White noise from its noise density N [u·√s = u/√Hz] (ARW in rad/√s, VRW in m/s/√s)
    /// at sampling interval `dt` [s]: σ² = N²/dt.
    pub fn white_noise_from_density(density: f64, dt: f64) -> Process {
        Process::WhiteNoise {
            sigma2: density * density / dt,
        }
    }

    /// Random walk from its coefficient K [u/√s] (rate random walk in rad/s/√s, acceleration
    /// random walk in m/s²/√s) at sampling interval `dt` [s]: γ² = K² dt.
    pub fn random_walk_from_coefficient(k: f64, dt: f64) -> Process {
        Process::RandomWalk { gamma2: k * k * dt }
    }

    /// Drift from its ramp slope R [u/s] at sampling interval `dt` [s]: ω = R dt.
    pub fn drift_from_slope(slope: f64, dt: f64) -> Process {
        Process::Drift { omega: slope * dt }
    }

    /// Quantization noise from its physical coefficient Q [u·s] (rad for gyros, m/s for
    /// accels) at sampling interval `dt` [s]: the per-sample coefficient is Q/dt [u], and
    /// `q2` its square.
    pub fn quantization_from_coefficient(q: f64, dt: f64) -> Process {
        let per_sample = q / dt;
        Process::Quantization {
            q2: per_sample * per_sample,
        }
    }

    /// First-order Gauss-Markov process from its inverse correlation time β [1/s] and
    /// stationary variance σ²_GM [u²], sampled at `dt` [s]: φ = e^{−β dt},
    /// σ² = σ²_GM (1 − e^{−2β dt}).
    pub fn gauss_markov(beta: f64, sigma2_gm: f64, dt: f64) -> Process {
        Process::Ar1 {
            phi: (-beta * dt).exp(),
            sigma2: -sigma2_gm * (-2.0 * beta * dt).exp_m1(),
        }
    }

    /// The parameters in physical (continuous-time, SI) terms at sampling interval `dt` [s];
    /// the inverse of the `*_from_*` constructors and [`Process::gauss_markov`], read off
    /// [`Process::continuous`].
    ///
    /// WN: noise density N = σ√dt. QN: Q = √(Q²)·dt. RW: K = γ/√dt. DR: R = ω/dt.
    /// AR1: β = −ln φ / dt, τ_c = 1/β and σ_GM = √(σ²/(1 − φ²)); these only mean something
    /// for 0 < φ < 1 (otherwise β and σ_GM come out NaN or infinite).
    pub fn physical(&self, dt: f64) -> Vec<PhysicalParam> {
        let param = |name, symbol, value_si, si_unit| PhysicalParam {
            name,
            symbol,
            value_si,
            si_unit,
        };
        match self.continuous(dt) {
            PhysicalTerm::WhiteNoise { density } => {
                vec![param("noise density", "N", density, SiUnit::UTimesSqrtS)]
            }
            PhysicalTerm::Quantization { coefficient } => vec![param(
                "quantization coefficient",
                "Q",
                coefficient,
                SiUnit::UTimesS,
            )],
            PhysicalTerm::RandomWalk { coefficient } => vec![param(
                "random walk coefficient",
                "K",
                coefficient,
                SiUnit::UPerSqrtS,
            )],
            PhysicalTerm::Drift { slope } => {
                vec![param("ramp slope", "R", slope, SiUnit::UPerS)]
            }
            PhysicalTerm::GaussMarkov { beta_per_s, sigma } => vec![
                param("inverse correlation time", "β", beta_per_s, SiUnit::PerS),
                param("correlation time", "τ_c", 1.0 / beta_per_s, SiUnit::S),
                param("stationary standard deviation", "σ_GM", sigma, SiUnit::U),
            ],
        }
    }

    /// The continuous-time term of this process at sampling interval `dt` [s], without
    /// checks (an AR1 outside 0 < φ < 1 gives a NaN or infinite β or σ_GM): the one place
    /// the per-sample → physical formulas live ([`PhysicalTerm::process`] is the other way).
    fn continuous(&self, dt: f64) -> PhysicalTerm {
        match *self {
            Process::WhiteNoise { sigma2 } => PhysicalTerm::WhiteNoise {
                density: (sigma2 * dt).sqrt(),
            },
            Process::Quantization { q2 } => PhysicalTerm::Quantization {
                coefficient: q2.sqrt() * dt,
            },
            Process::RandomWalk { gamma2 } => PhysicalTerm::RandomWalk {
                coefficient: (gamma2 / dt).sqrt(),
            },
            Process::Drift { omega } => PhysicalTerm::Drift { slope: omega / dt },
            Process::Ar1 { phi, sigma2 } => PhysicalTerm::GaussMarkov {
                beta_per_s: -phi.ln() / dt,
                sigma: (sigma2 / ((1.0 - phi) * (1.0 + phi))).sqrt(),
            },
        }
    }

    /// The process as a continuous-time physical term, given that its per-sample parameters
    /// were estimated (or simulated) at sampling interval `dt` [s]; the inverse of
    /// [`PhysicalTerm::process`].
    ///
    /// # Errors
    /// A `dt` that is not positive and finite, a parameter that is not finite, a negative
    /// variance, and an AR1 outside 0 < φ < 1: with φ ≤ 0 it is not the sampling of any
    /// continuous-time Gauss–Markov process, with φ ≥ 1 it is not stationary.
    pub fn physical_term(&self, dt: f64) -> Result<PhysicalTerm, ContinuousTimeError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(ContinuousTimeError::BadSampleInterval(dt));
        }
        let refuse = |reason| {
            Err(ContinuousTimeError::Refused {
                process: *self,
                reason,
            })
        };
        let (value, variance) = match *self {
            Process::WhiteNoise { sigma2: v }
            | Process::Quantization { q2: v }
            | Process::RandomWalk { gamma2: v } => (v, true),
            Process::Drift { omega } => (omega, false),
            Process::Ar1 { phi, sigma2 } => {
                if !phi.is_finite() {
                    return refuse("a parameter is not finite");
                }
                if phi <= 0.0 {
                    return refuse("φ ≤ 0 is not the sampling of a Gauss–Markov process");
                }
                if phi >= 1.0 {
                    return refuse("φ ≥ 1 is not a stationary Gauss–Markov process");
                }
                (sigma2, true)
            }
        };
        if !value.is_finite() {
            refuse("a parameter is not finite")
        } else if variance && value < 0.0 {
            refuse("a variance is negative")
        } else {
            Ok(self.continuous(dt))
        }
    }

    /// The same physical process sampled every `dt_to` [s] instead of every `dt_from` [s]:
    /// [`Process::physical_term`] at `dt_from`, then [`PhysicalTerm::process`] at `dt_to`.
    /// The physical coefficients are preserved: WN σ²·dt (N²), QN Q²·dt² (Q², i.e. the
    /// quantisation step of the integrated output, angle or velocity, is a property of the
    /// sensor), RW γ²/dt (K²), DR ω/dt (R), GM β and σ²_GM (so φ' = φ^{dt_to/dt_from}).
    ///
    /// # Errors
    /// As [`Process::physical_term`], and a `dt_to` that is not positive and finite.
    pub fn resampled(&self, dt_from: f64, dt_to: f64) -> Result<Process, ContinuousTimeError> {
        if !(dt_to.is_finite() && dt_to > 0.0) {
            return Err(ContinuousTimeError::BadSampleInterval(dt_to));
        }
        Ok(self.physical_term(dt_from)?.process(dt_to))
    }

    /// Adds one sample path X_1, …, X_N (N = `out.len()`) of this process to `out` [u],
    /// drawing from `rng`, so that independent processes can be summed into one buffer.
    ///
    /// RW starts at 0 before its first increment (X_1 = γZ_1); DR is ω t for t = 1, …, N;
    /// QN draws N + 1 uniforms; AR1 starts from its stationary distribution (no transient),
    /// or from 0 before its first innovation when |φ| ≥ 1.
    pub fn simulate_into(&self, out: &mut [f64], rng: &mut impl Rng) {
        match *self {
            Process::WhiteNoise { sigma2 } => {
                let sigma = sigma2.sqrt();
                for x in out.iter_mut() {
                    *x += sigma * standard_normal(rng);
                }
            }
            Process::Quantization { q2 } => {
                let amplitude = (12.0 * q2).sqrt();
                let mut previous: f64 = rng.random();
                for x in out.iter_mut() {
                    let current: f64 = rng.random();
                    *x += amplitude * (current - previous);
                    previous = current;
                }
            }
            Process::RandomWalk { gamma2 } => {
                let gamma = gamma2.sqrt();
                let mut level = 0.0;
                for x in out.iter_mut() {
                    level += gamma * standard_normal(rng);
                    *x += level;
                }
            }
            Process::Drift { omega } => {
                for (i, x) in out.iter_mut().enumerate() {
                    *x += omega * (i + 1) as f64;
                }
            }
            Process::Ar1 { phi, sigma2 } => {
                let sigma = sigma2.sqrt();
                // X_0 drawn from the stationary law makes every X_t, t ≥ 1, stationary.
                let mut state = self
                    .stationary_variance()
                    .map_or(0.0, |v| v.sqrt() * standard_normal(rng));
                for x in out.iter_mut() {
                    state = phi * state + sigma * standard_normal(rng);
                    *x += state;
                }
            }
        }
    }
}

/// One N(0, 1) draw.
fn standard_normal(rng: &mut impl Rng) -> f64 {
    rng.sample(StandardNormal)
}

/// Haar WV of AR1(φ, σ²) at scale τ = 2n, written as
/// ν² = σ² D / [2n² (1 − φ)³ (1 + φ)], D = n(1 − φ²) − φ(1 − φⁿ)(3 − φⁿ).
///
/// For φ > ½, with φ = e^{−b} and x = nb, D splits into two non-negative parts,
/// D = φ[2n(sinh b − b) + (2x − 3 + 4e^{−x} − e^{−2x})], each O(b³), so dividing both and
/// (1 − φ)³ by b³ leaves well-conditioned factors (series near 0, see the helpers).
fn ar1_wv(phi: f64, sigma2: f64, tau: f64) -> f64 {
    let n = tau / 2.0;
    if phi > 0.5 {
        let b = -phi.ln();
        let d_over_b3 = phi * (2.0 * n * sinh_excess(b) + n.powi(3) * haar_excess(n * b));
        sigma2 * d_over_b3 / (2.0 * n * n * one_minus_exp_neg_ratio(b).powi(3) * (1.0 + phi))
    } else {
        let phi_n = phi.powf(n);
        let d = n * (1.0 - phi) * (1.0 + phi) - phi * (1.0 - phi_n) * (3.0 - phi_n);
        sigma2 * d / (2.0 * n * n * (1.0 - phi).powi(3) * (1.0 + phi))
    }
}

/// ν² (as [`ar1_wv`], bit for bit) and ∂ν²/∂φ of AR1(φ, σ²) at scale τ = 2n.
///
/// φ ≤ ½: with D = n(1 − φ²) − φ(1 − φⁿ)(3 − φⁿ) and Den = 2n²(1 − φ)³(1 + φ),
/// ∂ν²/∂φ = σ²[D′ − D(−3/(1 − φ) + 1/(1 + φ))]/Den, D′ = −2nφ − (1 − φⁿ)(3 − φⁿ) + nφⁿ(4 − 2φⁿ).
///
/// φ > ½: ν² = σ²φẼ/[2n² r³(1 + φ)] with b = −ln φ, Ẽ = 2n S(b) + n³ H(nb) (S, H the
/// helpers [`sinh_excess`], [`haar_excess`]) and r = (1 − e^{−b})/b, so
/// ∂ln ν²/∂b = −1 + Ẽ′/Ẽ − 3 r′/r + φ/(1 + φ), Ẽ′ = 2n S′(b) + n⁴ H′(nb),
/// r′/r = 1/(e^b − 1) − 1/b, and ∂ν²/∂φ = −(ν²/φ) ∂ln ν²/∂b. The only cancellation left is
/// between Ẽ′/Ẽ and −3r′/r, both ≈ 3/b against a result of order n, which costs
/// ≈ log₁₀(3/(nb)) digits only when nb ≪ 1, i.e. where the derivative itself is tiny relative
/// to the value's scale (relative error ≈ 1e-9 at b = 1e-7, n = 1).
fn ar1_wv_and_dphi(phi: f64, sigma2: f64, tau: f64) -> (f64, f64) {
    let n = tau / 2.0;
    if phi > 0.5 {
        let b = -phi.ln();
        let x = n * b;
        // The value exactly as `ar1_wv` computes it.
        let e = 2.0 * n * sinh_excess(b) + n.powi(3) * haar_excess(x);
        let d_over_b3 = phi * e;
        let value =
            sigma2 * d_over_b3 / (2.0 * n * n * one_minus_exp_neg_ratio(b).powi(3) * (1.0 + phi));
        let de = 2.0 * n * sinh_excess_derivative(b) + n.powi(4) * haar_excess_derivative(x);
        let dlog_r = if b.abs() < 0.1 {
            // 1/(e^b − 1) − 1/b = −1/2 + b/12 − b³/720 + b⁵/30240 − b⁷/1209600 + …
            let b2 = b * b;
            -0.5 + b * (1.0 / 12.0 + b2 * (-1.0 / 720.0 + b2 * (1.0 / 30240.0 - b2 / 1209600.0)))
        } else {
            1.0 / b.exp_m1() - 1.0 / b
        };
        let dlog_nu_db = -1.0 + de / e - 3.0 * dlog_r + phi / (1.0 + phi);
        (value, -value / phi * dlog_nu_db)
    } else {
        // As `ar1_wv`'s direct branch.
        let phi_n = phi.powf(n);
        let d = n * (1.0 - phi) * (1.0 + phi) - phi * (1.0 - phi_n) * (3.0 - phi_n);
        let den = 2.0 * n * n * (1.0 - phi).powi(3) * (1.0 + phi);
        let value = sigma2 * d / den;
        let dd = -2.0 * n * phi - (1.0 - phi_n) * (3.0 - phi_n) + n * phi_n * (4.0 - 2.0 * phi_n);
        let dlog_den = -3.0 / (1.0 - phi) + 1.0 / (1.0 + phi);
        (value, sigma2 * (dd - d * dlog_den) / den)
    }
}

/// d/db of (sinh b − b)/b³ ([`sinh_excess`]): the series Σ_{k≥1} 2k b^{2k−1}/(2k + 3)! for
/// |b| < 1, else (cosh b − 1)/b³ − 3(sinh b − b)/b⁴.
fn sinh_excess_derivative(b: f64) -> f64 {
    if b.abs() < 1.0 {
        let b2 = b * b;
        // term_k = b^{2k−1}/(2k + 3)!, starting at k = 1: b/120.
        let mut term = b / 120.0;
        let mut sum = 0.0;
        for k in 1..13 {
            let add = f64::from(2 * k) * term;
            sum += add;
            if add.abs() <= 1e-17 * sum.abs() {
                break;
            }
            term *= b2 / f64::from((2 * k + 4) * (2 * k + 5));
        }
        sum
    } else {
        (b.cosh() - 1.0) / b.powi(3) - 3.0 * sinh_excess(b) / b
    }
}

/// d/dx of (2x − 3 + 4e^{−x} − e^{−2x})/x³ ([`haar_excess`]): for |x| < 1 the series
/// Σ_{k≥4} (−1)^{k+1} (2^k − 4)(k − 3) x^{k−4}/k!, else [x h′(x) − 3h(x)]/x⁴ with
/// h(x) = 2x − 3 + 4e^{−x} − e^{−2x} and h′(x) = 2(1 − e^{−x})².
fn haar_excess_derivative(x: f64) -> f64 {
    if x.abs() < 1.0 {
        let mut pow2 = 16.0; // 2^k
        let mut term = -1.0 / 24.0; // (−1)^{k+1} x^{k−4}/k!
        let mut sum = 0.0;
        for k in 4..41 {
            let add = (pow2 - 4.0) * f64::from(k - 3) * term;
            sum += add;
            // Terms decrease once k > 2|x| + 1 (≤ 3 here); stop when negligible.
            if k > 4 && add.abs() <= 1e-17 * sum.abs() {
                break;
            }
            pow2 *= 2.0;
            term *= -x / f64::from(k + 1);
        }
        sum
    } else {
        let e1 = (-x).exp();
        let h = 2.0 * x - 3.0 + 4.0 * e1 - e1 * e1;
        let dh = 2.0 * (-(-x).exp_m1()).powi(2);
        (x * dh - 3.0 * h) / x.powi(4)
    }
}

/// (sinh b − b)/b³, equal to 1/6 at b = 0; the series Σ_k b^{2k}/(2k + 3)! for |b| < 1.
fn sinh_excess(b: f64) -> f64 {
    if b.abs() < 1.0 {
        let b2 = b * b;
        let mut term = 1.0 / 6.0;
        let mut sum = 0.0;
        // 12 terms: the first omitted one, b^24/27! < 1e-28, is negligible against 1/6.
        for k in 0..12 {
            sum += term;
            term *= b2 / f64::from((2 * k + 4) * (2 * k + 5));
        }
        sum
    } else {
        (b.sinh() - b) / b.powi(3)
    }
}

/// (2x − 3 + 4e^{−x} − e^{−2x})/x³, equal to 2/3 at x = 0; for |x| < 1 the series
/// Σ_{k≥3} (−1)^{k+1} (2^k − 4) x^{k−3}/k!.
fn haar_excess(x: f64) -> f64 {
    if x.abs() < 1.0 {
        let mut pow2 = 8.0; // 2^k
        let mut term = 1.0 / 6.0; // (−x)^{k−3}/k!
        let mut sum = 0.0;
        // k = 3..40: the omitted tail is below 2^40/40! < 1e-35.
        for k in 3..40 {
            sum += (pow2 - 4.0) * term;
            pow2 *= 2.0;
            term *= -x / f64::from(k + 1);
        }
        sum
    } else {
        (2.0 * x - 3.0 + 4.0 * (-x).exp() - (-2.0 * x).exp()) / x.powi(3)
    }
}

/// (1 − e^{−b})/b, equal to 1 at b = 0, via `exp_m1` so it stays exact for small b.
fn one_minus_exp_neg_ratio(b: f64) -> f64 {
    if b == 0.0 { 1.0 } else { -(-b).exp_m1() / b }
}

/// How one process of the catalogue enters an error-state Kalman filter: its continuous-time
/// state-space form, in SI units (u = the sensor's rate unit, rad/s or m/s²).
///
/// A filter sums the outputs of a channel's processes into that channel's sensor error; the
/// forms are
///
/// * [`StateSpace::White`] — no state; white sensor noise of power spectral density `psd`
///   [u²·s] (two-sided, i.e. E[w(t) w(s)] = psd · δ(t − s)); it drives the navigation errors
///   directly (angle / velocity random walk);
/// * [`StateSpace::FirstOrder`] — one state ẋ = −β x + w with E[w(t) w(s)] = `psd` · δ(t − s)
///   [u²/s]; discretised exactly over any interval Δt as Φ = e^{−βΔt},
///   Q_d = psd (1 − e^{−2βΔt})/(2β) (→ psd·Δt as β → 0);
/// * [`StateSpace::Ramp`] — two states, the ramp value d [u] and its slope s [u/s]:
///   ḋ = s, ṡ = 0, no driving noise; Φ = [[1, Δt], [0, 1]], Q = 0.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum StateSpace {
    /// White noise of PSD `psd` [u²·s]; adds no state.
    White { psd: f64 },
    /// ẋ = −β x + w: `beta` = β [1/s] (0 for a random walk, negative for an explosive AR1),
    /// `psd` = the driving-noise PSD q [u²/s].
    FirstOrder { beta: f64, psd: f64 },
    /// A ramp of slope R = `slope` [u/s] (signed, as estimated); the filter treats the slope
    /// as an unknown constant of standard deviation |R|.
    Ramp { slope: f64 },
}

impl StateSpace {
    /// The number of filter states this form adds: 0, 1 or 2.
    pub fn states(&self) -> usize {
        match self {
            StateSpace::White { .. } => 0,
            StateSpace::FirstOrder { .. } => 1,
            StateSpace::Ramp { .. } => 2,
        }
    }

    /// Stationary variance q/(2β) [u²] of a first-order state with β > 0; `None` otherwise
    /// (random walk, explosive AR1, white noise, ramp).
    pub fn stationary_variance(&self) -> Option<f64> {
        match *self {
            StateSpace::FirstOrder { beta, psd } if beta > 0.0 => Some(psd / (2.0 * beta)),
            _ => None,
        }
    }
}

/// Transition e^{−βΔt} of a first-order state ẋ = −βx + w over `dt` [s].
pub fn first_order_transition(beta: f64, dt: f64) -> f64 {
    (-beta * dt).exp()
}

/// Exact discrete process noise ∫₀^Δt e^{−2βs} q ds = q (1 − e^{−2βΔt})/(2β) [u²] of a
/// first-order state with driving PSD `psd` = q over `dt` = Δt [s]; q·Δt for β = 0, and
/// evaluated through `exp_m1` so that it stays exact for |β|Δt ≪ 1.
pub fn first_order_noise(beta: f64, psd: f64, dt: f64) -> f64 {
    psd * dt * exp_decay_ratio(2.0 * beta * dt)
}

/// (1 − e^{−x})/x, equal to 1 at x = 0 (kept separate from the AR1 helpers above).
fn exp_decay_ratio(x: f64) -> f64 {
    if x == 0.0 { 1.0 } else { -(-x).exp_m1() / x }
}

/// Why a process has no state-space form for the filter.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum StateSpaceError {
    /// The sampling interval is not positive and finite [s].
    #[error("sampling interval {0} s is not positive and finite")]
    BadSampleInterval(f64),
    /// A parameter is NaN or infinite, a variance is negative, or an AR1 has φ ≤ −1.
    #[error("{kind} process {process:?} has no state-space form: {reason}")]
    Invalid {
        kind: &'static str,
        process: Process,
        reason: &'static str,
    },
}

/// Why a per-sample process has no continuous-time (physical) form, and so cannot be
/// carried to another sampling rate.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ContinuousTimeError {
    /// The sampling interval is not positive and finite [s].
    #[error("sampling interval {0} s is not positive and finite")]
    BadSampleInterval(f64),
    /// The parameters have no physical reading.
    #[error("{process:?} has no continuous-time form: {reason}")]
    Refused {
        process: Process,
        reason: &'static str,
    },
}

impl Process {
    /// The process's state-space form for an error-state filter, from its per-sample
    /// parameters at sampling interval `dt_sample` [s]. The discrete form of every state
    /// reproduces the per-sample process exactly at Δt = `dt_sample`.
    ///
    /// * WN σ²: white, PSD q = σ²·dt (the squared noise density N²).
    /// * QN Q²: white with the variance of one sample, PSD q = 2Q²·dt. This is an
    ///   approximation: quantization noise is a differenced white noise whose PSD vanishes at
    ///   zero frequency (its integral, the quantised angle or velocity, stays bounded), so
    ///   treating it as white noise of the same variance over-states its effect on the
    ///   navigation errors; it is conservative and, at IMU rates, small.
    /// * RW γ²: first order with β = 0, q = γ²/dt (K²; Φ = 1, Q = qΔt).
    /// * DR ω: a ramp of slope R = ω/dt [u/s] (two states, no noise).
    /// * AR1 (φ, σ²) with φ > 0 — the Gauss-Markov case 0 < φ < 1, but also a unit root
    ///   (φ = 1, a random walk) or an explosive φ > 1: first order with β = −ln φ/dt and
    ///   q = 2βσ²/(1 − φ²) (= 2β σ²_GM for a GM, so Q_d = σ²_GM (1 − e^{−2βΔt})), evaluated
    ///   without cancellation as φ → 1 (limit σ²/dt).
    /// * AR1 with −1 < φ ≤ 0 (no Gauss-Markov reading: the sample-to-sample correlation is
    ///   negative or zero): white with the stationary variance of one sample,
    ///   q = σ²/(1 − φ²)·dt, the same approximation as for QN (exact for φ = 0).
    ///
    /// # Errors
    /// A non-finite or non-positive `dt_sample`, non-finite parameters, negative variances
    /// and AR1 with φ ≤ −1.
    pub fn state_space(&self, dt_sample: f64) -> Result<StateSpace, StateSpaceError> {
        if !(dt_sample.is_finite() && dt_sample > 0.0) {
            return Err(StateSpaceError::BadSampleInterval(dt_sample));
        }
        let invalid = |reason| StateSpaceError::Invalid {
            kind: self.kind().code(),
            process: *self,
            reason,
        };
        let variance = |v: f64| {
            if !v.is_finite() {
                Err(invalid("a parameter is not finite"))
            } else if v < 0.0 {
                Err(invalid("a variance is negative"))
            } else {
                Ok(v)
            }
        };
        match *self {
            Process::WhiteNoise { sigma2 } => Ok(StateSpace::White {
                psd: variance(sigma2)? * dt_sample,
            }),
            Process::Quantization { q2 } => Ok(StateSpace::White {
                psd: 2.0 * variance(q2)? * dt_sample,
            }),
            Process::RandomWalk { gamma2 } => Ok(StateSpace::FirstOrder {
                beta: 0.0,
                psd: variance(gamma2)? / dt_sample,
            }),
            Process::Drift { omega } => {
                if omega.is_finite() {
                    Ok(StateSpace::Ramp {
                        slope: omega / dt_sample,
                    })
                } else {
                    Err(invalid("a parameter is not finite"))
                }
            }
            Process::Ar1 { phi, sigma2 } => {
                let sigma2 = variance(sigma2)?;
                if !phi.is_finite() {
                    Err(invalid("a parameter is not finite"))
                } else if phi <= -1.0 {
                    Err(invalid(
                        "φ ≤ −1 is neither stationary nor a Gauss-Markov process",
                    ))
                } else if phi <= 0.0 {
                    Ok(StateSpace::White {
                        psd: sigma2 / ((1.0 - phi) * (1.0 + phi)) * dt_sample,
                    })
                } else {
                    let beta = -phi.ln() / dt_sample;
                    // q = 2βσ²/(1 − e^{−2β dt}) = σ²/(dt · (1 − e^{−x})/x), x = 2β dt.
                    let psd = sigma2 / (dt_sample * exp_decay_ratio(2.0 * beta * dt_sample));
                    Ok(StateSpace::FirstOrder { beta, psd })
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn assert_rel(actual: f64, expected: f64, tol: f64) {
        let rel = ((actual - expected) / expected).abs();
        assert!(
            rel <= tol,
            "actual {actual:e}, expected {expected:e}, relative error {rel:e} > {tol:e}"
        );
    }

    /// One of each kind, with arbitrary but distinct parameter values.
    fn catalogue() -> [Process; 5] {
        [
            Process::WhiteNoise { sigma2: 2.5e-6 },
            Process::Quantization { q2: 4.0e-7 },
            Process::RandomWalk { gamma2: 3.0e-10 },
            Process::Drift { omega: -2.0e-7 },
            Process::Ar1 {
                phi: 0.97,
                sigma2: 1.0e-8,
            },
        ]
    }

    /// Haar WV of AR1 computed independently of the closed form, as Var of the Haar
    /// coefficient W = Σ_j g_j ε_{t−j} written on the innovations: g is the Haar filter
    /// (h_j = −1/τ for j < n, +1/τ for n ≤ j < 2n) passed through the AR recursion
    /// g_j = φ g_{j−1} + h_j, and for j ≥ 2n, g_j = φ^{j−2n+1} g_{2n−1}, whose squares sum
    /// to g_{2n−1}² φ²/(1 − φ²). No large terms cancel, so it stays accurate as φ → 1.
    fn ar1_wv_reference(phi: f64, sigma2: f64, tau: usize) -> f64 {
        let n = tau / 2;
        let mut g = 0.0;
        let mut sum = 0.0;
        for j in 0..tau {
            let h = if j < n { -1.0 } else { 1.0 } / tau as f64;
            g = phi * g + h;
            sum += g * g;
        }
        sigma2 * (sum + g * g * phi * phi / ((1.0 - phi) * (1.0 + phi)))
    }

    /// ∂/∂φ of [`ar1_wv_reference`], differentiating the same recursion:
    /// g′_j = g_{j−1} + φ g′_{j−1}, and the tail g²φ²/(1 − φ²) gives
    /// 2g g′φ²/(1 − φ²) + 2g²φ/(1 − φ²)².
    fn ar1_wv_dphi_reference(phi: f64, sigma2: f64, tau: usize) -> f64 {
        let n = tau / 2;
        let (mut g, mut dg) = (0.0, 0.0);
        let mut dsum = 0.0;
        for j in 0..tau {
            let h = if j < n { -1.0 } else { 1.0 } / tau as f64;
            dg = g + phi * dg;
            g = phi * g + h;
            dsum += 2.0 * g * dg;
        }
        let one_minus_phi2 = (1.0 - phi) * (1.0 + phi);
        let dtail = 2.0 * g * dg * phi * phi / one_minus_phi2
            + 2.0 * g * g * phi / (one_minus_phi2 * one_minus_phi2);
        sigma2 * (dsum + dtail)
    }

    #[test]
    fn implied_wv_gradient_of_linear_processes() {
        // WN, QN and RW are linear in their parameter: the gradient is the value per unit
        // parameter; DR is quadratic in ω.
        for j in 1..=20 {
            let tau = f64::from(1u32 << j);
            for p in [
                Process::WhiteNoise { sigma2: 2.5 },
                Process::Quantization { q2: 0.3 },
                Process::RandomWalk { gamma2: 7.0 },
            ] {
                let unit = match p {
                    Process::WhiteNoise { .. } => Process::WhiteNoise { sigma2: 1.0 },
                    Process::Quantization { .. } => Process::Quantization { q2: 1.0 },
                    _ => Process::RandomWalk { gamma2: 1.0 },
                };
                let [d, zero] = p.implied_wv_gradient(tau);
                assert_rel(d, unit.implied_wv(tau), 1e-15);
                assert_eq!(zero, 0.0);
            }
            let omega = -0.3;
            let [d, zero] = Process::Drift { omega }.implied_wv_gradient(tau);
            assert_rel(
                d,
                2.0 * Process::Drift { omega }.implied_wv(tau) / omega,
                1e-15,
            );
            assert_eq!(zero, 0.0);
        }
    }

    #[test]
    fn ar1_gradient_matches_differentiated_reference_across_phi() {
        // Both entries against the differentiated innovation recursion (accurate to ≈ τ·ε
        // relative away from φ = 1 and ≈ 1e-10 at 1 − φ = 1e-9, see above); the φ = ½ pair
        // checks that the two branches join.
        for phi in [
            -0.6,
            0.0,
            0.1,
            0.5,
            0.5000001,
            0.7,
            0.9,
            0.99,
            0.999,
            0.99999,
            0.9999999,
            1.0 - 1e-9,
        ] {
            for j in 1..=11 {
                let tau = 1usize << j;
                let ar1 = Process::Ar1 { phi, sigma2: 1.5 };
                let [dphi, dsigma2] = ar1.implied_wv_gradient(tau as f64);
                assert_rel(dsigma2, ar1.implied_wv(tau as f64) / 1.5, 1e-14);
                let reference = ar1_wv_dphi_reference(phi, 1.5, tau);
                // Scale of the check: ν²/(1 − φ) bounds |∂ν²/∂φ| up to O(1) factors, so the
                // comparison is relative to the value's natural sensitivity, not to a
                // derivative that may pass through 0.
                let scale = ar1.implied_wv(tau as f64) / (1.0 - phi).max(1e-300);
                assert!(
                    (dphi - reference).abs() <= 1e-8 * (reference.abs() + 1e-6 * scale),
                    "φ = {phi}, τ = {tau}: {dphi:e} vs {reference:e}"
                );
            }
        }
    }

    #[test]
    fn value_with_gradient_is_the_value_bit_for_bit() {
        let mut processes = catalogue().to_vec();
        for phi in [-0.3, 0.0, 0.2, 0.5, 0.6, 0.99, 0.999999, 1.0] {
            processes.push(Process::Ar1 { phi, sigma2: 3e-7 });
        }
        for p in processes {
            for j in 1..=24 {
                let tau = f64::from(1u32 << j);
                let (value, gradient) = p.implied_wv_with_gradient(tau);
                assert_eq!(
                    value.to_bits(),
                    p.implied_wv(tau).to_bits(),
                    "{p:?} τ = {tau}"
                );
                assert_eq!(gradient, p.implied_wv_gradient(tau));
            }
        }
    }

    #[test]
    fn ar1_gradient_at_long_scales_and_unit_root() {
        // Long scales (τ up to 2^24, beyond the reference's reach): central differences in
        // b = −ln φ with a relative step of 1e-4 are accurate to ≈ 1e-8 here, since ν² varies
        // by O(1) over the range of b where nb = O(1).
        for b in [1e-6, 1e-4, 1e-2, 0.3] {
            for j in [12, 16, 20, 24] {
                let tau = f64::from(1u32 << j);
                let nu = |b: f64| {
                    Process::Ar1 {
                        phi: (-b).exp(),
                        sigma2: 1.0,
                    }
                    .implied_wv(tau)
                };
                let h = 1e-4 * b;
                let dnu_db = (nu(b + h) - nu(b - h)) / (2.0 * h);
                let phi = (-b).exp();
                let [dphi, _] = Process::Ar1 { phi, sigma2: 1.0 }.implied_wv_gradient(tau);
                let expected = -dnu_db / phi;
                assert!(
                    (dphi - expected).abs() <= 1e-6 * expected.abs() + 1e-9 * nu(b) / b,
                    "b = {b}, τ = 2^{j}: {dphi:e} vs {expected:e}"
                );
            }
        }
        // At φ = 1 the derivative is the finite limit: for τ = 2 (n = 1),
        // ν² = σ²/(2(1 + φ)) exactly, so ∂ν²/∂φ = −σ²/(2(1 + φ)²) = −1/8 at φ = 1.
        let [dphi, _] = Process::Ar1 {
            phi: 1.0,
            sigma2: 1.0,
        }
        .implied_wv_gradient(2.0);
        assert_rel(dphi, -0.125, 1e-14);
        for phi in [0.3, 0.8] {
            let [dphi, _] = Process::Ar1 { phi, sigma2: 1.0 }.implied_wv_gradient(2.0);
            assert_rel(dphi, -0.5 / ((1.0 + phi) * (1.0 + phi)), 1e-13);
        }
    }

    #[test]
    fn kind_codes_parse_and_round_trip() {
        for kind in ProcessKind::ALL {
            assert_eq!(ProcessKind::parse(kind.code()), Some(kind));
            assert_eq!(ProcessKind::parse(&kind.code().to_lowercase()), Some(kind));
        }
        assert_eq!(ProcessKind::parse("AR1"), Some(ProcessKind::GM));
        assert_eq!(ProcessKind::parse("ar1"), Some(ProcessKind::GM));
        assert_eq!(ProcessKind::parse("BI"), None);
        assert_eq!(ProcessKind::parse(""), None);
        assert_eq!(ProcessKind::WN.long_name(), "white noise");
        let kinds: Vec<ProcessKind> = catalogue().iter().map(Process::kind).collect();
        assert_eq!(kinds, ProcessKind::ALL);
    }

    #[test]
    fn implied_wv_hand_values() {
        // WN σ² = 4, τ = 8: 4/8 = 0.5.
        assert_rel(
            Process::WhiteNoise { sigma2: 4.0 }.implied_wv(8.0),
            0.5,
            1e-15,
        );
        // QN Q² = 2, τ = 4: 6·2/16 = 0.75.
        assert_rel(
            Process::Quantization { q2: 2.0 }.implied_wv(4.0),
            0.75,
            1e-15,
        );
        // RW γ² = 3, τ = 2: 3·(4 + 2)/24 = 0.75.
        assert_rel(
            Process::RandomWalk { gamma2: 3.0 }.implied_wv(2.0),
            0.75,
            1e-15,
        );
        // DR ω = 2, τ = 4: 4·16/16 = 4.
        assert_rel(Process::Drift { omega: 2.0 }.implied_wv(4.0), 4.0, 1e-15);
        let ar1 = Process::Ar1 {
            phi: 0.5,
            sigma2: 1.0,
        };
        // τ = 2: W = (X_2 − X_1)/2, Var = 2γ(0)(1 − φ)/4 = σ²/(2(1 + φ)) = 1/3.
        assert_rel(ar1.implied_wv(2.0), 1.0 / 3.0, 1e-14);
        // τ = 4: W = (X_3 + X_4 − X_1 − X_2)/4 with γ(0) = 4/3, ρ(h) = 2^{−h}:
        // h'Γh/γ(0) = 4 + 2(ρ1 − ρ1 + ρ1) − 2(2ρ2) − 2ρ3 = 4 + 1 − 1 − 0.25 = 3.75,
        // so ν² = (4/3)·3.75/16 = 5/16.
        assert_rel(ar1.implied_wv(4.0), 0.3125, 1e-14);
    }

    #[test]
    fn ar1_wv_matches_innovation_reference_across_phi() {
        // The reference costs O(τ) and is accurate to ~τ·ε; 1e-10 leaves ample margin while
        // still catching the naive form, which loses ~(nb)^{-2}·ε (all digits at φ = 1 − 1e-9).
        for phi in [
            -0.9,
            -0.5,
            0.0,
            0.3,
            0.5,
            0.5000001,
            0.6,
            0.9,
            0.99,
            0.999,
            0.9999999,
            1.0 - 1e-9,
        ] {
            for j in 1..=10 {
                let tau = 1usize << j;
                let wv = Process::Ar1 { phi, sigma2: 2.0 }.implied_wv(tau as f64);
                assert_rel(wv, ar1_wv_reference(phi, 2.0, tau), 1e-10);
            }
        }
    }

    #[test]
    fn ar1_wv_matches_simts_closed_form_where_well_conditioned() {
        // simts' ar1_to_wv form, 2σ²[τ/2 − 3φ − (τ/2)φ² + 4φ^{τ/2+1} − φ^{τ+1}] /
        // [(1 − φ)²(1 − φ²)τ²]; at these φ it cancels by at most a few digits.
        for phi in [0.2, 0.7, 0.95] {
            for j in 1..=12 {
                let tau = f64::from(1u32 << j);
                let h = tau / 2.0;
                let simts = 2.0
                    * (h - 3.0 * phi - h * phi * phi + 4.0 * phi.powf(h + 1.0)
                        - phi.powf(tau + 1.0))
                    / ((1.0 - phi).powi(2) * (1.0 - phi * phi) * tau * tau);
                assert_rel(
                    Process::Ar1 { phi, sigma2: 1.0 }.implied_wv(tau),
                    simts,
                    1e-9,
                );
            }
        }
    }

    #[test]
    fn ar1_wv_limits_are_white_noise_and_random_walk() {
        for j in 1..=20 {
            let tau = f64::from(1u32 << j);
            let wn = Process::WhiteNoise { sigma2: 3.0 }.implied_wv(tau);
            let rw = Process::RandomWalk { gamma2: 3.0 }.implied_wv(tau);
            let ar1 = |phi| Process::Ar1 { phi, sigma2: 3.0 }.implied_wv(tau);
            assert_rel(ar1(0.0), wn, 1e-15);
            // ν² − σ²/τ = O(φ): φ = 1e-12 is within 1e-11 relative of white noise.
            assert_rel(ar1(1e-12), wn, 1e-11);
            assert_rel(ar1(1.0), rw, 1e-14);
            // The first-order correction in b = −ln φ is O(bτ): at b ≈ 1e-12, τ ≤ 2^20 it is
            // below 1e-6.
            assert_rel(ar1(1.0 - 1e-12), rw, 1e-6);
        }
    }

    #[test]
    fn implied_avar_matches_direct_allan_formulas() {
        let (sigma2, q2, gamma2, omega) = (2.0, 0.3, 0.7, -0.4);
        for n in [1.0, 2.0, 4.0, 64.0, 1024.0] {
            let avar = |p: Process| p.implied_avar(n);
            assert_rel(avar(Process::WhiteNoise { sigma2 }), sigma2 / n, 1e-15);
            assert_rel(
                avar(Process::Quantization { q2 }),
                3.0 * q2 / (n * n),
                1e-15,
            );
            assert_rel(
                avar(Process::RandomWalk { gamma2 }),
                gamma2 * (2.0 * n * n + 1.0) / (6.0 * n),
                1e-15,
            );
            assert_rel(
                avar(Process::Drift { omega }),
                omega * omega * n * n / 2.0,
                1e-15,
            );
        }
        // AR1 at n = 1: AVar = ½E[(X_2 − X_1)²] = γ(0)(1 − φ) = σ²/(1 + φ).
        let ar1 = Process::Ar1 {
            phi: 0.8,
            sigma2: 1.8,
        };
        assert_rel(ar1.implied_avar(1.0), 1.8 / 1.8, 1e-14);
    }

    #[test]
    fn stationary_variances() {
        assert_eq!(
            Process::WhiteNoise { sigma2: 2.0 }.stationary_variance(),
            Some(2.0)
        );
        assert_eq!(
            Process::Quantization { q2: 2.0 }.stationary_variance(),
            Some(4.0)
        );
        let ar1 = Process::Ar1 {
            phi: 0.6,
            sigma2: 1.28,
        };
        assert_rel(ar1.stationary_variance().unwrap(), 2.0, 1e-15); // 1.28/0.64
        assert_eq!(
            Process::RandomWalk { gamma2: 1.0 }.stationary_variance(),
            None
        );
        assert_eq!(Process::Drift { omega: 1.0 }.stationary_variance(), None);
        let unit_root = Process::Ar1 {
            phi: 1.0,
            sigma2: 1.0,
        };
        assert_eq!(unit_root.stationary_variance(), None);
    }

    #[test]
    fn physical_conversions_hand_values() {
        let dt = 0.01;
        // ARW 0.1 deg/√h = 0.1·(π/180)/60 rad/√s; at 100 Hz σ = N/√dt = 10 N.
        let arw = 0.1 * std::f64::consts::PI / 180.0 / 60.0;
        let wn = Process::white_noise_from_density(arw, dt);
        let Process::WhiteNoise { sigma2 } = wn else {
            unreachable!()
        };
        assert_rel(sigma2.sqrt(), 2.908_882_086_657_216e-4, 1e-14);
        // RRW K = 1e-4 u/√s at 100 Hz: γ = K√dt = 1e-5.
        let rw = Process::random_walk_from_coefficient(1e-4, dt);
        assert_eq!(
            rw,
            Process::RandomWalk {
                gamma2: 1e-4 * 1e-4 * dt
            }
        );
        // Ramp 3e-3 u/s: ω = 3e-5 u per sample.
        assert_eq!(
            Process::drift_from_slope(3e-3, dt),
            Process::Drift { omega: 3e-3 * dt }
        );
        // Q = 2e-6 u·s at 100 Hz: Q/dt = 2e-4 u, Q² = 4e-8 u².
        let Process::Quantization { q2 } = Process::quantization_from_coefficient(2e-6, dt) else {
            unreachable!()
        };
        assert_rel(q2, 4e-8, 1e-14);
        // GM β = 0.01 /s (τ_c = 100 s), σ_GM = 0.01 u at 100 Hz: φ = e^{−1e-4},
        // σ² = 1e-4 (1 − e^{−2e-4}) = 1.999_800_013_332_667e-8.
        let Process::Ar1 { phi, sigma2 } = Process::gauss_markov(0.01, 1e-4, dt) else {
            unreachable!()
        };
        assert_rel(phi, 0.999_900_004_999_833_3, 1e-15);
        assert_rel(sigma2, 1.999_800_013_332_667e-8, 1e-13);
    }

    #[test]
    fn physical_conversions_round_trip() {
        let dt = 1.0 / 200.0;
        let value = |p: &Process, symbol: &str| {
            p.physical(dt)
                .into_iter()
                .find(|q| q.symbol == symbol)
                .unwrap()
                .value_si
        };
        let wn = Process::white_noise_from_density(3e-5, dt);
        assert_rel(value(&wn, "N"), 3e-5, 1e-14);
        let rw = Process::random_walk_from_coefficient(2e-6, dt);
        assert_rel(value(&rw, "K"), 2e-6, 1e-14);
        let dr = Process::drift_from_slope(-5e-7, dt);
        assert_rel(value(&dr, "R"), -5e-7, 1e-14);
        let qn = Process::quantization_from_coefficient(1e-7, dt);
        assert_rel(value(&qn, "Q"), 1e-7, 1e-14);
        // φ = e^{−β dt} is stored to ε relative, so β = −ln φ/dt recovers to ε/(β dt):
        // 1e-16/2.5e-5 ≈ 4e-12 here; 1e-10 allows for that.
        let gm = Process::gauss_markov(5e-3, 4e-6, dt);
        assert_rel(value(&gm, "β"), 5e-3, 1e-10);
        assert_rel(value(&gm, "τ_c"), 200.0, 1e-10);
        assert_rel(value(&gm, "σ_GM"), 2e-3, 1e-10);
    }

    #[test]
    fn a_gauss_markov_model_carried_from_100_to_200_hz() {
        // τ = 50 s, σ = 1e-3 u fitted at 100 Hz: at 200 Hz φ = e^{−dt/τ} with dt = 5 ms, and
        // the stationary variance stays σ² = 1e-6 u².
        let (dt1, dt2) = (0.01, 0.005);
        let gm = Process::gauss_markov(1.0 / 50.0, 1e-6, dt1);
        let Process::Ar1 { phi, sigma2 } = gm.resampled(dt1, dt2).unwrap() else {
            unreachable!()
        };
        assert_rel(phi, (-dt2 / 50.0f64).exp(), 1e-12);
        let at_200 = Process::Ar1 { phi, sigma2 };
        assert_rel(at_200.stationary_variance().unwrap(), 1e-6, 1e-12);
        // Innovation by hand: σ²_GM (1 − e^{−2 dt/τ}).
        assert_rel(sigma2, 1e-6 * (1.0 - (-2.0 * dt2 / 50.0f64).exp()), 1e-11);
    }

    #[test]
    fn resampling_preserves_the_physical_coefficients() {
        let (dt1, dt2) = (0.01, 0.005);
        let again = |p: Process| p.resampled(dt1, dt2).unwrap();
        // WN: the density σ²·dt; RW: γ²/dt; DR: ω/dt; QN: Q²·dt².
        let Process::WhiteNoise { sigma2 } = again(Process::WhiteNoise { sigma2: 4e-6 }) else {
            unreachable!()
        };
        assert_rel(sigma2 * dt2, 4e-6 * dt1, 1e-14);
        let Process::RandomWalk { gamma2 } = again(Process::RandomWalk { gamma2: 3e-12 }) else {
            unreachable!()
        };
        assert_rel(gamma2 / dt2, 3e-12 / dt1, 1e-14);
        let Process::Drift { omega } = again(Process::Drift { omega: -2e-9 }) else {
            unreachable!()
        };
        assert_rel(omega / dt2, -2e-9 / dt1, 1e-14);
        let Process::Quantization { q2 } = again(Process::Quantization { q2: 5e-8 }) else {
            unreachable!()
        };
        assert_rel(q2 * dt2 * dt2, 5e-8 * dt1 * dt1, 1e-14);
    }

    #[test]
    fn resampling_there_and_back_returns_the_input() {
        let (dt1, dt2) = (0.01, 0.005);
        let models = [
            Process::WhiteNoise { sigma2: 2.5e-6 },
            Process::Quantization { q2: 4.0e-7 },
            Process::RandomWalk { gamma2: 3.0e-10 },
            Process::Drift { omega: -2.0e-7 },
            Process::gauss_markov(1.0 / 50.0, 1e-6, dt1),
            Process::gauss_markov(4.0, 3e-5, dt1),
        ];
        let values = |p: &Process| match *p {
            Process::WhiteNoise { sigma2: v }
            | Process::Quantization { q2: v }
            | Process::RandomWalk { gamma2: v }
            | Process::Drift { omega: v } => vec![v],
            Process::Ar1 { phi, sigma2 } => vec![phi, sigma2],
        };
        for p in models {
            let back = p
                .resampled(dt1, dt2)
                .and_then(|q| q.resampled(dt2, dt1))
                .unwrap();
            assert_eq!(back.kind(), p.kind());
            for (b, a) in values(&back).iter().zip(values(&p)) {
                assert_rel(*b, a, 1e-12);
            }
        }
    }

    #[test]
    fn processes_without_a_physical_form_are_refused() {
        for bad in [
            Process::Ar1 {
                phi: -0.3,
                sigma2: 1.0,
            },
            Process::Ar1 {
                phi: 1.0,
                sigma2: 1.0,
            },
            Process::WhiteNoise { sigma2: -1.0 },
            Process::Drift { omega: f64::NAN },
        ] {
            let err = bad.resampled(0.01, 0.005).unwrap_err();
            assert!(
                matches!(err, ContinuousTimeError::Refused { .. }),
                "{bad:?}"
            );
            assert!(err.to_string().contains("no continuous-time form"), "{err}");
        }
        assert_eq!(
            Process::WhiteNoise { sigma2: 1.0 }.resampled(0.01, 0.0),
            Err(ContinuousTimeError::BadSampleInterval(0.0))
        );
    }

    #[test]
    fn physical_units_match_scaling_with_dt() {
        // With the per-sample parameters held fixed, a physical value in u^a·s^b must scale
        // as dt^b: this ties each declared unit to its conversion formula.
        let (dt, factor) = (0.01, 4.0);
        for p in catalogue() {
            let at_dt = p.physical(dt);
            let at_scaled = p.physical(factor * dt);
            assert_eq!(at_dt.len(), at_scaled.len());
            for (a, b) in at_dt.iter().zip(&at_scaled) {
                let (u_power, s_power) = a.si_unit.exponents();
                assert!(u_power == 0 || u_power == 1);
                assert_rel(b.value_si, a.value_si * factor.powf(s_power), 1e-14);
            }
        }
    }

    #[test]
    fn simulate_into_adds_to_the_buffer() {
        // Same stream, once into zeros and once into ones: the paths differ by exactly 1
        // (up to the rounding of the addition), so simulate_into adds rather than overwrites.
        for p in catalogue() {
            let mut zeros = vec![0.0; 64];
            let mut ones = vec![1.0; 64];
            p.simulate_into(&mut zeros, &mut ChaCha8Rng::seed_from_u64(7));
            p.simulate_into(&mut ones, &mut ChaCha8Rng::seed_from_u64(7));
            for (z, o) in zeros.iter().zip(&ones) {
                assert!((o - z - 1.0).abs() < 1e-12, "{p:?}: {z} vs {o}");
            }
        }
    }

    #[test]
    fn state_space_forms() {
        let dt = 0.005;
        // WN: PSD σ²·dt = N².
        let wn = Process::white_noise_from_density(3e-4, dt);
        let StateSpace::White { psd } = wn.state_space(dt).unwrap() else {
            unreachable!()
        };
        assert_rel(psd, 9e-8, 1e-14);
        assert_eq!(wn.state_space(dt).unwrap().states(), 0);
        // QN: white with the sample variance 2Q².
        let StateSpace::White { psd } = (Process::Quantization { q2: 1e-6 })
            .state_space(dt)
            .unwrap()
        else {
            unreachable!()
        };
        assert_rel(psd, 2e-6 * dt, 1e-14);
        // RW: β = 0, q = γ²/dt = K², Q over dt = γ².
        let rw = Process::random_walk_from_coefficient(2e-5, dt);
        let form = rw.state_space(dt).unwrap();
        let StateSpace::FirstOrder { beta, psd } = form else {
            unreachable!()
        };
        assert_eq!(beta, 0.0);
        assert_rel(psd, 4e-10, 1e-14);
        assert_rel(first_order_noise(beta, psd, dt), 4e-10 * dt, 1e-14);
        assert_eq!(first_order_transition(beta, 1.0), 1.0);
        assert_eq!(form.stationary_variance(), None);
        // DR: a two-state ramp of slope ω/dt.
        let dr = Process::drift_from_slope(-3e-7, dt)
            .state_space(dt)
            .unwrap();
        assert_eq!(dr.states(), 2);
        let StateSpace::Ramp { slope } = dr else {
            unreachable!()
        };
        assert_rel(slope, -3e-7, 1e-12);
    }

    #[test]
    fn gauss_markov_state_space_is_exact_at_the_sample_interval() {
        let dt = 0.01;
        let (beta, var) = (1.0 / 250.0, 4e-6);
        let gm = Process::gauss_markov(beta, var, dt);
        let Process::Ar1 { phi, sigma2 } = gm else {
            unreachable!()
        };
        let form = gm.state_space(dt).unwrap();
        let StateSpace::FirstOrder { beta: b, psd } = form else {
            unreachable!()
        };
        // β = −ln φ/dt recovers to ~ε/(β dt); q = 2βσ²_GM.
        assert_rel(b, beta, 1e-10);
        assert_rel(psd, 2.0 * beta * var, 1e-10);
        assert_rel(form.stationary_variance().unwrap(), var, 1e-10);
        // Over one sample: the AR1 exactly. Over two: φ² and σ²(1 + φ²).
        assert_rel(first_order_transition(b, dt), phi, 1e-14);
        assert_rel(first_order_noise(b, psd, dt), sigma2, 1e-12);
        assert_rel(first_order_transition(b, 2.0 * dt), phi * phi, 1e-14);
        assert_rel(
            first_order_noise(b, psd, 2.0 * dt),
            sigma2 * (1.0 + phi * phi),
            1e-12,
        );
        // Over a long interval the noise tends to the stationary variance.
        assert_rel(first_order_noise(b, psd, 1e5), var, 1e-10);
        // A unit root is a random walk with γ² = σ², without cancellation near φ = 1.
        let unit = Process::Ar1 {
            phi: 1.0,
            sigma2: 3e-9,
        };
        assert_eq!(
            unit.state_space(dt).unwrap(),
            StateSpace::FirstOrder {
                beta: 0.0,
                psd: 3e-9 / dt
            }
        );
        let near = Process::Ar1 {
            phi: 1.0 - 1e-12,
            sigma2: 3e-9,
        };
        let StateSpace::FirstOrder { beta, psd } = near.state_space(dt).unwrap() else {
            unreachable!()
        };
        assert!(beta > 0.0 && beta < 1e-9);
        assert_rel(psd, 3e-9 / dt, 1e-9);
        // An explosive AR1 keeps its exact one-step form.
        let explosive = Process::Ar1 {
            phi: 1.001,
            sigma2: 1e-8,
        };
        let StateSpace::FirstOrder { beta, psd } = explosive.state_space(dt).unwrap() else {
            unreachable!()
        };
        assert!(beta < 0.0);
        assert_rel(first_order_transition(beta, dt), 1.001, 1e-14);
        assert_rel(first_order_noise(beta, psd, dt), 1e-8, 1e-12);
    }

    #[test]
    fn state_space_of_negatively_correlated_and_invalid_processes() {
        let dt = 0.01;
        // −1 < φ ≤ 0: white with the stationary variance.
        let ar = Process::Ar1 {
            phi: -0.5,
            sigma2: 0.75,
        };
        let StateSpace::White { psd } = ar.state_space(dt).unwrap() else {
            unreachable!()
        };
        assert_rel(psd, 1.0 * dt, 1e-14);
        let zero = Process::Ar1 {
            phi: 0.0,
            sigma2: 2.0,
        };
        assert_eq!(
            zero.state_space(dt),
            Ok(StateSpace::White { psd: 2.0 * dt })
        );
        for bad in [
            Process::Ar1 {
                phi: -1.0,
                sigma2: 1.0,
            },
            Process::Ar1 {
                phi: f64::NAN,
                sigma2: 1.0,
            },
            Process::WhiteNoise { sigma2: -1e-9 },
            Process::RandomWalk {
                gamma2: f64::INFINITY,
            },
            Process::Drift { omega: f64::NAN },
            Process::Quantization { q2: -1.0 },
        ] {
            let err = bad.state_space(dt).unwrap_err();
            assert!(matches!(err, StateSpaceError::Invalid { .. }), "{bad:?}");
            assert!(err.to_string().contains("has no state-space form"), "{err}");
        }
        assert_eq!(
            Process::WhiteNoise { sigma2: 1.0 }.state_space(0.0),
            Err(StateSpaceError::BadSampleInterval(0.0))
        );
    }
}
