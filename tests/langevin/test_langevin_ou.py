"""Integrators of the Langevin engine: exact OU step, Euler-Maruyama, extremes, input checks.

Statistical tests use fixed seeds; a bound |z| < Z_MAX = 4.42 on a z-score is a
1e-5 two-sided false-alarm rate per comparison.
"""

import jax
import numpy as np
import pytest
from scipy import stats

from superstat.langevin import (
    BeckChiSquare,
    DerivedFromDensity,
    EulerMaruyama,
    ExactOU,
    FixedBeta,
    FromSamples,
    LogNormal,
    MultiplicativeNoise,
    SelfConsistent,
    _driver,
    simulate_langevin,
)

Z_MAX = stats.norm.isf(0.5e-5)  # two-sided 1e-5: 4.42
N = 20000


@pytest.mark.parametrize("dt", [0.01, 0.5, 5.0])
def test_exact_ou_stationary_variance_any_dt(dt):
    """Fixed beta = 2 (T = 0.5), start v0 = 3 far from equilibrium, run to gamma t = 10:
    mean 0 and variance 1/beta = 0.5 within 4.4 standard errors (false alarm 1e-5 each)."""
    beta, gamma = 2.0, 1.0
    n_steps = int(round(10.0 / dt))
    run = simulate_langevin(jax.random.key(1), FixedBeta(beta), gamma=gamma, dt=dt,
                            n_steps=n_steps, n_paths=N, save_every=n_steps, v0=3.0)
    v = run.v[:, -1]
    T = 1 / beta
    assert abs(v.mean() / np.sqrt(T / N)) < Z_MAX
    assert abs((v.var() - T) / (T * np.sqrt(2 / N))) < Z_MAX


def test_exact_ou_autocorrelation():
    """Stationary start, gamma = 1.5, dt = 0.1: <v(0)v(t)>/T = exp(-gamma t) at lags
    0.5, 1, 2 (|z| < 4.4 each, standard error sqrt((1 + rho^2)/N); 3e-5 in all)."""
    gamma, dt = 1.5, 0.1
    run = simulate_langevin(jax.random.key(2), FixedBeta(1.0), gamma=gamma, dt=dt,
                            n_steps=25, n_paths=N, save_every=1)
    v = run.v
    for lag_steps in (5, 10, 20):
        rho = np.exp(-gamma * lag_steps * dt)
        c = np.mean(v[:, 0] * v[:, lag_steps])  # T = 1
        z = (c - rho) / np.sqrt((1 + rho**2) / N)
        assert abs(z) < Z_MAX, (lag_steps, c, rho)


def test_euler_maruyama_bias_is_the_exact_discrete_value():
    """Bias of EM's <v^2> (T = 1, gamma = 1, stationary start v(0) ~ N(0, 1),
    n = 200 steps) at dt = 0.2, 0.1, 0.05, 0.025, against its exact value.

    EM is the linear recursion v <- (1 - dt) v + sqrt(2 dt) Z, so from variance 1
    its variance after n steps is V + (1 - V)(1 - dt)^(2n) with
    V = 2/(2 - dt) (weak order 1: the bias is dt/2 + O(dt^2)). The exact step
    driven by the same normals is a control variate (its <v^2> is exactly 1):
    d = v_EM^2 - v_exact^2 over N independent paths has mean
    (V - 1)(1 - (1 - dt)^(2n)). Its mean is compared with that in units of its
    standard error: two-sided 2.5e-5 per dt, 1e-4 in all. An integrator off by
    a factor (1 + dt) in the drift, or with the noise at the right end, fails.
    """
    dts = np.array([0.2, 0.1, 0.05, 0.025])
    n_steps = 200
    z_max = stats.norm.isf(2.5e-5 / 2)
    for dt in dts:
        kw = dict(gamma=1.0, dt=float(dt), n_steps=n_steps, n_paths=N, save_every=n_steps)
        em = simulate_langevin(jax.random.key(3), FixedBeta(1.0), integrator=EulerMaruyama(), **kw)
        ex = simulate_langevin(jax.random.key(3), FixedBeta(1.0), integrator=ExactOU(), **kw)
        d = em.v[:, -1] ** 2 - ex.v[:, -1] ** 2  # E[v_exact^2] = 1 exactly
        v_inf = 2.0 / (2.0 - dt)
        expected = (v_inf - 1.0) * (1.0 - (1.0 - dt) ** (2 * n_steps))
        z = (d.mean() - expected) / (d.std(ddof=1) / np.sqrt(N))
        assert abs(z) < z_max, (dt, d.mean(), expected, z)


@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_tiny_gamma_dt_one_step(dtype):
    """gamma dt = 1e-8, v0 = 0, T = 1: one exact step has variance
    -expm1(-2e-8) = 2e-8 (1 - exp(-2e-8) would be 0 in float32). z-test, 1e-5."""
    run = simulate_langevin(jax.random.key(4), FixedBeta(1.0), gamma=1.0, dt=1e-8,
                            n_steps=1, n_paths=N, v0=0.0, dtype=dtype)
    v = run.v[:, 0].astype(np.float64)
    assert run.v.dtype == np.dtype(dtype)
    var = 2e-8
    assert abs((np.mean(v**2) - var) / (var * np.sqrt(2 / N))) < Z_MAX


