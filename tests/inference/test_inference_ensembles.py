"""Effective sample size between ensembles (no MCMC)."""

import numpy as np

from superstat.inference import ensemble_ess_factor, quick_n_chi2, quick_n_student_t


def test_quick_estimators_consistent():
    """On 2e5 points, the quick estimators are within 3% of the truth (their sd at
    this size is below 1%)."""
    rng = np.random.default_rng(0)
    assert abs(quick_n_student_t(rng.standard_t(3.0, 200_000)) / 3.0 - 1) < 0.03
    assert abs(quick_n_chi2(rng.chisquare(3.0, 200_000)) / 3.0 - 1) < 0.03


def test_factor_near_one_for_independent_ensembles():
    """60 ensembles of iid Student-t(3): N_eff/N near 1. The ratio of two variance
    estimates with ~60 d.o.f. has relative sd ~0.26, so > 0.45 fails with
    probability below 1e-3."""
    rng = np.random.default_rng(1)
    k, info = ensemble_ess_factor(rng.standard_t(3.0, (60, 4000)), quick_n_student_t)
    assert k > 0.45


def test_factor_small_when_ensembles_share_fluctuations():
    """Each ensemble with its own n (3 exp(0.3 z)): the between-ensemble scatter
    exceeds the within-ensemble one, N_eff/N < 0.3."""
    rng = np.random.default_rng(2)
    ns = 3.0 * np.exp(0.3 * rng.standard_normal(60))
    vals = np.stack([rng.standard_t(n, 4000) for n in ns])
    k, info = ensemble_ess_factor(vals, quick_n_student_t)
    assert k < 0.3
    assert info["var_between"] > info["var_iid"]
