"""The grid route of analyze_series against NUTS on the same models (slow tier).

One chi-square(3) series (20000 samples, beta held 200 samples on average,
T = 20 given: 1000 windows, composite weight well below 1). Both routes fit
the same model functions (superstat.models.window_sums) with the same
options, at the estimated composite weight (``weight_noise=False``: NUTS samples
at one weight; the grid's integration over the weight's noise is tested in
test_series_weight_noise.py); the grid's draws are i.i.d. (2000), NUTS's are correlated (ESS from
its own estimate). False-alarm rates are stated per check.
"""

import math

import numpy as np
import pytest

from superstat.inference import analyze_series, chi2_beta_series

# The module fixture's grid and NUTS analyses are shared: one xdist worker
# runs the module (--dist loadgroup in pyproject.toml).
pytestmark = pytest.mark.xdist_group("series_grid_vs_nuts")

Z = 4.5  # two-sided normal tail 6.8e-6 per check


@pytest.fixture(scope="module")
def both():
    u, _ = chi2_beta_series(np.random.default_rng(31), n=3.0, beta0=2.0, n_windows=100,
                            window=200)
    classes = ("chi2", "lognormal")
    g = analyze_series(u, T=20, seed=1, classes=classes, num_samples=1000, weight_noise=False)
    n = analyze_series(u, T=20, seed=1, classes=classes, method="nuts", num_samples=2000,
                       num_warmup=800, on_fail="ignore")
    return g, n


@pytest.mark.slow
@pytest.mark.parametrize("cls, site", [("chi2", "n"), ("chi2", "beta0"), ("lognormal", "s")])
def test_posterior_mean_sd_and_hdi_agree(both, cls, site):
    """Mean: |grid - NUTS| < 4.5 sqrt(sd^2/ESS_nuts + sd^2/ESS_grid) (the grid mean is
    exact to O(h^2), far below). sd: the relative difference below 4.5 times the Monte
    Carlo relative sd of a sample sd, sqrt((kurt - 1)/4) / sqrt(ESS) per route, plus the
    grid's cell inflation (h^2/12 of the variance per axis: at most 0.5% of the sd for
    the 41-node grids). HDI ends: within 4.5 Monte Carlo se of a 2.5% quantile,
    sd sqrt(0.025 0.975)/phi(1.96) / sqrt(ESS) per route, plus the cell inflation times
    2 sd. False-alarm rate 2e-5 per parameter, 6e-5 for the three."""
    g, n = both
    a, b = g.params[cls][site], n.params[cls][site]
    d = g.fits[cls].draws[site].ravel()
    kurt = float(np.mean((d - d.mean()) ** 4) / np.var(d) ** 2)
    ess_g, ess_n = a["ess"], b["ess"]
    sd = b["sd"]
    se_mean = sd * math.sqrt(1 / ess_n + 1 / ess_g)
    assert abs(a["mean"] - b["mean"]) < Z * se_mean, (a, b)
    rel = math.sqrt((kurt - 1) / 4) * math.sqrt(1 / ess_n + 1 / ess_g)
    assert abs(a["sd"] / b["sd"] - 1) < Z * rel + 0.005, (a, b, rel)
    q_se = sd * math.sqrt(0.025 * 0.975) / 0.0584 * math.sqrt(1 / ess_n + 1 / ess_g)
    for lo_g, lo_n in zip(a["hdi95"], b["hdi95"], strict=True):
        assert abs(lo_g - lo_n) < Z * q_se + 0.01 * sd, (a, b, q_se)


@pytest.mark.slow
def test_loo_by_quadrature_agrees_with_psis(both):
    """Summed LOO log density per class: the grid's quadrature against NUTS + PSIS-LOO.
    The Monte Carlo sd of the PSIS sum is bounded by the delta method on the draws,
    sd(sum_i r_is / mean_s r_is) / sqrt(ESS) with r_is = 1/p(Q_i | theta_s); the
    quadrature's error (trapezoid rule on a smooth integrand at 0.35 sd spacing) is
    far below it. Within 4.5 of those sd: false-alarm rate 1.4e-5 for the two classes."""
    from superstat.inference.series_grid import pointwise_loglik

    g, n = both
    for cls in ("chi2", "lognormal"):
        f = n.fits[cls]
        names = ("n", "beta0") if cls == "chi2" else ("mu", "s")
        th = np.stack([f.draws(k).ravel() for k in names], axis=1)
        z = np.log(th) if cls == "chi2" else np.stack([th[:, 0], np.log(th[:, 1])], axis=1)
        ll = pointwise_loglik(cls, z, g.sums, g.dof, g.scale)
        r = np.exp(-(ll - ll.max(axis=0)))
        gsum = np.sum(r / r.mean(axis=0), axis=1)
        ess = min(f.summary[k].ess for k in names)
        sd = float(np.std(gsum)) / math.sqrt(ess)
        assert abs(g.elpd[cls] - n.elpd[cls]) < Z * sd, (cls, g.elpd, n.elpd, sd)
