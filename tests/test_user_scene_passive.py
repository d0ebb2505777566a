"""A passive species in a scene of one's own: test particles that do not act back.

Two scenes written outside the package, giving only the scene protocol
(docs/scenes.md):

* :class:`ImpurityCopy`, the built-in :class:`superstat.Impurity` written as a
  scene of one's own (its masses, fractions and gains with the Impurity's
  arithmetic): its runs are the Impurity's;
* :class:`Tracer`, a binary mixture (masses ``m1``, ``m2``, fraction ``p``,
  restitutions ``r11, r22, r12``) with a passive tracer species of mass ``M``
  that meets species ``b`` with restitution ``r0b`` and does not act back. No
  built-in scene covers it (``Impurity`` has a one-species fluid).

Exact reference: the second moment of the Boltzmann equation (docs/theory.md
§10.2). The fluid's species obey ``d<v_a^2>/dt = -sum_b B_ab <v_b^2>``,
``B_ab = delta_ab (1 - sum_c x_c (1 - g_ac)^2) - x_b g_ab^2``; a tracer meets a
partner of species ``b`` with probability ``x_b`` (partners are picked among the
colliding particles) and is changed, ``w' = w - g_tb (w - v_b)``, with its
partner unchanged, so

    d<w^2>/dt = -(1 - sum_b x_b (1 - g_tb)^2) <w^2> + sum_b x_b g_tb^2 <v_b^2>,

written out by hand below (not from the library's ``channel_rates``): one linear
system ``d<v^2>/dt = -A <v^2>`` of the three species, ``T_a(t) = m_a [exp(-A t)
v0]_a`` with ``v0 = (1/m_a)`` (``T0 = 1``). The batch scheme (a fraction ``h``
of the particles per step, every tracer hit with probability ``h`` per step)
follows the same moments step by step: ``(I - h A)^steps v0``.
"""

import functools
import math

import jax
import numpy as np
import pytest
from scipy import linalg, stats

import superstat
from superstat.scenes import SceneModel, scene_dataclass

# The cached runs of the scene are shared: one xdist worker
# runs the module (--dist loadgroup in pyproject.toml).
pytestmark = pytest.mark.xdist_group("user_scene_passive")


@scene_dataclass
class ImpurityCopy(SceneModel):
    """:class:`superstat.Impurity` as a scene of one's own: a unit-mass fluid (restitution
    ``r``) and passive impurities of mass ``M = mass_ratio`` (restitution ``r0``), gains
    ``(1 + r)/2`` and ``(1 + r0)/(1 + M)``, the Impurity's arithmetic."""

    r: float
    r0: float
    mass_ratio: float

    species = ("fluid", "impurity")
    passive = (False, True)

    @property
    def masses(self):
        return (1.0, self.mass_ratio)

    @property
    def fractions(self):
        return (1.0, 0.0)

    @property
    def gains(self):
        return (((1.0 + self.r) / 2.0, 0.0),
                ((1.0 + self.r0) / (1.0 + self.mass_ratio), 0.0))


@scene_dataclass
class Tracer(SceneModel):
    """A binary mixture (seed Eq. (1)) and a passive tracer species of mass ``M``.

    ``g_ab = (1 + r_ab) m_b / (m_a + m_b)`` for the fluid pairs; the tracer meets
    species ``b`` with restitution ``r0b``, ``g_tb = (1 + r0b) m_b / (M + m_b)``, and is
    never a partner (fraction 0)."""

    m1: float
    m2: float
    p: float
    r11: float
    r22: float
    r12: float
    M: float
    r01: float
    r02: float

    species = ("1", "2", "tracer")
    passive = (False, False, True)

    @property
    def masses(self):
        return (self.m1, self.m2, self.M)

    @property
    def fractions(self):
        return (self.p, 1.0 - self.p, 0.0)

    @property
    def gains(self):
        m = (self.m1, self.m2, self.M)
        r = ((self.r11, self.r12), (self.r12, self.r22), (self.r01, self.r02))
        return tuple(tuple((1.0 + r[a][b]) * m[b] / (m[a] + m[b]) for b in range(2)) + (0.0,)
                     for a in range(3))


FLUID = (1.0, 3.0, 0.4, 0.6, 0.8, 0.7)  # m1, m2, p, r11, r22, r12
SCENE = Tracer(*FLUID, M=2.0, r01=0.5, r02=0.9)
TIMES = [1.0, 3.0]
N, N_TRACERS, N_E = 1000, 1000, 16


def _rate_matrix(scene):
    """``A`` of ``d<v^2>/dt = -A <v^2>`` for (species 1, species 2, tracer), by hand (see the
    module docstring)."""
    (g11, g12, _), (g21, g22, _), (gt1, gt2, _) = scene.gains
    x1, x2 = scene.p, 1.0 - scene.p
    return np.array([
        [1.0 - x1 * (1 - g11) ** 2 - x2 * (1 - g12) ** 2 - x1 * g11**2, -x2 * g12**2, 0.0],
        [-x1 * g21**2, 1.0 - x1 * (1 - g21) ** 2 - x2 * (1 - g22) ** 2 - x2 * g22**2, 0.0],
        [-x1 * gt1**2, -x2 * gt2**2, 1.0 - x1 * (1 - gt1) ** 2 - x2 * (1 - gt2) ** 2],
    ])


