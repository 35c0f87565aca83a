"""A drop-in for allantools' ``adev`` and ``oadev``, computed by driftlab's Rust core.

Switch with one line::

    import driftlab.allantools as allantools   # instead of: import allantools

``adev(data, rate=1.0, data_type="phase", taus=None)`` and ``oadev(...)`` take allantools'
arguments and return its tuple ``(taus, devs, errors, ns)`` of float64 arrays: the
averaging times [s], the (overlapping) Allan deviations, allantools' error estimate
dev/√n and the number of second differences n. Results equal allantools' to ~1e-13
relative (the tests require 1e-12) for every ``taus`` mode ("octave" — the default —,
"decade", "all", "log10", a list or array of τ [s]) and both ``data_type``s: phase [s] or
fractional frequency (converted to phase as allantools does: leading and trailing NaNs
dropped, mean removed, cumulative sum / rate, a 0 prepended).

Differences from allantools:

- a NaN or infinity inside the data raises :class:`driftlab.DriftlabError` (a ValueError)
  naming the sample, where allantools returns NaN deviations;
- when no τ is left, DriftlabError is raised (allantools prints a warning and raises
  UserWarning);
- only ``adev`` and ``oadev`` exist; any other name raises AttributeError saying so.
"""

from __future__ import annotations

from typing import Optional, Sequence, Tuple, Union

import numpy as np

from . import _driftlab
from ._driftlab import DriftlabError

__all__ = ["adev", "oadev"]

Taus = Union[None, str, float, Sequence[float], np.ndarray]


def _grid(taus: Taus) -> Tuple[str, Optional[list]]:
    if taus is None:
        return "octave", None
    if isinstance(taus, str):
        return taus, None
    values = np.atleast_1d(np.asarray(taus, dtype=np.float64)).ravel()
    if values.size == 0:
        return "octave", None
    return "", values.tolist()


def _deviation(data, rate, data_type, taus, overlapping):
    array = np.asarray(data)
    if array.dtype.kind not in "iuf":
        raise TypeError(f"data must hold real numbers, got dtype {array.dtype}")
    if array.ndim != 1:
        raise DriftlabError(f"data must be 1-D, got shape {array.shape}")
    grid, values = _grid(taus)
    return _driftlab.allan_deviation(
        np.ascontiguousarray(array, dtype=np.float64),
        float(rate),
        str(data_type),
        grid,
        values,
        overlapping,
    )


def oadev(data, rate: float = 1.0, data_type: str = "phase", taus: Taus = None):
    """Overlapping Allan deviation, as ``allantools.oadev`` (NIST SP 1065 eq. 11).

    Args:
        data: phase [s] or fractional frequency [-] samples, 1-D.
        rate: sampling rate [Hz].
        data_type: "phase" or "freq".
        taus: "octave" (default), "decade", "all", "log10", or averaging times [s].

    Returns:
        (taus [s], oadev, errors = oadev/√n, ns), float64 arrays.
    """
    return _deviation(data, rate, data_type, taus, True)


def adev(data, rate: float = 1.0, data_type: str = "phase", taus: Taus = None):
    """Non-overlapping Allan deviation, as ``allantools.adev`` (NIST SP 1065 eq. 7).

    Arguments and return value as :func:`oadev`.
    """
    return _deviation(data, rate, data_type, taus, False)


def __getattr__(name: str):
    raise AttributeError(
        f"driftlab.allantools has no {name!r}: it provides adev and oadev, the deviations "
        f"driftlab computes; use allantools.{name} for the others"
    )
