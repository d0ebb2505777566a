"""The measured finite-N calibration of the species intervals.

:mod:`superstat.planning.species_calibration`.

Exact checks (no sampling, so no false-alarm rate to state): the interval's formula, the
key a plan is looked up by, the species analysis's use of it, and that the table in the
code holds what benchmarks/species_replicas.py measured (its json).
"""

from __future__ import annotations

import json
import math
import os
import types

import numpy as np
import pytest
from scipy import stats

from superstat.planning import species_calibration as sc
from superstat.scenes import Mixture

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
JSON = os.path.join(ROOT, "benchmarks", "species_replicas.json")
APPENDIX_B = Mixture(1.0, 1000.0, 0.5, 0.95, 0.95, 0.95)


@pytest.mark.parametrize("dof", [1, 7, 31])
def test_interval_is_the_moved_student_t(dof):
    """``(y - b) -+ t_dof sqrt(se^2 + s_b^2)``; with no shift, the fit's own interval."""
    q = stats.t.ppf(0.975, dof)
    lo, hi = sc.calibrated_interval(1.2, 0.1, dof)
    assert (lo, hi) == pytest.approx((1.2 - q * 0.1, 1.2 + q * 0.1), rel=1e-12)
    lo, hi = sc.calibrated_interval(1.2, 0.1, dof, shift=0.3, shift_se=0.05)
    h = q * math.hypot(0.1, 0.05)
    assert (lo, hi) == pytest.approx((0.9 - h, 0.9 + h), rel=1e-12)


def _settings(**kw):
    base = dict(scene=APPENDIX_B, method="exact", n_particles=10000, n_impurities=0,
                n_ensembles=8, t=17221.6, q=0.1)
    base.update(kw)
    return types.SimpleNamespace(**base)


def test_calibration_applies_only_to_the_measured_settings():
    """The planner's settings of the Appendix B scene find the entry; any other scene,
    scheme, size, time or tail fraction finds none."""
    assert sc.calibration_for(_settings()) is not None
    for change in (dict(scene=Mixture(1.0, 100.0, 0.5, 0.95, 0.95, 0.95)),
                   dict(method="batch"), dict(n_particles=20000), dict(n_ensembles=16),
                   dict(t=2.0 * 17221.6), dict(q=0.2)):
        assert sc.calibration_for(_settings(**change)) is None, change


def test_table_holds_what_the_replicas_measured():
    """REPLICA_CALIBRATION equals the mean and standard error of ``y - log(pseudo-true)``
    over the replicas stored by benchmarks/species_replicas.py, to the table's 4 digits."""
    with open(JSON) as fh:
        data = json.load(fh)
    key = tuple(data["key"][:1]) + (tuple(data["key"][1]),) + tuple(data["key"][2:])
    entry = sc.REPLICA_CALIBRATION[key]
    reps = list(data["replicas"].values())
    assert entry["replicas"] == len(reps)
    for a, d in entry["species"].items():
        for k, (b, b_se) in d.items():
            y = np.array([r[a][k][0] for r in reps])
            target = math.log(data["pseudo_true"][a][k] - sc.OFFSET[k])
            assert b == pytest.approx(np.mean(y) - target, abs=6e-5)
            assert b_se == pytest.approx(np.std(y, ddof=1) / math.sqrt(y.size), abs=6e-5)


def _fake_result(estimates, se_log):
    fits = {k: types.SimpleNamespace(info={"joint": {"estimate": estimates[k],
                                                     "se_log": se_log}})
            for k in estimates}
    return types.SimpleNamespace(fits=fits)


def test_species_analysis_moves_the_joint_intervals():
    """``species._calibrated`` moves each joint fit by its shift on the fit's log scale
    (``log(sigma - 1/2)`` for sigma) and gives nothing for fits of another method."""
    from superstat.inference.species import _calibrated

    est = {"n_velocities": 10.0, "n_beta": 13.0, "sigma_tail": 4.0}
    shifts = {"n_velocities": (0.1, 0.02), "n_beta": (0.0, 0.01), "sigma_tail": (0.2, 0.03)}
    cal = {"shift_log": shifts, "replicas": 5, "source": "x"}
    out = _calibrated(_fake_result(est, 0.05), cal, 8)
    q = stats.t.ppf(0.975, 7)
    for k, v in est.items():
        off = 0.5 if k == "sigma_tail" else 0.0
        b, bs = shifts[k]
        y = math.log(v - off) - b
        h = q * math.hypot(0.05, bs)
        assert out[k]["estimate"] == pytest.approx(math.exp(y) + off, rel=1e-12)
        assert out[k]["hdi95"] == pytest.approx([math.exp(y - h) + off, math.exp(y + h) + off],
                                                rel=1e-12)
    assert _calibrated(_fake_result(est, 0.05), None, 8) is None
    other = _fake_result(est, 0.05)
    other.fits["n_beta"].info.pop("joint")
    assert _calibrated(other, cal, 8) is None


@pytest.mark.slow
@pytest.mark.xdist_group("appendix_b_plan")  # one worker plans the scene for the group
def test_planner_finds_the_calibration_of_its_own_plan():
    """The species planner's default plan of the Appendix B scene is the measured one: it
    carries the table's shifts, gives them in value units as ``bias_finite_n`` and says, in
    its one finite-N note, that the intervals are moved (a plan of other sizes carries none:
    tests/planning/test_species_finite_n.py)."""
    from superstat.planning.species_plan import plan_species_run

    plan = plan_species_run(APPENDIX_B, backend="numba")
    entry = sc.calibration_for(plan)
    for a in ("1", "2"):
        cal = plan.species[a]["calibration"]
        assert cal is not None and cal["shift_log"] == entry["species"][a]
        for k, (b, _) in cal["shift_log"].items():  # the shift in value units
            want = (plan.species[a]["truth"][k] - sc.OFFSET[k]) * math.expm1(b)
            assert plan.species[a]["bias_finite_n"][k] == pytest.approx(want, rel=1e-12)
    assert [n for n in plan.finite_n_notes if "replicas of these settings" in n]
    assert len(plan.finite_n_notes) == 1
