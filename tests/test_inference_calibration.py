"""Calibration of the posterior of n over repeated seeds (slow)."""

import numpy as np
import pytest
from scipy import stats

from models import beck_marginal
from superstat.inference import fit


@pytest.mark.slow
@pytest.mark.parametrize("n_true, size", [(1.5, 5000), (3.0, 5000), (30.0, 20000)])
def test_calibration_coverage(n_true, size):
    """20 seeds: the central 90% interval covers n_true in at least 14 of 20
    (P(Bin(20, 0.9) <= 13) = 0.0024, the false-alarm rate per n) and at most 20."""
    cover = 0
    for seed in range(20):
        rng = np.random.default_rng(1000 + seed)
        v = rng.standard_t(n_true, size)
        r = fit(beck_marginal, v, seed=seed, on_fail="ignore")
        d = r.draws("n").ravel()
        lo, hi = np.quantile(d, [0.05, 0.95])
        cover += int(lo <= n_true <= hi)
    assert stats.binom.cdf(13, 20, 0.9) < 0.003
    assert cover >= 14, f"coverage {cover}/20"
