"""driftlab.allantools against allantools itself: every taus mode, phase and frequency data,
random and real data, to 1e-12 relative."""

from __future__ import annotations

import numpy as np
import pytest

import driftlab
import driftlab.allantools as dat

from conftest import static_log, tool

REL = 1e-12
FUNCTIONS = ["adev", "oadev"]
MODES = [None, "octave", "decade", "all", "log10", [], [0.1, 0.25, 1.0, 3.3, 10.0, 1e9],
         np.array([0.5, 0.02, 7.5, 0.5]), 2.0]


def assert_same(ours, theirs, what):
    names = ("taus", "devs", "errors", "ns")
    assert len(ours) == 4
    for name, a, b in zip(names, ours, theirs):
        a, b = np.asarray(a), np.asarray(b)
        assert a.dtype == np.float64, f"{what}: {name} dtype {a.dtype}"
        assert a.shape == b.shape, f"{what}: {name} shape {a.shape} vs {b.shape}"
        if name == "ns":
            np.testing.assert_array_equal(a, b, err_msg=f"{what}: ns")
        else:
            rel = np.max(np.abs(a - b) / np.abs(b)) if a.size else 0.0
            assert rel <= REL, f"{what}: {name} differs by {rel:.3e} relative"


@pytest.mark.parametrize("function", FUNCTIONS)
@pytest.mark.parametrize("data_type", ["phase", "freq"])
@pytest.mark.parametrize("taus", MODES, ids=repr)
def test_random_data_matches_allantools(function, data_type, taus, rng):
    allantools = tool("allantools")
    # "all" is O(N²) in allantools: a shorter series for it.
    n = 3000 if isinstance(taus, str) and taus == "all" else 50_000
    rate = 10.0
    if data_type == "phase":
        # A random-walk phase (white frequency noise) plus white phase noise [s].
        x = np.cumsum(rng.standard_normal(n)) * 1e-9 + rng.standard_normal(n) * 1e-10
    else:
        # Fractional frequency with a large mean (the phase conversion removes it).
        x = 1e-3 + rng.standard_normal(n) * 1e-8
    theirs = getattr(allantools, function)(x, rate=rate, data_type=data_type, taus=taus)
    ours = getattr(dat, function)(x, rate=rate, data_type=data_type, taus=taus)
    assert_same(ours, theirs, f"{function} {data_type} taus={taus!r}")


@pytest.mark.parametrize("function", FUNCTIONS)
@pytest.mark.parametrize("taus", [None, "decade", "log10"], ids=repr)
def test_real_gyro_and_accel_logs_match_allantools(function, taus):
    allantools = tool("allantools")
    log = static_log("static/adis16405/imu1.csv.gz")
    for column in ("gyro_x_deg_per_s", "accel_z_g"):
        rate_data = np.radians(log[column].to_numpy()) if "gyro" in column else (
            log[column].to_numpy() * 9.80665
        )
        theirs = getattr(allantools, function)(rate_data, rate=100.0, data_type="freq", taus=taus)
        ours = getattr(dat, function)(rate_data, rate=100.0, data_type="freq", taus=taus)
        assert_same(ours, theirs, f"{function} {column} taus={taus!r}")


def test_contaminated_real_log_matches_allantools():
    allantools = tool("allantools")
    log = static_log("static/mtig-contaminated/gyro_x.csv.gz")
    x = log.iloc[:, -1].to_numpy()
    for function in FUNCTIONS:
        theirs = getattr(allantools, function)(x, rate=100.0, data_type="freq")
        ours = getattr(dat, function)(x, rate=100.0, data_type="freq")
        assert_same(ours, theirs, f"{function} mtig")


def test_leading_and_trailing_nans_of_frequency_data_are_dropped_as_allantools_does(rng):
    allantools = tool("allantools")
    y = rng.standard_normal(5000)
    y[:3] = np.nan
    y[-2:] = np.nan
    for function in FUNCTIONS:
        assert_same(getattr(dat, function)(y, data_type="freq"),
                    getattr(allantools, function)(y, data_type="freq"), function)


def test_python_lists_and_integers_are_accepted():
    allantools = tool("allantools")
    phase = [int(v) for v in np.cumsum(np.arange(200) % 7 - 3)]
    assert_same(dat.oadev(phase, rate=2), allantools.oadev(phase, rate=2), "int list")


def test_one_import_line_switches():
    # The module has allantools' names for what it computes, and says what it lacks.
    assert callable(dat.adev) and callable(dat.oadev)
    with pytest.raises(AttributeError, match="provides adev and oadev"):
        dat.mdev  # noqa: B018


def test_documented_differences_raise():
    x = np.ones(100)
    x[50] = np.nan
    with pytest.raises(driftlab.DriftlabError, match="sample 50 is not finite"):
        dat.oadev(x, data_type="freq")
    with pytest.raises(driftlab.DriftlabError, match="unknown data_type: velocity"):
        dat.oadev(np.ones(100), data_type="velocity")
    with pytest.raises(driftlab.DriftlabError, match="taus must be"):
        dat.adev(np.ones(100), taus="weekly")
    with pytest.raises(driftlab.DriftlabError):
        dat.oadev(np.arange(10.0), taus=[100.0])  # no τ left
    with pytest.raises(driftlab.DriftlabError, match="1-D"):
        dat.oadev(np.ones((10, 2)))
    with pytest.raises(driftlab.DriftlabError, match="rate"):
        dat.oadev(np.ones(100), rate=0.0)
