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

from superstat import collisions, langevin, planning, sampling, scenes, study, theory
from superstat._cache import enable_compilation_cache
from superstat._precision import enable_x64
from superstat._version import __version__
from superstat.collisions import GasRun, simulate
from superstat.collisions.schemes import Batch, Exact
from superstat.langevin import LangevinRun, simulate_langevin, simulate_multiplicative
from superstat.scenes import Impurity, Mixture, PureGas
from superstat.study import BeckResult, Plan, beck_test, plan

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

_LAZY = {"fit": "fit", "analyze_series": "analyze_series"}


def __getattr__(name):
    # numpyro and arviz are imported only when inference is first used, so a
    # user who only simulates does not pay for them at import time.
    import importlib

    if name == "inference":
        return importlib.import_module("superstat.inference")
    if name in _LAZY:
        return getattr(importlib.import_module("superstat.inference"), _LAZY[name])
    raise AttributeError(f"module 'superstat' has no attribute {name!r}")
