"""The planners at the extremes: every case gives a plan that says what it costs and
what it cannot do, or a ValueError naming the parameter, raised before any work.

Table-driven: one table of refusals per planner (each must raise before the
mean-field path is computed, which a sentinel checks), one of valid extremes.
"""

import math

import pytest

from superstat.planning import beck_plan, cf_ode, plan_beck_run
from superstat.planning.species_plan import plan_species_run
from superstat.scenes import Impurity, Mixture, scene_theory


@pytest.fixture
def no_work(monkeypatch):
    """Any computation of a mean-field law fails the test: refusals come first."""

    def refuse(*a, **k):
        raise AssertionError("work started before the refusal")

    monkeypatch.setattr(cf_ode, "law", refuse)
    monkeypatch.setattr(cf_ode, "solve", refuse)
    from superstat.planning import batch_path, species_cf

    monkeypatch.setattr(batch_path, "batch_cf_grid", refuse)
    monkeypatch.setattr(species_cf, "_path", refuse)
    beck_plan._truth_cached.cache_clear()
    yield
    beck_plan._truth_cached.cache_clear()


BECK_REFUSED = [
    (dict(r=0.5, target_points=0), "target_points"),
    (dict(r=0.5, target_points=-10), "target_points"),
    (dict(r=0.5, fraction=0.7), "fraction"),
    (dict(r=0.5, method="batch", fraction=1e-5), "fraction"),
    (dict(r=0.5, method="batch", fraction=1.0), "Gaussian"),
    (dict(r=0.5, budget_s=0.0), "budget_s"),
    (dict(r=0.5, rho=0.0), "rho"),
    (dict(r=1.0), "r"),
]


@pytest.mark.parametrize("kw, match", BECK_REFUSED)
def test_beck_plan_refuses_before_work(kw, match, no_work):
    kw = dict(kw)
    r = kw.pop("r")
    with pytest.raises(ValueError, match=match):
        plan_beck_run(r, **kw)


SPECIES_REFUSED = [
    (Mixture(1.0, 4.0, 1e-6, 0.5, 0.5, 0.5), {}, "p must leave each species"),
    (Mixture(1.0, 4.0, 0.999999, 0.5, 0.5, 0.5), {}, "p must leave each species"),
    (Mixture(1.0, 4.0, 0.5, 0.5, 0.5, 0.5), dict(target_points=0), "target_points"),
    (Mixture(1.0, 4.0, 0.5, 0.5, 0.5, 0.5), dict(n_impurities=5), "n_impurities"),
    (Mixture(1.0, 4.0, 0.5, 0.5, 0.5, 0.5), dict(fraction=0.5), "fraction"),
    (Mixture(1.0, 4.0, 0.5, 1.0, 1.0, 1.0), {}, "elastic"),
    (Impurity(0.5, 0.5, 1e3), {}, "Q_c"),
    (Impurity(0.5, 1.0, 1e-3), {}, "Q_c"),
    (Impurity(1.0, 0.5, 3.0), {}, "r must be < 1"),
    (Impurity(0.5, 0.5, 3.0), dict(budget_s=-1.0), "budget_s"),
]


@pytest.mark.parametrize("scene, kw, match", SPECIES_REFUSED)
def test_species_plan_refuses_before_work(scene, kw, match, no_work):
    with pytest.raises(ValueError, match=match):
        plan_species_run(scene, **kw)


def test_q_c_refusal_names_the_allowed_mass_ratios():
    """Q = (M - r0)/(M + 1) crosses +-Q_c at the stated ends: just inside is accepted by
    the check (the refusal is exactly at |Q| = Q_c, docs/theory.md §4.4)."""
    from superstat.planning.species_plan import _check_scene

    qc = math.sqrt((1 + 0.25) / 2)
    hi = (0.5 + qc) / (1 - qc)
    _check_scene(Impurity(0.5, 0.5, hi * (1 - 1e-9)), None)
    with pytest.raises(ValueError, match=f"{hi:.6g}"):
        _check_scene(Impurity(0.5, 0.5, hi * (1 + 1e-9)), None)


def test_infinite_tail_amplitude_gets_a_note():
    """Impurity(0.5, 0.5, 6): 1 - Q^3 - 3P(1-P) < 0, so the c^-4 amplitude is infinite and
    the impurity's own tail (s < 3) rules; the note says so."""
    th = scene_theory(Impurity(0.5, 0.5, 6.0))["impurity"]
    assert th.extra["tail_amplitude"] == math.inf
    assert th.tail_exponent < 3.0
    assert "tail_amplitude = inf" in th.note


