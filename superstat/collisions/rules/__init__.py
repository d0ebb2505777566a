"""What each scene supplies to the collision code: one module per scene.

A scene's rules say how its particles collide (``pair_coefficients``, seed
Eq. (1)), what its masses are (``masses``), how its fluid temperature and
species temperatures are measured (``fluid_moments``, ``log_temperatures``),
what it refuses (``check``), how its rows are labelled (``species``), and
which velocities a Langevin renewal draws from a run of it (``pools``,
docs/theory.md Eq. (5)-(8)). The generic code finds them by the type of the
scene with :func:`rules_for`. The built-in scenes have one module each here,
which reads its gains and masses off the scene (``gains``, ``masses``: the one
source of its collision channels) and keeps its own layout of the rows (scalar
coefficients for the pure gas, for speed); any other scene gets its rules read
off the scene protocol (:mod:`.generic`, docs/scenes.md), passive species
included, so adding a scene needs no module here.

The compiled loops (:mod:`superstat.collisions.numba_exact`) take each
scene's ``compiled_tables`` (codes per row, gains by code pair, masses).
"""

from superstat.collisions.rules import _registry
from superstat.collisions.rules._registry import register, registered
from superstat.collisions.rules.generic import (
    PassiveSceneRules,
    SceneRules,
    follows_protocol,
    passive_flags,
)

# isort: off
# registration order is the order the scenes are named in messages
from superstat.collisions.rules import pure  # noqa: F401
from superstat.collisions.rules import mixture  # noqa: F401
from superstat.collisions.rules import impurity  # noqa: F401
# isort: on

__all__ = ["register", "registered", "rules_for", "SceneRules", "PassiveSceneRules",
           "follows_protocol"]


def _protocol_rules(scene):
    if not follows_protocol(scene):
        return None
    return PassiveSceneRules if any(passive_flags(scene)) else SceneRules


def rules_for(scene, *, article="a "):
    """The rules of ``scene``: its own module's for a built-in scene, else read off the
    scene protocol (:class:`SceneRules`, :class:`PassiveSceneRules` with a passive
    species), else ``ValueError`` naming the known scenes."""
    return _registry.rules_for(scene, article=article, fallback=_protocol_rules)
