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
    "tail_scale",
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


Y_SWITCH = 0.97  # y = b / (b + xmin^2) above which the complement form is used
_DIRECT_TERMS = 1024
_COMPLEMENT_TERMS = 256


def _cum_terms(ratio):
    """``[1, r_0, r_0 r_1, ...]`` along the last axis (the terms of a hypergeometric series)."""
    ones = jnp.ones(ratio.shape[:-1] + (1,), ratio.dtype)
    return jnp.concatenate([ones, jnp.cumprod(ratio[..., :-1], axis=-1)], -1)


def lorentzian_tail_log_norm(sigma, b, xmin):
    r"""``log int_xmin^inf (1 + x^2/b)^-sigma dx`` for ``sigma > 1/2``, any ``b > 0``.

    With ``x = sqrt(b) tan(phi)`` and ``w = cos^2(phi)`` the integral is
    ``(sqrt(b)/2) B(y; sigma - 1/2, 1/2)``, the incomplete beta function at
    ``y = b / (b + xmin^2)`` in ``(0, 1)``. Two exact forms, each a series of
    positive terms (superstat.inference._stage1_numpy states the error bounds):

    - ``y <= 0.97``: ``y^(sigma - 1/2) / (2 sigma - 1) 2F1(1/2, sigma - 1/2; sigma + 1/2; y)``
      (1024 terms, ratio below ``y``; for ``b <= xmin^2`` this is Pfaff's form of
      ``xmin^(1-2 sigma) b^sigma / (2 sigma - 1) 2F1(sigma, sigma - 1/2; sigma + 1/2; -b/xmin^2)``);
    - ``y > 0.97``: ``(sqrt(pi)/2) Gamma(sigma - 1/2)/Gamma(sigma)
      - sqrt(1 - y) y^(sigma - 1/2) 2F1(sigma, 1; 3/2; 1 - y)`` (256 terms, ``1 - y < 0.03``).

    Differentiable in ``sigma`` and ``b`` (each branch is evaluated on inputs
    clamped to its own domain, so the unused one adds no NaN to a gradient).
    """
    from jax.scipy.special import gammaln

    sigma = jnp.asarray(sigma)
    b = jnp.asarray(b)
    dtype = jnp.result_type(sigma, b, float)
    sigma, b = jnp.broadcast_arrays(sigma.astype(dtype), b.astype(dtype))
    x2 = jnp.asarray(xmin, dtype) ** 2
    y = b / (b + x2)
    z = x2 / (b + x2)
    comp = y > Y_SWITCH
    s = sigma[..., None]
    # direct form (y clamped to its domain)
    yd = jnp.where(comp, 0.5, y)
    j = jnp.arange(_DIRECT_TERMS, dtype=dtype)
    ratio = (0.5 + j) * (s - 0.5 + j) / ((s + 0.5 + j) * (j + 1.0)) * yd[..., None]
    log_f = jnp.log(jnp.sum(_cum_terms(ratio), axis=-1))
    k_direct = (sigma - 0.5) * jnp.log(yd) - jnp.log(2.0 * sigma - 1.0) + log_f
    # complement form (z clamped to its domain)
    zc = jnp.where(comp, z, 0.01)
    yc = 1.0 - zc
    jc = jnp.arange(_COMPLEMENT_TERMS, dtype=dtype)
    rc = (s + jc) / (1.5 + jc) * zc[..., None]
    log_g = jnp.log(jnp.sum(_cum_terms(rc), axis=-1))
    log_p = 0.5 * jnp.log(jnp.pi) - jnp.log(2.0) + gammaln(sigma - 0.5) - gammaln(sigma)
    log_c = 0.5 * jnp.log(zc) + (sigma - 0.5) * jnp.log(yc) + log_g
    rho = jnp.minimum(jnp.exp(log_c - log_p), 1.0 - jnp.finfo(dtype).eps)
    k_comp = log_p + jnp.log1p(-rho)
    return 0.5 * jnp.log(b) + jnp.where(comp, k_comp, k_direct)


class LorentzianTail(dist.Distribution):
    """``p(x) = (1 + x^2/b)^-sigma / Z`` on ``x > xmin`` (sigma > 1/2, b > 0).

    The tail of the seed's ansatz Eq. (4), (14) with its own scale ``b`` (the
    square of ``v0``): exact for Eq. (2) with ``sigma = 2``, ``b = 1``, at any
    threshold ``xmin > 0``, unlike a pure power law above ``xmin``
    (docs/theory.md §7.1). ``b`` is not bounded by ``xmin^2``: a threshold
    below the Lorentzian's own scale (``xmin < 1`` for Eq. (2), a tail fraction
    above about 0.18) needs ``b > xmin^2``.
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


def tail_scale(xmin):
    """``b = xmin^2 y / (1 - y)`` with ``y ~ Uniform(0, 1)``: the tail models' site ``y``.

    ``y = b / (b + xmin^2)`` (the argument of the normaliser's incomplete beta
    function); the uniform prior on it is proper over every ``b > 0``, with
    density ``xmin^2 / (b + xmin^2)^2`` in ``b``, and it puts half its mass on
    ``b < xmin^2``.
    """
    y = numpyro.sample("y", dist.Uniform(0.0, 1.0))
    return numpyro.deterministic("b", xmin * xmin * y / (1.0 - y))


def lorentzian_tail(x, *, xmin: float):
    """Truncated Lorentzian tail of the speeds above ``xmin``: sites ``sigma``, ``b``.

    ``m = 2 sigma - 1 ~ Gamma(2, 0.1)``; ``b = xmin^2 y / (1 - y)``,
    ``y ~ Uniform(0, 1)`` (:func:`tail_scale`: every ``b > 0``).
    """
    m = numpyro.sample("m", dist.Gamma(2.0, 0.1))
    sigma = numpyro.deterministic("sigma", 0.5 * (m + 1.0))
    b = tail_scale(xmin)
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
