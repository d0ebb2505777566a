"""superstat.sampling: the samplers moved out of the deterministic superstat.theory."""

import jax
import numpy as np

import superstat.sampling as sampling
import superstat.theory as theory


def test_theory_exports_deterministic_names_only_but_old_names_resolve():
    for name in ("impurity_population", "derived_map_population_step"):
        assert name in sampling.__all__ and name not in theory.__all__
        assert getattr(theory, name) is getattr(sampling, name)


def test_samplers_are_reproducible_under_a_fixed_key():
    a = sampling.impurity_population(jax.random.key(0), 0.025, -0.95, num=500, steps=20)
    b = sampling.impurity_population(jax.random.key(0), 0.025, -0.95, num=500, steps=20)
    np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    v = jax.random.normal(jax.random.key(1), (500,))
    w = sampling.derived_map_population_step(jax.random.key(2), v)
    assert w.shape == v.shape and bool(np.all(np.isfinite(np.asarray(w))))
