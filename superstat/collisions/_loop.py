"""The run loop of :func:`~superstat.collisions.simulate`: stop to stop, observing and saving.

At each stop of the :class:`~superstat.collisions._schedule.Schedule` the
members are advanced (JAX: :func:`~superstat.collisions.driver.advance`;
numba: ``advance_host`` of :mod:`~superstat.collisions.numba_exact` or
:mod:`~superstat.collisions.numba_batch`), observed when
the stop is an observation time (once per requested time, so repeated times
repeat the snapshot), and written to the checkpoint when one is due.
"""

from __future__ import annotations

import jax
import numpy as np

from superstat.collisions.driver import advance

__all__ = ["jax_stepper", "numba_stepper", "run_loop"]


def jax_stepper(ens, cfg, big):
    """``advance(states, u) -> states`` on any JAX device."""

    def step_to(states, u):
        return advance(states, ens.keys, ens.scene, np.int32(u // big), np.int32(u % big),
                       cfg=cfg, scene_axis=ens.scene_axis)

    return step_to


def numba_stepper(scene, cfg, key_data, n_e):
    """``advance(states, u) -> states`` on the host (states: writable NumPy copies),
    by the compiled loop of the scheme ``cfg.method``."""
    from superstat.collisions import numba_exact
    from superstat.collisions.schemes import scheme_of

    seeds = numba_exact.member_seeds(key_data)
    tables = numba_exact.coefficient_tables(scene, cfg, n_e)
    advance_host = scheme_of(cfg).compiled_module().advance_host

    def step_to(states, u):
        advance_host(states, seeds, tables, u, cfg)
        return states

    return step_to


def host_states(states):
    """Writable, C-contiguous NumPy copies of batched states (numba backend)."""
    return jax.tree_util.tree_map(lambda a: np.array(a, order="C", copy=True), states)


def run_loop(states, step_to, observer, scene, sched, *, done=0, obs=None, save=None,
             progress=False):
    """Advance ``states`` through the stops after ``done``; returns ``(states, obs)``.

    ``obs``: name -> list of snapshots taken so far (extended in place);
    ``save(states, done, obs)``: called where the schedule checkpoints (or None).
    """
    obs = {} if obs is None else obs
    stops = sched.stops
    todo = [u for u in stops if u > done] if done else stops
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(stops), initial=len(stops) - len(todo), desc="collisions", unit="stop")
    n_seen = len(next(iter(obs.values()), []))
    for u in todo:
        states = step_to(states, u)
        if sched.observed(u):
            o = jax.device_get(observer(states, scene))
            repeats = sched.units.count(u) if n_seen < len(sched.units) else 0
            for _ in range(repeats):
                for name, val in o.items():
                    obs.setdefault(name, []).append(np.asarray(val))
                n_seen += 1
        if bar is not None:
            bar.update(1)
        if save is not None and sched.checkpoints_at(u):
            save(states, u, obs)
    if bar is not None:
        bar.close()
    return states, obs
