"""Direct simulation Monte Carlo of the 1D inelastic Maxwell model (seed Eq. (1)).

Mean-field random binary collisions, jitted, with fixed array shapes, vmapped
over independent ensembles, reproducible from a seed. Time ``t`` counts
collisions per particle; velocities are kept scaled by ``v0(t)`` (temperatures
in units of the initial one) with the centre-of-mass mode projected out; every
particle carries its conditional variance ``S`` so that ``beta = 1/S`` is
Beck's fluctuating inverse temperature (docs/theory.md §2.7).

Public API: :func:`simulate` / :class:`GasRun`, and underneath the pure pair
:func:`init` / :func:`step` on the scheme's own state (:class:`BatchState`,
:class:`ExactState`) built from a :class:`CollisionConfig` (:func:`make_config`).
"""

from superstat.collisions.batch import BatchState, batch_step_members
from superstat.collisions.config import DEFAULT_FRACTION, CollisionConfig, make_config
from superstat.collisions.exact import (
    ExactState,
    draw_events,
    exact_step_members,
    sequential_reference,
)
from superstat.collisions.feistel import feistel_indices
from superstat.collisions.schemes import Batch, Exact, as_scheme, init, scheme_of
from superstat.collisions.simulation import GasRun, simulate
from superstat.collisions.state import Info, renormalise


def step(key, state, scene, cfg, limit=None):
    """One step of the scheme in ``cfg`` for one member: ``(state, Info)``.

    Batch: ``K`` disjoint pairs. Exact: the next run of disjoint events, at most
    ``limit`` (default: no cap beyond ``cfg.n_candidates``). Not jitted; wrap it
    in ``jax.jit``/``lax.scan`` yourself.
    """
    import jax
    import jax.numpy as jnp

    states = jax.tree_util.tree_map(lambda a: a[None], state)
    lim = jnp.asarray([cfg.n_candidates if limit is None else limit], jnp.int32)
    new, info = scheme_of(cfg).step_members(key[None], states, scene, cfg, lim)
    return jax.tree_util.tree_map(lambda a: a[0], (new, info))


__all__ = [
    "simulate",
    "Exact",
    "Batch",
    "as_scheme",
    "GasRun",
    "init",
    "step",
    "renormalise",
    "BatchState",
    "ExactState",
    "Info",
    "CollisionConfig",
    "make_config",
    "DEFAULT_FRACTION",
    "batch_step_members",
    "exact_step_members",
    "draw_events",
    "sequential_reference",
    "feistel_indices",
]
