"""The registry of scene rules, keyed by scene class."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

__all__ = ["register", "registered", "rules_for", "OneSpeciesRules", "empty_tables",
           "member_value", "host_scene", "typed_scene"]

_RULES: dict = {}


def member_value(value, n_members):
    """``value`` (a scene's gain or mass) as float64, one per member (a sweep or a broadcast
    scalar)."""
    return np.broadcast_to(np.asarray(value, np.float64), (n_members,))


def host_scene(scene):
    """``scene`` with its fields as float64 NumPy arrays: what the compiled tables and the
    Langevin pools compute its ``gains`` and ``masses`` from (the arithmetic in float64)."""
    import jax

    return jax.tree_util.tree_map(lambda v: np.asarray(v, np.float64), scene)


def typed_scene(scene, dtype):
    """``scene`` with its fields as JAX arrays of ``dtype``: the collision rule computes the
    scene's ``gains`` in the run's dtype (``simulate`` passes such a scene already)."""
    import jax

    return jax.tree_util.tree_map(lambda v: jnp.asarray(v, dtype), scene)


def empty_tables(cfg, n_members):
    """Zeroed tables of the compiled loop: ``(codes, gab, gba, mass)`` (see ``compiled_tables``)."""
    return (np.zeros((n_members, cfg.n_rows), np.int8), np.zeros((n_members, 3, 3)),
            np.zeros((n_members, 3, 3)), np.ones((n_members, 3)))


class OneSpeciesRules:
    """Defaults of a scene whose fluid is one species of unit mass (pure gas, impurity limit).

    Subclasses supply ``pair_coefficients``, ``masses``, ``log_temperatures``,
    ``pools`` and ``compiled_tables``; these defaults refuse nothing and label
    no species.

    ``compiled_tables(scene, cfg, n_members)``: the host-side tables of the
    compiled exact loop (:mod:`superstat.collisions.numba_exact`), per member:
    a code per row (0 species 1 or the pure gas, 1 species 2, 2 impurity),
    ``g_ab``, ``g_ba`` by code pair (3 x 3) and the mass by code, float64.
    ``compiled_kind``: the loop's code of the scene (0 one unit-mass fluid,
    1 a mass-weighted mixture, 2 a fluid with impurities).
    """

    @staticmethod
    def fluid_moments(c, scene, cfg):
        """``(u, T)`` of the fluid rows ``c`` with unit masses (impurities not counted)."""
        n = cfg.n_particles
        s1 = jnp.sum(c)
        u = s1 / n
        t = (jnp.sum(c * c) - u * s1) / n
        return u, t

    @staticmethod
    def check(scene, cfg):
        """Nothing to refuse."""

    @staticmethod
    def species(scene, cfg):
        """No species labels."""
        return None

    @staticmethod
    def check_source(scene, species):
        """Nothing to refuse (``species`` is not used)."""


def register(scene_cls):
    """Class decorator: the decorated rules serve scenes of type ``scene_cls``."""

    def deco(rules):
        _RULES[scene_cls] = rules
        return rules

    return deco


def registered() -> tuple:
    """The scene classes that have rules, in registration order."""
    return tuple(_RULES)


def _names(article="a "):
    names = [c.__name__ for c in _RULES]
    return article + (", ".join(names[:-1]) + " or " + names[-1] if len(names) > 1 else names[0])


def rules_for(scene, *, article="a ", fallback=None):
    """The rules of ``scene``, or ``ValueError`` naming the known scenes.

    A built-in scene has its own module (found by its type); ``fallback(scene)``
    gives the rules of any other (``None`` when it has none):
    :func:`superstat.collisions.rules.rules_for` passes the scene protocol's
    (:class:`superstat.collisions.rules.generic.SceneRules`).
    """
    for cls in type(scene).__mro__:
        if cls in _RULES:
            return _RULES[cls]
    rules = fallback(scene) if fallback is not None else None
    if rules is not None:
        return rules
    raise ValueError(f"scene must be {_names(article)}, got {type(scene).__name__} (or a scene "
                     "of one's own providing the scene protocol: superstat.scenes.SceneModel, "
                     "docs/scenes.md)")
