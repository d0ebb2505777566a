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
from scipy import stats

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
def test_ten_thousand_collisions_per_particle(dtype, long_stops, z_max, cooling_martingale_z,
                                              renormalised, same_law):
    """10^4 collisions per particle at r = 0: no underflow, no collapse onto the centre of mass.

    The cooling follows the exact finite-N law over the whole run: the mean of
    the 200 per-interval factors T(t + 50)/T(t) over their exact conditional
    mean, in units of its standard error (martingale differences; see
    tests/collisions/conftest.py::cooling_martingale_z), |z| < 4.42
    (two-sided false alarm 1e-5 per dtype). The scaled state is renormalised to
    round-off (``renormalised``, tests/conftest.py) and its law at t = 10^4 equals
    its law at t = 10^3 (``same_law``, KS at 1e-5): no collapse onto the centre of mass.
    """
    run = simulate(jax.random.key(1), PureGas(r=0.0), n_particles=1024, times=long_stops,
                   method="batch", fraction=0.5, dtype=dtype,
                   observe=("velocities", "temperature"))
    c = run.velocities[0, -1]
    assert _finite(c, run.log_temperature)
    assert renormalised(c, dtype)
    # not collapsed: the state at 10^4 collisions per particle has the law it had at 10^3
    assert same_law(run.velocities[0, int(np.searchsorted(run.times, 1e3))], c)
    z = cooling_martingale_z(run, 0.0)
    assert abs(z) < z_max, z


def test_impurity_heavy_limit_barely_moves():
    """Impurities of mass 1e6 fluid masses: each collision moves an impurity by
    g (v_imp - v_fluid), g = (1 + r0)/(1 + M) = 1.5e-6 (seed Eq. (1)). Fluid-fluid
    collisions at r <= 1 and impurity collisions with g <= 1 are convex combinations,
    so no raw speed ever exceeds V = max |v(0)|, and exactly
    |v_imp(t) - v_imp(0)| <= (collisions of that impurity) * g * 2 V (raw units,
    v = c exp(log_v0)). A light-particle rule (g ~ 1) breaks this by a factor 1e5."""
    mass = 1e6
    run = simulate(jax.random.key(2), Impurity(r=0.5, r0=0.5, mass_ratio=mass),
                   n_particles=2048, n_impurities=64, times=[0.0, 10.0],
                   observe=("velocities", "temperature", "counts"))
    assert _finite(run.velocities, run.impurity_velocities, run.log_temperature)
    raw = run.impurity_velocities[0] * np.exp(run.log_v0[0])[:, None]
    v_max = max(np.abs(run.velocities[0, 0]).max(), np.abs(raw[0]).max())
    hits = run.collision_counts[0, 1, 2048:] - run.collision_counts[0, 0, 2048:]
    assert hits.min() > 0  # every impurity collided (Poisson(10): P(0) = 4.5e-5 each)
    g = 1.5 / (1 + mass)
    assert np.all(np.abs(raw[1] - raw[0]) <= hits * g * 2 * v_max * (1 + 1e-9)), (
        np.abs(raw[1] - raw[0]) / (hits * g * 2 * v_max))


def _impurity_mean_law(t_units, scene, cfg, t_imp0):
    """``E[T_imp(t) | state at t = 0]`` in units of T0, exact for the N-particle process.

    The fluid (zero momentum, unit mass) loses ``(1 - r^2)/2 d^2`` per pair with
    ``E d^2 = 2 T N/(N - 1)``, so ``E T_f`` decays at ``lam = (1 - r^2)/2 N/(N - 1)``
    per unit t. An impurity collision ``w' = Q w + (1 - Q) v`` with a uniform
    fluid partner (mean velocity 0, mean ``v^2 = T_f``) gives
    ``E M w'^2 = Q^2 M w^2 + M (1 - Q)^2 T_f``. Exact scheme: rate 1 per impurity,
    ``I(t) = e^{-a t} I(0) + M (1 - Q)^2 (e^{-lam t} - e^{-a t})/(a - lam)``,
    ``a = 1 - Q^2``. Batch scheme (``h = 2K/N`` per step, impurities after the
    fluid's step): ``F_{k+1} = (1 - h lam) F_k``,
    ``I_{k+1} = (1 - h a) I_k + h M (1 - Q)^2 F_{k+1}``.
    """
    mass = float(scene.mass_ratio)
    q = 1.0 - (1.0 + float(scene.r0)) / (1.0 + mass)
    n = cfg.n_particles
    lam = (1.0 - float(scene.r) ** 2) / 2.0 * n / (n - 1.0)
    a, drive = 1.0 - q * q, mass * (1.0 - q) ** 2
    if cfg.method == "exact":
        t = t_units / cfg.units_per_t
        return np.exp(-a * t) * t_imp0 + drive * (np.exp(-lam * t) - np.exp(-a * t)) / (a - lam)
    h = 2.0 * cfg.n_pairs / n
    f, i = 1.0, np.asarray(t_imp0, np.float64)
    for _ in range(int(t_units)):
        f *= 1.0 - h * lam
        i = (1.0 - h * a) * i + h * drive * f
    return i


