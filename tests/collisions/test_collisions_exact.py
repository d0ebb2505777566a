"""The vectorised exact scheme equals the sequential event-by-event process."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from superstat.collisions import init, make_config, sequential_reference, step
from superstat.scenes import Impurity, Mixture, PureGas

SCENES = {
    "pure": (PureGas(r=0.3), 0),
    "mixture": (Mixture(m1=5.0, m2=1.0, p=0.4, r11=0.9, r22=0.2, r12=0.6), 0),
    "impurity": (Impurity(r=0.3, r0=0.7, mass_ratio=4.0), 3),
}




@pytest.mark.parametrize(
    "kind",
    [
        "pure",
        pytest.param("mixture", marks=pytest.mark.slow),
        pytest.param("impurity", marks=pytest.mark.slow),
    ],
)
def test_parallel_runs_equal_sequential_application(kind, pair_coefficients):
    """Same event stream, applied one event at a time in NumPy: same result (1e-12)."""
    scene, n_imp = SCENES[kind]
    n = 20
    cfg = make_config(scene, n_particles=n, method="exact", n_impurities=n_imp, observe=("S",))
    state = init(jax.random.key(1), scene, cfg)
    c0, s0 = np.asarray(state.x[:, 0]), np.asarray(state.x[:, 1])
    jstep = jax.jit(lambda k, s: step(k, s, scene, cfg))
    applied = []
    total = 0
    for i in range(150):
        state, info = jstep(jax.random.key(100 + i), state)
        n_app = int(info.n_applied)
        assert n_app >= 1  # the pending event is always applicable
        applied.append(np.asarray(info.events[:n_app]))
        total += n_app
    events = np.concatenate(applied)
    assert int(state.within) == total == len(events)
    c_ref, s_ref = sequential_reference(c0, s0, events, pair_coefficients(scene, n))
    np.testing.assert_allclose(np.asarray(state.x[:, 0]), c_ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(np.asarray(state.x[:, 1]), s_ref, rtol=1e-12, atol=1e-14)
    # runs are maximal: the event after a run (the new pending one) conflicts with it
    assert (np.asarray(state.table) == 2**31 - 1).all()  # conflict table left clean


def test_event_stream_is_iid():
    """Consecutive applied events overlap as often as i.i.d. uniform pairs do.

    N = 8: P(two i.i.d. pairs share a particle) = 1 - 6*5/(8*7) = 13/28. A
    scheme that discarded (instead of deferring) the conflicting event would
    under-count overlaps. Also the pair frequencies must be uniform
    (chi-square). z-bound 4.4 and p > 1e-5: false-alarm rate ~1e-5 each.
    """
    from scipy import stats

    scene = PureGas(r=0.5)
    n = 8
    cfg = make_config(scene, n_particles=n, method="exact", observe=())
    state = init(jax.random.key(2), scene, cfg)

    def body(s, k):
        s, info = step(k, s, scene, cfg)
        return s, (info.n_applied, info.events)

    keys = jax.random.split(jax.random.key(3), 6000)
    _, (n_app, ev) = jax.jit(lambda s: jax.lax.scan(body, s, keys))(state)
    n_app, ev = np.asarray(n_app), np.asarray(ev)
    stream = np.concatenate([ev[i, : n_app[i]] for i in range(len(n_app))])
    a, b = stream[:-1], stream[1:]
    share = (a[:, :1] == b).any(1) | (a[:, 1:] == b).any(1)
    p0 = 13 / 28
    z = (share.mean() - p0) / np.sqrt(p0 * (1 - p0) / len(share))
    assert abs(z) < 4.4, (share.mean(), p0, z)
    lo, hi = stream.min(1), stream.max(1)
    counts = np.bincount(lo * n + hi, minlength=n * n).reshape(n, n)[np.triu_indices(n, 1)]
    assert stats.chisquare(counts).pvalue > 1e-5


def test_masked_member_is_unchanged():
    scene = PureGas(r=0.5)
    cfg = make_config(scene, n_particles=16, method="exact")
    state = init(jax.random.key(4), scene, cfg)
    new, info = jax.jit(lambda k, s: step(k, s, scene, cfg, limit=jnp.int32(0)))(
        jax.random.key(5), state
    )
    assert int(info.n_applied) == 0
    for a, b in zip(jax.tree_util.tree_leaves(state), jax.tree_util.tree_leaves(new), strict=True):
        np.testing.assert_array_equal(a, b)
