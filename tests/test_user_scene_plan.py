"""A one-species scene defined outside the package: planned, simulated and Beck-tested.

The scene, :class:`Grains`, is a gas of one species of particles of mass ``m``
(not the unit mass of :class:`superstat.PureGas`) with restitution ``e``:
momentum conservation gives the gain ``g = (1 + e) m/(m + m)`` (seed Eq. (1),
Eq. (5)). It gives only the scene protocol (docs/scenes.md). For one species
every collision has this one gain and the mass cancels, so the mean-field law
is the pure gas's of restitution ``r = 2 g - 1``
(:func:`superstat.planning.beck_plan.pure_gas_of`): ``superstat.plan`` plans it
as that pure gas and ``superstat.beck_test`` simulates the scene itself.

Exact references: the plan's settings and values equal the pure gas's (one
planner, one input); the run of the scene is the pure gas's run (same key)
divided by ``sqrt(m)`` (the draws start with ``<v^2> = 1/m`` and every collision
is linear in the velocities), so its scale-free Beck fits give the pure gas's
answer.
"""

import dataclasses
import functools
import math

import jax
import numpy as np
import pytest
from scipy import stats

import superstat
from superstat.planning.beck_plan import pure_gas_of
from superstat.scenes import SceneModel, scene_dataclass
from superstat.study import QUANTITIES

# The cached Beck test of the scene is shared: one xdist worker
# runs the module (--dist loadgroup in pyproject.toml).
pytestmark = pytest.mark.xdist_group("user_scene_plan")


@scene_dataclass
class Grains(SceneModel):
    """One species of mass ``m`` and restitution ``e``: ``g = (1 + e) m/(m + m)``."""

    m: float
    e: float

    species = ("grain",)

    @property
    def masses(self):
        return (self.m,)

    @property
    def fractions(self):
        return (1.0,)

    @property
    def gains(self):
        return (((1.0 + self.e) * self.m / (self.m + self.m),),)


@scene_dataclass
class Gained(SceneModel):
    """One species of unit mass given directly by its gain ``g`` (any value, to be refused)."""

    g: float

    species = ("gas",)

    @property
    def masses(self):
        return (1.0,)

    @property
    def fractions(self):
        return (1.0,)

    @property
    def gains(self):
        return ((self.g,),)


SCENE = Grains(m=2.0, e=0.5)  # g = 1.5 * 2 / 4 = 0.75 exactly: PureGas(r = 0.5)
SMALL = dict(n_particles=1000, n_ensembles=4)
FIELDS = ("scheme", "n_particles", "n_ensembles", "n_impurities", "t", "q", "backend", "chosen",
          "ok", "problems", "notes", "predicted_seconds", "within_budget")
PER_SPECIES = ("truth", "expected", "bias", "bias_time", "bias_finite_n", "sd", "counts")


def _same_plan(mine, gas):
    """Every setting and value of the plan of :data:`SCENE` equals the pure gas's, exactly."""
    for f in FIELDS:
        assert getattr(mine, f) == getattr(gas, f), f
    for f in PER_SPECIES:
        assert getattr(mine, f) == {"grain": getattr(gas, f)["gas"]}, f
    assert mine.detail == gas.detail  # the planner's full record: one call, one input


def _plan_against_theory(p):
    """The plan's values from the theory directly, not from another plan: the late-time
    truth is Eq. (2)'s n = 3, sigma = 2 (exact scheme, r = 2 g - 1 = 0.5 from the scene's
    gain); the value at the plan's t is the mean-field law's projection
    (superstat.planning.estimands.pseudo_true at r = 0.5), to the path's stated accuracy
    (PATH_ACCURACY, 3e-4: the planner refines the path, this call does not); the posterior
    sd is the i.i.d. Fisher sd over sqrt(N E) (sqrt(q N E) for the tail); and the planned
    t meets the bias rule (|bias| <= 0.2 sd) with these values."""
    from superstat.planning import estimands as es
    from superstat.planning.beck_plan import PATH_ACCURACY

    (g,), = SCENE.gains
    r = 2 * g - 1
    assert r == 0.5
    truth = {"n_velocities": 3.0, "n_beta": 3.0, "sigma_tail": 2.0}
    e = es.pseudo_true(r, p.t, q=p.q)
    f = es.fisher_sd(p.q)
    npts = p.n_particles * p.n_ensembles
    for k in QUANTITIES:
        assert p.truth["grain"][k] == pytest.approx(truth[k], abs=1e-3)
        assert abs(p.expected["grain"][k] - getattr(e, k)) <= PATH_ACCURACY, k
        sd = f[k] / math.sqrt(npts * (p.q if k == "sigma_tail" else 1.0))
        assert p.sd["grain"][k] == pytest.approx(sd, rel=1e-12)
        if "t" in p.chosen:
            assert abs(getattr(e, k) - truth[k]) <= 0.2 * sd + PATH_ACCURACY + 1e-3, k


