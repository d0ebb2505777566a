r"""Scale-free accuracy measures of a simulated pure-gas velocity sample.

The measure used throughout :mod:`superstat.planning` is the deviation of the
empirical characteristic function from the scaling solution's,

.. math:: d_k = \frac{1}{n}\sum_i \cos\!\big(k\, c_i / \hat m\big)
          - \Phi\big(k / m_2\big), \qquad \Phi(u) = (1 + |u|)\, e^{-|u|},

at a few fixed ``k`` (default 0.5, 1, 2), where ``\hat m`` is the sample median
of ``|c|`` and ``m_2`` the median of ``|c|`` under Eq. (2) (seed). Scaling by a
quantile instead of the sample temperature keeps the measure free of the
finite-N cut of the ``c^-4`` tail: the sample variance of ``N`` particles
misses a fraction ``~ N^(-1/3)`` of the variance, the median misses nothing
(docs/theory.md §2.4). The headline number is ``max_k |d_k|``.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import optimize

from superstat._validation import check_array

__all__ = [
    "DEFAULT_KS",
    "EQ2_MEDIAN_ABS",
    "scaling_cf",
    "eq2_abs_cdf",
    "median_scaled_ecf",
    "cf_deviation",
]

DEFAULT_KS = (0.5, 1.0, 2.0)


def scaling_cf(u):
    """Characteristic function of Eq. (2) (unit variance): ``(1 + |u|) e^-|u|``."""
    u = np.abs(np.asarray(u, dtype=float))
    return (1.0 + u) * np.exp(-u)


def eq2_abs_cdf(x):
    """``P(|c| < x)`` under Eq. (2): ``(2/pi) (arctan x + x/(1 + x^2))``."""
    x = np.asarray(x, dtype=float)
    return (2.0 / math.pi) * (np.arctan(x) + x / (1.0 + x * x))


#: Median of |c| under Eq. (2), root of ``eq2_abs_cdf(x) = 1/2``.
EQ2_MEDIAN_ABS = float(optimize.brentq(lambda x: eq2_abs_cdf(x) - 0.5, 0.1, 2.0, xtol=1e-15))


def median_scaled_ecf(c, ks=DEFAULT_KS):
    """Empirical cf of ``c`` at ``k / median|c|`` for each ``k``; pools all axes of ``c``.

    Returns ``(phi, se)``: the values and their standard errors, the latter from
    the influence function of the statistic (the cosine average's own term plus
    the median's, ``(1/2 - 1{|c| < m}) / g(m)`` with ``g`` the density of
    ``|c|`` at its median, estimated from the sample), treating the points as
    independent.
    """
    c = check_array("c", c, min_size=8).ravel()
    ks = np.asarray(ks, dtype=float)
    a = np.abs(c)
    n = a.size
    m = float(np.median(a))
    if not m > 0:
        raise ValueError("c has median |c| = 0: the sample is degenerate")
    u = ks[:, None] * c[None, :] / m
    cos = np.cos(u)
    phi = cos.mean(axis=1)
    # influence function of the median: (1/2 - 1{|c| < m}) / g(m), g the density
    # of |c| at its median, from the spacing of central order statistics
    lo, hi = np.quantile(a, [0.45, 0.55])
    g = 0.1 / max(hi - lo, 1e-300)
    if_m = (0.5 - (a < m)) / g
    dphi_dm = np.mean(np.sin(u) * u, axis=1) / m  # d/dm of mean cos(k c/m)
    infl = cos - phi[:, None] + dphi_dm[:, None] * if_m[None, :]
    se = infl.std(axis=1, ddof=1) / math.sqrt(n)
    return phi, se


def cf_deviation(c, ks=DEFAULT_KS):
    """Deviation ``d_k`` of the median-scaled ecf of ``c`` from Eq. (2), with its error.

    Returns ``(d, se, dist)`` with ``dist = max_k |d_k|``.

    Example::

        >>> import numpy as np
        >>> rng = np.random.default_rng(0)
        >>> c = rng.standard_t(3, size=200_000) / np.sqrt(3.0)  # Eq. (2) exactly
        >>> d, se, dist = cf_deviation(c)
        >>> bool(np.all(np.abs(d) < 5 * se))
        True
    """
    phi, se = median_scaled_ecf(c, ks)
    d = phi - scaling_cf(np.asarray(ks, dtype=float) / EQ2_MEDIAN_ABS)
    return d, se, float(np.max(np.abs(d)))
