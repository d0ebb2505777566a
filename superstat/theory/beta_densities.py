"""Densities of the fluctuating inverse temperature ``beta`` (superstatistics).

Seed Eq. (10) and docs/theory.md §5.1 (Beck, PRL 87, 180601 (2001); Beck &
Cohen, Physica A 322, 267 (2003)). ``beta`` is an inverse temperature in units
of the inverse of the velocity variance (``H = v^2 / 2``, unit mass), so that a
Gaussian at fixed ``beta`` has variance ``1/beta``.

All three are log densities in ``beta`` (not in ``log beta``), vectorised over
``beta`` and broadcast over parameters, and differentiable in every argument.
"""

from __future__ import annotations

import math

import jax.numpy as jnp

from superstat.theory._checks import check_finite_all, check_positive_all
from superstat.theory._special import lgamma_stirling_remainder

__all__ = ["chi2_beta_logpdf", "inv_chi2_beta_logpdf", "lognormal_beta_logpdf"]


def _gamma_logpdf_mean_shape(beta, k, mean):
    """log of the Gamma density with shape ``k`` and mean ``mean``, stable for huge ``k``.

    ``log f = k log k - lgamma(k) - log(mean) + (k - 1) log x - k x`` with
    ``x = beta/mean``; rewritten as
    ``[log(k/2pi)/2 - R(k)] + k (log x - x + 1) - log x - log mean``,
    ``R`` the Stirling remainder, so nothing of size ``k`` cancels.
    """
    x = beta / mean
    d = x - 1.0
    # log x - x + 1 = log1p(d) - d
    core = jnp.where(
        jnp.abs(d) < 1e-3,
        -d * d / 2 + d**3 / 3 - d**4 / 4 + d**5 / 5 - d**6 / 6,
        jnp.log(jnp.where(x > 0, x, 1.0)) - d,
    )
    out = (
        0.5 * jnp.log(k / (2 * math.pi))
        - lgamma_stirling_remainder(k)
        + k * core
        - jnp.log(jnp.where(x > 0, x, 1.0))
        - jnp.log(mean)
    )
    return jnp.where(x > 0, out, -jnp.inf)


def chi2_beta_logpdf(beta, n, beta0):
    r"""Log density of the chi-square distribution of ``beta``, seed Eq. (10).

    .. math:: f(\beta) = \frac{1}{\Gamma(n/2)} \left(\frac{n}{2\beta_0}\right)^{n/2}
              \beta^{n/2-1} e^{-n\beta/(2\beta_0)}

    i.e. a Gamma law with shape ``n/2`` and mean ``beta0`` (``<beta> = beta0``,
    ``var beta = 2 beta0^2 / n``). ``n > 0`` degrees of freedom (any real),
    ``beta0 > 0``. Stable up to ``n ~ 1e300`` (the delta-function limit).
    ``-inf`` for ``beta <= 0``.

    Example::

        >>> float(chi2_beta_logpdf(3.0, 3.0, 3.0))  # doctest: +ELLIPSIS
        -1.869...
    """
    check_positive_all("n", n)
    check_positive_all("beta0", beta0)
    beta = jnp.asarray(beta, dtype=jnp.result_type(float, beta))
    return _gamma_logpdf_mean_shape(beta, jnp.asarray(n) / 2.0, jnp.asarray(beta0))


def inv_chi2_beta_logpdf(beta, n, beta0):
    r"""Log density of the inverse-chi-square distribution of ``beta`` (Beck & Cohen 2003).

    .. math:: f(\beta) = \frac{\beta_0}{\Gamma(n/2)} \left(\frac{n\beta_0}{2}\right)^{n/2}
              \beta^{-n/2-2} e^{-n\beta_0/(2\beta)}

    Parametrisation: ``<beta> = beta0`` (as for the chi-square), and
    ``1/beta`` is Gamma-distributed with shape ``n/2 + 1`` and rate
    ``n beta0 / 2``, so ``<1/beta> = (n + 2)/(n beta0)``. ``n > 0``, ``beta0 > 0``.
    """
    check_positive_all("n", n)
    check_positive_all("beta0", beta0)
    beta = jnp.asarray(beta, dtype=jnp.result_type(float, beta))
    n = jnp.asarray(n)
    beta0 = jnp.asarray(beta0)
    k = n / 2.0 + 1.0
    # y = 1/beta ~ Gamma(shape k, rate n beta0 / 2), mean k / rate
    rate = n * beta0 / 2.0
    y = 1.0 / jnp.where(beta > 0, beta, 1.0)
    out = _gamma_logpdf_mean_shape(y, k, k / rate) - 2.0 * jnp.log(jnp.where(beta > 0, beta, 1.0))
    return jnp.where(beta > 0, out, -jnp.inf)


def lognormal_beta_logpdf(beta, mu, s):
    r"""Log density of a log-normal ``beta``: ``log beta ~ Normal(mu, s^2)``.

    .. math::

        f(\beta) = \frac{1}{\beta s\sqrt{2\pi}}
        \exp\left(-\frac{(\log\beta - \mu)^2}{2 s^2}\right)

    Parametrisation: ``mu`` and ``s > 0`` are the mean and standard deviation
    of ``log beta``; ``<beta> = exp(mu + s^2/2)``. (Beck & Cohen's ``(mu, s)``
    refer to the same underlying normal.)
    """
    check_finite_all("mu", mu)
    check_positive_all("s", s)
    beta = jnp.asarray(beta, dtype=jnp.result_type(float, beta))
    lb = jnp.log(jnp.where(beta > 0, beta, 1.0))
    out = -lb - jnp.log(s) - 0.5 * math.log(2 * math.pi) - (lb - mu) ** 2 / (2.0 * s**2)
    return jnp.where(beta > 0, out, -jnp.inf)
