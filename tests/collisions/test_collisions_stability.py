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


def _check_S_in_range(run):
    """Every S finite and > 0, beta = 1/S finite and > 0, the scale finite, and the
    invariant itself: each member's mean S (pure gas, unit masses) within a factor
    ``2^(S_SPAN + 1/2)`` of 1 (a rescaling rounds log2 of the mean to an integer)."""
    from superstat.collisions.state import S_SPAN

    S = np.asarray(run.S, np.float64)
    beta = np.asarray(run.beta, np.float64)
    assert np.all(np.isfinite(S)) and np.all(S > 0), (S.min(), S.max())
    assert np.all(np.isfinite(beta)) and np.all(beta > 0), (beta.min(), beta.max())
    assert np.all(np.isfinite(run.log_S_scale))
    assert np.all(np.abs(np.log2(S.mean(axis=-1))) <= S_SPAN + 0.5), S.mean(axis=-1)
    return S


@pytest.mark.parametrize("dtype", ["float32", "float64"])
@pytest.mark.parametrize("method", ["exact", "batch"])
def test_S_stays_in_range_at_N_64_to_t_1e6(method, dtype):
    """The mean-field S outgrows the sample temperature of a small gas without bound
    (docs/theory.md §2.7; unscaled, the median S at N = 64 passes 1e97 by t = 2e4 and
    overflows by t = 1e5): S keeps its own power-of-two scale, ``log_S_scale``,
    which has grown past 1e4 by t = 1e6 (S by more than e^10000 in units of v0^2).
    Compiled loops (the JAX variants: the next tests)."""
    pytest.importorskip("numba")
    run = simulate(jax.random.key(3), PureGas(r=0.5), n_particles=64, times=[2e4, 1e6],
                   method=method, backend="numba", dtype=dtype, observe=("S",))
    _check_S_in_range(run)
    assert np.all(run.log_S_scale[:, -1] > 1e4), run.log_S_scale


@pytest.mark.parametrize("dtype", ["float32", "float64"])
@pytest.mark.parametrize("method", ["exact", "batch"])
def test_S_stays_in_range_jax_small_gas(method, dtype):
    """The JAX steps at N = 8 to t = 2e4, where unscaled S would pass 1e308 (float64's
    range: the log scale grows by about 0.1 per unit t at N = 8) and 1e38 far sooner."""
    run = simulate(jax.random.key(4), PureGas(r=0.5), n_particles=8, times=[2e4],
                   method=method, backend="jax", dtype=dtype, observe=("S",))
    _check_S_in_range(run)
    assert np.all(run.log_S_scale[:, -1] > np.log(np.finfo(np.float64).max)), run.log_S_scale


@pytest.mark.slow  # minutes: 2e6 batch steps, 3e6 exact events on JAX's vectorised step
@pytest.mark.parametrize("dtype", ["float32", "float64"])
@pytest.mark.parametrize("method,t", [("batch", 1e6), ("exact", 1e5)])
def test_S_stays_in_range_jax_at_N_64(method, t, dtype):
    """The JAX steps at N = 64: batch (f = 0.5) to t = 1e6; exact to t = 1e5, where
    unscaled every S is inf (t = 1e6 takes 3e7 events one short run at a time)."""
    kw = {"fraction": 0.5} if method == "batch" else {}
    run = simulate(jax.random.key(3), PureGas(r=0.5), n_particles=64, times=[t],
                   method=method, backend="jax", dtype=dtype, observe=("S",), **kw)
    _check_S_in_range(run)
    assert np.all(run.log_S_scale[:, -1] > np.log(np.finfo(np.float64).max)), run.log_S_scale


def test_S_rescaling_is_exact():
    """S is rescaled by powers of two only, and the S map is linear, so a run whose S
    is kept in range is bit for bit the run without it: at N = 8, t = 1500 (S near
    e^150 in units of v0^2, representable in float64) the same seed with the rescaling
    off (``S_SPAN`` beyond any drift) has identical velocities, and its S equals
    ``ldexp(S, S_exp)`` of the rescaled run exactly, with ``S_exp > 0``."""
    from superstat.collisions import state

    def go():
        return simulate(jax.random.key(6), PureGas(r=0.5), n_particles=8, times=[500.0, 1500.0],
                        method="exact", backend="jax", dtype="float64",
                        observe=("velocities", "S"))

    kept = go()
    old = state.S_SPAN
    try:
        state.S_SPAN = 100000
        jax.clear_caches()
        free = go()
    finally:
        state.S_SPAN = old
        jax.clear_caches()
    k = np.rint(kept.log_S_scale / np.log(2.0)).astype(int)
    assert np.all(free.log_S_scale == 0) and k[0, -1] > 0, k
    np.testing.assert_array_equal(kept.velocities, free.velocities)
    np.testing.assert_array_equal(np.ldexp(kept.S, k[..., None]), free.S)