def _exact_temperatures(scene, t):
    m = np.array(scene.masses)
    return m * (linalg.expm(-_rate_matrix(scene) * t) @ (1.0 / m))


def _batch_temperatures(scene, steps, h):
    m = np.array(scene.masses)
    return m * (np.linalg.matrix_power(np.eye(3) - h * _rate_matrix(scene), steps) @ (1.0 / m))


@functools.cache
def _run(method, backend):
    """E = 16 gases of N = 1000 colliding particles and 1000 tracers of :data:`SCENE`."""
    return superstat.simulate(jax.random.PRNGKey(5), SCENE, n_particles=N,
                              n_impurities=N_TRACERS, n_ensembles=N_E, times=TIMES,
                              method=method, backend=backend,
                              observe=("velocities", "temperature"))


def _check_temperatures(run, want_of_time):
    """Every species' temperature at every time against ``want_of_time(i)``, in units of the
    standard error over the E gases (Student-t, E - 1 degrees of freedom): six checks at a
    two-sided 1e-4/6 each, a false alarm of 1e-4 in total."""
    temps = np.exp(np.asarray(run.log_temperature))  # (E, times, species)
    n_e = temps.shape[0]
    t_max = stats.t.isf(1e-4 / 6 / 2, n_e - 1)
    for i in range(len(run.times)):
        want = want_of_time(i)
        got = temps[:, i, :]
        z = (got.mean(0) - want) / (got.std(0, ddof=1) / math.sqrt(n_e))
        assert np.all(np.abs(z) < t_max), (run.times[i], got.mean(0), want, z)


@pytest.mark.parametrize("method,backend", [
    ("exact", "numba"),
    pytest.param("exact", "jax", marks=pytest.mark.slow),
    pytest.param("batch", "jax", marks=pytest.mark.slow),
    pytest.param("batch", "numba", marks=pytest.mark.slow),
])
def test_protocol_copy_of_impurity_runs_as_the_impurity(method, backend):
    """A scene of one's own with a passive species and the Impurity's arithmetic gives the
    Impurity's run for the same key.

    The compiled loops (numba) take the same tables (equal bit for bit, checked) and the
    same stream: velocities, S and counts equal bit for bit. The JAX rule of the scene
    protocol selects the same gains per row, but in another compiled program, whose
    fused multiply-adds may differ in the last bit (the caveat of ``simulate``'s
    docstring): 1e-12 relative on every velocity and S. The species temperatures are
    measured differently (``sum M c^2 / n`` by rows against ``M mean(c^2)``): rounding,
    1e-12 relative.

    Kind: bit-identity
    """
    from superstat.collisions.config import make_config
    from superstat.collisions.rules import rules_for

    args = (0.5, 0.3, 2.0)
    builtin, mine = superstat.Impurity(*args), ImpurityCopy(*args)
    cfg = make_config(builtin, n_particles=300, n_impurities=7, method=method)
    tb = rules_for(builtin).compiled_tables(builtin, cfg, 1)
    tm = rules_for(mine).compiled_tables(mine, cfg, 1)
    np.testing.assert_array_equal(tb[0] > 0, tm[0] > 0)  # impurity rows: codes 2 and 1
    for x, y in zip(tb[1:3], tm[1:3], strict=True):  # g_ab, g_ba of the pairs that meet
        np.testing.assert_array_equal(x[:, [0, 2], 0], y[:, [0, 1], 0])
    np.testing.assert_array_equal(tb[3][:, [0, 2]], tm[3][:, :2])  # masses
    kw = dict(n_particles=300, n_impurities=7, n_ensembles=2, times=[0.5, 3.0], method=method,
              backend=backend, observe=("velocities", "S", "temperature", "counts"))
    a = superstat.simulate(jax.random.PRNGKey(11), builtin, **kw)
    b = superstat.simulate(jax.random.PRNGKey(11), mine, **kw)
    np.testing.assert_array_equal(a.collision_counts, b.collision_counts)
    np.testing.assert_array_equal(a.log_v0, b.log_v0)
    for name in ("velocities", "S", "impurity_velocities", "impurity_S"):
        x, y = getattr(a, name), getattr(b, name)
        if backend == "numba":
            np.testing.assert_array_equal(x, y, err_msg=name)
        else:
            np.testing.assert_allclose(y, x, rtol=1e-12, atol=1e-12, err_msg=name)
    np.testing.assert_allclose(b.log_temperature, a.log_temperature, rtol=0, atol=1e-12)


