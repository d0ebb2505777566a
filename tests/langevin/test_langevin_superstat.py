"""Stationary laws of the Langevin engine against superstatistics, Eq. (9)-(12), (19)-(20).

Goodness of fit: Kolmogorov-Smirnov tests on independent paths (one snapshot
per path), rejected below p = 1e-4 (the false-alarm rate of each such test).
The gamma*tau = 100 runs differ from the gamma*tau -> inf marginal by an
O(1/(gamma tau)) amount that these sample sizes do not resolve (measured KS
distances are listed in benchmarks/langevin.md).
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


def k0_cdf(x, a):
    """CDF of (a/pi) K0(a|x|), Eq. (20): 1/2 + sign(x) int_0^{a|x|} K0 / pi."""
    x = np.asarray(x)
    return 0.5 + np.sign(x) * sp.iti0k0(a * np.abs(x))[1] / np.pi


def test_chi_square_source_gives_student_t_marginal():
    """Beck's chi-square source, n = 3, beta0 = 3, gamma*tau = 100, from v = 0 at rest:
    at t = 5 tau the velocities follow Eq. (12) (Student-t, n = 3, scale 1/sqrt(beta0);
    here Eq. (2)). KS p > 1e-4 (false alarm 1e-4; measured p = 0.49)."""
    run = simulate_langevin(jax.random.key(11), BeckChiSquare(3.0, 3.0, tau=100.0), **CFG)
    assert run.skipped_renewals == 0
    p = st.kstest(run.v[:, -1], st.t(df=3, scale=1 / np.sqrt(3.0)).cdf).pvalue
    assert p > P_MIN, p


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
    KS p > 1e-4; and the Gaussian of the same variance is rejected (p < 1e-10)."""
    src = DerivedFromDensity("gaussian", v0=1.0, f_ab=1.0, tau=100.0)
    v = simulate_langevin(jax.random.key(13), src, **CFG).v[:, -1]
    a = 1 / np.sqrt(2.0)
    assert st.kstest(v, lambda x: k0_cdf(x, a)).pvalue > P_MIN
    assert st.kstest(v, st.norm(scale=1 / a).cdf).pvalue < 1e-10


def test_from_samples_gaussian_pool_gives_k0_law():
    """FromSamples with a pool of 10^5 Gaussian velocities (std 2), f_ab = 0.75,
    gamma = 1: K0 law with a = 1/(sqrt(2) 0.75 2). KS p > 1e-4."""
    pool = np.random.default_rng(0).normal(0, 2.0, 100_000)
    src = FromSamples(pool, f_ab=0.75, tau=100.0)
    v = simulate_langevin(jax.random.key(14), src, **CFG).v[:, -1]
    a = 1 / (np.sqrt(2.0) * 0.75 * 2.0)
    assert st.kstest(v, lambda x: k0_cdf(x, a)).pvalue > P_MIN


def _reference_marginal(rng, T_sampler, n=200_000):
    return np.sqrt(T_sampler(rng, n)) * rng.standard_normal(n)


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
    KS against sqrt(T) Z with T drawn by independent NumPy code (p > 1e-4)."""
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


@pytest.mark.slow
def test_example_gaussian_not_fixed_point_tiny(tmp_path):
    """The example runs with tiny settings and writes its JSON and plot."""
    import importlib.util
    import json
    import pathlib

    path = pathlib.Path(__file__).parents[2] / "examples" / "gaussian_not_fixed_point.py"
    spec = importlib.util.spec_from_file_location("gaussian_not_fixed_point", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = mod.main(["--n-paths", "500", "--steps-per-tau", "10", "--n-tau", "2",
                    "--json", str(tmp_path / "o.json"), "--plot", str(tmp_path / "p.png")])
    assert json.loads((tmp_path / "o.json").read_text())["n_paths"] == 500
    assert (tmp_path / "p.png").stat().st_size > 0
    assert out["ks_vs_gaussian"]["statistic"] > out["ks_vs_k0"]["statistic"]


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
