"""Tail exponent sigma: a power law above a threshold, and the generalised Lorentzian.

The seed paper's ansatz, Eq. (4) and (14): ``P(v) ~ (1 + (v/v0)^2)^-sigma``,
whose tail is ``P(v) ~ v^(-2 sigma)``. The fixed-point argument Eq. (13)-(18)
ties sigma to Beck's n by ``n = 2 sigma - 1``.

- :func:`power_law_tail`: the speeds x = |v| above a threshold xmin follow a
  Pareto law ``p(x) = a xmin^a x^-(a+1)``, ``a = 2 sigma - 1`` (so the density
  falls like x^(-2 sigma)). Only the tail enters, so sigma is not dragged by
  the bulk. The threshold is chosen by :func:`superstat.inference.tail_data`
  (documented rule, O(N log N)). Prior ``a ~ Gamma(2, 0.5)`` (mean 4), i.e.
  sigma > 1/2 (normalisability) and no upper bound.
- :func:`generalised_lorentzian`: ``P(v) = (1 + (v/v0)^2)^-sigma / Z`` over
  the whole range; it is the Student-t with ``2 sigma - 1`` degrees of freedom
  and scale ``v0 / sqrt(2 sigma - 1)``. Prior ``2 sigma - 1 ~ Gamma(2, 0.1)``.

Units: v and xmin, v0 in the units of the data.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpyro
import numpyro.distributions as dist

from models._obs import observe

__all__ = ["power_law_tail", "generalised_lorentzian", "ParetoTail"]


class ParetoTail(dist.Distribution):
    """p(x) = a xmin^a x^-(a+1) on x > xmin (a > 0)."""

    arg_constraints = {"a": dist.constraints.positive}

    def __init__(self, a, xmin, *, validate_args=None):
        self.a, self.xmin = a, xmin
        super().__init__(batch_shape=jnp.shape(a), validate_args=validate_args)

    @dist.constraints.dependent_property(is_discrete=False, event_dim=0)
    def support(self):
        return dist.constraints.greater_than(self.xmin)

    def log_prob(self, x):
        return jnp.log(self.a) + self.a * jnp.log(self.xmin) - (self.a + 1.0) * jnp.log(x)

    def sample(self, key, sample_shape=()):
        import jax

        u = jax.random.uniform(key, sample_shape + self.batch_shape)
        return self.xmin * u ** (-1.0 / self.a)


def power_law_tail(x, *, xmin: float):
    """Pareto tail of the speeds above ``xmin``: sites ``a`` and ``sigma = (a+1)/2``."""
    a = numpyro.sample("a", dist.Gamma(2.0, 0.5))
    numpyro.deterministic("sigma", 0.5 * (a + 1.0))
    observe("x", ParetoTail(a, xmin), x)


power_law_tail.support = "tail"
power_law_tail.headline = ("sigma",)


def generalised_lorentzian(v, *, scale_guess: float = 1.0):
    """(1 + (v/v0)^2)^-sigma over the whole range: sites ``sigma``, ``v0``."""
    m = numpyro.sample("m", dist.Gamma(2.0, 0.1))  # m = 2 sigma - 1
    log_scale = numpyro.sample("log_scale", dist.Normal(jnp.log(scale_guess), 3.0))
    scale = jnp.exp(log_scale)
    numpyro.deterministic("sigma", 0.5 * (m + 1.0))
    numpyro.deterministic("v0", scale * jnp.sqrt(m))
    observe("v", dist.StudentT(m, 0.0, scale), v)


generalised_lorentzian.support = "real"
generalised_lorentzian.headline = ("sigma", "v0")
