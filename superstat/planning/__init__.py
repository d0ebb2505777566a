"""Speed against accuracy: expected accuracy of a setting, its cost, and the cheapest setting
for a target.

* :mod:`~superstat.planning.measures` -- the scale-free cf deviation from Eq. (2).
* :mod:`~superstat.planning.predict` -- its expected bias (exact mean-field
  theory of the scheme at finite time) and noise (finite ``N E``).
* :mod:`~superstat.planning.cost` -- measured seconds per collision.
* :mod:`~superstat.planning.propose` -- the cheapest settings meeting a target.
* :mod:`~superstat.planning.estimands` -- pseudo-true n and sigma at finite time.
* :mod:`~superstat.planning.beck_plan` -- settings of the Beck test chosen from them.
"""

from superstat.planning.beck_plan import BeckPlan, expected_bias, plan_beck_run
from superstat.planning.cost import Throughput, measure_throughput, predicted_seconds
from superstat.planning.estimands import Estimands, fisher_sd, pseudo_true
from superstat.planning.measures import (
    DEFAULT_KS,
    EQ2_MEDIAN_ABS,
    cf_deviation,
    eq2_abs_cdf,
    median_scaled_ecf,
)
from superstat.planning.predict import (
    ExpectedAccuracy,
    expected_accuracy,
    mean_field_deviation,
    noise_per_sample,
    run_expected_accuracy,
    sigma_bias,
)
from superstat.planning.propose import DEFAULT_GRID, Proposal, Settings, propose_settings

__all__ = [
    "DEFAULT_KS",
    "EQ2_MEDIAN_ABS",
    "cf_deviation",
    "eq2_abs_cdf",
    "median_scaled_ecf",
    "ExpectedAccuracy",
    "expected_accuracy",
    "mean_field_deviation",
    "noise_per_sample",
    "sigma_bias",
    "run_expected_accuracy",
    "Throughput",
    "measure_throughput",
    "predicted_seconds",
    "Settings",
    "Proposal",
    "propose_settings",
    "DEFAULT_GRID",
    "BeckPlan",
    "plan_beck_run",
    "expected_bias",
    "Estimands",
    "pseudo_true",
    "fisher_sd",
]
