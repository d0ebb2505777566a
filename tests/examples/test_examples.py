"""The examples run with tiny settings and write the promised JSON."""

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest
from scipy import stats

ROOT = Path(__file__).resolve().parents[2]
EX = ROOT / "examples"


def _run(script, args, tmp_path, timeout=600):
    out = tmp_path / "out.json"
    cmd = [sys.executable, str(EX / script), *args, "--json", str(out)]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=tmp_path)
    assert p.returncode == 0, p.stdout + p.stderr
    return json.loads(out.read_text()), p.stdout


def _refusal(script, argv, capsys):
    """Run the example's ``main(argv)`` in this process (no interpreter start-up and imports
    per case); return the exit status and stderr of the argparse refusal."""
    spec = importlib.util.spec_from_file_location(f"example_{Path(script).stem}", EX / script)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    capsys.readouterr()
    with pytest.raises(SystemExit) as e:
        mod.main(argv)
    return e.value.code, capsys.readouterr().err


def test_beck_n3_tiny(tmp_path):
    """Tiny scene with explicit settings: every headline key with mean, hdi95,
    r_hat, ess; the expected bias, truth and coverage beside each interval;
    t = 20 at r = 0.5 is far too short for the scaling state, so the job must
    raise its bias warning (the planner's mean-field theory says n from beta
    is 3.15 there); the figures are written."""
    res, stdout = _run(
        "beck_n3.py",
        ["--particles", "2000", "--ensembles", "4", "--t", "20", "--samples", "200",
         "--outdir", str(tmp_path / "figs")],
        tmp_path,
    )
    for k in ("n_velocities", "sigma_tail", "n_beta"):
        assert set(res[k]) >= {"mean", "hdi95", "r_hat", "ess"}
        assert len(res[k]["hdi95"]) == 2
        assert k in res["expected_bias"] and k in res["truth"] and k in res["covers_truth"]
    assert res["truth"]["n_velocities"] == 3.0 and res["truth"]["sigma_tail"] == 2.0
    assert res["bias_warning"] is True and res["bias_problems"]
    assert res["expected_bias"]["n_beta"] > 0.1
    assert "WARNING" in stdout
    assert res["settings"]["t"] == 20.0 and res["settings"]["planned"] == []
    # numba is a dependency: on a CPU the exact scheme runs the compiled loop
    assert res["settings"]["backend"] == "numba"
    assert res["runtime_s"] > 0 and "scene" in res
    assert (tmp_path / "figs" / "pdf_loglog.png").exists()
    assert (tmp_path / "figs" / "posteriors.png").exists()
    assert "verdict" in stdout


@pytest.mark.parametrize(
    "flag, value, words",
    [("--r", "1.0", "[0, 1)"), ("--r", "-0.5", "[0, 1)"), ("--particles", "1", ">= 2"),
     ("--t", "-3", "> 0"), ("--ensembles", "0", ">= 1"), ("--tail-q", "1.5", "(0, 1)"),
     ("--backend", "gpu", "auto")],
)
def test_beck_n3_bad_flags(flag, value, words, capsys):
    """Bad flags get an argparse error naming the flag and its range, before any work
    (the script's ``main`` in this process, as the command line calls it)."""
    code, err = _refusal("beck_n3.py", [flag, value], capsys)
    assert code == 2
    assert flag in err and words in err, err


@pytest.mark.slow
def test_beck_n3_default_scene(tmp_path):
    """The default scene (everything planned): no bias warning, diagnostics
    pass, and each of the four posterior means lies within z posterior sd of
    its truth moved by the planner's expected bias (time + finite N, which the
    job reports and does not remove), z = norm.isf(1.25e-5) = 4.21: 2.5e-5
    two-sided each for a calibrated posterior, Bonferroni total 1e-4 for the
    four. The posterior sd is read off the 95% HDI (width / 3.92, a near-normal
    posterior); benchmarks/calibration.md finds the posterior sd at or above
    the replica scatter (conservative), so the rate is at most that. The
    coverage itself is measured over replicas in benchmarks/calibration.py and
    tests/inference/test_inference_calibration.py."""
    res, _ = _run("beck_n3.py", ["--no-figures", "--seed", "3"], tmp_path)
    assert res["bias_warning"] is False
    assert res["diagnostics_ok"]
    assert res["settings"]["planned"] == ["n_ensembles", "n_particles", "t"]
    z = stats.norm.isf(1e-4 / 4 / 2)
    expected = {k: res["truth"][k] + res["expected_bias"][k] for k in res["truth"]}
    for k in ("n_velocities", "sigma_tail", "n_beta"):
        sd = (res[k]["hdi95"][1] - res[k]["hdi95"][0]) / (2 * stats.norm.isf(0.025))
        assert abs(res[k]["mean"] - expected[k]) < z * sd, (k, res[k], expected[k])
    d = res["n_minus_two_sigma_minus_1"]
    assert abs(d["mean"] - expected["difference"]) < z * d["sd"], (d, expected)


