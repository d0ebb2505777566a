"""simulate(): input validation, shapes, reproducibility, checkpoints, sharding."""

import functools
import os
import subprocess
import sys
import textwrap

import jax
import numpy as np
import pytest

from superstat.collisions import simulate as _simulate
from superstat.collisions.driver import advance
from superstat.scenes import Impurity, Mixture, PureGas

# what this file tests is the JAX route (its compilation, sharding and checkpoints), on the
# batch scheme unless a test names one (simulate's own defaults: test_simulate_defaults)
simulate = functools.partial(_simulate, backend="jax", method="batch")

KEY = jax.random.key(0)
GAS = PureGas(r=0.5)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(n_particles=1), "n_particles"),
        (dict(fraction=0.0), "fraction"),
        (dict(fraction=1.5), "fraction"),
        (dict(fraction=float("nan")), "fraction"),
        (dict(n_particles=100, fraction=0.01), "fraction"),
        (dict(times=[1.0, 0.5]), "times"),
        (dict(times=[-1.0, 0.5]), "times"),
        (dict(times=[0.0, float("inf")]), "times"),
        (dict(method="euler"), "method"),
        (dict(dtype="int32"), "dtype"),
        (dict(observe=("entropy",)), "observe"),
        (dict(n_ensembles=0), "n_ensembles"),
        (dict(n_impurities=3), "n_impurities"),
    ],
)
def test_bad_input_raises_before_compilation(kwargs, name):
    args = dict(n_particles=64, times=[0.0, 1.0])
    args.update(kwargs)
    before = advance._cache_size()
    with pytest.raises(ValueError, match=name):
        simulate(KEY, GAS, **args)
    assert advance._cache_size() == before


def test_impurity_scene_needs_impurities():
    with pytest.raises(ValueError, match="n_impurities"):
        simulate(KEY, Impurity(r=0.5, r0=0.5, mass_ratio=2.0), n_particles=64, times=[1.0])


@pytest.mark.parametrize("method", ["batch", pytest.param("exact", marks=pytest.mark.slow)])
def test_shapes_and_observables(method):
    k = np.array([0.5, 1.0, 2.0])
    edges = np.linspace(-3, 3, 13)
    run = simulate(
        KEY,
        GAS,
        n_particles=128,
        times=[0.0, 1.0, 3.0],
        n_ensembles=3,
        method=method,
        observe=("velocities", "S", "temperature", "counts", "ecf", "histogram"),
        ecf_k=k,
        hist_edges=edges,
    )
    assert run.velocities.shape == run.S.shape == (3, 3, 128)
    assert run.log_v0.shape == run.log_temperature.shape == (3, 3)
    assert run.collision_counts.shape == (3, 3, 128)
    assert run.ecf.shape == (3, 3, 3) and run.histogram.shape == (3, 3, 12)
    np.testing.assert_allclose(run.beta, 1 / run.S)
    # on-the-fly observables equal those computed from the snapshots
    c = run.velocities
    np.testing.assert_allclose(run.ecf, np.cos(k[:, None] * c[..., None, :]).mean(-1), rtol=1e-12)
    hist = np.stack([[np.histogram(c[e, t], edges)[0] for t in range(3)] for e in range(3)])
    np.testing.assert_array_equal(run.histogram, hist)
    # counts: every collision adds one to each of two particles; t counts collisions per particle
    np.testing.assert_allclose(
        run.collision_counts.sum(-1) / 128, np.broadcast_to(run.times, (3, 3)), rtol=1e-12
    )
    # renormalised: zero momentum, unit temperature
    np.testing.assert_allclose(c.mean(-1), 0, atol=1e-13)
    np.testing.assert_allclose((c**2).mean(-1), 1, rtol=1e-12)


