"""Tail threshold rules and the tail model."""

import numpy as np
import pytest
from scipy import stats

from superstat.inference import fit, pareto_conjugate, tail_data, threshold_scan
from superstat.inference._arviz import ess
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


def _bulk_then_pareto(rng, n, a, xmin, bulk):
    """Speeds: uniform bulk below xmin (fraction ``bulk``), Pareto(a) above."""
    k = int((1 - bulk) * n)
    tail = xmin * rng.uniform(size=k) ** (-1.0 / a)
    return np.concatenate([rng.uniform(0, xmin, n - k), tail])


def test_ks_rule_is_the_ks_argmin_and_conjugate_covers_sigma():
    """KS rule on data whose top 40% are Pareto(3) above 1 and the rest a uniform
    bulk (so the candidate tails, up to half the data, reach into the bulk): the
    chosen tail is the candidate whose fitted Pareto (Hill exponent) is closest in
    Kolmogorov-Smirnov distance, recomputed here with scipy.stats.kstest
    (independent of the package; exact up to round-off). The exact (conjugate)
    posterior of sigma on that tail covers the truth 2 within 4.4 sd
    (false-alarm rate 1e-5)."""
    rng = np.random.default_rng(2)
    a = 3.0  # sigma = 2
    x = _bulk_then_pareto(rng, 20_000, a, 1.0, bulk=0.6)
    td = tail_data(x, rule="ks")
    s = np.sort(np.abs(x))
    n = s.size
    dist = {}
    for k in np.unique(np.geomspace(50, n // 2, 30).astype(int)):
        xm, top = s[n - k - 1], s[n - k:]
        hill = k / np.sum(np.log(top / xm))
        dist[int(k)] = stats.kstest(top, stats.pareto(hill, scale=xm).cdf).statistic
    k_best = min(dist, key=dist.get)
    assert td.xmin == s[n - k_best - 1], (td.xmin, k_best, dist)
    assert dist[n // 2] > min(dist.values())  # the bulk is rejected: the argmin is inside
    sh, rt = pareto_conjugate(td.x, td.xmin)
    g = stats.gamma(sh, scale=1 / rt)
    sigma_mean, sigma_sd = 0.5 * (g.mean() + 1), 0.5 * g.std()
    assert abs(sigma_mean - 2.0) < 4.4 * sigma_sd


def test_nuts_tail_agrees_with_conjugate():
    """NUTS on the Pareto tail reproduces the exact Gamma posterior: mean within
    4.4 Monte Carlo standard errors (sd / sqrt(ESS); two-sided 1e-5), and sd
    within 4.4 of its own: the sample sd of ESS effective draws has relative
    variance (kappa - 1)/(4 ESS), kappa = 3 + 6/shape the Gamma posterior's
    kurtosis (delta method; ESS of the squared deviations). 2e-5 in all."""
    rng = np.random.default_rng(3)
    x = _pareto_with_bulk(rng, 4000, 3.0, 1.0)
    td = tail_data(x, q=0.3)
    r = fit(power_law_tail, td.x, model_kwargs={"xmin": td.xmin}, seed=4)
    assert r.ok, r.problems
    sh, rt = pareto_conjugate(td.x, td.xmin)
    g = stats.gamma(sh, scale=1 / rt)
    s = r.summary["sigma"]
    assert abs(s.mean - 0.5 * (g.mean() + 1)) < 4.4 * s.sd / np.sqrt(s.ess)
    kappa = 3 + 6 / sh
    d = r.draws("sigma")
    ess_sq = ess((d - d.mean()) ** 2)  # effective draws for the variance, not the mean
    assert abs(s.sd / (0.5 * g.std()) - 1) < 4.4 * np.sqrt((kappa - 1) / (4 * ess_sq)), (
        s, ess_sq)


def test_threshold_scan_shows_bias_on_eq2():
    """On Eq. (2) data (Student-t n=3), sigma from the tail rises towards 2 as the
    threshold rises: the documented finite-threshold bias."""
    rng = np.random.default_rng(5)
    v = rng.standard_t(3, 200_000) / np.sqrt(3)
    scan = threshold_scan(v, fractions=(0.2, 0.01))
    assert scan[0]["sigma_mean"] < scan[1]["sigma_mean"]
    assert scan[0]["sigma_hi"] < 2.0
