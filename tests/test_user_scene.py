"""A scene defined outside the package runs through simulate, plan and beck_test.

The scene, :class:`Superelastic`, is a binary mixture of inelastic Maxwell
particles whose unlike contacts release stored energy: like pairs have
restitution ``r < 1``, unlike pairs ``r12`` that may exceed 1 (superelastic
collisions). No built-in scene covers it (:class:`superstat.Mixture` takes
restitutions in [0, 1]). It gives only the scene protocol (docs/scenes.md):
species, masses, fractions and gains; the collision rule, the compiled tables,
the planner's mean-field law, the theory's cooling rate and tail exponent are
all derived from them.

Exact reference: the second moment of the Boltzmann equation (docs/theory.md
§10.2) with ``w_ab = x_b`` gives ``d<v_a^2>/dt = -sum_b B_ab <v_b^2>``,
``B_ab = delta_ab (1 - sum_c x_c (1 - g_ac)^2) - x_b g_ab^2``, written out by
hand below from the gains (not from the library's ``channel_rates``), so
``T_a(t) = m_a [exp(-B t) v0]_a`` with ``v0 = (1/m1, 1/m2)`` (``T0 = 1``).
"""

import functools
import math

import jax
import numpy as np
import pytest
from scipy import linalg, stats

import superstat
from superstat.scenes import SceneModel, scene_dataclass

# The cached run of the scene is shared: one xdist worker
# runs the module (--dist loadgroup in pyproject.toml).
pytestmark = pytest.mark.xdist_group("user_scene")


@scene_dataclass
class Superelastic(SceneModel):
    """Two species (masses ``m1``, ``m2``, fraction ``p`` of species 1); like pairs have
    restitution ``r``, unlike pairs ``r12`` (may exceed 1). Momentum is conserved:
    ``g_ab = (1 + r_ab) m_b / (m_a + m_b)`` (seed Eq. (1))."""

    m1: float
    m2: float
    p: float
    r: float
    r12: float

    species = ("1", "2")

    @property
    def masses(self):
        return (self.m1, self.m2)

    @property
    def fractions(self):
        return (self.p, 1.0 - self.p)

    @property
    def gains(self):
        m = self.m1 + self.m2
        return (((1.0 + self.r) / 2.0, (1.0 + self.r12) * self.m2 / m),
                ((1.0 + self.r12) * self.m1 / m, (1.0 + self.r) / 2.0))


@scene_dataclass
class MixtureCopy(SceneModel):
    """The built-in mixture written as a scene of one's own: the masses and fractions of
    :class:`superstat.Mixture`, and every gain as ``(1 + r_ab) m_b / (m_a + m_b)``, the
    arithmetic of the Mixture's collision rule."""

    m1: float
    m2: float
    p: float
    r11: float
    r22: float
    r12: float

    species = ("1", "2")

    @property
    def masses(self):
        return (self.m1, self.m2)

    @property
    def fractions(self):
        return (self.p, 1.0 - self.p)

    @property
    def gains(self):
        m, r = (self.m1, self.m2), ((self.r11, self.r12), (self.r12, self.r22))
        return tuple(tuple((1.0 + r[a][b]) * m[b] / (m[a] + m[b]) for b in range(2))
                     for a in range(2))


SCENE = Superelastic(m1=1.0, m2=2.0, p=0.5, r=0.5, r12=1.2)


def _rate_matrix(scene):
    """``B`` of ``d<v_a^2>/dt = -B <v^2>``, by hand for two species (see the module docstring)."""
    (g11, g12), (g21, g22) = scene.gains
    x1, x2 = scene.p, 1.0 - scene.p
    return np.array([
        [1.0 - x1 * (1 - g11) ** 2 - x2 * (1 - g12) ** 2 - x1 * g11**2, -x2 * g12**2],
        [-x1 * g21**2, 1.0 - x1 * (1 - g21) ** 2 - x2 * (1 - g22) ** 2 - x2 * g22**2],
    ])


