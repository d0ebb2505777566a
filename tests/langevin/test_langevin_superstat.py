"""Stationary laws of the Langevin engine against superstatistics, Eq. (9)-(12), (19)-(20).

Goodness of fit: Kolmogorov-Smirnov tests on independent paths (one snapshot
per path) at a false-alarm rate of 1e-4 each. The gamma*tau = 100 runs are
tested against the exact law at their finite gamma*tau, not the gamma*tau -> inf
marginal: with v = 0 at t = 0, the velocity at time t is Gaussian given the
history of T, with variance V = int_0^t 2 gamma e^(-2 gamma s) T(t - s) ds, and
the renewals (a Poisson process of rate 1/tau, at most one per step of the
engine) carry independent draws of T. So the law is E[Phi(x / sqrt(V))], which
differs from the limit E[Phi(x / sqrt(T))] by
O(1/(gamma tau)) (sup distance about 3e-4 for the chi-square source, 2% of the
KS critical distance at N = 20000, enough to raise the rate of a test against
the limit from 1e-4 to about 1.4e-4). V is built here by independent NumPy
code (:func:`_finite_gamma_tau_V`).
"""

import jax
import numpy as np
import pytest
import scipy.special as sp
import scipy.stats as st

from superstat.langevin import (
    BeckChiSquare,
    DerivedFromDensity,
    FromSamples,
    InverseChiSquare,
    LogNormal,
    SelfConsistent,
    simulate_langevin,
)
from superstat.langevin.from_collisions import from_collision_run

P_MIN = 1e-4
N = 20000
# One shape configuration for the gamma*tau = 100 runs (shared compilation).
CFG = dict(gamma=1.0, dt=1.0, n_steps=500, n_paths=N, save_every=500, v0=0.0)


def _finite_gamma_tau_V(rng, T_sampler, m, tau, dt=1.0, gamma=1.0, window=20):
    """(V, T): ``m`` draws of the variance V of v(t) given the history of T, and of the
    current temperature T, for the engine's process (superstat.langevin.engine): in each
    step of ``dt`` a first renewal at an Exp(tau) time if it falls inside the step (a
    second one in the same step is not made), the two pieces integrated exactly, so
    V = sum over pieces of T (e^(-2 gamma (t - b)) - e^(-2 gamma (t - a))). Only the last
    ``window`` steps are followed; everything before them weighs e^(-2 gamma window dt)
    = e^-40 and is represented by the temperature at the window's start (the law of T
    is the same at every renewal)."""
    T = T_sampler(rng, m)
    end = window * dt
    V = T * np.exp(-2 * gamma * end)
    for k in range(window):
        s = rng.exponential(tau, m)
        renew = s < dt
        T_new = np.where(renew, T_sampler(rng, m), T)
        a, b, e = k * dt, k * dt + np.minimum(s, dt), (k + 1) * dt
        w = lambda u: np.exp(-2 * gamma * (end - u))  # noqa: E731
        V += T * (w(b) - w(a)) + T_new * (w(e) - w(b))
        T = T_new
    return V, T


def finite_gamma_tau_cdf(cdf_limit, T_sampler, tau, seed, m=200_000):
    """(cdf, eps): the exact law of v(t) at finite gamma*tau as the limit law plus the
    correction Delta(x) = E[Phi(x/sqrt V) - Phi(x/sqrt T0)], estimated from ``m``
    draws (the difference vanishes unless the current segment is younger than a few
    1/gamma, so the estimate is nearly noise-free) on a grid and interpolated; and
    ``eps``, a bound on the error of that cdf: 6 standard errors of the estimate
    (max over the grid; exceeded with probability below 1e-8) plus 1e-7 for
    interpolation, the cut history (e^-40) and the draws taken as V = T0
    (|V/T0 - 1| < 1e-12, a change below 1e-12 in Phi). A KS
    statistic against it below c_alpha + eps is then a test at rate <= alpha."""
    V, T0 = _finite_gamma_tau_V(np.random.default_rng(seed), T_sampler, m, tau)
    live = np.abs(V / T0 - 1.0) > 1e-12  # the rest: V = T0 to 1e-12 relative
    sv, st0 = np.sqrt(V[live]), np.sqrt(T0[live])
    x = np.sinh(np.linspace(-np.arcsinh(60.0), np.arcsinh(60.0), 241)) / 3.0
    d = np.empty(x.size)
    se = np.empty(x.size)
    for i, xx in enumerate(x):
        diff = sp.ndtr(xx / sv) - sp.ndtr(xx / st0)
        d[i] = diff.sum() / m
        se[i] = np.sqrt(max((diff**2).sum() / m - d[i] ** 2, 0.0) / m)
    eps = 6 * float(se.max()) + 1e-7
    return (lambda v: cdf_limit(v) + np.interp(v, x, d, left=0.0, right=0.0)), eps


