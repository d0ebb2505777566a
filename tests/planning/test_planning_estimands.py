"""Pseudo-true n and sigma from a characteristic function, against exact answers.

Deterministic quadrature. The tolerances follow from the discretisation: the
cf is given on a grid of spacing dk = 0.02 up to k = 40 (trapezoid and
cosine-transform errors of order dk^2 |G''| / 12 ~ 3e-5 relative, and the
density's aliasing at 2 pi / dk ~ 300, 1e-10), the expectations in the
Student-t fit by 400-point Gauss-Legendre rules (exact to 1e-12 for these
smooth integrands) and the Nelder-Mead optimisers stop at 1e-7 in log n and
1e-9 in log(sigma - 1/2). Propagated to n and sigma these give a few 1e-4; the
bounds below are 1e-3 (absolute, for Eq. (2)'s values 3, 3, 2) and 2e-3
(relative) with that margin, far below the posterior widths the values are
used against (0.01-0.05).
"""

import math

import numpy as np
import pytest
from scipy import integrate, stats

from superstat.planning import estimands as es


def _student_t_cf(nu):
    """cf on the planner's grid of the unit-variance Student-t with nu dof, in closed form:
    phi(k) = (a|k|)^(nu/2) K_(nu/2)(a|k|) / (Gamma(nu/2) 2^(nu/2 - 1)), a = sqrt(nu - 2)
    (K the modified Bessel function of the second kind; phi(0) = 1)."""
    from scipy import special

    k = es._K
    x = math.sqrt(nu - 2.0) * k
    h = nu / 2.0
    with np.errstate(invalid="ignore", over="ignore"):
        G = np.exp(h * np.log(np.where(x > 0, x, 1.0)) + np.log(special.kve(h, x)) - x
                   - special.gammaln(h) - (h - 1.0) * math.log(2.0))
    G = np.where(x > 0, G, 1.0)
    # the same law as the chi-square mixture it is (S = 1/beta, beta ~ Gamma(nu/2,
    # rate (nu - 2)/2)), checked at one k by quadrature
    a, rate = nu / 2.0, (nu - 2.0) / 2.0
    kk = k[50]
    f = lambda b: stats.gamma.pdf(b, a, scale=1.0 / rate) * math.exp(-kk * kk / (2 * b))  # noqa: E731
    assert abs(integrate.quad(f, 0, np.inf, limit=200)[0] - G[50]) < 1e-10
    return k, G


def test_scaling_state_gives_beck_values():
    """Eq. (2): Student-t n = 3 with a = n s^2 = 1, chi-square n = 3, and the
    truncated Lorentzian sigma = 2, b = 1 at every threshold. Measured
    accuracy of the quadratures: 2e-4 in n, 1e-4 in sigma, 5e-3 in b."""
    k, G = es.scaling_cf_grid()
    n, a = es.pseudo_true_student_t(k, G)
    assert n == pytest.approx(3.0, abs=1e-3)
    assert a == pytest.approx(1.0, abs=1e-3)
    assert es.pseudo_true_chi2(k, G) == pytest.approx(3.0, abs=1e-3)
    for q in (0.2, 0.1, 0.05):
        sigma, b, xmin = es.pseudo_true_tail(k, G, q=q)
        assert sigma == pytest.approx(2.0, abs=1e-3), q
        assert b == pytest.approx(1.0, abs=1e-2), q
        # the threshold is the q-quantile of |c| under Eq. (2)
        surv = 1.0 - (2.0 / math.pi) * (math.atan(xmin) + xmin / (1.0 + xmin**2))
        assert surv == pytest.approx(q, rel=1e-3)


@pytest.mark.parametrize("nu", [pytest.param(5.0, marks=pytest.mark.slow), 12.0])
def test_student_t_law_is_its_own_projection(nu):
    """A unit-variance Student-t with nu dof: the Student-t fit gives nu, the
    chi-square fit of beta gives nu, and the tail fit gives sigma = (nu+1)/2
    (its density is (1 + x^2/(nu - 2))^-(nu+1)/2). Accuracy as above, relative."""
    k, G = _student_t_cf(nu)
    n, a = es.pseudo_true_student_t(k, G)
    assert n == pytest.approx(nu, rel=2e-3)
    assert a == pytest.approx(nu - 2.0, rel=2e-3)
    assert es.pseudo_true_chi2(k, G) == pytest.approx(nu, rel=1e-3)
    sigma, b, _ = es.pseudo_true_tail(k, G, q=0.1)
    assert sigma == pytest.approx((nu + 1) / 2, rel=2e-3)


def test_pure_power_law_tail_bias_matches_theory():
    """The reason for the Lorentzian tail model: a pure Pareto fit above xmin
    under Eq. (2) converges to sigma = 2 - 0.72/xmin^2 + O(xmin^-4)
    (docs/theory.md §6.1). Computed here from the same tail moments: the
    Pareto MLE limit is a = 1/E[log(x/xmin)], sigma = (a+1)/2."""
    k, G = es.scaling_cf_grid()
    for q in (0.01, 0.002):
        xmin = es.tail_threshold(k, G, q)
        x, wd = es._tail_moments(k, G, xmin)
        a = float(np.sum(wd)) / float(np.sum(wd * np.log(x / xmin)))
        sigma = 0.5 * (a + 1.0)
        lead = 2.0 - 0.72 / xmin**2
        assert abs(sigma - lead) < 3.0 / xmin**4, (q, xmin, sigma, lead)
        assert sigma < 2.0 - 0.3 / xmin**2


