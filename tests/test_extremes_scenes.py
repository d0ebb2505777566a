"""Extremes of the scenes and of ``simulate``: each a right answer or a clear ValueError.

- An impurity has a scaling state only for ``|Q| < Q_c = sqrt((1 + r^2)/2)``
  (docs/theory.md §4.4): :func:`superstat.scenes.check_scaling_state` refuses
  the rest naming ``mass_ratio`` and its allowed range, which
  :func:`superstat.scenes.impurity_mass_range` gives in closed form (checked
  against the theory's own ``1 - Q^2 - 2P(1 - P) = 0``).
- Mixtures with ``m2/m1`` from 1e-3 to 1e3, ``p`` near 0 and 1 and each
  restitution 0 or 1: the species temperatures follow the exact moment
  equations ``E[T(t) | T(0)] = expm(A t) T(0)`` (docs/theory.md §3.2) in units of
  the Monte Carlo error, and an elastic mixture keeps its energy to round-off.
- float32 over long times (r = 1, r = 0) and the batch scheme at the smallest
  fraction and at f = 1/2: energy kept to the rounding bound, or the known
  cooling law.
"""

import math

import jax
import numpy as np
import pytest
from scipy import linalg, stats

from superstat import simulate
from superstat.scenes import (
    Impurity,
    Mixture,
    PureGas,
    check_scaling_state,
    impurity_mass_range,
)
from superstat.theory import impurity_PQ, mixture_rates

KEY = jax.random.key(7)
ALPHA = 1e-4


# ----------------------------------------------------------- impurity: |Q| < Q_c
def _q(r0, m):
    return (m - r0) / (m + 1.0)


RANGE_CASES = [(0.5, 0.5), (0.0, 0.0), (0.0, 1.0), (0.9, 1.0), (0.99, 0.2), (0.5, 0.79)]


@pytest.mark.parametrize("r, r0", RANGE_CASES)
def test_mass_range_ends_are_where_theta_diverges(r, r0):
    """At the ends of :func:`impurity_mass_range` ``|Q| = Q_c``, i.e. the denominator
    ``1 - Q^2 - 2P(1 - P)`` of the temperature ratio theta (docs/theory.md §4.4, with the
    theory's own P, Q) vanishes; inside it is positive. Deterministic, 1e-12."""
    lo, hi = impurity_mass_range(r, r0)
    qc = math.sqrt(0.5 * (1.0 + r * r))
    for m, inside in ((hi, False), (0.5 * (max(lo, 1e-3) + min(hi, 1e3)), True)):
        P, Q = (float(v) for v in impurity_PQ(r, r0, m))
        assert Q == pytest.approx(_q(r0, m), abs=1e-12)
        den = 1.0 - Q * Q - 2.0 * P * (1.0 - P)
        if inside:
            assert den > 0 and abs(Q) < qc
        else:
            assert abs(den) < 1e-12 and abs(Q) == pytest.approx(qc, abs=1e-12)
    if lo > 0:
        P, Q = (float(v) for v in impurity_PQ(r, r0, lo))
        assert Q == pytest.approx(-qc, abs=1e-12)
        assert abs(1.0 - Q * Q - 2.0 * P * (1.0 - P)) < 1e-12


SCALING_REFUSED = [
    Impurity(0.5, 0.5, 1e3),
    Impurity(0.5, 1.0, 1e-3),
    Impurity(0.5, 0.5, impurity_mass_range(0.5, 0.5)[1]),  # |Q| = Q_c exactly
    Impurity(0.0, 1.0, impurity_mass_range(0.0, 1.0)[0]),  # Q = -Q_c exactly
    Impurity(0.0, 0.0, 6.0),  # Q_c = 0.7071, Q = 0.857
    Impurity(0.5, 0.5, [3.0, 1e3]),  # one element of a sweep
]


@pytest.mark.parametrize("i", range(len(SCALING_REFUSED)))
def test_impurity_without_a_scaling_state_is_refused(i):
    with pytest.raises(ValueError, match=r"mass_ratio must be in \(.*\) at r = .*, r0 = "):
        check_scaling_state(SCALING_REFUSED[i])


