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

Every scene provides the same small protocol (:class:`SceneModel`, docs/scenes.md),
the one source of its physics that the rest of the library derives from:
``species`` (names), ``passive`` (species whose collisions do not act back on
the partner: an impurity), ``masses``, ``fractions`` (number fractions of the
species that collide with one another), ``gains`` (``g_ab`` of Eq. (5), traceable
under ``jax.jit``), :meth:`~SceneModel.channels` (the same as plain floats, with
the partner weights), :meth:`~SceneModel.sizes` (particles per species for ``N``
particles) and, where a closed form exists, ``theory()``. A scene of one's own
subclasses :class:`SceneModel` and is a :func:`scene_dataclass`.

Concrete values are validated on construction (a ``ValueError`` naming the
parameter and its allowed range; ``None``, strings, bools, complex numbers and
other objects are refused); a one-element list or array is that number, a
longer one (a sweep) is checked element by element, and lists become numpy
arrays; traced values are passed through. :func:`check_scene` checks the
protocol of any scene (masses, fractions, gains) before any work.

Example::

    >>> from superstat.scenes import PureGas, Mixture
    >>> PureGas(r=0.5).r
    0.5
    >>> Mixture(m1=2.0, m2=1.0, p=0.5, r11=0.9, r22=0.9, r12=0.9).p
    0.5
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import numpy as np

from superstat._validation import check_each_range, is_concrete, is_inspectable, show

__all__ = ["PureGas", "Mixture", "Impurity", "Scene", "SceneModel", "Channels",
           "scene_dataclass", "scene_theory", "impurity_mass_range", "check_scaling_state",
           "initial_variances", "check_scene", "check_scene_dtype", "sweep_of", "GAIN_RANGE",
           "MASS_RATIO_RANGE"]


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


def scene_theory(scene) -> dict:
    """``{species: SpeciesTheory}`` (:class:`superstat.theory.mixture.SpeciesTheory`): the
    scene's ``theory()``, else derived from its channels.

    The fallback, :func:`superstat.theory.mixture.channel_theory`, gives the
    tail exponent, cooling rate and temperature ratios of any Maxwell scene.
    """
    if hasattr(scene, "theory"):
        return scene.theory()
    from superstat.theory.mixture import channel_theory

    return channel_theory(scene)


def scene_dataclass(cls):
    """Make ``cls`` a frozen dataclass registered as a JAX pytree (a scene's fields are traced).

    A field marked with :func:`superstat._pytree.static_field` is static
    instead. Use it on a :class:`SceneModel` subclass of one's own.

    ``__post_init__`` (the validation of the fields) runs when a scene is
    made, not when JAX rebuilds one from its leaves inside a transformation
    (where the leaves may be tracers, batching axes or placeholders), so a
    scene may refuse anything that is not a number or an array.
    """
    cls = dataclasses.dataclass(frozen=True)(cls)
    names = [f.name for f in dataclasses.fields(cls)]
    data = [n for n, f in zip(names, dataclasses.fields(cls), strict=True)
            if not f.metadata.get("static", False)]
    meta = [n for n in names if n not in data]

    def flatten_with_keys(x):
        return ([(jax.tree_util.GetAttrKey(n), getattr(x, n)) for n in data],
                tuple(getattr(x, n) for n in meta))

    def flatten(x):
        return [getattr(x, n) for n in data], tuple(getattr(x, n) for n in meta)

    def unflatten(aux, children):
        obj = object.__new__(cls)
        for n, v in zip(meta, aux, strict=True):
            object.__setattr__(obj, n, v)
        for n, v in zip(data, children, strict=True):
            object.__setattr__(obj, n, v)
        return obj

    jax.tree_util.register_pytree_with_keys(cls, flatten_with_keys, unflatten, flatten)
    return cls