TIMES = [1.0, 3.0]


@functools.lru_cache(maxsize=1)
def _run():
    """E = 32 gases of N = 2000 particles of :data:`SCENE` at t = 1, 3 (exact scheme)."""
    return superstat.simulate(jax.random.PRNGKey(7), SCENE, n_particles=2000, n_ensembles=32,
                              times=TIMES, observe=("velocities", "temperature"))


def _temperatures(scene, t):
    m = np.array(scene.masses)
    return m * (linalg.expm(-_rate_matrix(scene) * t) @ (1.0 / m))


def test_protocol_derives_channels_sizes_and_cooling_rate():
    """Channels, sizes and the theory's cooling rate follow from the four protocol members.

    Exact: ``w_ab = x_b``; ``round(p N)`` particles of species 1 (0.5 * 101 rounds
    half to even, to 50); the cooling rate is the smallest eigenvalue of ``B``
    (to round-off of a 2 x 2 eigenproblem, 1e-12), and the late temperature
    ratio its eigenvector's.
    """
    ch = SCENE.channels()
    assert ch.weight == ((0.5, 0.5), (0.5, 0.5))
    assert ch.g == tuple(tuple(float(g) for g in row) for row in SCENE.gains)
    assert SCENE.sizes(101) == {"1": 50, "2": 51}
    th = superstat.scenes.scene_theory(SCENE)
    ev, vec = np.linalg.eig(_rate_matrix(SCENE))
    j = int(np.argmin(ev))
    assert th["1"].extra["cooling_rate"] == pytest.approx(ev[j], rel=1e-12)
    t_ratio = 2.0 * vec[1, j] / vec[0, j]  # T2/T1 = m2 v2 / (m1 v1)
    assert th["1"].extra["temperature_ratios"]["2"] == pytest.approx(t_ratio, rel=1e-12)
    assert ev[j] > 0  # the gas cools in spite of its superelastic unlike contacts


def test_protocol_theory_reproduces_builtin_tail_exponents():
    """The tail exponent from the channels alone equals the built-in closed forms.

    Mixture: :func:`superstat.theory.mixture_tail_exponent` (bisection to 1e-6 in
    s: rel 1e-5). Impurity: the Kesten root of ``|Q|^s = 1 - s P(1-P)`` for the
    impurity and 3 for the fluid (bisection to 1e-12: rel 1e-8).

    Kind: exact reference
    """
    from superstat.theory.mixture import channel_theory

    mix = superstat.Mixture(1.0, 4.0, 0.5, 0.5, 0.5, 0.5)
    got = channel_theory(MixtureCopy(1.0, 4.0, 0.5, 0.5, 0.5, 0.5))
    want = mix.theory()
    for a in ("1", "2"):
        assert got[a].tail_exponent == pytest.approx(want[a].tail_exponent, rel=1e-5)
    imp = superstat.Impurity(r=0.3, r0=0.9, mass_ratio=5.0)  # Kesten root below 3
    got, want = channel_theory(imp), imp.theory()
    assert want["impurity"].tail_exponent < 3.0
    for a in ("fluid", "impurity"):
        assert got[a].tail_exponent == pytest.approx(want[a].tail_exponent, rel=1e-8)


def test_simulate_cools_as_the_second_moment_equation():
    """Species temperatures of the simulated gas against ``T_a(t) = m_a [exp(-B t) v0]_a``.

    E = 32 independent gases of N = 2000 (exact scheme, default backend); each
    gas gives one ``T_a(t)``, the standard error is the sample's over the 32
    (Student-t, 31 degrees of freedom). Four checks (two species, t = 1 and 3)
    at a two-sided 2.5e-5 each: a false alarm of 1e-4 in total. Finite-N terms
    (centre-of-mass subtraction, pair correlations) are O(1/N) = 5e-4 relative,
    far below the standard error (about 1e-2 relative).
    """
    times = TIMES
    run = _run()
    temps = np.exp(np.asarray(run.log_temperature))  # (E, times, species)
    n_e = temps.shape[0]
    t_max = stats.t.isf(2.5e-5 / 2, n_e - 1)
    for i, t in enumerate(times):
        want = _temperatures(SCENE, t)
        got = temps[:, i, :]
        z = (got.mean(0) - want) / (got.std(0, ddof=1) / math.sqrt(n_e))
        assert np.all(np.abs(z) < t_max), (t, got.mean(0), want, z)


