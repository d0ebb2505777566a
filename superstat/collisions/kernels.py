"""The collision map of seed Eq. (1) on packed particle rows, per scene.

A particle row holds its scaled velocity ``c`` and, when tracked, its
conditional variance ``S`` (docs/theory.md §2.7). A collision of ``a``
with ``b`` is

    c_a' = c_a - g_ab (c_a - c_b),     c_b' = c_b + g_ba (c_a - c_b),
    S_a' = (1 - g_ab)^2 S_a + g_ab^2 S_b,   S_b' = (1 - g_ba)^2 S_b + g_ba^2 S_a,

with ``g_ab = (1 + r_ab) m_b / (m_a + m_b)``. For the pure gas
``g = eps = (1 + r)/2`` for both (so ``S' = p^2 S_i + q^2 S_j``, ``p = 1 - eps``);
an impurity event (impurity ``a``, fluid ``b``) has ``g_ab = 1 - Q``,
``g_ba = 0`` (the fluid is unaffected), and so does any passive species of a
scene of one's own, with ``g_ab`` by the partner's species. Every gain is the
scene's (``gains``). Momentum ``m_a c_a + m_b c_b`` is
conserved because ``m_a g_ab = m_b g_ba``.

The pure gas uses scalar coefficients and touches no species data. What is
particular to each scene lives in its module of :mod:`superstat.collisions.rules`.
"""

from __future__ import annotations

import jax.numpy as jnp

from superstat.collisions.rules import rules_for
from superstat.collisions.rules.mixture import n_species1

__all__ = ["pair_coefficients", "collide", "masses", "n_species1"]


def member_scene(scene, scene_axis):
    """Scene fields shaped to broadcast against (members, events) arrays."""
    if scene_axis is None:
        return scene
    import jax

    return jax.tree_util.tree_map(lambda v: jnp.asarray(v)[:, None], scene)


def pair_coefficients(scene, cfg, a, b, dtype):
    """``(g_ab, g_ba)`` for rows ``a``, ``b`` (int32 arrays of member-local rows).

    From the scene's rules (:mod:`superstat.collisions.rules`); scalars for the
    pure gas (no species data). Scene fields broadcast against ``a`` (see
    :func:`member_scene`).
    """
    return rules_for(scene).pair_coefficients(scene, cfg, a, b, dtype)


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
    return rules_for(scene).masses(scene, cfg, dtype)
