"""The Beck-test planner: settings from the theory, and its warnings."""

import pytest

from superstat.planning import plan_beck_run
from superstat.planning.beck_plan import MIN_PARTICLES, QUANTITIES


def test_default_plan_meets_its_rule():
    """r = 0.5, nothing given: 8 ensembles, N, t chosen, and every expected
    bias within 0.2 of its expected posterior sd (the rule it promises)."""
    p = plan_beck_run(0.5)
    assert p.ok, p.problems
    assert set(p.chosen) == {"n_ensembles", "n_particles", "t"}
    assert p.n_ensembles == 8 and p.n_particles >= MIN_PARTICLES
    for k in QUANTITIES:
        assert abs(p.bias_time[k]) <= 0.2 * p.sd[k]
        assert p.bias[k] == pytest.approx(p.bias_time[k] + p.bias_finite_n[k])
    assert p.truth == {"n_velocities": 3.0, "n_beta": 3.0, "sigma_tail": 2.0, "difference": 0.0}


def test_given_short_time_is_flagged():
    """t = 10 at r = 0.5 is far from the scaling state (n from beta 3.5 there):
    the plan keeps the user's t and says which quantities are biased."""
    p = plan_beck_run(0.5, t=10.0, n_particles=5000, n_ensembles=16)
    assert not p.ok and p.problems
    assert p.t == 10.0 and p.chosen == ()
    assert p.bias_time["n_beta"] > 0.2 * p.sd["n_beta"]


def test_more_data_needs_more_time():
    """Given 16 x 40000 particles, the planned time is longer than for 16 x 5000
    (the bias must be small against a narrower interval)."""
    small = plan_beck_run(0.5, n_particles=5000, n_ensembles=16)
    big = plan_beck_run(0.5, n_particles=40000, n_ensembles=16)
    assert big.t > small.t and big.ok


@pytest.mark.parametrize("kw, name", [({"r": 1.0}, "r"), ({"r": -0.1}, "r"),
                                      ({"r": 0.5, "t": -1.0}, "t"),
                                      ({"r": 0.5, "n_particles": 1}, "n_particles"),
                                      ({"r": 0.5, "q": 1.5}, "q")])
def test_bad_input_names_the_parameter(kw, name):
    r = kw.pop("r")
    with pytest.raises(ValueError, match=name):
        plan_beck_run(r, **kw)