@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_huge_gamma_dt_and_tiny_beta(dtype):
    """gamma dt = 1e3 from v0 = 5: one step forgets v0, v ~ N(0, T); with beta =
    1e-30 (T = 1e30) the values stay finite in float32. z-test on the variance, 1e-5."""
    for beta in (1.0, 1e-30):
        run = simulate_langevin(jax.random.key(5), FixedBeta(beta), gamma=2.0, dt=500.0,
                                n_steps=2, n_paths=N, v0=5.0, dtype=dtype)
        v = run.v[:, -1].astype(np.float64) * np.sqrt(beta)
        assert np.isfinite(v).all()
        assert abs((np.mean(v**2) - 1) / np.sqrt(2 / N)) < Z_MAX


@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_zero_relative_velocity_infinite_beta(dtype):
    """v_rel = 0 always (identical samples): T = 0, beta = inf; no NaN, and the
    velocity decays deterministically, v(t) = v0 exp(-gamma t)."""
    src = FromSamples(np.ones(4), tau=0.5)
    run = simulate_langevin(jax.random.key(6), src, gamma=1.0, dt=0.1, n_steps=20,
                            n_paths=64, v0=2.0, dtype=dtype, save_every=10)
    assert np.all(run.temperature == 0) and np.all(np.isinf(run.beta))
    rtol = 1e-5 if dtype == "float32" else 1e-12
    np.testing.assert_allclose(run.v, 2.0 * np.exp(-run.times)[None, :].repeat(64, 0), rtol=rtol)


def test_progress_and_chunking_do_not_change_results():
    """Each step's key is fold_in(key, step), so chunks for the progress bar
    give bit-identical results."""
    kw = dict(gamma=1.0, dt=0.5, n_steps=60, n_paths=100, save_every=3)
    a = simulate_langevin(jax.random.key(7), FixedBeta(2.0), **kw)
    b = simulate_langevin(jax.random.key(7), FixedBeta(2.0), progress=True, **kw)
    np.testing.assert_array_equal(a.v, b.v)


def test_physical_values_do_not_recompile():
    """gamma, dt and tau are traced: new values reuse the compiled chunk."""
    kw = dict(n_steps=10, n_paths=50, save_every=10, renewal_capacity=None)
    simulate_langevin(jax.random.key(8), LogNormal(0.0, 1.0, 2.0), gamma=1.0, dt=0.1, **kw)
    size = _driver.scan_saves._cache_size()
    simulate_langevin(jax.random.key(9), LogNormal(1.0, 0.5, 7.0), gamma=3.0, dt=0.2, **kw)
    assert _driver.scan_saves._cache_size() == size


def test_renewal_rate_and_capacity():
    """Renewals happen at rate 1/tau: over t = 200 with tau = 2, each path
    renews about 100 times (Poisson; z-test on the total, 1e-5), and the
    automatic capacity skips none."""
    run = simulate_langevin(jax.random.key(10), LogNormal(0.0, 1.0, 2.0), gamma=1.0,
                            dt=0.1, n_steps=2000, n_paths=500, save_every=1)
    assert run.skipped_renewals == 0 and run.renewal_capacity is not None
    changes = np.sum(run.temperature[:, 1:] != run.temperature[:, :-1])
    expected = 500 * (2000 - 1) * -np.expm1(-0.1 / 2.0)
    assert abs((changes - expected) / np.sqrt(expected)) < Z_MAX


BAD = [
    (lambda: BeckChiSquare(n=0.0), "n"),
    (lambda: BeckChiSquare(n=-1.0), "n"),
    (lambda: BeckChiSquare(tau=0.0), "tau"),
    (lambda: BeckChiSquare(tau=-2.0), "tau"),
    (lambda: BeckChiSquare(beta0=float("nan")), "beta0"),
    (lambda: FixedBeta(beta=float("inf")), "beta"),
    (lambda: DerivedFromDensity("student_t", sigma=0.5), "sigma"),
    (lambda: DerivedFromDensity("cauchy"), "density"),
    (lambda: FromSamples(np.array([1.0, np.nan])), "velocities"),
    (lambda: SelfConsistent(tau=-1.0), "tau"),
    (lambda: MultiplicativeNoise(gamma=0.0), "gamma"),
    (lambda: MultiplicativeNoise(b=-0.1), "b"),
    (lambda: _sim(gamma=0.0), "gamma"),
    (lambda: _sim(gamma=-1.0), "gamma"),
    (lambda: _sim(gamma=float("nan")), "gamma"),
    (lambda: _sim(dt=0.0), "dt"),
    (lambda: _sim(dt=float("inf")), "dt"),
    (lambda: _sim(n_steps=0), "n_steps"),
    (lambda: _sim(n_paths=0), "n_paths"),
    (lambda: _sim(save_every=3), "save_every"),
    (lambda: _sim(v0=np.array([0.0, np.inf, 1.0, 1.0])), "v0"),
    (lambda: _sim(integrator=EulerMaruyama(), dt=2.5), "gamma\\*dt"),
    (lambda: _sim(gamma_tau=0.0), "gamma_tau"),
    (lambda: _sim(source=DerivedFromDensity("gaussian", gamma=2.0)), "gamma"),
    (lambda: _sim(source=SelfConsistent()), "v0"),
]


def _sim(source=None, **kw):
    args = dict(gamma=1.0, dt=0.1, n_steps=10, n_paths=4)
    args.update(kw)
    return simulate_langevin(jax.random.key(0), source or BeckChiSquare(), **args)


@pytest.mark.parametrize("make, name", BAD)
def test_bad_input_raises_value_error_before_compiling(make, name):
    """Each bad value raises a ValueError naming the parameter, and nothing is compiled."""
    before = _driver.scan_saves._cache_size()
    with pytest.raises(ValueError, match=name):
        make()
    assert _driver.scan_saves._cache_size() == before
