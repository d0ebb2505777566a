"""The binary mixture (:class:`~superstat.scenes.Mixture`), seed Eq. (1).

Rows ``0 .. round(p N) - 1`` are species 1 (mass ``m1``), the rest species 2
(``m2``); a pair of species ``(a, b)`` collides with the scene's gains
``g_ab = (1 + r_ab) m_b / (m_a + m_b)`` (``Mixture.gains``), the masses are the
scene's ``masses``. The fluid temperature is
``(1/N) sum_i m_i (c_i - u)^2`` over both species; species temperatures are
``T_a = m_a <c_a^2>`` (docs/theory.md §3.1). Both species must be non-empty.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from superstat.collisions.rules._registry import (
    empty_tables,
    host_scene,
    member_value,
    register,
    typed_scene,
)
from superstat.scenes import Mixture

__all__ = ["MixtureRules", "n_species1"]


def n_species1(scene, n):
    """Number of species-1 particles, ``round(p N)`` (traced if p is)."""
    return jnp.round(scene.p * n).astype(jnp.int32)


@register(Mixture)
class MixtureRules:
    kind = "mixture"
    compiled_kind = 1
    has_impurities = False

    @staticmethod
    def compiled_tables(scene, cfg, n_members):
        """Species-2 rows code 1; ``g_ab``, ``g_ba`` by species pair and the masses, from the
        scene's gains and masses (in float64)."""
        codes, gab, gba, mass = empty_tables(cfg, n_members)
        h = host_scene(scene)
        n = cfg.n_particles
        p = member_value(h.fractions[0], n_members)  # p
        n1 = np.round(p.astype(cfg.dtype) * np.asarray(n, cfg.dtype)).astype(np.int64)
        codes[np.arange(cfg.n_rows)[None, :] >= n1[:, None]] = 1
        g = h.gains
        for a in range(2):
            mass[:, a] = member_value(h.masses[a], n_members)
            for b in range(2):
                gab[:, a, b] = member_value(g[a][b], n_members)
                gba[:, a, b] = member_value(g[b][a], n_members)
        return codes, gab, gba, mass

    @staticmethod
    def pair_coefficients(scene, cfg, a, b, dtype):
        """``(g_ab, g_ba)`` by the species of rows ``a`` and ``b``, from the scene's gains."""
        n1 = n_species1(scene, cfg.n_particles)
        (g11, g12), (g21, g22) = typed_scene(scene, dtype).gains
        one_a = a < n1
        one_b = b < n1
        gab = jnp.where(one_a, jnp.where(one_b, g11, g12), jnp.where(one_b, g21, g22))
        gba = jnp.where(one_a, jnp.where(one_b, g11, g21), jnp.where(one_b, g12, g22))
        return gab.astype(dtype), gba.astype(dtype)

    @staticmethod
    def masses(scene, cfg, dtype):
        """The scene's mass of species 1 for species-1 rows, of species 2 for the rest."""
        n = cfg.n_particles
        idx = jnp.arange(n, dtype=jnp.int32)
        m1, m2 = scene.masses
        return jnp.where(idx < n_species1(scene, n), m1, m2).astype(dtype)

    @staticmethod
    def fluid_moments(c, scene, cfg):
        """``(u, T)`` mass-weighted over both species."""
        n = cfg.n_particles
        m = MixtureRules.masses(scene, cfg, c.dtype)
        mc = m * c
        s1 = jnp.sum(mc)
        u = s1 / jnp.sum(m)
        t = (jnp.sum(mc * c) - u * s1) / n
        return u, t

    @staticmethod
    def log_temperatures(state, scene, cfg):
        """``log T_a / T0`` of species (1, 2), shape (2,)."""
        n = cfg.n_particles
        c = state.x[:, 0]
        n1 = n_species1(scene, n)
        m = MixtureRules.masses(scene, cfg, state.x.dtype)
        e = m * c * c
        one = jnp.arange(n) < n1
        t1 = jnp.sum(jnp.where(one, e, 0.0)) / n1
        t2 = jnp.sum(jnp.where(one, 0.0, e)) / (n - n1)
        return 2.0 * state.log_v0 + jnp.log(jnp.stack([t1, t2]))

    @staticmethod
    def check(scene, cfg):
        """Both species present: ``1 <= round(p N) <= N - 1`` (each member), else ValueError."""
        n_particles = cfg.n_particles
        p = np.ravel(np.asarray(scene.p, dtype=np.float64)).astype(cfg.dtype)
        n1 = np.round(p * np.asarray(n_particles, cfg.dtype)).astype(np.int64)
        bad = (n1 < 1) | (n1 > n_particles - 1)
        if np.any(bad):
            i = int(np.argmax(bad))
            empty = 1 if n1[i] < 1 else 2
            raise ValueError(
                f"p = {float(p[i])!r} with n_particles={n_particles} leaves species {empty} "
                f"empty (round(p N) = {int(n1[i])}); p must be in [{0.5 / n_particles:.3g}, "
                f"{1 - 0.5 / n_particles:.3g}] so that each species has at least one particle "
                "(for a single species use PureGas; for a vanishing fraction, Impurity)"
            )

    @staticmethod
    def species(scene, cfg):
        """(N,) int8 labels 1 and 2 (a scalar scene; a swept one has none)."""
        n = cfg.n_particles
        n1 = int(n_species1(_host(scene), n))
        return np.where(np.arange(n) < n1, 1, 2).astype(np.int8)

    @staticmethod
    def check_source(scene, species):
        """The test particle's species must be 1 or 2."""
        if species not in (1, 2):
            raise ValueError(
                f"species must be one of the labels [1, 2] for a Mixture, got {species!r}"
            )

    @staticmethod
    def pools(run, scene, keep, species):
        """``v_i`` from ``species``, partners from all particles, ``f_ab = g_ab`` per partner
        (the scene's gains).

        Labels (as in ``run.species``) sorted ascending are species 1, 2.
        """
        labels = np.asarray(run.species)
        uniq = np.unique(labels)
        if species is None or species not in uniq:
            raise ValueError(f"species must be one of the labels {uniq.tolist()}, got {species!r}")
        g = host_scene(scene).gains
        vel = np.asarray(run.velocities)[:, keep]  # (E, K, N)
        own = vel[..., labels == species].reshape(-1)
        partners = vel.reshape(-1)
        lab = np.broadcast_to(labels, vel.shape).reshape(-1)
        a = int(np.searchsorted(uniq, species))
        f = np.array([float(g[a][b]) for b in range(uniq.size)])
        f_per = f[np.searchsorted(uniq, lab)]
        return dict(samples=own, partner_velocities=partners, partner_f=f_per)


def _host(scene):
    import jax

    return jax.tree_util.tree_map(np.asarray, scene)
