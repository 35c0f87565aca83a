"""Bad input: the documented exception, never a crash; accepted layouts give the same numbers."""

from __future__ import annotations

import re

import numpy as np
import pytest

import driftlab
from driftlab import DriftlabError

RATE = 100.0
ARRAY_FUNCTIONS = [
    lambda x: driftlab.allan(x, RATE),
    lambda x: driftlab.wavelet_variance(x, RATE),
    lambda x: driftlab.wavelet_variance(x, RATE, robust=True),
    lambda x: driftlab.contamination_test(x, RATE),
    lambda x: driftlab.acf_gauss_markov(x, RATE),
    lambda x: driftlab.gmwm(x, "WN", rate_hz=RATE),
    lambda x: driftlab.select(x, ["WN", "RW", "WN+RW"], rate_hz=RATE),
]
IDS = ["allan", "wv", "robust wv", "contamination", "acf", "gmwm", "select"]


@pytest.fixture
def x():
    return np.random.default_rng(3).standard_normal(4096)


def test_driftlab_error_is_a_value_error():
    assert issubclass(DriftlabError, ValueError)


@pytest.mark.parametrize("f", ARRAY_FUNCTIONS, ids=IDS)
def test_nan_is_located(f, x):
    x[41] = np.nan
    with pytest.raises(DriftlabError, match=r"^x\[41\]: value NaN is not finite"):
        f(x)
    two = np.column_stack([np.ones_like(x), x])
    with pytest.raises(DriftlabError, match=r"x\[41, 1\] \(column 1\): value NaN is not finite"):
        f(two)
    x[41] = np.inf
    with pytest.raises(DriftlabError, match=r"value inf is not finite"):
        f(x)


@pytest.mark.parametrize("f", ARRAY_FUNCTIONS, ids=IDS)
def test_too_short(f):
    with pytest.raises(DriftlabError):
        f(np.array([1.0]))
    with pytest.raises(DriftlabError, match="empty"):
        f(np.array([]))


def test_too_short_messages():
    with pytest.raises(DriftlabError, match="at least 4 samples, got 3"):
        driftlab.allan(np.ones(3), RATE)
    with pytest.raises(DriftlabError, match="20 wavelet levels asked for, but 4096 samples allow at most 12"):
        driftlab.wavelet_variance(np.ones(4096), RATE, levels=20)
    with pytest.raises(DriftlabError, match="needs at least 2 samples for one level, got 1"):
        driftlab.wavelet_variance(np.ones(1), RATE)
    with pytest.raises(DriftlabError, match="has 7 parameters but the wavelet variance has only 5"):
        driftlab.gmwm(np.random.default_rng(1).standard_normal(32), "3GM+WN", rate_hz=RATE)


@pytest.mark.parametrize("f", ARRAY_FUNCTIONS, ids=IDS)
@pytest.mark.parametrize("bad", [np.array(["a", "b"]), np.zeros(8, dtype=complex),
                                 np.zeros(8, dtype=bool), np.array([object()] * 8)],
                         ids=["str", "complex", "bool", "object"])
def test_wrong_dtype_is_a_type_error(f, bad):
    with pytest.raises(TypeError, match="must hold real numbers"):
        f(bad)


@pytest.mark.parametrize("f", ARRAY_FUNCTIONS, ids=IDS)
@pytest.mark.parametrize("shape", [(), (4, 4, 4), (100, 0)])
def test_wrong_shape(f, shape):
    with pytest.raises(DriftlabError, match="shape|no columns|empty"):
        f(np.zeros(shape))


def test_non_contiguous_and_other_layouts_give_the_contiguous_numbers(x):
    strided = np.repeat(x, 2)[::2]
    assert not strided.flags.c_contiguous
    ref = driftlab.wavelet_variance(x, RATE)
    np.testing.assert_array_equal(driftlab.wavelet_variance(strided, RATE).variance, ref.variance)
    np.testing.assert_array_equal(
        driftlab.wavelet_variance(x.astype(np.float32), RATE).variance,
        driftlab.wavelet_variance(x.astype(np.float32).astype(np.float64), RATE).variance,
    )
    two = np.column_stack([x, 2 * x])
    for layout in (two, np.asfortranarray(two), two[::1, ::1].copy(order="C")):
        out = driftlab.wavelet_variance(layout, RATE)
        np.testing.assert_array_equal(out[0].variance, ref.variance)
        np.testing.assert_allclose(out[1].variance, 4 * ref.variance, rtol=1e-15)
    np.testing.assert_array_equal(driftlab.wavelet_variance(list(x), RATE).variance, ref.variance)
    ints = np.arange(1000) % 17
    assert driftlab.allan(ints, RATE).adev.dtype == np.float64


def test_bad_parameters_are_named(x):
    with pytest.raises(DriftlabError, match="rate_hz must be a finite sampling rate > 0 Hz, got 0"):
        driftlab.allan(x, 0.0)
    with pytest.raises(DriftlabError, match="efficiency must lie in"):
        driftlab.wavelet_variance(x, RATE, robust=True, efficiency=1.5)
    with pytest.raises(DriftlabError, match="alpha must lie in"):
        driftlab.allan(x, RATE, alpha=2.0)
    with pytest.raises(DriftlabError, match=re.escape("unknown process `XY` at byte 4 of `3GM+XY`")):
        driftlab.gmwm(x, "3GM+XY", rate_hz=RATE)
    with pytest.raises(DriftlabError, match="unknown model set `paper-45`"):
        driftlab.select(x, "paper-45", rate_hz=RATE)
    with pytest.raises(DriftlabError, match="rate_hz"):
        driftlab.gmwm(x, "WN")
    with pytest.raises(DriftlabError, match="GM at byte 11 of .* takes beta, sigma"):
        driftlab.simulate("WN(N=1e-3)+GM(beta=1)", 10, RATE)
    with pytest.raises(DriftlabError, match="unknown process 'XX'"):
        driftlab.simulate("XX(a=1)", 10, RATE)
    with pytest.raises(DriftlabError, match='taus must be "octave"'):
        driftlab.allan(x, RATE, taus="weekly")
