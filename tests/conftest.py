"""Test configuration, and how a test of this project is written.

64-bit mode is on for the whole suite, so float64 tests mean float64; tests of
float32 behaviour ask for it explicitly.

Every test checks a value that the code could get wrong, against one of:

* an exact reference (a closed form, an independent computation such as
  scipy or a one-at-a-time NumPy loop, or an identity), with a tolerance that
  is a stated numerical-accuracy argument (round-off of a sum, a quadrature or
  truncation error bound), never a number read off one run;
* a stated false-alarm rate (statistical tests): a fixed seed, and a bound
  that a correct implementation exceeds with probability at most 1e-4. The
  bound is computed in the test from scipy.stats (a normal, Student-t,
  chi-square, F or binomial quantile at the stated rate), and the docstring
  states the rate and the standard error it uses;
* a bad input: a ValueError naming the parameter and its allowed range,
  raised before anything runs;
* bit-identity of two routes that must agree exactly (seeds, chunking,
  backends, checkpoints).

Tests that only show that something runs are smoke tests; they live in
tests/test_smoke.py alone. tests/count_tests.py counts the tests by kind.

Example of a statistical test (tests/langevin/test_langevin_ou.py)::

    def test_exact_ou_stationary_variance_any_dt(dt):
        \"\"\"... mean 0 and variance 1/beta = 0.5 within 4.4 standard errors
        (false alarm 1e-5 each).\"\"\"
        ...
        v = run.v[:, -1]                      # N = 20000 independent paths
        T = 1 / beta                          # the exact stationary variance
        z_max = stats.norm.isf(0.5e-5)        # two-sided 1e-5: 4.42
        assert abs(v.mean() / np.sqrt(T / N)) < z_max
        assert abs((v.var() - T) / (T * np.sqrt(2 / N))) < z_max

The standard error comes from the law being tested (here Var(v) = T and
Var(v^2) = 2 T^2 for a Gaussian), or from the sample itself (a Student-t
quantile then, with its degrees of freedom); when several checks share a test,
the rates add up and the docstring says the total.
"""

import os

if os.environ.get("PYTEST_XDIST_WORKER"):
    # An xdist worker is one of as many test processes as cores: a second OpenBLAS thread
    # per worker only contends for a core (OpenBLAS threads spin while they wait), which
    # made the mean-field solver's LU steps several times slower with both cores busy.
    # Read when numpy loads BLAS, so set before the first numpy import.
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
import pytest
from scipy import stats

os.environ.setdefault("XLA_PYTHON_CLIENT_PREALLOCATE", "false")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)


def _mixture_temperature_law(m1, m2, p, r11, r22, r12):
    """Reference for a binary mixture (docs/theory.md §10, the reference sheet §2), written
    out here apart from the package: the late-time ratio ``R = T1/T2``, the positive root of
    ``a21 R^2 + (a11 - a22) R - a12 = 0``, and the common cooling rate ``a11 - a12/R``, with
    ``g_ab = (1 + r_ab) m_b / (m_a + m_b)``. Returns ``(R, rate, g)``."""
    m, r = (m1, m2), ((r11, r12), (r12, r22))
    g = [[(1 + r[a][b]) * m[b] / (m[a] + m[b]) for b in range(2)] for a in range(2)]
    a11 = p * (1 - r11**2) / 2 + (1 - p) * g[0][1] * (2 - g[0][1])
    a12 = (1 - p) * g[0][1] ** 2 * m1 / m2
    a22 = (1 - p) * (1 - r22**2) / 2 + p * g[1][0] * (2 - g[1][0])
    a21 = p * g[1][0] ** 2 * m2 / m1
    R = (-(a11 - a22) + ((a11 - a22) ** 2 + 4 * a21 * a12) ** 0.5) / (2 * a21)
    return R, a11 - a12 / R, g


@pytest.fixture
def mixture_temperature_law():
    """The binary mixture's late-time temperature ratio and cooling rate written out apart
    from the package (:func:`_mixture_temperature_law`), as a function of the scene."""
    return _mixture_temperature_law


def renormalised_to_roundoff(c, dtype) -> bool:
    """The scaled state has zero mean and unit variance to round-off.

    Numerical-accuracy bound: with unit roundoff u, a sum of N terms computed in
    floating point is off by at most (N - 1) u sum|x_i| (Higham, Accuracy and
    Stability, Sec. 4.2) and each c_i = (v_i - mean)/sqrt(T) adds at most 3u
    relative; with mean|c| <= 1 this gives |mean c| <= (N + 3) u and
    |mean c^2 - 1| <= (2N + 8) u.
    """
    u = np.finfo(dtype).eps / 2
    c = np.asarray(c, np.float64)
    n = c.size
    return abs(c.mean()) <= (n + 3) * u and abs((c**2).mean() - 1) <= (2 * n + 8) * u


def same_law_ks(early, late, alpha=1e-5) -> bool:
    """Two snapshots of the stationary scaled state, far apart in time, come from
    one law: two-sample Kolmogorov-Smirnov test at false-alarm rate ``alpha``.

    Snapshots 9000 collisions per particle apart are independent (the state
    forgets its past at a rate of order one per collision); within a snapshot the
    zero-mean, unit-variance constraints correlate the values at O(1/N), which
    only makes the KS statistic smaller. A state collapsing onto its centre of
    mass (most values near 0, a few carrying the variance) fails this.
    """
    a, b = np.asarray(early, np.float64), np.asarray(late, np.float64)
    return stats.ks_2samp(a, b).pvalue > alpha


@pytest.fixture
def renormalised():
    """``renormalised(c, dtype)``: see :func:`renormalised_to_roundoff`."""
    return renormalised_to_roundoff


@pytest.fixture
def same_law():
    """``same_law(early, late, alpha=1e-5)``: see :func:`same_law_ks`."""
    return same_law_ks
