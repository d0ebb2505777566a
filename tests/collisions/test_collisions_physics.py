"""Physics of the collision Monte Carlo against exact results (docs/theory.md).

Statistical tests use fixed seeds and compare in units of the Monte Carlo
standard error across independent ensemble members. With m members the error
estimate has m - 1 degrees of freedom, so the bound is the Student-t quantile
for a two-sided false-alarm rate of 1e-5 (the ``t_bound`` fixture of conftest.py).
"""

import math

import jax
import numpy as np
import pytest
from scipy import linalg, stats
from scipy.optimize import brentq

from superstat.collisions import init, make_config, simulate, step
from superstat.scenes import Impurity, Mixture, PureGas
from superstat.theory import mixture_cooling_rate, mixture_temperature_ratio

# closed forms of docs/theory.md (kept local to the tests)


def mixture_rates(matrix):
    """``(R, lam)``: fixed ratio ``T1/T2`` and common cooling rate of ``dT/dt = A T``
    (docs/theory.md §3.2), from the matrix ``A = [[-a11, a12], [a21, -a22]]``."""
    (m11, a12), (a21, m22) = matrix
    a11, a22 = -m11, -m22
    A, B, C = a21, a11 - a22, -a12
    R = (-B + math.sqrt(B * B - 4 * A * C)) / (2 * A)
    return R, a11 - a12 / R


def impurity_theta(r, r0, mass_ratio):
    """``theta = <w^2>/<v^2>`` (docs/theory.md §4.4); ``T_imp/T = M theta``."""
    P = (1 - r) / 2
    Q = 1 - (1 + r0) / (1 + mass_ratio)
    return (1 - Q) ** 2 / (1 - Q**2 - 2 * P * (1 - P))


def ecf_eq2(k):
    """Characteristic function of Eq. (2): ``(1 + |k|) exp(-|k|)``."""
    k = np.abs(k)
    return (1 + k) * np.exp(-k)


@pytest.mark.parametrize(
    "dtype, tol", [("float64", 1e-12), pytest.param("float32", 1e-5, marks=pytest.mark.slow)]
)
def test_raw_collision_step_conserves_momentum(dtype, tol):
    """Total momentum sum m c after 200 raw steps (no renormalisation): round-off only."""
    mix = Mixture(m1=1e3, m2=1.0, p=0.3, r11=0.1, r22=0.5, r12=0.0)
    for scene, method in ((PureGas(r=0.2), "batch"), (mix, "exact"), (mix, "batch")):
        cfg = make_config(scene, n_particles=300, method=method, fraction=0.5, dtype=dtype)
        st = init(jax.random.key(0), scene, cfg)
        m = np.where(np.arange(300) < 90, 1e3, 1.0) if isinstance(scene, Mixture) else 1.0
        p0 = np.sum(m * np.asarray(st.x[:, 0], np.float64))
        scale = np.sum(m * np.abs(np.asarray(st.x[:, 0], np.float64)))

        def body(i, s, scene=scene, cfg=cfg):
            return step(jax.random.key(i), s, scene, cfg)[0]

        run = jax.jit(lambda s, body=body: jax.lax.fori_loop(0, 200, body, s))
        st = run(st)
        p1 = np.sum(m * np.asarray(st.x[:, 0], np.float64))
        assert abs(p1 - p0) < tol * scale, (scene, method, p0, p1)


@pytest.mark.parametrize("method", ["exact", pytest.param("batch", marks=pytest.mark.slow)])
def test_pure_gas_cooling_rate(method, t_bound, z_score):
    """E[T(t)/T0] for the pure gas (r = 0.3) at t = 0.5, 1, 2.

    Exact finite-N result: a collision changes the energy by -(1 - r^2) d^2/2
    (d the relative velocity), and a uniform pair of a zero-momentum sample has
    E[d^2] = 2 N T/(N - 1), so E[T] = (1 - (1-r^2)/(N-1))^n after n collisions;
    per unit t (N/2 collisions) this is the rate (1 - r^2)/2 times N/(N-1)
    (the finite-N correction, 1/N = 0.2% here). The batch scheme (K disjoint
    uniform pairs per step) gives (1 - K (1-r^2)/(N-1))^steps.
    32 members of N = 512.
    """
    r, n, m = 0.3, 512, 32
    times = [0.5, 1.0, 2.0]
    run = simulate(
        jax.random.key(11),
        PureGas(r=r),
        n_particles=n,
        times=times,
        n_ensembles=m,
        method=method,
        fraction=0.25 if method == "batch" else None,
        observe=("temperature",),
    )
    cfg = run.config
    for it, t in enumerate(run.times):
        events = round(t * cfg.units_per_t)
        if method == "exact":
            expected = (1 - (1 - r * r) / (n - 1)) ** events
        else:
            expected = (1 - cfg.n_pairs * (1 - r * r) / (n - 1)) ** events
        z = z_score(np.exp(run.log_temperature[:, it]), expected)
        assert abs(z) < t_bound(m), (t, z)
    # and the rate (1 - r^2)/2 itself, from the exact scheme's mean, in units of
    # its standard error (delta method: se(lam) = se(mean T) / (mean T t))
    if method == "exact":
        temp = np.exp(run.log_temperature[:, -1])
        lam = -np.log(temp.mean()) / run.times[-1]
        se = temp.std(ddof=1) / np.sqrt(m) / (temp.mean() * run.times[-1])
        rate = (1 - r * r) / 2 * n / (n - 1)
        assert abs(lam - rate) < t_bound(m) * se, (lam, rate, se)


