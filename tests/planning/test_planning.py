"""Tests of the speed-accuracy planner (superstat.planning).

Statistical bounds are |z| < 4.4 per compared number (two-sided false-alarm
rate 1e-5 each); all seeds fixed.
"""

import math

import jax
import numpy as np
import pytest

from superstat.planning import (
    EQ2_MEDIAN_ABS,
    Throughput,
    cf_deviation,
    eq2_abs_cdf,
    expected_accuracy,
    mean_field_deviation,
    noise_per_sample,
    propose_settings,
    sigma_bias,
)

Z = 4.4


def student3(rng, size):
    """Exact samples of Eq. (2): a Student-t with 3 degrees of freedom over sqrt(3)."""
    return rng.standard_t(3, size=size) / math.sqrt(3.0)


def test_eq2_median():
    assert abs(eq2_abs_cdf(EQ2_MEDIAN_ABS) - 0.5) < 1e-14
    # independent check: the median of |t_3| / sqrt(3) from scipy
    from scipy import stats

    assert abs(stats.t.ppf(0.75, 3) / math.sqrt(3) - EQ2_MEDIAN_ABS) < 1e-12


def test_cf_deviation_zero_on_exact_samples_and_detects_gaussian():
    """On exact Eq. (2) samples every d_k is within 4.4 se of 0; a Gaussian is far off."""
    rng = np.random.default_rng(11)
    d, se, _ = cf_deviation(student3(rng, 100_000))
    assert np.all(np.abs(d) < Z * se), (d, se)
    d, se, dist = cf_deviation(rng.normal(size=100_000))
    assert dist > 0.04 and np.max(np.abs(d) / se) > 20


def test_noise_model_matches_replicas():
    """The predicted standard error s_k/sqrt(n) equals the replica spread.

    300 replicas give the spread to about 4% (1 sd); the band [0.8, 1.2] is
    over 4.4 sd wide on either side.
    """
    rng = np.random.default_rng(5)
    n = 4000
    ds = np.array([cf_deviation(student3(rng, n))[0] for _ in range(300)])
    ratio = ds.std(axis=0, ddof=1) / (noise_per_sample() / math.sqrt(n))
    assert np.all((ratio > 0.8) & (ratio < 1.2)), ratio


def test_mean_field_deviation_decays_and_exact_beats_batch():
    d_early = mean_field_deviation(0.5, 5.0, method="exact")
    d_late = mean_field_deviation(0.5, 80.0, method="exact")
    assert np.max(np.abs(d_late)) < 0.2 * np.max(np.abs(d_early))
    # at late time the batch scheme keeps its own stationary bias, growing with f
    b1 = np.max(np.abs(mean_field_deviation(0.5, 80.0, method="batch", fraction=0.05)))
    b2 = np.max(np.abs(mean_field_deviation(0.5, 80.0, method="batch", fraction=0.2)))
    assert np.max(np.abs(d_late)) < b1 < b2


def test_sigma_bias():
    assert sigma_bias(0.5, method="exact") == 0.0
    assert 0 < sigma_bias(0.5, fraction=0.02) < sigma_bias(0.5, fraction=0.1)
    # s = 4 at f = 1/2 exactly (theory): 2 sigma = 5
    assert abs(sigma_bias(0.3, fraction=0.5) - 0.5) < 1e-9


def test_prediction_matches_simulation_exact_scheme():
    """Measured d_k of the exact scheme at t = 4 equals the mean-field prediction.

    N = 4096, 8 ensembles (32768 particles): the noise is ~0.0025 per k, the
    predicted deviation at t = 4 up to ~0.02, so the check has power; the
    O(1/N) finite-N bias is below 0.1 se here (not modelled).
    """
    from superstat.collisions import simulate
    from superstat.scenes import PureGas

    t = 4.0
    run = simulate(jax.random.key(3), PureGas(r=0.5), n_particles=4096, n_ensembles=8, times=[t],
                   method="exact", observe=("velocities",))
    d, se, _ = cf_deviation(run.velocities[:, -1, :])
    pred = mean_field_deviation(0.5, float(run.times[-1]), method="exact")
    assert np.max(np.abs(pred)) > 5 * se.max()  # the check has power
    assert np.all(np.abs(d - pred) < Z * se), (d, pred, se)


def test_prediction_matches_simulation_batch_scheme():
    """The batch scheme at f = 0.5 keeps its own law; the prediction tracks it."""
    from superstat.collisions import simulate
    from superstat.scenes import PureGas

    run = simulate(jax.random.key(4), PureGas(r=0.5), n_particles=4096, n_ensembles=8, times=[20.0],
                   method="batch", fraction=0.5, observe=("velocities",))
    d, se, _ = cf_deviation(run.velocities[:, -1, :])
    pred = mean_field_deviation(0.5, float(run.times[-1]), method="batch", fraction=0.5)
    assert np.max(np.abs(pred)) > 5 * se.max()
    assert np.all(np.abs(d - pred) < Z * se), (d, pred, se)


