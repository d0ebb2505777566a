r"""Collision schemes as objects: :class:`Exact` and :class:`Batch`.

A scheme says *how* the collisions of Eq. (1) are put in time:

* :class:`Exact` -- the continuous-time process: every particle collides at
  Poisson rate 1 with a uniformly drawn partner, so ``t`` counts collisions
  per particle and the mean-field law obeys the Boltzmann equation
  ``dF/dt = -F(k) + F(pk) F(qk)`` (docs/theory.md §2.2, §2.6).
* :class:`Batch` -- the seed's scheme: at each step a fraction ``f`` of the
  particles is paired at random and collides; ``t = steps * f``. It is a
  discrete map with its own stationary law (docs/theory.md §2.5); ``f = 1``
  keeps a Gaussian Gaussian for ever.

Each scheme object is frozen and validated on construction, and owns what
depends on the scheme: the module with its state, ``init`` and all-members
step (:mod:`superstat.collisions.batch`, :mod:`superstat.collisions.exact`),
its time units, and the keyword arguments by which the lower layers name it.
A string is accepted only as a short name (``"exact"``, ``"batch"``) by
:func:`as_scheme`, for the command line.

Example::

    >>> from superstat.collisions.schemes import Batch, Exact, as_scheme
    >>> Batch(fraction=0.05).fraction
    0.05
    >>> as_scheme("exact") == Exact()
    True
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar

from superstat._validation import check_range, show
from superstat.collisions import batch as _batch
from superstat.collisions import exact as _exact

DEFAULT_FRACTION = 0.02
"""The batch scheme's default fraction of the particles paired per step."""

__all__ = [
    "Scheme",
    "Exact",
    "Batch",
    "as_scheme",
    "SCHEMES",
    "DEFAULT_FRACTION",
    "DEFAULT_SCHEME",
    "scheme",
    "scheme_of",
    "is_discrete",
    "choose_backend",
    "init",
]

class Scheme:
    """Base of the collision schemes. Subclasses set ``name``, ``discrete`` and
    ``compiled_by_default`` (whether ``backend="auto"`` picks the compiled CPU loop)."""

    name: ClassVar[str]
    discrete: ClassVar[bool]
    compiled_by_default: ClassVar[bool]

    @property
    def fraction(self) -> float | None:
        """Fraction of the particles paired per step; ``None`` for a continuous-time scheme."""
        return None

    @classmethod
    def module(cls):
        """The module with this scheme's state, ``init`` and all-members step."""
        raise NotImplementedError

    @staticmethod
    def units_per_t(cfg) -> float:
        """Counter units (batch steps or exact events) per unit of t for ``cfg``."""
        raise NotImplementedError

    @staticmethod
    def check_pairs(n_pairs: int, n_particles: int, fraction: float) -> None:
        """Refuse a setting under which the scheme makes no progress (ValueError)."""

    @staticmethod
    def compiled_module():
        """The module of the compiled CPU loop (numba) of this scheme."""
        raise NotImplementedError

    @staticmethod
    def advance_within(states, target_within, step_keys, scene, cfg, scene_axis):
        """Advance batched member ``states`` to ``within = target_within`` (jit-traceable);
        ``step_keys(states)`` gives each member's key of its next step."""
        raise NotImplementedError

    @staticmethod
    def step_members(keys, states, scene, cfg, limit, scene_axis=None):
        """One step of every member: ``(states, Info)``; ``limit`` caps exact events."""
        raise NotImplementedError

    def kwargs(self) -> dict:
        """``{"method": name, "fraction": f}``: how the lower layers name this scheme."""
        return {"method": self.name, "fraction": self.fraction}

    def label(self) -> str:
        """A short human-readable description, e.g. ``"batch (f = 0.02)"``."""
        return self.name


@dataclasses.dataclass(frozen=True)
class Exact(Scheme):
    """The continuous-time process, exactly (docs/theory.md §2.6).

    Every particle collides at Poisson rate 1; ``t`` counts collisions per
    particle. The mean-field law is the Boltzmann equation's, whose scaling
    state is Eq. (2) with Beck's n = 3 exactly.
    """

    name: ClassVar[str] = "exact"
    discrete: ClassVar[bool] = False
    compiled_by_default: ClassVar[bool] = True

    @classmethod
    def module(cls):
        return _exact

    @staticmethod
    def units_per_t(cfg) -> float:
        # one event is one pair collision: N/2 per unit of t, plus one per impurity
        return cfg.n_particles / 2.0 + cfg.n_impurities

    @staticmethod
    def compiled_module():
        from superstat.collisions import numba_exact

        return numba_exact

    @staticmethod
    def advance_within(states, target_within, step_keys, scene, cfg, scene_axis):
        import jax.numpy as jnp
        from jax import lax

        def cond(s):
            return jnp.any(s.within < target_within)

        def body(s):
            lim = target_within - s.within
            return _exact.exact_step_members(step_keys(s), s, scene, cfg, lim, scene_axis)[0]

        return lax.while_loop(cond, body, states)

    @staticmethod
    def step_members(keys, states, scene, cfg, limit, scene_axis=None):
        return _exact.exact_step_members(keys, states, scene, cfg, limit, scene_axis)


