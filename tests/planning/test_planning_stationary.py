"""The stationary limits of the planner's mean-field path, and the exact scheme's floor."""

import pytest

from superstat.planning import stationary as st
from superstat.planning.beck_plan import expected_bias, plan_beck_run, truth

KEYS = ("n_velocities", "n_beta", "sigma_tail")


@pytest.mark.parametrize("f", [0.02, "exact"])
def test_table_between_nodes_matches_recomputation(f):
    # r = 0.125 lies between the nodes 0.1 and 0.15: the spline against a fresh limit
    tab = st.stationary_values(0.125, f)
    fresh, _ = st.path_limit(0.125, f, 0.1)
    for k in KEYS:
        assert abs(tab[k] - fresh[k]) < 2e-4, (k, tab[k], fresh[k])


def test_exact_bias_vanishes_at_long_times():
    # the floor is measured from the same Richardson cf, so the bias goes to 0
    _, b = expected_bias(0.3, 2000.0, method="exact")
    for k in KEYS:
        assert abs(b[k]) < 1e-4, (k, b[k])
    floor = st.exact_floor(0.3)
    assert all(abs(floor[k]) < 3e-3 for k in KEYS)


def test_batch_truth_is_the_limit_of_its_path():
    tv = truth(0.5, method="batch", fraction=0.02)
    far = st.path_values(0.5, 0.02, 3000.0, 0.1)
    for k in KEYS:
        assert abs(tv[k] - far[k]) < 2e-5, (k, tv[k], far[k])
    assert tv["difference"] == pytest.approx(tv["n_velocities"] - 2 * tv["sigma_tail"] + 1)


def test_large_given_settings_get_a_finite_time():
    # 6.4e5 velocities at r = 0: the rule is met near t = 100, not at the grid's end
    p = plan_beck_run(0.0, n_particles=40000, n_ensembles=16)
    assert p.ok and p.t < 400


@pytest.mark.slow
@pytest.mark.parametrize("r", [0.72, 0.915])
def test_table_between_nodes_at_high_r(r):
    for f in (0.02, 0.01, "exact"):
        tab = st.stationary_values(r, f)
        fresh, _ = st.path_limit(r, f, 0.1)
        for k in KEYS:
            assert abs(tab[k] - fresh[k]) < 5e-4, (r, f, k, tab[k], fresh[k])
