"""GMWM recovery of simulated parameters, WIC on a clear case, simulate, ACF and Allan
readings on simulated series with known parameters."""

from __future__ import annotations

import math

import numpy as np
import pytest

import driftlab

RATE = 100.0
# A gyro-like truth in physical SI units (u = rad/s).
TRUTH = {"N": 2e-4, "beta": 1.0, "sigma": 5e-4, "K": 3e-6}
TRUTH_MODEL = "WN(N=2e-4)+GM(beta=1.0, sigma=5e-4)+RW(K=3e-6)"


def test_gmwm_intervals_cover_the_simulated_parameters():
    """GM+WN+RW at 100 Hz, 2^18 samples, 30 seeds: each parameter's 95 % interval covers the
    truth in ≥ 24 of 30 fits (at 95 % coverage, P(fewer than 24) < 1e-3)."""
    seeds = range(30)
    covered = {"N": 0, "β": 0, "σ_GM": 0, "K": 0}
    truth = {"N": TRUTH["N"], "β": TRUTH["beta"], "σ_GM": TRUTH["sigma"], "K": TRUTH["K"]}
    estimates = {s: [] for s in covered}
    for seed in seeds:
        x = driftlab.simulate(TRUTH_MODEL, 1 << 18, RATE, seed=seed)
        fit = driftlab.gmwm(x, "GM+WN+RW", rate_hz=RATE, unit="rad/s")
        assert fit.converged
        for symbol in covered:
            i = fit.symbol.index(symbol)
            covered[symbol] += fit.ci_low[i] <= truth[symbol] <= fit.ci_high[i]
            estimates[symbol].append(fit.value[i])
    print("coverage of 95 % intervals over 30 seeds:", covered)
    assert all(c >= 24 for c in covered.values()), covered
    # The estimates centre on the truth: mean within 4 standard errors of the mean.
    for symbol, values in estimates.items():
        values = np.asarray(values)
        se = values.std(ddof=1) / math.sqrt(len(values))
        assert abs(values.mean() - truth[symbol]) <= 4 * se + 1e-12, (symbol, values.mean())


def test_gmwm_units_and_table():
    x = driftlab.simulate(TRUTH_MODEL, 1 << 16, RATE, seed=7)
    fit = driftlab.gmwm(x, "GM+WN+RW", rate_hz=RATE, unit="rad/s")
    units = dict(zip(fit.symbol, fit.unit))
    assert units == {"β": "1/s", "τ_c": "s", "σ_GM": "rad/s", "N": "rad/√s", "K": "rad/s/√s"}
    i = fit.symbol.index("τ_c")
    assert abs(fit.value[i] * fit.value[fit.symbol.index("β")] - 1) < 1e-12
    # The fit from the WV object is the fit from the data.
    wv = driftlab.wavelet_variance(x, RATE)
    again = driftlab.gmwm(wv, "GM+WN+RW", unit="rad/s")
    np.testing.assert_array_equal(fit.value, again.value)
    assert fit.implied_total.shape == wv.variance.shape
    np.testing.assert_allclose(fit.implied_scales_s, wv.scales_s)


def test_wic_picks_the_true_model_on_a_clear_case():
    """GM+WN (τ_c = 2 s) among five nested candidates, 10 seeds: the WIC selects GM+WN on at
    least 7 (as the Rust test of the selection asserts for its case; 8 of 10 here, Wilson
    95 % interval 49–94 %), and never a model without the GM or without the WN (the
    misses are the supersets 2GM+WN or GM+WN+RW, whose optimism did not outweigh a chance
    decrease of the objective)."""
    candidates = ["WN", "GM", "GM+WN", "2GM+WN", "GM+WN+RW"]
    picked = []
    for seed in range(10):
        x = driftlab.simulate("WN(N=1e-3)+GM(beta=0.5, sigma=2e-3)", 1 << 18, RATE, seed=seed)
        ranking = driftlab.select(x, candidates, rate_hz=RATE)
        assert ranking.model == candidates
        picked.append(ranking.selected_model)
    print("selected:", picked)
    assert picked.count("GM+WN") >= 7, picked
    assert not {"WN", "GM"} & set(picked), picked


