"""Species Beck test: validation, the mean-field species law, theory against simulation.

Statistical tests use fixed seeds; each compares a measured value with the
theory in units of its Monte Carlo standard error (the scatter over
independent ensembles) at a stated false-alarm rate: two-sided, Bonferroni
over the comparisons of the test, 1e-4 per test.
"""

import importlib.util
import math
from pathlib import Path

import jax
import numpy as np
import pytest
from scipy import stats

from superstat import theory as th
from superstat.collisions import simulate
from superstat.inference.species import exceedance_ratio_theory, species_arrays
from superstat.planning import estimands as es
from superstat.planning.predict import _median_abs_from_cf
from superstat.planning.species_cf import species_cf
from superstat.planning.species_plan import plan_species_run
from superstat.scenes import Impurity, Mixture, PureGas, scene_theory

ROOT = Path(__file__).resolve().parents[2]
ALPHA = 1e-4


def _z(m, n_ens=16):
    """Two-sided threshold for m comparisons at total false-alarm rate ALPHA, each in units
    of a standard error estimated from the scatter over ``n_ens`` independent ensembles:
    (mean - truth)/(sd/sqrt(n_ens)) is Student-t with n_ens - 1 degrees of freedom (the
    per-ensemble values are sums over thousands of particles, normal to a good
    approximation), so the quantile is t's, not the normal's (with 15 dof the normal
    quantile at 1e-4/5 would be a 3.4e-3 test)."""
    return float(stats.t.isf(ALPHA / (2 * m), n_ens - 1))


def _beck_main():
    spec = importlib.util.spec_from_file_location("beck_n3", ROOT / "examples" / "beck_n3.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize(
    "argv, flag",
    [
        (["--scene", "mixture", "--mass-ratio", "-1"], "--mass-ratio"),
        (["--scene", "mixture", "--p", "1.5"], "--p"),
        (["--scene", "mixture", "--r12", "1.2"], "--r12"),
        (["--scene", "impurity", "--r0", "-0.1"], "--r0"),
        (["--scene", "impurity", "--impurity-mass", "0"], "--impurity-mass"),
        (["--scene", "impurity", "--impurity-mass", "50"], "--impurity-mass"),
        (["--scene", "impurity", "--impurities", "0"], "--impurities"),
        (["--mass-ratio", "4"], "--mass-ratio"),
        (["--scene", "mixture", "--r0", "0.5"], "--r0"),
        (["--scene", "gas"], "--scene"),
    ],
)
def test_bad_flags_name_the_flag(argv, flag, capsys):
    """Out-of-range or misplaced scene flags stop argparse naming the flag (nothing compiled):
    at parsing, or for a scene the library refuses (no scaling state) before planning."""
    mod = _beck_main()
    with pytest.raises(SystemExit) as e:
        mod.main(argv)
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert flag in err


def test_bad_scene_fields_name_the_field():
    with pytest.raises(TypeError, match="two or more species"):
        plan_species_run(PureGas(0.5))
    with pytest.raises(TypeError, match="two or more species"):
        plan_species_run(0.5)
    with pytest.raises(ValueError, match="t"):
        species_cf(Mixture(1.0, 2.0, 0.5, 0.5, 0.5, 0.5), -1.0)
    with pytest.raises(ValueError, match="method"):
        species_cf(Mixture(1.0, 2.0, 0.5, 0.5, 0.5, 0.5), 10.0, method="euler")
    with pytest.raises(ValueError, match="p"):
        Mixture(1.0, 2.0, 1.5, 0.5, 0.5, 0.5)
    with pytest.raises(ValueError, match="n_particles"):
        plan_species_run(Mixture(1.0, 2.0, 0.5, 0.5, 0.5, 0.5), n_particles=1, t=10.0)


def _roundoff(steps):
    """Round-off bound of ``steps`` steps of a cf map: each step is a few tens of
    floating-point operations on values of order one, so its rounding error is below
    64 eps, and errors accumulate at most linearly over the steps."""
    return steps * 64 * np.finfo(np.float64).eps


