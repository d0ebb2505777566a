r"""Appendix A scene: a Langevin equation with multiplicative noise.

.. math:: dx = -\gamma x\,dt + \sqrt{a + b x^2}\,dW

(Borland, Phys. Rev. E 57, 6634 (1998); docs/theory.md §6.3). Stationary
density, Ito reading: :math:`\propto (1 + b x^2/a)^{-(1 + \gamma/b)}`,
:math:`\langle x^2\rangle = a/(2\gamma - b)`; Stratonovich reading (the Ito
drift gains :math:`+\tfrac12 g g' = b x/2`): :math:`\propto (1 + b x^2/a)^{-(\gamma/b + 1/2)}`,
:math:`\langle x^2\rangle = a/(2\gamma - 2b)`. Test point
:math:`\gamma = 1, a = 1, b = 1/2` (Ito): :math:`(1 + x^2/2)^{-3}`,
:math:`\langle x^2\rangle = 2/3`;
the same law in the Stratonovich reading needs :math:`\gamma = 5/4`.

Integrators: Euler-Maruyama for Ito (weak order 1; its stationary
:math:`\langle x^2\rangle = a/(2\gamma - \gamma^2\Delta t - b)`), stochastic Heun
(predictor-corrector, converges to the Stratonovich solution, weak order 1
in general) for Stratonovich. t is in the unit of 1/gamma.

Example::

    run = simulate_multiplicative(jax.random.key(0), MultiplicativeNoise(1.0, 1.0, 0.5),
                                  dt=0.01, n_steps=1000, n_paths=10000, save_every=1000)
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from superstat._precision import resolve_dtype
from superstat._pytree import pytree_dataclass, static_field
from superstat._validation import (
    check_array,
    check_choice,
    check_in_dtype,
    check_int,
    check_key,
    check_memory,
    check_positive,
    is_concrete,
    is_number,
)
from superstat.langevin._checks import positive_if_number, range_if_number
from superstat.langevin._driver import run_chunks, scan_saves

__all__ = ["MultiplicativeNoise", "MultiplicativeState", "MultiplicativeRun",
           "simulate_multiplicative"]


@pytree_dataclass
class MultiplicativeNoise:
    """Parameters ``gamma > 0``, ``a > 0``, ``b >= 0``; ``reading`` "ito" or "stratonovich"."""

    gamma: float = 1.0
    a: float = 1.0
    b: float = 0.5
    reading: str = static_field("ito")

    def __post_init__(self):
        check_choice("reading", self.reading, ("ito", "stratonovich"))
        positive_if_number("gamma", self.gamma)
        positive_if_number("a", self.a)
        range_if_number("b", self.b, 0.0, None)

    def step(self, x, dt, z):
        dtype = x.dtype
        g_, a, b = (jnp.asarray(p, dtype) for p in (self.gamma, self.a, self.b))
        dw = jnp.sqrt(dt) * z
        diff = jnp.sqrt(a + b * x * x)
        if self.reading == "ito":
            return x - g_ * x * dt + diff * dw
        xp = x - g_ * x * dt + diff * dw
        diff_p = jnp.sqrt(a + b * xp * xp)
        return x - g_ * 0.5 * (x + xp) * dt + 0.5 * (diff + diff_p) * dw


class MultiplicativeState(NamedTuple):
    x: jax.Array
    step: jax.Array


class MultiplicativeRun(NamedTuple):
    """``times`` (n_saves,), ``x`` (n_paths, n_saves), final ``state`` and settings."""

    times: np.ndarray
    x: np.ndarray
    state: MultiplicativeState
    scene: Any
    dt: float
    n_steps: int
    save_every: int


def _advance(key, st, params):
    """One step of the Appendix A equation; ``params = (scene, dt)``."""
    scene, dt = params
    z = jax.random.normal(jax.random.fold_in(key, st.step), st.x.shape, st.x.dtype)
    x = scene.step(st.x, jnp.asarray(dt, st.x.dtype), z)
    return MultiplicativeState(x, st.step + 1)


def _observe(st):
    return st.x


def _check_stable(scene, dt):
    """Refuse a step that makes the scheme unstable (before anything is compiled).

    Both schemes damp the drift by ``1 - gamma dt`` (Heun: ``1 - gamma dt +
    (gamma dt)^2/2``), which is unstable for ``gamma dt >= 2``. Euler-Maruyama
    (Ito) has the stationary second moment ``a/(2 gamma - gamma^2 dt - b)``
    (module docstring), which diverges unless ``dt < (2 gamma - b)/gamma^2``.
    """
    if not (is_number(scene.gamma) and is_number(scene.b) and is_number(dt)):
        return
    g, b, h = float(scene.gamma), float(scene.b), float(dt)
    if g * h >= 2:
        raise ValueError(
            f"dt must be < 2/gamma = {2 / g:g} (the scheme is unstable for gamma*dt >= 2), "
            f"got dt = {h:g}"
        )
    if scene.reading == "ito" and b < 2 * g and g * g * h >= 2 * g - b:
        raise ValueError(
            f"dt must be < (2 gamma - b)/gamma^2 = {(2 * g - b) / g**2:g} for Euler-Maruyama: "
            f"its stationary <x^2> = a/(2 gamma - gamma^2 dt - b) diverges; got dt = {h:g}"
        )


def simulate_multiplicative(key, scene, *, dt, n_steps, n_paths, save_every=1, x0=0.0,
                            dtype="float64", progress=False) -> MultiplicativeRun:
    """Simulate the Appendix A equation for ``n_paths`` independent paths.

    Bad input raises ValueError before anything is compiled, among it a ``dt``
    that makes the scheme unstable (``gamma dt >= 2``; for Euler-Maruyama also
    ``gamma^2 dt >= 2 gamma - b``, where its second moment diverges), values
    that overflow the dtype, and sizes beyond the int32 counters or memory.
    """
    check_key("key", key)
    if not isinstance(scene, MultiplicativeNoise):
        raise ValueError(f"scene must be MultiplicativeNoise, got {scene!r}")
    check_positive("dt", dt)
    check_int("n_steps", n_steps, 1, 2**31 - 1)  # the step counter is int32
    check_int("n_paths", n_paths, 1, 2**31 - 1)
    check_int("save_every", save_every, 1, n_steps)
    if n_steps % save_every:
        raise ValueError(f"save_every ({save_every}) must divide n_steps ({n_steps})")
    dt_ = resolve_dtype(dtype)
    _check_stable(scene, dt)
    for name in ("gamma", "a", "b"):
        check_in_dtype(f"MultiplicativeNoise.{name}", getattr(scene, name), dt_)
    check_in_dtype("dt", dt, dt_)
    if is_concrete(x0):
        arr = check_array("x0", x0, ndim=(0, 1))
        if arr.ndim == 1 and arr.shape[0] != n_paths:
            raise ValueError(f"x0 must be a scalar or have shape ({n_paths},), got {arr.shape}")
        check_in_dtype("x0", arr, dt_)
    check_memory(
        f"n_paths={n_paths} with {n_steps // save_every} saves",
        (n_steps // save_every + 4.0) * n_paths * np.dtype(dt_).itemsize,
        "reduce n_paths or save less often (a larger save_every)",
    )
    state = MultiplicativeState(jnp.broadcast_to(jnp.asarray(x0, dt_), (n_paths,)),
                                jnp.zeros((), jnp.int32))
    n_saves = n_steps // save_every

    def chunk_fn(st, n):
        return scan_saves(_advance, _observe, key, st, (scene, dt), n_saves=n,
                          save_every=save_every)

    state, x = run_chunks(chunk_fn, state, n_saves, progress, desc="appendix A")
    times = float(dt) * save_every * np.arange(1, n_saves + 1)
    return MultiplicativeRun(times=times, x=np.asarray(x).T, state=state, scene=scene,
                             dt=dt, n_steps=n_steps, save_every=save_every)
