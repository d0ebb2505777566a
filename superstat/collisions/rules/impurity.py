"""The impurity scene (:class:`~superstat.scenes.Impurity`): test particles in a pure fluid.

Rows ``0 .. N-1`` are the fluid (unit mass, restitution ``r``: the pure gas's
coefficients), rows ``N ..`` the impurities of mass ``M = mass_ratio``. An
impurity event (impurity ``a``, fluid ``b``) has ``g_ab = 1 - Q = (1 + r0)
m / (m + M)`` and ``g_ba = 0``: the fluid is not affected. The fluid's
temperature counts the fluid only; the two "species" temperatures are the
fluid's and the impurities' (``T_imp = M <w^2>``, docs/theory.md §3.1).
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from superstat.collisions.rules._registry import OneSpeciesRules, member_field, register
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
        """Fluid rows: code 0, eps. Impurity rows: code 2, mass M, 1 - Q against the fluid."""
        codes, gab, gba, mass = PureRules.compiled_tables(scene, cfg, n_members)  # the fluid
        f = lambda name: member_field(scene, name, n_members)  # noqa: E731
        codes[:, cfg.n_particles:] = 2
        gab[:, 2, 0] = (1 + f("r0")) / (1 + f("mass_ratio"))
        mass[:, 2] = f("mass_ratio")
        return codes, gab, gba, mass

    @staticmethod
    def pair_coefficients(scene, cfg, a, b, dtype):
        """``(1 - Q, 0)`` for an impurity event (``a >= N``), else ``(eps, eps)``."""
        eps = jnp.asarray(scene.fluid_gain, dtype)
        gi = jnp.asarray(scene.gain, dtype)
        imp = a >= cfg.n_particles
        return jnp.where(imp, gi, eps), jnp.where(imp, jnp.zeros((), dtype), eps)

    @staticmethod
    def masses(scene, cfg, dtype):
        """1 for the fluid rows, ``M`` for the impurity rows."""
        m = jnp.ones((cfg.n_rows,), dtype)
        return m.at[cfg.n_particles:].set(jnp.asarray(scene.mass_ratio, dtype))

    @staticmethod
    def log_temperatures(state, scene, cfg):
        """``log T / T0`` of (fluid, impurities), shape (2,)."""
        n = cfg.n_particles
        c = state.x[:, 0]
        tf = jnp.mean(c[:n] ** 2)
        ti = scene.mass_ratio * jnp.mean(c[n:] ** 2)
        return 2.0 * state.log_v0 + jnp.log(jnp.stack([tf, ti]).astype(state.x.dtype))

    @staticmethod
    def pools(run, scene, keep, species):
        """``v_i`` from the impurities, ``v_j`` from the fluid, ``f = (1 + r0)/(1 + M/m)``."""
        # duck-typed scenes reach here (rules_for(..., by_name=True)): Impurity.gain's formula
        f = (1 + float(scene.r0)) / (1 + float(scene.mass_ratio))
        return dict(
            samples=np.asarray(run.impurity_velocities)[:, keep].reshape(-1),
            partner_velocities=np.asarray(run.velocities)[:, keep].reshape(-1),
            f_ab=f,
        )