@pytest.mark.slow  # 10-15 s of mean-field solves on two cores
def test_species_cf_reduces_to_the_pure_gas():
    """One species, an equal-mass mixture and an impurity with Q = P are the pure gas.

    Batch scheme: the species map at step h equals the pure gas's
    (superstat.planning.estimands, a separate implementation) to round-off, at
    h = 0.04 and 0.02. Continuous time: both laws come from the same implicit
    adaptive solver (superstat.planning.cf_ode), run on one species and on two
    identical ones, so their step sequences differ; each step's local error is
    held below RTOL |G| + ATOL with |G| <= 1, and for this dissipative system
    the global error stays within a few times that, bounded here by
    10 (RTOL + ATOL)."""
    from superstat.planning import cf_ode

    t = 30.0
    for sc in (Mixture(1.0, 1.0, 0.3, 0.5, 0.5, 0.5), Impurity(0.5, 0.5, 1.0)):
        for h in (0.04, 0.02):
            _, G0 = es.mean_field_cf(0.5, t, method="batch", fraction=h)
            _, G, var = species_cf(sc, t, method="batch", fraction=h)
            assert np.max(np.abs(G - G0[None, :])) <= _roundoff(round(t / h)), (sc, h)
            assert abs(var[1] - 1.0) <= _roundoff(round(t / h))
        _, G0 = es.mean_field_cf(0.5, t)
        _, G, var = species_cf(sc, t)
        assert np.max(np.abs(G - G0[None, :])) <= 10 * (cf_ode.RTOL + cf_ode.ATOL), sc
        assert abs(var[1] - 1.0) <= 1e-12  # variances in closed form (matrix exponential)


@pytest.mark.slow  # 10-15 s of mean-field solves on two cores
def test_species_cf_temperatures_and_theta_are_exact():
    """The variance recursion reproduces T1/T2 (§3.2) and theta (§4.4) of the theory modules."""
    sc = Mixture(1.0, 4.0, 0.5, 0.5, 0.5, 0.5)
    _, _, var = species_cf(sc, 60.0)
    R = float(th.mixture_temperature_ratio(1.0, 4.0, 0.5, 0.5, 0.5, 0.5))
    assert abs(var[0] * 1.0 / (var[1] * 4.0) - R) < 1e-6
    for M, r0 in ((3.0, 0.5), (0.2, 0.8)):
        P, Q = (float(x) for x in th.impurity_PQ(0.5, r0, M))
        _, _, var = species_cf(Impurity(0.5, r0, M), 60.0)
        assert abs(var[1] - float(th.impurity_theta(P, Q))) < 1e-6


def test_impurity_with_Q_minus_P_is_the_rescaled_fluid():
    """|Q| = P: the impurity's scaled law is the fluid's (docs/theory.md §10.1)."""
    sc = Impurity(0.5, 0.5, 0.2)  # Q = -0.25 = -P
    _, G, _ = species_cf(sc, 60.0)
    # the two species obey the same equation in the same solve: equal to round-off
    # (bounded as for 3000 map steps)
    assert np.max(np.abs(G[1] - G[0])) <= _roundoff(3000)
    assert scene_theory(sc)["impurity"].student_t_law
    assert not scene_theory(Impurity(0.5, 0.8, 0.2))["impurity"].student_t_law
    assert not scene_theory(Mixture(1.0, 4.0, 0.5, 0.5, 0.5, 0.5))["1"].student_t_law


def test_scene_theory_values():
    mix = scene_theory(Mixture(1.0, 4.0, 0.5, 0.5, 0.5, 0.5))
    s = float(th.mixture_tail_exponent(1.0, 4.0, 0.5, 0.5, 0.5, 0.5))
    assert mix["1"].n_theory == s == mix["2"].n_theory
    assert mix["2"].sigma_theory == pytest.approx(0.5 * (s + 1.0))
    imp = scene_theory(Impurity(0.5, 0.5, 3.0))["impurity"]
    assert imp.n_theory == 3.0 and imp.sigma_theory == 2.0
    assert imp.extra["tail_amplitude"] == pytest.approx(
        0.375**3 / (1 - 0.625**3 - 3 * 0.1875), rel=1e-12
    )


def _tail_fraction(c, x):
    """Per ensemble: the fraction of |c| above x times its own median |c|."""
    a = np.abs(c)
    med = np.median(a, axis=1, keepdims=True)
    return np.mean(a > x * med, axis=1)


