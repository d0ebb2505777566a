"""Coverage of fit()'s default (Auto: grid quadrature for Beck's marginal) over replicas."""

import math

import numpy as np
import pytest
from scipy import stats as st

from superstat.models import beck_marginal

R = 20


@pytest.mark.slow
def test_default_coverage():
    """20 replicas of 2000 Student-t(3) velocities (unit variance, n = 3), each fitted
    by ``fit``'s default.

    Location and width together: for calibrated, near-normal posteriors the
    z-scores (posterior mean - 3) / posterior sd of the 20 independent replicas are
    standard normal, so their sum of squares is chi-square(20); it must lie between
    the two-sided 5e-5 quantiles (2.5e-5 each side). Width alone: the RMS posterior sd
    against the sd of the 20 posterior means; for exact posteriors their squared ratio
    is 19 / chi-square(19), bounded at its two-sided 5e-5 quantiles. Every fit must pass
    its diagnostics. Total false-alarm rate 1e-4 (Bonferroni over the two).

    Power, stated: intervals that cover 90% instead of 95% (sd too small by
    1.645/1.96) fail the sum of squares with probability 0.005 and the width ratio
    with probability 0.005: 20 replicas at 1e-4 cannot see so small a miscalibration;
    they catch a posterior sd off by a factor of two or a bias of a posterior sd.
    """
    import superstat
    from superstat.inference import fit

    superstat.enable_x64()
    means, sds = [], []
    for rep in range(R):
        v = np.random.default_rng(500 + rep).standard_t(3.0, 2000) / np.sqrt(3.0)
        r = fit(beck_marginal, v, seed=rep, num_samples=1000)
        assert r.ok, r.problems
        assert r.info["method"] == "grid"
        s = r.summary["n"]
        means.append(s.mean)
        sds.append(s.sd)
    chi2 = float(np.sum(((np.array(means) - 3.0) / np.array(sds)) ** 2))
    assert st.chi2.ppf(2.5e-5, R) < chi2 < st.chi2.isf(2.5e-5, R), (chi2, means, sds)
    ratio = math.sqrt(np.mean(np.square(sds))) / np.std(means, ddof=1)
    lo_q, hi_q = st.chi2.ppf([2.5e-5, 1 - 2.5e-5], R - 1)
    assert math.sqrt((R - 1) / hi_q) < ratio < math.sqrt((R - 1) / lo_q), (ratio, means, sds)