class SceneModel:
    """The protocol every scene provides; defaults for the derived parts.

    A scene must give (docs/scenes.md):

    * ``species``: a tuple of names, one per species (class attribute);
    * ``masses``: the mass of each species (in units of an arbitrary mass);
    * ``fractions``: the number fraction of each species among the particles
      that collide with one another (they sum to 1; 0 for a passive species);
    * ``gains``: ``gains[a][b] = g_ab``, the gain of an ``a`` particle meeting a
      ``b`` one, ``v_a' = v_a - g_ab (v_a - v_b)`` (Eq. (5)); for a momentum
      conserving collision with restitution ``r_ab``,
      ``g_ab = (1 + r_ab) m_b / (m_a + m_b)`` (seed Eq. (1)).

    ``masses``, ``fractions`` and ``gains`` are written with arithmetic on the
    fields only (no ``float``), so that they work on traced fields inside
    ``jax.jit`` and ``jax.vmap``. Optional: ``passive`` (a tuple of bools:
    species whose collisions do not act back on the partner, an impurity;
    default none), ``theory()`` (closed forms,
    ``{species: superstat.theory.mixture.SpeciesTheory}``; default: the tail
    exponent and temperatures from the channels,
    :func:`superstat.theory.mixture.channel_theory`),
    ``check_mean_field()`` (refuse parameters without a scaling state to test,
    naming them: the impurity's ``|Q| >= Q_c``, an elastic gas) and
    ``check_sizes(n_particles, n_impurities)`` (refuse sizes that leave a
    species fewer than 2 particles, naming the scene's parameter; default: the
    planner's own message).

    Derived here: :meth:`channels` (the weights ``w_ab`` and gains as plain
    floats: partners are picked uniformly among the colliding particles, so
    ``w_ab = x_b``), :meth:`sizes` and :func:`initial_variances`.
    """

    species: tuple = ()
    passive: tuple | None = None

    def is_passive(self) -> tuple:
        """One bool per species: True where its collisions do not act back on the partner."""
        p = type(self).passive
        return tuple(bool(x) for x in p) if p is not None else (False,) * len(self.species)

    def channels(self) -> Channels:
        """``Channels(weight, g, names)`` as floats, from ``fractions`` and ``gains``.

        ``weight[a][b] = x_b``: every species meets a partner picked uniformly
        among the non-passive particles (a passive species meets them too, and
        is never picked as a partner).
        """
        x = tuple(float(v) for v in self.fractions)
        w = tuple(x for _ in self.species)
        g = tuple(tuple(float(v) for v in row) for row in self.gains)
        return Channels(w, g, tuple(self.species))

    def sizes(self, n_particles: int, n_impurities: int = 0) -> dict:
        """``{species: particles}`` for ``n_particles`` colliding particles (and impurities).

        Species in order occupy consecutive rows; species ``a`` gets
        ``round(X_a N) - round(X_{a-1} N)`` rows, ``X_a`` the cumulative
        fraction (a two-species scene: ``round(p N)`` and ``N - round(p N)``); a
        passive species gets the ``n_impurities`` rows after them.
        """
        out, prev, cum = {}, 0, 0.0
        passive = self.is_passive()
        for name, x, pas in zip(self.species, self.fractions, passive, strict=True):
            if pas:
                out[name] = int(n_impurities)
                continue
            cum += float(x)
            edge = int(np.round(cum * n_particles)) if cum < 1.0 else int(n_particles)
            out[name] = edge - prev
            prev = edge
        return out


GAIN_RANGE = (0.0, 2.0)
"""The gains a scene may give: ``0 <= g_ab <= 2`` keeps ``|1 - g_ab| <= 1`` (Eq. (5));
``g_ab = (1 + r_ab) m_b / (m_a + m_b)`` with ``0 <= r_ab <= 1`` lies in ``[0, 2)``."""


def _is_0d(value) -> bool:
    return isinstance(value, (np.ndarray, jax.Array)) and value.ndim == 0


