"""The pure one-dimensional inelastic Maxwell gas: scaling state and cooling (docs/theory.md §2).

Units: ``t`` counts collisions per particle (each particle collides at Poisson
rate 1); ``T = <v^2>`` (unit mass, 1D); ``c = v / sqrt(T)`` is the scaled
velocity. ``r`` in [0, 1] is the restitution coefficient; ``p = (1 - r)/2``,
``q = 1 - p`` are the post-collision weights ``v' = p v_i + q v_j``.
"""

from __future__ import annotations

import math

import jax.numpy as jnp

from superstat.theory._checks import check_finite_all, check_range_all

__all__ = [
    "scaling_pdf",
    "scaling_logpdf",
    "scaling_cf",
    "temperature_decay_rate",
    "temperature",
    "flatness",
]


def scaling_logpdf(c):
    """Log of the scaling solution Eq. (2) at unit variance: ``P(c) = (2/pi) (1 + c^2)^-2``.

    Baldassarri, Marconi & Puglisi (2002); Ernst & Brito (2002). The same for
    every ``r < 1``. Variance 1, ``<|c|> = 2/pi``, tail ``~ c^-4``.
    """
    c = jnp.asarray(c, dtype=jnp.result_type(float, c))
    return math.log(2.0 / math.pi) - 2.0 * jnp.log1p(c * c)


def scaling_pdf(c):
    """Scaling solution Eq. (2) at unit variance, ``(2/pi) (1 + c^2)^-2``.

    Example::

        >>> import math
        >>> math.isclose(float(scaling_pdf(0.0)), 2 / math.pi)
        True
    """
    return jnp.exp(scaling_logpdf(c))


def scaling_cf(k):
    """Characteristic function of Eq. (2): ``(1 + |k|) exp(-|k|)``."""
    k = jnp.abs(jnp.asarray(k, dtype=jnp.result_type(float, k)))
    return (1.0 + k) * jnp.exp(-k)


def temperature_decay_rate(r):
    """Decay rate of ``T`` per collision per particle: ``(1 - r^2)/2``;
    ``T(t) = T0 exp(-rate t)``."""
    check_range_all("r", r, 0.0, 1.0)
    r = jnp.asarray(r, dtype=jnp.result_type(float, r))
    return (1.0 - r * r) / 2.0


def temperature(t, r, T0=1.0):
    """Haff's law of the Maxwell gas, ``T(t) = T0 exp(-(1 - r^2) t / 2)`` (t: collisions per
    particle)."""
    check_range_all("t", t, 0.0, None)
    return T0 * jnp.exp(-temperature_decay_rate(r) * jnp.asarray(t))


def flatness(t, r, K0=3.0):
    """Flatness ``K = <c^4>/<c^2>^2`` of the infinite-N Maxwell gas at time ``t``.

    ``K(t) = (K0 + 3) exp((1 - r^2)^2 t / 8) - 3`` (t: collisions per particle;
    ``K0`` the initial flatness, 3 for a Gaussian). Derivation: with
    ``a = (1 - r^2)/2``, ``dK/dt = (a^2/2)(K + 3)``. It grows without bound even
    though the scaling state Eq. (2) has an infinite fourth moment: the
    approach to Eq. (2) is not uniform in ``c``. A sample of N particles
    caps the measured flatness at N.
    """
    check_range_all("t", t, 0.0, None)
    check_range_all("r", r, 0.0, 1.0)
    check_finite_all("K0", K0)
    a = (1.0 - jnp.asarray(r) ** 2) / 2.0
    return (K0 + 3.0) * jnp.exp(a * a * jnp.asarray(t) / 2.0) - 3.0
