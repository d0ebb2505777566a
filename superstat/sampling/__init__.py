"""Sampling: Monte Carlo samplers of the laws that :mod:`superstat.theory` gives in closed form.

:mod:`superstat.theory` is deterministic (closed forms, quadratures, fixed
points); the population-dynamics samplers that check it live here, one module
per concept:

* :mod:`.impurity` -- samples of the stationary impurity velocity, any sign of ``Q``
  (docs/theory.md §4.5);
* :mod:`.derived_map` -- one application of the derived map of Eq. (13)-(20) to a sample.

The gas and Langevin simulations themselves are :mod:`superstat.collisions`
and :mod:`superstat.langevin`.
"""

from superstat.sampling.derived_map import derived_map_population_step
from superstat.sampling.impurity import impurity_population

__all__ = ["impurity_population", "derived_map_population_step"]
