"""Input normalisation shared by every function: array-likes → float64 rows."""

from __future__ import annotations

import numpy as np

from ._driftlab import DriftlabError

__all__ = ["as_rows", "as_window"]


def as_rows(x, name: str = "x"):
    """``x`` as a C-contiguous float64 array of shape (axes, samples) and whether it was 2-D.

    Accepted: any array-like of real numbers (integer or floating dtype) that is 1-D (one
    axis) or 2-D (samples × axes, one column per axis). Non-contiguous, Fortran-ordered and
    non-float64 arrays are accepted and copied once; a contiguous 1-D float64 array is used
    without a copy.

    Raises:
        TypeError: complex, boolean, string, object or other non-real dtypes.
        DriftlabError: any other shape (0-D, 3-D or more, no columns).
    """
    array = np.asarray(x)
    if array.dtype.kind not in "iuf":
        raise TypeError(
            f"{name} must hold real numbers (an integer or floating dtype), got dtype {array.dtype}"
        )
    if array.ndim == 1:
        rows = array[np.newaxis, :]
        two_d = False
    elif array.ndim == 2:
        if array.shape[1] == 0:
            raise DriftlabError(f"{name} has shape {array.shape}: no columns (axes)")
        rows = array.T
        two_d = True
    else:
        raise DriftlabError(
            f"{name} must be 1-D (one axis) or 2-D (samples × axes, one column per axis), "
            f"got shape {array.shape}"
        )
    if rows.shape[1] == 0:
        raise DriftlabError(f"{name} is empty: no samples")
    return np.ascontiguousarray(rows, dtype=np.float64), two_d


def as_window(w, index: int):
    """A calibration window (samples × 3: x, y, z) as a float64 array of shape (3, samples)."""
    rows, two_d = as_rows(w, name=f"windows[{index}]")
    if not two_d or rows.shape[0] != 3:
        raise DriftlabError(
            f"windows[{index}] must be 2-D with 3 columns (x, y, z samples), "
            f"got shape {np.shape(w)}"
        )
    return rows
