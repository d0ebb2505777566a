"""The pure gas (:class:`~superstat.scenes.PureGas`): one species of unit mass.

Seed Eq. (1) with ``m_a = m_b = 1``: ``g_ab = g_ba = eps``, the scene's one gain
(``PureGas.gains``, ``(1 + r)/2``), so ``S' = p^2 S_i + q^2 S_j`` with
``p = 1 - eps``, ``q = eps``. Scalar coefficients, no species data. Its
temperature is ``<c^2>`` in units of ``v0^2`` (docs/theory.md §3.1).
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from superstat.collisions.rules._registry import (
    OneSpeciesRules,
    empty_tables,
    host_scene,
    member_value,
    register,
    typed_scene,
)
from superstat.scenes import PureGas

__all__ = ["PureRules"]


@register(PureGas)
class PureRules(OneSpeciesRules):
    kind = "pure"
    compiled_kind = 0
    has_impurities = False

    @staticmethod
    def compiled_tables(scene, cfg, n_members):
        """Every row code 0, ``g = eps`` from the scene's gains (the compiled loop's tables)."""
        codes, gab, gba, mass = empty_tables(cfg, n_members)
        gab[:, 0, 0] = gba[:, 0, 0] = member_value(host_scene(scene).gains[0][0], n_members)
        return codes, gab, gba, mass

    @staticmethod
    def pair_coefficients(scene, cfg, a, b, dtype):
        """``(eps, eps)``, scalars, from the scene's gains."""
        eps = jnp.asarray(typed_scene(scene, dtype).gains[0][0], dtype)
        return eps, eps

    @staticmethod
    def masses(scene, cfg, dtype):
        """A scalar: the scene's one mass (1: every row has unit mass)."""
        return jnp.asarray(typed_scene(scene, dtype).masses[0], dtype)

    @staticmethod
    def log_temperatures(state, scene, cfg):
        """``log T / T0``, a scalar."""
        c = state.x[:, 0]
        return 2.0 * state.log_v0 + jnp.log(jnp.mean(c * c))

    @staticmethod
    def pools(run, scene, keep, species):
        """``v_rel = c_i - c_j`` within the gas, ``f = eps`` (the scene's gain)."""
        vel = np.asarray(run.velocities)[:, keep].reshape(-1)
        return dict(samples=vel, f_ab=float(host_scene(scene).gains[0][0]))
