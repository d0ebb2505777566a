"""The exact continuous-time scheme, vectorised over runs of disjoint events.

The exact N-particle process is a stream of i.i.d. events applied one at a
time: a fluid pair ``(i, j)``, ``i != j`` uniform, or (Impurity scene, or a
passive species of a scene of one's own) an impurity event ``(N + k, j)``
(passive row k, fluid partner j, which it does not change); time advances by
``1 / (N/2 + n_imp)`` per event, so every particle collides at rate 1.

Disjoint events commute, so a run of consecutive pairwise-disjoint events can
be applied in parallel with the same result as one at a time. Each step takes
the pending event carried from the previous step plus ``K_c ~ 1.2 sqrt(N)``
fresh events, finds the length ``L`` of the longest disjoint prefix (capped by
``K_c`` and by the events left before the next stop), applies it, and carries
the first unapplied event as the new pending one. Deferring (never discarding)
that event keeps the applied sequence exactly the i.i.d. stream: which later
candidates are dropped depends only on earlier candidates. Conflicts are found
in ``O(K_c)`` with a persistent int32 table of size ``N + n_imp`` (scatter-min
of the candidate positions, gather back, reset). The expected run length is
about ``sqrt(pi N / 8)``.

:func:`sequential_reference` applies a given event stream one event at a time
in NumPy (small N, for tests).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from superstat.collisions.events import SENTINEL, draw_events
from superstat.collisions.kernels import collide, member_scene, pair_coefficients
from superstat.collisions.state import Info, initial_fields, start

__all__ = ["ExactState", "init", "exact_step_members", "draw_events", "sequential_reference"]


class ExactState(NamedTuple):
    """One member's state in the exact scheme.

    x: (N + n_imp, n_cols) rows ``[c, S]`` (fluid first, then impurities).
    log_v0: scalar, ``log v0(t)`` (``v0(0) = 1``).
    block, within: int32 counters; events done = ``block * B + within`` with
        ``B = cfg.units_per_block`` events between renormalisations.
    n_steps: int32, vectorised steps taken (the per-step key is
        ``fold_in(key, n_steps)``).
    counts: (N + n_imp,) int32 collisions per particle, or shape (0,) when
        ``cfg.track_counts`` is off.
    pending: (2,) int32, the event deferred from the last step (applied first next).
    table: (N + n_imp,) int32 conflict table (``SENTINEL`` between steps).
    S_exp: int32, the stored S are ``2^-S_exp`` times S in units of ``v0(t)^2``
        (:mod:`superstat.collisions.state`).
    """

    x: jax.Array
    log_v0: jax.Array
    block: jax.Array
    within: jax.Array
    n_steps: jax.Array
    counts: jax.Array
    pending: jax.Array
    table: jax.Array
    S_exp: jax.Array


def init(key, scene, cfg, *, jax_stream: bool = True) -> ExactState:
    """Gaussian initial state (:func:`~superstat.collisions.state.initial_rows`), renormalised,
    with the first event of the stream pending.

    ``jax_stream=False`` leaves ``pending`` at ``(0, 0)``: the compiled loop
    (``backend="numba"``) draws its events from its own stream and never reads
    it, and the velocities are the same either way (the key is split first).
    """
    kv, kp = jax.random.split(key)
    pending = draw_events(kp, cfg, 1)[0] if jax_stream else jnp.zeros((2,), jnp.int32)
    state = ExactState(**initial_fields(kv, scene, cfg), pending=pending,
                       table=jnp.full((cfg.n_rows,), SENTINEL, jnp.int32))
    return start(state, scene, cfg)


def exact_step_members(keys, states: ExactState, scene, cfg, limit, scene_axis=None):
    """Apply the next run of disjoint events of every member (batched states).

    ``limit`` (members,) caps the events applied per member; a member with
    ``limit <= 0`` applies nothing and keeps its state, counters and pending
    event (how finished members are masked). Returns ``(states, Info)``.
    """
    x3 = states.x
    e, rows, cols = x3.shape
    dtype = x3.dtype
    kc = cfg.n_candidates
    sc = member_scene(scene, scene_axis)
    fresh = jax.vmap(lambda kk: draw_events(kk, cfg, kc))(keys)  # (e, kc, 2)
    ev = jnp.concatenate([states.pending[:, None, :], fresh], axis=1)  # (e, kc+1, 2)
    a, b = ev[..., 0], ev[..., 1]
    off = (jnp.arange(e, dtype=jnp.int32) * rows)[:, None]
    pos = jnp.broadcast_to(jnp.arange(kc + 1, dtype=jnp.int32), (e, kc + 1))
    slots = jnp.concatenate([a + off, b + off], axis=1).reshape(-1)
    spos = jnp.concatenate([pos, pos], axis=1).reshape(-1)
    table = states.table.reshape(-1).at[slots].min(spos, mode="promise_in_bounds")
    first = table.at[slots].get(mode="promise_in_bounds").reshape(e, 2 * (kc + 1))
    conflict = (first[:, : kc + 1] < pos) | (first[:, kc + 1 :] < pos)
    conflict = conflict.at[:, kc].set(True)
    run = jnp.argmax(conflict, axis=1).astype(jnp.int32)
    lim = jnp.clip(limit, 0, kc).astype(jnp.int32)
    n_app = jnp.minimum(run, lim)
    # reset the touched entries; the reset values depend on `first` so that the
    # gather is ordered before the scatter and the table is updated in place
    reset = jnp.where(first.reshape(-1) < -1, first.reshape(-1), SENTINEL)
    table = table.at[slots].set(reset, mode="promise_in_bounds").reshape(e, rows)
    applied = pos < n_app[:, None]
    x = x3.reshape(e * rows, cols)
    xa = x.at[(a + off).reshape(-1)].get(mode="promise_in_bounds").reshape(e, kc + 1, cols)
    xb = x.at[(b + off).reshape(-1)].get(mode="promise_in_bounds").reshape(e, kc + 1, cols)
    gab, gba = pair_coefficients(sc, cfg, a, b, dtype)
    na, nb = collide(xa, xb, gab, gba, cfg.track_S)
    drop = jnp.int32(e * rows)
    tgt = jnp.concatenate(
        [jnp.where(applied, a + off, drop), jnp.where(applied, b + off, drop)], axis=1
    ).reshape(-1)
    vals = jnp.concatenate([na, nb], axis=1).reshape(-1, cols)
    x = x.at[tgt].set(vals, mode="drop").reshape(e, rows, cols)
    counts = states.counts
    if cfg.track_counts:
        counts = counts.reshape(-1).at[tgt].add(1, mode="drop").reshape(e, rows)
    active = (lim > 0).astype(jnp.int32)
    pending = jnp.take_along_axis(ev, n_app[:, None, None], axis=1)[:, 0, :]
    new = states._replace(
        x=x,
        counts=counts,
        table=table,
        pending=pending,
        within=states.within + n_app,
        n_steps=states.n_steps + active,
    )
    return new, Info(n_applied=n_app, events=ev)


def sequential_reference(c, S, events, g):
    """Apply ``events`` (n, 2) one at a time in float64 NumPy.

    ``g(a, b) -> (g_ab, g_ba)`` gives the coefficients of seed Eq. (1) for rows
    ``a``, ``b``. Returns new ``(c, S)`` arrays. For tests at small N.
    """
    c = np.array(c, dtype=np.float64)
    S = np.array(S, dtype=np.float64)
    for a, b in np.asarray(events):
        gab, gba = g(int(a), int(b))
        d = c[a] - c[b]
        sa, sb = S[a], S[b]
        c[a] -= gab * d
        c[b] += gba * d
        S[a] = (1 - gab) ** 2 * sa + gab**2 * sb
        S[b] = (1 - gba) ** 2 * sb + gba**2 * sa
    return c, S
