"""The compiled batch scheme (method="batch", backend="numba") against its specification.

The specification: at every step ``K`` disjoint pairs, uniform (the first
``2K`` distinct values of the step's candidate stream, consecutive ones
paired), applied pair by pair, then each impurity with probability ``2K/N``
against a uniform fluid partner; renormalised at every block boundary.
"""

import jax
import numpy as np
import pytest
from scipy import stats

from superstat.collisions import (
    make_config,
    numba_batch,
    numba_exact,
    sequential_reference,
    simulate,
)
from superstat.collisions.batch import BatchState
from superstat.scenes import Impurity, PureGas


def test_numba_is_installed():
    """numba is a declared dependency (pyproject.toml): its absence is a failure here,
    not a skip, and every test below runs the compiled loop."""
    import numba  # noqa: F401

    assert numba_exact.available()


ALPHA = 1e-4  # false-alarm rate of each statistical check


def _host_state(x):
    m = x.shape[0]
    return BatchState(x=x.copy(), log_v0=np.zeros(m), block=np.zeros(m, np.int32),
                      within=np.zeros(m, np.int32), n_steps=np.zeros(m, np.int32),
                      counts=np.zeros((m, 0), np.int32), S_exp=np.zeros(m, np.int32))


@pytest.mark.parametrize("kind", ["pure", "mixture", "impurity"])
def test_compiled_batch_equals_pair_by_pair_application(kind, pair_coefficients,
                                                       compiled_loop_scenes,
                                                       renormalise_reference):
    """Same seed, same draws (step_indices, impurity_draws), applied pair by pair in
    NumPy with the renormalisations at the same points: same state (1e-12).
    Three blocks and a part, so block boundaries and a mid-block stop count."""
    scene, n_imp = compiled_loop_scenes[kind]
    n, seed = 20, 98765432101
    cfg = make_config(scene, n_particles=n, method="batch", fraction=0.4, n_impurities=n_imp,
                      observe=("S",))
    big, k = cfg.units_per_block, cfg.n_pairs
    target = 3 * big + 1
    rng = np.random.default_rng(1)
    c0, s0 = rng.standard_normal(cfg.n_rows), rng.uniform(0.5, 2.0, cfg.n_rows)
    st = _host_state(np.stack([c0, s0], 1)[None])
    tables = numba_exact.coefficient_tables(scene, cfg, 1)
    numba_batch.advance_host(st, np.array([seed], np.uint64), tables, target, cfg)
    c, s, lv = c0, s0, 0.0
    coef = pair_coefficients(scene, n)
    for step in range(target):
        ev = numba_batch.step_indices(seed, step, n, k).reshape(-1, 2)
        if n_imp:
            hit, partner = numba_batch.impurity_draws(seed, step, n, k, n_imp)
            imp = np.stack([n + np.flatnonzero(hit), partner[hit]], 1)
            ev = np.concatenate([ev, imp.astype(np.int64)])
        c, s = sequential_reference(c, s, ev, coef)
        if (step + 1) % big == 0 or step + 1 == target:
            c, s, dl = renormalise_reference(c, s, scene, n)
            lv += dl
    np.testing.assert_allclose(st.x[0, :, 0], c, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(st.x[0, :, 1], s, rtol=1e-12, atol=1e-14)
    assert st.log_v0[0] == pytest.approx(lv, rel=1e-12, abs=1e-14)
    assert int(st.n_steps[0]) == target
    assert int(st.block[0]) * big + int(st.within[0]) == target


def test_step_pairs_are_disjoint_and_uniform():
    """Every step's 2K indices are distinct; over 30000 steps at N = 6, K = 1 the
    unordered pair is uniform over the 15 pairs, and at N = 7, K = 3 every
    particle is left out equally often (chi-square, false-alarm rate 1e-4 each)."""
    for n, k in ((6, 1), (7, 3), (1000, 250), (2**16 + 3, 655)):
        for step in range(5):
            idx = numba_batch.step_indices(11, step, n, k)
            assert len(set(idx.tolist())) == 2 * k and idx.min() >= 0 and idx.max() < n
    steps = 30000
    pairs = np.array([numba_batch.step_indices(3, st, 6, 1) for st in range(steps)])
    lo, hi = pairs.min(1), pairs.max(1)
    cells = np.bincount(lo * 6 + hi, minlength=36).reshape(6, 6)[np.triu_indices(6, 1)]
    assert stats.chisquare(cells).pvalue > ALPHA
    left = np.array([np.setdiff1d(np.arange(7), numba_batch.step_indices(5, st, 7, 3))[0]
                     for st in range(steps)])
    assert stats.chisquare(np.bincount(left, minlength=7)).pvalue > ALPHA


def test_impurity_draws_rate():
    """Impurities collide with probability 2K/N per step (binomial z, 1e-4)."""
    n, k, m, steps = 20, 4, 5, 4000
    hits = sum(int(numba_batch.impurity_draws(9, st, n, k, m)[0].sum()) for st in range(steps))
    p = 2 * k / n
    z = (hits - steps * m * p) / np.sqrt(steps * m * p * (1 - p))
    assert abs(z) < stats.norm.ppf(1 - ALPHA / 2)


def test_cooling_law_of_the_batch_scheme():
    """E[T/T0] = (1 - K (1 - r^2)/(N - 1))^steps (the batch scheme's exact finite-N
    law, tests/collisions/test_collisions_physics.py::test_pure_gas_cooling_rate),
    in units of its standard error over 64 members of N = 512 at f = 0.25."""
    r, n, m = 0.3, 512, 64
    run = simulate(jax.random.key(11), PureGas(r=r), n_particles=n, times=[0.5, 1.0, 2.0],
                   n_ensembles=m, method="batch", fraction=0.25, backend="numba",
                   observe=("temperature",))
    assert run.backend == "numba"
    cfg = run.config
    bound = stats.t.ppf(1 - ALPHA / 2, m - 1)
    for it, t in enumerate(run.times):
        steps = round(t * cfg.units_per_t)
        expected = (1 - cfg.n_pairs * (1 - r * r) / (n - 1)) ** steps
        temp = np.exp(run.log_temperature[:, it])
        z = (temp.mean() - expected) / (temp.std(ddof=1) / np.sqrt(m))
        assert abs(z) < bound, (t, z)


def test_same_law_as_the_jax_batch_scheme():
    """At f = 0.5 the batch scheme's shape differs from the exact one's; the two
    backends must agree on it: the kurtosis of c at t = 6 (48 members of N = 2048
    each; Welch z, false-alarm rate 1e-4), and both differ from the exact scheme's."""
    kw = dict(n_particles=2048, times=[6.0], n_ensembles=48, method="batch", fraction=0.5,
              observe=("velocities",))
    scene = PureGas(r=0.2)

    def kurt(run):
        c = run.velocities[:, -1]
        return stats.kurtosis(c, axis=-1)

    a = kurt(simulate(jax.random.key(1), scene, backend="numba", **kw))
    b = kurt(simulate(jax.random.key(2), scene, backend="jax", **kw))
    z = (a.mean() - b.mean()) / np.sqrt(a.var(ddof=1) / a.size + b.var(ddof=1) / b.size)
    assert abs(z) < stats.norm.ppf(1 - ALPHA / 2), (a.mean(), b.mean(), z)
    ex = kurt(simulate(jax.random.key(3), scene, backend="numba",
                       **{**kw, "method": "exact", "fraction": None}))
    z_ex = (a.mean() - ex.mean()) / np.sqrt(a.var(ddof=1) / a.size + ex.var(ddof=1) / ex.size)
    assert abs(z_ex) > stats.norm.ppf(1 - ALPHA / 2), (a.mean(), ex.mean(), z_ex)


def test_member_alone_and_resume_are_bit_identical(resumed_after_interrupt):
    """Member e alone equals member e among others, and a run interrupted at a
    checkpoint and resumed equals the uninterrupted run, to the last bit."""
    scene = Impurity(r=0.5, r0=0.6, mass_ratio=2.0)
    kw = dict(n_particles=64, n_impurities=4, times=[1.0, 3.5], method="batch", fraction=0.25,
              backend="numba", observe=("velocities", "S", "counts"))
    keys = jax.random.split(jax.random.key(2), 3)
    full = simulate(keys, scene, n_ensembles=3, **kw)
    one = simulate(keys[1:2], scene, n_ensembles=1, **kw)
    np.testing.assert_array_equal(full.velocities[1], one.velocities[0])
    np.testing.assert_array_equal(full.S[1], one.S[0])
    np.testing.assert_array_equal(full.collision_counts[1], one.collision_counts[0])
    steps = round(3.5 * full.config.units_per_t)
    assert full.collision_counts[0, -1, :64].sum() == 2 * full.config.n_pairs * steps
    resumed = resumed_after_interrupt(numba_batch, lambda **c: simulate(
        keys, scene, n_ensembles=3, checkpoint_every=1.0, **c, **kw))
    np.testing.assert_array_equal(resumed.velocities, full.velocities)
    np.testing.assert_array_equal(resumed.collision_counts, full.collision_counts)


def test_without_numba(monkeypatch):
    """Without numba the compiled batch scheme is a clear ValueError before any work."""
    monkeypatch.setattr(numba_exact, "numba", None)
    with pytest.raises(ValueError, match="needs numba"):
        simulate(jax.random.key(0), PureGas(r=0.5), backend="numba", n_particles=16,
                 times=[0.5], method="batch")
