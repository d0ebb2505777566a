r"""Stationary law of a Langevin equation with multiplicative noise (seed Appendix A).

``dx = -gamma x dt + sqrt(a + b x^2) dW`` (docs/theory.md §6.3; Borland,
PRE 57, 6634 (1998); Anteneodo & Tsallis, J. Math. Phys. 44, 5194 (2003)).
``t`` is the time of the SDE, ``gamma > 0`` the friction, ``a > 0`` and
``b >= 0`` the additive and multiplicative noise strengths.

Zero-flux solution of the Fokker-Planck equation:

* Ito reading: ``P(x) ~ (1 + b x^2/a)^-(1 + gamma/b)``, ``<x^2> = a/(2 gamma - b)``;
* Stratonovich: the noise-induced drift ``b x/2`` lowers the exponent to
  ``-(gamma/b + 1/2)``, ``<x^2> = a/(2 (gamma - b))``.

Both are Student-t laws: with exponent ``m``, ``n = 2m - 1`` degrees of freedom and
``beta0 = n b/a`` in :func:`superstat.theory.beck_marginal_logpdf`. ``b = 0`` is the
Ornstein-Uhlenbeck Gaussian of variance ``a/(2 gamma)`` (reached continuously).
"""

from __future__ import annotations

import math

import jax.numpy as jnp

from superstat._validation import check_choice
from superstat.theory._checks import check_positive_all, check_range_all
from superstat.theory._special import log_gamma_ratio_half

__all__ = ["appendix_a_exponent", "appendix_a_logpdf", "appendix_a_pdf", "appendix_a_second_moment"]

_READINGS = ("ito", "stratonovich")


def _check(gamma, a, b, reading):
    check_positive_all("gamma", gamma)
    check_positive_all("a", a)
    check_range_all("b", b, 0.0, None)
    check_choice("reading", reading, _READINGS)


def appendix_a_exponent(gamma, b, reading="ito"):
    """Exponent ``m`` of ``(1 + b x^2/a)^-m``: ``1 + gamma/b`` (Ito) or ``gamma/b + 1/2``
    (Stratonovich)."""
    check_positive_all("gamma", gamma)
    check_positive_all("b", b)
    check_choice("reading", reading, _READINGS)
    base = jnp.asarray(gamma) / jnp.asarray(b)
    return base + (1.0 if reading == "ito" else 0.5)


def appendix_a_logpdf(x, gamma, a, b, reading="ito"):
    """Normalised log stationary density of ``dx = -gamma x dt + sqrt(a + b x^2) dW``.

    Example (the test point of docs/theory.md §6.3, ``(1 + x^2/2)^-3``)::

        >>> import math
        >>> c = math.gamma(3) / math.gamma(2.5) / math.sqrt(2 * math.pi)
        >>> math.isclose(float(appendix_a_logpdf(1.0, 1.0, 1.0, 0.5)),
        ...              math.log(c) - 3 * math.log(1.5))
        True
    """
    _check(gamma, a, b, reading)
    x = jnp.asarray(x, dtype=jnp.result_type(float, x))
    gamma = jnp.asarray(gamma, dtype=x.dtype)
    a = jnp.asarray(a, dtype=x.dtype)
    b = jnp.asarray(b, dtype=x.dtype)
    shift = 1.0 if reading == "ito" else 0.5
    bpos = b > 0
    bs = jnp.where(bpos, b, 1.0)
    m = gamma / bs + shift
    # C = sqrt(b/(a pi)) Gamma(m)/Gamma(m - 1/2); log Gamma(m)/Gamma(m-1/2) = lgr(m - 1/2)
    log_c = 0.5 * jnp.log(bs / (a * math.pi)) + log_gamma_ratio_half(m - 0.5)
    t_law = log_c - m * jnp.log1p(bs * x * x / a)
    var0 = a / (2.0 * gamma)
    gauss = -0.5 * jnp.log(2 * math.pi * var0) - x * x / (2.0 * var0)
    return jnp.where(bpos, t_law, gauss)


def appendix_a_pdf(x, gamma, a, b, reading="ito"):
    """``exp`` of :func:`appendix_a_logpdf`."""
    return jnp.exp(appendix_a_logpdf(x, gamma, a, b, reading))


def appendix_a_second_moment(gamma, a, b, reading="ito"):
    """Stationary ``<x^2>``: ``a/(2 gamma - b)`` (Ito), ``a/(2(gamma - b))`` (Stratonovich);
    ``inf`` if not finite."""
    _check(gamma, a, b, reading)
    gamma = jnp.asarray(gamma, dtype=jnp.result_type(float, gamma))
    den = 2.0 * gamma - b if reading == "ito" else 2.0 * (gamma - b)
    return jnp.where(den > 0, a / jnp.where(den > 0, den, 1.0), jnp.inf)
