"""Superstatistics: beta densities, Student-t and K0 marginals, quadrature, conversions.

Closed forms are checked against scipy quadrature of the defining integral
(seed Eq. (9), (11)) and against mpmath where precision matters.
"""

from functools import partial

import jax
import jax.numpy as jnp
import mpmath as mp
import numpy as np
import pytest
import scipy.integrate as si
import scipy.stats as st

from superstat.theory import (
    beck_marginal_logpdf,
    beck_marginal_pdf,
    beta0_from_v0,
    chi2_beta_logpdf,
    inv_chi2_beta_logpdf,
    k0_marginal_logpdf,
    k0_marginal_pdf,
    lognormal_beta_logpdf,
    n_from_sigma,
    n_from_tsallis_q,
    scaling_logpdf,
    sigma_from_n,
    superstat_marginal_logpdf,
    superstat_marginal_pdf,
    tsallis_q,
    v0_from_beta0,
)

V_EXTREME = np.array([0.0, 1e-8, 1e-3, 0.5, 1.0, 3.0, 10.0, 1e3, 1e6])


@pytest.mark.parametrize("n", [0.05, 0.5, 1.0, 3.0, 10.0, 100.0])
def test_chi2_marginal_is_student_t_by_quadrature(n):
    """Eq. (11) with Eq. (10), by log-space quadrature, equals Eq. (12) to ~1e-12 (logs)."""
    f = partial(chi2_beta_logpdf, n=n, beta0=2.0)
    got = np.asarray(superstat_marginal_logpdf(V_EXTREME, f))
    ref = np.asarray(beck_marginal_logpdf(V_EXTREME, n, 2.0))
    np.testing.assert_allclose(got, ref, rtol=0, atol=2e-12)


@pytest.mark.parametrize("n", [0.3, 3.0, 40.0])
def test_student_t_against_scipy(n):
    v = np.concatenate([-V_EXTREME, V_EXTREME])
    np.testing.assert_allclose(
        np.asarray(beck_marginal_logpdf(v, n, 2.5)),
        st.t.logpdf(v, n, scale=1 / np.sqrt(2.5)),
        rtol=1e-13,
        atol=1e-13,
    )


def test_n3_beta3_is_eq2():
    c = np.linspace(-50, 50, 1001)
    np.testing.assert_allclose(
        np.asarray(beck_marginal_logpdf(c, 3.0, 3.0)), np.asarray(scaling_logpdf(c)), atol=1e-14
    )


def _norm_log_trapz(pdf, lo=-50.0, hi=60.0, num=22001):
    """int_0^inf pdf(v) dv by the trapezoid rule in log v (spectrally accurate), times 2."""
    l = np.linspace(lo, hi, num)
    y = np.asarray(pdf(np.exp(l))) * np.exp(l)
    return 2 * np.trapezoid(y, l)


@pytest.mark.parametrize("n", [0.5, 3.0, 1e4])
def test_student_t_normalised(n):
    assert abs(_norm_log_trapz(lambda v: beck_marginal_pdf(v, n, 1.7)) - 1) < 1e-10


def test_large_n_is_gaussian_without_overflow():
    """n up to 1e8 (and 1e300): finite, and the Gaussian limit to O(1/n)."""
    mp.mp.dps = 40
    v = np.array([0.0, 0.7, 2.0, 5.0])
    for n in [1e6, 1e8]:
        got = np.asarray(beck_marginal_logpdf(v, n, 2.0))
        ref = [
            float(
                mp.loggamma((mp.mpf(n) + 1) / 2)
                - mp.loggamma(mp.mpf(n) / 2)
                + mp.log(mp.sqrt(mp.mpf(2) / (mp.pi * n)))
                - (mp.mpf(n) + 1) / 2 * mp.log1p(2 * mp.mpf(x) ** 2 / n)
            )
            for x in v
        ]
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-13)
    gauss = -0.5 * np.log(2 * np.pi / 2.0) - v**2
    huge = np.asarray(beck_marginal_logpdf(v, 1e300, 2.0))
    np.testing.assert_allclose(huge, gauss, atol=1e-13)


