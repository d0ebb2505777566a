"""Time-series superstatistics: the window-sum likelihood and the pipeline around it.

Theory in docs/theory.md §7.2-§7.4. Statistical tests use fixed seeds and
state their false-alarm rate (the probability of failing when the code is
right); the full coverage table is written by
``benchmarks/calibration_timeseries.py``.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.integrate as si
import scipy.stats as st

from superstat.inference import analyze_series, long_time_scale
from superstat.inference.timeseries import (
    _chi2_window_terms,
    chi2_beta_series,
    composite_weight,
    effective_dof,
    local_kurtosis,
    window_autocorrelation,
    window_sums,
)
from superstat.models.window_sums import (
    _chi2_u,
    _inv_chi2_u,
    _lognormal_u,
    window_sum_chi2_logpdf,
    window_sum_logpdf_quadrature,
)

CASES = [
    (10.0, 3.0, 1.0, 1.0),
    (49.0, 1.5, 2.0, 1.0),
    (4.0, 10.0, 0.5, 1.7),
    (200.0, 100.0, 3.0, 0.6),
    (7.3, 0.8, 5.0, 2.2),
]


# ---------------------------------------------------------------- the law of Q


@pytest.mark.parametrize("k,n,beta0,c", CASES)
def test_window_sum_law_is_normalised_and_is_an_F_law(k, n, beta0, c):
    """int p(Q) dQ = 1 by adaptive quadrature (scipy.quad, error estimate < 1e-9),
    and Q beta0 / (c k) ~ F(k, n) (scipy.stats.f) to rounding error."""

    def pdf(q):
        return math.exp(float(window_sum_chi2_logpdf(q, k, n, beta0, c)))

    mode = c * k / beta0
    parts = [si.quad(pdf, a, b, limit=400) for a, b in ((0, mode), (mode, 50 * mode),
                                                          (50 * mode, np.inf))]
    assert abs(sum(p[0] for p in parts) - 1.0) < 1e-8
    q = mode * np.array([0.01, 0.3, 1.0, 4.0, 100.0])
    ref = st.f.logpdf(q * beta0 / (c * k), k, n) + np.log(beta0 / (c * k))
    np.testing.assert_allclose(np.asarray(window_sum_chi2_logpdf(q, k, n, beta0, c)), ref,
                               rtol=0, atol=1e-10)


@pytest.mark.parametrize("T,demean", [(8, True), (50, True), (50, False)])
def test_window_sums_of_gaussian_samples_follow_the_law(T, demean):
    """Simulated from the definition (beta ~ chi-square(3), mean 2; T Gaussian
    samples given beta; window mean removed or not): the masses of the 20
    equal-probability bins of the law's CDF (F(k, n), k = T - 1 or T) pass a
    chi-square goodness-of-fit test at level 1e-4 (false-alarm rate 1e-4)."""
    rng = np.random.default_rng(11 + T + demean)
    m, n, beta0 = 40_000, 3.0, 2.0
    beta = rng.gamma(n / 2, 2 * beta0 / n, size=m)
    u = (rng.standard_normal((m, T)) / np.sqrt(beta)[:, None]).ravel()
    Q, k = window_sums(u, T, demean=demean)
    assert k == (T - 1 if demean else T)
    cdf = st.f.cdf(Q * beta0 / k, k, n)
    counts = np.bincount(np.minimum((cdf * 20).astype(int), 19), minlength=20)
    stat = np.sum((counts - m / 20) ** 2 / (m / 20))
    assert st.chi2.sf(stat, 19) > 1e-4, stat


@pytest.mark.parametrize("k,n,beta0,c", CASES)
def test_quadrature_matches_the_closed_form(k, n, beta0, c):
    """The Gauss-Hermite marginal (used for the inverse-chi-square and
    log-normal classes) reproduces the chi-square closed form to 1e-6 from the
    1e-6 to the 1 - 1e-6 quantile of Q (deterministic; far outside, where the
    prior and the window's likelihood barely overlap, it degrades)."""
    q = c * k / beta0 * st.f.ppf([1e-6, 0.01, 0.5, 0.99, 1 - 1e-6], k, n)
    exact = np.asarray(window_sum_chi2_logpdf(q, k, n, beta0, c))
    quad = np.asarray(window_sum_logpdf_quadrature(q, k, *_chi2_u(n, beta0), scale=c))
    np.testing.assert_allclose(quad, exact, rtol=0, atol=1e-6)


@pytest.mark.parametrize("law", ["inv_chi2", "lognormal"])
def test_quadrature_matches_adaptive_integration(law):
    """Other classes: Gauss-Hermite against scipy.quad of p(Q | beta) f(beta) over
    log beta, agreement 1e-7 (deterministic)."""
    k, c = 20.0, 1.3
    ulaw = _inv_chi2_u(4.0, 2.0) if law == "inv_chi2" else _lognormal_u(0.5, 0.7)
    logf = ulaw[0]
    for q in (2.0, 10.0, 40.0):
        x = q / c

        def integrand(u, x=x):  # called by quad within this iteration
            lp = st.gamma.logpdf(x, k / 2, scale=2 / math.exp(u)) + float(logf(jnp.asarray(u)))
            return math.exp(lp)

        ref = si.quad(integrand, -30, 30, limit=400, points=[math.log(k / x)])[0] / c
        got = float(window_sum_logpdf_quadrature(q, k, *ulaw, scale=c))
        assert abs(got - math.log(ref)) < 1e-7


@pytest.mark.slow
def test_score_and_hessian_match_autodiff():
    """The closed-form score and Hessian used by composite_weight agree with JAX
    autodiff of the log density to 1e-10 (deterministic)."""
    Q = np.array([0.5, 3.0, 10.0, 40.0, 200.0])
    k, c, th = 12.3, 0.8, np.array([math.log(2.7), math.log(1.3)])
    ll, S, H = _chi2_window_terms(Q, k, c, th)

    def f(t):
        return window_sum_chi2_logpdf(jnp.asarray(Q), k, jnp.exp(t[0]), jnp.exp(t[1]), c)

    tj = jnp.asarray(th)
    np.testing.assert_allclose(ll, np.asarray(f(tj)), atol=1e-10)
    np.testing.assert_allclose(S, np.asarray(jax.jacobian(f)(tj)), atol=1e-10)
    np.testing.assert_allclose(H, np.asarray(jax.hessian(lambda t: jnp.sum(f(t)))(tj)), atol=1e-10)


# ------------------------------------------------------------ correlated samples


def _ar1(rng, rho, size):
    z = rng.standard_normal(size)
    x = np.empty(size)
    x[0] = z[0]
    s = math.sqrt(1 - rho * rho)
    for i in range(1, size):
        x[i] = rho * x[i - 1] + s * z[i]
    return x


def test_effective_dof_independent_samples_is_exact():
    """rho = [1]: k = T - 1 (mean removed) or T, c = 1 (deterministic)."""
    assert effective_dof([1.0], 30) == (29.0, 1.0)
    assert effective_dof([1.0], 30, demean=False) == (30.0, 1.0)
    k, c = effective_dof(np.array([1.0, 0.0, 0.0]), 30)
    assert abs(k - 29.0) < 1e-12 and abs(c - 1.0) < 1e-12


def test_effective_dof_matches_moments_of_correlated_windows():
    """AR(1) samples, rho = 0.6, T = 40, window mean removed: the Monte Carlo
    mean and variance of Q over 20000 windows equal c k and 2 c^2 k (exact
    identities for a Gaussian quadratic form) within 4.5 standard errors
    (false-alarm rate below 1e-4 for the pair)."""
    rho, T, m = 0.6, 40, 20_000
    rng = np.random.default_rng(3)
    u = _ar1(rng, rho, m * T)
    # independent windows: restart the chain at each window
    w = u.reshape(m, T)
    w[:, 0] = rng.standard_normal(m)
    for i in range(1, T):
        w[:, i] = rho * w[:, i - 1] + math.sqrt(1 - rho * rho) * rng.standard_normal(m)
    Q, _ = window_sums(w.ravel(), T)
    k, c = effective_dof(rho ** np.arange(T), T)
    mean, var = c * k, 2 * c * c * k
    se_mean = math.sqrt(np.var(Q) / m)
    assert abs(np.mean(Q) - mean) < 4.5 * se_mean
    q2 = (Q - np.mean(Q)) ** 2
    assert abs(np.var(Q) - var) < 4.5 * math.sqrt(np.var(q2) / m)
    assert k < 0.6 * (T - 1)  # the correlation removes degrees of freedom


def test_window_autocorrelation():
    """Independent samples (a heavy-tailed scale mixture, the scale constant over
    blocks of 200) give rho = [1] unless the first lag product exceeds 4 noise sd:
    each window is standardised by its own rms, so the scale drops out and the
    pooled lag product of independent standardised samples has sd 1/sqrt(N),
    one-sided rate 3.2e-5.

    AR(1) with rho = 0.6 (scale constant over blocks of 2000), T = 200: the
    pooled statistic is the mean over windows of the ratio
    N_l / D = sum_i w_i w_(i+l) / sum_i w_i^2 (w the demeaned window), which the
    function maps to rho_l by its window-mean correction
    rho_l = raw_l (1 - tau/T) T/(T - l) + tau/T. E[raw_l] is computed here from the
    Gaussian quadratic forms (x ~ N(0, Sigma), Sigma_ij = rho^|i-j|): E[N/D] =
    E N/E D - Cov(N, D)/(E D)^2 + E N Var D/(E D)^3 + O(1/T^2), with E = tr(M Sigma),
    Cov = 2 tr(M Sigma M' Sigma). This keeps the ratio's own O(1/T) bias, which the
    correction does not remove (E[rho_1] = 0.594, not 0.6, at T = 200). The
    returned rho_l must match that expectation within z standard errors from the
    spread of the per-window ratios over the 2000 windows (batch means: the
    windows are independent but for O(tau/T) at their edges, and the scale mixture
    drops out of each ratio), plus the O(tau^2/T^2) = 4e-4 (tau = 4) remainder;
    two-sided 2.5e-5 each (z = 4.21). Total false-alarm rate 8.2e-5."""
    rng = np.random.default_rng(4)
    iid = rng.standard_normal(400_000) * np.repeat(rng.gamma(1.5, 1, 2000), 200)
    assert list(window_autocorrelation(iid, 100)) == [1.0]
    x = _ar1(rng, 0.6, 400_000) * np.repeat(1 / np.sqrt(rng.gamma(1.5, 1, 200)), 2000)
    T = 200
    r = window_autocorrelation(x, T)
    w = x.reshape(-1, T)
    w = w - w.mean(axis=1, keepdims=True)
    i = np.arange(T)
    sigma = 0.6 ** np.abs(i[:, None] - i[None, :])
    C = np.eye(T) - 1.0 / T  # the window mean removed
    tau = 1.0 + 2.0 * float(np.sum(r[1:]))  # the function's own tau, used in its map
    z = st.norm.isf(2.5e-5 / 2)
    for lag in (1, 2):
        A = np.zeros((T, T))
        A[i[: T - lag], i[lag:]] = 0.5
        A = C @ (A + A.T) @ C
        eN, eD = np.trace(A @ sigma), np.trace(C @ sigma)
        vD, cND = 2 * np.trace(C @ sigma @ C @ sigma), 2 * np.trace(A @ sigma @ C @ sigma)
        raw = eN / eD - cND / eD**2 + eN * vD / eD**3
        gain = (1.0 - tau / T) * T / (T - lag)
        expected = raw * gain + tau / T
        per = np.sum(w[:, : T - lag] * w[:, lag:], axis=1) / np.sum(w * w, axis=1)
        se = gain * per.std(ddof=1) / math.sqrt(per.size)
        assert abs(r[lag] - expected) < z * se + 4e-4, (lag, r[:3], expected, se)


# -------------------------------------------------------- the composite weight


def test_composite_weight_independent_and_held_windows():
    """Windows with independent betas: the long-run variance equals the
    model-based one, weight near 1 (the estimated tau_int of white noise has
    a relative sd of about sqrt(22/M) = 0.05 and var(psi) about 0.03 at
    M = 10000; 0.8 is more than 3.5 combined sd below 1). Betas held over 20
    windows: the weight falls to about 1/tau_int ~ 1/20 (< 0.2 is more than
    10 sd from 1)."""
    rng = np.random.default_rng(6)
    T, M = 50, 10_000
    beta = rng.gamma(1.5, 2 * 2.0 / 3.0, size=M)
    u = (rng.standard_normal((M, T)) / np.sqrt(beta)[:, None]).ravel()
    Q, k = window_sums(u, T)
    w = composite_weight(Q, k)
    assert 0.8 < w["weight"] <= 1.0, w
    assert abs(w["n_mle"] - 3.0) < 5 * 3.0 * w["sd_log_n"], w
    held = np.repeat(rng.gamma(1.5, 2 * 2.0 / 3.0, size=M // 20), 20 * T)
    u2 = rng.standard_normal(M * T) / np.sqrt(held)
    Q2, k2 = window_sums(u2, T)
    w2 = composite_weight(Q2, k2)
    assert w2["weight"] < 0.2 and w2["tau_int"] > 5, w2


# ----------------------------------------------------------- the time scale T


def test_local_kurtosis_of_gaussian_windows():
    """For m iid Gaussian points the expected sample kurtosis is exactly
    3 (m - 1)/(m + 1); 100000 windows of m = 10 match it within 4.5 standard
    errors (false-alarm rate 7e-6)."""
    rng = np.random.default_rng(7)
    m, nw = 10, 100_000
    u = rng.standard_normal(m * nw)
    w = u.reshape(nw, m)
    d = w - w.mean(axis=1, keepdims=True)
    b2 = np.mean(d**4, axis=1) / np.mean(d**2, axis=1) ** 2
    assert abs(local_kurtosis(u, m) - 3 * (m - 1) / (m + 1)) < 4.5 * np.std(b2) / math.sqrt(nw)


def test_long_time_scale_is_the_crossing_of_three():
    """The returned T lies between the two grid windows where the local
    kurtosis crosses 3 (a property of the code), below the mean holding time
    of beta (the straddling excess grows with T/tau, the small-sample deficit
    falls with T, so the crossing is below tau); an iid Gaussian series never
    crosses (its kurtosis deficit is 3 (m - 1)/(m + 1) < 3 at every m)."""
    rng = np.random.default_rng(0)
    u, _ = chi2_beta_series(rng, n=3.0, beta0=2.0, n_windows=500, window=400)
    T, w, k = long_time_scale(u)
    i = int(np.argmax(k >= 3))
    assert i > 0 and w[i - 1] <= T <= w[i] and k[i - 1] < 3 <= k[i]
    assert T < 400
    iid = np.random.default_rng(5).standard_normal(200_000)
    with pytest.raises(ValueError, match="never reaches"):
        long_time_scale(iid)


# ----------------------------------------------------------------- the pipeline


@pytest.mark.slow
def test_analyze_series_recovers_n_on_one_large_series():
    """chi-square(3) beta held for 500 samples on average, 1000 holding times,
    windows of T = 25 (T/tau = 0.05: the straddling bias of n is about
    +0.35 n T/tau = +0.05, a third of the posterior sd). The posterior mean is
    within 4.5 posterior sd of n = 3: with the bias that is a false-alarm
    rate below 1e-4. The grid draws are i.i.d., so their diagnostics hold."""
    rng = np.random.default_rng(21)
    u, _ = chi2_beta_series(rng, n=3.0, beta0=2.0, n_windows=1000, window=500)
    res = analyze_series(u, T=25, seed=2, classes=("chi2",), on_fail="warn")
    assert res.window == 25 and res.dof == 24.0 and res.scale == 1.0
    assert abs(res.n["mean"] - 3.0) < 4.5 * res.n["sd"], res.n
    # the composite weight is well below 1: about 20 windows share a beta
    assert res.weight["weight"] < 0.3
    assert res.betas.shape == res.sums.shape and res.verdict == "chi2" and res.elpd == {}


def test_analyze_series_bad_options():
    u = np.random.default_rng(0).standard_normal(10_000)
    with pytest.raises(ValueError, match="correlation"):
        analyze_series(u, T=50, correlation="bogus")
    with pytest.raises(ValueError, match="classes"):
        analyze_series(u, T=50, classes=("lognormal",))
    with pytest.raises(ValueError, match=r"T must be in \[2, 500\]"):
        analyze_series(u, T=2000)


def _rival_gap(res, rng, size=20_000):
    """Mean and sd of the per-window log-density gap between the chi-square class at the
    true parameters and each rival class at its posterior means, on fresh windows."""
    import jax.numpy as jnp

    from superstat.models.window_sums import WindowSumChi2

    k, c = res.dof, res.scale
    beta = rng.gamma(1.5, 2 * 2.0 / 3.0 * res.rms**2, size=size)  # beta0 = 2 in 1/rms^2 units
    Q = c * 2.0 * rng.gamma(k / 2, 1.0, size=size) / beta
    lt = np.asarray(WindowSumChi2(k, 3.0, 2.0 * res.rms**2, c).log_prob(jnp.asarray(Q)))
    out = {}
    for cls in ("inv_chi2", "lognormal"):
        d = lt - np.concatenate([res._q_logpdf(cls, q) for q in np.array_split(Q, 20)])
        out[cls] = (float(np.mean(d)), float(np.std(d)))
    return out


@pytest.mark.slow
def test_analyze_series_chooses_the_class_of_the_series():
    """chi-square(3) beta drawn afresh for every window (T = 50 given, 4000
    windows, composite weight near 1). The verdict must be the chi-square
    class. It names chi-square when, against both rivals, w (elpd_chi2 -
    elpd_rival) >= log 18 = 2.9 (then its LOO weight is >= 0.9) and the lead
    passes both conditions of lead_tests (lead >= z_needed se and lead >= log 9 /
    w_lo). The expected lead over a rival is M times the mean per-window
    log-density gap between the true law and the rival at its fitted
    parameters, with sd sqrt(M) times the gap's sd; both are measured on 20000
    fresh windows, and the test first requires the design to put the largest
    of the three thresholds at least 4.5 sd below the expected lead (the se of
    the lead is about that sd times sqrt(tau), tau near 1 here), so that
    (normal approximation of a sum of 4000 terms, less the O(1) LOO penalty of
    two parameters) the verdict fails by chance with probability below 4e-6
    per rival, 1e-5 in all."""
    rng = np.random.default_rng(5)
    M, T = 4000, 50
    beta = rng.gamma(1.5, 2 * 2.0 / 3.0, size=M)
    u = (rng.standard_normal((M, T)) / np.sqrt(beta)[:, None]).ravel()
    res = analyze_series(u, T=T, seed=1)
    w = res.weight["weight"]
    for cls, (mean, sd) in _rival_gap(res, np.random.default_rng(6)).items():
        mu, sigma = M * mean, math.sqrt(M) * sd
        ch = res.choice[cls]
        need = max(2.9 / w, math.log(9.0) / ch["w_lo"],
                   ch["z_needed"] * sigma * math.sqrt(ch["tau"]))
        assert (mu - 2.0 - need) / sigma > 4.5, (cls, mu, sigma, w, ch)
    assert res.verdict == "chi2", (res.elpd, res.loo_weights)


@pytest.mark.slow
def test_coverage_of_n_over_replicas():
    """20 replicas, chi-square(3) beta held for 1000 samples on average, 100
    holding times each, the whole pipeline (kurtosis T, window sums, weight,
    grid posterior).

    Each posterior mean standardised by its own posterior sd, z = (mean - 3)/sd (the
    posterior is integrated over the noise of the composite weight, a t-like law, so
    its sd is not the sd of the point estimate). Location and width: for calibrated
    posteriors the sum of squares of the z about n = 3 is chi-square(20), bounded by
    its two-sided 5e-5 quantiles (2.5e-5 each side); width alone: their sum of
    squares about their own mean is chi-square(19), bounded the same way. This
    replaces a coverage floor (13 of 20), which intervals covering 90% instead of
    95% pass with probability 0.9996. Power, stated: intervals covering 90% (sd too
    small by 1.645/1.96) fail the first sum with probability 0.005; 20 replicas at
    1e-4 resolve an sd off by a factor of two or a bias of a posterior sd, not a
    few per cent of coverage. Diagnostics: the grid's 2000 draws are i.i.d.; their
    ESS is below 400 only if the ESS estimator errs by a factor of 5, far beyond its
    sd of a few per cent, probability below 1e-6. Total false-alarm rate below
    1.01e-4.
    """
    means, sds, failed = [], [], 0
    for rep in range(20):
        rng = np.random.default_rng(1000 + rep)
        u, _ = chi2_beta_series(rng, n=3.0, beta0=2.0, n_windows=100, window=1000)
        res = analyze_series(u, seed=rep, classes=("chi2",), num_samples=1000)
        means.append(res.n["mean"])
        sds.append(res.n["sd"])
        failed += res.n["ess"] < 400
    z = (np.array(means) - 3.0) / np.array(sds)
    s0 = float(np.sum(z**2))
    assert st.chi2.ppf(2.5e-5, 20) < s0 < st.chi2.isf(2.5e-5, 20), (s0, means, sds)
    ss = float(np.sum((z - z.mean()) ** 2))
    lo_q, hi_q = st.chi2.ppf([2.5e-5, 1 - 2.5e-5], 19)
    assert lo_q < ss < hi_q, (ss, means, sds)
    assert failed == 0, failed
