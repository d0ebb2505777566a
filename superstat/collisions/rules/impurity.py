"""The impurity scene (:class:`~superstat.scenes.Impurity`): test particles in a pure fluid.

Rows ``0 .. N-1`` are the fluid (unit mass, the pure gas's coefficients), rows
``N ..`` the impurities of mass ``M``; both masses are the scene's ``masses``.
An impurity event (impurity ``a``, fluid ``b``) has ``g_ab`` the scene's gain of
an impurity against the fluid (``gains[1][0] = 1 - Q = (1 + r0) m / (m + M)``)
and ``g_ba = 0``: the fluid is not affected (the impurity is a passive species).
The fluid's temperature counts the fluid only; the two "species" temperatures
are the fluid's and the impurities' (``T_imp = M <w^2>``, docs/theory.md §3.1).
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from superstat.collisions.rules._registry import (
    OneSpeciesRules,
    host_scene,
    member_value,
    register,
    typed_scene,
)
from superstat.collisions.rules.pure import PureRules
from superstat.scenes import Impurity

__all__ = ["ImpurityRules"]


@register(Impurity)
class ImpurityRules(OneSpeciesRules):
    kind = "impurity"
    compiled_kind = 2
    has_impurities = True

    @staticmethod
    def compiled_tables(scene, cfg, n_members):
        """Fluid rows: code 0, the fluid's gain. Impurity rows: code 2, the impurity's mass
        and its gain against the fluid (``g_ba = 0``)."""
        codes, gab, gba, mass = PureRules.compiled_tables(scene, cfg, n_members)  # the fluid
        h = host_scene(scene)
        codes[:, cfg.n_particles:] = 2
        gab[:, 2, 0] = member_value(h.gains[1][0], n_members)
        mass[:, 2] = member_value(h.masses[1], n_members)
        return codes, gab, gba, mass

    @staticmethod
    def pair_coefficients(scene, cfg, a, b, dtype):
        """``(g_imp, 0)`` for an impurity event (``a >= N``), else ``(eps, eps)``."""
        g = typed_scene(scene, dtype).gains
        eps = jnp.asarray(g[0][0], dtype)
        gi = jnp.asarray(g[1][0], dtype)
        imp = a >= cfg.n_particles
        return jnp.where(imp, gi, eps), jnp.where(imp, jnp.zeros((), dtype), eps)

    @staticmethod
    def masses(scene, cfg, dtype):
        """The fluid's mass (1) for the fluid rows, ``M`` for the impurity rows."""
        mf, mi = typed_scene(scene, dtype).masses
        m = jnp.full((cfg.n_rows,), mf, dtype)
        return m.at[cfg.n_particles:].set(jnp.asarray(mi, dtype))

    @staticmethod
    def log_temperatures(state, scene, cfg):
        """``log T / T0`` of (fluid, impurities), shape (2,)."""
        n = cfg.n_particles
        c = state.x[:, 0]
        tf = jnp.mean(c[:n] ** 2)
        ti = scene.masses[1] * jnp.mean(c[n:] ** 2)
        return 2.0 * state.log_v0 + jnp.log(jnp.stack([tf, ti]).astype(state.x.dtype))

    @staticmethod
    def pools(run, scene, keep, species):
        """``v_i`` from the impurities, ``v_j`` from the fluid, ``f`` the impurity's gain."""
        return dict(
            samples=np.asarray(run.impurity_velocities)[:, keep].reshape(-1),
            partner_velocities=np.asarray(run.velocities)[:, keep].reshape(-1),
            f_ab=float(host_scene(scene).gains[1][0]),
        )