def check_scene(scene) -> None:
    """Refuse, before anything is compiled or run, a scene whose protocol is broken.

    The one check of :func:`superstat.simulate`, :func:`superstat.plan` and
    :func:`superstat.beck_test`: a class passed instead of a scene is a
    ``TypeError``; for a :class:`SceneModel` (or anything with ``species``) a
    ``ValueError`` names the member and its allowed range when ``species`` is
    not a tuple of names, or ``masses``, ``fractions`` or ``gains`` is missing,
    not one entry per species (``gains``: ``S`` rows of ``S``), or out of
    range: masses positive and finite, fractions in [0, 1] summing to 1 (to
    1e-9), gains finite in :data:`GAIN_RANGE`. Every member of a sweep is
    checked; traced values pass.
    """
    if isinstance(scene, type):
        raise TypeError(
            f"scene must be a scene (an instance such as PureGas(r=0.5)), got the class "
            f"{scene.__name__} itself: call it with its parameters")
    if not (isinstance(scene, SceneModel) or hasattr(scene, "species")):
        return  # not a scene at all: the entry point names what it takes
    label = type(scene).__name__
    species = getattr(scene, "species", None)
    if (not isinstance(species, (tuple, list)) or not species
            or not all(isinstance(a, str) for a in species)):
        raise ValueError(f"species of {label} must be a non-empty tuple of names (str), one "
                         f"per species, got {species!r}")
    n = len(species)

    def member(key):
        try:
            value = getattr(scene, key)
        except AttributeError as exc:
            raise ValueError(f"{key} of {label} is missing: a scene provides species, masses, "
                             f"fractions and gains (docs/scenes.md) ({exc})") from None
        if (isinstance(value, (str, bytes)) or not isinstance(
                value, (tuple, list, np.ndarray, jax.Array)) or _is_0d(value)):
            raise ValueError(f"{key} of {label} must be a tuple with one entry per species "
                             f"({n}: {', '.join(species)}), got {show(value)}")
        if len(value) != n:
            raise ValueError(f"{key} of {label} must have one entry per species ({n}: "
                             f"{', '.join(species)}), got {len(value)}")
        return value

    def each(key, value, lo, hi, *, lo_open=False, what=""):
        if not is_concrete(value):
            return None
        check_each_range(f"{key} of {label}{what}", value, lo, hi, lo_open=lo_open)
        return np.asarray(value, dtype=np.float64)

    for a, m in zip(species, member("masses"), strict=True):
        each("masses", m, 0.0, None, lo_open=True, what=f" (species {a!r})")
    total, concrete = 0.0, True
    for a, x in zip(species, member("fractions"), strict=True):
        v = each("fractions", x, 0.0, 1.0, what=f" (species {a!r})")
        concrete = concrete and v is not None
        total = total + (v if v is not None else 0.0)
    if concrete and np.any(np.abs(np.asarray(total) - 1.0) > 1e-9):
        raise ValueError(f"fractions of {label} must sum to 1 (number fractions of the "
                         f"species), got a sum of {np.ravel(total).tolist()}")
    gains = member("gains")
    for a, row in zip(species, gains, strict=True):
        if (isinstance(row, (str, bytes)) or not isinstance(
                row, (tuple, list, np.ndarray, jax.Array)) or _is_0d(row)
                or len(row) != n):
            raise ValueError(f"gains of {label} must be {n} rows of {n} (gains[a][b] = g_ab "
                             f"for species {', '.join(species)}), got the row {row!r} for "
                             f"species {a!r}")
        for b, g in zip(species, row, strict=True):
            each("gains", g, *GAIN_RANGE, what=f" [{a!r}][{b!r}]")
    passive = type(scene).passive if isinstance(scene, SceneModel) else None
    if passive is not None and (not isinstance(passive, (tuple, list)) or len(passive) != n):
        raise ValueError(f"passive of {label} must be a tuple of {n} bools (one per species), "
                         f"got {passive!r}")


