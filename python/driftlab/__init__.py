"""driftlab: inertial-sensor noise characterisation on numpy arrays.

The numerics are driftlab's Rust core (the same code as the ``driftlab`` command line):
Allan variance with EDF intervals and the noise-term reading, classical and robust Haar
wavelet variance, the contamination test, the ACF Gauss–Markov fit, GMWM fits, WIC model
selection, simulation, six-position and rate-table calibration.
``driftlab.allantools`` is a drop-in for allantools' ``adev`` and ``oadev``.

Conventions:
- ``x`` is 1-D (one axis) or 2-D (samples × axes, one column per axis). A 2-D input
  returns a list of results, one per column, computed in parallel with the GIL released.
- Inputs are SI (rad/s, m/s²) with the sampling rate ``rate_hz`` [Hz] given; results are in
  the input unit u (u² for variances), times in seconds. Any consistent unit works.
- Bad input raises :class:`DriftlabError` (a ``ValueError``) whose message locates the
  problem (``x[41, 2] (column 2): value nan is not finite``), or ``TypeError`` for a
  non-numeric dtype.
"""

from __future__ import annotations

import math
import re
from typing import Any, List, Optional, Sequence, Tuple, Union

import numpy as np

from . import _driftlab
from ._driftlab import DriftlabError
from ._input import as_rows, as_window
from ._results import (
    AcfResult,
    AllanResult,
    CalibrationResult,
    ContaminationResult,
    GaussMarkovEstimate,
    GmwmResult,
    NoiseTerm,
    SelectionResult,
    WaveletVarianceResult,
)

__version__ = _driftlab.__version__

__all__ = [
    "DriftlabError",
    "allan",
    "wavelet_variance",
    "contamination_test",
    "acf_gauss_markov",
    "gmwm",
    "select",
    "simulate",
    "calibrate_six_position",
    "calibrate_rate_table",
    "AllanResult",
    "NoiseTerm",
    "WaveletVarianceResult",
    "ContaminationResult",
    "AcfResult",
    "GaussMarkovEstimate",
    "GmwmResult",
    "SelectionResult",
    "CalibrationResult",
]


def _one_or_list(results: list, two_d: bool):
    return results if two_d else results[0]


def _compat(compat: Optional[str]) -> bool:
    if compat is None:
        return False
    if compat == "simts":
        return True
    raise DriftlabError(f'compat must be None or "simts", got {compat!r}')


def allan(x, rate_hz: float, taus: Union[str, Sequence[float]] = "octave", alpha: float = 0.05,
          compat: Optional[str] = None):
    """Overlapping Allan variance with confidence intervals and the noise-term reading.

    Args:
        x: rate samples [u] (1-D, or samples × axes).
        rate_hz: sampling rate [Hz].
        taus: "octave" (cluster sizes 2, 4, …, 2^(⌊log₂N⌋−1) samples), "log" (10 per
            decade up to N/2) or a sequence of averaging times [s] (rounded to whole samples).
        alpha: 1 − confidence level of the intervals (0.05: 95 %).
        compat: None (textbook estimator, EDF chi-square intervals with the noise type
            identified per τ) or "simts" (the R package avar's divisor and ±2e intervals).

    Returns:
        :class:`AllanResult` (a list of them for 2-D ``x``): τ [s], AVAR [u²], ADEV and its
        interval [u], EDF, and ``terms``: N [u·√s], B [u], K [u/√s], Q [u·s], R [u/s] with
        the τ span each was read from.
    """
    rows, two_d = as_rows(x)
    if isinstance(taus, str):
        grid, list_s = taus, None
    else:
        grid, list_s = "", [float(t) for t in np.atleast_1d(np.asarray(taus, dtype=float))]
    out = _driftlab.allan(rows, two_d, float(rate_hz), grid, list_s, float(alpha), _compat(compat))
    return _one_or_list([AllanResult._from(d) for d in out], two_d)


def _levels(levels: Union[str, int]) -> Tuple[Optional[int], str]:
    if isinstance(levels, str):
        return None, levels
    if isinstance(levels, (int, np.integer)) and not isinstance(levels, bool):
        if levels < 1:
            raise DriftlabError(f"levels must be at least 1, got {levels}")
        return int(levels), "estimation"
    raise DriftlabError(f'levels must be a number, "estimation" or "wv-tables", got {levels!r}')