# Runs a script as __main__ and writes, at exit, how many times each JAX monitoring event fired.
_COUNT_CACHE_EVENTS = """
import atexit, json, runpy, sys
import jax.monitoring
ev = {}
jax.monitoring.register_event_listener(lambda name, **kw: ev.__setitem__(name, ev.get(name, 0) + 1))
script, path = sys.argv[1], sys.argv[2]
atexit.register(lambda: open(path, "w").write(json.dumps(ev)))
sys.argv = [script] + sys.argv[3:]
runpy.run_path(script, run_name="__main__")
"""


@pytest.mark.slow
def test_beck_n3_compilation_cache(tmp_path):
    """--compilation-cache DIR fills DIR on the first run; a second run reads it and gives
    the same numbers (the cache holds compiled programs, not results). JAX's own
    monitoring events, counted in each process, say which: the first run writes programs
    (cache misses), the second reads them (hits) and compiles none anew."""
    cache = tmp_path / "cache"
    args = ["--particles", "2000", "--ensembles", "4", "--t", "20", "--samples", "200",
            "--no-figures", "--quiet", "--compilation-cache", str(cache)]
    counts = []
    for i in range(2):
        out, ev = tmp_path / f"out{i}.json", tmp_path / f"events{i}.json"
        cmd = [sys.executable, "-c", _COUNT_CACHE_EVENTS, str(EX / "beck_n3.py"), str(ev),
               *args, "--json", str(out)]
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=tmp_path)
        assert p.returncode == 0, p.stdout + p.stderr
        counts.append(json.loads(ev.read_text()))
        if i == 0:
            first = json.loads(out.read_text())
            assert cache.is_dir() and any(cache.iterdir())
    second = json.loads(out.read_text())
    hit, miss = "/jax/compilation_cache/cache_hits", "/jax/compilation_cache/cache_misses"
    assert counts[0].get(miss, 0) > 0, counts[0]
    assert counts[1].get(miss, 0) == 0, counts[1]
    assert counts[1].get(hit, 0) > 0, counts[1]
    for k in ("n_velocities", "sigma_tail", "n_beta"):
        assert second[k]["mean"] == first[k]["mean"]
        assert second[k]["hdi95"] == first[k]["hdi95"]


@pytest.mark.slow
def test_impurity_tiny(tmp_path, capsys):
    """The planned species pipeline on a tiny impurity run: the promised JSON per mass ratio,
    the impurity flagged as having no Student-t law, and a bad mass ratio refused by name."""
    res, stdout = _run(
        "impurity.py",
        ["--particles", "1500", "--impurities", "1500", "--ensembles", "2", "--t", "10",
         "--mass-ratios", "0.5", "--samples", "200", "--warmup", "200"],
        tmp_path,
    )
    row = res["rows"][0]
    assert {"fluid", "impurity"} <= set(row["species"])
    for name in ("fluid", "impurity"):
        d = row["species"][name]
        for k in ("n_velocities", "sigma_tail", "n_beta"):
            assert d[k]["hdi95"][0] < d[k]["mean"] < d[k]["hdi95"][1]
        assert d["sigma_theory"] == pytest.approx(2.0)
    assert row["species"]["fluid"]["student_t_law"] is True
    assert row["species"]["impurity"]["student_t_law"] is False
    assert "NO STUDENT-T LAW" in stdout
    code, err = _refusal("impurity.py", ["--mass-ratios", "0"], capsys)
    assert code == 2 and "--mass-ratios" in err


@pytest.mark.parametrize(
    "script, flag, value, words",
    [("appendix_b.py", "--r", "1.5", "[0, 1]"),
     ("simulate_gas.py", "--n", "1", ">= 2"),
     ("langevin_superstat.py", "--dt", "0", "> 0"),
     ("gaussian_not_fixed_point.py", "--n-paths", "0", ">= 1"),
     ("theory_tour.py", "--num", "-3", ">= 1")],
)
def test_examples_reject_bad_flags(script, flag, value, words, capsys):
    """Every example's flags go through superstat.reporting's validators: argparse
    exits with 2 and names the flag and its range, before any work (each script's
    ``main`` in this process, as its command line calls it)."""
    code, err = _refusal(script, [flag, value], capsys)
    assert code == 2
    assert flag in err and words in err, err
