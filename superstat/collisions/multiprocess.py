"""``simulate`` across processes with JAX's multi-controller runtime.

Ensemble members are independent, so a run of ``E`` members spreads over the
``P`` processes of a ``jax.distributed`` job (one or several hosts): process
``p`` runs the contiguous share of members ``[p * m, min((p + 1) m, E))``,
``m = ceil(E / P)``, from the same member keys ``split(key, E)`` that a
one-process run uses, and the snapshots are gathered to every process with
``jax.experimental.multihost_utils.process_allgather``. Member ``e``'s stream
does not depend on which members run beside it
(:func:`superstat.collisions.simulate`, reproducibility (2)), so every
member's result equals that of a one-process run: collision counts exactly,
floating-point values to rounding (the JAX backend's batch shape may differ)
and bit for bit with ``backend="numba"``. Every process returns the whole
:class:`~superstat.collisions.GasRun`.

Launch one process per host (or per core group) after
``jax.distributed.initialize(...)``; see README.md ("Past one machine").
A process whose share is empty (``E < P``) runs member 0 and discards it, so
that every process takes part in the gather. Checkpoints are per process:
``run.npz`` becomes ``run.process<p>of<P>.npz``.
"""

from __future__ import annotations

import dataclasses
import os

import jax
import numpy as np

__all__ = ["share", "simulate_across_processes"]

# GasRun fields with a leading member axis
_MEMBER_FIELDS = ("log_v0", "velocities", "S", "log_temperature", "impurity_velocities",
                  "impurity_S", "log_S_scale", "collision_counts", "ecf", "histogram")


def share(n_ensembles: int, n_processes: int, index: int) -> tuple[int, int, int]:
    """``(lo, hi, m)``: process ``index`` runs members ``lo .. hi - 1``; ``m`` per process."""
    m = -(-int(n_ensembles) // int(n_processes))
    lo = min(index * m, n_ensembles)
    return lo, min(lo + m, n_ensembles), m


def _per_process_path(path, p, n):
    root, ext = os.path.splitext(os.fspath(path))
    return f"{root}.process{p}of{n}{ext or '.npz'}"


def simulate_across_processes(simulate, keys, scene, scene_axis, *, n_ensembles, checkpoint,
                              **kw):
    """Run this process's share of ``simulate`` and gather every member's snapshots.

    ``keys``: all ``n_ensembles`` member keys; ``scene_axis``: 0 for a swept
    scene (its fields are sliced like the members), else None.
    """
    from jax.experimental import multihost_utils

    n_p, p = jax.process_count(), jax.process_index()
    lo, hi, m = share(n_ensembles, n_p, p)
    idx = np.arange(lo, hi) if hi > lo else np.array([0])
    local_scene = scene
    if scene_axis is not None:
        local_scene = jax.tree_util.tree_map(lambda v: np.asarray(v)[idx], scene)
    ck = None if checkpoint is None else _per_process_path(checkpoint, p, n_p)
    run = simulate(keys[idx], local_scene, n_ensembles=len(idx), checkpoint=ck,
                   processes="local", **kw)
    gathered = {}
    for name in _MEMBER_FIELDS:
        a = getattr(run, name)
        if a is None:
            continue
        pad = np.zeros((m,) + a.shape[1:], a.dtype)
        pad[: len(idx)] = a
        allp = np.asarray(multihost_utils.process_allgather(pad, tiled=False))  # (P, m, ...)
        parts = [allp[q, : share(n_ensembles, n_p, q)[1] - share(n_ensembles, n_p, q)[0]]
                 for q in range(n_p)]
        gathered[name] = np.concatenate(parts, axis=0)
    return dataclasses.replace(run, scene=scene, **gathered)
