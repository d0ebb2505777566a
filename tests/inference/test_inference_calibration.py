"""Calibration of the Beck-test pipeline over independent replicas (slow).

A reduced version of benchmarks/calibration.py: the main job's own pipeline
(planner, exact collision Monte Carlo, two-stage hierarchical fits) on
replicas with fresh seeds.
"""

import numpy as np
import pytest
from scipy import stats

R = 20


ALPHA = 1e-4  # false-alarm rate of the whole test


def coverage_floor(R: int, alpha: float, level: float = 0.95) -> int:
    """Fewest of R independent ``level`` intervals that must cover: the smallest k
    with P(Binomial(R, level) < k) <= alpha."""
    return int(stats.binom.ppf(alpha, R, level))


@pytest.mark.slow
def test_pipeline_coverage_pure_gas():
    """r = 0.5, 8 ensembles x 10000 particles per replica (the default size), 20
    replicas, t planned.

    For each of n (velocities), n (beta), sigma and n - (2 sigma - 1), the 95% HDI
    must cover the value the planner predicts for this run (truth plus its expected
    bias, ``plan.bias``: finite time, time step and finite N; the test so checks
    the planner and the inference together) in at least
    ``coverage_floor(20, ALPHA / 8)`` = 13 of 20 replicas: each calibrated
    quantity falls below that with probability <= ALPHA / 8. A replica whose
    diagnostics failed counts as not covering. The mean posterior sd lies within
    the two-sided ALPHA / 8 band of sqrt(19 / chi2_19) times the scatter of the
    posterior means over replicas: an interval far too wide fails as well as one
    too narrow. 8 checks, ALPHA = 1e-4 in all.

    Power, stated: with 20 replicas a coverage floor at 1e-4/8 cannot see a small
    miscalibration: intervals covering 90% fall below 13 of 20 with probability 4e-4,
    80% with probability 0.03; the sd-ratio band (about [0.57, 2.6]) catches a posterior
    sd off by a factor of 2.6. The coverage over replicas themselves is measured, with
    its binomial band, in benchmarks/calibration.md."""
    import os
    import sys

    sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "..", "benchmarks"))
    import calibration as cal

    import superstat

    superstat.enable_x64()
    cal.SIZES["test"] = (8, 10000)
    try:
        plan, recs = cal.run_cell(0.5, "test", "exact", R, 4242, samples=500)
    finally:
        cal.SIZES.pop("test")
    assert plan.ok, plan.problems
    row = cal.summarise(recs, truth=plan.truth, t=plan.t, expected_bias=plan.bias)
    a = ALPHA / 8
    floor = coverage_floor(R, a)
    lo = np.sqrt((R - 1) / stats.chi2.isf(a / 2, R - 1))
    hi = np.sqrt((R - 1) / stats.chi2.ppf(a / 2, R - 1))
    for k in cal.QUANT:
        centre = plan.truth[k] + plan.bias[k]
        cov = sum(x["ok"] and x[k]["hdi95"][0] <= centre <= x[k]["hdi95"][1] for x in recs)
        assert cov >= floor, (k, cov, floor, [x["problems"] for x in recs if not x["ok"]])
        assert lo < row[k]["sd_ratio"] < hi, (k, row[k], lo, hi)
