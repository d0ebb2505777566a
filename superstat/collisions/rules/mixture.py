"""The binary mixture (:class:`~superstat.scenes.Mixture`), seed Eq. (1).

Rows ``0 .. round(p N) - 1`` are species 1 (mass ``m1``), the rest species 2
(``m2``); a pair of species ``(a, b)`` has restitution ``r_ab`` and
``g_ab = (1 + r_ab) m_b / (m_a + m_b)``. The fluid temperature is
``(1/N) sum_i m_i (c_i - u)^2`` over both species; species temperatures are
``T_a = m_a <c_a^2>`` (docs/theory.md §3.1). Both species must be non-empty.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from superstat.collisions.rules._registry import empty_tables, member_field, register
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
        """Species-2 rows code 1; ``g_ab = (1 + r_ab) m_b / (m_a + m_b)`` by species pair."""
        codes, gab, gba, mass = empty_tables(cfg, n_members)
        f = lambda name: member_field(scene, name, n_members)  # noqa: E731
        n = cfg.n_particles
        n1 = np.round(f("p").astype(cfg.dtype) * np.asarray(n, cfg.dtype)).astype(np.int64)
        codes[np.arange(cfg.n_rows)[None, :] >= n1[:, None]] = 1
        m = np.stack([f("m1"), f("m2")], 1)
        mass[:, :2] = m
        r = np.stack([np.stack([f("r11"), f("r12")], 1), np.stack([f("r12"), f("r22")], 1)], 1)
        for a in range(2):
            for b in range(2):
                tot = m[:, a] + m[:, b]
                gab[:, a, b] = (1 + r[:, a, b]) * m[:, b] / tot
                gba[:, a, b] = (1 + r[:, a, b]) * m[:, a] / tot
        return codes, gab, gba, mass

    @staticmethod
    def pair_coefficients(scene, cfg, a, b, dtype):
        """``(g_ab, g_ba)`` by the species of rows ``a`` and ``b``."""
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

    @staticmethod
    def masses(scene, cfg, dtype):
        """``m1`` for species-1 rows, ``m2`` for the rest."""
        n = cfg.n_particles
        idx = jnp.arange(n, dtype=jnp.int32)
        return jnp.where(idx < n_species1(scene, n), scene.m1, scene.m2).astype(dtype)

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
        """``v_i`` from ``species``, partners from all particles, ``f_ab`` per partner.

        Labels (as in ``run.species``) sorted ascending are species 1, 2.
        """
        labels = np.asarray(run.species)
        uniq = np.unique(labels)
        if species is None or species not in uniq:
            raise ValueError(f"species must be one of the labels {uniq.tolist()}, got {species!r}")
        mass = {uniq[0]: float(scene.m1), uniq[-1]: float(scene.m2)}
        r = {
            (uniq[0], uniq[0]): float(scene.r11),
            (uniq[-1], uniq[-1]): float(scene.r22),
            (uniq[0], uniq[-1]): float(scene.r12),
            (uniq[-1], uniq[0]): float(scene.r12),
        }
        vel = np.asarray(run.velocities)[:, keep]  # (E, K, N)
        own = vel[..., labels == species].reshape(-1)
        partners = vel.reshape(-1)
        lab = np.broadcast_to(labels, vel.shape).reshape(-1)
        ma = mass[species]
        f = np.array([(1 + r[(species, b)]) * mass[b] / (ma + mass[b]) for b in uniq])
        f_per = f[np.searchsorted(uniq, lab)]
        return dict(samples=own, partner_velocities=partners, partner_f=f_per)


def _host(scene):
    import jax

    return jax.tree_util.tree_map(np.asarray, scene)
