r"""Population dynamics of the derived map of seed Eq. (13)-(20).

Sattin's route (closed forms in :mod:`superstat.theory.derived_map`): a
velocity ``v`` goes to ``v' = sqrt(c) |v_rel| Z``, ``v_rel = v_i - v_j`` of
two independent particles and ``Z`` standard normal, with ``1/beta = c v_rel^2``
(Eq. (8), ``c = f_ab^2/gamma``).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

__all__ = ["derived_map_population_step"]


def derived_map_population_step(key, v, c_beta=0.5):
    """Population dynamics form of the map: ``v' = sqrt(c_beta) (v_i - v_j) Z``.

    ``v`` is a 1-D sample; partners ``j`` are drawn uniformly with replacement
    (``jax.random.randint``, no permutation), ``Z`` standard normal; ``c_beta`` is the
    constant ``c`` of Eq. (8), ``1/beta = c_beta v_rel^2``. One call applies the map once,
    so iterating it follows :func:`superstat.theory.derived_map_step` on samples.

    Example::

        >>> import jax
        >>> v = jax.random.normal(jax.random.key(0), (1000,))
        >>> derived_map_population_step(jax.random.key(1), v).shape
        (1000,)
    """
    k1, k2 = jax.random.split(key)
    j = jax.random.randint(k1, v.shape, 0, v.shape[0])
    z = jax.random.normal(k2, v.shape, v.dtype)
    return jnp.sqrt(c_beta) * (v - v[j]) * z