def check_scene_dtype(scene, dtype) -> None:
    """Refuse a scene field (or mass) that overflows or underflows ``dtype`` (a mass of
    1e40 in float32 would become inf, and the run NaN), naming it and the dtype's range."""
    from superstat._validation import check_in_dtype

    if not dataclasses.is_dataclass(scene):
        return
    for f in dataclasses.fields(scene):
        value = getattr(scene, f.name)
        if not f.metadata.get("static", False) and is_inspectable(value):
            check_in_dtype(f.name, value, dtype, allow_zero=True)
    for a, m in zip(scene.species, scene.masses, strict=True):
        if is_inspectable(m):
            check_in_dtype(f"masses of {type(scene).__name__} (species {a!r})", m, dtype)


MASS_RATIO_RANGE = (float(np.sqrt(np.finfo(np.float64).tiny)),
                    float(1.0 / np.sqrt(np.finfo(np.float64).tiny)))
"""The mass ratios ``m2/m1`` the mean-field theory of a :class:`Mixture` is planned for,
``[sqrt(tiny), 1/sqrt(tiny)]`` of float64 (about ``[1.5e-154, 6.7e153]``): the law
starts from the variances ``1/m_a`` relative to the largest, and its fourth moments
(their squares) stay normal float64 numbers only inside it."""


def sweep_of(scene, n_ensembles: int):
    """``scene`` with its scalar fields repeated ``n_ensembles`` times when others are 1-D
    arrays (a sweep that mixes fixed and swept fields); unchanged otherwise."""
    fields = [f.name for f in dataclasses.fields(scene) if not f.metadata.get("static", False)]
    values = {k: getattr(scene, k) for k in fields}
    if not all(is_concrete(v) for v in values.values()):
        return scene
    dims = {k: np.ndim(v) for k, v in values.items()}
    if set(dims.values()) != {0, 1}:
        return scene
    fixed = {k: np.full(n_ensembles, float(values[k])) for k, d in dims.items() if d == 0}
    return dataclasses.replace(scene, **fixed)


def initial_variances(scene) -> tuple:
    """``<v_a^2>`` of each species at the start, ``1/m_a`` (``T0 = 1``), as ``simulate`` draws."""
    return tuple(1.0 / float(m) for m in scene.masses)


def _field(obj, name, lo, hi, **kw):
    """Check field ``name`` element by element; a list or tuple becomes a numpy array.

    A one-element list or array is a number (the field becomes that float); a
    longer one (a sweep) is checked element by element. Only a tracer (a scene
    made inside ``jax.jit``) passes unchecked: ``None``, a string, a bool, a
    complex number, a dict or any other object is refused naming the field.
    """
    value = getattr(obj, name)
    if not is_concrete(value) or isinstance(value, jax.ShapeDtypeStruct):
        return
    check_each_range(name, value, lo, hi, **kw)
    if np.size(value) == 1 and type(value) not in (int, float):
        # a one-element list or array, or a numpy scalar: a plain number (it prints as one)
        object.__setattr__(obj, name, float(np.ravel(np.asarray(value))[0]))
    elif isinstance(value, (list, tuple)):
        object.__setattr__(obj, name, np.asarray(value, dtype=np.float64))


def _unit(obj, name):
    _field(obj, name, 0.0, 1.0)


def _pos(obj, name):
    _field(obj, name, 0.0, None, lo_open=True)


@scene_dataclass
class PureGas(SceneModel):
    """One species of unit mass with restitution ``r`` in [0, 1].

    Collision of i and j: ``v_i' = v_i - eps (v_i - v_j)``,
    ``v_j' = v_j + eps (v_i - v_j)``, ``eps = (1 + r)/2`` (seed Eq. (1)).
    ``T = <v^2>`` cools as ``exp(-(1 - r^2) t / 2)``.
    """

    r: float

    species = ("gas",)

    def __post_init__(self):
        _unit(self, "r")

    @property
    def gain(self):
        """``eps = (1 + r)/2``, the gain of Eq. (5) for equal masses (array-valued for a sweep)."""
        return (1.0 + self.r) / 2.0

    @property
    def masses(self):
        """``(1,)``: unit mass."""
        return (1.0,)

    @property
    def fractions(self):
        """``(1,)``: one species."""
        return (1.0,)

    @property
    def gains(self):
        """``((eps,),)``."""
        return ((self.gain,),)

    def channels(self) -> Channels:
        """One channel: every collision is with the gas, gain ``eps``."""
        return Channels(((1.0,),), ((float(self.gain),),), ("gas",))


