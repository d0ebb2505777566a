r"""The Langevin engine: Eq. (7) with a fluctuating beta, as ``init``/``step``/``simulate``.

.. math:: dv = -\gamma v\,dt + \sqrt{2\gamma T(t)}\,dW, \qquad T = 1/\beta,

seed Eq. (6)-(8), with :math:`T(t)` piecewise constant, renewed by a *source*
(:mod:`superstat.langevin.beck`, :mod:`~superstat.langevin.derived`,
:mod:`~superstat.langevin.self_consistent`, ...) at the events of a Poisson
process of rate :math:`1/\tau`.

Units: t is counted in the same (arbitrary) unit as :math:`1/\gamma`, so
:math:`\gamma t` is dimensionless and :math:`\gamma\tau` is the time-scale
separation (superstatistics, i.e. a stationary law equal to the
:math:`\beta`-average of Gaussians, Eq. (9)-(11), needs :math:`\gamma\tau \gg 1`).
T is the velocity variance in local equilibrium (unit mass, :math:`k_B = 1`).

Renewals: in a step the first renewal time :math:`s` is drawn exactly
(:math:`s = -\tau\log(1-u)`, a renewal when :math:`s < \Delta t`), and the
exact step integrates the two pieces of the step exactly; a second renewal in
the same step (probability :math:`\approx (\Delta t/\tau)^2/2`) is ignored.

The state is a batch of paths (elementwise arithmetic, equivalent to ``vmap``
over paths; the self-consistent source couples paths, hence the batch form).

Example::

    import jax
    from superstat.langevin import BeckChiSquare, simulate_langevin
    run = simulate_langevin(jax.random.key(0), BeckChiSquare(3.0, 3.0, tau=100.0),
                            gamma=1.0, dt=0.5, n_steps=2000, n_paths=1000, save_every=200)
    run.v.shape     # (1000, 10): Student-t, Eq. (12), with n = 3: Eq. (2)
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from superstat._precision import resolve_dtype
from superstat._pytree import pytree_dataclass, static_field
from superstat._validation import (
    check_array,
    check_in_dtype,
    check_int,
    check_key,
    check_memory,
    check_positive,
    is_concrete,
    is_number,
)
from superstat.langevin._checks import check_gamma_matches
from superstat.langevin._driver import run_chunks, scan_saves
from superstat.langevin.beck import _Source
from superstat.langevin.integrators import EulerMaruyama, ExactOU

__all__ = [
    "LangevinState",
    "LangevinInfo",
    "LangevinParams",
    "LangevinRun",
    "init",
    "step",
    "simulate_langevin",
]


class LangevinState(NamedTuple):
    """Velocities ``v`` (n_paths,), temperatures ``temperature = T = 1/beta`` (n_paths,),
    step counter."""

    v: jax.Array
    temperature: jax.Array
    step: jax.Array


class LangevinInfo(NamedTuple):
    """Per-step diagnostics: which paths renewed their temperature, and how many
    renewals were skipped because they exceeded ``renewal_capacity``."""

    renewed: jax.Array
    skipped: jax.Array


@pytree_dataclass
class LangevinParams:
    """Everything ``step`` needs: the beta source, the integrator, gamma and dt.

    ``renewal_capacity`` (static): how many fresh temperatures are drawn per
    step (``None``: one per path). Drawing only as many as can be needed saves
    most of the cost when dt << tau (gamma variates are costly); renewals
    beyond the capacity are skipped and counted in ``LangevinInfo.skipped``.
    """

    source: Any
    integrator: Any
    gamma: float
    dt: float
    renewal_capacity: int | None = static_field(None)


class LangevinRun(NamedTuple):
    """Result of :func:`simulate_langevin`.

    ``times`` (n_saves,) in the unit of 1/gamma; ``v`` and ``temperature``
    (``T = 1/beta``; the name ``T`` is kept for a series' long time), both
    (n_paths, n_saves) at those times; ``state`` the final state (to continue a
    run); and the settings used.
    """

    times: np.ndarray
    v: np.ndarray
    temperature: np.ndarray
    state: LangevinState
    source: Any
    integrator: Any
    gamma: float
    dt: float
    n_steps: int
    save_every: int
    dtype: str
    skipped_renewals: int
    renewal_capacity: int | None

    @property
    def beta(self):
        """1/T (inf where T = 0)."""
        with np.errstate(divide="ignore"):
            return 1.0 / self.temperature


def init(key, source, *, n_paths: int, gamma, v0=None, dtype="float64") -> LangevinState:
    """Initial state. With ``v0=None``: T from the source, ``v = sqrt(T) Z``
    (the superstatistical joint law, stationary for gamma*tau -> inf); else
    ``v = v0`` (scalar or (n_paths,)) and T drawn from the source given v."""
    dt_ = resolve_dtype(dtype)
    kT, kv = jax.random.split(key)
    if v0 is None:
        if getattr(source, "needs_ensemble", False):
            raise ValueError(f"{type(source).__name__} needs initial velocities: pass v0")
        T = source.init_T(kT, None, n_paths, gamma, dt_)
        v = jnp.sqrt(T) * jax.random.normal(kv, (n_paths,), dt_)
    else:
        v = jnp.broadcast_to(jnp.asarray(v0, dt_), (n_paths,))
        T = source.init_T(kT, v, n_paths, gamma, dt_)
    return LangevinState(v=v, temperature=jnp.asarray(T, dt_), step=jnp.zeros((), jnp.int32))


def step(key, state: LangevinState, params: LangevinParams):
    """One step of length ``params.dt``: renew T (rate 1/tau), then integrate Eq. (7)."""
    src, integ = params.source, params.integrator
    n = state.v.shape[0]
    dtype = state.v.dtype
    gamma = jnp.asarray(params.gamma, dtype)
    dt = jnp.asarray(params.dt, dtype)
    if src.renews:
        k_noise, k_ren, k_draw = jax.random.split(key, 3)
    else:
        k_noise = key  # nothing else to draw: no split, one hash per step
    z = jax.random.normal(k_noise, (n,), dtype)
    if src.renews:
        tau = jnp.asarray(src.tau, dtype)
        u = jax.random.uniform(k_ren, (n,), dtype)
        s = -tau * jnp.log1p(-u)
        renewed = s < dt
        cap = params.renewal_capacity
        if cap is None or cap >= n:
            T_draw = src.draw_T(k_draw, state.v, n, gamma, dtype)
            skipped = jnp.zeros((), jnp.int32)
        else:
            pool = src.draw_T(k_draw, state.v, cap, gamma, dtype)
            rank = jnp.cumsum(renewed.astype(jnp.int32)) - 1
            fits = rank < cap
            skipped = jnp.sum(renewed & ~fits, dtype=jnp.int32)
            renewed = renewed & fits
            T_draw = pool[jnp.clip(rank, 0, cap - 1)]
        frac = jnp.where(renewed, s / dt, 1)
        T_new = jnp.where(renewed, T_draw, state.temperature)
    else:
        renewed = jnp.zeros((n,), bool)
        skipped = jnp.zeros((), jnp.int32)
        frac = jnp.ones((), dtype)
        T_new = state.temperature
    v = integ.step(state.v, state.temperature, T_new, frac, gamma, dt, z)
    new_state = LangevinState(v=v, temperature=T_new, step=state.step + 1)
    return new_state, LangevinInfo(renewed=renewed, skipped=skipped)


def _advance(key, carry, params):
    """One step of the run: the state and the running count of skipped renewals."""
    st, skipped = carry
    st, info = step(jax.random.fold_in(key, st.step), st, params)
    return st, skipped + info.skipped


def _observe(carry):
    return carry[0].v, carry[0].temperature


INT32_MAX = 2**31 - 1


def _check_source_in_dtype(source, dtype):
    """Every concrete physical field of ``source`` fits in ``dtype`` (no overflow to inf)."""
    for f in dataclasses.fields(source):
        if f.metadata.get("static", False):
            continue
        value = getattr(source, f.name)
        if value is None or isinstance(value, str) or not is_concrete(value):
            continue
        check_in_dtype(f"{type(source).__name__}.{f.name}", value, dtype)


def _validate(source, integrator, gamma, dt, n_steps, n_paths, save_every, dtype=None):
    if not isinstance(source, _Source):
        raise ValueError(f"source must be a beta source (e.g. BeckChiSquare), got {source!r}")
    if not isinstance(integrator, (ExactOU, EulerMaruyama)):
        raise ValueError(f"integrator must be ExactOU() or EulerMaruyama(), got {integrator!r}")
    gamma = check_positive("gamma", gamma)
    dt = check_positive("dt", dt)
    check_int("n_steps", n_steps, 1, INT32_MAX)  # the step counter is int32
    min_paths = 3 if getattr(source, "needs_ensemble", False) else 1
    check_int("n_paths", n_paths, min_paths, INT32_MAX)
    check_int("save_every", save_every, 1, n_steps)
    if n_steps % save_every:
        raise ValueError(f"save_every ({save_every}) must divide n_steps ({n_steps})")
    check_gamma_matches(source, gamma)
    if dtype is not None:
        check_in_dtype("gamma", gamma, dtype)
        check_in_dtype("dt", dt, dtype)
        if is_number(gamma) and is_number(dt):
            check_in_dtype("2 * gamma * dt", 2.0 * float(gamma) * float(dt), dtype)
        _check_source_in_dtype(source, dtype)
        itemsize = np.dtype(dtype).itemsize
        n_saves = n_steps // save_every
        check_memory(
            f"n_paths={n_paths} with {n_saves} saves",
            (2.0 * n_saves + 8.0) * n_paths * itemsize,
            "reduce n_paths or save less often (a larger save_every)",
        )
    if isinstance(integrator, EulerMaruyama) and is_number(gamma) and is_number(dt):
        if float(gamma) * float(dt) >= 2:
            raise ValueError(
                f"EulerMaruyama is unstable for gamma*dt >= 2, got gamma*dt = {gamma * dt:g}; "
                "use ExactOU() or a smaller dt"
            )


def simulate_langevin(
    key,
    source,
    *,
    gamma,
    dt,
    n_steps: int,
    n_paths: int,
    integrator=None,
    save_every: int = 1,
    v0=None,
    gamma_tau=None,
    dtype="float64",
    progress: bool = False,
    renewal_capacity="auto",
) -> LangevinRun:
    r"""Simulate ``n_paths`` independent (or, for :class:`SelfConsistent`, coupled)
    paths of Eq. (7) for ``n_steps`` steps of length ``dt``.

    Parameters: ``gamma`` (> 0, a rate; times are in the unit of 1/gamma's unit),
    ``dt`` (> 0), ``integrator`` (default :class:`ExactOU`), ``save_every``
    (steps between saves; divides ``n_steps``), ``v0`` (initial velocities,
    scalar or (n_paths,); default: the superstatistical joint law),
    ``gamma_tau`` (if given, overrides the source's tau with gamma_tau/gamma),
    ``renewal_capacity`` (fresh temperatures drawn per step: "auto" = Poisson
    mean + 8 sd, None = one per path; ``run.skipped_renewals`` counts the
    renewals that did not fit, 0 in practice),
    ``dtype`` ("float32"/"float64"), ``progress`` (tqdm bar over chunks; the
    result does not depend on it: each step's key is ``fold_in(key, step)``).

    Bad input raises ValueError before anything is compiled: a bad ``key``;
    ``n_steps`` or ``n_paths`` beyond the int32 counters (2**31 - 1) or whose
    saved arrays would not fit in memory; ``gamma``, ``dt``, ``2 gamma dt`` or a
    source parameter that overflows (or underflows to 0 in) the dtype (float32:
    magnitudes in [1.2e-38, 3.4e38]). One compilation per shape/configuration.
    """
    check_key("key", key)
    integrator = ExactOU() if integrator is None else integrator
    dt_ = resolve_dtype(dtype)
    if gamma_tau is not None:
        if not getattr(source, "renews", False):
            raise ValueError(f"gamma_tau given but {type(source).__name__} never renews beta")
        check_positive("gamma_tau", gamma_tau)
        check_positive("gamma", gamma)
        source = dataclasses.replace(source, tau=gamma_tau / gamma)
    _validate(source, integrator, gamma, dt, n_steps, n_paths, save_every, dt_)
    if v0 is not None and is_concrete(v0):
        arr = check_array("v0", v0, ndim=(0, 1))
        if arr.ndim == 1 and arr.shape[0] != n_paths:
            raise ValueError(f"v0 must be a scalar or have shape ({n_paths},), got {arr.shape}")
        check_in_dtype("v0", arr, dt_)
    if isinstance(renewal_capacity, str):
        if renewal_capacity != "auto":
            raise ValueError(
                f"renewal_capacity must be 'auto', None or an integer >= 1, "
                f"got {renewal_capacity!r}"
            )
        renewal_capacity = _auto_capacity(source, dt, n_paths)
    elif renewal_capacity is not None:
        renewal_capacity = check_int("renewal_capacity", renewal_capacity, 1)
    k_init, k_run = jax.random.split(key)
    state = init(k_init, source, n_paths=n_paths, gamma=gamma, v0=v0, dtype=dt_)
    params = LangevinParams(source=source, integrator=integrator, gamma=gamma, dt=dt,
                            renewal_capacity=renewal_capacity)
    n_saves = n_steps // save_every

    def chunk_fn(carry, n):
        return scan_saves(_advance, _observe, k_run, carry, params, n_saves=n,
                          save_every=save_every)

    carry = (state, jnp.zeros((), jnp.int32))
    (state, skipped), (v, T) = run_chunks(chunk_fn, carry, n_saves, progress, desc="langevin")
    times = float(dt) * save_every * np.arange(1, n_saves + 1) if is_number(dt) else None
    return LangevinRun(
        times=times,
        v=np.asarray(v).T,
        temperature=np.asarray(T).T,
        state=state,
        source=source,
        integrator=integrator,
        gamma=gamma,
        dt=dt,
        n_steps=n_steps,
        save_every=save_every,
        dtype=str(dt_),
        skipped_renewals=int(skipped),
        renewal_capacity=renewal_capacity,
    )


def _auto_capacity(source, dt, n_paths):
    """Poisson mean + 8 standard deviations + 8 (skips essentially never happen)."""
    tau = getattr(source, "tau", None)
    if not getattr(source, "renews", False) or not (is_number(tau) and is_number(dt)):
        return None
    lam = n_paths * -math.expm1(-float(dt) / float(tau))
    cap = int(math.ceil(lam + 8 * math.sqrt(lam) + 8))
    return None if cap >= n_paths else cap
