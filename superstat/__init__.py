"""superstat: granular gases, fluctuating temperatures and Tsallis statistics.

Where does Tsallis statistics come from? This package simulates a gas of
inelastically colliding particles (the inelastic Maxwell model, Sattin's
Eq. (1)), follows Beck's fluctuating inverse temperature through the dynamics,
and asks with a posterior whether Beck's superstatistics (chi-square beta with
n = 3 degrees of freedom) explains the power-law velocity distribution.

Subpackages (each re-exports its public names):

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

Units: time ``t`` counts collisions per particle in the gas (every particle
collides at Poisson rate 1) and is in units of ``1/gamma`` in the Langevin
engine; temperatures are in units of the initial temperature, velocities of
the gas are scaled by ``v0(t) = sqrt(T(t)/T0)``.
"""

from superstat import collisions, langevin, planning, sampling, scenes, theory
from superstat._cache import enable_compilation_cache
from superstat._precision import enable_x64, resolve_dtype
from superstat.collisions import GasRun, simulate
from superstat.langevin import (
    BeckChiSquare,
    DerivedFromDensity,
    EulerMaruyama,
    ExactOU,
    FixedBeta,
    FromCollisions,
    FromSamples,
    InverseChiSquare,
    LangevinRun,
    LogNormal,
    MultiplicativeNoise,
    SelfConsistent,
    simulate_langevin,
    simulate_multiplicative,
)
from superstat.planning import expected_accuracy, propose_settings, run_expected_accuracy
from superstat.scenes import Impurity, Mixture, PureGas

__version__ = "0.1.0"

__all__ = [
    "__version__",
    "enable_x64",
    "enable_compilation_cache",
    "resolve_dtype",
    # modules
    "scenes",
    "collisions",
    "langevin",
    "theory",
    "sampling",
    "inference",
    "planning",
    # scenes and the collision Monte Carlo
    "PureGas",
    "Mixture",
    "Impurity",
    "simulate",
    "GasRun",
    # the Langevin engine
    "simulate_langevin",
    "LangevinRun",
    "FixedBeta",
    "BeckChiSquare",
    "InverseChiSquare",
    "LogNormal",
    "DerivedFromDensity",
    "FromSamples",
    "FromCollisions",
    "SelfConsistent",
    "ExactOU",
    "EulerMaruyama",
    "MultiplicativeNoise",
    "simulate_multiplicative",
    # planning
    "expected_accuracy",
    "run_expected_accuracy",
    "propose_settings",
]


def __getattr__(name):
    # numpyro and arviz are imported only when inference is first used, so a
    # user who only simulates does not pay for them at import time.
    if name == "inference":
        import importlib

        return importlib.import_module("superstat.inference")
    raise AttributeError(f"module 'superstat' has no attribute {name!r}")