@pytest.mark.slow
def test_mixture_and_impurity_outputs():
    """Shapes, the species layout, and the temperatures' definitions, exactly (to
    round-off, 1e-12 relative): for a mixture mean(m c^2) = 1 over all particles
    and T_a = mean over species a of m c^2 times exp(2 log_v0) (units of T0); for
    an impurity scene T_fluid = exp(2 log_v0) and T_imp = M mean(c_imp^2) exp(2 log_v0)."""
    mix = Mixture(m1=4.0, m2=1.0, p=0.25, r11=0.9, r22=0.9, r12=0.9)
    run = simulate(KEY, mix, n_particles=100, times=[0.0, 2.0], n_ensembles=2)
    assert run.species.tolist() == [1] * 25 + [2] * 75
    assert run.log_temperature.shape == (2, 2, 2)
    m = np.where(run.species == 1, 4.0, 1.0)
    mc2 = m * run.velocities**2
    np.testing.assert_allclose(mc2.mean(-1), 1.0, rtol=1e-12)
    scale = np.exp(2 * run.log_v0)
    np.testing.assert_allclose(np.exp(run.log_temperature[..., 0]),
                               mc2[..., :25].mean(-1) * scale, rtol=1e-12)
    np.testing.assert_allclose(np.exp(run.log_temperature[..., 1]),
                               mc2[..., 25:].mean(-1) * scale, rtol=1e-12)
    imp = Impurity(r=0.5, r0=0.9, mass_ratio=3.0)
    run = simulate(KEY, imp, n_particles=100, n_impurities=5, times=[0.0, 2.0], method="exact")
    assert run.impurity_velocities.shape == run.impurity_S.shape == (1, 2, 5)
    assert run.velocities.shape == (1, 2, 100)
    scale = np.exp(2 * run.log_v0)
    np.testing.assert_allclose(np.exp(run.log_temperature[..., 0]), scale, rtol=1e-12)
    np.testing.assert_allclose(np.exp(run.log_temperature[..., 1]),
                               3.0 * (run.impurity_velocities**2).mean(-1) * scale, rtol=1e-12)


@pytest.mark.parametrize("method", ["batch", pytest.param("exact", marks=pytest.mark.slow)])
def test_member_result_does_not_depend_on_the_others(method):
    """Member e gives the same result alone or among others.

    The promise of the simulate docstring, exactly: the same pairs collide
    (identical collision counts) and every float agrees within
    64 eps max(|x|, 1). Not always to the last bit, because XLA may contract
    multiply-adds differently for a different batch shape.
    """
    keys = jax.random.split(jax.random.key(5), 6)
    kw = dict(n_particles=200, times=[0.5, 4.0], method=method,
              observe=("velocities", "S", "temperature", "counts"))
    many = simulate(keys, GAS, n_ensembles=6, **kw)
    alone = simulate(keys[4:5], GAS, n_ensembles=1, **kw)
    np.testing.assert_array_equal(many.collision_counts[4], alone.collision_counts[0])
    eps = np.finfo(np.float64).eps
    for name in ("velocities", "S", "log_v0", "log_temperature"):
        a, b = getattr(many, name)[4], getattr(alone, name)[0]
        assert np.all(np.abs(a - b) <= 64 * eps * np.maximum(np.abs(b), 1.0)), name
    again = simulate(jax.random.key(5), GAS, n_ensembles=6, **kw)
    np.testing.assert_array_equal(many.velocities, again.velocities)


@pytest.mark.parametrize("method", ["batch", pytest.param("exact", marks=pytest.mark.slow)])
def test_resumed_run_is_bit_identical(tmp_path, method):
    path = os.fspath(tmp_path / "run.npz")
    kw = dict(
        n_particles=256, times=[1.0, 5.0, 9.0], n_ensembles=2, method=method, checkpoint_every=2.0
    )
    full = simulate(KEY, GAS, **kw)
    # an interrupted run: stop after t = 5 (its checkpoint holds t = 4 and the t = 1 snapshot)
    simulate(KEY, GAS, **{**kw, "times": [1.0, 5.0]}, checkpoint=path)
    with pytest.raises(ValueError, match="different run"):
        simulate(KEY, GAS, **kw, checkpoint=path, resume=True)
    # the same settings, interrupted at its second checkpoint, then resumed
    part = simulate(KEY, GAS, **kw, checkpoint=path)
    np.testing.assert_array_equal(part.velocities, full.velocities)
    resumed = simulate(KEY, GAS, **kw, checkpoint=path, resume=True)
    np.testing.assert_array_equal(resumed.velocities, full.velocities)
    np.testing.assert_array_equal(resumed.log_v0, full.log_v0)


