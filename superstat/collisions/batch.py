"""The batch scheme: a fraction f of the particles collides at every step.

This is the seed's scheme ("a predefined fraction of particles at each time
step is randomly picked up and made to collide", Sec. II). Each step pairs
``K = floor(f N / 2)`` disjoint random pairs, drawn as the images of positions
``0 .. 2K-1`` under a fresh keyed bijection of ``[0, N)``
(:mod:`superstat.collisions.feistel`); one gather and one scatter of packed
rows ``[c, S]`` apply the step for all ensemble members at once (the members'
tables are laid end to end, so the scatter has unique in-bounds indices). A
step lasts ``dt = 2K/N`` units of t (t counts collisions per particle).

Bias: the scheme is exact only as ``f -> 0``. With ``f = 1`` every particle
collides exactly once per step and a Gaussian stays Gaussian for ever
(docs/theory.md §2.5); each ``f`` has its own stationary shape. The
measured bias against the exact scheme is in benchmarks/collisions.md.

The rows of a passive species (the impurities of an Impurity scene, or a
passive species of a scene of one's own: the ``n_impurities`` rows after the
``N`` colliding ones) collide with probability ``2K/N`` per step each, with a
uniformly chosen colliding particle (after the fluid's step), with the gain
``g_ab`` of the scene's ``gains`` by the partner's species and no effect on the
partner.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from superstat.collisions.feistel import feistel_indices
from superstat.collisions.kernels import collide, member_scene, pair_coefficients
from superstat.collisions.state import Info, initial_fields, start

__all__ = ["BatchState", "init", "batch_step_members"]


class BatchState(NamedTuple):
    """One member's state in the batch scheme.

    x: (N + n_imp, n_cols) rows ``[c, S]`` (fluid first, then impurities).
    log_v0: scalar, ``log v0(t)`` (``v0(0) = 1``).
    block, within: int32 counters; steps done = ``block * B + within`` with
        ``B = cfg.units_per_block`` steps between renormalisations.
    n_steps: int32, steps taken (the per-step key is ``fold_in(key, n_steps)``).
    counts: (N + n_imp,) int32 collisions per particle, or shape (0,) when
        ``cfg.track_counts`` is off (a fixed pytree whatever the options).
    S_exp: int32, the stored S are ``2^-S_exp`` times S in units of ``v0(t)^2``
        (:mod:`superstat.collisions.state`).
    """

    x: jax.Array
    log_v0: jax.Array
    block: jax.Array
    within: jax.Array
    n_steps: jax.Array
    counts: jax.Array
    S_exp: jax.Array


def init(key, scene, cfg, *, jax_stream: bool = True) -> BatchState:
    """Gaussian initial state (:func:`~superstat.collisions.state.initial_rows`), renormalised.

    The key is split as in :func:`superstat.collisions.exact.init` (the second
    half unused here), so both schemes start from the same velocities.
    ``jax_stream`` is accepted for symmetry with the exact scheme (nothing here
    depends on it).
    """
    kv, _ = jax.random.split(key)
    return start(BatchState(**initial_fields(kv, scene, cfg)), scene, cfg)

_PROMISE = "promise_in_bounds"


def batch_step_members(keys, states: BatchState, scene, cfg, scene_axis=None):
    """One batch step of every member (states batched along axis 0).

    ``keys`` (members,) are this step's keys; the driver uses
    ``fold_in(member_key, n_steps)``. ``within`` and ``n_steps`` advance by one.
    """
    x3 = states.x
    e, rows, cols = x3.shape
    dtype = x3.dtype
    n, k = cfg.n_particles, cfg.n_pairs
    sc = member_scene(scene, scene_axis)
    if cfg.n_impurities:
        kf, ki = jnp.moveaxis(jax.vmap(jax.random.split)(keys), 1, 0)
    else:  # no second stream needed: fewer small ops per step
        kf, ki = keys, None
    local = jax.vmap(lambda kk: feistel_indices(kk, n, 2 * k))(kf)  # (e, 2k)
    off = (jnp.arange(e, dtype=jnp.int32) * rows)[:, None]
    flat_idx = (local + off).reshape(-1)
    x = x3.reshape(e * rows, cols)
    got = x.at[flat_idx].get(mode=_PROMISE, unique_indices=True).reshape(e, 2 * k, cols)
    ia, ib = local[:, :k], local[:, k:]
    gab, gba = pair_coefficients(sc, cfg, ia, ib, dtype)
    na, nb = collide(got[:, :k], got[:, k:], gab, gba, cfg.track_S)
    new_rows = jnp.concatenate([na, nb], axis=1).reshape(e * 2 * k, cols)
    x = x.at[flat_idx].set(new_rows, mode=_PROMISE, unique_indices=True).reshape(e, rows, cols)
    counts = states.counts
    if cfg.track_counts:
        counts = (
            counts.reshape(-1)
            .at[flat_idx]
            .add(1, mode=_PROMISE, unique_indices=True)
            .reshape(e, rows)
        )
    n_applied = jnp.full((e,), k, jnp.int32)
    if cfg.n_impurities:
        m = cfg.n_impurities

        def draws(kk):
            ku, kj = jax.random.split(kk)
            hit = jax.random.uniform(ku, (m,), dtype) < (2.0 * k / n)
            return hit, jax.random.randint(kj, (m,), 0, n, dtype=jnp.int32)

        hit, j = jax.vmap(draws)(ki)
        w = x[:, n:]
        v = jnp.take_along_axis(x, j[:, :, None], axis=1)
        rows_p = (n + jnp.arange(m, dtype=jnp.int32))[None, :]
        g, _ = pair_coefficients(sc, cfg, rows_p, j, dtype)  # the passive row's gain; g_ba unused
        nw, _ = collide(w, v, g, jnp.zeros((), dtype), cfg.track_S)
        x = x.at[:, n:].set(jnp.where(hit[:, :, None], nw, w))
        if cfg.track_counts:
            counts = counts.at[:, n:].add(hit.astype(jnp.int32))
        n_applied = n_applied + jnp.sum(hit, axis=1, dtype=jnp.int32)
    new = states._replace(x=x, counts=counts, within=states.within + 1, n_steps=states.n_steps + 1)
    return new, Info(n_applied=n_applied, events=jnp.stack([ia, ib], axis=-1))