def wavelet_variance(x, rate_hz: float, robust: bool = False, efficiency: float = 0.6,
                     levels: Union[str, int] = "estimation", alpha: float = 0.05,
                     compat: Optional[str] = None):
    """Haar (MODWT, brick-walled) wavelet variance with "eta3" confidence intervals.

    Args:
        x: samples [u] (1-D, or samples × axes).
        rate_hz: sampling rate [Hz].
        robust: the biweight M-estimator (robust to outliers) instead of the mean of squares.
        efficiency: nominal efficiency of the robust estimator at the Gaussian, in (0, 0.99].
        levels: "estimation" (J = ⌊log₂N⌋, as simts/gmwm estimate), "wv-tables"
            (J = ⌊log₂N⌋ − 1, the wv package and its published tables) or a number J.
        alpha: 1 − confidence level of the intervals.
        compat: None, or "simts" for the reference packages' robust tuning (c = 4.97336 at
            efficiency 0.6) and their Brent scale solve.

    Returns:
        :class:`WaveletVarianceResult` (a list for 2-D ``x``): scales τ_j = 2^j samples
        (``scales_s`` [s]), ν² and its interval [u²].
    """
    rows, two_d = as_rows(x)
    j, convention = _levels(levels)
    out = _driftlab.wavelet_variance(rows, two_d, float(rate_hz), bool(robust), float(efficiency),
                                     j, convention, float(alpha), _compat(compat))
    return _one_or_list([WaveletVarianceResult(**d) for d in out], two_d)


def contamination_test(x, rate_hz: float, efficiency: float = 0.6, tolerance: float = 0.05,
                       levels: Union[str, int] = "estimation", alpha: float = 0.05,
                       compat: Optional[str] = None):
    """Robust-versus-classical wavelet-variance contamination test.

    A series is contaminated when at a level with at least 2^j coefficients the robust
    interval lies entirely below the classical one and the robust estimate is more than
    ``tolerance`` (relative) lower. Arguments as :func:`wavelet_variance`.

    Returns:
        :class:`ContaminationResult` (a list for 2-D ``x``).
    """
    rows, two_d = as_rows(x)
    j, convention = _levels(levels)
    out = _driftlab.contamination_test(rows, two_d, float(rate_hz), float(efficiency),
                                       float(tolerance), j, convention, float(alpha),
                                       _compat(compat))
    return _one_or_list([ContaminationResult._from(d) for d in out], two_d)


def acf_gauss_markov(x, rate_hz: float, confidence: float = 0.95):
    """Autocorrelation and the first-order Gauss–Markov fit (β, σ_GM) of each axis.

    Args:
        x: samples [u] (1-D, or samples × axes).
        rate_hz: sampling rate [Hz].
        confidence: level of the white-noise band and of the significance checks.

    Returns:
        :class:`AcfResult` (a list for 2-D ``x``): ACF at lags [s]; ``estimate`` β [1/s],
        correlation time [s], σ_GM [u] with standard errors, or ``status`` "no_correlation"
        with the ``reason``.
    """
    rows, two_d = as_rows(x)
    out = _driftlab.acf_gauss_markov(rows, two_d, float(rate_hz), float(confidence))
    return _one_or_list([AcfResult._from(d) for d in out], two_d)


def _wv_dicts(x_or_wv, rate_hz, robust, efficiency):
    """The wavelet-variance dicts of data or of WaveletVarianceResult(s), and their rate."""
    if isinstance(x_or_wv, WaveletVarianceResult):
        return [x_or_wv._dict()], x_or_wv.rate_hz, False
    if isinstance(x_or_wv, (list, tuple)) and x_or_wv and all(
        isinstance(w, WaveletVarianceResult) for w in x_or_wv
    ):
        rates = {w.rate_hz for w in x_or_wv}
        if len(rates) != 1:
            raise DriftlabError(f"wavelet variances at different rates: {sorted(rates)} Hz")
        return [w._dict() for w in x_or_wv], rates.pop(), True
    if rate_hz is None:
        raise DriftlabError("rate_hz [Hz] is needed when data (not a wavelet variance) is given")
    wv = wavelet_variance(x_or_wv, rate_hz, robust=robust, efficiency=efficiency)
    if isinstance(wv, list):
        return [w._dict() for w in wv], float(rate_hz), True
    return [wv._dict()], float(rate_hz), False