def _fake_throughput(method, fraction, n, e):
    # a deterministic cost model: batch cheaper per collision at large f
    per = 1e-7 if method == "exact" else 2e-8 / min(1.0, 10 * fraction) ** 0.5
    return Throughput(per, 0.5)


def test_propose_cheapest_meets_target():
    grid = dict(n_particles=(2**10, 2**12, 2**14), n_ensembles=(1, 4, 16), t=(10.0, 40.0, 160.0))
    p = propose_settings(0.5, cf_target=5e-3, grid=grid, throughput=_fake_throughput)
    assert p.expected.cf_distance <= 5e-3
    # brute force over the same grid with the same models
    best = math.inf
    for method, f in (("batch", 0.5), ("batch", 0.2), ("batch", 0.1), ("batch", 0.05),
                      ("batch", 0.02), ("exact", 0.0)):
        for t in grid["t"]:
            for n in grid["n_particles"]:
                for e in grid["n_ensembles"]:
                    acc = expected_accuracy(0.5, n_particles=n, n_ensembles=e, t=t,
                                            method=method, fraction=f, z=3.0)
                    if acc.cf_distance <= 5e-3:
                        thr = _fake_throughput(method, f, n, e)
                        best = min(best,
                                   thr.seconds_per_collision * n * e * t / 2 + thr.fixed_seconds)
    assert p.seconds == pytest.approx(best)


def test_propose_sigma_target_and_errors():
    p = propose_settings(0.5, sigma_bias_target=0.02, cf_target=0.05, throughput=_fake_throughput)
    assert abs(p.expected.sigma_bias) <= 0.02
    with pytest.raises(ValueError, match="no setting on the grid"):
        propose_settings(0.5, cf_target=1e-7, throughput=_fake_throughput)
    with pytest.raises(ValueError, match="cf_target must be in"):
        propose_settings(0.5, cf_target=-1.0)
    with pytest.raises(ValueError, match="give cf_target"):
        propose_settings(0.5)
    with pytest.raises(ValueError, match="r must be in"):
        expected_accuracy(1.5, n_particles=100, t=1.0)


def test_run_reports_expected_accuracy():
    from superstat.collisions import simulate
    from superstat.planning import run_expected_accuracy
    from superstat.scenes import Mixture, PureGas

    run = simulate(jax.random.key(0), PureGas(r=0.3), n_particles=512, n_ensembles=2, times=[2.0],
                   method="batch", fraction=0.1, observe=("velocities",))
    acc = run_expected_accuracy(run)
    ref = expected_accuracy(0.3, n_particles=512, n_ensembles=2, t=float(run.times[-1]),
                            method="batch", fraction=0.1)
    np.testing.assert_allclose(acc.bias, ref.bias)
    assert acc.cf_distance == ref.cf_distance
    mix = simulate(jax.random.key(0), Mixture(m1=2.0, m2=1.0, p=0.5, r11=0.9, r22=0.9, r12=0.9),
                   n_particles=64, times=[0.5], observe=("velocities",))
    with pytest.raises(ValueError, match="needs a PureGas run"):
        run_expected_accuracy(mix)


@pytest.mark.slow
@pytest.mark.parametrize("r,target", [(0.5, dict(cf_target=6e-3)), (0.0, dict(cf_target=6e-3)),
                                      (0.9, dict(cf_target=1e-2, sigma_bias_target=0.02))])
def test_proposal_meets_its_target_when_run(r, target):
    """On three scenes the proposed settings, run, meet the target.

    The planner's margin is asked for at z = 3.9 standard errors per k, so a
    correct model fails a k with probability below 1e-4; the seed is fixed.
    (The tail exponent is checked against simulations in
    tests/planning/test_planning_estimands.py and benchmarks/calibration.py.)
    """
    from superstat.collisions import simulate
    from superstat.scenes import PureGas

    p = propose_settings(r, z=3.9, **target)
    kw = p.settings.simulate_kwargs()
    run = simulate(jax.random.key(6), PureGas(r=r), observe=("velocities",), **kw)
    _, _, dist = cf_deviation(run.velocities[:, -1, :])
    assert dist <= target["cf_target"]


def _best_wall(n_particles, t, backend, repeats=3):
    """Best of ``repeats`` wall times of a compiled pure-gas run (r = 0.5, exact scheme)."""
    import time

    from superstat.collisions import simulate
    from superstat.scenes import PureGas

    kw = dict(n_particles=n_particles, method="exact", observe=("velocities",), times=[t])
    if backend != "jax":
        kw["backend"] = backend
    simulate(jax.random.key(99), PureGas(r=0.5), **kw)  # compiled before timing
    walls = []
    for i in range(repeats):
        t0 = time.perf_counter()
        simulate(jax.random.key(100 + i), PureGas(r=0.5), **kw)
        walls.append(time.perf_counter() - t0)
    return min(walls)