def test_resume_from_a_middle_checkpoint(tmp_path, monkeypatch):
    """Kill a run after its first checkpoint; resuming gives the same result."""
    import superstat.collisions.simulation as sim

    path = os.fspath(tmp_path / "mid.npz")
    kw = dict(n_particles=256, times=[1.0, 5.0, 9.0], n_ensembles=2, checkpoint_every=2.0)
    full = simulate(KEY, GAS, **kw)
    calls = {"n": 0}
    real_save = sim._save

    def save_then_die(*a, **k):
        real_save(*a, **k)
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt

    monkeypatch.setattr(sim, "_save", save_then_die)
    with pytest.raises(KeyboardInterrupt):
        simulate(KEY, GAS, **kw, checkpoint=path)
    monkeypatch.setattr(sim, "_save", real_save)
    resumed = simulate(KEY, GAS, **kw, checkpoint=path, resume=True)
    np.testing.assert_array_equal(resumed.velocities, full.velocities)
    np.testing.assert_array_equal(resumed.S, full.S)


def test_one_compilation_for_many_stops():
    before = advance._cache_size()
    simulate(jax.random.key(9), PureGas(r=0.25), n_particles=96, times=np.linspace(0, 5, 11))
    simulate(jax.random.key(8), PureGas(r=0.75), n_particles=96, times=np.linspace(0, 7, 4))
    assert advance._cache_size() == before + 1


@pytest.mark.slow
def test_sweep_over_restitution():
    """One member per restitution, each cooling by its own exact finite-N law: between
    stops the ratio Y = T(t_(i+1))/T(t_i)/factor^units, factor = 1 - K (1 - r^2)/(N - 1)
    per step of K pairs (1 pair per exact-scheme event), has mean 1 given the past
    (tests/collisions/conftest.py, cooling_martingale_z); over 40 intervals the mean of
    the Y_i - 1 in units of its standard error is compared with Student-t's 39-dof
    two-sided 5e-5 quantile, for r = 0 and 0.5 (total false-alarm rate 1e-4). A sweep
    that gave every member the same r fails this (at t = 2, r = 0 and 0.5 differ by
    a factor e^0.75 in T). The elastic member keeps T to round-off."""
    from scipy import stats

    rs = np.array([0.0, 0.5, 1.0])
    n = 512
    run = simulate(KEY, PureGas(r=rs), n_particles=n, times=np.linspace(0.0, 2.0, 41),
                   n_ensembles=3)
    lt = np.asarray(run.log_temperature, np.float64)
    assert np.all(np.abs(lt[2]) < 1e-10)  # elastic
    cfg = run.config
    units = np.round(np.asarray(run.times, np.float64) * cfg.units_per_t)
    k = cfg.n_pairs if cfg.method == "batch" else 1
    bound = stats.t.isf(2.5e-5, units.size - 2)
    for i, r in enumerate(rs[:2]):
        y = np.exp(np.diff(lt[i]) - np.diff(units) * np.log1p(-k * (1 - r * r) / (n - 1)))
        z = (y.mean() - 1) / (y.std(ddof=1) / np.sqrt(y.size))
        assert abs(z) < bound, (r, z)


@pytest.mark.parametrize("methods", ["batch", pytest.param("batch exact", marks=pytest.mark.slow)])
def test_sharded_run_equals_unsharded(methods):
    """Four host devices: the ensemble axis is sharded and results are unchanged."""
    code = textwrap.dedent(
        """
        import jax, numpy as np
        jax.config.update("jax_enable_x64", True)
        assert len(jax.devices()) == 4
        from superstat.collisions import simulate
        from superstat.scenes import PureGas
        for method in METHODS.split():
            kw = dict(n_particles=128, times=[1.0, 3.0], n_ensembles=4, method=method,
                      backend="jax")
            a = simulate(jax.random.key(1), PureGas(r=0.5), sharding="auto", **kw)
            b = simulate(jax.random.key(1), PureGas(r=0.5), sharding=None, **kw)
            np.testing.assert_allclose(a.velocities, b.velocities, rtol=1e-13, atol=1e-13)
            np.testing.assert_allclose(a.S, b.S, rtol=1e-13)
        print("OK")
        """
    )
    code = code.replace("METHODS", repr(methods))
    env = dict(
        os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=4", JAX_PLATFORMS="cpu"
    )
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    env["PYTHONPATH"] = root + os.pathsep + env.get("PYTHONPATH", "")
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300
    )
    assert out.returncode == 0, out.stderr[-3000:]
    assert "OK" in out.stdout
