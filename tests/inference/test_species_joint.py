"""The joint fit over ensembles (one shape, each ensemble's scale free) and the species analysis
that uses it (docs/theory.md §10.3)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import optimize, stats

from superstat.inference._stage1_numpy import binned_nll
from superstat.inference.ensemble_fit import fit_ensembles, joint_mle, per_ensemble_mle
from superstat.models.observations import ensemble_histograms

Z4 = float(stats.norm.ppf(1.0 - 0.5e-4))  # two-sided false alarm 1e-4


def _gamma_data(rng, E, N, n, scales):
    a = 0.5 * n
    return np.stack([rng.gamma(a, s / a, N) for s in scales[:E]])


def _t_data(rng, E, N, n, scales):
    return np.stack([s * rng.standard_t(n, N) for s in scales[:E]])


def _profile_optimum(kind, data, n_bins=200):
    """The joint optimum by another route: for each shape, every ensemble's nuisance by
    scipy's bounded scalar minimiser, then the shape by Brent's method on the profile."""
    support = "real" if kind == "student_t" else "positive"
    edges, counts, scale, _ = ensemble_histograms(data, n_bins=n_bins, support=support)
    est = per_ensemble_mle(kind, data, n_bins=n_bins)
    E = data.shape[0]

    def profile(y):
        tot = 0.0
        for e in range(E):
            def f(u, e=e):
                th = np.array([[y, u]])
                return float(binned_nll(kind, th, edges, counts[e:e + 1], scale[e:e + 1])[0][0])
            c = est.theta[e, 1]
            r = optimize.minimize_scalar(f, bounds=(c - 1.0, c + 1.0), method="bounded",
                                         options={"xatol": 1e-10})
            tot += r.fun
        return tot

    lo, hi = float(np.min(est.y)) - 0.2, float(np.max(est.y)) + 0.2
    r = optimize.minimize_scalar(profile, bounds=(lo, hi), method="bounded",
                                 options={"xatol": 1e-9})
    return float(r.x)


@pytest.mark.parametrize("kind", ["chi2", "student_t"])
def test_joint_optimum_equals_profile_route(kind):
    """The arrow-Newton optimum equals the profile likelihood's optimum found by scipy's scalar
    minimisers (an independent optimiser on the same likelihood), to 1e-6 in log n (the
    minimisers' tolerances are 1e-9 to 1e-10; the profile is smooth)."""
    rng = np.random.default_rng(11)
    scales = [0.5, 1.0, 2.0, 4.0]
    make = _gamma_data if kind == "chi2" else _t_data
    data = make(rng, 4, 3000, 6.0, scales)
    je = joint_mle(kind, data)
    assert je.converged
    y_ref = _profile_optimum(kind, data)
    assert abs(je.y - y_ref) < 1e-6


def test_joint_tail_is_one_fit_of_all_speeds():
    """kind='tail': the joint fit is the truncated-Lorentzian fit of every ensemble's speeds
    together, and leaving an ensemble out is that fit without its speeds (identities)."""
    from superstat.inference._stage1_numpy import solve_stage1

    rng = np.random.default_rng(3)
    c = rng.standard_t(3, (5, 4000)) / math.sqrt(3.0)
    from superstat.inference.pure_gas import ensemble_tail

    x, xmin = ensemble_tail(c, 0.1)
    je = joint_mle("tail", x, xmin=xmin)
    th0 = np.array([math.log(1.5), math.log(min(1.0, 0.5 * xmin * xmin) / (xmin * xmin))])
    allx = x[np.isfinite(x)][None, :]
    th, _, _ = solve_stage1("tail", th0, allx, xmin)
    assert je.y == pytest.approx(float(th[0, 0]), abs=1e-12)
    rest = np.concatenate([r[np.isfinite(r)] for r in x[1:]])[None, :]
    th1, _, _ = solve_stage1("tail", th0, rest, xmin)
    assert je.y_loo[0] == pytest.approx(float(th1[0, 0]), abs=1e-12)


def test_joint_recovers_common_shape_and_jackknife_matches_curvature():
    """Independent Gamma samples with one shape n = 12 and scales spread over a factor 8: the
    joint log n lies within Z4 = 3.89 of its curvature standard error of log 12 (two-sided false
    alarm 1e-4; the binned MLE's bias, O(1/N) = 1e-4, is far below the se 0.007), and the
    jackknife variance over E = 16 ensembles, about se^2 chi2_15 / 15 for independent points,
    lies inside the chi-square band of false alarm 1e-4 (both tails)."""
    rng = np.random.default_rng(2026)
    E = 16
    scales = list(np.geomspace(0.5, 4.0, E))
    data = _gamma_data(rng, E, 20000, 12.0, scales)
    je = joint_mle("chi2", data)
    assert je.converged
    assert abs(je.y - math.log(12.0)) < Z4 * je.se_iid
    ratio = (je.se / je.se_iid) ** 2
    lo, hi = stats.chi2.ppf([0.5e-4, 1 - 0.5e-4], E - 1) / (E - 1)
    assert lo < ratio < hi


def test_fit_ensembles_joint_draws_are_student_t_on_log_scale():
    """method='joint': the draws are exp(y + se t_(E-1)): their log has the joint estimate as
    median within 4.5 Monte Carlo standard errors (2000 draws; se of a median
    sqrt(pi/2) s/sqrt(M)), and the interval quantiles are those of t_(E-1) to within the
    quantile's Monte Carlo error (false alarm below 1e-4 each)."""
    rng = np.random.default_rng(5)
    data = _gamma_data(rng, 6, 5000, 8.0, [1.0, 2.0, 3.0, 1.5, 0.7, 1.2])
    je = joint_mle("chi2", data)
    f = fit_ensembles("chi2", data, method="joint", num_samples=1000, num_chains=2, seed=1)
    ly = np.log(np.asarray(f.draws("n")).ravel())
    M = ly.size
    assert abs(np.median(ly) - je.y) < 4.5 * math.sqrt(math.pi / 2) * je.se * 1.2 / math.sqrt(M)
    # the 97.5% quantile of (log n - y)/se against t_5's, MC error from the binomial count
    u = (ly - je.y) / je.se
    q = stats.t.ppf(0.975, 5)
    frac = float(np.mean(u > q))
    assert abs(frac - 0.025) < 4.5 * math.sqrt(0.025 * 0.975 / M)
    assert f.info["n_ensembles"] == 6 and "jackknife" in f.info["method"]
    assert "tau" not in f.summary


def test_joint_bad_input():
    """Bad input: an unknown method, one ensemble, a tail without xmin: ValueError naming it."""
    rng = np.random.default_rng(0)
    d = rng.gamma(3.0, 1.0, (4, 500))
    with pytest.raises(ValueError, match="method must be"):
        fit_ensembles("chi2", d, method="pooled")
    with pytest.raises(ValueError, match="ensembles"):
        joint_mle("chi2", d[:1])
    with pytest.raises(ValueError, match="xmin"):
        joint_mle("tail", d)
    with pytest.raises(ValueError, match="kind"):
        joint_mle("gauss", d)


def test_species_analysis_auto_is_joint_and_two_stage_is_beck_analysis():
    """The species analysis: method='auto' with >= MIN_ENSEMBLES ensembles gives the joint fits
    (their values equal fit_ensembles(method='joint')'s, an identity); method='two-stage'
    gives exactly beck_analysis's intervals."""
    from superstat.inference.pure_gas import beck_analysis
    from superstat.inference.species import _analysis

    rng = np.random.default_rng(8)
    c = rng.standard_t(4, (4, 2000))
    b = rng.gamma(2.0, 0.5, (4, 2000))
    kw = dict(q=0.1, prior="gamma", num_warmup=10, num_samples=1000, num_chains=2, seed=0)
    r = _analysis(c, b, method="auto", **kw)
    ref = fit_ensembles("chi2", b, method="joint", num_samples=1000, num_chains=2, seed=0)
    assert r.summary("n_beta").hdi95 == ref.summary["n"].hdi95
    assert "joint" in r.fits["n_velocities"].info["method"]
    r2 = _analysis(c, b, method="two-stage", **kw)
    ref2 = beck_analysis(c, b, q=0.1, method="two-stage", num_samples=1000, num_chains=2, seed=0,
                         num_warmup=10)
    for k in ("n_velocities", "n_beta", "sigma_tail"):
        assert r2.summary(k).hdi95 == ref2.summary(k).hdi95


@pytest.mark.slow
def test_joint_interval_coverage_on_independent_ensembles():
    """Calibration of the joint interval where its assumptions hold: 200 replicas of E = 8
    independent ensembles of 2000 Gamma draws (shape n/2 = 4, scales spread over a factor 4).
    The count of 95% intervals covering n = 8 lies inside the binomial band of false alarm
    1e-4 (both tails) around 0.95."""
    rng = np.random.default_rng(77)
    R, E = 200, 8
    scales = list(np.geomspace(0.5, 2.0, E))
    hits = 0
    for r in range(R):
        d = _gamma_data(rng, E, 2000, 8.0, scales)
        f = fit_ensembles("chi2", d, method="joint", num_samples=1000, num_chains=2, seed=r,
                          on_fail="ignore")
        lo, hi = f.summary["n"].hdi95
        hits += lo <= 8.0 <= hi
    lo_k, hi_k = stats.binom.ppf([0.5e-4, 1 - 0.5e-4], R, 0.95)
    assert lo_k <= hits <= hi_k
