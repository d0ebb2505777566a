"""Special functions of superstat.theory against scipy and mpmath."""

import jax
import mpmath as mp
import numpy as np
import pytest
import scipy.special as sp

from superstat.theory import k0e, log_gamma_ratio_half, log_k0
from superstat.theory._special import lgamma_stirling_remainder


def test_k0e_matches_scipy_over_full_range():
    x = np.concatenate([np.geomspace(1e-300, 2.0, 2000), np.geomspace(2.0, 1e300, 2000)])
    rel = np.abs(np.asarray(k0e(x)) / sp.k0e(x) - 1.0)
    assert rel.max() < 3e-15


@pytest.mark.parametrize("x", [1e-200, 1e-8, 0.3, 1.999, 2.0, 2.001, 7.5, 700.0, 1e5, 1e15])
def test_log_k0_matches_mpmath(x):
    mp.mp.dps = 30
    ref = float(mp.log(mp.besselk(0, mp.mpf(x))))
    assert abs(float(log_k0(x)) - ref) <= 1e-14 * max(1.0, abs(ref))


def test_k0e_edges():
    out = np.asarray(k0e(np.array([0.0, -1.0])))
    assert np.isinf(out[0]) and np.isnan(out[1])


def test_k0_derivative_is_minus_k1():
    x = np.array([0.01, 0.5, 1.9, 2.1, 10.0, 300.0])
    # d/dx log K0 = -K1/K0
    g = np.asarray(jax.vmap(jax.grad(lambda t: log_k0(t)))(x))
    ref = -sp.k1e(x) / sp.k0e(x)
    np.testing.assert_allclose(g, ref, rtol=1e-12)


def test_log_gamma_ratio_half_against_mpmath():
    mp.mp.dps = 340
    xs = np.concatenate([np.geomspace(1e-6, 1e12, 120), [7.999, 8.0, 8.001, 1e50, 1e300]])
    got = np.asarray(log_gamma_ratio_half(xs))
    ref = np.array(
        [float(mp.loggamma(mp.mpf(x) + mp.mpf(1) / 2) - mp.loggamma(mp.mpf(x))) for x in xs]
    )
    np.testing.assert_allclose(got, ref, rtol=2e-15, atol=2e-14)


def test_stirling_remainder_continuous_at_switch():
    a = float(lgamma_stirling_remainder(8.0 - 1e-12))
    b = float(lgamma_stirling_remainder(8.0))
    assert abs(a - b) < 1e-13