def gmwm(x_or_wv, model: str = "3GM+WN+RW", rate_hz: Optional[float] = None,
         robust: bool = False, efficiency: float = 0.6, unit: str = "u", starts: int = 12,
         seed: int = 1337, ci_level: float = 0.95):
    """Fits an error model by the generalised method of wavelet moments.

    Args:
        x_or_wv: samples [u] (1-D or samples × axes; their wavelet variance is computed with
            ``robust``/``efficiency``), or a :class:`WaveletVarianceResult` (or a list).
        model: a model string: GM (or AR1, with a count: 3GM), WN, QN, RW, DR joined by "+".
        rate_hz: sampling rate [Hz] (taken from a wavelet variance when one is given).
        unit: the name of u used in the parameter units ("rad/s", "m/s^2", …).
        starts: generated starting points of the optimiser; seed: their random draws.
        ci_level: coverage of the parameter intervals.

    Returns:
        :class:`GmwmResult` (a list for several axes): physical parameters (N [u·√s],
        K [u/√s], Q [u·s], R [u/s], β [1/s], τ_c [s], σ_GM [u]) with SEs and intervals.
    """
    wvs, rate, several = _wv_dicts(x_or_wv, rate_hz, robust, efficiency)
    out = _driftlab.gmwm(wvs, str(model), rate, int(starts), int(seed), float(ci_level))
    return _one_or_list([GmwmResult._from(d, unit) for d in out], several)


def select(x_or_wv, models: Union[str, Sequence[str]] = "paper-44",
           rate_hz: Optional[float] = None, robust: bool = False, efficiency: float = 0.6,
           covariance: str = "analytic", rule: str = "wic", alpha: float = 0.05,
           unit: str = "u", starts: int = 12, seed: int = 1337, ci_level: float = 0.95):
    """Ranks candidate models by the Wavelet Information Criterion (WIC).

    Args:
        x_or_wv: as :func:`gmwm`.
        models: a preset ("paper-44": the paper's 44 candidates) or a list of model strings.
        covariance: the covariance of the WV behind the optimism — "analytic" (model-based,
            the pipeline default), "bootstrap" (50 series simulated from the largest model,
            the reference packages' choice) or "intervals" (diagonal, from the CIs).
        rule: "wic" (smallest WIC) or "adequate" (the smallest model whose goodness-of-fit
            p-value exceeds ``alpha``).
        Others as :func:`gmwm`.

    Ctrl-C (KeyboardInterrupt) stops the ranking before its next model fit.

    Returns:
        :class:`SelectionResult` (a list for several axes).
    """
    wvs, rate, several = _wv_dicts(x_or_wv, rate_hz, robust, efficiency)
    if isinstance(models, str):
        preset, model_list = models, None
    else:
        preset, model_list = None, [str(m) for m in models]
    if rule == "wic":
        rule_alpha = None
    elif rule == "adequate":
        rule_alpha = float(alpha)
    else:
        raise DriftlabError(f'rule must be "wic" or "adequate", got {rule!r}')
    out = _driftlab.select(wvs, preset, model_list, rate, str(covariance), rule_alpha,
                           int(starts), int(seed), float(ci_level))
    return _one_or_list([SelectionResult._from(d, unit) for d in out], several)


# Parameters of each process in a simulate() model string, in the order the core takes them.
_TERM_PARAMETERS = {"WN": ("N",), "QN": ("Q",), "RW": ("K",), "DR": ("R",), "GM": ("beta", "sigma")}


def _split_terms(text: str) -> List[Tuple[str, int]]:
    """The "+"-separated terms of ``text`` outside parentheses, with their offsets."""
    terms, depth, start = [], 0, 0
    for i, c in enumerate(text):
        if c == "(":
            depth += 1
        elif c == ")":
            depth -= 1
        elif c == "+" and depth == 0:
            terms.append((text[start:i], start))
            start = i + 1
    terms.append((text[start:], start))
    return terms


def _parse_model_with_values(text: str) -> List[Tuple[str, List[float]]]:
    """"WN(N=2e-3)+GM(beta=0.5, sigma=1e-3)+RW(K=3e-5)" → [(code, SI values), …]."""
    out = []
    for term, offset in _split_terms(text):
        m = re.fullmatch(r"\s*([A-Za-z0-9]+)\s*\((.*)\)\s*", term)
        if m is None:
            raise DriftlabError(
                f"term {term.strip()!r} at byte {offset} of {text!r}: expected CODE(name=value, …), "
                "e.g. WN(N=2e-3), GM(beta=0.5, sigma=1e-3)"
            )
        code = m.group(1).upper()
        code = "GM" if code == "AR1" else code
        if code not in _TERM_PARAMETERS:
            raise DriftlabError(
                f"unknown process {m.group(1)!r} at byte {offset} of {text!r}: expected GM "
                "(or AR1), WN, QN, RW or DR"
            )
        given = {}
        for item in filter(None, (s.strip() for s in m.group(2).split(","))):
            name, _, value = item.partition("=")
            name = name.strip()
            if name == "tau_c" and code == "GM":
                name, value = "beta", repr(1.0 / float(value))
            try:
                given[name] = float(value)
            except ValueError:
                raise DriftlabError(
                    f"{code} at byte {offset} of {text!r}: {item!r} is not name=number"
                ) from None
        expected = _TERM_PARAMETERS[code]
        if set(given) != set(expected):
            raise DriftlabError(
                f"{code} at byte {offset} of {text!r} takes {', '.join(expected)} "
                f"(GM also tau_c instead of beta), got {', '.join(given) or 'nothing'}"
            )
        out.append((code, [given[name] for name in expected]))
    return out