@pytest.mark.parametrize("kw", [dict(SMALL, t=20.0), {}], ids=["given", "planned"])
def test_plan_is_the_pure_gas_plan_of_the_same_gain(kw):
    """``plan(Grains(m=2, e=0.5))`` has the settings and values of ``plan(PureGas(0.5))``
    (the gain 0.75 is exact in binary, so ``2 g - 1 = 0.5`` exactly), for given settings
    and for settings the planner chooses (E, N and t), and it says which scene it is.

    Kind: exact reference
    """
    mine = superstat.plan(SCENE, **kw)
    gas = superstat.plan(superstat.PureGas(0.5), **kw)
    _same_plan(mine, gas)
    _plan_against_theory(mine)
    assert mine.scene == SCENE and mine.species == ("grain",)
    assert mine.planned_as == superstat.PureGas(0.5) and gas.planned_as is None
    d = mine.to_dict()
    assert d["scene"] == {"kind": "Grains", "m": 2.0, "e": 0.5}
    assert d["planned_as"] == {"kind": "PureGas", "r": 0.5}
    assert "planned_as" not in gas.to_dict()
    assert mine.table().startswith("Grains(m=2, e=0.5), exact scheme")
    assert "planned as PureGas(r=0.5): one species of gain g = 0.75" in mine.table()


@pytest.mark.slow
def test_batch_plan_is_the_pure_gas_plan():
    """The batch scheme's plan of the scene is the pure gas's too (its own stationary truth).

    Kind: exact reference
    """
    kw = dict(SMALL, t=20.0, scheme=superstat.Batch())
    scene = Grains(3.0, 0.3)
    gas_scene = superstat.PureGas(2.0 * scene.gains[0][0] - 1.0)
    mine, gas = superstat.plan(scene, **kw), superstat.plan(gas_scene, **kw)
    assert mine.planned_as == gas_scene
    _same_plan(mine, gas)
    assert mine.truth["grain"]["n_velocities"] != 3.0  # the batch law's own value


@pytest.fixture
def no_work(monkeypatch):
    """Any call of a planner, a mean-field law or a simulation fails the test: refusals first."""
    import superstat.collisions as col
    from superstat.planning import beck_plan, cf_ode, species_plan

    def refuse(*a, **k):
        raise AssertionError("work started before the refusal")

    for mod, name in ((beck_plan, "plan_beck_run"), (species_plan, "plan_species_run"),
                      (cf_ode, "law"), (cf_ode, "solve"), (col, "simulate")):
        monkeypatch.setattr(mod, name, refuse)


@pytest.mark.parametrize("g", [0.4999, 0.25, 1.0, 1.2, -0.5, float("nan"), float("inf")])
def test_gain_outside_the_planned_range_is_refused_before_work(g, no_work):
    """A gain outside ``[1/2, 1)`` (restitution ``r = 2 g - 1`` outside ``[0, 1)``) is refused
    by ``plan`` and ``beck_test`` naming the gain and the range, before anything is computed."""
    msg = r"gains\[0\]\[0\] \(the gain g of Gained's one species\) must be in \[0\.5, 1\)"
    with pytest.raises(ValueError, match=msg):
        superstat.plan(Gained(g), **SMALL)
    with pytest.raises(ValueError, match=msg):
        superstat.beck_test(Gained(g), **SMALL)


def test_other_bad_one_species_scenes_are_refused_before_work(no_work):
    """A one-element sweep is a number; a longer one, ``n_impurities``, a passive species and a
    fraction other than 1 are refused naming what is wrong."""
    assert pure_gas_of(Gained([0.75])) == superstat.PureGas(0.5)
    with pytest.raises(ValueError, match=r"gains\[0\]\[0\] of a Gained must be one number"):
        superstat.plan(Gained([0.75, 0.8]), **SMALL)
    with pytest.raises(ValueError, match="n_impurities applies only to an Impurity scene"):
        superstat.plan(SCENE, n_impurities=10, **SMALL)

    @scene_dataclass
    class Passive(Gained):
        passive = (True,)

    with pytest.raises(ValueError, match="must not be passive"):
        superstat.plan(Passive(0.75), **SMALL)

    @scene_dataclass
    class Half(Gained):
        @property
        def fractions(self):
            return (0.5,)

    with pytest.raises(ValueError, match=r"fractions of a one-species scene must be \(1,\)"):
        superstat.plan(Half(0.75), **SMALL)