def test_passive_tracer_cools_as_its_moment_equation():
    """Species and tracer temperatures of the simulated gas against ``m_a [exp(-A t) v0]_a``.

    E = 16 independent gases of N = 1000 and 1000 tracers (exact scheme, compiled loop);
    each gas gives one ``T_a(t)`` per species. Six checks (three species, t = 1 and 3)
    at a two-sided 1e-4/6 each: a false alarm of 1e-4 in total. Finite-N terms (the
    centre-of-mass subtraction, pair correlations, the sample's own ``T0``) are
    O(1/N) = 1e-3 relative, against standard errors of about 1e-2 relative.

    Kind: exact reference
    """
    run = _run("exact", "numba")
    _check_temperatures(run, lambda i: _exact_temperatures(SCENE, run.times[i]))


@pytest.mark.slow
@pytest.mark.parametrize("method", ["exact", "batch"])
def test_passive_tracer_cools_as_its_moment_equation_jax(method):
    """As above on the JAX backend, both schemes; the batch scheme against its step map
    ``(I - h A)^steps v0``, ``h = 2K/N`` (``K`` pairs per step), at the times the run
    reached. Six checks at 1e-4/6 each per scheme: a false alarm of 1e-4 per scheme.

    Kind: exact reference
    """
    run = _run(method, "jax")
    if method == "exact":
        _check_temperatures(run, lambda i: _exact_temperatures(SCENE, run.times[i]))
    else:
        h = 2.0 * run.config.n_pairs / N
        _check_temperatures(
            run, lambda i: _batch_temperatures(SCENE, int(round(run.times[i] / h)), h))


def test_tracers_do_not_act_back_on_the_fluid():
    """With the compiled batch loop the tracers draw from a stream of their own, so the
    fluid of :data:`SCENE` is the built-in Mixture's of the same key bit for bit: the
    tracers change no partner (``g_ba = 0``) and no renormalisation (fluid rows only).

    Kind: bit-identity
    """
    kw = dict(n_particles=200, n_ensembles=2, times=[0.5, 2.0], method="batch",
              backend="numba", observe=("velocities", "S", "temperature"))
    mix = superstat.simulate(jax.random.PRNGKey(9), superstat.Mixture(*FLUID), **kw)
    mine = superstat.simulate(jax.random.PRNGKey(9), SCENE, n_impurities=50, **kw)
    np.testing.assert_array_equal(mine.velocities, mix.velocities)
    np.testing.assert_array_equal(mine.S, mix.S)
    np.testing.assert_array_equal(mine.log_v0, mix.log_v0)
    np.testing.assert_array_equal(mine.species, mix.species)
    assert mine.impurity_velocities.shape == (2, 2, 50)
    assert mine.log_temperature.shape == (2, 2, 3)


def test_langevin_pools_of_a_passive_species():
    """The Langevin bridge pools the tracers' velocities, every colliding partner's, and
    ``f = g_tb`` by the partner's species (identities: the rows' labels and the gains).

    Kind: bit-identity
    """
    from superstat.langevin.from_collisions import from_collision_run

    run = _run("exact", "numba")
    src = from_collision_run(run, SCENE, tau=1.0, species=3)
    np.testing.assert_array_equal(src.velocities, np.asarray(run.impurity_velocities)
                                  .reshape(-1))
    vel = np.asarray(run.velocities)
    np.testing.assert_array_equal(src.partner_velocities, vel.reshape(-1))
    lab = np.broadcast_to(np.asarray(run.species), vel.shape).reshape(-1)
    g = SCENE.gains
    np.testing.assert_array_equal(src.partner_f, np.where(lab == 1, g[2][0], g[2][1]))


def test_passive_scene_refusals_before_running():
    """What the collision loops cannot run is refused, naming the parameter."""

    @scene_dataclass
    class TwoPassive(Tracer):
        passive = (False, True, True)

        @property
        def fractions(self):
            return (1.0, 0.0, 0.0)

    @scene_dataclass
    class PickedPassive(Tracer):
        @property
        def fractions(self):
            return (0.3, 0.5, 0.2)

    @scene_dataclass
    class ThreeAndTracer(SceneModel):
        r: float

        species = ("1", "2", "3", "tracer")
        passive = (False, False, False, True)
        masses = (1.0, 1.0, 1.0, 1.0)
        fractions = (0.2, 0.3, 0.5, 0.0)

        @property
        def gains(self):
            g = (1.0 + self.r) / 2.0
            return ((g, g, g, 0.0),) * 4

    key = jax.random.PRNGKey(0)
    with pytest.raises(ValueError, match="at most 3 species .*backend='jax'"):
        superstat.simulate(key, ThreeAndTracer(0.5), n_particles=100, n_impurities=10,
                           times=[1.0], method="exact", backend="numba")
    with pytest.raises(ValueError, match="n_impurities"):
        superstat.simulate(key, SCENE, n_particles=100, times=[1.0])
    with pytest.raises(ValueError, match="at most one passive species"):
        superstat.simulate(key, TwoPassive(*FLUID, 2.0, 0.5, 0.9), n_particles=100,
                           n_impurities=10, times=[1.0])
    with pytest.raises(ValueError, match="passive species tracer the fraction 0"):
        superstat.simulate(key, PickedPassive(*FLUID, 2.0, 0.5, 0.9), n_particles=100,
                           n_impurities=10, times=[1.0])
