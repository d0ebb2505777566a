"""The compiled exact loop (backend="numba") against the one-at-a-time process.

numba is a declared dependency: without it these tests fail (none is skipped);
``test_without_numba`` checks that the package still behaves when numba is
missing (a clear error, "auto" falls back to JAX).
"""

import jax
import numpy as np
import pytest
from scipy import stats

from superstat.collisions import make_config, numba_exact, sequential_reference, simulate
from superstat.scenes import PureGas


def test_numba_is_installed():
    """numba is a declared dependency (pyproject.toml): its absence is a failure here,
    not a skip, and every test below runs the compiled loop."""
    import numba  # noqa: F401

    assert numba_exact.available()


ALPHA = 1e-4  # false-alarm rate of each statistical check




@pytest.mark.parametrize("kind", ["pure", "mixture", "impurity"])
def test_compiled_loop_equals_one_at_a_time_application(kind, pair_coefficients,
                                                          compiled_loop_scenes,
                                                          renormalise_reference):
    """Same seed, same stream (numba_exact.events), applied one event at a time
    in NumPy with the renormalisations at the same points: same state (1e-12).
    Three blocks and a part, so block boundaries and a mid-block stop count."""
    scene, n_imp = compiled_loop_scenes[kind]
    n, seed = 20, 12345678901
    cfg = make_config(scene, n_particles=n, method="exact", n_impurities=n_imp, observe=("S",))
    big = cfg.units_per_block
    target = 3 * big + 4
    rng = np.random.default_rng(0)
    c0, s0 = rng.standard_normal(cfg.n_rows), rng.uniform(0.5, 2.0, cfg.n_rows)
    from superstat.collisions.exact import ExactState

    st = ExactState(
        x=np.stack([c0, s0], 1)[None].copy(), log_v0=np.zeros(1), block=np.zeros(1, np.int32),
        within=np.zeros(1, np.int32), n_steps=np.zeros(1, np.int32),
        counts=np.zeros((1, 0), np.int32), pending=np.zeros((1, 2), np.int32),
        table=np.zeros((1, 0), np.int32), S_exp=np.zeros(1, np.int32),
    )
    tables = numba_exact.coefficient_tables(scene, cfg, 1)
    numba_exact.advance_host(st, np.array([seed], np.uint64), tables, target, cfg)
    c, s, lv = c0, s0, 0.0
    for start in range(0, target, big):
        stop = min(start + big, target)
        ev = numba_exact.events(seed, start, stop - start, n, n_imp)
        c, s = sequential_reference(c, s, ev, pair_coefficients(scene, n))
        c, s, dl = renormalise_reference(c, s, scene, n)
        lv += dl
    np.testing.assert_allclose(st.x[0, :, 0], c, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(st.x[0, :, 1], s, rtol=1e-12, atol=1e-14)
    assert st.log_v0[0] == pytest.approx(lv, rel=1e-12, abs=1e-14)
    assert int(st.block[0]) * big + int(st.within[0]) == target


def test_stream_is_iid_uniform():
    """The pairs of numba_exact.events: uniform over ordered pairs i != j
    (chi-square over 20000 events at N = 6), and impurity events at the rate
    n_imp / (N/2 + n_imp) (binomial z). False-alarm rate ~1e-4 each."""
    n = 6
    ev = numba_exact.events(7, 0, 20000, n)
    assert np.all(ev[:, 0] != ev[:, 1])
    cells = np.bincount(ev[:, 0] * n + ev[:, 1], minlength=n * n).reshape(n, n)
    obs = cells[~np.eye(n, dtype=bool)]
    assert stats.chisquare(obs).pvalue > ALPHA
    n, m = 10, 4
    ev = numba_exact.events(9, 0, 20000, n, m)
    p = m / (n / 2 + m)
    k = np.sum(ev[:, 0] >= n)
    z = (k - 20000 * p) / np.sqrt(20000 * p * (1 - p))
    assert abs(z) < stats.norm.ppf(1 - ALPHA / 2)


@pytest.mark.parametrize("n", [6, 40000, 2**20 + 7])
def test_rejected_draws_terminate_and_agree(n):
    """Lemire's map redraws a rejected half; a zero half (probability 2^-32 per
    event, met in long runs) used to be redrawn as mix(0) = 0 forever. Words
    whose low half is 0 or below the rejection threshold must give the same
    value in [0, n) in the compiled loop and in the reference."""
    thresh = ((1 << 32) - n) % n
    words = [0, 1, thresh - 1, (5 << 32), (0xFFFFFFFF << 32), 123456789]
    for w in words:
        ref = numba_exact._lemire_py(w, n)
        got = int(numba_exact._lemire(np.uint64(w), n))
        assert 0 <= ref < n
        assert got == ref


def test_cooling_law():
    """E[T(t)/T0] = (1 - (1 - r^2)/(N - 1))^n after n collisions (exact finite-N
    law, see tests/collisions/test_collisions_physics.py::test_pure_gas_cooling_rate), in
    units of its standard error over 64 members of N = 512, at t = 0.5, 1, 2."""
    r, n, m = 0.3, 512, 64
    run = simulate(jax.random.key(11), PureGas(r=r), n_particles=n, times=[0.5, 1.0, 2.0],
                   n_ensembles=m, method="exact", backend="numba", observe=("temperature",))
    assert run.backend == "numba"
    bound = stats.t.ppf(1 - ALPHA / 2, m - 1)
    for it, t in enumerate(run.times):
        events = round(t * run.config.units_per_t)
        expected = (1 - (1 - r * r) / (n - 1)) ** events
        temp = np.exp(run.log_temperature[:, it])
        z = (temp.mean() - expected) / (temp.std(ddof=1) / np.sqrt(m))
        assert abs(z) < bound, (t, z)


def test_member_alone_and_resume_are_bit_identical(resumed_after_interrupt):
    """Member e alone equals member e among others, and a run interrupted at a
    checkpoint and resumed equals the uninterrupted run, to the last bit."""
    scene = PureGas(r=0.5)
    kw = dict(n_particles=64, times=[1.0, 3.5], method="exact", backend="numba",
              observe=("velocities", "S", "counts"))
    keys = jax.random.split(jax.random.key(2), 3)
    full = simulate(keys, scene, n_ensembles=3, **kw)
    one = simulate(keys[1:2], scene, n_ensembles=1, **kw)
    np.testing.assert_array_equal(full.velocities[1], one.velocities[0])
    np.testing.assert_array_equal(full.S[1], one.S[0])
    np.testing.assert_array_equal(full.collision_counts[1], one.collision_counts[0])
    assert full.collision_counts[0, -1].sum() == 2 * round(3.5 * 32)
    resumed = resumed_after_interrupt(numba_exact, lambda **c: simulate(
        keys, scene, n_ensembles=3, checkpoint_every=1.0, **c, **kw))
    np.testing.assert_array_equal(resumed.velocities, full.velocities)


def test_without_numba(monkeypatch):
    """Without numba: backend='numba' is a clear ValueError, 'auto' runs JAX."""
    monkeypatch.setattr(numba_exact, "numba", None)
    kw = dict(n_particles=16, times=[0.5], method="exact")
    with pytest.raises(ValueError, match="needs numba"):
        simulate(jax.random.key(0), PureGas(r=0.5), backend="numba", **kw)
    run = simulate(jax.random.key(0), PureGas(r=0.5), backend="auto", **kw)
    ref = simulate(jax.random.key(0), PureGas(r=0.5), **kw)
    assert run.backend == "jax"
    np.testing.assert_array_equal(run.velocities, ref.velocities)


@pytest.mark.parametrize("method", ["exact", "batch"])
def test_result_does_not_depend_on_the_thread_count(monkeypatch, method):
    """Members split over 1, 2 or 5 threads (run_members) give the same bits."""
    import numba

    kw = dict(n_particles=200, times=[2.0], n_ensembles=5, method=method,
              fraction=0.1 if method == "batch" else None,
              backend="numba", observe=("velocities", "S"))
    runs = []
    for threads in (1, 2, 5):
        monkeypatch.setattr(numba.config, "NUMBA_NUM_THREADS", threads)
        runs.append(simulate(jax.random.key(4), PureGas(r=0.5), **kw))
    for other in runs[1:]:
        np.testing.assert_array_equal(other.velocities, runs[0].velocities)
        np.testing.assert_array_equal(other.S, runs[0].S)