def test_beck_plan_over_budget_says_what_it_needs():
    """r = 0.5, 8 x 5000 particles, a budget of 1e-6 s and a given t = 1e5: plans that
    state their cost and the settings the rule needs."""
    p = plan_beck_run(0.5, n_particles=5000, n_ensembles=8, budget_s=1e-6)
    assert not p.within_budget and not p.ok
    assert any("exceeds budget_s" in s and f"t = {p.t:.4g}" in s for s in p.problems)
    p = plan_beck_run(0.5, n_particles=5000, n_ensembles=8, t=1e5)
    assert p.t == 1e5 and not p.within_budget


@pytest.mark.slow
def test_beck_plan_extremes_of_t_and_rho():
    """t = 1e-3 (a near-Gaussian law: huge but finite pseudo-true values) and rho = 1e-6
    (a rule below the path's numerical accuracy) each give a plan that says so."""
    p = plan_beck_run(0.5, t=1e-3)
    assert p.t == 1e-3 and not p.ok
    assert all(math.isfinite(p.expected[k]) and p.expected[k] > 100
               for k in ("n_velocities", "n_beta", "sigma_tail"))
    p = plan_beck_run(0.5, rho=1e-6)
    assert any("numerical accuracy" in s for s in p.problems)


@pytest.mark.slow
@pytest.mark.parametrize("r", [0.0, 1e-6, 0.5, 0.9, 0.95, 0.97, 0.99, 0.995, 0.999])
def test_every_r_gets_a_plan_that_meets_or_states_its_rule(r):
    """Every r in [0, 1): a plan whose time meets the bias rule, or whose problems say
    that the budget (with the cost) or the time grid does not reach it: the budget is
    named exactly when the plan is over it, and where the grid reaches the rule the
    planned t meets it and the budget is the only problem."""
    p = plan_beck_run(r)
    if p.ok:
        sd = p.sd
        assert all(abs(p.bias_time[k]) <= 0.2 * sd[k] for k in beck_plan.QUANTITIES)
    else:
        budget = [s for s in p.problems if "exceeds budget_s" in s]
        grid = [s for s in p.problems if "cannot be met by t =" in s]
        assert bool(budget) == (not p.within_budget), p.problems
        assert budget or grid, p.problems
        if not grid:  # the rule is met at the planned t; only its cost is refused
            assert p.problems == budget, p.problems
            assert all(abs(p.bias_time[k]) <= 0.2 * p.sd[k] for k in beck_plan.QUANTITIES)


@pytest.mark.slow
@pytest.mark.parametrize("r", [0.97, 0.99, 0.999])
def test_batch_scheme_beyond_the_table_gets_a_plan(r):
    """Beyond the stationary table (r > 0.95) the batch scheme is planned: its truth is
    the batch map's fixed point (not the exact scheme's 3, 3, 2), and the plan meets its
    rule or says why not."""
    from superstat.planning import stationary

    p = plan_beck_run(r, method="batch", n_particles=10000, n_ensembles=8)
    fixed = stationary._values_of(stationary.batch_fixed_point(r, 0.02), 0.1)
    for k in ("n_velocities", "n_beta", "sigma_tail"):
        assert p.truth[k] == pytest.approx(fixed[k], abs=1e-12)
    assert abs(p.truth["n_velocities"] - 3.0) > 1e-3  # the scheme's own law
    # the sizes are given, so the planned t is where the rule is met (or the grid's end,
    # which the plan then names); what can stop the plan is the cost alone
    grid = any("cannot be met by t =" in s for s in p.problems)
    if not grid:
        assert all(abs(p.bias_time[k]) <= 0.2 * p.sd[k] for k in beck_plan.QUANTITIES)
    if not p.ok:
        assert not p.within_budget, p.problems
        budget = [s for s in p.problems if "exceeds budget_s" in s]
        assert len(budget) == 1 and (grid or p.problems == budget), p.problems


@pytest.mark.slow
@pytest.mark.xdist_group("appendix_b_plan")  # one worker plans the scene for the group
def test_appendix_b_mixture_states_its_cost():
    """Mixture(1, 1000, 1/2, 0.95, 0.95, 0.95): the late-time state is located on the
    continuous-time path (no budget on the planner's own work), and a plan at the JAX
    rate within 40 s is impossible: the plan says so before any simulation."""
    p = plan_species_run(Mixture(1.0, 1000.0, 0.5, 0.95, 0.95, 0.95))
    assert p.stationary_converged
    assert not p.within_budget
    assert any("exceeds budget_s" in s for s in p.problems)


def test_heavy_impurity_is_refused_by_the_species_law(no_work):
    """Impurity(0.5, 0.5, 10): Q = 0.864 > Q_c = 0.791, the impurity heats up relative to
    the fluid without bound (docs/theory.md §4.4); the species law refuses it before
    integrating (formerly an overflow deep in the Student-t fit)."""
    from superstat.planning.species_plan import pseudo_true_species

    with pytest.raises(ValueError, match="Q_c"):
        pseudo_true_species(Impurity(0.5, 0.5, 10.0), 200.0)
