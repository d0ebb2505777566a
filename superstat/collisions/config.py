"""Static settings of a collision run: what fixes shapes and control flow.

A :class:`CollisionConfig` is hashable and holds only Python values, so it can
be a static argument of ``jax.jit``; the physical parameters stay in the scene
(traced). :func:`make_config` validates the user's settings before anything is
compiled.

Time: ``t`` counts collisions per particle. The *exact* scheme advances by
events (one pair collision, or one impurity collision), ``rate = N/2 + n_imp``
events per unit ``t``. The *batch* scheme advances by steps of
``dt = 2 K / N`` with ``K = floor(f N / 2)`` disjoint pairs per step.
"""

from __future__ import annotations

import dataclasses
import math

from superstat._precision import resolve_dtype
from superstat._validation import check_choice, check_int, check_range
from superstat.collisions.rules import rules_for
from superstat.collisions.schemes import DEFAULT_FRACTION, SCHEMES

__all__ = ["CollisionConfig", "make_config", "DEFAULT_FRACTION", "OBSERVABLES", "METHODS"]

#: Default fraction of particles collided per batch step. Chosen by measurement
#: (benchmarks/collisions.md): its stationary-shape bias is below the Monte
#: Carlo noise of a default run.

METHODS = tuple(sorted(SCHEMES))
OBSERVABLES = ("velocities", "S", "temperature", "counts", "ecf", "histogram")


@dataclasses.dataclass(frozen=True)
class CollisionConfig:
    """Static description of the kernel built for one scene.

    Attributes: ``method``, ``n_particles`` (fluid particles N),
    ``n_impurities``, ``n_pairs`` (K per batch step), ``n_candidates`` (fresh
    candidate events per exact step), ``fraction``, ``track_S``,
    ``track_counts``, ``dtype`` (a string).
    """

    method: str
    n_particles: int
    n_impurities: int
    n_pairs: int
    n_candidates: int
    fraction: float
    track_S: bool
    track_counts: bool
    dtype: str

    @property
    def n_rows(self) -> int:
        """Rows of the particle table: fluid particles then impurities."""
        return self.n_particles + self.n_impurities

    @property
    def n_cols(self) -> int:
        """Columns of the particle table: ``c`` and (if tracked) ``S``."""
        return 2 if self.track_S else 1

    @property
    def units_per_t(self) -> float:
        """Counter units (batch steps or exact events) per unit of t."""
        return SCHEMES[self.method].units_per_t(self)

    @property
    def units_per_block(self) -> int:
        """Counter units between renormalisations: at most one unit of t."""
        return max(1, int(math.floor(self.units_per_t)))


def make_config(
    scene,
    *,
    n_particles: int,
    method: str = "batch",
    fraction: float | None = None,
    n_impurities: int = 0,
    dtype="float64",
    observe=("velocities", "S", "temperature"),
) -> CollisionConfig:
    """Validate the settings and build the static :class:`CollisionConfig`.

    ``fraction=None`` means :data:`DEFAULT_FRACTION`, raised to ``2/N`` (one
    pair per step) for small N. Raises ``ValueError`` naming the parameter
    for: fewer than 2 particles, ``fraction`` outside (0, 1] or too small to
    pair anyone, an unknown method, dtype or observable, impurities in a scene
    without a passive species, none in a scene with one.
    """
    rules = rules_for(scene)
    n = check_int("n_particles", n_particles, 2, 2**30)
    check_choice("method", method, METHODS)
    if fraction is None:  # the default, but at least one pair per step
        fraction = min(1.0, max(DEFAULT_FRACTION, 2.0 / n))
    f = check_range("fraction", fraction, 0.0, 1.0, lo_open=True)
    dt = resolve_dtype(dtype)
    if isinstance(observe, str):
        observe = (observe,)
    for name in observe:
        check_choice("observe", name, OBSERVABLES)
    if rules.has_impurities:
        n_imp = check_int("n_impurities", n_impurities, 1, 2**30)
    else:
        n_imp = check_int("n_impurities", n_impurities, 0, 0)
    k = int(math.floor(f * n / 2))
    SCHEMES[method].check_pairs(k, n, f)
    kc = max(4, int(math.ceil(1.2 * math.sqrt(n + n_imp))))
    return CollisionConfig(
        method=method,
        n_particles=n,
        n_impurities=n_imp,
        n_pairs=max(k, 1),
        n_candidates=kc,
        fraction=f,
        track_S="S" in observe,
        track_counts="counts" in observe,
        dtype=str(dt),
    )