def test_mixture_species_laws_match_the_mean_field_law():
    """Shape of each species' law at t = 40 (m2/m1 = 4, r = 0.5): P(|c| > x median) for x = 2, 4
    and log(T1/T2), against the mean-field species law, in units of the ensemble scatter
    (16 ensembles x 4000 particles; 5 comparisons, each a Student-t test with 15 dof at
    2e-5 two-sided, Bonferroni total 1e-4)."""
    sc = Mixture(1.0, 4.0, 0.5, 0.5, 0.5, 0.5)
    t = 40.0
    run = simulate(
        jax.random.PRNGKey(11),
        sc,
        n_particles=4000,
        times=[t],
        n_ensembles=16,
        method="exact",
        backend="numba",  # the law is tested, not the backend (the compiled loop is faster)
        observe=("velocities", "S"),
    )
    k, G, var = species_cf(sc, t)
    z = _z(5)
    arrs = species_arrays(run)
    for i, name in enumerate(("1", "2")):
        c, _ = arrs[name]
        med = _median_abs_from_cf(G[i])
        for x in (2.0, 4.0):
            pred = float(np.sum(es._tail_moments(k, G[i], x * med)[1]))
            f = _tail_fraction(c, x)
            se = f.std(ddof=1) / math.sqrt(f.size)
            assert abs(f.mean() - pred) < z * se, (name, x, f.mean(), pred, se)
    (c1, _), (c2, _) = arrs["1"], arrs["2"]
    per = np.log(np.mean(c1**2, axis=1) / (4.0 * np.mean(c2**2, axis=1)))
    R = float(th.mixture_temperature_ratio(1.0, 4.0, 0.5, 0.5, 0.5, 0.5))
    assert abs(per.mean() - math.log(R)) < z * per.std(ddof=1) / 4.0


@pytest.mark.parametrize("M, r0", [pytest.param(3.0, 0.5, marks=pytest.mark.slow), (0.2, 0.8)])
def test_impurity_theta_and_tail_match_theory(M, r0):
    """theta (§4.4) and the exceedance ratio above 4 fluid rms (mean-field law, §4.5) for
    Q = +0.625 and Q = -0.5, in units of the ensemble scatter (16 ensembles x 4000 fluid
    particles + 4000 impurities, t = 60; 2 comparisons, each a Student-t test with 15 dof
    at 5e-5 two-sided, Bonferroni total 1e-4)."""
    sc = Impurity(0.5, r0, M)
    t = 60.0
    run = simulate(
        jax.random.PRNGKey(21),
        sc,
        n_particles=4000,
        n_impurities=4000,
        times=[t],
        n_ensembles=16,
        method="exact",
        backend="numba",  # the law is tested, not the backend (the compiled loop is faster)
        observe=("velocities", "S"),
    )
    arrs = species_arrays(run)
    (cf, _), (ci, _) = arrs["fluid"], arrs["impurity"]
    z = _z(2)
    P, Q = (float(x) for x in th.impurity_PQ(0.5, r0, M))
    theta = np.mean(ci**2, axis=1) / np.mean(cf**2, axis=1)
    assert abs(theta.mean() - float(th.impurity_theta(P, Q))) < z * theta.std(ddof=1) / 4.0
    scale = np.sqrt(np.mean(cf**2, axis=1, keepdims=True))
    fi = np.mean(np.abs(ci / scale) > 4.0, axis=1)
    ff = np.mean(np.abs(cf / scale) > 4.0, axis=1)
    pred = exceedance_ratio_theory(sc, t)
    # delta method on the ratio of means, with the ensemble scatter
    ratio = fi.mean() / ff.mean()
    d = fi / ff.mean() - ratio * ff / ff.mean()
    se = d.std(ddof=1) / 4.0
    assert abs(ratio - pred) < z * se, (ratio, pred, se)


def test_empty_species_is_refused_before_compiling(capsys):
    """--p leaving a species with fewer than 2 particles at the run's N stops with the flag
    and its range (round(p N) >= 2 and N - round(p N) >= 2: p in [1.5/N, 1 - 1/N])."""
    mod = _beck_main()
    with pytest.raises(SystemExit) as e:
        mod.main(["--scene", "mixture", "--p", "0.0001", "--particles", "1000"])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "--p" in err and "[0.0015, 0.999]" in err, err
