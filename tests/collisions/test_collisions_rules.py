"""The per-scene rules (superstat.collisions.rules) and the small pieces of simulate."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from superstat.collisions import make_config
from superstat.collisions._schedule import stop_schedule
from superstat.collisions.rules import registered, rules_for
from superstat.scenes import Impurity, Mixture, PureGas

SCENES = {
    PureGas: (PureGas(r=0.5), 0),
    Mixture: (Mixture(m1=1.0, m2=2.0, p=0.5, r11=0.5, r22=0.7, r12=0.6), 0),
    Impurity: (Impurity(r=0.5, r0=0.3, mass_ratio=2.0), 3),
}
PROTOCOL = ("kind", "has_impurities", "pair_coefficients", "masses", "fluid_moments",
            "log_temperatures", "check", "species", "check_source", "pools")


def test_every_scene_has_rules_with_the_whole_protocol():
    assert set(registered()) == set(SCENES)
    for cls in registered():
        rules = rules_for(SCENES[cls][0])
        assert all(hasattr(rules, name) for name in PROTOCOL), cls


def test_unknown_scene_is_refused_naming_the_known_ones():
    with pytest.raises(ValueError, match="a PureGas, Mixture or Impurity, got int"):
        rules_for(3)


@pytest.mark.parametrize("cls", list(SCENES))
def test_coefficients_conserve_momentum(cls):
    """m_a g_ab = m_b g_ba for every pair of rows (seed Eq. (1))."""
    scene, n_imp = SCENES[cls]
    cfg = make_config(scene, n_particles=8, n_impurities=n_imp, dtype="float32")
    rules = rules_for(scene)
    m = jnp.broadcast_to(rules.masses(scene, cfg, jnp.float32), (cfg.n_rows,))
    a = jnp.array([0, 1, 7, 8] if n_imp else [0, 1, 7, 5], jnp.int32)
    b = jnp.array([1, 6, 2, 3], jnp.int32)
    gab, gba = rules.pair_coefficients(scene, cfg, a, b, jnp.float32)
    gab, gba = jnp.broadcast_to(gab, a.shape), jnp.broadcast_to(gba, a.shape)
    fluid = a < cfg.n_particles
    np.testing.assert_allclose(np.where(fluid, m[a] * gab - m[b] * gba, 0.0), 0.0, atol=1e-6)


def test_mixture_rules_refuse_an_empty_species_and_label_rows():
    scene = Mixture(m1=1.0, m2=2.0, p=0.01, r11=0.5, r22=0.7, r12=0.6)
    cfg = make_config(scene, n_particles=10, dtype="float32")
    with pytest.raises(ValueError, match="leaves species 1 empty"):
        rules_for(scene).check(scene, cfg)
    ok = Mixture(m1=1.0, m2=2.0, p=0.3, r11=0.5, r22=0.7, r12=0.6)
    labels = rules_for(ok).species(ok, cfg)
    assert labels.tolist() == [1] * 3 + [2] * 7


def test_stop_schedule_stops_at_times_and_checkpoints():
    cfg = make_config(PureGas(r=0.5), n_particles=100, fraction=0.1, dtype="float32")
    sched = stop_schedule(cfg, np.array([0.0, 2.5, 2.5, 4.0]), checkpoint_every=1.0)
    assert sched.per_t == 10.0 and sched.big == 10
    assert sched.units == [0, 25, 25, 40]
    assert sched.stops == [0, 10, 20, 25, 30, 40]
    assert [u for u in sched.stops if sched.checkpoints_at(u)] == [0, 10, 20, 30, 40]
    assert stop_schedule(cfg, np.array([1.0]), checkpoint_every=None).stops == [10]
    with pytest.raises(ValueError, match="int32 block counter"):
        stop_schedule(cfg, np.array([1e10]))


def test_ensemble_members_are_their_own_keys():
    from superstat.collisions._ensemble import init_ensemble

    cfg = make_config(PureGas(r=0.5), n_particles=16, dtype="float32")
    keys = jax.random.split(jax.random.key(0), 3)
    whole = init_ensemble(keys, PureGas(r=0.5), cfg, 3)
    one = init_ensemble(keys[1:2], PureGas(r=0.5), cfg, 1)
    np.testing.assert_array_equal(whole.states.x[1], one.states.x[0])
    assert whole.scene_axis is None


@pytest.mark.parametrize("cls", list(SCENES))
def test_builtin_rules_hold_the_scenes_gains_and_masses(cls):
    """The compiled tables and the JAX rule of a built-in scene hold its ``gains`` and
    ``masses`` bit for bit (the scene is the one source of its channels): for every pair
    of rows ``(i, j)`` with ``j`` a colliding row, ``g_ij = gains[s_i][s_j]``, ``g_ji =
    gains[s_j][s_i]`` (0 where ``i`` is a passive row) and ``m_i = masses[s_i]``, ``s``
    the species of a row in species order.

    Kind: bit-identity
    """
    scene, n_imp = SCENES[cls]
    cfg = make_config(scene, n_particles=8, n_impurities=n_imp, method="exact")
    rules = rules_for(scene)
    sizes = scene.sizes(cfg.n_particles, n_imp)
    s = np.repeat(np.arange(len(sizes)), list(sizes.values()))
    passive = np.array(scene.is_passive())
    g = np.array(scene.gains, dtype=np.float64)
    m = np.array(scene.masses, dtype=np.float64)
    i, j = (x.ravel() for x in np.meshgrid(np.arange(cfg.n_rows), np.arange(cfg.n_particles)))
    want_ab = g[s[i], s[j]]
    want_ba = np.where(passive[s[i]], 0.0, g[s[j], s[i]])
    codes, gab, gba, mass = (x[0] for x in rules.compiled_tables(scene, cfg, 1))
    np.testing.assert_array_equal(gab[codes[i], codes[j]], want_ab)
    np.testing.assert_array_equal(gba[codes[i], codes[j]], want_ba)
    np.testing.assert_array_equal(mass[codes[np.arange(cfg.n_rows)]], m[s])
    a, b = jnp.asarray(i, jnp.int32), jnp.asarray(j, jnp.int32)
    got_ab, got_ba = (np.broadcast_to(np.asarray(x), a.shape)
                      for x in rules.pair_coefficients(scene, cfg, a, b, jnp.float64))
    np.testing.assert_array_equal(got_ab, want_ab)
    np.testing.assert_array_equal(got_ba, want_ba)
    got_m = np.broadcast_to(np.asarray(rules.masses(scene, cfg, jnp.float64)), (cfg.n_rows,))
    np.testing.assert_array_equal(got_m[: len(s)], m[s])