@functools.lru_cache(maxsize=1)
def _result():
    """The Beck test of :data:`SCENE` at 4 x 1000 particles, the planned t (exact scheme)."""
    plan = superstat.plan(SCENE, **SMALL)
    return superstat.beck_test(SCENE, seed=3, plan=plan, num_samples=400, num_warmup=200)


@pytest.mark.slow
def test_beck_test_of_the_scene_covers_the_truth():
    """beck_test simulates the scene itself, fits its one species as the pure gas and covers
    the plan's values.

    Statistical check at a false-alarm rate of 1e-4: for each of the three quantities the
    posterior mean must lie within ``z = 4.15`` posterior sd (two-sided 3.3e-5 each,
    Bonferroni over three) of the truth plus the plan's expected bias (finite time and the
    measured finite-N law), the sd read off the 95% interval as its width over
    ``2 x 1.96``. The posterior's calibration is measured in benchmarks/calibration.md.
    """
    res = _result()
    plan = res.plan
    assert res.species == ("grain",) and res.info.n_velocities == 4 * 1000
    d = res.to_dict()
    assert d["scene"] == {"kind": "Grains", "m": 2.0, "e": 0.5, "t": plan.t,
                          "planned_as": {"kind": "PureGas", "r": 0.5}}
    assert "planned as PureGas(r=0.5)" in res.table()
    z = stats.norm.isf(1e-4 / 3 / 2)
    summ = res.summary()["grain"]
    for k in QUANTITIES:
        lo, hi = summ[k]["hdi95"]
        sd = (hi - lo) / (2 * 1.96)
        centre = plan.truth["grain"][k] + plan.bias["grain"][k]
        assert abs(summ[k]["mean"] - centre) < z * sd, (k, summ[k], centre, sd)


@pytest.mark.slow
def test_run_and_beck_test_are_the_pure_gas_scaled():
    """The scene's run is the pure gas's run (same key) over ``sqrt(m)``, and its Beck test
    gives the pure gas's intervals.

    Exact: velocities ``v_scene sqrt(m) = v_gas`` and ``S_scene m = S_gas`` to rel 1e-10
    (the same collisions on the generic rule and the pure gas's, each step's round-off
    ``u = 1.1e-16`` carried by contracting linear maps: observed 3e-13); with 4 ensembles
    the fits are the two-stage ones, whose per-ensemble maximum likelihood has the scale
    free (the Student-t and tail scales, beta's ``beta0``) and whose population posterior
    reads only the per-ensemble shapes, so the posterior means and intervals agree to the
    optimiser's tolerance, far inside rel 1e-6 (observed 1e-14).

    Kind: exact reference
    """
    kw = dict(n_particles=500, n_ensembles=2, times=[5.0], observe=("velocities", "S"))
    a = superstat.simulate(jax.random.PRNGKey(11), superstat.PureGas(0.5), **kw)
    b = superstat.simulate(jax.random.PRNGKey(11), SCENE, **kw)
    np.testing.assert_allclose(np.asarray(b.velocities) * math.sqrt(2.0),
                               np.asarray(a.velocities), rtol=1e-10, atol=0)
    np.testing.assert_allclose(np.asarray(b.S) * 2.0, np.asarray(a.S), rtol=1e-10, atol=0)

    mine = _result()
    plan = superstat.plan(superstat.PureGas(0.5), **SMALL)
    gas = superstat.beck_test(superstat.PureGas(0.5), seed=3, plan=plan, num_samples=400,
                              num_warmup=200)
    sm, sg = mine.summary()["grain"], gas.summary()["gas"]
    for k in QUANTITIES:
        assert sm[k]["mean"] == pytest.approx(sg[k]["mean"], rel=1e-6)
        np.testing.assert_allclose(sm[k]["hdi95"], sg[k]["hdi95"], rtol=1e-6)
    dm, dg = mine.to_dict(), gas.to_dict()
    assert dm["truth"] == dg["truth"] and dm["expected_bias"] == dg["expected_bias"]
    assert [k for k in dm if k != "scene"] == [k for k in dg if k != "scene"]
    assert dataclasses.replace(mine.plan, scene=gas.plan.scene, planned_as=None,
                               truth=gas.plan.truth, expected=gas.plan.expected,
                               bias=gas.plan.bias, bias_time=gas.plan.bias_time,
                               bias_finite_n=gas.plan.bias_finite_n, sd=gas.plan.sd,
                               counts=gas.plan.counts) == gas.plan


