r"""Self-consistent source: partners drawn from the Langevin ensemble itself.

At each renewal (rate :math:`1/\tau`) a path draws two other members
:math:`i \ne j` of the ensemble at random and takes
:math:`v_{rel} = v_i - v_j`, Eq. (14)-(15) with :math:`P(v)` the ensemble's own
current law. For :math:`\gamma\tau \gg 1` one renewal time is one application
of the map :math:`P(v) \to P(v_{rel}) \to P(\beta) \to P(v)` of Eq. (13)-(18),
so the ensemble relaxes towards a fixed point of that map, if one exists.

Normalisation. The map fixes a law only up to scale; with ``normalize=True``
(default) the temperature is :math:`T = T_0\, v_{rel}^2 / (2\langle v^2\rangle)`,
with :math:`\langle v^2\rangle` the current ensemble mean square, so the scale is
held near :math:`T_0` and only the shape evolves. With ``normalize=False`` Eq. (8)
is used as is (``f_ab``, the simulation's ``gamma``, or ``scale``).

A property worth knowing when reading its output: if :math:`P(v)` has a finite
flatness :math:`k = \langle v^4\rangle/\langle v^2\rangle^2`, one application of
the map gives :math:`k' = 3\langle v_{rel}^4\rangle/\langle v_{rel}^2\rangle^2 =
3k/2 + 9/2 > k`, so no law with a finite fourth moment is a fixed point; the
power-law tail exponent, by contrast, is preserved, Eq. (16)-(18).

Example::

    src = SelfConsistent(tau=50.0)    # with simulate_langevin(..., v0=initial velocities)
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from superstat._pytree import pytree_dataclass, static_field
from superstat.langevin._checks import positive_if_number
from superstat.langevin.beck import _Source
from superstat.langevin.derived import derived_temperature

__all__ = ["SelfConsistent"]


@pytree_dataclass
class SelfConsistent(_Source):
    """Partners from the ensemble (needs ``v0`` and at least 3 paths)."""

    tau: float = 1.0
    T0: float = 1.0
    f_ab: float = 1.0
    scale: float | None = None
    gamma: float | None = None
    normalize: bool = static_field(True)

    needs_ensemble = True

    def __post_init__(self):
        positive_if_number("tau", self.tau)
        positive_if_number("T0", self.T0)
        positive_if_number("f_ab", self.f_ab)
        if self.scale is not None:
            positive_if_number("scale", self.scale)
        if self.gamma is not None:
            positive_if_number("gamma", self.gamma)

    def draw_T(self, key, v, size, gamma, dtype):
        ki, kj = jax.random.split(key)
        m = v.shape[0]
        i = jax.random.randint(ki, (size,), 0, m)
        j = (i + jax.random.randint(kj, (size,), 1, m)) % m
        v_rel = v[i] - v[j]
        if self.normalize:
            ms = jnp.mean(v * v)
            c = jnp.where(ms > 0, jnp.asarray(self.T0, dtype) / (2 * jnp.where(ms > 0, ms, 1)), 0)
            return c * v_rel * v_rel
        return derived_temperature(v_rel, f_ab=self.f_ab, gamma=gamma, scale=self.scale)