@scene_dataclass
class Mixture(SceneModel):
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

    species = ("1", "2")

    def __post_init__(self):
        _pos(self, "m1")
        _pos(self, "m2")
        _unit(self, "p")
        _unit(self, "r11")
        _unit(self, "r22")
        _unit(self, "r12")

    @property
    def gains(self):
        """``((g11, g12), (g21, g22))``, ``g_ab = (1 + r_ab) m_b / (m_a + m_b)`` (Eq. (1), (5)).

        Written so for every pair, the like ones too (``(1 + r11) m1 / (m1 + m1)``, equal
        to ``(1 + r11)/2`` to rounding): the collision rule, its compiled tables and the
        Langevin pools all read these, and seeded runs depend on the last bit."""
        m, r = (self.m1, self.m2), ((self.r11, self.r12), (self.r12, self.r22))
        return tuple(tuple((1.0 + r[a][b]) * m[b] / (m[a] + m[b]) for b in range(2))
                     for a in range(2))

    @property
    def masses(self):
        """``(m1, m2)``."""
        return (self.m1, self.m2)

    @property
    def fractions(self):
        """``(p, 1 - p)``."""
        return (self.p, 1.0 - self.p)

    def theory(self) -> dict:
        """``{"1", "2": SpeciesTheory}``: tail exponent, temperature ratio, rates (§3.2-3.3)."""
        from superstat.theory.mixture import mixture_species_theory

        return mixture_species_theory(self)

    def check_mean_field(self) -> None:
        """Refuse ``r11 = r22 = r12 = 1``: an elastic mixture does not cool, its scaled law
        stays the Gaussian start (n and sigma infinite, no Beck test; docs/theory.md §3.2);
        and a mass ratio ``m2/m1`` outside :data:`MASS_RATIO_RANGE`."""
        lo, hi = MASS_RATIO_RANGE
        ratio = np.asarray(self.m2, dtype=np.float64) / np.asarray(self.m1, dtype=np.float64)
        bad = ~((ratio >= lo) & (ratio <= hi))
        if np.any(bad):
            raise ValueError(
                f"the mass ratio m2/m1 must be in [{lo:.3g}, {hi:.3g}] for the mean-field theory "
                f"in float64, got {float(np.ravel(ratio)[np.argmax(np.ravel(bad))]):.6g}: the "
                "law starts from the variances 1/m_a, whose squares leave float64's range "
                "beyond it (superstat.scenes.MASS_RATIO_RANGE)")
        r = np.broadcast_arrays(*(np.asarray(getattr(self, k), dtype=np.float64)
                                  for k in ("r11", "r22", "r12")))
        if np.any((r[0] == 1.0) & (r[1] == 1.0) & (r[2] == 1.0)):
            raise ValueError(
                "r11 = r22 = r12 = 1 (elastic mixture): no cooling, the Gaussian start is the "
                "equilibrium (Maxwell) law at every time, so n and sigma are infinite and there "
                "is no Beck test to plan; give some restitution r < 1")

    def check_sizes(self, n_particles: int, n_impurities: int = 0) -> None:
        """Refuse a ``p`` that leaves a species fewer than 2 of ``n_particles`` particles."""
        counts = self.sizes(n_particles, n_impurities)
        if min(counts.values()) < 2:
            n1 = counts["1"]
            raise ValueError(
                f"p must leave each species at least 2 particles: p in "
                f"[{1.5 / n_particles:.3g}, {1.0 - 1.5 / n_particles:.3g}] for n_particles = "
                f"{n_particles}, got p = {float(self.p):g} ({n1} and {n_particles - n1} "
                "particles)")

    def channels(self) -> Channels:
        """Partners regardless of species: ``w_ab = x_b`` (``x_1 = p``), gains :attr:`gains`."""
        p = float(self.p)
        g = tuple(tuple(float(x) for x in row) for row in self.gains)
        return Channels(((p, 1.0 - p), (p, 1.0 - p)), g, ("1", "2"))


