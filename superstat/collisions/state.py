"""What both schemes' states share: packed rows, initial data, renormalisation.

Each scheme has its own state (:class:`~superstat.collisions.batch.BatchState`,
:class:`~superstat.collisions.exact.ExactState`; one
:func:`~superstat.collisions.schemes.init` picks by ``cfg.method``), and all of
them carry the fields this module works on: ``x``, the particle table of rows
``[c, S]``, ``log_v0`` and ``S_exp``.

Velocities are stored scaled, ``c = v / v0(t)``, with ``log v0`` kept apart,
so nothing underflows however long the run or however inelastic the
collisions. ``v0(t)^2 = T(t) / T(0)`` where ``T = (1/N) sum_i m_i v_i^2`` is
the temperature of the fluid (for a mixture: of both species together; the
impurities of an :class:`~superstat.scenes.Impurity` scene are not counted).
After each renormalisation the fluid has zero total momentum and
``(1/N) sum_i m_i c_i^2 = 1``. The conditional variances ``S`` are stored in
the units of ``c^2`` times ``2^S_exp``, ``S_exp`` an int32 per member that is 0
unless S drifted far from them (below).

S is the mean-field (N -> infinity) conditional variance: its sum decays at the
rate ``(1 - r^2)/2`` of the infinite system while a sample of N particles cools
at ``(1 - r^2)/2 * N/(N-1)``, so in units of the sample temperature S drifts
like ``exp(t / (2 (N - 1)))`` (pure gas, r = 0; faster in the median), without
bound: at N = 64 past ``1e300`` by t = 1e5. So S keeps its own scale: at each
renormalisation, when the fluid's ``sigma = (1/N) sum_i m_i S_i`` (1 in the
mean-field limit) has left ``[2^-S_SPAN, 2^S_SPAN]``, S is multiplied by
``2^-k``, ``k = round(log2 sigma)``, and ``S_exp += k``. A power of two is exact
in floating point and the collision map of S is linear, so the stored S is
bit for bit ``2^-S_exp`` times what it would be without it; at ordinary
settings (``sigma`` within a factor ``2^16`` of 1) ``S_exp`` stays 0 and
nothing changes. ``simulate`` returns the stored S with
``log_S_scale = S_exp log 2`` beside it.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from superstat.collisions.kernels import masses
from superstat.collisions.rules import rules_for

__all__ = ["Info", "initial_rows", "initial_fields", "start", "renormalise", "fluid_moments",
           "S_SPAN"]

S_SPAN = 16  # S is rescaled when its fluid mean leaves [2^-S_SPAN, 2^S_SPAN] (powers of two)


class Info(NamedTuple):
    """Per-step diagnostics: number of collisions applied and the events offered.

    ``events`` is (n, 2) int32 rows ``(a, b)``; in the exact scheme the first
    ``n_applied`` of them were applied, in this order.
    """

    n_applied: jax.Array
    events: jax.Array


def initial_rows(key, scene, cfg) -> jax.Array:
    """Gaussian initial rows ``[c, S]``: ``v_i ~ N(0, T0 / m_i)``, ``S_i = T0 / m_i``.

    ``S`` is the exact conditional variance only for Gaussian initial data.
    """
    dtype = jnp.dtype(cfg.dtype)
    m = masses(scene, cfg, dtype)
    var = jnp.broadcast_to(1.0 / m, (cfg.n_rows,)).astype(dtype)
    c = jax.random.normal(key, (cfg.n_rows,), dtype) * jnp.sqrt(var)
    cols = [c, var] if cfg.track_S else [c]
    return jnp.stack(cols, axis=1)


def initial_fields(key, scene, cfg) -> dict:
    """The fields every scheme's state starts with: ``x`` from :func:`initial_rows`,
    ``log_v0 = 0``, zero counters, ``counts`` ((N + n_imp,) zeros, or shape (0,)
    when ``cfg.track_counts`` is off) and ``S_exp = 0``."""
    dtype = jnp.dtype(cfg.dtype)
    return dict(
        x=initial_rows(key, scene, cfg),
        log_v0=jnp.zeros((), dtype),
        block=jnp.zeros((), jnp.int32),
        within=jnp.zeros((), jnp.int32),
        n_steps=jnp.zeros((), jnp.int32),
        counts=jnp.zeros((cfg.n_rows if cfg.track_counts else 0,), jnp.int32),
        S_exp=jnp.zeros((), jnp.int32),
    )


def start(state, scene, cfg):
    """A scheme's fresh state made ready: renormalised (zero fluid momentum, unit
    temperature) with ``log_v0 = 0``, so temperatures are in units of this
    sample's initial temperature ``T0``.

    The impurities' (passive rows') initial velocities are drawn in the fluid's
    centre-of-mass frame: they are rescaled but not shifted by the fluid's
    initial mean velocity ``u ~ N(0, 1/N)`` (the fluid is not affected by them,
    so its frame is theirs). Shifting them would give a heavy impurity of mass
    ``M`` the spurious temperature ``M u^2`` (``~ M/N``)."""
    state = renormalise(state, scene, cfg, shift_passive=False)
    return state._replace(log_v0=jnp.zeros((), state.x.dtype))


def fluid_moments(state, scene, cfg):
    """``(u, T)``: mass-weighted mean velocity and ``(1/N) sum m (c - u)^2`` of the fluid.

    One pass over the particles (sums of ``m``, ``m c``, ``m c^2``) with
    ``T = (sum m c^2 - u sum m c) / N``; the subtraction loses nothing that
    matters because ``u`` is zero to round-off after every renormalisation
    (collisions conserve the fluid's momentum) and ``|u| << sqrt(T)`` at
    initialisation.
    """
    c = state.x[: cfg.n_particles, 0]
    return rules_for(scene).fluid_moments(c, scene, cfg)


def renormalise(state, scene, cfg, *, shift_passive: bool = True):
    """Subtract the fluid's centre-of-mass velocity and rescale to unit temperature.

    The centre-of-mass velocity is an unstable mode under rescaling, so it is
    projected out: after this call the fluid's total momentum is zero (to
    round-off). ``c -> (c - u) / sqrt(T)``, ``S -> S 2^-k / T``,
    ``log_v0 -> log_v0 + log(T) / 2``, ``S_exp -> S_exp + k`` (``k`` from
    :func:`_s_exponent`, 0 unless S has drifted out of range). Impurities are
    shifted and rescaled with the fluid (same frame, same units; ``u`` is
    round-off after the start, whose impurities are only rescaled,
    ``shift_passive=False``). The table is rewritten in one
    contiguous pass, ``x * [s, s^2] - [u s, 0]`` per row (a strided rebuild
    of the columns cost 2.5x more at N = 2^20).
    """
    u, t = fluid_moments(state, scene, cfg)
    s = jax.lax.rsqrt(t)
    dtype = state.x.dtype
    zero = jnp.zeros((), dtype)
    if cfg.track_S:
        k = _s_exponent(state, scene, cfg, t)
        scale = jnp.stack([s, jnp.ldexp((s * s).astype(dtype), -k)]).astype(dtype)
        state = state._replace(S_exp=state.S_exp + k)
        shift = jnp.stack([u * s, zero]).astype(dtype)
    else:
        scale = jnp.reshape(s, (1,)).astype(dtype)
        shift = jnp.reshape(u * s, (1,)).astype(dtype)
    x = state.x * scale - shift
    if not shift_passive and cfg.n_impurities:
        n = cfg.n_particles
        x = x.at[n:].set(state.x[n:] * scale)
    return state._replace(x=x, log_v0=state.log_v0 + 0.5 * jnp.log(t))


def _s_exponent(state, scene, cfg, t):
    """``k``: 0 while ``sigma = (1/N) sum_fluid m S / T`` is within ``2^+-S_SPAN``, else
    ``round(log2 sigma)`` (int32)."""
    n = cfg.n_particles
    m = masses(scene, cfg, state.x.dtype)
    m = m[:n] if jnp.ndim(m) else m
    level = jnp.log2(jnp.mean(m * state.x[:n, 1])) - jnp.log2(t)
    far = (jnp.abs(level) > S_SPAN) & jnp.isfinite(level)  # not a collapsed (T = 0) sample
    return jnp.where(far, jnp.round(level), 0.0).astype(jnp.int32)