def ks_passes(v, cdf, eps, alpha=P_MIN):
    """One-sample KS statistic of ``v`` against ``cdf`` (known to within ``eps``) below
    its two-sided ``alpha`` critical value plus ``eps``: false-alarm rate <= alpha."""
    D = st.kstest(v, cdf).statistic
    return D < st.kstwo.isf(alpha, len(v)) + eps


def k0_cdf(x, a):
    """CDF of (a/pi) K0(a|x|), Eq. (20): 1/2 + sign(x) int_0^{a|x|} K0 / pi."""
    x = np.asarray(x)
    return 0.5 + np.sign(x) * sp.iti0k0(a * np.abs(x))[1] / np.pi


def test_chi_square_source_gives_student_t_marginal():
    """Beck's chi-square source, n = 3, beta0 = 3, gamma*tau = 100, from v = 0 at rest:
    at t = 5 tau the velocities follow Eq. (12) (Student-t, n = 3, scale 1/sqrt(beta0);
    here Eq. (2)), moved to its exact finite-gamma*tau law (module docstring): KS
    below the 1e-4 critical value plus the reference's error bound (false alarm 1e-4).
    T = 1/beta, beta = beta0 Gamma(n/2)/(n/2), drawn by NumPy for the correction."""
    run = simulate_langevin(jax.random.key(11), BeckChiSquare(3.0, 3.0, tau=100.0), **CFG)
    assert run.skipped_renewals == 0
    cdf, eps = finite_gamma_tau_cdf(st.t(df=3, scale=1 / np.sqrt(3.0)).cdf,
                                    lambda rng, n: 1.5 / (3.0 * rng.gamma(1.5, 1.0, n)),
                                    tau=100.0, seed=101)
    assert ks_passes(run.v[:, -1], cdf, eps)


def test_chi_square_source_fast_beta_is_not_superstatistical():
    """The same source with gamma*tau = 1: the stationary law is not Eq. (12);
    the KS test at its 1e-4 level must reject it (t = 25/gamma; measured
    p = 2e-7, KS distance 0.02). This is the test above failing when its
    premise gamma*tau >> 1 is broken."""
    cfg = dict(CFG, dt=0.05)  # same shapes as CFG: the compiled chunk is reused
    run = simulate_langevin(jax.random.key(12), BeckChiSquare(3.0, 3.0, tau=1.0), **cfg)
    p = st.kstest(run.v[:, -1], st.t(df=3, scale=1 / np.sqrt(3.0)).cdf).pvalue
    assert p < P_MIN, p


def test_gaussian_derived_source_gives_k0_law():
    """Derived beta, v_i, v_j Gaussian (v0 = 1), f_ab = 1, gamma = 1, gamma*tau = 100:
    the stationary law is Eq. (20), (a/pi) K0(a|v|) with a = sqrt(gamma)/(sqrt(2) f v0).
    The K0 law is that of Z Z'/a (a product of independent standard normals has density
    K0(|x|)/pi), i.e. T = (Z'/a)^2; KS against its exact finite-gamma*tau law (module
    docstring) at 1e-4; and the Gaussian of the same variance is rejected (p < 1e-10)."""
    src = DerivedFromDensity("gaussian", v0=1.0, f_ab=1.0, tau=100.0)
    v = simulate_langevin(jax.random.key(13), src, **CFG).v[:, -1]
    a = 1 / np.sqrt(2.0)
    cdf, eps = finite_gamma_tau_cdf(lambda x: k0_cdf(x, a),
                                    lambda rng, n: (rng.standard_normal(n) / a) ** 2,
                                    tau=100.0, seed=103)
    assert ks_passes(v, cdf, eps)
    assert st.kstest(v, st.norm(scale=1 / a).cdf).pvalue < 1e-10


