"""Result objects: small frozen dataclasses holding numpy arrays, each with ``to_pandas()``.

Units: the input unit is written ``u`` (rad/s for gyros, m/s² for accelerometers, or any
unit: results follow it); times are seconds; variances are u².
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Tuple

import numpy as np


def _pandas():
    try:
        import pandas
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError("to_pandas() needs pandas: pip install pandas") from e
    return pandas


def render_unit(code: str, unit: str) -> str:
    """A unit code of the core ("u", "u*sqrt(s)", "u/sqrt(s)", "u/s", "u*s", "1/s", "s")
    with u replaced by ``unit``, simplified for rad/s and m/s²."""
    simplified = {
        ("rad/s", "u*sqrt(s)"): "rad/√s",
        ("rad/s", "u*s"): "rad",
        ("rad/s", "u/s"): "rad/s²",
        ("rad/s", "u/sqrt(s)"): "rad/s/√s",
        ("m/s^2", "u*sqrt(s)"): "m/s/√s",
        ("m/s^2", "u*s"): "m/s",
        ("m/s^2", "u/s"): "m/s³",
        ("m/s^2", "u/sqrt(s)"): "m/s²/√s",
    }
    key = (unit.replace("²", "^2"), code)
    if key in simplified:
        return simplified[key]
    if code in ("1/s", "s"):
        return code
    return code.replace("u", unit, 1).replace("*sqrt(s)", "·√s").replace("/sqrt(s)", "/√s").replace("*s", "·s")


@dataclass(frozen=True)
class NoiseTerm:
    """One noise term read off the Allan deviation.

    ``value`` is in the term's unit: N [u·√s] (ARW/VRW), K [u/√s] (RRW), Q [u·s],
    R [u/s], B [u]. ``tau_min_s``/``tau_max_s`` [s] is the τ span of the slope region used
    (for B both are the τ of the ADEV minimum); ``n_points`` the points in it.
    """

    symbol: str
    value: float
    tau_min_s: float
    tau_max_s: float
    n_points: int


@dataclass(frozen=True, repr=False)
class AllanResult:
    """Overlapping Allan variance of one axis.

    Arrays have one entry per averaging time: ``taus_s`` [s], ``avar`` [u²], ``adev``,
    ``adev_low``, ``adev_high`` [u] (the 1 − alpha interval from the equivalent degrees of
    freedom ``edf`` of the identified power-law ``noise``), ``cluster_samples`` (n = τ·rate)
    and ``n_terms`` (the differences averaged). ``terms`` maps "Q", "N", "B", "K", "R" to a
    :class:`NoiseTerm` or None where the curve shows no region of that slope.
    """

    taus_s: np.ndarray
    avar: np.ndarray
    adev: np.ndarray
    adev_low: np.ndarray
    adev_high: np.ndarray
    edf: np.ndarray
    noise: List[Optional[str]]
    cluster_samples: np.ndarray
    n_terms: np.ndarray
    n_samples: int
    rate_hz: float
    alpha: float
    terms: Dict[str, Optional[NoiseTerm]]

    @classmethod
    def _from(cls, d: Dict[str, Any]) -> "AllanResult":
        terms: Dict[str, Optional[NoiseTerm]] = {}
        for symbol in ("Q", "N", "B", "K", "R"):
            t = d["terms"][symbol]
            if t is None:
                terms[symbol] = None
            elif symbol == "B":
                terms[symbol] = NoiseTerm(symbol, t["value"], t["tau_s"], t["tau_s"], 1)
            else:
                terms[symbol] = NoiseTerm(
                    symbol, t["value"], t["tau_min_s"], t["tau_max_s"], t["n_points"]
                )
        fields = {k: v for k, v in d.items() if k != "terms"}
        return cls(terms=terms, **fields)

    def to_pandas(self):
        """One row per τ: tau_s, avar, adev, adev_low, adev_high, edf, noise, n_terms."""
        pd = _pandas()
        return pd.DataFrame(
            {
                "tau_s": self.taus_s,
                "avar": self.avar,
                "adev": self.adev,
                "adev_low": self.adev_low,
                "adev_high": self.adev_high,
                "edf": self.edf,
                "noise": self.noise,
                "n_terms": self.n_terms,
            }
        )

    def __repr__(self) -> str:
        read = ", ".join(f"{k}={t.value:.4g}" for k, t in self.terms.items() if t is not None)
        return (
            f"AllanResult({len(self.taus_s)} τ from {self.taus_s[0]:g} to {self.taus_s[-1]:g} s, "
            f"{self.n_samples} samples at {self.rate_hz:g} Hz; {read or 'no terms read'})"
        )


@dataclass(frozen=True, repr=False)
class WaveletVarianceResult:
    """Haar wavelet variance of one axis, levels j = 1..J.

    ``scales_s`` [s] = ``scales`` [samples] / rate (τ_j = 2^j samples); ``variance``,
    ``ci_low``, ``ci_high`` [u²] (1 − alpha "eta3" chi-square interval; for the robust
    estimator, the classical interval's relative widths inflated by √(1/efficiency));
    ``coefficients`` M_j = N − 2^j + 1 and ``dof`` η_j. ``kind`` is "classical" or "robust";
    a robust result also has ``efficiency``, ``tuning`` and ``tuning_constant`` c.
    Can be passed to :func:`driftlab.gmwm` and :func:`driftlab.select` instead of the data.
    """

    kind: str
    n: int
    rate_hz: float
    levels: np.ndarray
    scales: np.ndarray
    scales_s: np.ndarray
    variance: np.ndarray
    ci_low: np.ndarray
    ci_high: np.ndarray
    coefficients: np.ndarray
    dof: np.ndarray
    alpha: float
    efficiency: Optional[float] = None
    tuning: Optional[str] = None
    tuning_constant: Optional[float] = None

    def _dict(self) -> Dict[str, Any]:
        return dict(self.__dict__)

    def to_pandas(self):
        """One row per level: level, scale_s, variance, ci_low, ci_high, coefficients, dof."""
        pd = _pandas()
        return pd.DataFrame(
            {
                "level": self.levels,
                "scale_s": self.scales_s,
                "variance": self.variance,
                "ci_low": self.ci_low,
                "ci_high": self.ci_high,
                "coefficients": self.coefficients,
                "dof": self.dof,
            }
        )

    def __repr__(self) -> str:
        return (
            f"WaveletVarianceResult({self.kind}, {len(self.levels)} levels, "
            f"{self.n} samples at {self.rate_hz:g} Hz)"
        )


@dataclass(frozen=True, repr=False)
class ContaminationResult:
    """The robust-versus-classical contamination test of one axis.

    ``contaminated`` is True when at a tested level the robust 1 − alpha interval lies
    entirely below the classical one and the robust estimate is more than ``tolerance``
    (relative) below it, or when a single sample is a spike; ``contaminated_levels`` lists
    those levels, ``light_tailed_levels`` the levels where the robust interval lies above
    (quantisation, not contamination). The spike scan (the CLI's): ``spikes`` samples whose
    residual against their two neighbours exceeds ``spike_threshold`` [σ of a robust scale;
    Bonferroni bound at 0.1 %], and the largest residuals: ``largest_spike_samples``
    (0-based), ``largest_spike_times_s`` [s], ``largest_spike_z`` [σ].
    Per-level arrays: ``levels``, ``scales_s`` [samples → s], ``classical``/``robust`` and
    their ``*_low``/``*_high`` bounds [u²], ``ratio`` robust/classical, ``overlap``,
    ``robust_below``, ``tested``.
    """

    contaminated: bool
    contaminated_levels: List[int]
    light_tailed_levels: List[int]
    efficiency: float
    tuning_constant: float
    alpha: float
    tolerance: float
    spike_threshold: float
    spikes: int
    largest_spike_samples: np.ndarray
    largest_spike_times_s: np.ndarray
    largest_spike_z: np.ndarray
    rate_hz: float
    levels: np.ndarray
    scales_s: np.ndarray
    classical: np.ndarray
    classical_low: np.ndarray
    classical_high: np.ndarray
    robust: np.ndarray
    robust_low: np.ndarray
    robust_high: np.ndarray
    ratio: np.ndarray
    overlap: np.ndarray
    robust_below: np.ndarray
    tested: np.ndarray

    @classmethod
    def _from(cls, d: Dict[str, Any]) -> "ContaminationResult":
        d = dict(d)
        d["scales_s"] = d["scales_s"] / d["rate_hz"]
        return cls(**d)

    def to_pandas(self):
        """One row per level with both estimates, their bounds, the ratio and the flags."""
        pd = _pandas()
        names = [
            "levels", "scales_s", "classical", "classical_low", "classical_high", "robust",
            "robust_low", "robust_high", "ratio", "overlap", "robust_below", "tested",
        ]
        return pd.DataFrame({n: getattr(self, n) for n in names}).rename(
            columns={"levels": "level", "scales_s": "scale_s"}
        )

    def __repr__(self) -> str:
        verdict = (
            f"contaminated at levels {self.contaminated_levels}" if self.contaminated else "clean"
        )
        return f"ContaminationResult({verdict}, efficiency {self.efficiency:g})"


@dataclass(frozen=True)
class GaussMarkovEstimate:
    """A first-order Gauss–Markov fit: β [1/s] ± ``beta_se_per_s``, correlation time
    1/β [s], stationary σ_GM [u] (σ²_GM ± ``sigma2_gm_se`` [u²]), fitted over lags
    ``first_lag_s``..``last_lag_s`` [s], residual RMS of the autocovariance fit [u²]."""

    beta_per_s: float
    beta_se_per_s: float
    correlation_time_s: float
    sigma_gm: float
    sigma2_gm: float
    sigma2_gm_se: float
    first_lag_s: float
    last_lag_s: float
    residual_rms: float


@dataclass(frozen=True, repr=False)
class AcfResult:
    """The autocorrelation of one axis and its first-order Gauss–Markov fit.

    ``lags_s`` [s], ``autocorrelation`` [-], ``autocovariance`` [u²], the white-noise
    ``band`` half-width at ``confidence``, the removed ``mean`` [u]. ``status`` is "fitted"
    or "no_correlation" (then ``reason`` says why and ``estimate`` is the tentative fit, if
    any).
    """

    lags_s: np.ndarray
    autocorrelation: np.ndarray
    autocovariance: np.ndarray
    band: float
    confidence: float
    mean: float
    status: str
    reason: Optional[str]
    estimate: Optional[GaussMarkovEstimate]

    @classmethod
    def _from(cls, d: Dict[str, Any]) -> "AcfResult":
        d = dict(d)
        if d["estimate"] is not None:
            d["estimate"] = GaussMarkovEstimate(**d["estimate"])
        return cls(**d)

    def to_pandas(self):
        """One row per lag: lag_s, autocorrelation, autocovariance."""
        pd = _pandas()
        return pd.DataFrame(
            {
                "lag_s": self.lags_s,
                "autocorrelation": self.autocorrelation,
                "autocovariance": self.autocovariance,
            }
        )

    def __repr__(self) -> str:
        if self.status == "fitted" and self.estimate is not None:
            e = self.estimate
            return (
                f"AcfResult(GM fitted: correlation time {e.correlation_time_s:.4g} s, "
                f"σ_GM {e.sigma_gm:.4g})"
            )
        return f"AcfResult(no correlation: {self.reason})"


@dataclass(frozen=True, repr=False)
class GmwmResult:
    """A GMWM fit of one model to one wavelet variance.

    Parameter table (one entry per physical parameter, components in the canonical order
    GMs first, by correlation time): ``component``, ``process`` (GM, WN, QN, RW, DR),
    ``parameter`` (its name), ``symbol`` (N, K, Q, R, β, τ_c, σ_GM), ``value`` with ``se``
    and the ``ci_level`` interval ``ci_low``..``ci_high`` in ``unit`` (SI relative to the
    input unit). ``terms`` are the components as (code, SI values) — WN (N), QN (Q), RW (K),
    DR (R), GM (β, σ_GM) — the form :func:`driftlab.simulate` takes. ``objective`` is the
    weighted GMWM objective; ``implied_total`` [u²] and ``implied_components`` the model's
    wavelet variance at ``implied_scales_s`` [s].
    """

    model: str
    objective: float
    converged: bool
    iterations: int
    rate_hz: float
    component: List[int]
    process: List[str]
    parameter: List[str]
    symbol: List[str]
    unit: List[str]
    value: np.ndarray
    se: np.ndarray
    ci_low: np.ndarray
    ci_high: np.ndarray
    terms: List[Tuple[str, List[float]]]
    implied_scales_s: np.ndarray
    implied_total: np.ndarray
    implied_components: List[np.ndarray]

    @classmethod
    def _from(cls, d: Dict[str, Any], unit: str) -> "GmwmResult":
        d = dict(d)
        codes = d.pop("unit_code")
        d["unit"] = [render_unit(c, unit) for c in codes]
        d["implied_scales_s"] = d.pop("implied_scales") / d["rate_hz"]
        d["implied_components"] = [np.asarray(c) for c in d["implied_components"]]
        d["terms"] = [(code, list(values)) for code, values in d["terms"]]
        return cls(**d)

    def to_pandas(self):
        """The parameter table: one row per physical parameter."""
        pd = _pandas()
        return pd.DataFrame(
            {
                "component": self.component,
                "process": self.process,
                "parameter": self.parameter,
                "symbol": self.symbol,
                "value": self.value,
                "se": self.se,
                "ci_low": self.ci_low,
                "ci_high": self.ci_high,
                "unit": self.unit,
            }
        )

    def __repr__(self) -> str:
        params = ", ".join(
            f"{s}={v:.4g} {u}" for s, v, u in zip(self.symbol, self.value, self.unit) if s != "τ_c"
        )
        return f"GmwmResult({self.model}: {params}; objective {self.objective:.4g})"


@dataclass(frozen=True, repr=False)
class SelectionResult:
    """The WIC ranking of a model set on one axis.

    One entry per model, in the set's order: ``index`` (its number in the set, e.g. Table 4
    of the paper for "paper-44"), ``model``, ``parameters``, ``objective``, ``optimism``,
    ``wic`` = objective + optimism, the goodness-of-fit ``gof_statistic`` with ``gof_dof``
    and ``p_value`` (NaN when J = p), ``rank`` (1 = smallest WIC), ``converged``.
    ``selected_model`` (index ``selected``) is chosen by the rule; ``selected_fit`` is its
    :class:`GmwmResult`; ``fallback`` says the "adequate" rule found no adequate model.
    """

    set: str
    index: List[int]
    model: List[str]
    parameters: List[int]
    objective: np.ndarray
    optimism: np.ndarray
    wic: np.ndarray
    gof_statistic: np.ndarray
    gof_dof: List[int]
    p_value: np.ndarray
    rank: List[int]
    converged: List[bool]
    selected: int
    selected_model: str
    fallback: bool
    selected_fit: GmwmResult

    @classmethod
    def _from(cls, d: Dict[str, Any], unit: str) -> "SelectionResult":
        d = dict(d)
        d["selected_fit"] = GmwmResult._from(d["selected_fit"], unit)
        return cls(**d)

    def to_pandas(self):
        """The ranking, sorted by rank."""
        pd = _pandas()
        names = [
            "index", "model", "parameters", "objective", "optimism", "wic", "gof_statistic",
            "gof_dof", "p_value", "rank", "converged",
        ]
        return pd.DataFrame({n: getattr(self, n) for n in names}).sort_values("rank")

    def __repr__(self) -> str:
        return (
            f"SelectionResult({len(self.model)} models of {self.set}; selected "
            f"{self.selected_model})"
        )


@dataclass(frozen=True, repr=False)
class CalibrationResult:
    """A triad calibration m = K·t + b (K = I + S + M).

    ``bias`` [SI: m/s² or rad/s] ± ``bias_se``; ``scale`` s_i = K_ii − 1 [-] ± ``scale_se``;
    ``misalignment`` (3×3 off-diagonal M [≈ rad], None for the closed form) ± its SE; ``k``
    the 3×3 K; ``residual_rms`` per axis [SI]; ``windows`` used; ``extra`` holds the sensor's
    additions (``gravity_m_s2`` and ``bias_mg``, or ``bias_deg_h``).
    """

    bias: np.ndarray
    bias_se: np.ndarray
    scale: np.ndarray
    scale_se: np.ndarray
    misalignment: Optional[np.ndarray]
    misalignment_se: Optional[np.ndarray]
    k: np.ndarray
    residual_rms: np.ndarray
    residual_dof: int
    windows: int
    extra: Dict[str, Any] = field(default_factory=dict)

    @classmethod
    def _from(cls, d: Dict[str, Any]) -> "CalibrationResult":
        d = dict(d)
        own = {}
        for name in ("bias", "bias_se", "scale", "scale_se", "k", "residual_rms"):
            own[name] = np.asarray(d.pop(name))
        for name in ("misalignment", "misalignment_se"):
            value = d.pop(name)
            own[name] = None if value is None else np.asarray(value)
        own["residual_dof"] = d.pop("residual_dof")
        own["windows"] = d.pop("windows")
        return cls(extra=d, **own)

    def to_pandas(self):
        """One row per axis: bias, bias_se, scale, scale_se, residual_rms."""
        pd = _pandas()
        return pd.DataFrame(
            {
                "bias": self.bias,
                "bias_se": self.bias_se,
                "scale": self.scale,
                "scale_se": self.scale_se,
                "residual_rms": self.residual_rms,
            },
            index=pd.Index(["x", "y", "z"], name="axis"),
        )

    def __repr__(self) -> str:
        return f"CalibrationResult(bias {self.bias}, scale {self.scale}, {self.windows} windows)"
