"""Stability at the extremes: r = 0 and 1, float32 and float64, 1e4 collisions
per particle, mass ratio 1e6, p in {0, 1}: finite results and the right limits."""

import jax
import numpy as np
import pytest

from superstat.collisions import simulate
from superstat.scenes import Mixture, PureGas

T_LONG = 1e4


@pytest.mark.parametrize("dtype", ["float32", "float64"])
@pytest.mark.parametrize("r", [0.0, 1.0])
def test_long_runs_at_r_0_and_1(dtype, r):
    """1e4 collisions per particle (batch, N = 256, f = 0.5).

    r = 0: T falls by exp(-5000) (underflows any float), yet the scaled state is
    finite, keeps unit temperature and zero momentum, does not collapse onto
    the centre-of-mass velocity, and log T matches log E[T] = steps *
    log(1 - K/(N-1)) within 3%: measured -5831 (float64) and -5842 (float32,
    other initial draws) against -5780; E[log T] < log E[T] (Jensen) and the
    finite-N fluctuations of log T at N = 256 make up the ~1% difference.
    r = 1: T conserved (log T ~ 0).
    """
    n = 256
    run = simulate(
        jax.random.key(21),
        PureGas(r=r),
        n_particles=n,
        times=[T_LONG],
        fraction=0.5,
        dtype=dtype,
        observe=("velocities", "S", "temperature"),
    )
    c = run.velocities[0, -1].astype(np.float64)
    assert np.isfinite(c).all() and np.isfinite(run.S).all() and np.isfinite(run.log_v0).all()
    assert (run.S > 0).all()
    eps = 1e-4 if dtype == "float32" else 1e-12
    assert abs(c.mean()) < 10 * eps and abs((c**2).mean() - 1) < 10 * eps
    assert np.std(c) > 0.99 and len(np.unique(c)) > n // 2  # no collapse
    lt = float(run.log_temperature[0, -1])
    if r == 1.0:
        assert abs(lt) < (1e-2 if dtype == "float32" else 1e-8)
    else:
        k = run.config.n_pairs
        steps = round(T_LONG * run.config.units_per_t)
        expected = steps * np.log(1 - k / (n - 1))
        assert lt == pytest.approx(expected, rel=0.03)
        assert np.exp(lt) == 0.0 or dtype == "float64" and np.exp(lt) < 1e-300


@pytest.mark.slow
@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_exact_long_run_r0(dtype):
    """Exact scheme, 1e4 collisions per particle at r = 0 (N = 512): finite, no collapse.

    S is the mean-field (N -> inf) conditional variance; its sum decays at the
    rate (1 - r^2)/2 while a finite sample cools at (1 - r^2)/2 N/(N-1), so in
    units of the sample temperature S drifts like exp(t / (2 (N-1))) at r = 0:
    e^9.8 here (at N = 64 it would be e^79 and overflow float32).
    """
    n = 512
    run = simulate(
        jax.random.key(22),
        PureGas(r=0.0),
        n_particles=n,
        times=[T_LONG],
        method="exact",
        dtype=dtype,
        observe=("velocities", "S", "temperature"),
    )
    c = run.velocities[0, -1].astype(np.float64)
    assert np.isfinite(c).all() and np.isfinite(run.S).all()
    assert np.std(c) > 0.99 and len(np.unique(c)) > n // 2
    # mean rate (1 - r^2)/2 N/(N-1); finite-N fluctuations of log T are a few %
    assert float(run.log_temperature[0, -1]) / T_LONG == pytest.approx(-0.5 * n / (n - 1), rel=0.05)


@pytest.mark.parametrize("dtype", [pytest.param("float32", marks=pytest.mark.slow), "float64"])
def test_mass_ratio_1e6(dtype):
    """m1/m2 = 1e6: finite results, momentum zero, and the heavy species'
    temperature relative to the light one follows the moment equations
    (light particles cool on heavy ones with g ~ 1 + r; heavy ones barely move)."""
    from scipy import linalg
    from test_collisions_physics import _mixture_matrix

    pars = dict(m1=1e6, m2=1.0, p=0.5, r11=0.9, r22=0.9, r12=0.9)
    run = simulate(
        jax.random.key(23),
        Mixture(**pars),
        n_particles=1024,
        times=[0.0, 2.0],
        n_ensembles=4,
        method="exact",
        dtype=dtype,
        observe=("velocities", "temperature"),
    )
    assert np.isfinite(run.velocities).all() and np.isfinite(run.log_temperature).all()
    m = np.where(run.species == 1, 1e6, 1.0)
    mom = (m * run.velocities.astype(np.float64)).sum(-1)
    assert np.abs(mom).max() < (1e-2 if dtype == "float32" else 1e-9) * np.sqrt(1e6 * 1024)
    T = np.exp(run.log_temperature.astype(np.float64)).mean(0)
    pred = linalg.expm(_mixture_matrix(**pars) * 2.0) @ T[0]
    np.testing.assert_allclose(T[1], pred, rtol=0.1)


@pytest.mark.parametrize("p, present, r_present", [(0.0, 1, 0.6), (1.0, 0, 0.3)])
def test_mixture_p_at_0_and_1_is_a_pure_gas(p, present, r_present):
    """p = 0 (p = 1): all particles are species 2 (1); the gas cools like a pure
    gas with r22 (r11): E[T] = (1 - (1-r^2)/(N-1))^n exactly (exact scheme).
    The absent species' temperature is NaN (no particles)."""
    from test_collisions_physics import _bound, _z

    n, m = 256, 16
    run = simulate(
        jax.random.key(24),
        Mixture(m1=2.0, m2=1.0, p=p, r11=0.3, r22=0.6, r12=0.0),
        n_particles=n,
        times=[1.0],
        n_ensembles=m,
        method="exact",
        observe=("velocities", "temperature"),
    )
    assert np.isfinite(run.velocities).all()
    assert np.isnan(run.log_temperature[..., 1 - present]).all()
    expected = (1 - (1 - r_present**2) / (n - 1)) ** round(n / 2)
    z = _z(np.exp(run.log_temperature[:, 0, present]), expected)
    assert abs(z) < _bound(m)