def simulate(model: Union[str, GmwmResult, Sequence[Tuple[str, Sequence[float]]]], n: int,
             rate_hz: float, seed: int = 0) -> np.ndarray:
    """A sample path of an error model: ``n`` samples [u] at ``rate_hz`` [Hz].

    Args:
        model: the model with its physical (SI) parameters, as a string such as
            ``"WN(N=2e-3)+GM(beta=0.5, sigma=1e-3)+RW(K=3e-5)"`` — WN(N [u·√s]),
            QN(Q [u·s]), RW(K [u/√s]), DR(R [u/s]), GM(beta [1/s] or tau_c [s], sigma [u]) —
            or a :class:`GmwmResult` (its fitted parameters), or a list of (code, values).
        seed: the random seed; the same seed gives the same path bit for bit.

    Returns:
        A float64 array of ``n`` samples.
    """
    if isinstance(model, GmwmResult):
        terms = model.terms
    elif isinstance(model, str):
        terms = _parse_model_with_values(model)
    else:
        terms = [(str(code).upper(), [float(v) for v in values]) for code, values in model]
    if not isinstance(n, (int, np.integer)) or isinstance(n, bool) or n < 0:
        raise DriftlabError(f"n must be a whole number of samples ≥ 0, got {n!r}")
    return _driftlab.simulate(terms, int(n), float(rate_hz), int(seed))


_SIX = ["x up", "x down", "y up", "y down", "z up", "z down"]


def calibrate_six_position(windows: Sequence[Any], gravity_m_s2: float = 9.80665,
                           orientations: Optional[Sequence[Any]] = None,
                           method: str = "closed-form") -> CalibrationResult:
    """Accelerometer calibration from static windows.

    Args:
        windows: one array per position, samples × 3 (x, y, z specific force [m/s²]).
        gravity_m_s2: local gravity [m/s²].
        orientations: per window "x up", "x down", …, "z down" (the axis that points up or
            down; up = the accelerometer reads +g), or an up unit vector in the body frame.
            Default: the six positions in the order x up, x down, y up, y down, z up, z down.
        method: "closed-form" (per-axis bias and scale from the ± pairs: exactly the six
            axis-aligned positions) or "least-squares" (bias, scale and misalignment from
            ≥ 4 positions spanning every axis).

    Returns:
        :class:`CalibrationResult` (bias [m/s²], scale [-], misalignment [≈ rad]).
    """
    orientations = _SIX if orientations is None else list(orientations)
    rows = [as_window(w, i) for i, w in enumerate(windows)]
    d = _driftlab.calibrate_six_position(rows, orientations, float(gravity_m_s2), str(method))
    return CalibrationResult._from(d)


def calibrate_rate_table(windows: Sequence[Any], rates_rad_s: Sequence[float],
                         orientations: Sequence[Any], latitude_deg: Optional[float] = None,
                         method: str = "closed-form") -> CalibrationResult:
    """Gyroscope calibration from rate-table windows.

    Args:
        windows: one array per window, samples × 3 (x, y, z angular rate [rad/s]).
        rates_rad_s: the table rate of each window about the positive body axis on the
            spin axis [rad/s] (signed).
        orientations: per window the body axis on the vertical spin axis, "z up", "z down", …
        latitude_deg: when given, the vertical Earth rate ω_ie·sin(latitude) is added to the
            true input; otherwise it is left in the bias.
        method: "closed-form" (± rate pairs per axis) or "least-squares" (full K and b).

    Returns:
        :class:`CalibrationResult` (bias [rad/s], also in deg/h in ``extra["bias_deg_h"]``).
    """
    rows = [as_window(w, i) for i, w in enumerate(windows)]
    latitude = None if latitude_deg is None else math.radians(float(latitude_deg))
    d = _driftlab.calibrate_rate_table(rows, [float(r) for r in rates_rad_s], list(orientations),
                                       latitude, str(method))
    return CalibrationResult._from(d)
