"""``examples/beck_n3.py --scene mixture|impurity`` with tiny settings writes the promised JSON."""

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest
from scipy import optimize, stats

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "examples" / "beck_n3.py"
KEYS = ("n_velocities", "sigma_tail", "n_beta")


def _run(args, tmp_path, timeout=600):
    out = tmp_path / "out.json"
    cmd = [sys.executable, str(SCRIPT), *args, "--json", str(out)]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=tmp_path)
    assert p.returncode == 0, p.stdout + p.stderr
    return json.loads(out.read_text()), p.stdout


def _run_here(args, tmp_path, capsys):
    """The job's ``main(argv)`` in this process, as its command line calls it (so the
    planner's in-process values are shared with the other tests of its xdist group)."""
    spec = importlib.util.spec_from_file_location("beck_n3_here", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = tmp_path / "out.json"
    capsys.readouterr()
    mod.main([*args, "--json", str(out)])
    return json.loads(out.read_text()), capsys.readouterr().out


def _check_species(res, names):
    assert set(res["species"]) == set(names)
    for a in names:
        d = res["species"][a]
        for k in KEYS:
            assert set(d[k]) >= {"mean", "hdi95", "r_hat", "ess"} and len(d[k]["hdi95"]) == 2
            assert k in d["covers_theory"] and k in d["covers_pseudo_true"]
            assert k in d["expected_bias"] and k in d["pseudo_true"]
        assert isinstance(d["n_theory"], float) and isinstance(d["sigma_theory"], float)
        assert isinstance(d["student_t_law"], bool) and d["note"]
    assert res["not_predicted"]


TINY = [  # q N >= 50 tail speeds per species and ensemble (the tail fit's minimum)
    "--tail-q",
    "0.2",
    "--particles",
    "1200",
    "--ensembles",
    "4",
    "--t",
    "10",
    "--samples",
    "200",
    "--warmup",
    "100",
    "--r",
    "0.2",
    "--no-figures",
]
RUNS = {
    "mixture": ["--scene", "mixture", "--mass-ratio", "3", *TINY],
    "impurity": [
        "--scene",
        "impurity",
        "--impurity-mass",
        "2",
        "--r0",
        "0.5",
        "--impurities",
        "600",
        *TINY,
    ],
}


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """Both tiny runs, started together (each is mostly compilation: about a minute alone)."""
    procs = {}
    for name, args in RUNS.items():
        d = tmp_path_factory.mktemp(name)
        cmd = [sys.executable, str(SCRIPT), *args, "--json", str(d / "out.json")]
        procs[name] = (
            d,
            subprocess.Popen(
                cmd, cwd=d, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
            ),
        )
    out = {}
    for name, (d, p) in procs.items():
        stdout, _ = p.communicate(timeout=600)
        assert p.returncode == 0, stdout
        out[name] = (json.loads((d / "out.json").read_text()), stdout)
    return out


@pytest.mark.slow
@pytest.mark.xdist_group("examples_scenes_tiny")  # one worker runs the shared fixture
def test_mixture_tiny(tiny, mixture_temperature_law):
    """A mixture species has no Student-t law: the JSON and the printout say so; and the
    theory it reports is the closed form, written out here from the reference sheet
    (gains g_ab = (1 + r) m_b/(m_a + m_b), rates a_ij, T1/T2 the positive root of
    a21 R^2 + (a11 - a22) R - a12 = 0, cooling rate a11 - a12/R) at m2/m1 = 3, p = 1/2,
    r = 0.2, to round-off."""
    res, stdout = tiny["mixture"]
    _check_species(res, ("1", "2"))
    assert res["student_t_law"] == {"1": False, "2": False}
    assert "NO STUDENT-T LAW" in stdout
    assert res["scene"]["kind"] == "Mixture" and res["scene"]["m2"] == 3.0
    assert "log_T1_over_T2" in res["measured"]
    R, rate, _ = mixture_temperature_law(1.0, 3.0, 0.5, 0.2, 0.2, 0.2)
    assert res["theory"]["temperature_ratio_T1_over_T2"] == pytest.approx(R, rel=1e-12)
    assert res["theory"]["cooling_rate"] == pytest.approx(rate, rel=1e-12)


@pytest.mark.slow
@pytest.mark.xdist_group("examples_scenes_tiny")  # one worker runs the shared fixture
def test_impurity_tiny(tiny):
    """The impurity scene's JSON, and its theory against the closed forms of the reference
    sheet (Ben-Naim and Krapivsky) at r = 0.2, r0 = 0.5, M/m = 2: P = (1 - r)/2,
    Q = 1 - (1 + r0)/(1 + M/m), theta = (1 - Q)^2/(1 - Q^2 - 2P(1-P)), and for Q >= 0 the
    c^-4 amplitude B^(2) = (1 - Q)^3/(1 - Q^3 - 3P(1-P)), to round-off."""
    res, stdout = tiny["impurity"]
    _check_species(res, ("fluid", "impurity"))
    assert res["student_t_law"] == {"fluid": True, "impurity": False}
    assert res["species"]["fluid"]["n_theory"] == 3.0
    assert {"theta", "theta_theory", "exceedance_ratio", "tail_amplitude_theory"} <= set(
        res["measured"]
    )
    P, Q = (1 - 0.2) / 2, 1 - (1 + 0.5) / (1 + 2.0)
    theta = (1 - Q) ** 2 / (1 - Q**2 - 2 * P * (1 - P))
    assert res["theory"]["P"] == pytest.approx(P, rel=1e-12)
    assert res["theory"]["Q"] == pytest.approx(Q, rel=1e-12)
    assert res["theory"]["theta"] == pytest.approx(theta, rel=1e-12)
    assert res["measured"]["theta_theory"] == pytest.approx(theta, rel=1e-12)
    assert res["theory"]["tail_amplitude"] == pytest.approx(
        (1 - Q) ** 3 / (1 - Q**3 - 3 * P * (1 - P)), rel=1e-12)


@pytest.mark.slow
def test_mixture_planned_covers_pseudo_true(tmp_path):
    """Planned run at m2/m1 = 4, r = 0.5 (8 x 10^4 velocities): the planner's t meets its
    bias rule, and each of the six posterior means lies within z posterior sd (width of the
    95% HDI / 3.92) of the mean-field value at the planned time (the late-time pseudo-true
    value plus the planner's expected finite-time bias).

    False-alarm rate: the finite-N shift of this scene is not modelled by the planner; the
    20 replicas of benchmarks/calibration_species.md (same settings, other seeds) put the
    mean posterior mean within 0.2 posterior sd of the value at t for every quantity (and
    the posterior sd at 0.96-1.47 times the replica scatter). With a shift of 0.2 sd allowed
    for, z solves 6 [Phi(-(z - 0.2)) + Phi(-(z + 0.2))] = 1e-4 (z = 4.38): Bonferroni over
    the six comparisons, whatever their correlation, total 1e-4 for a calibrated posterior."""
    res, _ = _run(
        ["--scene", "mixture", "--mass-ratio", "4", "--r", "0.5", "--no-figures"],
        tmp_path,
        timeout=1200,
    )
    assert res["bias_warning"] is False
    z = optimize.brentq(
        lambda z: 6 * (stats.norm.sf(z - 0.2) + stats.norm.sf(z + 0.2)) - 1e-4, 3.0, 8.0)
    for a in ("1", "2"):
        d = res["species"][a]
        for k in KEYS:
            at_t = d["pseudo_true"][k] + d["expected_bias_time"][k]
            sd = (d[k]["hdi95"][1] - d[k]["hdi95"][0]) / (2 * stats.norm.isf(0.025))
            assert abs(d[k]["mean"] - at_t) < z * sd, (a, k, d[k], at_t)


@pytest.mark.slow
def test_impurity_negative_Q_planned(tmp_path):
    """Q < 0 (M/m = 0.2, r0 = 0.8): the series of Eq. (B3) does not apply, the run still
    reports theta and the exceedance ratio with the mean-field values beside them, and
    theta agrees with its exact value. theta_se is the scatter of the per-ensemble theta
    over the E = 8 ensembles / sqrt(E), so (theta - theta_theory) / theta_se is Student-t
    with E - 1 = 7 dof (per-ensemble values are ratios of means over 10^4 particles, near
    normal; the 20 replicas of benchmarks/calibration_species.md agree with the theory):
    the bound is t_7's two-sided 1e-4 quantile, 7.88 (5 se, the normal habit, would be a
    1.6e-3 test)."""
    res, _ = _run(
        [
            "--scene",
            "impurity",
            "--impurity-mass",
            "0.2",
            "--r0",
            "0.8",
            "--r",
            "0.5",
            "--no-figures",
        ],
        tmp_path,
        timeout=1200,
    )
    assert res["theory"]["Q"] < 0 and res["theory"]["series_B3_applies"] is False
    m = res["measured"]
    E = res["settings"]["n_ensembles"]
    assert abs(m["theta"] - m["theta_theory"]) < stats.t.isf(0.5e-4, E - 1) * m["theta_se"]


@pytest.mark.slow
@pytest.mark.xdist_group("appendix_b_plan")  # one worker plans the scene for the group
def test_appendix_b_mixture_planned_and_calibrated(tmp_path, capsys):
    """The seed's Appendix B scene as the main job plans it (m2/m1 = 1000, p = 1/2,
    r = 0.95; 8 gases of 10^4 particles), at a seed outside those the calibration was
    measured on (benchmarks/species_replicas.md: seeds 1000-1120): the intervals are
    moved by the measured finite-N shifts, and at least 3 of the 6 cover the late-time
    pseudo-true values. With calibrated 95% intervals, 4 or more misses out of 6 happen
    with probability about 1e-4 (independent intervals; 15 * 0.05^4)."""
    res, out = _run_here(["--scene", "mixture", "--mass-ratio", "1000", "--r", "0.95", "--p",
                          "0.5", "--seed", "7", "--no-figures"], tmp_path, capsys)
    for a in ("1", "2"):
        cal = res["species"][a]["calibrated"]
        assert cal is not None and set(cal) == set(KEYS)
    assert "calibrated: moved by the finite-N shifts" in out
    n_cov = sum(res["species"][a]["covers_pseudo_true"][k] for a in ("1", "2") for k in KEYS)
    assert n_cov >= 3
