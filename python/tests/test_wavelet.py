"""Wavelet variance against the published wv table (as the Rust tests), the contamination
test on the contaminated and the clean real logs, and 2-D input."""

from __future__ import annotations

import csv

import numpy as np

import driftlab

from conftest import shared_data, static_log

AXES = [
    ("Gyro.X", "gyro_x_deg_per_s"),
    ("Gyro.Y", "gyro_y_deg_per_s"),
    ("Gyro.Z", "gyro_z_deg_per_s"),
    ("Accel.X", "accel_x_g"),
    ("Accel.Y", "accel_y_g"),
    ("Accel.Z", "accel_z_g"),
]


def test_reproduces_the_published_adis_wv_table():
    """wv::adis_wv (classical WV of ADIS16405 imu1, six axes, J = 18, deg/s and g) to 1e-9."""
    log = static_log("static/adis16405/imu1.csv.gz")
    with open(shared_data("published-tables/adis_wv.csv"), newline="") as f:
        table = list(csv.DictReader(f))
    x = log[[c for _, c in AXES]].to_numpy()
    assert x.shape == (1_000_000, 6)
    results = driftlab.wavelet_variance(x, rate_hz=100.0, levels="wv-tables")
    assert len(results) == 6
    worst = 0.0
    for (axis, _), wv in zip(AXES, results):
        rows = [r for r in table if r["axis"] == axis]
        assert len(rows) == len(wv.levels) == 18
        for r in rows:
            i = int(r["level_j"]) - 1
            assert float(r["scale_samples"]) == wv.scales[i]
            assert abs(float(r["scale_s"]) - wv.scales_s[i]) <= 1e-12 * wv.scales_s[i]
            for ours, name in ((wv.variance, "variance"), (wv.ci_low, "ci_low"),
                               (wv.ci_high, "ci_high")):
                theirs = float(r[name])
                rel = abs(ours[i] - theirs) / abs(theirs)
                worst = max(worst, rel)
                assert rel <= 1e-9, f"{axis} level {i + 1} {name}: {ours[i]} vs {theirs}"
    print(f"adis_wv: worst relative error {worst:.2e}")


def test_contamination_flags_the_mtig_log_and_not_the_adis_gyros():
    mtig = static_log("static/mtig-contaminated/gyro_x.csv.gz").iloc[:, -1].to_numpy()
    verdict = driftlab.contamination_test(mtig, rate_hz=100.0)
    assert verdict.contaminated and 1 in verdict.contaminated_levels
    # With the packages' tuning: the values derived in the notes (cont.imu1, J = 18), level 1
    # classical 1.573985438e-5 and robust 9.578376576e-6 rad²/s² (ratio 0.6085).
    simts = driftlab.contamination_test(mtig, rate_hz=100.0, compat="simts")
    assert len(simts.levels) == 18
    assert simts.contaminated_levels == [1, 2, 3, 4, 5, 6]
    assert abs(simts.classical[0] / 1.573985438e-5 - 1) <= 5e-10
    assert abs(simts.robust[0] / 9.578376576e-6 - 1) <= 5e-10
    assert abs(simts.ratio[0] - 0.6085) <= 6e-4 * 0.6085
    log = static_log("static/adis16405/imu1.csv.gz")
    gyros = log[["gyro_x_deg_per_s", "gyro_y_deg_per_s", "gyro_z_deg_per_s"]].to_numpy()
    for v in driftlab.contamination_test(np.radians(gyros), rate_hz=100.0):
        assert not v.contaminated, v.contaminated_levels


def test_a_single_50_sigma_spike_is_contamination_as_in_the_cli(rng):
    """One sample moved by 50σ in an hour of white noise at 100 Hz: the interval rule alone
    cannot see it (no level flagged), the spike scan finds it at its sample and time, with a
    residual near 50/√1.5 = 40.8σ against the Bonferroni bound 5.94σ."""
    x = rng.standard_normal(360_000)
    x[123_456] += 50.0
    v = driftlab.contamination_test(x, rate_hz=100.0)
    assert v.contaminated and v.contaminated_levels == []
    assert abs(v.spike_threshold - 5.94) < 0.01
    assert v.spikes >= 3  # the sample and its two neighbours (at half the size)
    assert v.largest_spike_samples[0] == 123_456
    assert abs(v.largest_spike_times_s[0] - 1234.56) < 1e-9
    assert abs(v.largest_spike_z[0] - 50.0 / np.sqrt(1.5)) < 4.0


def test_white_noise_wv_matches_the_implied_value_within_its_interval(rng):
    """WN of variance σ² has ν²(τ_j) = σ²/2^j: inside the 95 % intervals at most levels."""
    sigma2, n = 4.0, 1 << 16
    x = rng.standard_normal(n) * np.sqrt(sigma2)
    wv = driftlab.wavelet_variance(x, rate_hz=50.0)
    truth = sigma2 / wv.scales
    inside = (wv.ci_low <= truth) & (truth <= wv.ci_high)
    assert inside.sum() >= len(truth) - 2, inside
    np.testing.assert_allclose(wv.scales_s, 2.0 ** np.arange(1, 17) / 50.0)


def test_two_d_input_is_the_columns_computed_one_by_one(rng):
    x = rng.standard_normal((4096, 3)) * [1.0, 2.0, 3.0]
    together = driftlab.wavelet_variance(x, 100.0, robust=True)
    for j, wv in enumerate(together):
        alone = driftlab.wavelet_variance(x[:, j].copy(), 100.0, robust=True)
        np.testing.assert_array_equal(wv.variance, alone.variance)
        np.testing.assert_array_equal(wv.ci_high, alone.ci_high)
    assert together[0].kind == "robust" and abs(together[0].tuning_constant - 4.40028) < 1e-5
