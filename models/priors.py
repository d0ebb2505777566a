"""Priors for Beck's degrees of freedom n (the Student-t / chi-square n).

Two priors are offered, and :func:`superstat.inference.prior_sensitivity`
shows how much the choice moves the answer:

- ``"gamma"``: n ~ Gamma(2, rate 0.1), mean 20, the prior of Juarez & Steel
  (2010) for Student-t degrees of freedom; support n > 0.
- ``"pc"``: the penalised-complexity prior of Simpson et al., Statist. Sci. 32,
  1 (2017), Sec. 4.2: the distance of the unit-variance Student-t with n
  degrees of freedom from the Gaussian base model,
  ``d(n) = sqrt(2 KL(t_n || N(0, 1)))``, gets an exponential prior with rate
  ``lam``. ``lam`` is set by the user's tail statement
  ``P(n < u) = alpha`` (default u = 5, alpha = 0.5): ``lam = -log(alpha)/d(u)``.
  Support n > 2 (the unit-variance t needs a finite variance), so this prior
  cannot describe n <= 2. d(n) is computed in
  closed form (Student-t entropy), so it is exact and differentiable.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import numpyro.distributions as dist
from numpyro.distributions import constraints

from superstat._validation import check_range

__all__ = ["n_prior", "PCStudentTDof", "pc_distance", "PRIORS"]

PRIORS = ("gamma", "pc")

_N_MIN = 2.0


def _kl_t_normal(n):
    """KL(unit-variance t_n || N(0, 1)) in closed form, n > 2.

    KL = log(2 pi e)/2 - H(t_n), with the Student-t entropy
    H = (n+1)/2 [psi((n+1)/2) - psi(n/2)] + log(sqrt(n) B(n/2, 1/2)) + log s,
    s = sqrt((n-2)/n) the scale of the unit-variance t_n (E x^2 = 1 exactly).
    """
    from jax.scipy.special import betaln, digamma

    h = (
        0.5 * (n + 1.0) * (digamma(0.5 * (n + 1.0)) - digamma(0.5 * n))
        + 0.5 * jnp.log(n)
        + betaln(0.5 * n, 0.5)
        + 0.5 * jnp.log((n - 2.0) / n)
    )
    return jnp.maximum(0.5 * jnp.log(2.0 * jnp.pi * jnp.e) - h, 0.0)


def _pc_distance_np(n: float) -> float:
    """d(n) in numpy (concrete n), so that it never enters a JAX trace."""
    from scipy.special import betaln, digamma

    h = (
        0.5 * (n + 1.0) * (digamma(0.5 * (n + 1.0)) - digamma(0.5 * n))
        + 0.5 * np.log(n)
        + betaln(0.5 * n, 0.5)
        + 0.5 * np.log((n - 2.0) / n)
    )
    kl = max(0.5 * np.log(2.0 * np.pi * np.e) - h, 0.0)
    return float(np.sqrt(2.0 * kl + 1e-30))


def pc_distance(n):
    """d(n) = sqrt(2 KL(unit-variance t_n || N(0, 1))), n > 2 (closed form)."""
    n = jnp.asarray(n, dtype=jnp.result_type(float))
    return jnp.sqrt(2.0 * _kl_t_normal(n) + 1e-30)


class PCStudentTDof(dist.Distribution):
    """Penalised-complexity prior for Student-t degrees of freedom, support n > 2.

    Example:
        >>> p = PCStudentTDof(u=5.0, alpha=0.5)
        >>> float(p.cdf_below(5.0))  # P(n < 5)
        0.5
    """

    arg_constraints = {}
    support = constraints.greater_than(_N_MIN)
    reparametrized_params = []

    def __init__(self, u: float = 5.0, alpha: float = 0.5, *, validate_args=None):
        u = check_range("u", u, 2.0, None, lo_open=True)
        alpha = check_range("alpha", alpha, 0.0, 1.0, lo_open=True, hi_open=True)
        self.u, self.alpha = float(u), float(alpha)
        self.lam = float(-np.log(alpha) / _pc_distance_np(u))
        super().__init__(batch_shape=(), event_shape=(), validate_args=validate_args)

    def _d(self, n):
        return pc_distance(n)

    def log_prob(self, value):
        n = jnp.maximum(value, _N_MIN + 1e-9)
        d_fn = lambda m: self._d(m)  # noqa: E731
        dd = jax.vmap(jax.grad(d_fn))(jnp.ravel(n)).reshape(jnp.shape(n))
        return jnp.log(self.lam) - self.lam * self._d(n) + jnp.log(jnp.abs(dd) + 1e-300)

    def cdf_below(self, value):
        """P(n < value) = exp(-lam d(value))."""
        return jnp.exp(-self.lam * self._d(jnp.asarray(value)))

    def sample(self, key, sample_shape=()):
        # d ~ Exponential(lam), then n = d^-1(d) by bisection in log(n - 2)
        e = jax.random.exponential(key, sample_shape) / self.lam
        lo = jnp.full(jnp.shape(e), jnp.log(1e-8))
        hi = jnp.full(jnp.shape(e), jnp.log(1e12))

        def body(_, lohi):
            lo, hi = lohi
            mid = 0.5 * (lo + hi)
            big = self._d(_N_MIN + jnp.exp(mid)) > e  # d decreases with n
            return jnp.where(big, mid, lo), jnp.where(big, hi, mid)

        lo, hi = jax.lax.fori_loop(0, 80, body, (lo, hi))
        return _N_MIN + jnp.exp(0.5 * (lo + hi))


def n_prior(name: str = "gamma", **kwargs):
    """The prior for n named ``name``: ``"gamma"`` (Gamma(2, 0.1)) or ``"pc"``."""
    if name == "gamma":
        return dist.Gamma(kwargs.get("concentration", 2.0), kwargs.get("rate", 0.1))
    if name == "pc":
        return PCStudentTDof(kwargs.get("u", 5.0), kwargs.get("alpha", 0.5))
    raise ValueError(f"prior must be one of {sorted(PRIORS)}, got {name!r}")
