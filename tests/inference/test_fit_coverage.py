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

    Coverage: if the 95% intervals were exact the number covering n = 3 is
    Binomial(20, 0.95), and P(X <= 13) = 3.4e-5, so ``covered >= 14`` fails by chance
    with probability 3.4e-5. Width: the RMS posterior sd against the sd of the 20
    posterior means; for exact posteriors their squared ratio is 19 / chi-square(19),
    and the two-sided 1e-4 quantiles give the bounds. Every fit must pass its
    diagnostics. Total false-alarm rate about 1.4e-4.
    """
    import superstat
    from superstat.inference import fit

    superstat.enable_x64()
    covered, means, sds = 0, [], []
    for rep in range(R):
        v = np.random.default_rng(500 + rep).standard_t(3.0, 2000) / np.sqrt(3.0)
        r = fit(beck_marginal, v, seed=rep, num_samples=1000)
        assert r.ok, r.problems
        assert r.info["method"] == "grid"
        s = r.summary["n"]
        covered += s.hdi95[0] <= 3.0 <= s.hdi95[1]
        means.append(s.mean)
        sds.append(s.sd)
    assert covered >= 14, covered
    ratio = math.sqrt(np.mean(np.square(sds))) / np.std(means, ddof=1)
    lo_q, hi_q = st.chi2.ppf([5e-5, 1 - 5e-5], R - 1)
    assert math.sqrt((R - 1) / hi_q) < ratio < math.sqrt((R - 1) / lo_q), (ratio, means, sds)