@pytest.mark.parametrize("scene", [
    Impurity(0.5, 0.5, 3.0),
    Impurity(0.5, 0.5, impurity_mass_range(0.5, 0.5)[1] * (1 - 1e-9)),
    Impurity(0.5, 1.0, impurity_mass_range(0.5, 1.0)[0] * (1 + 1e-9)),
    Impurity(1.0, 0.5, 1e6),  # elastic fluid: Q_c = 1, no upper end
    Impurity(0.5, 0.5, 1e-6),
    PureGas(0.0),
    Mixture(1.0, 1e3, 0.01, 0.0, 1.0, 0.0),
])
def test_scenes_with_a_scaling_state_pass(scene):
    check_scaling_state(scene)


def test_scaling_state_message_names_the_range():
    """The bound in the message from the theory: the impurity has a scaling state while
    Q = 1 - (1 + r0)/(1 + M/m) < Q_c = sqrt((1 + r^2)/2) (theta diverges at Q_c), i.e.
    M/m < (1 + r0)/(1 - Q_c) - 1, printed to 6 significant digits."""
    r, r0 = 0.5, 0.5
    bound = (1 + r0) / (1 - math.sqrt((1 + r * r) / 2)) - 1
    with pytest.raises(ValueError) as info:
        check_scaling_state(Impurity(r, r0, 1e3))
    assert f"mass_ratio must be in (0, {bound:.6g}) at r = 0.5, r0 = 0.5" in str(info.value)


# ----------------------------------------------- mixtures at the extremes: right answers
def _energy(run):
    """``sum_a N_a T_a`` per member and time (raw units of T0)."""
    sp = np.asarray(run.species)
    n1 = int(np.sum(sp == 1))
    T = np.exp(np.asarray(run.log_temperature, np.float64))
    return n1 * T[..., 0] + (sp.size - n1) * T[..., 1]


N_MIX, E_MIX, TIMES_MIX = 1024, 24, [0.0, 0.5, 2.0]  # one compiled program for the mixtures
ELASTIC = [
    dict(m1=1.0, m2=1e-3, p=0.01), dict(m1=1.0, m2=1e-3, p=0.99),
    dict(m1=1.0, m2=1e3, p=0.01), dict(m1=1.0, m2=1e3, p=0.99),
]


@pytest.mark.parametrize("pars", ELASTIC)
@pytest.mark.parametrize("method, fraction", [
    ("exact", None),
    # each fraction is its own compiled program (about 10 s): the slow tier
    pytest.param("batch", 2.0 / N_MIX, marks=pytest.mark.slow),
    pytest.param("batch", 0.5, marks=pytest.mark.slow),
    pytest.param("batch", 1.0, marks=pytest.mark.slow),
])
def test_elastic_mixture_keeps_its_energy(pars, method, fraction):
    """r11 = r22 = r12 = 1 conserve sum m v^2 in every collision (seed Eq. (1)), at every
    mass ratio and fraction, in both schemes (the batch one at its smallest fraction
    2/N, at f = 1/2 and 1): the total energy at t = 2 equals the initial one to 1e-10
    relative (float64 round-off over the 2e3 collisions of the gas is below 1e-12)."""
    run = simulate(KEY, Mixture(**pars, r11=1.0, r22=1.0, r12=1.0), n_particles=N_MIX,
                   n_ensembles=E_MIX, times=TIMES_MIX, method=method, fraction=fraction,
                   observe=("temperature",))
    e = _energy(run)
    np.testing.assert_allclose(e[:, -1], e[:, 0], rtol=1e-10)


MOMENT_CASES = [
    # m2/m1, p, (r11, r22, r12): the extremes; in the default tier one of each kind
    (1e-3, 0.01, (0.0, 0.0, 0.0)),
    (1e3, 0.99, (1.0, 0.0, 1.0)),
    (1e3, 0.5, (0.0, 1.0, 0.0)),
    pytest.param(1e-3, 0.99, (1.0, 1.0, 0.0), marks=pytest.mark.slow),
    pytest.param(1e3, 0.01, (0.0, 1.0, 1.0), marks=pytest.mark.slow),
    pytest.param(1e-3, 0.5, (1.0, 0.0, 0.0), marks=pytest.mark.slow),
    pytest.param(4.0, 0.5, (0.0, 0.0, 1.0), marks=pytest.mark.slow),
]


