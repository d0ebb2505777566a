"""The Langevin engine: Eq. (7) of the seed with a fluctuating inverse temperature.

Sources of beta (``T = 1/beta`` is what is stored), integrators, the
blackjax-style ``init``/``step`` pair with :func:`simulate_langevin` on top,
and the multiplicative-noise scene of the seed's Appendix A.
"""

from superstat.langevin.beck import BeckChiSquare, FixedBeta, InverseChiSquare, LogNormal
from superstat.langevin.coupled import CoupledRun, coupled
from superstat.langevin.derived import DerivedFromDensity, FromSamples
from superstat.langevin.engine import (
    LangevinInfo,
    LangevinParams,
    LangevinRun,
    LangevinState,
    init,
    simulate_langevin,
    step,
)
from superstat.langevin.from_collisions import FromCollisions, from_collision_run
from superstat.langevin.integrators import EulerMaruyama, ExactOU
from superstat.langevin.multiplicative import (
    MultiplicativeNoise,
    MultiplicativeRun,
    simulate_multiplicative,
)
from superstat.langevin.self_consistent import SelfConsistent

__all__ = [
    "BeckChiSquare",
    "CoupledRun", "coupled",
    "DerivedFromDensity",
    "EulerMaruyama",
    "ExactOU",
    "FixedBeta",
    "FromCollisions",
    "FromSamples",
    "InverseChiSquare",
    "LangevinInfo",
    "LangevinParams",
    "LangevinRun",
    "LangevinState",
    "LogNormal",
    "MultiplicativeNoise",
    "MultiplicativeRun",
    "SelfConsistent",
    "from_collision_run",
    "init",
    "simulate_langevin",
    "simulate_multiplicative",
    "step",
]
