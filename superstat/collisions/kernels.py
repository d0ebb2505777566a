"""The collision map of seed Eq. (1) on packed particle rows, per scene.

A particle row holds its scaled velocity ``c`` and, when tracked, its
conditional variance ``S`` (docs/theory.md §2.7). A collision of ``a``
with ``b`` is

    c_a' = c_a - g_ab (c_a - c_b),     c_b' = c_b + g_ba (c_a - c_b),
    S_a' = (1 - g_ab)^2 S_a + g_ab^2 S_b,   S_b' = (1 - g_ba)^2 S_b + g_ba^2 S_a,

with ``g_ab = (1 + r_ab) m_b / (m_a + m_b)``. For the pure gas
``g = eps = (1 + r)/2`` for both (so ``S' = p^2 S_i + q^2 S_j``, ``p = 1 - eps``);
an impurity event (impurity ``a``, fluid ``b``) has ``g_ab = 1 - Q``,
``g_ba = 0`` (the fluid is unaffected). Momentum ``m_a c_a + m_b c_b`` is
conserved because ``m_a g_ab = m_b g_ba``.

The pure gas uses scalar coefficients and touches no species data.
"""

from __future__ import annotations

import jax.numpy as jnp

__all__ = ["pair_coefficients", "collide", "masses", "impurity_gain"]


def impurity_gain(scene):
    """``1 - Q = (1 + r0) m / (m + M)`` with ``m = 1``, ``M = mass_ratio``."""
    return (1.0 + scene.r0) / (1.0 + scene.mass_ratio)


def n_species1(scene, n):
    """Number of species-1 particles, ``round(p N)`` (traced if p is)."""
    return jnp.round(scene.p * n).astype(jnp.int32)


def member_scene(scene, scene_axis):
    """Scene fields shaped to broadcast against (members, events) arrays."""
    if scene_axis is None:
        return scene
    import jax

    return jax.tree_util.tree_map(lambda v: jnp.asarray(v)[:, None], scene)


def pair_coefficients(scene, cfg, a, b, dtype):
    """``(g_ab, g_ba)`` for rows ``a``, ``b`` (int32 arrays of member-local rows).

    Scalars for the pure gas (no species data). Scene fields broadcast against
    ``a`` (see :func:`member_scene`).
    """
    if cfg.kind == "pure":
        eps = jnp.asarray((1.0 + scene.r) / 2.0, dtype)
        return eps, eps
    if cfg.kind == "mixture":
        n1 = n_species1(scene, cfg.n_particles)
        m1 = jnp.asarray(scene.m1, dtype)
        m2 = jnp.asarray(scene.m2, dtype)
        one_a = a < n1
        one_b = b < n1
        r = jnp.where(one_a & one_b, scene.r11, jnp.where(one_a | one_b, scene.r12, scene.r22))
        r = r.astype(dtype)
        ma = jnp.where(one_a, m1, m2)
        mb = jnp.where(one_b, m1, m2)
        gab = (1.0 + r) * mb / (ma + mb)
        gba = (1.0 + r) * ma / (ma + mb)
        return gab, gba
    # impurity scene: rows >= N are impurities (a is the impurity in an impurity event)
    eps = jnp.asarray((1.0 + scene.r) / 2.0, dtype)
    gi = jnp.asarray(impurity_gain(scene), dtype)
    imp = a >= cfg.n_particles
    return jnp.where(imp, gi, eps), jnp.where(imp, jnp.zeros((), dtype), eps)


def collide(xa, xb, gab, gba, track_S: bool):
    """Post-collision rows for pre-collision rows ``xa``, ``xb`` (shape (..., n_cols))."""
    ca = xa[..., 0]
    cb = xb[..., 0]
    d = ca - cb
    na = ca - gab * d
    nb = cb + gba * d
    if not track_S:
        return na[..., None], nb[..., None]
    sa = xa[..., 1]
    sb = xb[..., 1]
    ha = 1.0 - gab
    hb = 1.0 - gba
    ta = ha * ha * sa + gab * gab * sb
    tb = hb * hb * sb + gba * gba * sa
    return jnp.stack([na, ta], axis=-1), jnp.stack([nb, tb], axis=-1)


def masses(scene, cfg, dtype):
    """Mass of every row (fluid then impurities), or a scalar 1 for the pure gas."""
    n = cfg.n_particles
    if cfg.kind == "pure":
        return jnp.ones((), dtype)
    if cfg.kind == "mixture":
        idx = jnp.arange(n, dtype=jnp.int32)
        return jnp.where(idx < n_species1(scene, n), scene.m1, scene.m2).astype(dtype)
    m = jnp.ones((cfg.n_rows,), dtype)
    return m.at[n:].set(jnp.asarray(scene.mass_ratio, dtype))
