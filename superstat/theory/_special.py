"""Special functions the theory needs, written in JAX so they trace and differentiate.

* :func:`k0e` -- the exponentially scaled modified Bessel function
  ``exp(x) K0(x)``; :func:`log_k0` -- ``log K0(x)`` for all ``x > 0`` without
  underflow (``K0(700)`` is below the smallest float64).
* :func:`log_gamma_ratio_half` -- ``lgamma(x + 1/2) - lgamma(x)`` accurate for
  ``x`` up to ``1e300`` (the plain difference loses all digits at ``x ~ 1e8``).
* :func:`lgamma_stirling_remainder` -- ``lgamma(x) - [(x - 1/2) log x - x + log(2 pi)/2]``.
* :func:`interp_uniform_cubic` -- cubic (Catmull-Rom) interpolation on a uniform grid.

Method for ``K0`` (a new fit, not copied code): for ``x <= 2`` the convergent series
``K0(x) = -(log(x/2) + gamma_E) I0(x) + sum_k H_k (x^2/4)^k / (k!)^2``
(Abramowitz & Stegun 9.6.13), 16 terms; for ``x > 2``
``k0e(x) = sqrt(pi / (2 x)) h(t)``, ``t = 4/x - 1``, with ``h`` a Chebyshev series
whose coefficients were computed here by interpolating ``h`` at 31 Chebyshev
nodes with mpmath at 40 digits (relative error below 5e-16 on ``[2, 1e12]``
against ``scipy.special.k0e``; see ``tests/theory/test_theory_special.py``).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
from jax.scipy.special import i0e

__all__ = [
    "k0e",
    "log_k0",
    "log_gamma_ratio_half",
    "lgamma_stirling_remainder",
    "interp_uniform_cubic",
    "safe_where",
]

_EULER_GAMMA = 0.57721566490153286061

# Chebyshev coefficients of h(t) = sqrt(2x/pi) exp(x) K0(x), x = 4/(t+1), t in [-1, 1].
_K0E_CHEB = np.array(
    [
        0.9735400764300368,
        -0.02509195450338081,
        0.0012525861146772193,
        -0.00010252457224451742,
        1.1130340992367562e-05,
        -1.4615294507429678e-06,
        2.2075978855319634e-07,
        -3.718532935142939e-08,
        6.841089366293377e-09,
        -1.3544365764715988e-09,
        2.8543500586874657e-10,
        -6.349157810923372e-11,
        1.480833144458278e-11,
        -3.602127949377824e-12,
        9.098601493874978e-13,
        -2.3777733246760496e-13,
        6.409319528042691e-14,
        -1.7772984923931817e-14,
        5.058649134722706e-15,
        -1.4749641154258337e-15,
        4.397984379709631e-16,
        -1.3390347034392344e-16,
        4.157291122879217e-17,
        -1.3145790354313457e-17,
        4.2291321068439765e-18,
        -1.382864859800939e-18,
        4.5917622673211135e-19,
    ]
)

# Series coefficients H_k / (k!)^2 for k = 0..16 (H_0 = 0).
_K0_SERIES = np.array(
    [sum(1.0 / j for j in range(1, k + 1)) / math.factorial(k) ** 2 for k in range(17)]
)


def safe_where(cond, x, fallback):
    """``where(cond, x, fallback)`` helper: replace ``x`` by a harmless value off ``cond``.

    Used as the inner half of the double-``where`` idiom, so that the branch not
    taken never produces NaN gradients.
    """
    return jnp.where(cond, x, fallback)


def _chebval(t, coeffs):
    # Clenshaw recurrence, unrolled over a static coefficient list.
    b1 = jnp.zeros_like(t)
    b2 = jnp.zeros_like(t)
    for c in coeffs[:0:-1]:
        b1, b2 = 2.0 * t * b1 - b2 + c, b1
    return t * b1 - b2 + coeffs[0]


def _k0_small(x):
    # x in (0, 2]
    y = x * x / 4.0
    s = jnp.zeros_like(x)
    for c in _K0_SERIES[::-1]:
        s = s * y + c
    i0 = i0e(x) * jnp.exp(x)
    return -(jnp.log(x / 2.0) + _EULER_GAMMA) * i0 + s


def _k0e_large(x):
    # x >= 2
    t = 4.0 / x - 1.0
    return jnp.sqrt(jnp.pi / (2.0 * x)) * _chebval(t, _K0E_CHEB)


def k0e(x):
    """Exponentially scaled modified Bessel function of the second kind, ``exp(x) K0(x)``.

    Defined for ``x > 0`` (``+inf`` at ``x = 0``, NaN for ``x < 0``). Relative
    accuracy about 1e-15 in float64. Differentiable: ``d/dx K0 = -K1``.

    Example::

        >>> float(k0e(1.0))  # doctest: +ELLIPSIS
        1.1444630798...
    """
    x = jnp.asarray(x, dtype=jnp.result_type(float, x))
    small = x <= 2.0
    xs = safe_where(small & (x > 0), x, 1.0)
    xl = safe_where(small, 2.0, x)
    out = jnp.where(small, _k0_small(xs) * jnp.exp(xs), _k0e_large(xl))
    out = jnp.where(x == 0, jnp.inf, out)
    return jnp.where(x < 0, jnp.nan, out)


def log_k0(x):
    """``log K0(x)`` for ``x > 0``, accurate where ``K0`` itself under/overflows.

    ``log K0(x) = log k0e(x) - x``; ``+inf`` at ``x = 0``.
    """
    x = jnp.asarray(x, dtype=jnp.result_type(float, x))
    return jnp.log(k0e(x)) - x


def lgamma_stirling_remainder(x):
    """``lgamma(x) - [(x - 1/2) log x - x + log(2 pi)/2]`` for ``x > 0``.

    Stirling's series (7 terms) for ``x >= 8``, the direct difference below.
    Accurate to about 1e-16 absolute for ``x >= 8``.
    """
    x = jnp.asarray(x, dtype=jnp.result_type(float, x))
    big = x >= 8.0
    xb = safe_where(big, x, 8.0)
    z = 1.0 / (xb * xb)
    series = (1.0 / xb) * (
        1.0 / 12.0
        + z
        * (
            -1.0 / 360.0
            + z
            * (
                1.0 / 1260.0
                + z * (-1.0 / 1680.0 + z * (1.0 / 1188.0 + z * (-691.0 / 360360.0 + z / 156.0)))
            )
        )
    )
    xs = safe_where(big, 1.0, x)
    direct = jax.scipy.special.gammaln(xs) - (
        (xs - 0.5) * jnp.log(xs) - xs + 0.5 * math.log(2 * math.pi)
    )
    return jnp.where(big, series, direct)


def log_gamma_ratio_half(x):
    """``lgamma(x + 1/2) - lgamma(x)`` for ``x > 0``, stable for huge ``x``.

    For ``x >= 8`` uses ``x log1p(1/(2x)) - 1/2 + log(x)/2`` plus the difference of
    Stirling remainders (tends to ``log(x)/2 - 1/(8x)``); below, ``gammaln`` directly.
    """
    x = jnp.asarray(x, dtype=jnp.result_type(float, x))
    big = x >= 8.0
    xb = safe_where(big, x, 8.0)
    h = 0.5 / xb
    # x*log1p(h) - 1/2 = x*(log1p(h) - h); log1p(h) - h computed by series for tiny h
    lp = jnp.where(h < 1e-4, -h * h / 2 + h**3 / 3 - h**4 / 4 + h**5 / 5, jnp.log1p(h) - h)
    asym = (
        xb * lp
        + 0.5 * jnp.log(xb)
        + lgamma_stirling_remainder(xb + 0.5)
        - lgamma_stirling_remainder(xb)
    )
    xs = safe_where(big, 1.0, x)
    direct = jax.scipy.special.gammaln(xs + 0.5) - jax.scipy.special.gammaln(xs)
    return jnp.where(big, asym, direct)


def interp_uniform_cubic(x, x0, h, values, *, left=None, right=None):
    """Cubic (Catmull-Rom) interpolation of ``values`` given at ``x0 + h * i``.

    ``x`` may have any shape. Outside the grid, ``left`` / ``right`` (arrays or
    scalars) are returned if given, else the end values. Error ``O(h^4)`` for
    smooth data.
    """
    values = jnp.asarray(values)
    m = values.shape[-1]
    u = (x - x0) / h
    i = jnp.clip(jnp.floor(u).astype(jnp.int32), 1, m - 3)
    t = u - i
    p0 = values[i - 1]
    p1 = values[i]
    p2 = values[i + 1]
    p3 = values[i + 2]
    out = p1 + 0.5 * t * (
        p2 - p0 + t * (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3 + t * (3.0 * (p1 - p2) + p3 - p0))
    )
    # first and last interval: fall back to the clipped stencil (still cubic) -- fine for
    # smooth data
    lo = values[0] if left is None else left
    hi = values[-1] if right is None else right
    out = jnp.where(u < 0, lo, out)
    return jnp.where(u > m - 1, hi, out)
