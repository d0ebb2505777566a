"""Models for samples of Beck's inverse temperature beta (superstatistics classes).

Fitted to per-particle beta = 1/S from the collision Monte Carlo (S the
conditional variance, in units of the instantaneous temperature, so that the
scaling state has beta ~ chi-square(3) with mean 3), to the derived beta of
Eq. (8), or to beta per window of a time series.

- :func:`chi2_beta`, Eq. (10): ``f(beta) = Gamma(n/2)^-1 (n/(2 beta0))^(n/2)
  beta^(n/2-1) exp(-n beta/(2 beta0))``, i.e. Gamma(n/2, rate n/(2 beta0)).
- :func:`inv_chi2_beta`: ``f ~ beta^(-n/2-2) exp(-n beta0/(2 beta))``
  (Beck & Cohen 2003), i.e. InverseGamma(n/2 + 1, rate n beta0/2), mean beta0.
- :func:`lognormal_beta`: ``log beta ~ Normal(mu, s)``, reported by its mean
  beta0 = exp(mu + s^2/2) and the n with the same relative variance as a
  chi-square, ``n_equiv = 2 / (exp(s^2) - 1)``.
- :func:`small_beta_power_law`, Eq. (17): ``P(beta) ~ beta^(sigma - 3/2)`` for
  beta below a threshold beta_max: the truncated power law
  ``p(beta) = k beta^(k-1) / beta_max^k``, ``k = sigma - 1/2``; n = 2 sigma - 1
  by Eq. (18).

Priors: n ~ :func:`models.priors.n_prior` (Gamma(2, 0.1) by default),
``log beta0 ~ Normal(log(beta_guess), 3)``, ``s ~ HalfNormal(3)``,
``k ~ Gamma(2, 1)``.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpyro
import numpyro.distributions as dist

from .observations import observe
from .priors import n_prior

__all__ = ["chi2_beta", "inv_chi2_beta", "lognormal_beta", "small_beta_power_law"]


def chi2_beta(beta, *, prior: str = "gamma", prior_kwargs=None, beta_guess: float = 1.0):
    """Chi-square superstatistics, Eq. (10): sites ``n``, ``beta0``."""
    n = numpyro.sample("n", n_prior(prior, **(prior_kwargs or {})))
    beta0 = numpyro.sample("beta0", dist.LogNormal(jnp.log(beta_guess), 3.0))
    observe("beta", dist.Gamma(0.5 * n, 0.5 * n / beta0), beta)


def inv_chi2_beta(beta, *, prior: str = "gamma", prior_kwargs=None, beta_guess: float = 1.0):
    """Inverse-chi-square superstatistics: sites ``n``, ``beta0`` (the mean of beta)."""
    n = numpyro.sample("n", n_prior(prior, **(prior_kwargs or {})))
    beta0 = numpyro.sample("beta0", dist.LogNormal(jnp.log(beta_guess), 3.0))
    observe("beta", dist.InverseGamma(0.5 * n + 1.0, 0.5 * n * beta0), beta)


def lognormal_beta(beta, *, beta_guess: float = 1.0):
    """Log-normal superstatistics: sites ``mu``, ``s``; derived ``beta0``, ``n_equiv``."""
    mu = numpyro.sample("mu", dist.Normal(jnp.log(beta_guess), 3.0))
    s = numpyro.sample("s", dist.HalfNormal(3.0))
    numpyro.deterministic("beta0", jnp.exp(mu + 0.5 * s**2))
    numpyro.deterministic("n_equiv", 2.0 / jnp.expm1(s**2))
    observe("beta", dist.LogNormal(mu, s), beta)


class _TruncatedPower(dist.Distribution):
    arg_constraints = {"k": dist.constraints.positive}

    def __init__(self, k, bmax, *, validate_args=None):
        self.k, self.bmax = k, bmax
        super().__init__(batch_shape=jnp.shape(k), validate_args=validate_args)

    @dist.constraints.dependent_property(is_discrete=False, event_dim=0)
    def support(self):
        return dist.constraints.interval(0.0, self.bmax)

    def log_prob(self, b):
        return jnp.log(self.k) + (self.k - 1.0) * jnp.log(b) - self.k * jnp.log(self.bmax)


def small_beta_power_law(beta, *, beta_max: float):
    """Eq. (17) below ``beta_max``: sites ``k``, ``sigma = k + 1/2``, ``n = 2 sigma - 1``."""
    k = numpyro.sample("k", dist.Gamma(2.0, 1.0))
    sigma = numpyro.deterministic("sigma", k + 0.5)
    numpyro.deterministic("n", 2.0 * sigma - 1.0)
    observe("beta", _TruncatedPower(k, beta_max), beta)


for _m, _h in (
    (chi2_beta, ("n", "beta0")),
    (inv_chi2_beta, ("n", "beta0")),
    (lognormal_beta, ("beta0", "n_equiv")),
):
    _m.support = "positive"
    _m.headline = _h
small_beta_power_law.support = "tail"
small_beta_power_law.headline = ("sigma",)