@pytest.mark.parametrize("ratio, p, rs", MOMENT_CASES)
def test_extreme_mixture_temperatures_follow_the_moment_equations(ratio, p, rs):
    """Species temperatures of extreme mixtures (exact scheme, 24 members of N = 1024)
    at t = 0.5 and 2: per member, ``T_a(t) - [expm(A t) T(0)]_a`` has mean zero
    (docs/theory.md §3.2, A from :func:`superstat.theory.mixture_rates`). Student-t
    test over the members, two-sided, 1e-4 over the 4 checks of a case. The finite-N
    corrections (partner choice among N - 1 others, momentum) are O(1/N) relative
    and the rare species of p = 0.01 (10 particles) has a Monte Carlo error of
    tens of percent."""
    pars = dict(m1=1.0, m2=ratio, p=p, r11=rs[0], r22=rs[1], r12=rs[2])
    a11, a12, a21, a22 = (float(v) for v in mixture_rates(*pars.values()))
    A = np.array([[-a11, a12], [a21, -a22]])
    m = E_MIX
    run = simulate(KEY, Mixture(**pars), n_particles=N_MIX, n_ensembles=m,
                   times=TIMES_MIX, method="exact", observe=("temperature",))
    T = np.exp(np.asarray(run.log_temperature, np.float64))
    assert np.all(np.isfinite(T))
    bound = stats.t.isf(ALPHA / 4 / 2, m - 1)
    for it in (1, 2):
        pred = np.einsum("ij,ej->ei", linalg.expm(A * run.times[it]), T[:, 0])
        for s in range(2):
            d = T[:, it, s] - pred[:, s]
            z = d.mean() / (d.std(ddof=1) / math.sqrt(m))
            assert abs(z) < bound, (it, s, z, T[:, it, s].mean(), pred[:, s].mean())


# ------------------------------------------------------------ float32 over long times
@pytest.mark.parametrize("method", ["exact", pytest.param("batch", marks=pytest.mark.slow)])
def test_float32_elastic_gas_drifts_by_rounding_only(method):
    """r = 1 in float32 to t = 2000 (1e6 collisions at N = 1024, on the compiled loop:
    the float32 arithmetic is tested, not the backend): log T must stay 0
    up to the rounding of the velocities. A collision changes sum v^2 by the rounding
    of two velocities, at most about 2 eps32 (v_i^2 + v_j^2); with N/2 collisions per
    unit t and E(v_i^2 + v_j^2) = 2T, log T moves by at most about 2 eps32 per unit t:
    |log T(t)| < 2 eps32 t = 4.8e-4. The scaled velocities keep <c^2> = 1."""
    t = 2000.0
    run = simulate(KEY, PureGas(1.0), n_particles=1024, times=[0.0, t], method=method,
                   dtype="float32", observe=("velocities", "temperature"), backend="numba")
    lt = np.asarray(run.log_temperature, np.float64)
    eps = float(np.finfo(np.float32).eps)
    assert np.all(np.isfinite(lt)) and abs(lt[0, -1]) < 2 * eps * t, lt
    c = np.asarray(run.velocities[0, -1], np.float64)
    assert np.mean(c * c) == pytest.approx(1.0, abs=1e-4)


def test_float32_sticky_gas_cools_at_the_exact_rate():
    """r = 0 in float32 from t = 1000 to 1400 (on the compiled loop: the float32 tracking
    of log T is tested, not the backend): T falls by about exp(-700), far below
    float32's range (the log is tracked). With zero momentum (kept by the
    renormalisation) E[T(s + 1) / T(s) | T(s)] = exp(-(1 - r^2)/2 * N/(N - 1)) exactly
    (each collision loses (1 - r^2)(v_i - v_j)^2/2, and a random pair has
    E (v_i - v_j)^2 = 2 T N/(N - 1)), so the 400 ratios over unit steps are martingale
    increments with that mean: Student-t test at a two-sided 1e-4."""
    N = 1024
    times = np.arange(1000.0, 1401.0)
    run = simulate(KEY, PureGas(0.0), n_particles=N, times=times, method="exact",
                   dtype="float32", observe=("temperature",), backend="numba")
    lt = np.asarray(run.log_temperature, np.float64)[0]
    assert np.all(np.isfinite(lt)) and lt[-1] < -600
    x = np.exp(np.diff(lt))
    want = math.exp(-0.5 * N / (N - 1))
    z = (x.mean() - want) / (x.std(ddof=1) / math.sqrt(x.size))
    assert abs(z) < stats.t.isf(ALPHA / 2, x.size - 1), (x.mean(), want, z)
