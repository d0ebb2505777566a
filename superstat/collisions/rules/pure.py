"""The pure gas (:class:`~superstat.scenes.PureGas`): one species of unit mass.

Seed Eq. (1) with ``m_a = m_b = 1``: ``g_ab = g_ba = eps = (1 + r)/2``, so
``S' = p^2 S_i + q^2 S_j`` with ``p = 1 - eps``, ``q = eps``. Scalar
coefficients, no species data. Its temperature is ``<c^2>`` in units of
``v0^2`` (docs/theory.md §3.1).
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from superstat.collisions.rules._registry import (
    OneSpeciesRules,
    empty_tables,
    member_field,
    register,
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
        """Every row code 0, ``g = eps = (1 + r)/2`` (the compiled loop's tables)."""
        codes, gab, gba, mass = empty_tables(cfg, n_members)
        gab[:, 0, 0] = gba[:, 0, 0] = (1 + member_field(scene, "r", n_members)) / 2
        return codes, gab, gba, mass

    @staticmethod
    def pair_coefficients(scene, cfg, a, b, dtype):
        """``(eps, eps)``, scalars."""
        eps = jnp.asarray(scene.gain, dtype)
        return eps, eps

    @staticmethod
    def masses(scene, cfg, dtype):
        """A scalar 1 (every row has unit mass)."""
        return jnp.ones((), dtype)

    @staticmethod
    def log_temperatures(state, scene, cfg):
        """``log T / T0``, a scalar."""
        c = state.x[:, 0]
        return 2.0 * state.log_v0 + jnp.log(jnp.mean(c * c))

    @staticmethod
    def pools(run, scene, keep, species):
        """``v_rel = c_i - c_j`` within the gas, ``f = (1 + r)/2``."""
        vel = np.asarray(run.velocities)[:, keep].reshape(-1)
        # the Langevin bridge takes duck-typed scenes (rules_for(..., by_name=True)): read the
        # gain through the scene class, the one place that defines it
        return dict(samples=vel, f_ab=float(PureGas(r=float(scene.r)).gain))
