"""Scenes: the physical set-up of a one-dimensional inelastic Maxwell gas.

A scene says *what* is simulated; :func:`superstat.collisions.simulate` builds
only the kernel that scene needs. Every particle collides at Poisson rate 1, so
the time ``t`` counts collisions per particle; temperatures are in units of the
initial temperature ``T0`` and masses in units of the fluid (or an arbitrary)
mass.

Three scenes, all frozen dataclasses registered as pytrees whose fields are
physical quantities (traced, so that a sweep can ``jax.vmap`` over them):

* :class:`PureGas` -- one species, restitution ``r`` (seed Eq. (1) with equal
  masses; scaling state Eq. (2)).
* :class:`Mixture` -- two species, masses ``m1, m2``, number fraction ``p`` of
  species 1, restitutions ``r11, r22, r12``; partners are chosen regardless of
  species (seed Eq. (1); docs/theory.md §3.1).
* :class:`Impurity` -- the limit ``p -> 0``: a pure fluid (restitution ``r``)
  plus test particles of mass ``M = mass_ratio * m`` that collide only with the
  fluid (restitution ``r0``) and do not act back on it (Ben-Naim & Krapivsky,
  docs/theory.md §4.1). The number of impurities is chosen at simulate time.

Concrete values are validated on construction (a ``ValueError`` naming the
parameter and its allowed range); a one-element list or array is checked like a
number, a longer one (a sweep) element by element, and lists become numpy
arrays; traced values are passed through.

Example::

    >>> from superstat.scenes import PureGas, Mixture
    >>> PureGas(r=0.5).r
    0.5
    >>> Mixture(m1=2.0, m2=1.0, p=0.5, r11=0.9, r22=0.9, r12=0.9).p
    0.5
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from superstat._pytree import pytree_dataclass
from superstat._validation import check_each_range, is_inspectable

__all__ = ["PureGas", "Mixture", "Impurity", "Scene", "Channels", "impurity_mass_range",
           "check_scaling_state"]


class Channels(NamedTuple):
    """A scene's collision channels, the one source of its mean-field physics.

    ``weight[a][b]``: the probability that a collision of an ``a`` particle is
    with a ``b`` particle (rows sum to 1); ``g[a][b]``: the gain of Eq. (5),
    ``v_a' = v_a - g_ab (v_a - v_b)``, ``g_ab = (1 + r_ab) m_b / (m_a + m_b)``;
    ``names``: the species. The Boltzmann equation of the characteristic
    functions is ``dF_a/dt = -F_a(k) + sum_b w_ab F_a((1 - g_ab) k) F_b(g_ab k)``
    (docs/theory.md §10.2).
    """

    weight: tuple
    g: tuple
    names: tuple


def _field(obj, name, lo, hi, **kw):
    """Check field ``name`` element by element; a list or tuple becomes a numpy array.

    A one-element list is checked like a number; a longer one (a sweep) element
    by element.
    """
    value = getattr(obj, name)
    if not is_inspectable(value):
        return
    check_each_range(name, value, lo, hi, **kw)
    if isinstance(value, (list, tuple)):
        object.__setattr__(obj, name, np.asarray(value, dtype=np.float64))


def _unit(obj, name):
    _field(obj, name, 0.0, 1.0)


def _pos(obj, name):
    _field(obj, name, 0.0, None, lo_open=True)


@pytree_dataclass
class PureGas:
    """One species of unit mass with restitution ``r`` in [0, 1].

    Collision of i and j: ``v_i' = v_i - eps (v_i - v_j)``,
    ``v_j' = v_j + eps (v_i - v_j)``, ``eps = (1 + r)/2`` (seed Eq. (1)).
    ``T = <v^2>`` cools as ``exp(-(1 - r^2) t / 2)``.
    """

    r: float

    def __post_init__(self):
        _unit(self, "r")

    @property
    def gain(self):
        """``eps = (1 + r)/2``, the gain of Eq. (5) for equal masses (array-valued for a sweep)."""
        return (1.0 + self.r) / 2.0

    def channels(self) -> Channels:
        """One channel: every collision is with the gas, gain ``eps``."""
        return Channels(((1.0,),), ((float(self.gain),),), ("gas",))


@pytree_dataclass
class Mixture:
    """Binary mixture, seed Eq. (1): masses ``m1, m2 > 0``, fraction ``p`` in [0, 1].

    Particles ``0 .. round(p N) - 1`` are species 1, the rest species 2;
    partners are chosen uniformly regardless of species. Species temperatures
    are ``T_a = m_a <v_a^2>`` (docs/theory.md §3.1).
    """

    m1: float
    m2: float
    p: float
    r11: float
    r22: float
    r12: float

    def __post_init__(self):
        _pos(self, "m1")
        _pos(self, "m2")
        _unit(self, "p")
        _unit(self, "r11")
        _unit(self, "r22")
        _unit(self, "r12")

    @property
    def gains(self):
        """``((g11, g12), (g21, g22))``, ``g_ab = (1 + r_ab) m_b / (m_a + m_b)`` (Eq. (1), (5))."""
        m = self.m1 + self.m2
        return (((1.0 + self.r11) / 2.0, (1.0 + self.r12) * self.m2 / m),
                ((1.0 + self.r12) * self.m1 / m, (1.0 + self.r22) / 2.0))

    def channels(self) -> Channels:
        """Partners regardless of species: ``w_ab = x_b`` (``x_1 = p``), gains :attr:`gains`."""
        p = float(self.p)
        g = tuple(tuple(float(x) for x in row) for row in self.gains)
        return Channels(((p, 1.0 - p), (p, 1.0 - p)), g, ("1", "2"))


@pytree_dataclass
class Impurity:
    """A fluid (unit mass, restitution ``r``) with test-particle impurities.

    Each impurity (mass ``M = mass_ratio``) collides at rate 1 with a random
    fluid particle: ``w' = Q w + (1 - Q) v``, ``Q = 1 - (1 + r0) m / (m + M)``;
    the fluid is unaffected (docs/theory.md §4.1). The impurity temperature
    is ``T_imp = M <w^2>``.
    """

    r: float
    r0: float
    mass_ratio: float

    def __post_init__(self):
        _unit(self, "r")
        _unit(self, "r0")
        _pos(self, "mass_ratio")

    @property
    def Q(self):
        """``Q = 1 - (1 + r0) m / (m + M) = (M/m - r0)/(M/m + 1)`` (Ben-Naim & Krapivsky's
        coefficient, docs/theory.md §4.1): ``w' = Q w + (1 - Q) v``."""
        return (self.mass_ratio - self.r0) / (self.mass_ratio + 1.0)

    @property
    def gain(self):
        """The impurity's gain ``1 - Q = (1 + r0) m / (m + M)`` against the fluid."""
        return (1.0 + self.r0) / (1.0 + self.mass_ratio)

    @property
    def fluid_gain(self):
        """The fluid's own gain ``eps = (1 + r)/2``."""
        return (1.0 + self.r) / 2.0

    @property
    def Q_c(self):
        """``Q_c = sqrt((1 + r^2)/2)``: a scaling state needs ``|Q| < Q_c`` (§4.4)."""
        return np.sqrt((1.0 + np.asarray(self.r, dtype=np.float64) ** 2) / 2.0)

    def channels(self) -> Channels:
        """Fluid meets fluid (gain ``eps``); an impurity meets the fluid (gain ``1 - Q``)."""
        w = ((1.0, 0.0), (1.0, 0.0))  # both meet only the fluid (species 0)
        g = ((float(self.fluid_gain), 0.0), (float(self.gain), 0.0))
        return Channels(w, g, ("fluid", "impurity"))


