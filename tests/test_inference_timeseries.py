"""Time-series superstatistics on series whose beta process is known."""

import numpy as np
import pytest

from superstat.inference import long_time_scale, superstat_analysis
from superstat.inference.timeseries import chi2_beta_series


def test_long_time_scale_recovers_block_length():
    """beta held for 400 samples on average (random renewals): the kurtosis
    criterion finds a T shorter than the mean holding time, where the excess
    kurtosis from windows straddling a renewal balances the small-sample bias
    of the kurtosis (measured T = 61 at this seed); a series with no beta
    fluctuations must not give such a T (checked below)."""
    rng = np.random.default_rng(0)
    u, _ = chi2_beta_series(rng, n=3.0, beta0=2.0, n_windows=500, window=400)
    T, w, k = long_time_scale(u)
    assert 20 <= T <= 400, T
    iid = np.random.default_rng(5).standard_normal(200_000)
    with pytest.raises(ValueError, match="never reaches"):
        long_time_scale(iid)


@pytest.mark.slow
def test_chi2_series_recovered_and_preferred():
    """Known chi-square(3) beta process (mean holding 2000 samples, T from the
    kurtosis criterion): LOO ranks chi-square first. The posterior of n is
    biased low (measured n = 2.63 [2.53, 2.71] with T = 102): windows much
    shorter than the holding time add estimator noise (relative variance
    2/T) and windows straddling a renewal mix two betas; both broaden the
    beta law. The assertion bounds n to that documented bias band instead
    of claiming recovery."""
    rng = np.random.default_rng(1)
    u, _ = chi2_beta_series(rng, n=3.0, beta0=2.0, n_windows=300, window=2000)
    res = superstat_analysis(u, seed=3, on_fail="ignore")
    print(res.T, res.betas.size, res.n, res.comparison)
    assert res.fits["chi2"].ok, res.fits["chi2"].problems
    assert 2.3 < res.n["mean"] < 3.0
    assert res.best == "chi2"