@pytest.mark.parametrize("scheme", [
    superstat.Exact(), pytest.param(superstat.Batch(), marks=pytest.mark.slow)],
    ids=["exact", "batch"])
def test_protocol_copy_of_mixture_runs_as_the_mixture(scheme):
    """A scene of one's own with the Mixture's arithmetic gives the Mixture's run.

    The generic rules against the Mixture's own (default backend: the compiled
    loop for the exact scheme where numba is installed, JAX for the batch
    scheme). The gain and mass tables are equal bit for bit; the runs differ only
    in the order of the renormalisation sums of two differently compiled
    programs, each rescaling exact to ``(2N + 8) u = 4.5e-14`` relative (Higham,
    Sec. 4.2; N = 200, two renormalisations by t = 2) and carried by the linear
    collision maps: a relative tolerance of 1e-12 on every velocity and S.

    Kind: exact reference
    """
    from superstat.collisions.config import make_config
    from superstat.collisions.rules import rules_for

    args = (1.0, 3.0, 0.4, 0.7, 0.6, 0.8)
    builtin, mine = superstat.Mixture(*args), MixtureCopy(*args)
    cfg = make_config(builtin, n_particles=200, method="exact")
    for x, y in zip(rules_for(builtin).compiled_tables(builtin, cfg, 1),
                    rules_for(mine).compiled_tables(mine, cfg, 1), strict=True):
        np.testing.assert_array_equal(x, y)
    kw = dict(n_particles=200, n_ensembles=2, times=[2.0], observe=("velocities", "S"),
              scheme=scheme)
    a = superstat.simulate(jax.random.PRNGKey(3), builtin, **kw)
    b = superstat.simulate(jax.random.PRNGKey(3), mine, **kw)
    np.testing.assert_allclose(b.velocities, a.velocities, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(b.S, a.S, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(a.species, b.species)


def test_langevin_pools_of_user_scene_come_from_its_gains():
    """The Langevin bridge pools species 2's velocities, every partner's, and ``f = g_2b``
    by the partner's species (identities: the rows' labels and the scene's gains).

    Kind: bit-identity
    """
    from superstat.langevin.from_collisions import from_collision_run

    run = _run()
    src = from_collision_run(run, SCENE, tau=1.0, species=2)
    vel = np.asarray(run.velocities)
    lab = np.broadcast_to(np.asarray(run.species), vel.shape).reshape(-1)
    np.testing.assert_array_equal(src.velocities, vel[..., np.asarray(run.species) == 2]
                                  .reshape(-1))
    np.testing.assert_array_equal(src.partner_velocities, vel.reshape(-1))
    g = SCENE.gains
    np.testing.assert_array_equal(src.partner_f, np.where(lab == 1, g[1][0], g[1][1]))
    with pytest.raises(ValueError, match=r"species must be one of the labels \[1, 2\]"):
        from_collision_run(run, SCENE, tau=1.0, species=3)


def test_user_scene_refusals_before_running():
    """An empty species and weights the collision loops cannot realise are refused."""

    @scene_dataclass
    class Assortative(Superelastic):
        def channels(self):
            ch = super().channels()
            return ch._replace(weight=((0.9, 0.1), (0.1, 0.9)))

    with pytest.raises(ValueError, match="w_ab = x_b"):
        superstat.simulate(jax.random.PRNGKey(0), Assortative(1.0, 2.0, 0.5, 0.5, 1.2),
                           n_particles=100, times=[1.0])
    with pytest.raises(ValueError, match="species 1 of Superelastic empty"):
        superstat.simulate(jax.random.PRNGKey(0), Superelastic(1.0, 2.0, 0.001, 0.5, 1.2),
                           n_particles=100, times=[1.0])


@pytest.mark.slow
def test_plan_and_beck_test_of_user_scene():
    """plan and beck_test on the scene of one's own.

    Exact: the planner's mean-field variances (exact scheme) equal
    ``exp(-B t) v0`` (closed-form variances of the cf solver: rel 1e-9), and the
    batch map's equal ``(I - h B)^steps v0`` (the exact recursion, 250 steps of
    h = 0.02: rel 1e-12); the plan of a :class:`MixtureCopy` has the Mixture's
    pseudo-true values (one mean-field law from channels equal to round-off:
    rel 1e-9);
    beck_test follows its plan and analyses every particle of both species.

    Kind: exact reference
    """
    from superstat.planning.species_cf import species_cf

    v0 = 1.0 / np.array(SCENE.masses)
    _, _, var = species_cf(SCENE, 5.0)
    want = linalg.expm(-_rate_matrix(SCENE) * 5.0) @ v0
    assert var[1] / var[0] == pytest.approx(want[1] / want[0], rel=1e-9)
    _, _, var = species_cf(SCENE, 5.0, method="batch", fraction=0.02)
    want = np.linalg.matrix_power(np.eye(2) - 0.02 * _rate_matrix(SCENE), 250) @ v0
    assert var[1] / var[0] == pytest.approx(want[1] / want[0], rel=1e-12)

    settings = dict(n_particles=2000, n_ensembles=4, t=20.0)
    plan = superstat.plan(SCENE, **settings)
    assert plan.species == ("1", "2")
    assert plan.counts == {"1": 1000, "2": 1000}
    args = (1.0, 2.0, 0.5, 0.5, 0.5, 0.5)
    mine = superstat.plan(MixtureCopy(*args), **settings)
    builtin = superstat.plan(superstat.Mixture(*args), **settings)
    for a in ("1", "2"):  # like gains (1 + r) m/(2m) against (1 + r)/2: equal to round-off
        for k in superstat.study.QUANTITIES:
            assert mine.truth[a][k] == pytest.approx(builtin.truth[a][k], rel=1e-9)
            assert mine.expected[a][k] == pytest.approx(builtin.expected[a][k], rel=1e-9)
    # and against the closed-form theory, not another plan: the common tail exponent s of
    # Mixture(*args) (root of rho(K(s)) = 1 - s lambda/2), n_theory = s, sigma = (s + 1)/2
    from superstat import theory as th

    s_exp = float(th.mixture_tail_exponent(*args))
    for a in ("1", "2"):
        d = mine.detail.species[a]
        assert d["tail_exponent"] == pytest.approx(s_exp, rel=1e-9)
        assert d["n_theory"] == pytest.approx(s_exp, rel=1e-9)
        assert d["sigma_theory"] == pytest.approx((s_exp + 1) / 2, rel=1e-9)

    res = superstat.beck_test(SCENE, seed=0, plan=plan, num_samples=200, num_warmup=200)
    d = res.to_dict()
    assert d["scene"] == {"kind": "Superelastic", "m1": 1.0, "m2": 2.0, "p": 0.5, "r": 0.5,
                          "r12": 1.2, "t": 20.0}
    assert res.info.n_velocities == 2000 * 4
    for a in ("1", "2"):
        assert d["species"][a]["n_particles"] == 1000
        assert d["species"][a]["pseudo_true"] == plan.detail.species[a]["truth"]
    assert "Superelastic(m1=1, m2=2, p=0.5, r=0.5, r12=1.2)" in res.table()
