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
    """r = 0.5, 8 ensembles x 10000 particles per replica (the default size), 20
    replicas, t planned.
    For each of n (velocities), n (beta), sigma and n - (2 sigma - 1): the 95%
    HDI covers its truth in at least 12 of 20 replicas. The measured finite-N
    bias (benchmarks/finite_n.md, about 0.6 posterior sd at N = 10^4) lowers
    the coverage to about 90%, and P(Bin(20, 0.90) <= 11) = 6e-5 per quantity
    is the false-alarm rate (1e-6 for a posterior that covers at 95%); a
    posterior shifted by 2 sd (coverage ~50%) fails with probability 0.75. The
    mean posterior sd lies within
    [0.60, 2.29] of the scatter of the posterior means over replicas (the
    1e-4 two-sided band of sqrt(19 / chi2_19)): an interval far too wide fails
    as well as one too narrow."""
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
    assert stats.binom.cdf(11, R, 0.90) < 1e-4
    assert row["failed_diagnostics"] <= 1, [r["problems"] for r in recs]
    lo = np.sqrt((R - 1) / stats.chi2.isf(5e-5, R - 1))
    hi = np.sqrt((R - 1) / stats.chi2.ppf(5e-5, R - 1))
    for k in cal.QUANT:
        assert row[k]["covered"] >= 12, (k, row[k])
        assert lo < row[k]["sd_ratio"] < hi, (k, row[k])