@pytest.mark.parametrize("method,backend", [("exact", "jax"), ("exact", "numba"),
                                            ("batch", "jax"), ("batch", "numba")])
@pytest.mark.parametrize("mass", [3.0, 1e6])
def test_impurity_temperature_initial_law_and_cooling(mass, method, backend):
    """The impurity temperature at t = 0 and its exact mean cooling law.

    At t = 0 the fluid's N velocities are N(0, 1) and the n impurities' N(0, 1/M),
    drawn in the fluid's frame; temperatures are in units of the fluid's sample
    temperature ``T_raw = chi2(N - 1)/N``, so ``T_imp(0) = M mean(w^2)/T_raw`` is
    exactly ``N/(N - 1)`` times an F(n, N - 1) variable in every member
    (mean ``N/(N - 3)``, about 1 whatever M: shifting the impurities by the fluid's
    mean velocity ``u ~ N(0, 1/N)`` gives ``M u^2 ~ 500`` at M = 1e6). Each of the
    16 members is checked against the F quantiles at a two-sided 1e-4/32.
    At t = 2: ``d_e = T_imp(t) - E[T_imp(t) | t = 0]`` (:func:`_impurity_mean_law`, exact
    for the finite-N process) has mean 0; its mean over the 16 independent members
    in units of its sample standard error is within the Student-t(15) quantile
    at a two-sided 0.5e-4. Total false-alarm rate 1e-4.
    """
    if backend == "numba":
        pytest.importorskip("numba")
    n, n_imp, ens = 1024, 2048, 16
    scene = Impurity(r=0.5, r0=0.5, mass_ratio=mass)
    run = simulate(jax.random.key(5), scene, n_particles=n, n_impurities=n_imp,
                   n_ensembles=ens, times=[0.0, 2.0], observe=("temperature",),
                   method=method, backend=backend)
    assert run.backend == backend
    t_imp = np.exp(np.asarray(run.log_temperature[..., 1], np.float64))  # (ens, 2)
    f = t_imp[:, 0] * (n - 1.0) / n
    alpha = 1e-4 / 2 / ens
    lo, hi = stats.f.ppf(alpha / 2, n_imp, n - 1), stats.f.isf(alpha / 2, n_imp, n - 1)
    assert np.all((f > lo) & (f < hi)), (t_imp[:, 0], lo, hi)
    t_units = int(round(2.0 * run.config.units_per_t))
    d = t_imp[:, 1] - _impurity_mean_law(t_units, scene, run.config, t_imp[:, 0])
    z = d.mean() / (d.std(ddof=1) / math.sqrt(ens))
    assert abs(z) < stats.t.isf(0.25e-4, ens - 1), (d, z)


@pytest.mark.slow  # about 20 s: 1024 impurities to t = 60
def test_impurity_light_limit_temperature_ratio():
    """Impurities of mass 1e-6 fluid masses (Q = -r0 (1 - 1e-6)/(1 + 1e-6)): the
    stationary <c_imp^2> equals theta = (1 - Q)^2/(1 - Q^2 - 2P(1 - P)) = 6
    (docs/theory.md §4.4, Ben-Naim & Krapivsky). The impurity starts at variance
    1/M = 1e6; each collision multiplies that part by (1 - g)^2 = 1/4 while the
    fluid's cooling scales it up by e^{0.375 t}: by t = 60 its mean residue is
    1e6 e^{-0.375 t} = 2e-4, below the Monte Carlo error. Mean of c_imp^2 over
    1024 impurities against theta in standard errors, Student-t quantile at a
    two-sided false alarm of 1e-5 (finite-N corrections are O(1/N) = 1e-3 relative)."""
    from superstat.theory import impurity_PQ, impurity_theta

    mass, n_imp = 1e-6, 1024
    run = simulate(jax.random.key(2), Impurity(r=0.5, r0=0.5, mass_ratio=mass),
                   n_particles=1024, n_impurities=n_imp, times=[60.0],
                   observe=("velocities", "temperature"))
    assert _finite(run.velocities, run.impurity_velocities, run.log_temperature)
    w2 = np.asarray(run.impurity_velocities[0, -1], np.float64) ** 2
    theta = float(impurity_theta(*impurity_PQ(0.5, 0.5, mass)))
    assert theta == pytest.approx(6.0, rel=1e-5)
    z = (w2.mean() - theta) / (w2.std(ddof=1) / math.sqrt(n_imp))
    assert abs(z) < stats.t.isf(0.5e-5, n_imp - 1), (w2.mean(), theta, z)


