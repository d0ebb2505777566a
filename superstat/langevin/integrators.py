r"""One-step integrators for Eq. (7), :math:`dv = -\gamma v\,dt + \sqrt{2\gamma T}\,dW`.

Convention: the noise :math:`|f_{ab} v_{rel}| L(t)` of Eq. (7) is read with
:math:`\langle L(t) L(t')\rangle = 2\delta(t - t')`, so that a constant
:math:`T = f_{ab}^2 v_{rel}^2/\gamma` (Eq. (8)) is exactly the stationary
variance :math:`1/\beta`. Time t is counted in the same (arbitrary) unit as
:math:`1/\gamma`, so :math:`\gamma t`, :math:`\gamma\Delta t` and
:math:`\gamma\tau` are dimensionless.

Within one step of length ``dt`` the temperature is ``T_old`` for the first
fraction ``frac`` of the step and ``T_new`` for the rest (a renewal inside the
step; ``frac = 1`` when there is none).

No diffrax adapter, on purpose: for piecewise-constant T the exact step below
is exact in law at any dt, which no general-purpose SDE solver is; the
renewal times of T are per-path discontinuities that diffrax would have to be
told about path by path; and on the benchmark OU problem
(``benchmarks/bench_langevin.py``) diffrax's Euler with UnsafeBrownianPath was
no faster than this engine with a batched state and 2-4x slower vmapped over
paths. diffrax stays a benchmark-only (``bench`` extra) dependency.
"""

from __future__ import annotations

import jax.numpy as jnp

from superstat._pytree import pytree_dataclass

__all__ = ["ExactOU", "EulerMaruyama"]


@pytree_dataclass
class ExactOU:
    r"""Exact Ornstein-Uhlenbeck step for piecewise-constant T (the default).

    .. math:: v \leftarrow v e^{-\gamma\Delta t} + \sqrt{V} Z, \quad
       V = T_{old}\, e^{-2\gamma\Delta t(1-\phi)}\,(1 - e^{-2\gamma\Delta t\phi})
         + T_{new}\,(1 - e^{-2\gamma\Delta t (1-\phi)}),

    with :math:`\phi` = ``frac``, every :math:`1 - e^{-x}` computed as
    ``-expm1(-x)`` (accurate for :math:`\gamma\Delta t` down to 1e-8 and below,
    harmless up to 1e3 and above). Exact in law for any ``dt`` when T changes at
    most once per step; it never divides by T, so T = 0 (beta infinite) is fine.
    """

    def step(self, v, T_old, T_new, frac, gamma, dt, z):
        x = 2 * gamma * dt
        a = x * (1 - frac)
        var = T_old * jnp.exp(-a) * (-jnp.expm1(-x * frac)) + T_new * (-jnp.expm1(-a))
        return v * jnp.exp(-gamma * dt) + jnp.sqrt(var) * z


@pytree_dataclass
class EulerMaruyama:
    r"""Euler-Maruyama step, left-point coefficients.

    :math:`v \leftarrow v(1 - \gamma\Delta t) + \sqrt{2\gamma T_{old}\Delta t}\,Z`.

    Coefficients at the left end of the step (a renewal inside the step takes
    effect at the next step). Weak order 1: for constant T its stationary
    variance is :math:`2T/(2 - \gamma\Delta t)`; unstable for
    :math:`\gamma\Delta t \ge 2` (rejected by :func:`simulate_langevin`).
    """

    def step(self, v, T_old, T_new, frac, gamma, dt, z):
        return v - gamma * dt * v + jnp.sqrt(2 * gamma * dt * T_old) * z
