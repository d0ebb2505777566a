"""Every engine at its extreme settings, in one place.

Each case is run and checked to be finite and, where a limit is known, equal
to it. Engine-specific stability tests with more detail live beside each
engine (tests/collisions/test_collisions_stability.py, tests/langevin/test_langevin_ou.py,
tests/theory/test_theory_*.py); this file sweeps the corners listed together:
r in {0, 1e-12, 1 - 1e-12, 1}, mass ratio up to 1e6, p in {0, 1e-6, 1},
n from 0.5 + 1e-6 to 1e8, 10^4 collisions per particle, gamma dt from 1e-8 to
1e3, float32 and float64, N = 2 and N = 2^22.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from superstat.collisions import simulate
from superstat.langevin import ExactOU, FixedBeta, simulate_langevin
from superstat.scenes import Impurity, Mixture, PureGas
from superstat.theory import beck_marginal_logpdf, chi2_beta_logpdf, sigma_from_n


def _finite(*arrays):
    return all(np.all(np.isfinite(np.asarray(a))) for a in arrays)


@pytest.mark.parametrize("dtype", ["float32", "float64"])
@pytest.mark.parametrize("r", [0.0, 1e-12, 1 - 1e-12, 1.0])
def test_pure_gas_restitution_corners(r, dtype):
    """Finite, unit-variance scaled state; T(t) equals its exact finite-N mean.

    The batch step multiplies E[T] by exactly 1 - K (1 - r^2)/(N - 1) (K pairs,
    momentum conserved), so E[T] is known for any N. The mean over 8 ensembles
    of T / E[T] is compared with 1 in units of its standard error (|z| < 4.4,
    false-alarm rate 1e-5); for r = 1 (elastic) T is constant to round-off.
    """
    n, t, ens = 4096, 20.0, 8
    run = simulate(jax.random.key(0), PureGas(r=r), n_particles=n, n_ensembles=ens, times=[t],
                   method="batch", dtype=dtype, observe=("velocities", "S", "temperature"))
    c = run.velocities[:, -1]
    assert _finite(c, run.S, run.log_temperature)
    np.testing.assert_allclose(np.mean(np.asarray(c, np.float64) ** 2, axis=-1), 1.0,
                               rtol=1e-4 if dtype == "float32" else 1e-10)
    k = run.config.n_pairs
    steps = round(float(run.times[-1]) * n / (2 * k))
    log_mean = steps * math.log1p(-k * (1 - r * r) / (n - 1))
    ratio = np.exp(np.asarray(run.log_temperature[:, -1], np.float64) - log_mean)
    if r == 1.0:
        np.testing.assert_allclose(ratio, 1.0, rtol=1e-4 if dtype == "float32" else 1e-9)
    else:
        se = ratio.std(ddof=1) / math.sqrt(ens)
        assert (abs(ratio.mean() - 1)
                < 4.4 * se + (1e-4 if dtype == "float32" else 1e-9)), (ratio, se)


@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_ten_thousand_collisions_per_particle(dtype, long_stops, z_max, cooling_martingale_z):
    """10^4 collisions per particle at r = 0: no underflow, no collapse onto the centre of mass.

    The cooling follows the exact finite-N law over the whole run: the mean of
    the 1000 per-interval factors T(t + 10)/T(t) over their exact conditional
    mean, in units of its standard error (martingale differences; see
    tests/collisions/conftest.py::cooling_martingale_z), |z| < 4.42
    (two-sided false alarm 1e-5 per dtype).
    """
    run = simulate(jax.random.key(1), PureGas(r=0.0), n_particles=1024, times=long_stops,
                   method="batch", fraction=0.5, dtype=dtype,
                   observe=("velocities", "temperature"))
    c = run.velocities[0, -1]
    assert _finite(c, run.log_temperature)
    assert np.std(c) > 0.9  # not collapsed
    assert abs(np.mean(c)) < 1e-3
    z = cooling_martingale_z(run, 0.0)
    assert abs(z) < z_max, z


@pytest.mark.parametrize("mass_ratio", [1e-6, 1e6])
def test_impurity_mass_ratio_extremes(mass_ratio):
    """Impurities of mass 1e-6 or 1e6 fluid masses: finite velocities and temperatures."""
    run = simulate(jax.random.key(2), Impurity(r=0.5, r0=0.5, mass_ratio=mass_ratio),
                   n_particles=2048, n_impurities=64, times=[10.0],
                   observe=("velocities", "temperature"))
    assert _finite(run.velocities, run.impurity_velocities, run.log_temperature)


@pytest.mark.parametrize("p", [0.0, 1e-6, 1.0])
def test_mixture_with_an_empty_species_is_refused(p):
    """p in {0, 1e-6, 1} with N = 1024 leaves a species empty: refused before running, naming p."""
    with pytest.raises(ValueError, match=r"p = .* leaves species [12] empty"):
        simulate(jax.random.key(3), Mixture(m1=1e6, m2=1.0, p=p, r11=0.9, r22=0.9, r12=0.9),
                 n_particles=1024, times=[5.0], observe=("velocities", "temperature"))


@pytest.mark.parametrize("p", [1 / 1024, 1023 / 1024])
def test_mixture_number_fraction_extremes(p):
    """One particle of a species (p = 1/N or 1 - 1/N) with mass ratio 1e6: all finite."""
    run = simulate(jax.random.key(3), Mixture(m1=1e6, m2=1.0, p=p, r11=0.9, r22=0.9, r12=0.9),
                   n_particles=1024, times=[5.0], observe=("velocities", "temperature"))
    assert _finite(run.velocities, run.log_temperature)


@pytest.mark.parametrize("method", ["batch", "exact"])
def test_two_particles(method):
    """N = 2: the pair collides with itself only; with momentum zero the velocities are +-1."""
    run = simulate(jax.random.key(4), PureGas(r=0.5), n_particles=2, times=[3.0], method=method,
                   fraction=1.0 if method == "batch" else None,
                   observe=("velocities", "temperature"))
    c = run.velocities[0, -1]
    np.testing.assert_allclose(np.sort(c), [-1.0, 1.0], atol=1e-12)
    assert _finite(run.log_temperature)


@pytest.mark.slow
def test_four_million_particles_float32():
    """N = 2^22 in float32: finite, unit variance, mean zero."""
    run = simulate(jax.random.key(5), PureGas(r=0.5), n_particles=2**22, times=[1.0],
                   method="batch", dtype="float32", observe=("velocities",))
    c = run.velocities[0, -1]
    assert _finite(c)
    assert abs(np.mean(c.astype(np.float64) ** 2) - 1) < 1e-4
    assert abs(np.mean(c.astype(np.float64))) < 1e-3


@pytest.mark.parametrize("n", [0.5 + 1e-6, 1.0, 3.0, 1e4, 1e8])
def test_beck_marginal_and_chi2_across_n(n):
    """The Student-t marginal and chi-square density stay finite from n = 0.5 + 1e-6 to 1e8;
    at n = 1e8 the marginal equals the Gaussian of variance 1/beta0 (to 1e-7 in log)."""
    v = jnp.array([0.0, 1.0, 1e3, 1e6])
    lp = beck_marginal_logpdf(v, n, 1.0)
    assert _finite(lp)
    assert _finite(chi2_beta_logpdf(jnp.array([1e-30, 1.0, 1e30]), n, 1.0))
    assert float(sigma_from_n(n)) == pytest.approx((n + 1) / 2)
    if n == 1e8:
        gauss = -0.5 * math.log(2 * math.pi) - 0.5 * np.array([0.0, 1.0])
        np.testing.assert_allclose(np.asarray(lp[:2]), gauss, atol=1e-7)


@pytest.mark.parametrize("dtype", ["float32", "float64"])
@pytest.mark.parametrize("gdt", [1e-8, 1e-3, 1.0, 1e3])
def test_langevin_gamma_dt_extremes(gdt, dtype):
    """Exact OU step from v = 0 for one step: variance T (1 - e^{-2 gamma dt}), finite for any
    gamma dt."""
    run = simulate_langevin(jax.random.key(6), FixedBeta(1.0), gamma=1.0, dt=gdt, n_steps=1,
                            n_paths=20000, integrator=ExactOU(), v0=0.0, dtype=dtype)
    v = np.asarray(run.v, dtype=np.float64)[:, -1]
    assert _finite(v)
    var = -math.expm1(-2 * gdt)
    # sample variance of 20000 normals: relative sd sqrt(2/20000) = 1%; 4.4 sd bound
    assert abs(np.var(v) / var - 1) < 4.4 * math.sqrt(2 / 20000)
