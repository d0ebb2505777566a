r"""Models for window sums of squares of a time series (time-series superstatistics).

Data: one number per window, ``Q_w = sum_t (u_t - m_w)^2`` over a window of a
series whose samples are, given the window's inverse temperature ``beta``,
Gaussian with variance ``1/beta`` (``m_w`` = 0, or the window mean). Given
``beta``, ``beta Q / c ~ chi-square(k)`` exactly for independent samples
(``c = 1``; ``k = T`` for a known zero mean, ``T - 1`` when the window mean is
subtracted), and approximately, with an effective ``k`` and scale ``c``, for
correlated samples (docs/theory.md §7.2-§7.3). The window's ``beta`` is a
latent variable, integrated out, so that the estimation noise of a window
enters the likelihood instead of being read as a fluctuation of ``beta``:

- :func:`chi2_window_sums`: ``beta`` chi-square (seed Eq. (10), mean ``beta0``);
  the marginal of ``Q`` is the beta-prime law (docs/theory.md §7.2),
  ``Q beta0 / (c k) ~ F(k, n)``, in closed form (:func:`window_sum_chi2_logpdf`);
- :func:`inv_chi2_window_sums`, :func:`lognormal_window_sums`: the two other
  classes of Beck & Cohen, the marginal by Gauss-Hermite quadrature in
  ``log beta`` (:func:`window_sum_logpdf_quadrature`).

Priors as in :mod:`models.beta`: ``n ~`` :func:`models.priors.n_prior`,
``log beta0 ~ Normal(log(beta_guess), 3)``, ``s ~ HalfNormal(3)``.

Example::

    >>> import math
    >>> from superstat.models.window_sums import window_sum_chi2_logpdf
    >>> round(float(window_sum_chi2_logpdf(10.0, 10.0, 3.0, 1.0)), 6)  # doctest: +SKIP
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np
import numpyro
import numpyro.distributions as dist
from jax.scipy.special import gammaln, logsumexp
from numpyro.distributions import constraints

from .observations import observe
from .priors import n_prior

__all__ = [
    "window_sum_chi2_logpdf",
    "window_sum_logpdf_quadrature",
    "WindowSumChi2",
    "WindowSumQuadrature",
    "chi2_window_sums",
    "inv_chi2_window_sums",
    "lognormal_window_sums",
]

_LOG2 = math.log(2.0)


def window_sum_chi2_logpdf(Q, k, n, beta0, scale=1.0):
    r"""Log density of a window sum of squares when ``beta`` is chi-square(n), mean ``beta0``.

    Given ``beta``, ``beta Q / c ~ chi-square(k)``; ``beta ~ Gamma(n/2, rate b)``,
    ``b = n/(2 beta0)``. Integrating ``beta`` out (docs/theory.md §7.2):

    .. math:: p(Q) = \frac{\Gamma(\frac{k+n}{2})}{\Gamma(\frac k2)\Gamma(\frac n2)}
              \frac{b^{n/2}\, 2^{-k/2}\, x^{k/2-1}}{(b + x/2)^{(k+n)/2}}\,\frac1c,
              \qquad x = Q/c,

    i.e. ``x / (2b)`` is beta-prime(k/2, n/2), or ``x beta0 / k ~ F(k, n)``.
    ``k > 0`` (any real: an effective number of samples), ``n > 0``,
    ``beta0 > 0``, ``scale = c > 0``; ``-inf`` for ``Q <= 0``.
    """
    Q = jnp.asarray(Q, dtype=jnp.result_type(float, Q))
    x = Q / scale
    xs = jnp.where(x > 0, x, 1.0)
    hk, hn = 0.5 * k, 0.5 * n
    # written with y = x beta0 / n = x / (2 b), so that nothing of size n cancels:
    # log p = lB + (hk - 1) log y - (hk + hn) log1p(y) - log(2 b) - log c
    y = xs * beta0 / n
    lb = gammaln(hk + hn) - gammaln(hk) - gammaln(hn)
    out = lb + (hk - 1.0) * jnp.log(y) - (hk + hn) * jnp.log1p(y) + jnp.log(beta0 / n)
    out = out - jnp.log(scale)
    return jnp.where(x > 0, out, -jnp.inf)


def _gamma_kernel_logpdf(x, k, u):
    """``log p(x | beta = e^u)`` for ``beta x ~ chi-square(k)``: Gamma(k/2, rate beta/2)."""
    hk = 0.5 * k
    return hk * (u - _LOG2) + (hk - 1.0) * jnp.log(x) - 0.5 * jnp.exp(u) * x - gammaln(hk)


def window_sum_logpdf_quadrature(Q, k, log_prior_u, prior_mean_u, prior_var_u, *,
                                 scale=1.0, nodes: int = 64):
    r"""``log p(Q) = log int p(Q | beta) f(beta) dbeta`` by Gauss-Hermite in ``u = log beta``.

    ``log_prior_u(u)`` is the log density of ``u = log beta`` (the ``beta``
    density times ``beta``); ``prior_mean_u``, ``prior_var_u`` a Gaussian
    approximation of it, used only to place the nodes. The integrand is
    ``p(Q | e^u) e^{log_prior_u(u)}``; the likelihood factor peaks at
    ``u0 = log(k/x)`` with variance ``2/k`` in ``u``, and the nodes are those of
    the Gaussian with the combined (precision-weighted) mean and variance, so
    that the integrand divided by that Gaussian is smooth. Tested against the
    closed form :func:`window_sum_chi2_logpdf` (docs/theory.md §7.2).
    """
    Q = jnp.asarray(Q, dtype=jnp.result_type(float, Q))
    x = Q / scale
    xs = jnp.where(x > 0, x, 1.0)
    gx, gw = np.polynomial.hermite.hermgauss(nodes)
    gx = jnp.asarray(gx, x.dtype)
    lgw = jnp.asarray(np.log(gw), x.dtype)
    u0 = jnp.log(k / xs)
    p_lik = 0.5 * k
    p_pri = 1.0 / prior_var_u
    prec = p_lik + p_pri
    mc = (u0 * p_lik + prior_mean_u * p_pri) / prec
    sc = 1.0 / jnp.sqrt(prec)
    u = mc[..., None] + math.sqrt(2.0) * sc[..., None] * gx
    log_h = _gamma_kernel_logpdf(xs[..., None], k, u) + log_prior_u(u)
    out = jnp.log(math.sqrt(2.0) * sc) + logsumexp(lgw + gx**2 + log_h, axis=-1)
    out = out - jnp.log(scale)
    return jnp.where(x > 0, out, -jnp.inf)


def _chi2_u(n, beta0):
    """log density of ``u = log beta`` for chi-square(n, mean beta0); Laplace mean/var."""
    hn = 0.5 * n
    rate = hn / beta0

    def logf(u):
        return hn * jnp.log(rate) - gammaln(hn) + hn * u - rate * jnp.exp(u)

    return logf, jnp.log(beta0), 1.0 / hn


def _inv_chi2_u(n, beta0):
    """``1/beta ~ Gamma(n/2 + 1, rate n beta0/2)`` (mean of beta = beta0), in ``u = log beta``."""
    a = 0.5 * n + 1.0
    rate = 0.5 * n * beta0

    def logf(u):
        return a * jnp.log(rate) - gammaln(a) - a * u - rate * jnp.exp(-u)

    return logf, jnp.log(rate / a), 1.0 / a


def _lognormal_u(mu, s):
    def logf(u):
        return -0.5 * ((u - mu) / s) ** 2 - jnp.log(s) - 0.5 * math.log(2 * math.pi)

    return logf, mu, s * s


class WindowSumChi2(dist.Distribution):
    """Marginal law of a window sum of squares, chi-square ``beta`` (closed form)."""

    arg_constraints = {
        "k": constraints.positive,
        "n": constraints.positive,
        "beta0": constraints.positive,
        "scale": constraints.positive,
    }
    support = constraints.positive

    def __init__(self, k, n, beta0, scale=1.0, *, validate_args=None):
        self.k, self.n, self.beta0, self.scale = k, n, beta0, scale
        shape = jnp.broadcast_shapes(*(jnp.shape(a) for a in (k, n, beta0, scale)))
        super().__init__(batch_shape=shape, validate_args=validate_args)

    def log_prob(self, value):
        return window_sum_chi2_logpdf(value, self.k, self.n, self.beta0, self.scale)

    def sample(self, key, sample_shape=()):
        import jax

        k1, k2 = jax.random.split(key)
        shape = sample_shape + self.batch_shape
        beta = jax.random.gamma(k1, 0.5 * self.n, shape) * 2.0 * self.beta0 / self.n
        chi = 2.0 * jax.random.gamma(k2, 0.5 * self.k, shape)
        return self.scale * chi / beta


class WindowSumQuadrature(dist.Distribution):
    """Marginal law of a window sum of squares for any ``beta`` law given in ``u = log beta``."""

    arg_constraints = {"k": constraints.positive, "scale": constraints.positive}
    support = constraints.positive

    def __init__(self, k, u_law, scale=1.0, *, nodes: int = 64, validate_args=None):
        self.k, self.scale, self.nodes = k, scale, nodes
        self.logf, self.mean_u, self.var_u = u_law
        shape = jnp.broadcast_shapes(jnp.shape(k), jnp.shape(scale), jnp.shape(self.mean_u))
        super().__init__(batch_shape=shape, validate_args=validate_args)

    def log_prob(self, value):
        return window_sum_logpdf_quadrature(
            value, self.k, self.logf, self.mean_u, self.var_u, scale=self.scale, nodes=self.nodes
        )


def chi2_window_sums(Q, *, k, scale=1.0, weight=1.0, prior: str = "gamma", prior_kwargs=None,
                     beta_guess: float = 1.0):
    """Chi-square superstatistics seen through window sums ``Q``: sites ``n``, ``beta0``.

    ``k``: samples per window (``T``, ``T - 1`` with the mean removed, or an
    effective number for correlated samples); ``scale``: the ``c`` of
    ``beta Q / c ~ chi-square(k)``; ``weight``: the composite-likelihood weight
    (the log-likelihood of the Q's is multiplied by it; docs/theory.md §7.4).
    """
    n = numpyro.sample("n", n_prior(prior, **(prior_kwargs or {})))
    beta0 = numpyro.sample("beta0", dist.LogNormal(jnp.log(beta_guess), 3.0))
    with numpyro.handlers.scale(scale=weight):
        observe("Q", WindowSumChi2(k, n, beta0, scale), Q)


def inv_chi2_window_sums(Q, *, k, scale=1.0, weight=1.0, prior: str = "gamma",
                         prior_kwargs=None, beta_guess: float = 1.0):
    """Inverse-chi-square superstatistics seen through window sums: sites ``n``, ``beta0``."""
    n = numpyro.sample("n", n_prior(prior, **(prior_kwargs or {})))
    beta0 = numpyro.sample("beta0", dist.LogNormal(jnp.log(beta_guess), 3.0))
    with numpyro.handlers.scale(scale=weight):
        observe("Q", WindowSumQuadrature(k, _inv_chi2_u(n, beta0), scale), Q)


def lognormal_window_sums(Q, *, k, scale=1.0, weight=1.0, beta_guess: float = 1.0):
    """Log-normal superstatistics seen through window sums: sites ``mu``, ``s``."""
    mu = numpyro.sample("mu", dist.Normal(jnp.log(beta_guess), 3.0))
    s = numpyro.sample("s", dist.HalfNormal(3.0))
    numpyro.deterministic("beta0", jnp.exp(mu + 0.5 * s**2))
    numpyro.deterministic("n_equiv", 2.0 / jnp.expm1(s**2))
    with numpyro.handlers.scale(scale=weight):
        observe("Q", WindowSumQuadrature(k, _lognormal_u(mu, s), scale), Q)


for _m, _h in (
    (chi2_window_sums, ("n", "beta0")),
    (inv_chi2_window_sums, ("n", "beta0")),
    (lognormal_window_sums, ("beta0", "n_equiv")),
):
    _m.support = "positive"
    _m.headline = _h
