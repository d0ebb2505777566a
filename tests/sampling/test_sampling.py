"""superstat.sampling: the samplers moved out of the deterministic superstat.theory."""

import jax
import numpy as np

import superstat.sampling as sampling
import superstat.theory as theory


def test_samplers_live_in_sampling_only():
    """The Monte Carlo samplers are in superstat.sampling; theory/ (deterministic) keeps no
    resolver of their old names."""
    for name in ("impurity_population", "derived_map_population_step"):
        assert name in sampling.__all__ and name not in theory.__all__
        assert not hasattr(theory, name)


def test_samplers_are_reproducible_under_a_fixed_key():
    """Bit-identical draws under one key."""
    a = sampling.impurity_population(jax.random.key(0), 0.025, -0.95, num=500, steps=20)
    b = sampling.impurity_population(jax.random.key(0), 0.025, -0.95, num=500, steps=20)
    np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    v = jax.random.normal(jax.random.key(1), (500,))
    w1 = sampling.derived_map_population_step(jax.random.key(2), v)
    w2 = sampling.derived_map_population_step(jax.random.key(2), v)
    np.testing.assert_array_equal(np.asarray(w1), np.asarray(w2))


def test_population_step_second_moment_is_exact():
    """v' = sqrt(c) (v_i - v_j) Z with j uniform (with replacement) and Z standard
    normal: given the sample v, the v'_i are independent and
    E[v'^2 | v] = 2 c (mean(v^2) - mean(v)^2) exactly. The mean of v'^2 over
    20000 points against that, in units of its sample standard error: two-sided
    1e-4 (normal quantile; at 20000 points it equals the Student-t one to 1e-3)."""
    from scipy import stats

    c = 0.5
    v = np.asarray(jax.random.normal(jax.random.key(1), (20_000,)))
    w2 = np.asarray(sampling.derived_map_population_step(jax.random.key(2), v, c)) ** 2
    expected = 2 * c * (np.mean(v**2) - np.mean(v) ** 2)
    z = (w2.mean() - expected) / (w2.std(ddof=1) / np.sqrt(w2.size))
    assert abs(z) < stats.norm.isf(0.5e-4), (w2.mean(), expected, z)