@dataclasses.dataclass(frozen=True)
class Batch(Scheme):
    """The seed's batch scheme: a fraction ``fraction`` of the particles paired per step.

    ``t = steps * fraction`` collisions per particle. A discrete map with its
    own stationary law (docs/theory.md §2.5,
    :func:`superstat.theory.batch_stationary_cf`); ``fraction`` in ``(0, 1]``.
    """

    fraction: float = DEFAULT_FRACTION
    name: ClassVar[str] = "batch"
    discrete: ClassVar[bool] = True
    compiled_by_default: ClassVar[bool] = True

    def __post_init__(self):
        f = check_range("fraction", self.fraction, 0.0, 1.0, lo_open=True)
        object.__setattr__(self, "fraction", f)

    @classmethod
    def module(cls):
        return _batch

    @staticmethod
    def units_per_t(cfg) -> float:
        # one step pairs n_pairs pairs: 2 n_pairs / N collisions per particle
        return cfg.n_particles / (2.0 * cfg.n_pairs)

    @staticmethod
    def check_pairs(n_pairs: int, n_particles: int, fraction: float) -> None:
        if n_pairs < 1:
            raise ValueError(
                f"fraction={fraction:g} with n_particles={n_particles} pairs nobody per step: "
                f"need fraction >= {2 / n_particles:g}"
            )

    @staticmethod
    def compiled_module():
        from superstat.collisions import numba_batch

        return numba_batch

    @staticmethod
    def advance_within(states, target_within, step_keys, scene, cfg, scene_axis):
        from jax import lax

        def one(_, s):
            return _batch.batch_step_members(step_keys(s), s, scene, cfg, scene_axis)[0]

        return lax.fori_loop(0, target_within - states.within[0], one, states)

    @staticmethod
    def step_members(keys, states, scene, cfg, limit, scene_axis=None):
        return _batch.batch_step_members(keys, states, scene, cfg, scene_axis)

    def label(self) -> str:
        return f"batch (f = {self.fraction:g})"


SCHEMES = {"exact": Exact, "batch": Batch}
"""Short names of the schemes (for the command line)."""

DEFAULT_SCHEME = Exact()
"""The scheme of :func:`~superstat.collisions.simulate`, :func:`superstat.plan` and
:func:`superstat.beck_test` when none is given: the continuous-time process."""


def as_scheme(scheme=None, *, fraction=None) -> Scheme:
    """A :class:`Scheme` from a scheme object, a short name or ``None`` (:data:`DEFAULT_SCHEME`).

    ``fraction`` applies only to the batch scheme given by name (a
    :class:`Batch` object carries its own); with the exact scheme it is
    refused rather than ignored.
    """
    if scheme is None:
        scheme = DEFAULT_SCHEME
        if fraction is not None:
            raise ValueError(
                f"fraction={show(fraction)} applies only to the batch scheme, and the default "
                f"scheme is {DEFAULT_SCHEME.name!r}: give scheme=Batch(fraction=...) or "
                "method='batch'"
            )
    if isinstance(scheme, Scheme):
        if fraction is not None and fraction != scheme.fraction:
            raise ValueError(
                f"fraction={show(fraction)} given with the scheme object {scheme!r}: "
                "set the fraction on the object, Batch(fraction=...)"
            )
        return scheme
    if isinstance(scheme, str) and scheme in SCHEMES:
        cls = SCHEMES[scheme]
        if cls is Batch:
            return Batch(DEFAULT_FRACTION if fraction is None else fraction)
        if fraction is not None:
            raise ValueError(
                f"fraction={show(fraction)} applies only to the batch scheme; "
                f"scheme {scheme!r} has no fraction"
            )
        return cls()
    raise ValueError(
        f"scheme must be Exact(), Batch(fraction=...) or one of {sorted(SCHEMES)}, "
        f"got {scheme!r}"
    )


def choose_backend(backend: str, method: str) -> str:
    """``"jax"`` or ``"numba"`` for a requested ``backend`` (``"auto"``, ``"jax"``, ``"numba"``).

    ``"auto"`` is ``"numba"`` for a scheme whose ``compiled_by_default`` is set
    (both built-in schemes: their compiled loops are several times faster per
    collision than the JAX route on a CPU, benchmarks/collisions.md) when numba
    is installed and JAX's default device is the CPU, ``"jax"`` otherwise (on an
    accelerator); the rule of :func:`superstat.collisions.simulate`.
    """
    if backend != "auto":
        return backend
    import jax

    from superstat.collisions import numba_exact

    use = SCHEMES[method].compiled_by_default and jax.default_backend() == "cpu"
    return "numba" if use and numba_exact.available() else "jax"


def is_discrete(method: str) -> bool:
    """Whether the scheme named ``method`` is a discrete map in time (the batch scheme), so
    that its mean-field law is the map's own; False for a continuous-time scheme."""
    return SCHEMES[method].discrete


def scheme_of(cfg) -> type:
    """The scheme class named by ``cfg.method`` (see :class:`CollisionConfig`)."""
    return SCHEMES[cfg.method]


def scheme(cfg):
    """The module of the scheme named by ``cfg.method`` (see :class:`CollisionConfig`)."""
    return SCHEMES[cfg.method].module()


def init(key, scene, cfg, *, jax_stream: bool = True):
    """One member's initial state in the scheme of ``cfg`` (``BatchState`` or ``ExactState``);
    ``jax_stream=False`` skips what only the JAX step reads (see ``exact.init``)."""
    return scheme(cfg).init(key, scene, cfg, jax_stream=jax_stream)