def test_small_n_raises_clear_error():
    with pytest.raises(ValueError, match="n must be in.*sigma"):
        beck_marginal_logpdf(1.0, 0.0, 1.0)
    with pytest.raises(ValueError, match="sigma must be in"):
        n_from_sigma(0.5)
    with pytest.raises(ValueError, match="beta0"):
        beck_marginal_logpdf(1.0, 3.0, -1.0)
    # n -> 0+ is allowed and finite
    assert np.isfinite(float(beck_marginal_logpdf(1e3, 1e-9, 1.0)))


def test_conversions_roundtrip():
    n = np.array([0.5, 3.0, 17.0])
    np.testing.assert_allclose(np.asarray(n_from_sigma(sigma_from_n(n))), n)
    np.testing.assert_allclose(np.asarray(n_from_tsallis_q(tsallis_q(n))), n)
    np.testing.assert_allclose(np.asarray(beta0_from_v0(n, v0_from_beta0(n, 2.0))), 2.0)
    assert float(tsallis_q(3.0)) == 1.5 and float(sigma_from_n(3.0)) == 2.0
    assert float(v0_from_beta0(3.0, 3.0)) == 1.0  # Eq. (2) has v0 = 1


@pytest.mark.parametrize("beta0", [1e-3, 0.5, 4.0])
def test_k0_closed_form_against_quadrature(beta0):
    """Eq. (20): int beta^-1 exp(-beta v^2/2 - beta0/beta) dbeta = 2 K0(sqrt(2 beta0)|v|),
    normalised."""
    mp.mp.dps = 25
    for v in [1e-6, 1.0, 300.0]:
        bstar = np.sqrt(2 * beta0) / v  # the saddle of the integrand
        pts = [0, *(bstar * np.geomspace(0.02, 50, 120)), mp.inf]  # resolve the narrow peak
        ref = mp.log(mp.quad(lambda b, v=v: mp.exp(-b * v**2 / 2 - beta0 / b) / b, pts) / 2)
        a = np.sqrt(2 * beta0)
        got = float(k0_marginal_logpdf(v, beta0)) - np.log(a / np.pi)
        assert abs(got - float(ref)) < 1e-10 * max(1, abs(float(ref)))  # mpmath quad's own accuracy


def test_k0_marginal_is_superstat_of_eq19():
    """Eq. (19) P(beta) ~ beta^-3/2 exp(-beta0/beta) through the general quadrature gives
    Eq. (20)."""
    beta0 = 0.8
    logf = lambda b: -1.5 * jnp.log(b) - beta0 / b  # noqa: E731  (unnormalised)
    v = np.array([1e-6, 0.01, 1.0, 5.0, 60.0])
    got = np.asarray(superstat_marginal_logpdf(v, logf, normalize=True))
    np.testing.assert_allclose(got, np.asarray(k0_marginal_logpdf(v, beta0)), atol=1e-12)


def test_k0_normalised_and_far_tail():
    assert abs(_norm_log_trapz(lambda v: k0_marginal_pdf(v, 0.7), lo=-60.0, hi=6.0) - 1) < 1e-10
    assert np.isfinite(float(k0_marginal_logpdf(1e6, 0.7)))  # K0 itself underflows here
    assert float(k0_marginal_logpdf(0.0, 0.7)) == np.inf


