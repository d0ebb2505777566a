"""The rules of any scene that provides the scene protocol (docs/scenes.md).

A scene of one's own (a :class:`~superstat.scenes.SceneModel`) has no module
here: its collisions are read off its protocol. Rows ``0 .. N-1`` are split
into its species in order, species ``a`` holding ``round(X_a N) -
round(X_{a-1} N)`` rows (``X_a`` the cumulative ``fractions``); a pair of rows
of species ``(a, b)`` collides with ``(g_ab, g_ba)`` from the scene's
``gains`` (seed Eq. (1), Eq. (5)); the masses are the scene's ``masses``.
Partners are picked uniformly (the collision loops), so the scene's channel
weights must be ``w_ab = x_b``; a scene whose ``channels()`` says otherwise is
refused, as is a passive species (an impurity: use
:class:`~superstat.scenes.Impurity`). The fluid temperature is mass weighted,
``(1/N) sum_i m_i (c_i - u)^2``; species temperatures are
``T_a = m_a <c_a^2>`` (docs/theory.md §3.1).

Everything is written with arithmetic on the scene's (traced) fields, so a
sweep (``jax.vmap`` over fields) works as for the built-in scenes. The
compiled loops take up to three species (their tables are 3 x 3).
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from superstat.collisions.rules._registry import empty_tables
from superstat.scenes import SceneModel

__all__ = ["SceneRules", "follows_protocol"]

_NEEDS = ("species", "masses", "fractions", "gains", "channels")
MAX_COMPILED_SPECIES = 3


def follows_protocol(scene) -> bool:
    """Whether ``scene`` provides the scene protocol (``species``, ``masses``, ``fractions``,
    ``gains``, ``channels``)."""
    return isinstance(scene, SceneModel) or all(hasattr(scene, k) for k in _NEEDS)


def _edges(scene, n, dtype):
    """Upper row edge of each species, ``round(X_a N)`` (the last is N), in ``dtype``."""
    edges, cum = [], 0.0
    xs = list(scene.fractions)
    for i, x in enumerate(xs):
        cum = cum + x
        if i == len(xs) - 1:
            edges.append(jnp.asarray(n, jnp.int32))
        else:
            edges.append(jnp.round(jnp.asarray(cum, dtype) * jnp.asarray(n, dtype))
                         .astype(jnp.int32))
    return edges


def _codes(scene, cfg, rows, dtype):
    """Species index (0-based) of each row of ``rows``."""
    code = jnp.zeros(jnp.shape(rows), jnp.int32)
    for e in _edges(scene, cfg.n_particles, dtype)[:-1]:
        code = code + (rows >= e).astype(jnp.int32)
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


def _host(scene):
    import jax

    return jax.tree_util.tree_map(np.asarray, scene)


class SceneRules:
    """Rules read off the scene protocol (see the module docstring)."""

    kind = "scene"
    compiled_kind = 1  # the compiled loops' mass-weighted, code-per-row tables
    has_impurities = False

    @staticmethod
    def compiled_tables(scene, cfg, n_members):
        """Codes by species, ``g_ab``/``g_ba`` by species pair, the masses by species."""
        n_sp = len(scene.species)
        if n_sp > MAX_COMPILED_SPECIES:
            raise ValueError(
                f"backend='numba' takes scenes of at most {MAX_COMPILED_SPECIES} species, got "
                f"{n_sp} ({', '.join(scene.species)}): use backend='jax'")
        codes, gab, gba, mass = empty_tables(cfg, n_members)

        def f(v):
            return np.broadcast_to(np.asarray(v, np.float64), (n_members,))

        n = cfg.n_particles
        cum = np.zeros(n_members)
        rows = np.arange(cfg.n_rows)[None, :]
        for x in list(scene.fractions)[:-1]:
            cum = cum + f(x)
            edge = np.round(cum.astype(cfg.dtype) * np.asarray(n, cfg.dtype)).astype(np.int64)
            codes += (rows >= edge[:, None]).astype(np.int8)
        g = scene.gains
        for a in range(n_sp):
            mass[:, a] = f(scene.masses[a])
            for b in range(n_sp):
                gab[:, a, b] = f(g[a][b])
                gba[:, a, b] = f(g[b][a])
        return codes, gab, gba, mass

    @staticmethod
    def pair_coefficients(scene, cfg, a, b, dtype):
        """``(g_ab, g_ba)`` by the species of rows ``a`` and ``b``, from ``scene.gains``."""
        ca = _codes(scene, cfg, a, dtype)
        cb = _codes(scene, cfg, b, dtype)
        g = scene.gains
        return _select(g, ca, cb, dtype), _select(g, cb, ca, dtype)

    @staticmethod
    def masses(scene, cfg, dtype):
        """The mass of every row, from ``scene.masses``."""
        rows = jnp.arange(cfg.n_particles, dtype=jnp.int32)
        return _pick(scene.masses, _codes(scene, cfg, rows, dtype), dtype)

    @staticmethod
    def fluid_moments(c, scene, cfg):
        """``(u, T)`` mass-weighted over all species."""
        n = cfg.n_particles
        m = SceneRules.masses(scene, cfg, c.dtype)
        mc = m * c
        s1 = jnp.sum(mc)
        u = s1 / jnp.sum(m)
        t = (jnp.sum(mc * c) - u * s1) / n
        return u, t

    @staticmethod
    def log_temperatures(state, scene, cfg):
        """``log T_a / T0`` of each species, shape (species,)."""
        n = cfg.n_particles
        c = state.x[:n, 0]
        code = _codes(scene, cfg, jnp.arange(n, dtype=jnp.int32), state.x.dtype)
        m = _pick(scene.masses, code, state.x.dtype)
        e = m * c * c
        temps = []
        for i in range(len(scene.species)):
            one = code == i
            temps.append(jnp.sum(jnp.where(one, e, 0.0)) / jnp.sum(one))
        return 2.0 * state.log_v0 + jnp.log(jnp.stack(temps))

    @staticmethod
    def check(scene, cfg):
        """Refuse what the collision loops cannot run: passive species, weights other than
        ``x_b``, an empty species (each member of a sweep)."""
        if any(scene.is_passive() if hasattr(scene, "is_passive") else ()):
            raise ValueError(
                f"passive species ({type(scene).__name__}: a species whose collisions do not act "
                "back) are simulated only in the Impurity scene; give every species of a scene "
                "of one's own a fraction > 0 and a gain for every partner")
        import jax

        from superstat._validation import is_inspectable

        leaves = jax.tree_util.tree_leaves(scene)
        if not all(is_inspectable(v) for v in leaves):
            return
        n_members = max([int(np.size(v)) for v in leaves] + [1])
        if n_members == 1:
            ch = scene.channels()
            x = np.asarray([float(v) for v in scene.fractions])
            w = np.asarray(ch.weight, dtype=np.float64)
            if w.shape != (x.size, x.size) or not np.allclose(w, x[None, :], rtol=0, atol=1e-12):
                raise ValueError(
                    f"channels().weight of {type(scene).__name__} must be w_ab = x_b (partners "
                    f"are picked uniformly by the collision loops), got {ch.weight} for "
                    f"fractions {tuple(x.tolist())}")
        codes = SceneRules.compiled_tables(scene, cfg, n_members)[0] if len(
            scene.species) <= MAX_COMPILED_SPECIES else None
        if codes is None:
            return
        for i, name in enumerate(scene.species):
            count = np.sum(codes[:, : cfg.n_particles] == i, axis=1)
            if np.any(count < 1):
                raise ValueError(
                    f"n_particles={cfg.n_particles} leaves species {name} of "
                    f"{type(scene).__name__} empty (fractions {tuple(scene.fractions)}): raise "
                    "n_particles or the species' fraction")

    @staticmethod
    def species(scene, cfg):
        """(N,) int8 labels ``1 .. S`` in species order (a scalar scene; a sweep has none)."""
        n = cfg.n_particles
        sizes = _host(scene).sizes(n)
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
        """``v_i`` from ``species``, partners from all particles, ``f_ab = g_ab`` per partner."""
        labels = np.asarray(run.species)
        SceneRules.check_source(scene, species)
        g = scene.channels().g
        vel = np.asarray(run.velocities)[:, keep]  # (E, K, N)
        own = vel[..., labels == species].reshape(-1)
        lab = np.broadcast_to(labels, vel.shape).reshape(-1)
        f = np.array([g[species - 1][b] for b in range(len(scene.species))])
        return dict(samples=own, partner_velocities=vel.reshape(-1), partner_f=f[lab - 1])
