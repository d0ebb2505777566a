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

import numpy as np

from superstat._pytree import pytree_dataclass
from superstat._validation import check_each_range, is_inspectable

__all__ = ["PureGas", "Mixture", "Impurity", "Scene"]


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


Scene = PureGas | Mixture | Impurity