def test_select_paper_44_on_a_wv_and_its_table():
    x = driftlab.simulate("WN(N=1e-3)+RW(K=1e-5)", 1 << 16, RATE, seed=3)
    r = driftlab.select(driftlab.wavelet_variance(x, RATE), "paper-44", covariance="intervals")
    assert len(r.model) == 44 and r.index[21] == 22 and r.model[21] == "3GM+WN+RW"
    assert sorted(r.rank) == list(range(1, 45))
    best = int(np.argmin(r.wic))
    assert r.rank[best] == 1 and r.selected_model == r.model[best]
    np.testing.assert_allclose(r.wic, r.objective + r.optimism)
    assert r.selected_fit.model == r.selected_model


def test_simulate_is_seeded_and_matches_its_implied_wv():
    a = driftlab.simulate("WN(N=1e-3)", 1 << 14, RATE, seed=11)
    b = driftlab.simulate([("WN", [1e-3])], 1 << 14, RATE, seed=11)
    c = driftlab.simulate("WN(N=1e-3)", 1 << 14, RATE, seed=12)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    # WN of density N at rate f has per-sample variance N²·f.
    assert abs(a.var() / (1e-6 * RATE) - 1) < 4 * math.sqrt(2 / len(a))
    gm = driftlab.simulate("GM(tau_c=2.0, sigma=1.0)", 10, RATE, seed=1)
    assert gm.shape == (10,)


def test_simulate_from_a_fit_reproduces_its_parameters():
    x = driftlab.simulate(TRUTH_MODEL, 1 << 18, RATE, seed=5)
    fit = driftlab.gmwm(x, "GM+WN+RW", rate_hz=RATE)
    y = driftlab.simulate(fit, 1 << 18, RATE, seed=6)
    refit = driftlab.gmwm(y, "GM+WN+RW", rate_hz=RATE)
    for s in ("N", "β", "σ_GM"):
        i, j = fit.symbol.index(s), refit.symbol.index(s)
        # Within 4 of the two fits' combined standard errors.
        assert abs(fit.value[i] - refit.value[j]) <= 4 * math.hypot(fit.se[i], refit.se[j]), s


def test_acf_recovers_a_gauss_markov_process():
    """GM with τ_c = 0.5 s, σ = 1: the fitted β is within 4 SE of 2 1/s."""
    x = driftlab.simulate("GM(beta=2.0, sigma=1.0)", 200_000, RATE, seed=2)
    acf = driftlab.acf_gauss_markov(x, RATE)
    assert acf.status == "fitted", acf.reason
    e = acf.estimate
    assert abs(e.beta_per_s - 2.0) <= 4 * e.beta_se_per_s, e
    assert abs(e.correlation_time_s * e.beta_per_s - 1) < 1e-12
    assert acf.autocorrelation[0] == 1.0 and acf.lags_s[1] == pytest.approx(0.01)
    white = driftlab.acf_gauss_markov(np.random.default_rng(1).standard_normal(50_000), RATE)
    assert white.status == "no_correlation" and white.reason


def test_allan_reads_the_white_noise_and_random_walk_terms():
    """WN + RW crossing at τ ≈ 17 s: N read on the −½ line and K on the +½ line within 15 %
    (one 2^20 series; at the longest τ the ADEV has few degrees of freedom)."""
    x = driftlab.simulate("WN(N=1e-3)+RW(K=1e-4)", 1 << 20, RATE, seed=4)
    av = driftlab.allan(x, RATE)
    assert av.terms["N"] is not None and av.terms["K"] is not None, av.terms
    assert abs(av.terms["N"].value / 1e-3 - 1) < 0.15
    assert abs(av.terms["K"].value / 1e-4 - 1) < 0.15
    assert np.all(av.adev_low < av.adev) and np.all(av.adev < av.adev_high)
    np.testing.assert_allclose(av.adev ** 2, av.avar)
    listed = driftlab.allan(x, RATE, taus=[0.1, 1.0, 10.0])
    np.testing.assert_allclose(listed.taus_s, [0.1, 1.0, 10.0])
