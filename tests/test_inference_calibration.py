"""Calibration of the Beck-test pipeline over independent replicas (slow).

A reduced version of benchmarks/calibration.py: the main job's own pipeline
(planner, exact collision Monte Carlo, two-stage hierarchical fits) on
replicas with fresh seeds.
"""

import numpy as np
import pytest
from scipy import stats

R = 20


@pytest.mark.slow
def test_pipeline_coverage_pure_gas():
    """r = 0.5, 8 ensembles x 4000 particles per replica, 20 replicas, t planned.
    For each of n (velocities), n (beta), sigma and n - (2 sigma - 1): the 95%
    HDI covers its truth in at least 14 of 20 replicas (P(Bin(20, 0.95) <= 13)
    = 3.4e-5 each, 1.4e-4 for the four), and the mean posterior sd lies within
    [0.60, 2.29] of the scatter of the posterior means over replicas (the
    1e-4 two-sided band of sqrt(19 / chi2_19)): an interval far too wide fails
    as well as one too narrow."""
    import os
    import sys

    sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "benchmarks"))
    import calibration as cal

    import superstat

    superstat.enable_x64()
    cal.SIZES["test"] = (8, 4000)
    try:
        plan, recs = cal.run_cell(0.5, "test", "exact", R, 4242, samples=500)
    finally:
        cal.SIZES.pop("test")
    assert plan.ok, plan.problems
    row = cal.summarise(plan, recs)
    assert stats.binom.cdf(13, R, 0.95) < 5e-5
    assert row["failed_diagnostics"] <= 1, [r["problems"] for r in recs]
    lo = np.sqrt((R - 1) / stats.chi2.isf(5e-5, R - 1))
    hi = np.sqrt((R - 1) / stats.chi2.ppf(5e-5, R - 1))
    for k in cal.QUANT:
        assert row[k]["covered"] >= 14, (k, row[k])
        assert lo < row[k]["sd_ratio"] < hi, (k, row[k])