def test_cost_fit_recovers_a_known_cost(monkeypatch):
    """measure_throughput's fit on a clock it cannot fool: simulate is replaced by a stand-in
    that advances a fake clock by fixed + per * (collisions) (plus the compile time on its
    first call), so the fitted Throughput must be exactly (per, fixed, compile); and where
    the short probe comes out slower than the long one (noise), the whole long probe is
    charged to its collisions."""
    import superstat.collisions as coll
    from superstat.planning import cost

    clock = [0.0]

    def run(per, fixed, compile_s, slow_short=False):
        calls = []

        def fake_simulate(key, scene, *, times, n_particles, n_ensembles, **kw):
            c = n_ensembles * n_particles * times[-1] / 2.0
            dt = fixed + per * c
            if not calls:
                dt += compile_s
            if slow_short and times[-1] == 100.0:
                dt += 10.0
            calls.append(times[-1])
            clock[0] += dt

        monkeypatch.setattr(coll, "simulate", fake_simulate)
        monkeypatch.setattr(cost, "time", type("T", (), {"perf_counter": lambda: clock[0]}))
        out = cost._measure.__wrapped__(0.5, 1000, 2, "exact", 0.02, "float64", 400.0, "jax")
        assert calls == [400.0, 100.0, 100.0, 400.0, 400.0]
        return out

    out = run(2e-7, 0.03, 1.5)
    assert out.seconds_per_collision == pytest.approx(2e-7, rel=1e-9)
    assert out.fixed_seconds == pytest.approx(0.03, rel=1e-9)
    assert out.compile_seconds == pytest.approx(1.5, rel=1e-9)
    out = run(2e-7, 0.03, 1.5, slow_short=True)
    assert out.seconds_per_collision == pytest.approx((0.03 + 2e-7 * 4e5) / 4e5, rel=1e-9)
    assert out.fixed_seconds == 0.0


def test_cost_model_measures_the_chosen_backend():
    """measure_throughput runs the backend it is given ("auto" resolved to numba, a
    dependency, for the exact scheme), and a proposal for the exact scheme carries its
    backend into simulate's arguments. The JAX probe does 5e4 collisions (about 0.3 s
    at its 1.5e5-1e6/s): the fitted cost per collision is positive (where timing noise
    hides the slope, the long probe's wall time over its collisions) and below 1e-4 s, and
    for each backend the fitted cost predicts the wall time of a run of another length,
    timed here, within a factor of 10 (wall-time noise on shared cores; a cost in the
    wrong unit, per particle or per ensemble instead of per collision, is off by far more).
    The fit itself is checked exactly in test_cost_fit_recovers_a_known_cost."""
    from superstat.collisions.schemes import choose_backend
    from superstat.planning import measure_throughput
    from superstat.planning.cost import predicted_seconds
    from superstat.planning.propose import Settings

    thr = measure_throughput(0.5, n_particles=256, method="exact", backend="jax", t_probe=400.0)
    assert 0.0 < thr.seconds_per_collision < 1e-4
    # the fitted cost predicts a run it did not see, timed here (best of 3, compiled):
    # within a factor of 10, the band of wall-time noise on 2 shared cores
    assert 0.1 < _best_wall(256, 200.0, "jax") / predicted_seconds(
        thr, n_particles=256, n_ensembles=1, t=200.0) < 10.0
    s = Settings("exact", 0.0, 256, 2, 10.0, "numba")
    assert s.simulate_kwargs()["backend"] == "numba"
    assert Settings("batch", 0.02, 256, 2, 10.0).simulate_kwargs()["backend"] == "jax"
    assert choose_backend("auto", "exact") == "numba"
    numba = measure_throughput(0.5, n_particles=256, method="exact", backend="numba",
                               t_probe=2.0)
    assert numba.seconds_per_collision > 0.0 and numba.fixed_seconds >= 0.0
    assert 0.1 < _best_wall(256, 1.0, "numba") / predicted_seconds(
        numba, n_particles=256, n_ensembles=1, t=1.0) < 10.0
    # "auto" is resolved before the cache: it is served the numba measurement itself
    auto = measure_throughput(0.5, n_particles=256, method="exact", backend="auto", t_probe=2.0)
    assert auto is numba
    with pytest.raises(ValueError, match="backend"):
        measure_throughput(0.5, n_particles=256, method="exact", backend="cuda")


def test_cost_model_bounds_the_cost_when_noise_hides_the_slope(monkeypatch):
    """Timings whose long run is the faster (noise) give the long run's wall time over
    its collisions, not a cost of zero. Exact: the wall times are injected, so the
    result is ``0.4 s / (E N t / 2)``."""
    from superstat.planning import cost

    walls = iter([1.0, 0.5, 0.5, 0.4, 0.4])  # first, two short probes, two long probes
    clock = {"t": 0.0, "start": True}

    def fake_counter():
        if clock["start"]:
            clock["start"] = False
            return clock["t"]
        clock["t"] += next(walls)
        clock["start"] = True
        return clock["t"]

    monkeypatch.setattr(cost.time, "perf_counter", fake_counter)
    thr = cost._measure.__wrapped__(0.5, 64, 1, "batch", 0.25, "float32", 8.0, "jax")
    assert thr.seconds_per_collision == pytest.approx(0.4 / (64 * 8.0 / 2.0), rel=1e-12)
    assert thr.fixed_seconds == 0.0
