"""Tail threshold rules and the tail model."""

import numpy as np
import pytest
from scipy import stats

from superstat.inference import fit, pareto_conjugate, tail_data, threshold_scan
from superstat.models import power_law_tail


def _pareto_with_bulk(rng, n, a, xmin):
    """Speeds: uniform bulk below xmin (30%), Pareto(a) above (70%)."""
    k = int(0.7 * n)
    tail = xmin * rng.uniform(size=k) ** (-1.0 / a)
    bulk = rng.uniform(0, xmin, n - k)
    return np.concatenate([bulk, tail])


def test_fraction_rule_counts():
    v = np.random.default_rng(0).standard_t(3, 10_000)
    td = tail_data(v, q=0.05)
    assert td.x.size == pytest.approx(500, abs=1)
    assert np.all(td.x > td.xmin)


def test_ks_rule_finds_threshold_and_conjugate_covers_sigma():
    """KS rule on Pareto-above-xmin data picks xmin at or above the true 1.0 (within
    20%); the exact (conjugate) posterior of sigma covers the truth within 4.4 sd
    (false-alarm rate 1e-5)."""
    rng = np.random.default_rng(2)
    a = 3.0  # sigma = 2
    x = _pareto_with_bulk(rng, 20_000, a, 1.0)
    td = tail_data(x, rule="ks")
    assert 0.99 <= td.xmin < 1.2
    sh, rt = pareto_conjugate(td.x, td.xmin)
    g = stats.gamma(sh, scale=1 / rt)
    sigma_mean, sigma_sd = 0.5 * (g.mean() + 1), 0.5 * g.std()
    assert abs(sigma_mean - 2.0) < 4.4 * sigma_sd


def test_nuts_tail_agrees_with_conjugate():
    """NUTS on the Pareto tail reproduces the exact Gamma posterior: mean within
    4.4 Monte Carlo standard errors (sd / sqrt(ESS)), sd within 15%."""
    rng = np.random.default_rng(3)
    x = _pareto_with_bulk(rng, 4000, 3.0, 1.0)
    td = tail_data(x, q=0.3)
    r = fit(power_law_tail, td.x, model_kwargs={"xmin": td.xmin}, seed=4)
    assert r.ok, r.problems
    sh, rt = pareto_conjugate(td.x, td.xmin)
    g = stats.gamma(sh, scale=1 / rt)
    s = r.summary["sigma"]
    assert abs(s.mean - 0.5 * (g.mean() + 1)) < 4.4 * s.sd / np.sqrt(s.ess)
    assert s.sd == pytest.approx(0.5 * g.std(), rel=0.15)


def test_threshold_scan_shows_bias_on_eq2():
    """On Eq. (2) data (Student-t n=3), sigma from the tail rises towards 2 as the
    threshold rises: the documented finite-threshold bias."""
    rng = np.random.default_rng(5)
    v = rng.standard_t(3, 200_000) / np.sqrt(3)
    scan = threshold_scan(v, fractions=(0.2, 0.01))
    assert scan[0]["sigma_mean"] < scan[1]["sigma_mean"]
    assert scan[0]["sigma_hi"] < 2.0
