"""Savage-Dickey density and HDI membership on draws of known law (no MCMC)."""

import numpy as np
import numpyro.distributions as dist
import pytest
from scipy import stats

from superstat.inference import beck_test, savage_dickey


def test_savage_dickey_matches_known_density():
    """Draws of a log-normal 'posterior': the KDE density at 3 matches the exact one
    within 5% (KDE error with 4e4 draws is ~1%), so log10 BF is right to 0.02."""
    rng = np.random.default_rng(0)
    mu, s = np.log(3.2), 0.1
    draws = np.exp(rng.normal(mu, s, 40_000))
    prior = dist.Gamma(2.0, 0.1)
    lbf, method = savage_dickey(draws, float(prior.log_prob(3.0)))
    exact = (stats.lognorm.logpdf(3.0, s, scale=np.exp(mu)) - float(prior.log_prob(3.0))) / np.log(
        10
    )
    assert method.startswith("kde")
    assert abs(lbf - exact) < 0.022


def test_beck_test_far_from_three_uses_normal_fit_and_excludes():
    rng = np.random.default_rng(1)
    draws = np.exp(rng.normal(np.log(50.0), 0.1, 4000))
    bt = beck_test(draws, sigma_draws=np.full(4000, 2.0))
    assert not bt.three_in_hdi95
    assert bt.log10_bf_n3 < -10
    assert "normal" in bt.bf_method
    assert bt.two_sigma_minus_1["mean"] == pytest.approx(3.0)
    assert bt.difference["mean"] == pytest.approx(np.mean(draws) - 3.0, rel=1e-9)