def test_from_samples_gaussian_pool_gives_k0_law():
    """FromSamples with a pool of 10^5 Gaussian velocities (std 2), f_ab = 0.75,
    gamma = 1: K0 law with a = 1/(sqrt(2) 0.75 2), at its exact finite-gamma*tau law
    (module docstring; T = (Z'/a)^2 as above). KS at 1e-4."""
    pool = np.random.default_rng(0).normal(0, 2.0, 100_000)
    src = FromSamples(pool, f_ab=0.75, tau=100.0)
    v = simulate_langevin(jax.random.key(14), src, **CFG).v[:, -1]
    a = 1 / (np.sqrt(2.0) * 0.75 * 2.0)
    cdf, eps = finite_gamma_tau_cdf(lambda x: k0_cdf(x, a),
                                    lambda rng, n: (rng.standard_normal(n) / a) ** 2,
                                    tau=100.0, seed=104)
    assert ks_passes(v, cdf, eps)


def _reference_marginal(rng, T_sampler, n=200_000, tau=100.0):
    """Draws of the exact finite-gamma*tau law (module docstring): sqrt(V) Z."""
    V, _ = _finite_gamma_tau_V(rng, T_sampler, n, tau)
    return np.sqrt(V) * rng.standard_normal(n)


@pytest.mark.parametrize(
    "src, T_sampler",
    [
        pytest.param(InverseChiSquare(3.0, 2.0, tau=100.0),
         lambda rng, n: rng.gamma(3.0 / 2 + 1, 1 / (3.0 * 2.0 / 2), n), marks=pytest.mark.slow),
        (LogNormal(0.5, 0.8, tau=100.0),
         lambda rng, n: np.exp(-(0.5 + 0.8 * rng.standard_normal(n)))),
        pytest.param(
            DerivedFromDensity("student_t", sigma=2.0, v0=1.0, f_ab=0.9, tau=100.0),
            lambda rng, n: 0.81 * ((rng.standard_t(3, n) - rng.standard_t(3, n)) / np.sqrt(3)) ** 2,
            marks=pytest.mark.slow,
        ),
    ],
    ids=["inverse_chi2", "lognormal", "derived_student_t"],
)
def test_other_sources_give_their_superstatistical_marginal(src, T_sampler):
    """Stationary law = beta-average of Gaussians, Eq. (9), for gamma*tau = 100: two-sample
    KS (p > 1e-4, the false-alarm rate) against sqrt(V) Z, V the variance given the
    history of T at this finite gamma*tau (module docstring), T drawn by independent
    NumPy code."""
    v = simulate_langevin(jax.random.key(15), src, **CFG).v[:, -1]
    ref = _reference_marginal(np.random.default_rng(1), T_sampler)
    assert st.ks_2samp(v, ref).pvalue > P_MIN


def test_gamma_to_zero_at_fixed_ratio_is_a_time_rescaling():
    """The limit gamma -> 0 at fixed ratio (8) (``scale`` given, the scale of beta
    free): with gamma*tau and gamma*dt held fixed, gamma = 1 and gamma = 1e-6
    give the same paths (to rounding) in units of gamma t."""
    out = []
    for gamma in (1.0, 1e-6):
        src = DerivedFromDensity("gaussian", scale=0.5, tau=5.0 / gamma)
        run = simulate_langevin(jax.random.key(16), src, gamma=gamma, dt=0.5 / gamma,
                                n_steps=40, n_paths=256, save_every=20, v0=1.0)
        out.append(run.v)
    np.testing.assert_allclose(out[0], out[1], rtol=1e-7, atol=1e-9)


def test_self_consistent_one_generation_from_gaussian_start_is_k0():
    """Partners from the ensemble itself (normalised to T0 = 1), Gaussian start: the
    initial temperatures come from Gaussian pairs, T = (v_i - v_j)^2 / 2, so after
    a few 1/gamma (gamma*tau = 1000, t = 10/gamma: 1% of paths renewed again) the
    ensemble has the K0 law of Eq. (20) with a = 1 (KS p > 1e-4), not the Gaussian
    it started from (KS p < 1e-10): the Gaussian is not a fixed point."""
    v0 = np.random.default_rng(2).standard_normal(N)
    run = simulate_langevin(jax.random.key(17), SelfConsistent(tau=1000.0), gamma=1.0,
                            dt=0.5, n_steps=20, n_paths=N, save_every=20, v0=v0)
    v = run.v[:, -1]
    assert st.kstest(v, lambda x: k0_cdf(x, 1.0)).pvalue > P_MIN
    assert st.kstest(v, st.norm().cdf).pvalue < 1e-10


