"""Result objects: pandas tables, 2-D = columns one by one, calibration on simulated windows."""

from __future__ import annotations

import numpy as np
import pytest

import driftlab

from conftest import tool

RATE = 100.0


def test_to_pandas_tables(rng):
    tool("pandas")
    x = rng.standard_normal(1 << 14)
    av = driftlab.allan(x, RATE)
    frame = av.to_pandas()
    assert list(frame.columns[:3]) == ["tau_s", "avar", "adev"] and len(frame) == len(av.taus_s)
    wv = driftlab.wavelet_variance(x, RATE)
    assert wv.to_pandas()["variance"].to_numpy().tolist() == wv.variance.tolist()
    assert len(driftlab.contamination_test(x, RATE).to_pandas()) == len(wv.levels)
    assert "autocorrelation" in driftlab.acf_gauss_markov(x, RATE).to_pandas()
    fit = driftlab.gmwm(x, "WN", rate_hz=RATE)
    assert fit.to_pandas()["symbol"].tolist() == ["N"]
    ranking = driftlab.select(wv, ["WN", "RW", "WN+RW"])
    assert ranking.to_pandas()["rank"].tolist() == [1, 2, 3]


def test_two_d_allan_and_gmwm_equal_the_columns(rng):
    x = np.column_stack([rng.standard_normal(1 << 14), 3 * rng.standard_normal(1 << 14)])
    together = driftlab.allan(x, RATE)
    assert isinstance(together, list) and len(together) == 2
    for j in range(2):
        np.testing.assert_array_equal(together[j].adev, driftlab.allan(x[:, j], RATE).adev)
    fits = driftlab.gmwm(x, "WN", rate_hz=RATE)
    alone = driftlab.gmwm(np.ascontiguousarray(x[:, 1]), "WN", rate_hz=RATE)
    np.testing.assert_array_equal(fits[1].value, alone.value)


def _window(truth, scale, bias, noise, rng, n=2000):
    """Samples × 3 of a triad reading (1 + s)·truth + b + noise."""
    return (1 + scale) * truth + bias + noise * rng.standard_normal((n, 3))


def test_six_position_recovers_bias_and_scale(rng):
    g = 9.80665
    bias = np.array([0.02, -0.05, 0.1])
    scale = np.array([1e-3, -2e-3, 5e-4])
    ups = [np.eye(3)[i] * s for i in range(3) for s in (1, -1)]
    windows = [_window(g * u, scale, bias, 0.01, rng) for u in ups]
    cal = driftlab.calibrate_six_position(windows)
    assert np.all(np.abs(cal.bias - bias) <= 4 * cal.bias_se), (cal.bias, cal.bias_se)
    assert np.all(np.abs(cal.scale - scale) <= 4 * cal.scale_se), (cal.scale, cal.scale_se)
    assert cal.misalignment is None and cal.extra["gravity_m_s2"] == g
    np.testing.assert_allclose(cal.extra["bias_mg"], cal.bias / g * 1000, rtol=1e-3)
    lsq = driftlab.calibrate_six_position(windows, method="least-squares")
    assert lsq.misalignment.shape == (3, 3)
    with pytest.raises(driftlab.DriftlabError, match="window"):
        driftlab.calibrate_six_position(windows[:5], orientations=["x up"] * 5)
    with pytest.raises(driftlab.DriftlabError, match=r"windows\[0\] must be 2-D with 3 columns"):
        driftlab.calibrate_six_position([np.ones(10)] * 6)


def test_rate_table_recovers_bias_and_scale(rng):
    bias = np.array([1e-4, -2e-4, 3e-4])
    scale = np.array([2e-3, -1e-3, 4e-3])
    rate = np.radians(90.0)
    windows, rates, orientations = [], [], []
    for axis in range(3):
        for sign in (1.0, -1.0):
            truth = np.zeros(3)
            truth[axis] = sign * rate
            windows.append(_window(truth, scale, bias, 1e-3, rng))
            rates.append(sign * rate)
            orientations.append(f"{'xyz'[axis]} up")
    cal = driftlab.calibrate_rate_table(windows, rates, orientations)
    assert np.all(np.abs(cal.bias - bias) <= 4 * cal.bias_se), (cal.bias, cal.bias_se)
    assert np.all(np.abs(cal.scale - scale) <= 4 * cal.scale_se), (cal.scale, cal.scale_se)
    np.testing.assert_allclose(cal.extra["bias_deg_h"], np.degrees(cal.bias) * 3600)
