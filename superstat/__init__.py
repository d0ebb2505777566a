"""superstat: granular gases, fluctuating temperatures and Tsallis statistics.

Where does Tsallis statistics come from? This package simulates a gas of
inelastically colliding particles (the inelastic Maxwell model, Sattin's
Eq. (1)), follows Beck's fluctuating inverse temperature through the dynamics,
and asks with a posterior whether Beck's superstatistics (chi-square beta with
n = 3 degrees of freedom) explains the power-law velocity distribution.

Start here::

    import superstat
    res = superstat.beck_test(superstat.PureGas(r=0.5), seed=0)   # plan, simulate, analyse
    print(res.table()); res.plot("beck_n3_output")

The top level holds what a user starts from: the scenes (:class:`PureGas`,
:class:`Mixture`, :class:`Impurity`), the schemes (:class:`Exact`,
:class:`Batch`), :func:`simulate`, :func:`plan`, :func:`beck_test`,
:func:`fit`, :func:`analyze_series`, the Langevin entry points
(:func:`simulate_langevin`, :func:`simulate_multiplicative`; the beta sources
live in :mod:`superstat.langevin`), :func:`enable_x64` and
:func:`enable_compilation_cache`.

Subpackages (each states its own ``__all__``):

* :mod:`superstat.scenes` -- the physical set-ups: :class:`PureGas`,
  :class:`Mixture`, :class:`Impurity`.
* :mod:`superstat.collisions` -- the collision Monte Carlo, :func:`simulate`.
* :mod:`superstat.langevin` -- Eq. (7) with a fluctuating beta, :func:`simulate_langevin`.
* :mod:`superstat.theory` -- closed forms and fixed points (scaling solution,
  superstatistical marginals, batch-scheme law, mixtures, impurities, derived map).
* :mod:`superstat.sampling` -- population-dynamics samplers of those laws
  (the impurity's stationary law, the derived map on a sample).
* :mod:`superstat.inference` -- numpyro fits, diagnostics and the Beck test
  (models live in the top-level :mod:`models` package).
* :mod:`superstat.planning` -- expected accuracy and cost of a setting, and
  the cheapest setting for a target.
* :mod:`superstat.study` -- the Beck test as one call: :func:`plan`,
  :func:`beck_test` and their typed results.

Units: time ``t`` counts collisions per particle in the gas (every particle
collides at Poisson rate 1) and is in units of ``1/gamma`` in the Langevin
engine; temperatures are in units of the initial temperature, velocities of
the gas are scaled by ``v0(t) = sqrt(T(t)/T0)``.
"""

from superstat._version import __version__

__all__ = [
    "__version__",
    # scenes and schemes
    "PureGas",
    "Mixture",
    "Impurity",
    "Exact",
    "Batch",
    # the collision Monte Carlo
    "simulate",
    "GasRun",
    # the Beck test
    "plan",
    "Plan",
    "beck_test",
    "BeckResult",
    # inference (imported on first use)
    "fit",
    "analyze_series",
    # the Langevin engine
    "simulate_langevin",
    "simulate_multiplicative",
    "LangevinRun",
    # settings
    "enable_x64",
    "enable_compilation_cache",
    # modules
    "scenes",
    "collisions",
    "langevin",
    "theory",
    "sampling",
    "inference",
    "planning",
    "study",
]

_LAZY = {
    "PureGas": "superstat.scenes",
    "Mixture": "superstat.scenes",
    "Impurity": "superstat.scenes",
    "Exact": "superstat.collisions.schemes",
    "Batch": "superstat.collisions.schemes",
    "simulate": "superstat.collisions",
    "GasRun": "superstat.collisions",
    "plan": "superstat.study",
    "Plan": "superstat.study",
    "beck_test": "superstat.study",
    "BeckResult": "superstat.study",
    "fit": "superstat.inference",
    "analyze_series": "superstat.inference",
    "simulate_langevin": "superstat.langevin",
    "simulate_multiplicative": "superstat.langevin",
    "LangevinRun": "superstat.langevin",
    "enable_x64": "superstat._precision",
    "enable_compilation_cache": "superstat._cache",
}
"""Public name -> the module it comes from. Every name, and every subpackage of
``__all__``, is imported on first access: ``import superstat`` alone loads no
jax, numpyro or arviz, so the ``superstat`` command reads and checks its
arguments and its file before paying for them (``from superstat import X``
works for every public name)."""

_MODULES = ("scenes", "collisions", "langevin", "theory", "sampling", "inference", "planning",
            "study")


def __getattr__(name):
    import importlib

    if name in _MODULES:
        return importlib.import_module(f"superstat.{name}")
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'superstat' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
