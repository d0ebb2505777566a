"""The members' initial states: one compiled program, the same draw as member-by-member."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from superstat.collisions import init, make_config
from superstat.collisions._ensemble import _init_members, init_ensemble
from superstat.scenes import PureGas


@pytest.mark.parametrize(
    "kind, method, dtype",
    [("pure", "exact", "float64"), ("impurity", "batch", "float32"),
     pytest.param("mixture", "batch", "float64", marks=pytest.mark.slow),
     pytest.param("impurity", "exact", "float32", marks=pytest.mark.slow)],
)
def test_members_start_from_their_own_draw(kind, method, dtype, compiled_loop_scenes):
    """Member e's batched initial state is ``init(keys[e])`` drawn alone (op by op):
    integer fields equal, floating fields within 4 ulp (the compiled program may
    round a renormalisation step differently, never by more)."""
    scene, n_imp = compiled_loop_scenes[kind]
    cfg = make_config(scene, n_particles=256, method=method, n_impurities=n_imp, dtype=dtype)
    key = jax.random.key(7)
    ens = init_ensemble(key, scene, cfg, 3)
    scene_j = jax.tree_util.tree_map(lambda v: jnp.asarray(v, jnp.dtype(dtype)), scene)
    eps = np.finfo(dtype).eps
    for e in range(3):
        alone = init(ens.keys[e], scene_j, cfg)
        for name, want in alone._asdict().items():
            got = np.asarray(getattr(ens.states, name))[e]
            want = np.asarray(want)
            assert got.shape == want.shape and got.dtype == want.dtype, name
            if np.issubdtype(want.dtype, np.floating):
                scale = np.maximum(np.abs(want), 1.0)
                assert np.all(np.abs(got - want) <= 4 * eps * scale), name
            else:
                np.testing.assert_array_equal(got, want, err_msg=name)


def test_initial_draw_is_one_compiled_program():
    """The draw is one compiled program (``_init_members``), compiled once; the
    only other programs compiled are the key handling (seeding, splitting,
    staging) and the scene's conversion to the state dtype, never one per
    operation as an op-by-op draw did (about 40: normals, square roots, sums...).
    A second ensemble of the same setting (another key) compiles nothing. Exact:
    the names of the compiled programs are listed by JAX's monitoring events."""
    compiles = []

    def listen(name, _secs, **kw):
        if name == "/jax/core/compile/backend_compile_duration":
            compiles.append(kw.get("fun_name", "?"))

    jax.monitoring.register_event_duration_secs_listener(listen)
    try:
        scene = PureGas(r=0.5)
        cfg = make_config(scene, n_particles=131, method="exact")  # a shape no other test uses
        init_ensemble(jax.random.key(1), scene, cfg, 3)
        first = list(compiles)
        init_ensemble(jax.random.key(2), scene, cfg, 3)
    finally:
        jax.monitoring.unregister_event_duration_listener(listen)
    allowed = {"jit(stage)", "jit(_threefry_seed)", "jit(_threefry_split)",
               "jit(convert_element_type)"}
    assert first.count("jit(_init_members)") == 1, first
    assert set(first) - {"jit(_init_members)"} <= allowed, first
    assert compiles == first
    assert _init_members._cache_size() >= 1
