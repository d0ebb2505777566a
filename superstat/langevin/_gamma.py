r"""Gamma variates that compile quickly: Marsaglia-Tsang on the whole batch.

``jax.random.gamma``/``loggamma`` run a rejection loop per element under
``vmap``, which takes XLA-CPU seconds to compile inside a scan. Here the loop is
over the batch: every pass redraws only the still-rejected entries, until all
are accepted (exact; about 2-3 passes for batches of hundreds, since the
acceptance rate is above 95% for shape >= 1). Shapes below 1 use the boost
:math:`G(\alpha) = G(\alpha + 1)\,U^{1/\alpha}`, done in log space.
Marsaglia & Tsang, ACM Trans. Math. Softw. 26, 363 (2000).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

__all__ = ["log_gamma_variates"]


def log_gamma_variates(key, alpha, shape, dtype):
    """log of Gamma(alpha, 1) variates of the given shape (alpha > 0, scalar)."""
    alpha = jnp.asarray(alpha, dtype)
    small = alpha < 1
    a1 = jnp.where(small, alpha + 1, alpha)
    d = a1 - 1.0 / 3.0
    c = 1.0 / jnp.sqrt(9.0 * d)
    k_loop, k_boost = jax.random.split(key)

    def cond(carry):
        return ~jnp.all(carry[1])

    def body(carry):
        k, done, logv, i = carry
        k, kx, ku = jax.random.split(k, 3)
        x = jax.random.normal(kx, shape, dtype)
        u = jax.random.uniform(ku, shape, dtype, minval=jnp.finfo(dtype).tiny)
        t = 1 + c * x
        v = t * t * t
        ok = (t > 0) & (jnp.log(u) < 0.5 * x * x + d - d * v + d * jnp.log(jnp.where(t > 0, v, 1)))
        new = ok & ~done
        logv = jnp.where(new, jnp.log(d) + jnp.log(jnp.where(t > 0, v, 1)), logv)
        return k, done | ok, logv, i + 1

    init = (k_loop, jnp.zeros(shape, bool), jnp.zeros(shape, dtype), 0)
    _, _, logg, _ = jax.lax.while_loop(cond, body, init)
    ub = jax.random.uniform(k_boost, shape, dtype, minval=jnp.finfo(dtype).tiny)
    return jnp.where(small, logg + jnp.log(ub) / alpha, logg)