@pytest.mark.slow
def test_mixture_temperatures_follow_the_exact_moment_equations(t_bound, z_score, mixture_matrix):
    """Species temperatures T1, T2 of a mixture (exact scheme), docs/theory.md §3.2.

    The second moments obey dT/dt = A T exactly (infinite N), so
    E[T(t) | T(0)] = expm(A t) T(0); tested per member at t = 1, 3, 6 in units
    of the MC error over 16 members of N = 2048. The late-time ratio T1/T2
    and cooling rate approach the fixed point R, lambda of docs/theory.md §3.2:
    the test checks that (R, lambda) is the leading eigenpair of A (to round-off),
    and the measured rate between t = 3 and 6 against its exact conditional prediction.
    Finite-N partner-selection corrections are O(1/N) = 5e-4 relative.
    """
    pars = dict(m1=3.0, m2=1.0, p=0.4, r11=0.9, r22=0.6, r12=0.8)
    a = mixture_matrix(**pars)
    m = 16
    run = simulate(
        jax.random.key(12),
        Mixture(**pars),
        n_particles=2048,
        times=[0.0, 1.0, 3.0, 6.0],
        n_ensembles=m,
        method="exact",
        observe=("temperature",),
    )
    T = np.exp(run.log_temperature)  # (m, times, 2)
    for it in range(1, 4):
        pred = np.einsum("ij,ej->ei", linalg.expm(a * run.times[it]), T[:, 0])
        for s in range(2):
            z = z_score(T[:, it, s] - pred[:, s], 0.0)
            assert abs(z) < t_bound(m), (it, s, z)
    # the fixed point (R, lambda) is the leading eigenpair of A: deterministic, to round-off
    R, lam = mixture_rates(a)
    w, vec = np.linalg.eig(a)
    lead = np.argmax(w.real)
    assert -w[lead].real == pytest.approx(lam, rel=1e-12)
    assert vec[0, lead].real / vec[1, lead].real == pytest.approx(R, rel=1e-12)
    assert float(mixture_temperature_ratio(**pars)) == pytest.approx(R, rel=1e-12)
    assert float(mixture_cooling_rate(**pars)) == pytest.approx(lam, rel=1e-12)
    # the cooling rate between t = 3 and 6, per member, against its exact
    # conditional prediction -log(1' expm(3A) T(3) / 1' T(3)) / 3 (which holds the
    # transient towards lambda exactly, no slack). X = 1'T(6) / 1' expm(3A) T(3)
    # has mean 1; E[-log X] = var(X)/2 + O(var^{3/2}) (Jensen, delta method) is
    # added to the expectation. Bound: Student-t, two-sided false alarm 1e-5.
    s3 = T[:, 2].sum(-1)
    pred_s6 = np.einsum("ij,ej->e", linalg.expm(a * 3.0), T[:, 2])
    rate = -np.log(T[:, 3].sum(-1) / s3) / 3.0
    pred_rate = -np.log(pred_s6 / s3) / 3.0
    x = T[:, 3].sum(-1) / pred_s6
    jensen = x.var(ddof=1) / 2 / 3.0
    assert abs(z_score(rate - pred_rate, jensen)) < t_bound(m), (rate.mean(), pred_rate.mean(), lam)


def test_impurity_temperature_ratio(t_bound, z_score):
    """Impurity temperature (exact scheme), docs/theory.md §4.4.

    theta = <w^2>/<v^2> obeys the exact moment equation
    d theta/dt = -(1 - Q^2 - 2P(1-P)) theta + (1-Q)^2 (the fluid unaffected),
    whose fixed point is theta of docs/theory.md §4.4; from theta(0) = 1/M. Tested
    at t = 4 and 8 in units of the MC error (16 members, N = 1024 fluid,
    256 impurities each).
    """
    r, r0, M = 0.5, 0.8, 3.0
    m = 16
    run = simulate(
        jax.random.key(13),
        Impurity(r=r, r0=r0, mass_ratio=M),
        n_particles=1024,
        n_impurities=256,
        times=[0.0, 4.0, 8.0],
        n_ensembles=m,
        method="exact",
        observe=("temperature",),
    )
    P = (1 - r) / 2
    Q = 1 - (1 + r0) / (1 + M)
    gam = 1 - Q * Q - 2 * P * (1 - P)
    th_inf = impurity_theta(r, r0, M)
    lt = run.log_temperature
    for it in (1, 2):
        ratio = np.exp(lt[:, it, 1] - lt[:, it, 0]) / M  # theta measured
        th0 = np.exp(lt[:, 0, 1] - lt[:, 0, 0]) / M
        pred = th_inf + (th0 - th_inf) * np.exp(-gam * run.times[it])
        z = z_score(ratio - pred, 0.0)
        assert abs(z) < t_bound(m), (it, z)


