"""Savage-Dickey density and HDI membership on draws of known law (no MCMC)."""

import numpy as np
import numpyro.distributions as dist
import pytest
from scipy import stats

from superstat.inference import beck_verdict, savage_dickey


def test_savage_dickey_matches_known_density():
    """Draws of a log-normal 'posterior': log n ~ N(mu, s^2) exactly, so the Gaussian
    kernel density of log n (scipy's gaussian_kde, Scott bandwidth h = sd n^(-1/5))
    has a known law at y = log 3: mean N(y; mu, s^2 + h^2) and variance
    (N(y; mu, s^2 + h^2/2) / (2 sqrt(pi) h) - mean^2) / n (h fixed at its value
    from the draws). The log10 Bayes factor is compared with the one of that mean
    in units of its standard error (delta method): two-sided 1e-4. (Against the
    exact log-normal density the kernel adds h^2/s^2 = n^(-2/5) = 1.4% to the
    variance: a known smoothing bias, part of the expected value here.)"""
    rng = np.random.default_rng(0)
    mu, s = np.log(3.2), 0.1
    n = 40_000
    draws = np.exp(rng.normal(mu, s, n))
    prior = dist.Gamma(2.0, 0.1)
    lp3 = float(prior.log_prob(3.0))
    lbf, method = savage_dickey(draws, lp3)
    assert method.startswith("kde")
    y0 = np.log(3.0)
    h = np.std(np.log(draws), ddof=1) * n ** (-0.2)
    mean = stats.norm.pdf(y0, mu, np.sqrt(s**2 + h**2))
    second = stats.norm.pdf(y0, mu, np.sqrt(s**2 + h**2 / 2)) / (2 * np.sqrt(np.pi) * h)
    sd = np.sqrt((second - mean**2) / n)
    expected = (np.log(mean / 3.0) - lp3) / np.log(10)
    se = sd / mean / np.log(10)
    assert abs(lbf - expected) < stats.norm.isf(0.5e-4) * se, (lbf, expected, se)


def test_beck_test_far_from_three_uses_normal_fit_and_excludes():
    rng = np.random.default_rng(1)
    draws = np.exp(rng.normal(np.log(50.0), 0.1, 4000))
    bt = beck_verdict(draws, sigma_draws=np.full(4000, 2.0))
    assert not bt.three_in_hdi95
    assert bt.log10_bf_n3 < -10
    assert "normal" in bt.bf_method
    assert bt.two_sigma_minus_1["mean"] == pytest.approx(3.0)
    assert bt.difference["mean"] == pytest.approx(np.mean(draws) - 3.0, rel=1e-9)
