"""The ensemble of a run: member keys, initial states, placement, the observer.

Members are independent: member e starts from ``init(keys[e], scene_e, cfg)``
and its stream depends on its own key only (see
:mod:`superstat.collisions.driver`). A swept scene (fields of length
``n_ensembles``) gives member e its own parameters (``scene_axis = 0``).
"""

from __future__ import annotations

import dataclasses
import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from superstat.collisions.observe import observe_member
from superstat.collisions.schemes import init

__all__ = ["Ensemble", "scene_axis", "member_keys", "resolve_sharding", "place",
           "init_ensemble", "make_observer"]


class Ensemble(NamedTuple):
    """Batched initial ``states``, member ``keys``, the scene as arrays of the
    run's dtype (``scene``) and its member axis (``scene_axis``: 0 or None)."""

    states: object
    keys: jax.Array
    scene: object
    scene_axis: int | None


def scene_axis(scene, n_ensembles):
    """0 if the scene's fields are 1-D arrays of length n_ensembles (a sweep), else None."""
    nd = {int(np.ndim(v)) for v in jax.tree_util.tree_leaves(scene)}
    if nd == {0}:
        return None
    if nd != {1}:
        shapes = {f.name: np.shape(getattr(scene, f.name)) for f in dataclasses.fields(scene)}
        raise ValueError(
            "scene fields must be scalars, or all 1-D arrays (a sweep) of length n_ensembles; "
            f"got shapes {shapes}"
        )
    lengths = {int(np.shape(v)[0]) for v in jax.tree_util.tree_leaves(scene)}
    if lengths != {n_ensembles}:
        raise ValueError(
            f"a swept scene needs fields of length n_ensembles={n_ensembles}, got {lengths}"
        )
    return 0


def member_keys(key, n_e):
    """Member keys: ``split(key, n_ensembles)``, or ``key`` if it holds one per member."""
    if not jnp.issubdtype(key.dtype, jax.dtypes.prng_key):
        key = jax.random.wrap_key_data(jnp.asarray(key, jnp.uint32))
    if key.ndim == 0:
        return jax.random.split(key, n_e)
    if key.shape != (n_e,):
        raise ValueError(f"key must be one key or {n_e} member keys, got shape {key.shape}")
    return key


def place(tree, sharding):
    """Every leaf of ``tree`` put on ``sharding``."""
    return jax.tree_util.tree_map(lambda a: jax.device_put(a, sharding), tree)


def resolve_sharding(sharding, n_ensembles):
    """``None``, or the sharding of the member axis (``"auto"``: over this process's devices)."""
    if sharding is None:
        return None
    if sharding == "auto":
        devs = jax.local_devices()  # this process's devices (all of them in a one-process run)
        if len(devs) < 2 or n_ensembles % len(devs):
            return None
        mesh = jax.sharding.Mesh(np.array(devs), ("ensemble",))
        return jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("ensemble"))
    if isinstance(sharding, jax.sharding.Sharding):
        return sharding
    raise ValueError(f"sharding must be None, 'auto' or a jax.sharding.Sharding, got {sharding!r}")


@functools.partial(jax.jit, static_argnums=(2, 3, 4))
def _init_members(keys, scene_j, cfg, axis, jax_stream):
    """Every member's initial state (``init`` vmapped over the keys), as one compiled
    program: drawn op by op, the vmapped draw compiled each of its few dozen
    operations apart (about 2 s on a CPU). ``cfg``, ``axis`` and ``jax_stream`` are
    static: one compilation per setting."""
    return jax.vmap(lambda k, sc: init(k, sc, cfg, jax_stream=jax_stream),
                    in_axes=(0, axis))(keys, scene_j)


def init_ensemble(key, scene, cfg, n_e, sharding=None, *, jax_stream=True) -> Ensemble:
    """The :class:`Ensemble` of ``n_e`` members (placed on ``sharding`` when given);
    ``jax_stream=False`` for the compiled loop, which draws its own events."""
    axis = scene_axis(scene, n_e)
    keys = member_keys(key, n_e)
    scene_j = jax.tree_util.tree_map(lambda v: jnp.asarray(v, jnp.dtype(cfg.dtype)), scene)
    states = _init_members(keys, scene_j, cfg, axis, jax_stream)
    if sharding is not None:
        states = place(states, sharding)
        keys = place(keys, sharding)
        if axis is not None:
            scene_j = place(scene_j, sharding)
    return Ensemble(states, keys, scene_j, axis)


def make_observer(cfg, names, scene_axis, ecf_k=None, hist_edges=None):
    """Jitted ``(states, scene) -> {name: (members, ...)}`` of the observables ``names``."""
    dtype = jnp.dtype(cfg.dtype)
    ek = jnp.asarray(np.zeros((0,)) if ecf_k is None else ecf_k, dtype)
    he = jnp.asarray(np.zeros((2,)) if hist_edges is None else hist_edges, dtype)
    return jax.jit(
        jax.vmap(lambda s, sc: observe_member(s, sc, cfg, names, ek, he), in_axes=(0, scene_axis))
    )
