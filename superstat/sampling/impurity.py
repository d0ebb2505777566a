r"""Population dynamics of the impurity's stationary law (docs/theory.md §4.5).

The impurity limit of Ben-Naim & Krapivsky (seed Eq. (3), Appendix B;
closed forms in :mod:`superstat.theory.impurity`) has, for any sign of ``Q``,
the stationary law of the perpetuity ``W = U (Q W' + (1 - Q) V)``,
``U = exp(P(1-P) E)``, ``E ~ Exp(1)``, ``V`` ~ Eq. (2). Velocities are in
fluid units (the fluid has unit variance).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from superstat._precision import resolve_dtype
from superstat._validation import check_int
from superstat.theory._checks import check_range_all

__all__ = ["impurity_population"]


def impurity_population(key, P, Q, *, num=100_000, steps=400, dtype="float64"):
    """Samples of the stationary impurity velocity (fluid units), any sign of ``Q``.

    Iterates ``W <- U (Q W + (1 - Q) V)`` with ``U = exp(P(1-P) E)``, ``E ~ Exp(1)``
    and ``V`` from Eq. (2) (``V = Z_0 / sqrt(Z_1^2 + Z_2^2 + Z_3^2)``), starting from ``W = V``.
    The chain contracts by ``|Q| E[U] = |Q|/(1 - P(1-P))`` per step in mean, so
    ``steps`` of a few hundred reach stationarity for ``|Q| < 0.97``.
    ``P, Q`` as in :func:`superstat.theory.impurity_PQ` (seed Eq. (B1)); the
    density of the samples is Eq. (3) for ``Q >= 0``
    (:func:`superstat.theory.impurity_pdf`), and their ``c^-4`` tail amplitude is
    :func:`superstat.theory.impurity_tail_amplitude` (docs/theory.md §4.5).

    Example::

        >>> import jax
        >>> w = impurity_population(jax.random.key(0), 0.025, -0.95, num=1000, steps=50)
        >>> w.shape
        (1000,)
    """
    check_int("num", num, 1)
    check_int("steps", steps, 1)
    check_range_all("P", P, 0.0, 0.5)
    check_range_all("Q", Q, -1.0, 1.0)
    dt = resolve_dtype(dtype)
    Pp = P * (1.0 - P)

    def draw_v(k):
        z = jax.random.normal(k, (4, num), dt)
        return z[0] / jnp.sqrt(z[1] ** 2 + z[2] ** 2 + z[3] ** 2)

    k0, key = jax.random.split(key)
    W0 = draw_v(k0)

    def body(i, W):
        ke, kv = jax.random.split(jax.random.fold_in(key, i))
        U = jnp.exp(Pp * jax.random.exponential(ke, (num,), dt))
        return U * (Q * W + (1.0 - Q) * draw_v(kv))

    return jax.lax.fori_loop(0, steps, body, W0)