@scene_dataclass
class Three(SceneModel):
    """Three species of masses 1, 2, 4 (fractions 0.5, 0.3, 0.2), one restitution ``e`` for
    every pair: ``g_ab = (1 + e) m_b/(m_a + m_b)``."""

    e: float

    species = ("1", "2", "3")

    @property
    def masses(self):
        return (1.0, 2.0, 4.0)

    @property
    def fractions(self):
        return (0.5, 0.3, 0.2)

    @property
    def gains(self):
        m = self.masses
        return tuple(tuple((1.0 + self.e) * m[b] / (m[a] + m[b]) for b in range(3))
                     for a in range(3))


def _stand_in(scene):
    """What the measured quantities read of a plan: the scene and each species' theory."""
    from types import SimpleNamespace

    th = superstat.scenes.scene_theory(scene)
    return SimpleNamespace(scene=scene, species={a: {"extra": d.extra} for a, d in th.items()})


def test_measured_temperature_ratios_come_from_the_protocol():
    """Every colliding species' ``log(T_1/T_b)`` against the channels' late state, for a scene
    of one's own of three species; the Mixture's from its closed form.

    Exact: the measured value is ``mean_e log(m_1 <c_1^2>_e / (m_b <c_b^2>_e))`` over the
    ensembles, written out here (rel 1e-12); the theory is the eigenvector of the smallest
    eigenvalue of ``B_ab = delta_ab (1 - sum_c x_c (1 - g_ac)^2) - x_b g_ab^2`` (written out
    here from the gains: a 3 x 3 eigenproblem, rel 1e-10), ``T_a = m_a v_a``; the Mixture's
    ratio is its closed form ``temperature_ratio_T1_over_T2`` bit for bit, and the channels'
    equals it to rel 1e-10.

    Kind: exact reference
    """
    from superstat.inference.species import _measured, temperature_ratio_theory
    from superstat.theory.mixture import channel_theory

    scene = Three(0.6)
    g, x, m = np.array(scene.gains), np.array(scene.fractions), np.array(scene.masses)
    B = np.diag(1.0 - ((1.0 - g) ** 2 * x[None, :]).sum(1)) - x[None, :] * g**2
    ev, vec = np.linalg.eig(B)
    temps = m * np.abs(vec[:, int(np.argmin(ev.real))].real)
    rng = np.random.default_rng(5)
    arrays = {a: (rng.normal(0.0, 1.0 / math.sqrt(m[i]), (3, 50)), None)
              for i, a in enumerate(scene.species)}
    run = type("Run", (), {"scene": scene})()
    got = _measured(run, arrays, _stand_in(scene))
    assert list(got) == [f"log_T1_over_T{b}{s}" for b in ("2", "3") for s in ("", "_se", "_theory")]
    c1 = arrays["1"][0]
    for i, b in ((1, "2"), (2, "3")):
        cb = arrays[b][0]
        per = np.log(m[0] * (c1**2).mean(1) / (m[i] * (cb**2).mean(1)))
        assert got[f"log_T1_over_T{b}"] == pytest.approx(per.mean(), rel=1e-12)
        assert got[f"log_T1_over_T{b}_se"] == pytest.approx(per.std(ddof=1) / math.sqrt(3),
                                                           rel=1e-12)
        assert got[f"log_T1_over_T{b}_theory"] == pytest.approx(math.log(temps[0] / temps[i]),
                                                               rel=1e-10)

    mix = superstat.Mixture(1.0, 4.0, 0.5, 0.5, 0.7, 0.6)
    plan = _stand_in(mix)
    want = plan.species["1"]["extra"]["temperature_ratio_T1_over_T2"]
    assert temperature_ratio_theory(plan, "1", "2") == want
    ratios = channel_theory(mix)["1"].extra["temperature_ratios"]
    assert ratios["1"] / ratios["2"] == pytest.approx(want, rel=1e-10)