@pytest.mark.slow
def test_from_collisions_pure_gas_runs():
    """Beta from a collision Monte Carlo snapshot of a pure gas (r = 0.5): the
    stationary law is the superstatistical marginal of its v_rel (two-sample KS
    against sqrt(T) Z with T from the same snapshot pool, p > 1e-4)."""
    from superstat.langevin import FromCollisions
    from superstat.scenes import PureGas

    scene = PureGas(r=0.5)
    src = FromCollisions(jax.random.key(18), scene, n_particles=4096, times=[10.0, 15.0],
                         n_ensembles=2, tau=100.0)
    v = simulate_langevin(jax.random.key(19), src, **CFG).v[:, -1]
    pool = np.asarray(src.velocities)
    rng = np.random.default_rng(3)
    i = rng.integers(0, pool.size, 200_000)
    j = (i + rng.integers(1, pool.size, 200_000)) % pool.size
    ref = 0.75 * np.abs(pool[i] - pool[j]) * rng.standard_normal(200_000)
    assert st.ks_2samp(v, ref).pvalue > P_MIN


def test_from_collision_run_builds_the_right_pools():
    """from_collision_run on a hand-made run: pure gas f = (1+r)/2; impurity
    f = (1+r0)/(1+M/m) with separate pools; mixture per-partner f_ab, Eq. (1)."""
    from types import SimpleNamespace

    vel = np.arange(2 * 3 * 4, dtype=float).reshape(2, 3, 4)
    run = SimpleNamespace(velocities=vel, impurity_velocities=vel[..., :2] + 100,
                          species=np.array([0, 0, 1, 1]))
    from superstat.scenes import Impurity, Mixture, PureGas

    pure = from_collision_run(run, PureGas(r=0.5), tau=1.0, keep=[-1])
    assert pure.f_ab == 0.75 and np.asarray(pure.velocities).size == 8
    imp = from_collision_run(run, Impurity(r=0.5, r0=0.8, mass_ratio=2.0), tau=1.0)
    assert np.isclose(imp.f_ab, 1.8 / 3.0) and np.asarray(imp.velocities).min() >= 100
    mix_scene = Mixture(m1=2.0, m2=1.0, p=0.5, r11=0.9, r22=0.8, r12=0.7)
    mix = from_collision_run(run, mix_scene, tau=1.0, species=0)
    f = np.asarray(mix.partner_f).reshape(2, 3, 4)
    assert np.allclose(f[..., :2], 1.9 * 2 / 4) and np.allclose(f[..., 2:], 1.7 * 1 / 3)


def test_reference_laws_match_the_theory_module():
    """The scipy forms used above agree with superstat.theory:
    Eq. (12) as a Student-t, Eq. (20) with a = sqrt(2 beta0)."""
    from superstat.theory import marginals as marg
    v = np.linspace(-30, 30, 121)
    np.testing.assert_allclose(marg.beck_marginal_logpdf(v, 3.0, 3.0),
                               st.t(df=3, scale=1 / np.sqrt(3.0)).logpdf(v), rtol=1e-10)
    beta0 = 0.25  # a = 1/sqrt(2): the Gaussian-derived test above
    a = np.sqrt(2 * beta0)
    vv = v[v != 0]
    np.testing.assert_allclose(np.exp(marg.k0_marginal_logpdf(vv, beta0)),
                               a / np.pi * sp.k0(a * np.abs(vv)), rtol=1e-8)
    h = 1e-5  # the CDF used by the KS tests differentiates to the same density
    vb = vv[np.abs(vv) < 8]  # (beyond, the difference of CDF values near 1 cancels)
    dens = (k0_cdf(vb + h, a) - k0_cdf(vb - h, a)) / (2 * h)
    np.testing.assert_allclose(dens, a / np.pi * sp.k0(a * np.abs(vb)), rtol=1e-5)