def _median_abs_eq2():
    cdf = lambda x: 2 / np.pi * (np.arctan(x) + x / (1 + x * x))  # noqa: E731
    return brentq(lambda x: cdf(x) - 0.5, 0.01, 10)


def _scale_free(run, it):
    """ECF at k = 0.5, 1, 2 in units of the median |c|, and quantile-scaled beta moments."""
    q0 = _median_abs_eq2()
    c = run.velocities[:, it]
    q = np.median(np.abs(c), axis=-1, keepdims=True)
    ks = np.array([0.5, 1.0, 2.0])
    phi = np.cos(ks[None, :, None] * (c / q * q0)[:, None, :]).mean(-1)
    beta = run.beta[:, it] * (q / q0) ** 2
    return phi - ecf_eq2(ks), beta.mean(-1), (beta**2).mean(-1)


def test_pure_gas_approaches_eq2_and_chi_square_3(t_bound, z_score):
    """Exact scheme, r = 0.5, N = 4096, 16 members, at t = 40 (from a Gaussian).

    Scale-free statistics: the empirical characteristic function at k (in
    units of the median |c|, which Eq. (2) fixes at 0.4416) against
    (1 + |k|) e^-|k|, and beta = 1/S scaled by the same quantile, against
    chi-square(3): <beta> = 3, <beta^2> = 15. Each in units of its standard
    error over the 16 members, against the Student-t quantile at a two-sided
    false alarm of 1e-5 (tests/collisions/conftest.py). The raw <beta> (units of
    the sample temperature) is biased low at finite N (the sample misses part of
    the c^-4 tail), hence the quantile scale. At t = 10 the approach from the
    Gaussian is incomplete, and the ECF at k = 0.5 must be told apart from Eq. (2)
    at the same quantile (so the test can fail).
    """
    m = 16
    run = simulate(
        jax.random.key(14),
        PureGas(r=0.5),
        n_particles=4096,
        times=[10.0, 40.0],
        n_ensembles=m,
        method="exact",
        backend="numba",  # the law is tested, not the backend (the compiled loop is faster)
        observe=("velocities", "S"),
    )
    dphi, b1, b2 = _scale_free(run, 1)
    for j in range(3):
        assert abs(z_score(dphi[:, j], 0.0)) < t_bound(m), (j, dphi.mean(0))
    assert abs(z_score(b1, 3.0)) < t_bound(m), b1.mean()
    assert abs(z_score(b2, 15.0)) < t_bound(m), b2.mean()
    # at t = 10 the approach is measurably incomplete (the test can fail):
    dphi10, _, _ = _scale_free(run, 0)
    assert z_score(dphi10[:, 0], 0.0) > t_bound(m)


@pytest.mark.slow
def test_batch_f1_keeps_a_gaussian(t_bound, z_score):
    """f = 1: every particle collides once per step; a Gaussian stays Gaussian.

    The ECF at k = 1 in median units stays at the Gaussian's value
    exp(-(0.4416 k/0.6745)^2/2) rather than Eq. (2) (docs/theory.md §2.5): z-scores
    over the 8 members against the Student-t quantile at two-sided 1e-5, once for
    agreement with the Gaussian value and once for disagreement with Eq. (2).
    """
    m = 8
    run = simulate(
        jax.random.key(15),
        PureGas(r=0.5),
        n_particles=4096,
        times=[40.0],
        n_ensembles=m,
        method="batch",
        fraction=1.0,
        observe=("velocities", "S"),
    )
    q0 = _median_abs_eq2()
    c = run.velocities[:, 0]
    q = np.median(np.abs(c), axis=-1, keepdims=True)
    phi = np.cos(c / q * q0).mean(-1)
    gauss = np.exp(-((q0 / stats.norm.ppf(0.75)) ** 2) / 2)
    assert abs(z_score(phi, gauss)) < t_bound(m)
    # and it is told apart from Eq. (2) at the same quantile (power, not a fixed margin)
    assert abs(z_score(phi, ecf_eq2(1.0))) > t_bound(m)