@pytest.mark.parametrize(
    "logpdf,scipy_dist",
    [
        (partial(chi2_beta_logpdf, n=2.5, beta0=1.5), st.gamma(1.25, scale=1.5 / 1.25)),
        # parametrisation: 1/beta ~ Gamma(n/2 + 1, rate n beta0/2)
        (partial(inv_chi2_beta_logpdf, n=2.5, beta0=1.5), st.invgamma(2.25, scale=2.5 * 1.5 / 2)),
        (partial(lognormal_beta_logpdf, mu=0.3, s=0.8), st.lognorm(0.8, scale=np.exp(0.3))),
    ],
)
def test_beta_densities_against_scipy_normalised_mean(logpdf, scipy_dist):
    b = np.array([1e-3, 0.3, 1.0, 4.0, 30.0])
    np.testing.assert_allclose(np.asarray(logpdf(b)), scipy_dist.logpdf(b), rtol=1e-12, atol=1e-12)
    l = np.linspace(-60, 60, 24001)
    w = np.exp(np.asarray(logpdf(np.exp(l))) + l)
    assert abs(np.trapezoid(w, l) - 1) < 1e-10


def test_inv_chi2_mean_is_beta0():
    l = np.linspace(-60, 60, 24001)
    w = np.exp(np.asarray(inv_chi2_beta_logpdf(np.exp(l), 4.0, 1.5)) + 2 * l)
    assert abs(np.trapezoid(w, l) - 1.5) < 1e-10


def test_chi2_huge_n_is_stable():
    """chi-square with n = 1e8 against mpmath (no cancellation of O(n) terms)."""
    mp.mp.dps = 50
    n, beta0 = 1e8, 2.0
    for b in [1.999, 2.0, 2.0003]:
        k = mp.mpf(n) / 2
        ref = k * mp.log(k / beta0) - mp.loggamma(k) + (k - 1) * mp.log(b) - k * b / beta0
        assert abs(float(chi2_beta_logpdf(b, n, beta0)) - float(ref)) < 1e-8


def test_marginals_of_inv_chi2_and_lognormal_against_scipy_quad():
    """Quadrature route vs scipy.integrate.quad of Eq. (11) with scipy's densities."""
    cases = [
        (partial(inv_chi2_beta_logpdf, n=3.0, beta0=1.0), st.invgamma(2.5, scale=1.5)),
        (partial(lognormal_beta_logpdf, mu=0.0, s=1.0), st.lognorm(1.0)),
    ]
    for logpdf, dist in cases:
        v = np.array([0.0, 0.5, 4.0, 30.0])
        got = np.asarray(superstat_marginal_pdf(v, logpdf))
        for vi, gi in zip(v, got, strict=True):
            g = lambda b: np.sqrt(b / (2 * np.pi)) * np.exp(-b * vi * vi / 2) * dist.pdf(b)  # noqa: E731,B023
            ref = sum(
                si.quad(g, lo, hi, epsabs=0, epsrel=1e-12, limit=400)[0]
                for lo, hi in [(0, 1e-3), (1e-3, 1), (1, 50), (50, np.inf)]
            )
            assert abs(gi / ref - 1) < 1e-9


def test_samples_route_matches_closed_form_in_distribution():
    """Monte Carlo average over chi-square samples of beta: |z| < 4.4 (false alarm 1e-5 per
    point)."""
    key = jax.random.PRNGKey(7)
    n, beta0, N = 3.0, 3.0, 200_000
    beta = np.asarray(jax.random.gamma(key, n / 2, (N,)) * beta0 / (n / 2))
    for v in [0.0, 1.0, 3.0]:
        est = float(superstat_marginal_pdf(v, beta_samples=beta))
        terms = np.sqrt(beta / (2 * np.pi)) * np.exp(-beta * v * v / 2)
        se = terms.std() / np.sqrt(N)
        assert abs(est - float(beck_marginal_pdf(v, n, beta0))) < 4.4 * se


def test_superstat_input_errors():
    with pytest.raises(ValueError, match="exactly one"):
        superstat_marginal_pdf(1.0)
    with pytest.raises(ValueError, match="beta_samples"):
        superstat_marginal_pdf(1.0, beta_samples=np.array([1.0, -1.0]))
    with pytest.raises(ValueError, match="v"):
        superstat_marginal_pdf(np.array([np.nan]), partial(chi2_beta_logpdf, n=3.0, beta0=1.0))