Scene = PureGas | Mixture | Impurity


def impurity_mass_range(r, r0) -> tuple[float, float]:
    r"""The open interval of ``mass_ratio = M/m`` with a scaling state at ``r``, ``r0``.

    The impurity's scaled velocity has a stationary law only for
    ``|Q| < Q_c = sqrt((1 + r^2)/2)``, ``Q = 1 - (1 + r0)/(1 + M) = (M - r0)/(M + 1)``
    (docs/theory.md §4.1-4.4; at ``Q_c`` its temperature ratio ``theta``
    diverges). ``Q`` increases with ``M`` from ``-r0`` to 1, so the condition is
    ``(r0 - Q_c)/(1 + Q_c) < M < (Q_c + r0)/(1 - Q_c)``; the lower end is 0
    when ``r0 < Q_c``, the upper one ``inf`` at ``r = 1``. Returns ``(lo, hi)``;
    empty (``lo >= hi``) never happens for ``r, r0`` in [0, 1].
    """
    r = float(r)
    r0 = float(r0)
    qc = float(np.sqrt(0.5 * (1.0 + r * r)))
    lo = max(0.0, (r0 - qc) / (1.0 + qc))
    hi = float("inf") if qc >= 1.0 else (qc + r0) / (1.0 - qc)
    return lo, hi


def check_scaling_state(scene) -> None:
    """Raise ValueError unless ``scene`` has a scaling state (every element of a sweep).

    A pure gas and a mixture always have one (r <= 1); an :class:`Impurity`
    needs ``|Q| < Q_c`` (:func:`impurity_mass_range`): refused naming
    ``mass_ratio`` and its allowed range at the given ``r``, ``r0``. The
    mean-field theory of the scaled velocities (planning, the species Beck
    test) needs it; a simulation of raw velocities does not. Traced fields
    pass unchecked.
    """
    if not isinstance(scene, Impurity):
        return
    if not all(is_inspectable(getattr(scene, k)) for k in ("r", "r0", "mass_ratio")):
        return
    r, r0, m = np.broadcast_arrays(*(np.asarray(getattr(scene, k), dtype=np.float64)
                                     for k in ("r", "r0", "mass_ratio")))
    for ri, r0i, mi in zip(r.ravel(), r0.ravel(), m.ravel(), strict=True):
        lo, hi = impurity_mass_range(ri, r0i)
        if not lo < mi < hi:
            q = (mi - r0i) / (mi + 1.0)
            qc = float(np.sqrt(0.5 * (1.0 + ri * ri)))
            raise ValueError(
                f"mass_ratio must be in ({lo:.6g}, {hi:.6g}) at r = {ri:g}, r0 = {r0i:g} "
                f"(|Q| < Q_c = sqrt((1 + r^2)/2) = {qc:.6g}: a scaling state), got {mi:g} "
                f"(Q = {q:.6g})"
            )