@pytest.mark.parametrize("p", [0.0, 1e-6, 1.0])
def test_mixture_with_an_empty_species_is_refused(p):
    """p in {0, 1e-6, 1} with N = 1024 leaves a species empty: refused before running, naming p."""
    with pytest.raises(ValueError, match=r"p = .* leaves species [12] empty"):
        simulate(jax.random.key(3), Mixture(m1=1e6, m2=1.0, p=p, r11=0.9, r22=0.9, r12=0.9),
                 n_particles=1024, times=[5.0], observe=("velocities", "temperature"))


@pytest.mark.parametrize("p", [1 / 1024, 1023 / 1024])
def test_mixture_number_fraction_extremes(p):
    """One particle of a species (p = 1/N or 1 - 1/N) with mass ratio 1e6: all finite,
    and two exact laws of seed Eq. (1) at r <= 1.

    The raw kinetic energy E = sum m v^2 (v = c exp(log_v0)) never grows
    (to round-off, 1e-12 relative per stop). With one heavy particle (p = 1/N) it
    barely moves: a collision with a light partner changes it by
    g12 (v_h - v_l), g12 = (1 + r12) m2/(m1 + m2) = 1.9e-6, and |v_j| <= sqrt(E/m_j),
    so over each interval |dv_h| <= (its collisions) g12 (sqrt(E/m1) + sqrt(E/m2))
    (plus 64 eps |v_h| of round-off from the renormalisations between stops).
    """
    m1, n = 1e6, 1024
    run = simulate(jax.random.key(3), Mixture(m1=m1, m2=1.0, p=p, r11=0.9, r22=0.9, r12=0.9),
                   n_particles=n, times=np.linspace(0.0, 5.0, 11),
                   observe=("velocities", "temperature", "counts"))
    assert _finite(run.velocities, run.log_temperature)
    mass = np.where(run.species == 1, m1, 1.0)
    raw = np.asarray(run.velocities[0], np.float64) * np.exp(run.log_v0[0])[:, None]
    energy = (mass * raw**2).sum(-1)
    assert np.all(np.diff(energy) <= 1e-12 * energy[:-1]), energy
    if p < 0.5:
        (h,) = np.flatnonzero(run.species == 1)
        hits = np.diff(run.collision_counts[0, :, h])
        g12 = 1.9 / (m1 + 1.0)
        bound = hits * g12 * (np.sqrt(energy[:-1] / m1) + np.sqrt(energy[:-1]))
        assert hits.sum() > 0
        roundoff = 64 * np.finfo(np.float64).eps * np.abs(raw[1:, h])  # renormalisations
        assert np.all(np.abs(np.diff(raw[:, h])) <= bound * (1 + 1e-9) + roundoff), (
            np.diff(raw[:, h]), bound)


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
    """The Student-t marginal and chi-square density from n = 0.5 + 1e-6 to 1e8, at
    |v| up to 1e6 and beta from 1e-30 to 1e30, against their closed forms evaluated by
    mpmath at 50 digits: log C_n - (n+1)/2 log1p(beta0 v^2/n), and the Gamma(n/2, scale
    2 beta0/n) log density. Tolerance 64 eps max(1, |log p|): the round-off of the few
    terms of each closed form, none larger than the result's scale here. At n = 1e8 the
    marginal equals the Gaussian of variance 1/beta0 (to 1e-7 in log)."""
    import mpmath as mp

    v = jnp.array([0.0, 1.0, 1e3, 1e6])
    lp = np.asarray(beck_marginal_logpdf(v, n, 1.0))
    b = jnp.array([1e-30, 1.0, 1e30])
    lc = np.asarray(chi2_beta_logpdf(b, n, 1.0))
    with mp.workdps(50):
        m = mp.mpf(n)
        log_c = mp.loggamma((m + 1) / 2) - mp.loggamma(m / 2) - mp.log(mp.pi * m) / 2
        ref_t = [float(log_c - (m + 1) / 2 * mp.log1p(mp.mpf(x) ** 2 / m)) for x in v.tolist()]
        ref_c = [float(-mp.loggamma(m / 2) - (m / 2) * mp.log(2 / m)
                       + (m / 2 - 1) * mp.log(mp.mpf(x)) - mp.mpf(x) * m / 2) for x in b.tolist()]
    eps = np.finfo(np.float64).eps
    for got, ref in ((lp, np.array(ref_t)), (lc, np.array(ref_c))):
        assert np.all(np.abs(got - ref) <= 64 * eps * np.maximum(1.0, np.abs(ref))), (got, ref)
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
