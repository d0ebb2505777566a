"""What each scene supplies to the collision code: one module per scene.

A scene's rules say how its particles collide (``pair_coefficients``, seed
Eq. (1)), what its masses are (``masses``), how its fluid temperature and
species temperatures are measured (``fluid_moments``, ``log_temperatures``),
what it refuses (``check``), how its rows are labelled (``species``), and
which velocities a Langevin renewal draws from a run of it (``pools``,
docs/theory.md Eq. (5)-(8)). The generic code finds them by the type of the
scene with :func:`rules_for`. Adding a scene is one new module here that
calls :func:`register` with its scene class, plus its tests.

The numba backend (:mod:`superstat.collisions.numba_exact`) keeps its own
coefficient tables by ``cfg.kind``.
"""

from superstat.collisions.rules._registry import register, registered, rules_for

# isort: off
# registration order is the order the scenes are named in messages
from superstat.collisions.rules import pure  # noqa: F401
from superstat.collisions.rules import mixture  # noqa: F401
from superstat.collisions.rules import impurity  # noqa: F401
# isort: on

__all__ = ["register", "registered", "rules_for"]
