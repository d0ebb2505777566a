"""The rules of any scene that provides the scene protocol (docs/scenes.md).

A scene of one's own (a :class:`~superstat.scenes.SceneModel`) has no module
here: its collisions are read off its protocol. Rows ``0 .. N-1`` are split
into its colliding (non-passive) species in order, species ``a`` holding
``round(X_a N) - round(X_{a-1} N)`` rows (``X_a`` the cumulative ``fractions``);
a pair of rows of species ``(a, b)`` collides with ``(g_ab, g_ba)`` from the
scene's ``gains`` (seed Eq. (1), Eq. (5)); the masses are the scene's
``masses``. Partners are picked uniformly (the collision loops), so the
scene's channel weights must be ``w_ab = x_b``; a scene whose ``channels()``
says otherwise is refused. The fluid temperature is mass weighted over the
colliding rows, ``(1/N) sum_i m_i (c_i - u)^2``; species temperatures are
``T_a = m_a <c_a^2>`` (docs/theory.md §3.1).

A passive species (``passive``: a test particle that does not act back, as
the impurities of :class:`~superstat.scenes.Impurity`) has fraction 0 and
takes the ``n_impurities`` rows ``N .. N + n_impurities - 1`` of ``simulate``.
Each of its particles collides at rate 1 with a partner picked uniformly
among the ``N`` colliding particles, ``w' = w - g_ab (w - v_b)`` with ``g_ab``
of the scene's ``gains`` by the partner's species ``b``; the partner is
unchanged (``g_ba = 0``). A scene has at most one passive species.

Everything is written with arithmetic on the scene's (traced) fields, so a
sweep (``jax.vmap`` over fields) works as for the built-in scenes. The
compiled loops take up to three species, the passive one included (their
tables are 3 x 3).
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from superstat.collisions.rules._registry import (
    empty_tables,
    host_scene,
    member_value,
    typed_scene,
)
from superstat.scenes import SceneModel

__all__ = ["SceneRules", "PassiveSceneRules", "follows_protocol", "passive_flags"]

_NEEDS = ("species", "masses", "fractions", "gains", "channels")
MAX_COMPILED_SPECIES = 3


def follows_protocol(scene) -> bool:
    """Whether ``scene`` provides the scene protocol (``species``, ``masses``, ``fractions``,
    ``gains``, ``channels``)."""
    return isinstance(scene, SceneModel) or all(hasattr(scene, k) for k in _NEEDS)


def passive_flags(scene) -> tuple:
    """One bool per species: True for a passive species (``SceneModel.is_passive``)."""
    if hasattr(scene, "is_passive"):
        return tuple(bool(p) for p in scene.is_passive())
    return (False,) * len(scene.species)


def _layout(scene):
    """``(colliding, passive)``: the species indices of each kind, in species order."""
    flags = passive_flags(scene)
    return ([i for i, p in enumerate(flags) if not p], [i for i, p in enumerate(flags) if p])


def _edges(scene, n, dtype):
    """Upper row edge of each colliding species, ``round(X_a N)`` (the last is N), in
    ``dtype``."""
    edges, cum = [], 0.0
    colliding, _ = _layout(scene)
    xs = [scene.fractions[i] for i in colliding]
    for i, x in enumerate(xs):
        cum = cum + x
        if i == len(xs) - 1:
            edges.append(jnp.asarray(n, jnp.int32))
        else:
            edges.append(jnp.round(jnp.asarray(cum, dtype) * jnp.asarray(n, dtype))
                         .astype(jnp.int32))
    return edges


def _codes(scene, cfg, rows, dtype):
    """Species index (0-based, the scene's order) of each row of ``rows``."""
    colliding, passive = _layout(scene)
    code = jnp.full(jnp.shape(rows), colliding[0], jnp.int32)
    for k, e in enumerate(_edges(scene, cfg.n_particles, dtype)[:-1]):
        code = jnp.where(rows >= e, jnp.int32(colliding[k + 1]), code)
    if passive:
        code = jnp.where(rows >= cfg.n_particles, jnp.int32(passive[0]), code)
    return code


def _select(table, ca, cb, dtype):
    """``table[ca][cb]`` elementwise for species indices ``ca``, ``cb`` (a nested tuple)."""
    out = jnp.zeros(jnp.broadcast_shapes(jnp.shape(ca), jnp.shape(cb)), dtype)
    for i, row in enumerate(table):
        for j, v in enumerate(row):
            out = jnp.where((ca == i) & (cb == j), jnp.asarray(v, dtype), out)
    return out


def _pick(values, code, dtype):
    out = jnp.zeros(jnp.shape(code), dtype)
    for i, v in enumerate(values):
        out = jnp.where(code == i, jnp.asarray(v, dtype), out)
    return out


class SceneRules:
    """Rules read off the scene protocol (see the module docstring)."""

    kind = "scene"
    compiled_kind = 1  # the compiled loops' mass-weighted, code-per-row tables
    has_impurities = False

    @staticmethod
    def compiled_tables(scene, cfg, n_members):
        """Codes by species, ``g_ab``/``g_ba`` by species pair, the masses by species.

        The rows of a passive species take its code and ``g_ba = 0`` against every
        partner (it does not act back)."""
        n_sp = len(scene.species)
        if n_sp > MAX_COMPILED_SPECIES:
            raise ValueError(
                f"backend='numba' takes scenes of at most {MAX_COMPILED_SPECIES} species (a "
                f"passive one included), got {n_sp} ({', '.join(scene.species)}): use "
                "backend='jax'")
        codes, gab, gba, mass = empty_tables(cfg, n_members)
        h = host_scene(scene)
        colliding, passive = _layout(h)
        n = cfg.n_particles
        cum = np.zeros(n_members)
        rows = np.arange(cfg.n_rows)[None, :]
        codes[:] = colliding[0]
        for k, i in enumerate(colliding[:-1]):
            cum = cum + member_value(h.fractions[i], n_members)
            edge = np.round(cum.astype(cfg.dtype) * np.asarray(n, cfg.dtype)).astype(np.int64)
            codes[rows >= edge[:, None]] = colliding[k + 1]
        if passive:
            codes[:, n:] = passive[0]
        g = h.gains
        for a in range(n_sp):
            mass[:, a] = member_value(h.masses[a], n_members)
            for b in range(n_sp):
                gab[:, a, b] = member_value(g[a][b], n_members)
                gba[:, a, b] = member_value(g[b][a], n_members)
        for p in passive:
            gba[:, p, :] = 0.0
        return codes, gab, gba, mass

    @staticmethod
    def pair_coefficients(scene, cfg, a, b, dtype):
        """``(g_ab, g_ba)`` by the species of rows ``a`` and ``b``, from ``scene.gains``
        (``g_ba = 0`` where ``a`` is a passive row)."""
        ca = _codes(scene, cfg, a, dtype)
        cb = _codes(scene, cfg, b, dtype)
        g = typed_scene(scene, dtype).gains
        gab, gba = _select(g, ca, cb, dtype), _select(g, cb, ca, dtype)
        if _layout(scene)[1]:
            gba = jnp.where(a >= cfg.n_particles, jnp.zeros((), dtype), gba)
        return gab, gba

    @staticmethod
    def masses(scene, cfg, dtype):
        """The mass of every row (passive rows included), from ``scene.masses``."""
        rows = jnp.arange(cfg.n_rows, dtype=jnp.int32)
        return _pick(typed_scene(scene, dtype).masses, _codes(scene, cfg, rows, dtype), dtype)

    @staticmethod
    def fluid_moments(c, scene, cfg):
        """``(u, T)`` mass-weighted over the colliding rows ``c`` (passive rows not counted)."""
        n = cfg.n_particles
        m = SceneRules.masses(scene, cfg, c.dtype)[:n]
        mc = m * c
        s1 = jnp.sum(mc)
        u = s1 / jnp.sum(m)
        t = (jnp.sum(mc * c) - u * s1) / n
        return u, t

    @staticmethod
    def log_temperatures(state, scene, cfg):
        """``log T_a / T0`` of each species (passive ones from their rows), shape (species,)."""
        c = state.x[:, 0]
        code = _codes(scene, cfg, jnp.arange(cfg.n_rows, dtype=jnp.int32), state.x.dtype)
        m = _pick(typed_scene(scene, state.x.dtype).masses, code, state.x.dtype)
        e = m * c * c
        temps = []
        for i in range(len(scene.species)):
            one = code == i
            temps.append(jnp.sum(jnp.where(one, e, 0.0)) / jnp.sum(one))
        return 2.0 * state.log_v0 + jnp.log(jnp.stack(temps))

    @staticmethod
    def check(scene, cfg):
        """Refuse what the collision loops cannot run (each member of a sweep): more than
        one passive species, a passive species with a fraction, weights other than
        ``x_b``, an empty species."""
        import jax

        from superstat._validation import is_inspectable

        name = type(scene).__name__
        colliding, passive = _layout(scene)
        if len(passive) > 1:
            raise ValueError(
                f"passive of {name} marks {len(passive)} species passive "
                f"({', '.join(scene.species[i] for i in passive)}): a scene takes at most one "
                "passive species (its rows are the n_impurities rows of simulate)")
        if not colliding:
            raise ValueError(f"passive of {name} marks every species passive: at least one "
                             "species must collide with the others")
        leaves = jax.tree_util.tree_leaves(scene)
        if not all(is_inspectable(v) for v in leaves):
            return
        for i in passive:
            x = np.asarray(scene.fractions[i], dtype=np.float64)
            if np.any(x != 0.0):
                raise ValueError(
                    f"fractions of {name} must give the passive species "
                    f"{scene.species[i]} the fraction 0 (it is never picked as a partner; its "
                    f"particles are the n_impurities rows), got {x.tolist()}")
        n_members = max([int(np.size(v)) for v in leaves] + [1])
        if n_members == 1:
            ch = scene.channels()
            x = np.asarray([float(v) for v in scene.fractions])
            w = np.asarray(ch.weight, dtype=np.float64)
            if w.shape != (x.size, x.size) or not np.allclose(w, x[None, :], rtol=0, atol=1e-12):
                raise ValueError(
                    f"channels().weight of {name} must be w_ab = x_b (partners "
                    f"are picked uniformly by the collision loops), got {ch.weight} for "
                    f"fractions {tuple(x.tolist())}")
        codes = SceneRules.compiled_tables(scene, cfg, n_members)[0] if len(
            scene.species) <= MAX_COMPILED_SPECIES else None
        if codes is None:
            return
        for i in colliding:
            count = np.sum(codes[:, : cfg.n_particles] == i, axis=1)
            if np.any(count < 1):
                raise ValueError(
                    f"n_particles={cfg.n_particles} leaves species {scene.species[i]} of "
                    f"{name} empty (fractions {tuple(scene.fractions)}): raise "
                    "n_particles or the species' fraction")

    @staticmethod
    def species(scene, cfg):
        """(N,) int8 labels ``1 .. S`` in species order (a scalar scene; a sweep has none).

        The labels of the colliding rows: a passive species' label (its index + 1) has
        no row here (its rows are ``run.impurity_velocities``)."""
        n = cfg.n_particles
        sizes = host_scene(scene).sizes(n)
        return np.repeat(np.arange(1, len(sizes) + 1), list(sizes.values())).astype(np.int8)

    @staticmethod
    def check_source(scene, species):
        """The test particle's species: a label ``1 .. S``."""
        labels = list(range(1, len(scene.species) + 1))
        if species not in labels:
            raise ValueError(f"species must be one of the labels {labels} for a "
                             f"{type(scene).__name__}, got {species!r}")

    @staticmethod
    def pools(run, scene, keep, species):
        """``v_i`` from ``species`` (a passive species: ``run.impurity_velocities``),
        partners from all colliding particles, ``f_ab = g_ab`` per partner (the scene's
        gains)."""
        labels = np.asarray(run.species)
        SceneRules.check_source(scene, species)
        g = host_scene(scene).gains
        vel = np.asarray(run.velocities)[:, keep]  # (E, K, N)
        if passive_flags(scene)[species - 1]:
            own = np.asarray(run.impurity_velocities)[:, keep].reshape(-1)
        else:
            own = vel[..., labels == species].reshape(-1)
        lab = np.broadcast_to(labels, vel.shape).reshape(-1)
        f = np.array([float(g[species - 1][b]) for b in range(len(scene.species))])
        return dict(samples=own, partner_velocities=vel.reshape(-1), partner_f=f[lab - 1])


class PassiveSceneRules(SceneRules):
    """:class:`SceneRules` of a scene with a passive species: ``simulate`` needs
    ``n_impurities >= 1`` (its rows)."""

    has_impurities = True