@scene_dataclass
class Impurity(SceneModel):
    """A fluid (unit mass, restitution ``r``) with test-particle impurities.

    Each impurity (mass ``M = mass_ratio``) collides at rate 1 with a random
    fluid particle: ``w' = Q w + (1 - Q) v``, ``Q = 1 - (1 + r0) m / (m + M)``;
    the fluid is unaffected (docs/theory.md §4.1). The impurity temperature
    is ``T_imp = M <w^2>``.
    """

    r: float
    r0: float
    mass_ratio: float

    species = ("fluid", "impurity")
    passive = (False, True)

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

    @property
    def masses(self):
        """``(1, M)``: the fluid's unit mass and the impurity's ``M = mass_ratio``."""
        return (1.0, self.mass_ratio)

    @property
    def fractions(self):
        """``(1, 0)``: only the fluid is picked as a partner."""
        return (1.0, 0.0)

    @property
    def gains(self):
        """``((eps, 0), (1 - Q, 0))``: the fluid meets itself, an impurity meets the fluid."""
        return ((self.fluid_gain, 0.0), (self.gain, 0.0))

    def channels(self) -> Channels:
        """Fluid meets fluid (gain ``eps``); an impurity meets the fluid (gain ``1 - Q``).

        The impurity's gain is written ``1 - Q`` here (the planner's mean-field
        law has always been computed so; equal to :attr:`gain` to rounding).
        """
        w = ((1.0, 0.0), (1.0, 0.0))  # both meet only the fluid (species 0)
        g = ((float(self.fluid_gain), 0.0), (1.0 - float(self.Q), 0.0))
        return Channels(w, g, ("fluid", "impurity"))

    def sizes(self, n_particles: int, n_impurities: int = 0) -> dict:
        """``{"fluid": N, "impurity": n_impurities}``."""
        return {"fluid": int(n_particles), "impurity": int(n_impurities)}

    def theory(self) -> dict:
        """``{"fluid", "impurity": SpeciesTheory}``: theta, tail amplitude, Kesten root (§4)."""
        from superstat.theory.impurity import impurity_species_theory

        return impurity_species_theory(self)

    def check_mean_field(self) -> None:
        """Refuse ``r = 1`` (an elastic fluid stays Gaussian: n and sigma infinite, no Beck
        test) and ``|Q| >= Q_c`` (no scaled law of the impurity exists, docs/theory.md §4.4),
        naming the allowed ``mass_ratio`` range (:func:`impurity_mass_range`)."""
        import math

        from superstat._validation import check_range

        check_range("mass_ratio", float(self.mass_ratio), 0.0, None, lo_open=True)
        r, r0, mu = float(self.r), float(self.r0), float(self.mass_ratio)
        if r == 1.0:
            raise ValueError(
                "r must be < 1 for an Impurity plan: an elastic fluid (r = 1) stays Gaussian, "
                "so n and sigma are infinite and there is no Beck test to plan")
        Q, qc = (mu - r0) / (mu + 1.0), math.sqrt((1.0 + r * r) / 2.0)
        if not abs(Q) < qc:
            lo, hi = impurity_mass_range(r, r0)
            raise ValueError(
                f"mass_ratio must be in ({lo:.6g}, {hi:.6g}) at r = {r:g}, r0 = {r0:g}, giving "
                f"|Q| < Q_c = sqrt((1 + r^2)/2) = {qc:.6g}; got {mu:g} (Q = "
                f"(mass_ratio - r0)/(mass_ratio + 1) = {Q:.6g}): the impurity's temperature "
                "relative to the fluid's grows without bound, no scaled law exists "
                "(docs/theory.md §4.4)")


Scene = PureGas | Mixture | Impurity
"""The built-in scenes (a scene of one's own is any :class:`SceneModel`)."""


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
