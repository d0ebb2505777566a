"""Effective sample size between ensembles (no MCMC)."""

import numpy as np
from scipy import stats

from superstat.inference import ensemble_ess_factor, quick_n_chi2, quick_n_student_t

ALPHA = 1e-4  # false-alarm rate of each check below


def test_quick_student_t_is_consistent():
    """quick_n_student_t on 2e5 Student-t(3) points against n = 3, in units of its
    standard error. The standard error is measured from the same points: 20 blocks
    of 1e4, whose estimates scatter sqrt(20) times as much as the full one (the
    estimator is a smooth function of two sample quantiles, asymptotically normal
    with variance proportional to 1/size; its bias, O(1/size), is far below it).
    Student-t quantile, 19 degrees of freedom, two-sided ALPHA."""
    v = np.random.default_rng(0).standard_t(3.0, 200_000)
    est = quick_n_student_t(v)
    blocks = np.array([quick_n_student_t(b) for b in v.reshape(20, -1)])
    se = blocks.std(ddof=1) / np.sqrt(20)
    assert abs(est - 3.0) < stats.t.isf(ALPHA / 2, 19) * se, (est, se)


def test_quick_chi2_is_minkas_approximation():
    """quick_n_chi2 is Minka's closed-form approximation of the Gamma shape MLE, so
    its large-sample limit is not exactly n = 3 but Minka's formula evaluated at the
    exact s = log(alpha) - digamma(alpha), alpha = 3/2. The estimate on 2e5
    chi-square(3) points against that limit, in units of the standard error from
    20 blocks of 1e4 (as above): Student-t quantile at two-sided ALPHA."""
    from scipy import special

    alpha = 1.5
    s_exact = np.log(alpha) - special.digamma(alpha)
    limit = 2 * (3 - s_exact + np.sqrt((s_exact - 3) ** 2 + 24 * s_exact)) / (12 * s_exact)
    assert abs(limit / 3 - 1) < 0.015  # Minka: within 1.5% of the MLE for any shape
    b = np.random.default_rng(0).chisquare(3.0, 200_000)
    est = quick_n_chi2(b)
    blocks = np.array([quick_n_chi2(x) for x in b.reshape(20, -1)])
    se = blocks.std(ddof=1) / np.sqrt(20)
    assert abs(est - limit) < stats.t.isf(ALPHA / 2, 19) * se, (est, limit, se)


def test_factor_near_one_for_independent_ensembles():
    """60 ensembles of i.i.d. Student-t(3): N_eff/N = var_iid / var_between is an
    F(60, 59) variable (var_iid: the mean square of 60 half-sample differences over
    4, chi-square with 60 degrees of freedom; var_between: the sample variance of 60
    estimates, 59; sum and difference of two halves are uncorrelated, and the
    estimates are close to normal at 4000 points). One-sided bound: above the
    ALPHA quantile of F(60, 59)."""
    rng = np.random.default_rng(1)
    k, info = ensemble_ess_factor(rng.standard_t(3.0, (60, 4000)), quick_n_student_t)
    assert k > stats.f.ppf(ALPHA, 60, 59), k


def test_factor_small_when_ensembles_share_fluctuations():
    """Each ensemble with its own n (3 exp(0.3 z)): the between-ensemble scatter
    exceeds the within-ensemble one. var_between is sigma^2 / 59 times a noncentral
    chi-square (59 d.o.f., noncentrality lambda = sum (n_e - mean n)^2 / sigma^2, the
    true n_e known here), var_iid sigma^2 / 60 times a chi-square(60). Taking sigma^2
    at its upper ALPHA/3 bound from var_iid (which lowers lambda), N_eff/N lies below
    (chi2_60 upper ALPHA/3 quantile / 60) / (ncx2_59 lower ALPHA/3 quantile / 59)
    with probability at least 1 - ALPHA."""
    rng = np.random.default_rng(2)
    ns = 3.0 * np.exp(0.3 * rng.standard_normal(60))
    vals = np.stack([rng.standard_t(n, 4000) for n in ns])
    k, info = ensemble_ess_factor(vals, quick_n_student_t)
    a = ALPHA / 3
    sigma2_hi = info["var_iid"] * 60 / stats.chi2.ppf(a, 60)
    lam = np.sum((ns - ns.mean()) ** 2) / sigma2_hi
    bound = (stats.chi2.isf(a, 60) / 60) / (stats.ncx2.ppf(a, 59, lam) / 59)
    assert k < bound < 1, (k, bound)
    assert info["var_between"] > info["var_iid"]
