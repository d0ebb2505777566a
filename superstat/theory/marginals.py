"""Closed-form superstatistical marginals: Student-t (seed Eq. (12)) and K0 (Eq. (20)).

Conventions: ``v`` is a velocity in the same units as ``1/sqrt(beta)``
(``H = v^2/2``); ``beta0`` is the mean inverse temperature of the chi-square
law, seed Eq. (10). docs/theory.md §5.2.

Parameter conversions (tail exponent ``sigma`` of ``P ~ |v|^(-2 sigma)``):
``sigma = (n + 1)/2``, ``n = 2 sigma - 1``, Tsallis ``q = 1 + 2/(n + 1)`` and the
width ``v0 = sqrt(n / beta0)`` of Eq. (12)'s ``(1 + (v/v0)^2)^(-sigma)``.
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

from superstat._validation import is_concrete
from superstat.theory._checks import check_positive_all, check_range_all
from superstat.theory._special import log_gamma_ratio_half, log_k0

__all__ = [
    "beck_marginal_logpdf",
    "beck_marginal_pdf",
    "k0_marginal_logpdf",
    "k0_marginal_pdf",
    "sigma_from_n",
    "n_from_sigma",
    "tsallis_q",
    "n_from_tsallis_q",
    "v0_from_beta0",
    "beta0_from_v0",
]


def _check_n(n):
    # n > 0 <=> sigma > 1/2; at sigma = 1/2 the marginal (1+v^2)^(-1/2) is not normalisable.
    try:
        check_positive_all("n", n)
    except ValueError as exc:
        raise ValueError(
            f"{exc}; n = 2 sigma - 1 must be > 0 because P(v) ~ |v|^(-2 sigma) is not "
            "normalisable for sigma <= 1/2"
        ) from None


def sigma_from_n(n):
    """Tail exponent ``sigma = (n + 1)/2`` of ``P(v) ~ |v|^(-2 sigma)`` (seed Eq. (12), (14))."""
    _check_n(n)
    return (jnp.asarray(n) + 1.0) / 2.0


def n_from_sigma(sigma):
    """Degrees of freedom ``n = 2 sigma - 1``; ``sigma > 1/2`` (normalisable)."""
    try:
        check_range_all("sigma", sigma, 0.5, None, lo_open=True)
    except ValueError as exc:
        raise ValueError(
            f"{exc}; P(v) ~ |v|^(-2 sigma) is not normalisable for sigma <= 1/2"
        ) from None
    return 2.0 * jnp.asarray(sigma) - 1.0


def tsallis_q(n):
    """Tsallis entropic index ``q = 1 + 2/(n + 1)`` (docs/theory.md §5.2)."""
    _check_n(n)
    return 1.0 + 2.0 / (jnp.asarray(n) + 1.0)


def n_from_tsallis_q(q_tsallis):
    """Inverse of :func:`tsallis_q`: ``n = 2/(q - 1) - 1``, valid for ``1 < q < 3``.

    The parameter is named ``q_tsallis`` because ``q`` elsewhere in the library is a
    tail fraction (the share of largest speeds a tail fit uses).
    """
    check_range_all("q_tsallis", q_tsallis, 1.0, 3.0, lo_open=True, hi_open=True)
    return 2.0 / (jnp.asarray(q_tsallis) - 1.0) - 1.0


def v0_from_beta0(n, beta0):
    """Width of Eq. (12): ``(1 + beta0 v^2/n) = (1 + (v/v0)^2)`` gives ``v0 = sqrt(n/beta0)``."""
    _check_n(n)
    check_positive_all("beta0", beta0)
    return jnp.sqrt(jnp.asarray(n) / jnp.asarray(beta0))


def beta0_from_v0(n, v0):
    """Inverse of :func:`v0_from_beta0`: ``beta0 = n / v0^2``."""
    _check_n(n)
    check_positive_all("v0", v0)
    return jnp.asarray(n) / jnp.asarray(v0) ** 2


def beck_marginal_logpdf(v, n, beta0=1.0):
    r"""Log of the chi-square superstatistical marginal, seed Eq. (11)-(12).

    .. math:: P(v) = \int_0^\infty \sqrt{\beta/2\pi}\, e^{-\beta v^2/2} f_{\chi^2}(\beta)\, d\beta
              = C_n \left(1 + \frac{\beta_0 v^2}{n}\right)^{-(n+1)/2},\quad
              C_n = \frac{\Gamma((n+1)/2)}{\Gamma(n/2)}\sqrt{\frac{\beta_0}{\pi n}}

    a Student-t with ``n`` degrees of freedom and scale ``1/sqrt(beta0)``.
    ``n = 3, beta0 = 3`` is the inelastic Maxwell scaling state Eq. (2).
    Accurate for ``0 < n <= 1e300`` (``n -> inf`` is the Gaussian of variance
    ``1/beta0``; no overflow) and ``|v|`` up to ``1e150``. In float32 (a float32
    ``v``, or 64-bit mode off) ``n`` above the float32 range gives that Gaussian
    limit, and ``n`` or ``beta0`` below 1.2e-38 (or ``beta0`` above 3.4e38)
    raises ``ValueError``.

    Example::

        >>> import math
        >>> math.isclose(float(beck_marginal_pdf(0.0, 3.0, 3.0)), 2 / math.pi)
        True
    """
    _check_n(n)
    check_positive_all("beta0", beta0)
    dtype = jnp.result_type(float, v)
    _check_fits("n", n, dtype, overflow_ok=True)  # n beyond the dtype: the Gaussian limit
    _check_fits("beta0", beta0, dtype)
    v = jnp.asarray(v, dtype=dtype)
    if is_concrete(n):
        n64 = np.asarray(n, dtype=np.float64)
        n = np.where(n64 > float(jnp.finfo(dtype).max), np.inf, n64)  # no overflow warning
    n = jnp.asarray(n, dtype=dtype)
    beta0 = jnp.asarray(beta0, dtype=dtype)
    gauss_limit = jnp.isinf(n)  # only a concrete n > max of the dtype (checked above) gets here
    n_ = jnp.where(gauss_limit, 1.0, n)
    log_b = jnp.log(beta0)
    log_c = log_gamma_ratio_half(n_ / 2.0) + 0.5 * (log_b - math.log(math.pi) - jnp.log(n_))
    # log1p(beta0 v^2 / n), also where beta0 v^2 / n overflows (large |v|, tiny n):
    # then it is log(beta0/n) + 2 log|v| + log1p(n / (beta0 v^2))
    av = jnp.abs(v)
    u_big = log_b - jnp.log(n_) + 2.0 * jnp.log(jnp.where(av > 0, av, 1.0))
    big = u_big > 0.5 * math.log(float(jnp.finfo(dtype).max))
    v_s = jnp.where(big, 0.0, v)
    u_s = jnp.where(big, u_big, 0.0)
    # (n + 1)/2 log1p(z) = (beta0 v^2 / 2)(1 + 1/n) log1p(z)/z: no underflow of z for huge n
    bv2 = beta0 * v_s * v_s
    z = bv2 / n_
    small = z < 1e-4
    z_l = jnp.where(small, 1.0, z)
    ratio = jnp.where(small, 1.0 - z / 2.0 + z * z / 3.0 - z**3 / 4.0, jnp.log1p(z_l) / z_l)
    direct = 0.5 * bv2 * (1.0 + 1.0 / n_) * ratio
    asym = 0.5 * (n_ + 1.0) * (u_s + jnp.log1p(jnp.exp(-u_s)))
    student = log_c - jnp.where(big, asym, direct)
    gauss = 0.5 * (log_b - math.log(2.0 * math.pi)) - 0.5 * beta0 * v * v
    return jnp.where(gauss_limit, gauss, student)


def _check_fits(name, value, dtype, *, overflow_ok=False):
    """A concrete positive ``value`` must not underflow (nor, unless allowed, overflow)
    ``dtype``."""
    if not is_concrete(value):
        return
    x = np.asarray(value, dtype=np.float64)
    fi = np.finfo(np.dtype(dtype))
    low = np.any(x < float(fi.tiny))
    high = (not overflow_ok) and np.any(x > float(fi.max))
    if low or high:
        bad = float(np.min(x)) if low else float(np.max(x))
        rng = (f">= {float(fi.tiny):g}" if overflow_ok
               else f"in [{float(fi.tiny):g}, {float(fi.max):g}]")
        raise ValueError(
            f"{name} must be {rng} in {np.dtype(dtype).name}, "
            f"got {bad!r}; pass float64 values (superstat.enable_x64()) for a wider range"
        )


def beck_marginal_pdf(v, n, beta0=1.0):
    """``exp`` of :func:`beck_marginal_logpdf` (seed Eq. (12), normalised)."""
    return jnp.exp(beck_marginal_logpdf(v, n, beta0))


def k0_marginal_logpdf(v, beta0):
    r"""Log of the normalised K0 marginal, seed Eq. (19)-(20).

    For ``P(beta) ~ beta^(-3/2) exp(-beta0/beta)`` (a Gaussian ``v_rel``, Eq. (19)),

    .. math:: P(v) = \frac{a}{\pi} K_0(a|v|),\qquad a = \sqrt{2\beta_0},

    the density of a product of two independent centred Gaussians; variance
    ``1/a^2``, flatness 9, tail ``~ exp(-a|v|)/sqrt(|v|)``. ``+inf`` at ``v = 0``
    (logarithmic singularity). Uses the exponentially scaled Bessel function,
    so ``|v|`` up to ``1e300`` gives finite logs.
    """
    check_positive_all("beta0", beta0)
    v = jnp.asarray(v, dtype=jnp.result_type(float, v))
    a = jnp.sqrt(2.0 * jnp.asarray(beta0, dtype=v.dtype))
    return jnp.log(a / math.pi) + log_k0(a * jnp.abs(v))


def k0_marginal_pdf(v, beta0):
    """``exp`` of :func:`k0_marginal_logpdf`: ``(a/pi) K0(a|v|)``, ``a = sqrt(2 beta0)``."""
    return jnp.exp(k0_marginal_logpdf(v, beta0))