def test_finite_time_values_approach_the_scaling_state():
    """From a Gaussian start the pseudo-true values move towards 3, 3, 2 with
    time at r = 0.5 (exact scheme), and the relaxation is slower at r = 0.9
    (the mixing per collision is p = (1 - r)/2)."""
    early = es.pseudo_true(0.5, 20.0)
    late = es.pseudo_true(0.5, 160.0)
    for f in ("n_velocities", "n_beta"):
        assert abs(getattr(late, f) - 3.0) < abs(getattr(early, f) - 3.0)
    assert abs(late.sigma_tail - 2.0) < abs(early.sigma_tail - 2.0)
    slow = es.pseudo_true(0.9, 160.0)
    assert abs(slow.n_beta - 3.0) > abs(late.n_beta - 3.0)


def test_fisher_sd_matches_chi2_closed_form_and_iid_scatter():
    """The chi-square n sd per point is 2 sqrt(alpha/(alpha psi'(alpha) - 1)) at
    alpha = 3/2 (closed form, 3.862); the Student-t one matches the inverse
    Fisher information computed independently by quadrature of the score."""
    from scipy import special

    f = es.fisher_sd(0.1)
    a = 1.5
    assert f["n_beta"] == pytest.approx(2 * math.sqrt(a / (a * special.polygamma(1, a) - 1)),
                                        rel=1e-12)
    # the Student-t's closed form against the Fisher information by quadrature
    # of the squared score (central differences of scipy's log density)
    n0, s0, eps = 3.0, 1.0 / math.sqrt(3.0), 1e-5

    def score(c):
        ln = lambda n, s: stats.t.logpdf(c, n, scale=s)  # noqa: E731
        return ((ln(n0 + eps, s0) - ln(n0 - eps, s0)) / (2 * eps),
                (ln(n0, s0 * (1 + eps)) - ln(n0, s0 * (1 - eps))) / (2 * eps * s0))

    def info(i, j):
        f_ = lambda c: score(c)[i] * score(c)[j] * stats.t.pdf(c, n0, scale=s0)  # noqa: E731
        return 2 * integrate.quad(f_, 0, np.inf, limit=400)[0]

    fi = np.array([[info(0, 0), info(0, 1)], [info(1, 0), info(1, 1)]])
    assert f["n_velocities"] == pytest.approx(math.sqrt(np.linalg.inv(fi)[0, 0]), rel=1e-6)
    assert 9.0 < f["n_velocities"] < 11.0  # 10.02; the sd of the iid MLE
    assert f["sigma_tail"] > 0


@pytest.mark.slow
def test_pseudo_true_against_simulation():
    """r = 0.5, t = 20, exact scheme: far from the scaling state (theory: n
    3.22, n_beta 3.15, sigma 2.24). The mean over 16 ensembles of 20000
    particles of the per-ensemble maximum-likelihood estimates matches the
    theory moved by the measured finite-N bias, within t standard errors of
    that mean plus a deterministic allowance. The standard error is the
    between-ensemble scatter / 4, so the statistic is Student-t with 15 dof;
    two comparisons at 5e-5 two-sided each (t_15 quantile 5.60), total 1e-4.

    Allowance (bounds, not fitted): the i.i.d. small-sample bias of the
    estimator (below 0.003 at N = 20000); for n from the velocities the
    finite-N bias, measured in the scaling state as C(r) (5000/N)^(2/3)
    (superstat.planning.beck_plan; 0.015 here, amplitude known to 45%), is
    taken anywhere in [0, 1.45 x that] (at t = 20 the tail is less developed,
    so its finite-N truncation is not assumed equal): centre of that range
    added, half its width allowed for; n from beta shows no finite-N bias,
    |bias| < 0.013 where measured, which is allowed for whole."""
    import jax

    from superstat.collisions import simulate
    from superstat.scenes import PureGas

    e = es.pseudo_true(0.5, 20.0)
    run = simulate(jax.random.PRNGKey(11), PureGas(r=0.5), n_particles=20000, times=[20.0],
                   n_ensembles=16, method="exact", observe=("velocities", "S"))
    c = np.asarray(run.velocities)[:, -1, :]
    beta = 1.0 / np.asarray(run.S)[:, -1, :]
    nv = np.array([stats.t.fit(row, floc=0.0)[0] for row in c])
    nb = np.array([2.0 * stats.gamma.fit(row, floc=0.0)[0] for row in beta])
    from superstat.planning.beck_plan import finite_n_bias

    fb = finite_n_bias(20000, 0.5)["n_velocities"]
    z = stats.t.isf(1e-4 / 2 / 2, 15)
    for est, th, allow in ((nv, e.n_velocities + 0.725 * fb, 0.003 + 0.725 * fb),
                           (nb, e.n_beta, 0.003 + 0.013)):
        se = est.std(ddof=1) / math.sqrt(est.size)
        assert abs(est.mean() - th) < z * se + allow, (est.mean(), th, se, allow)
