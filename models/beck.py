"""Velocity models over the whole range: Beck's marginal (Student-t) and a Gaussian.

Beck marginal, Eq. (11)-(12) of the seed paper: averaging a Gaussian of inverse
temperature beta over the chi-square law Eq. (10) (n degrees of freedom, mean
beta0) gives

    P(v) = C_n (1 + beta0 v^2 / n)^(-(n+1)/2),

a Student-t with n degrees of freedom and scale 1/sqrt(beta0). n = 3,
beta0 = 3 is Eq. (2), the scaling solution of the 1D inelastic Maxwell gas in
units where the temperature <c^2> = 1.

Units: v in whatever units the data carry (for scaled velocities c = v/v0(t),
unit temperature), beta0 in inverse units of v^2.

Priors: n from :func:`models.priors.n_prior` (``"gamma"`` or ``"pc"``);
``log(1/sqrt(beta0)) ~ Normal(log(scale_guess), 3)``, essentially flat over
any plausible range.

Example:
    >>> from superstat.inference import fit
    >>> # res = fit(beck_marginal, v, seed=0)   # posterior of "n" and "beta0"
"""

from __future__ import annotations

import jax.numpy as jnp
import numpyro
import numpyro.distributions as dist

from .observations import observe
from .priors import n_prior

__all__ = ["beck_marginal", "gaussian"]


def beck_marginal(v, *, prior: str = "gamma", prior_kwargs=None, scale_guess: float = 1.0):
    """Student-t model of Eq. (12): sites ``n``, ``beta0`` (and ``log_scale``)."""
    n = numpyro.sample("n", n_prior(prior, **(prior_kwargs or {})))
    log_scale = numpyro.sample("log_scale", dist.Normal(jnp.log(scale_guess), 3.0))
    scale = jnp.exp(log_scale)
    numpyro.deterministic("beta0", scale**-2)
    observe("v", dist.StudentT(n, 0.0, scale), v)


beck_marginal.support = "real"
beck_marginal.headline = ("n", "beta0")


def gaussian(v, *, scale_guess: float = 1.0):
    """Gaussian model (beta fixed, the n -> infinity limit): site ``beta0``."""
    log_scale = numpyro.sample("log_scale", dist.Normal(jnp.log(scale_guess), 3.0))
    scale = jnp.exp(log_scale)
    numpyro.deterministic("beta0", scale**-2)
    observe("v", dist.Normal(0.0, scale), v)


gaussian.support = "real"
gaussian.headline = ("beta0",)
