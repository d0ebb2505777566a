"""The event stream of the exact scheme, and its conflict table's empty value.

The exact N-particle process is a stream of i.i.d. events: a fluid pair
``(i, j)``, ``i != j`` uniform, or (a scene with a passive species: the
Impurity's impurities) an impurity event ``(N + k, j)`` (passive row k, fluid
partner j) with probability
``n_imp / (N/2 + n_imp)``; time advances by ``1 / (N/2 + n_imp)`` per event
(:mod:`superstat.collisions.exact`). Kept apart so that both the state's
initialisation (:mod:`superstat.collisions.state`, which draws the first
pending event) and the step import it without importing each other.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

__all__ = ["draw_events", "SENTINEL"]

#: Empty entry of the exact scheme's conflict table (larger than any position).
SENTINEL = 2**31 - 1


def draw_events(key, cfg, size):
    """``size`` i.i.d. events of the exact stream, int32 (size, 2)."""
    n, m = cfg.n_particles, cfg.n_impurities
    ki, kj, kt, kk, kw = jax.random.split(key, 5)
    i = jax.random.randint(ki, (size,), 0, n, dtype=jnp.int32)
    j = (i + 1 + jax.random.randint(kj, (size,), 0, n - 1, dtype=jnp.int32)) % n
    if m:
        p_imp = m / (n / 2.0 + m)
        imp = jax.random.uniform(kt, (size,), jnp.float32) < p_imp
        k = jax.random.randint(kk, (size,), 0, m, dtype=jnp.int32)
        w = jax.random.randint(kw, (size,), 0, n, dtype=jnp.int32)
        i = jnp.where(imp, n + k, i)
        j = jnp.where(imp, w, j)
    return jnp.stack([i, j], axis=1)
