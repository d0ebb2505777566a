"""The superstatistical marginal for any density of ``beta``, by quadrature
(seed Eq. (9), (11)).

.. math::

    P(v) = \\int_0^\\infty \\sqrt{\\frac{\\beta}{2\\pi}}\\, e^{-\\beta v^2/2}
    f(\\beta)\\, d\\beta

Method: substitute ``beta = exp(u)`` and apply the trapezoidal rule on a
uniform ``u`` grid, summing in log space (``logsumexp``). For integrands
analytic in a strip around the real ``u`` axis (chi-square, inverse
chi-square, log-normal, ...) the error falls like ``exp(-2 pi d / h)``; with the
default step ``h = 0.05`` and range ``u in [-80, 80]`` the relative error is at
round-off level for ``|v|`` from 0 to ``1e6`` provided ``f`` puts its mass
inside ``beta in [1e-34, 1e34]`` and ``log f`` varies on scales of ``log beta``
much wider than ``h`` (so not for chi-square with ``n`` above a few hundred -- use
the closed form there). ``f`` can also be given by samples of ``beta``: then
``P(v)`` is the Monte Carlo average of Gaussians.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import jax.numpy as jnp
from jax.scipy.special import logsumexp

from superstat._validation import check_array, check_int, check_positive, is_concrete
from superstat.theory._checks import check_finite_all

__all__ = ["superstat_marginal_logpdf", "superstat_marginal_pdf", "log_beta_grid"]


def log_beta_grid(log_beta_min: float = -80.0, log_beta_max: float = 80.0, num: int = 3201):
    """The uniform grid in ``u = log beta`` used by the quadrature, and its step."""
    u = jnp.linspace(log_beta_min, log_beta_max, num)
    return u, (log_beta_max - log_beta_min) / (num - 1)


def superstat_marginal_logpdf(
    v,
    beta_logpdf: Callable | None = None,
    *,
    beta_samples=None,
    normalize: bool = False,
    log_beta_min: float = -80.0,
    log_beta_max: float = 80.0,
    num: int = 3201,
):
    """Log of the superstatistical marginal ``P(v)`` (seed Eq. (9), (11)), for any ``f(beta)``.

    Args:
      v: velocities (any shape), same units as ``1/sqrt(beta)``.
      beta_logpdf: callable ``beta -> log f(beta)`` (vectorised, JAX-traceable;
        parameters captured in a closure stay differentiable). Values for
        ``beta`` outside its support must be ``-inf``.
      beta_samples: instead of ``beta_logpdf``, a 1-D array of positive
        samples of ``beta``; then ``P(v) = mean_i sqrt(beta_i/2pi) exp(-beta_i v^2/2)``.
      normalize: divide by the quadrature of ``f`` itself (for an unnormalised ``f``).
      log_beta_min, log_beta_max, num: the ``log beta`` grid (static).

    Example::

        >>> from functools import partial
        >>> from superstat.theory import chi2_beta_logpdf, beck_marginal_logpdf
        >>> f = partial(chi2_beta_logpdf, n=3.0, beta0=3.0)
        >>> bool(abs(superstat_marginal_logpdf(2.0, f)
        ...          - beck_marginal_logpdf(2.0, 3.0, 3.0)) < 1e-12)
        True
    """
    if (beta_logpdf is None) == (beta_samples is None):
        raise ValueError("give exactly one of beta_logpdf (a callable) or beta_samples (an array)")
    v = jnp.asarray(v, dtype=jnp.result_type(float, v))
    if is_concrete(v):
        check_finite_all("v", v)
    half_v2 = 0.5 * v * v
    if beta_samples is not None:
        b = check_array("beta_samples", beta_samples, ndim=1)
        if is_concrete(beta_samples) and not (b > 0).all():
            raise ValueError("beta_samples must all be > 0")
        b = jnp.asarray(beta_samples, dtype=v.dtype)
        terms = 0.5 * jnp.log(b) - 0.5 * math.log(2 * math.pi) - half_v2[..., None] * b
        return logsumexp(terms, axis=-1) - math.log(b.shape[0])
    if not callable(beta_logpdf):
        raise ValueError("beta_logpdf must be a callable beta -> log f(beta)")
    check_int("num", num, 3)
    check_positive("log_beta_max - log_beta_min", log_beta_max - log_beta_min)
    u, h = log_beta_grid(log_beta_min, log_beta_max, num)
    u = u.astype(v.dtype)
    beta = jnp.exp(u)
    logf = jnp.asarray(beta_logpdf(beta), dtype=v.dtype)
    # trapezoid weights in log space: endpoints get h/2
    logw = (
        jnp.full((num,), math.log(h), dtype=v.dtype).at[jnp.array([0, num - 1])].add(-math.log(2.0))
    )
    base = logw + u + logf  # d beta = beta du
    terms = base + 0.5 * u - 0.5 * math.log(2 * math.pi) - half_v2[..., None] * beta
    out = logsumexp(terms, axis=-1)
    if normalize:
        out = out - logsumexp(base)
    return out


def superstat_marginal_pdf(v, beta_logpdf: Callable | None = None, **kwargs):
    """``exp`` of :func:`superstat_marginal_logpdf` (same arguments)."""
    return jnp.exp(superstat_marginal_logpdf(v, beta_logpdf, **kwargs))
