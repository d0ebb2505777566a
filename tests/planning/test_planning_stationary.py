"""The stationary limits of the planner's mean-field path, and the exact scheme's floor.

Deterministic numerics. The tolerances come from the stated accuracy of each
step: a table entry is the path's value once it moves by less than
``TOL = 1e-5`` over a doubling of t (so, with at least halving moves, within
``TOL`` of the limit); the cubic spline in r has an error of fourth order in
the node spacing, which the tests estimate from the table itself (the spline
through every other node, evaluated at the omitted nodes, errs 2^4 = 16 times
more than the spline through all of them).
"""

import math

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from superstat.planning import _stationary_table as tab
from superstat.planning import stationary as st
from superstat.planning.beck_plan import (
    _T_GRID,
    QUANTITIES,
    _sd,
    expected_bias,
    plan_beck_run,
    truth,
)

KEYS = ("n_velocities", "n_beta", "sigma_tail")
TOL = 1e-5


def spline_error_bound(f, j, r_lo, r_hi):
    """Bound on the full-table spline's error for column j of fraction f on [r_lo, r_hi]:
    the leave-every-other-node error divided by 16, times 4 for safety in the ratio."""
    rs = np.asarray(tab.R)
    v = np.asarray(tab.VALUES[f])[:, j]
    even = CubicSpline(rs[::2], v[::2])
    odd = np.arange(1, rs.size - 1, 2)
    sel = odd[(rs[odd] >= r_lo - 0.1) & (rs[odd] <= r_hi + 0.1)]
    return 4.0 * float(np.max(np.abs(even(rs[sel]) - v[sel]))) / 16.0


def test_table_between_nodes_matches_recomputation():
    """r = 0.125 lies between the nodes 0.1 and 0.15 (batch map, f = 0.02): the spline
    against a fresh limit, within both limits' TOL plus the spline's error bound."""
    tabv = st.stationary_values(0.125, 0.02)
    fresh, _ = st.path_limit(0.125, 0.02, 0.1)
    for j, k in enumerate(KEYS):
        bound = 2 * TOL + spline_error_bound(0.02, j, 0.1, 0.15)
        assert abs(tabv[k] - fresh[k]) < bound, (k, tabv[k], fresh[k], bound)


def test_exact_bias_vanishes_at_long_times():
    """The exact scheme's bias is measured from Eq. (2)'s own values on the grid (not from
    the path), so it vanishes only if the continuous-time path reaches Eq. (2). At
    r = 0.3 and t = 2e5 (80 e-folding times 8/(1 - r^2)^2 of the slowest mode) the cf
    is within 1e-6 of Eq. (2) (tests/planning/test_cf_ode.py); through the functionals
    (sensitivity below 10 per unit of max|dG|, their optimiser tolerances 1e-7 in log n
    and 1e-9 in log(sigma - 1/2)) that leaves below 1e-5 in each value."""
    _, b = expected_bias(0.3, 2.0e5, method="exact")
    for k in KEYS:
        assert abs(b[k]) < 1e-5, (k, b[k])
    # the floor itself is the quadrature error of the functionals at Eq. (2), the same
    # at every r (tests/planning/test_planning_estimands.py: within 1e-3 of 3, 3, 2)
    floor = st.exact_floor(0.3)
    assert floor == st.exact_floor(0.9)
    assert all(abs(floor[k]) < 1e-3 for k in KEYS)


def test_batch_truth_is_the_limit_of_its_path():
    """r = 0.5 is a node (no spline error) and the path at t = 3000 is past the table's
    stopping time (1070 at r = 0.5): the two differ by at most the table's TOL plus
    the remaining movement of the path, below TOL: bound 2 TOL."""
    tv = truth(0.5, method="batch", fraction=0.02)
    far = st.path_values(0.5, 0.02, 3000.0, 0.1)
    for k in KEYS:
        assert abs(tv[k] - far[k]) < 2 * TOL, (k, tv[k], far[k])
    assert tv["difference"] == pytest.approx(tv["n_velocities"] - 2 * tv["sigma_tail"] + 1)


def test_large_given_settings_get_the_shortest_time_meeting_the_rule():
    """6.4e5 velocities at r = 0: the planned t meets the rule and the grid time below it
    does not (the search returns the shortest grid time, not the grid's end)."""
    p = plan_beck_run(0.0, n_particles=40000, n_ensembles=16)
    assert p.ok and p.within_budget
    sd = _sd(40000 * 16, p.q)
    i = _T_GRID.index(p.t)
    assert i > 0
    _, below = expected_bias(0.0, _T_GRID[i - 1], method="exact")
    assert any(abs(below[k]) > 0.2 * sd[k] for k in QUANTITIES)
    assert all(abs(p.bias_time[k]) <= 0.2 * sd[k] for k in QUANTITIES)
    assert math.isfinite(p.predicted_seconds)


@pytest.mark.slow
@pytest.mark.parametrize("r", [0.72, 0.915])
def test_table_between_nodes_at_high_r(r):
    lo = max(x for x in tab.R if x <= r)
    hi = min(x for x in tab.R if x >= r)
    for f in (0.02, 0.01):
        tabv = st.stationary_values(r, f)
        fresh, _ = st.path_limit(r, f, 0.1)
        for j, k in enumerate(KEYS):
            bound = 2 * TOL + spline_error_bound(f, j, lo, hi)
            assert abs(tabv[k] - fresh[k]) < bound, (r, f, k, tabv[k], fresh[k], bound)


@pytest.mark.slow
def test_batch_fixed_point_is_the_limit_of_its_path():
    """Newton's fixed point of the batch map (unbalanced, as the iteration) against the
    table's limit of the iteration at a node (r = 0.9, f = 0.02; no spline error):
    within the table's TOL."""
    fixed = st._values_of(st.batch_fixed_point(0.9, 0.02, balanced=False), 0.1)
    tabv = st.stationary_values(0.9, 0.02)
    for k in KEYS:
        assert abs(fixed[k] - tabv[k]) < TOL, (k, fixed[k], tabv[k])


@pytest.mark.slow
def test_continuous_time_bias_stands_in_for_the_batch_path(monkeypatch):
    """Beyond the table the batch plan takes the continuous-time path's finite-time bias
    (beck_plan.BATCH_R_MAX). At the table's end (r = 0.95, 8e4 points), where the batch
    map's own path also runs, the stand-in's plan (BATCH_R_MAX lowered below 0.95) and
    the batch path's plan pick times at most one grid step (a factor 2^(1/4)) apart."""
    from superstat.planning import beck_plan

    own = plan_beck_run(0.95, method="batch", n_particles=10000, n_ensembles=8)
    monkeypatch.setattr(beck_plan, "BATCH_R_MAX", 0.9)
    stand_in = plan_beck_run(0.95, method="batch", n_particles=10000, n_ensembles=8)
    assert stand_in.truth == own.truth
    assert abs(_T_GRID.index(stand_in.t) - _T_GRID.index(own.t)) <= 1, (stand_in.t, own.t)
