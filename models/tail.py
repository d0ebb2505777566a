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

from .observations import observe

__all__ = [
    "power_law_tail",
    "lorentzian_tail",
    "generalised_lorentzian",
    "ParetoTail",
    "LorentzianTail",
    "lorentzian_tail_log_norm",
]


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


_HYP_TERMS = 64


def lorentzian_tail_log_norm(sigma, b, xmin):
    r"""``log int_xmin^inf (1 + x^2/b)^-sigma dx`` for ``sigma > 1/2``, ``0 < b <= xmin^2``.

    With ``theta = b / xmin^2`` the integral is
    ``xmin^(1-2 sigma) b^sigma / (2 sigma - 1) 2F1(sigma, sigma - 1/2; sigma + 1/2; -theta)``,
    and Pfaff's transformation turns the hypergeometric function into
    ``(1 + theta)^(1/2 - sigma) 2F1(1/2, sigma - 1/2; sigma + 1/2; y)``,
    ``y = theta / (1 + theta) <= 1/2``: a series of positive terms whose ratio
    tends to ``y``, summed to 64 terms (error below ``2^-64``). Differentiable.
    """
    sigma = jnp.asarray(sigma)
    theta = b / (xmin * xmin)
    y = theta / (1.0 + theta)
    j = jnp.arange(_HYP_TERMS, dtype=jnp.result_type(sigma, float))
    sh = jnp.shape(sigma)
    jj = j.reshape((1,) * len(sh) + (-1,))
    s = sigma[..., None]
    ratio = (0.5 + jj) * (s - 0.5 + jj) / ((s + 0.5 + jj) * (jj + 1.0)) * jnp.asarray(y)[..., None]
    terms = jnp.concatenate(
        [jnp.ones(sh + (1,), ratio.dtype), jnp.cumprod(ratio, axis=-1)[..., :-1]], -1
    )
    log_f = jnp.log(jnp.sum(terms, axis=-1))
    return (
        (1.0 - 2.0 * sigma) * jnp.log(xmin)
        + sigma * jnp.log(b)
        - jnp.log(2.0 * sigma - 1.0)
        + (0.5 - sigma) * jnp.log1p(theta)
        + log_f
    )


class LorentzianTail(dist.Distribution):
    """``p(x) = (1 + x^2/b)^-sigma / Z`` on ``x > xmin`` (sigma > 1/2, 0 < b <= xmin^2).

    The tail of the seed's ansatz Eq. (4), (14) with its own scale ``b`` (the
    square of ``v0``): exact for Eq. (2) with ``sigma = 2``, ``b = 1``, at any
    threshold, unlike a pure power law above ``xmin`` (docs/theory.md §7.1).
    """

    arg_constraints = {"sigma": dist.constraints.greater_than(0.5), "b": dist.constraints.positive}

    def __init__(self, sigma, b, xmin, *, validate_args=None):
        self.sigma, self.b, self.xmin = sigma, b, xmin
        batch = jnp.broadcast_shapes(jnp.shape(sigma), jnp.shape(b))
        super().__init__(batch_shape=batch, validate_args=validate_args)

    @dist.constraints.dependent_property(is_discrete=False, event_dim=0)
    def support(self):
        return dist.constraints.greater_than(self.xmin)

    def log_prob(self, x):
        return -self.sigma * jnp.log1p(x * x / self.b) - lorentzian_tail_log_norm(
            self.sigma, self.b, self.xmin
        )


def lorentzian_tail(x, *, xmin: float):
    """Truncated Lorentzian tail of the speeds above ``xmin``: sites ``sigma``, ``b``.

    ``m = 2 sigma - 1 ~ Gamma(2, 0.1)``; ``b = theta xmin^2``, ``theta ~ Uniform(0, 1)``.
    """
    m = numpyro.sample("m", dist.Gamma(2.0, 0.1))
    sigma = numpyro.deterministic("sigma", 0.5 * (m + 1.0))
    theta = numpyro.sample("theta", dist.Uniform(0.0, 1.0))
    b = numpyro.deterministic("b", theta * xmin * xmin)
    observe("x", LorentzianTail(sigma, b, xmin), x)


lorentzian_tail.support = "tail"
lorentzian_tail.headline = ("sigma",)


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
