"""Stability at the extremes: r = 0 and 1, float32 and float64, 1e4 collisions
per particle, mass ratio 1e6, p in {0, 1}: finite results and the right limits."""

import jax
import numpy as np
import pytest

from superstat.collisions import simulate
from superstat.scenes import Mixture, PureGas


@pytest.mark.parametrize("dtype", ["float32", "float64"])
@pytest.mark.parametrize("r", [0.0, 1.0])
def test_long_runs_at_r_0_and_1(dtype, r, long_stops, z_max, cooling_martingale_z, renormalised,
                                same_law):
    """1e4 collisions per particle (batch, N = 256, f = 0.5).

    r = 0: T falls by exp(-5000) (underflows any float), yet the scaled state is
    finite, keeps unit temperature and zero momentum to round-off
    (``renormalised``, tests/conftest.py), does not collapse onto the centre-of-mass
    velocity (its law at t = 1e4 is its law at t = 1e3: two-sample KS at 1e-5,
    ``same_law``), and its cooling follows the exact finite-N law
    over the whole run (``cooling_martingale_z`` in conftest.py, |z| < 4.42: two-sided
    false alarm 1e-5 per case).
    r = 1: T conserved to round-off (a worst-case accumulation bound, below).
    """
    n = 256
    run = simulate(
        jax.random.key(21),
        PureGas(r=r),
        n_particles=n,
        times=long_stops,
        method="batch",
        fraction=0.5,
        backend="jax",
        dtype=dtype,
        observe=("velocities", "S", "temperature"),
    )
    c = run.velocities[0, -1].astype(np.float64)
    assert np.isfinite(c).all() and np.isfinite(run.S).all() and np.isfinite(run.log_v0).all()
    assert (run.S > 0).all()
    assert renormalised(c, dtype)
    early = int(np.searchsorted(run.times, 1e3))
    assert same_law(run.velocities[0, early], c)  # no collapse: law at t = 1e4 = law at 1e3
    lt = float(run.log_temperature[0, -1])
    if r == 1.0:
        # elastic: each step conserves sum c^2 exactly in real arithmetic; in floating
        # point each collision rounds two values (relative u each, so c^2 by 2u + u^2)
        # and each renormalisation measures T with relative error <= (N + 2) u (Higham
        # bound of a sum of N positive terms). Worst case, these add up over the run:
        # |log T| <= steps * 4u + blocks * (N + 2) u.
        cfg = run.config
        steps = round(float(run.times[-1]) * cfg.units_per_t)
        blocks = -(-steps // cfg.units_per_block)
        u = np.finfo(dtype).eps / 2
        assert abs(lt) <= (4 * steps + blocks * (n + 2)) * u, lt
    else:
        z = cooling_martingale_z(run, r)
        assert abs(z) < z_max, z
        assert np.exp(lt) == 0.0 or dtype == "float64" and np.exp(lt) < 1e-300


@pytest.mark.slow
@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_exact_long_run_r0(dtype, long_stops, z_max, cooling_martingale_z, renormalised,
                           same_law):
    """Exact scheme, 1e4 collisions per particle at r = 0 (N = 512): finite, no collapse.

    S is the mean-field (N -> inf) conditional variance; its sum decays at the
    rate (1 - r^2)/2 while a finite sample cools at (1 - r^2)/2 N/(N-1), so in
    units of the sample temperature S drifts like exp(t / (2 (N-1))) at r = 0:
    e^9.8 here (at N = 64 it would be e^79 and overflow float32).
    The cooling follows the exact finite-N law, E[T] x (1 - 1/(N-1)) per
    collision, over the whole run (``cooling_martingale_z`` in conftest.py, |z| < 4.42:
    two-sided false alarm 1e-5 per case).
    """
    n = 512
    run = simulate(
        jax.random.key(22),
        PureGas(r=0.0),
        n_particles=n,
        times=long_stops,
        method="exact",
        dtype=dtype,
        observe=("velocities", "S", "temperature"),
    )
    c = run.velocities[0, -1].astype(np.float64)
    assert np.isfinite(c).all() and np.isfinite(run.S).all()
    assert renormalised(c, dtype)
    early = int(np.searchsorted(run.times, 1e3))
    assert same_law(run.velocities[0, early], c)  # no collapse: law at t = 1e4 = law at 1e3
    z = cooling_martingale_z(run, 0.0)
    assert abs(z) < z_max, z


@pytest.mark.parametrize("dtype", [pytest.param("float32", marks=pytest.mark.slow), "float64"])
def test_mass_ratio_1e6(dtype, t_bound, z_score, mixture_matrix):
    """m1/m2 = 1e6: finite results, momentum zero, and the heavy species'
    temperature relative to the light one follows the moment equations
    (light particles cool on heavy ones with g ~ 1 + r; heavy ones barely move).

    Per member, T(2) - expm(2A) T(0) has mean zero (infinite-N moment equations;
    finite-N partner-selection corrections are O(1/N) = 1e-3 relative, below
    the Monte Carlo error of 16 members); tested per species in units of its
    standard error against the Student-t quantile for a two-sided false alarm
    of 1e-5 (15 degrees of freedom: 6.50).
    """
    from scipy import linalg

    pars = dict(m1=1e6, m2=1.0, p=0.5, r11=0.9, r22=0.9, r12=0.9)
    m = 16
    run = simulate(
        jax.random.key(23),
        Mixture(**pars),
        n_particles=1024,
        times=[0.0, 2.0],
        n_ensembles=m,
        method="exact",
        dtype=dtype,
        observe=("velocities", "temperature"),
    )
    assert np.isfinite(run.velocities).all() and np.isfinite(run.log_temperature).all()
    mass = np.where(run.species == 1, 1e6, 1.0)
    mom = (mass * run.velocities.astype(np.float64)).sum(-1)
    # zero momentum to round-off: the renormalisation's sum of N terms m c is off by at
    # most (N + 3) u sum|m c| (Higham bound), and sum|m c| <= sqrt(N sum m) because
    # mean(m c^2) = 1 (Cauchy-Schwarz)
    u = np.finfo(dtype).eps / 2
    assert np.abs(mom).max() <= (1024 + 3) * u * np.sqrt(1024 * mass.sum()), np.abs(mom).max()
    T = np.exp(run.log_temperature.astype(np.float64))  # (member, time, species)
    pred = np.einsum("ij,ej->ei", linalg.expm(mixture_matrix(**pars) * 2.0), T[:, 0])
    for s in range(2):
        z = z_score(T[:, 1, s] - pred[:, s], 0.0)
        assert abs(z) < t_bound(m), (s, z, T[:, 1, s].mean(), pred[:, s].mean())


@pytest.mark.parametrize("p, empty", [(0.0, 1), (1.0, 2)])
def test_mixture_p_at_0_and_1_is_refused(p, empty):
    """p = 0 (p = 1) leaves species 1 (2) without particles: an empty species has no
    temperature, so simulate refuses it before running and points to PureGas."""
    with pytest.raises(ValueError, match=rf"p = {p} .* leaves species {empty} empty.*PureGas"):
        simulate(
            jax.random.key(24),
            Mixture(m1=2.0, m2=1.0, p=p, r11=0.3, r22=0.6, r12=0.0),
            n_particles=256,
            times=[1.0],
            n_ensembles=16,
            method="exact",
            observe=("velocities", "temperature"),
        )
