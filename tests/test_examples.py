"""The examples run with tiny settings and write the promised JSON."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EX = ROOT / "examples"


def _run(script, args, tmp_path, timeout=600):
    out = tmp_path / "out.json"
    cmd = [sys.executable, str(EX / script), *args, "--json", str(out)]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=tmp_path)
    assert p.returncode == 0, p.stdout + p.stderr
    return json.loads(out.read_text()), p.stdout


def test_beck_n3_tiny(tmp_path):
    """Tiny scene: every headline key is there with mean, hdi95, r_hat, ess; the
    figures are written."""
    res, stdout = _run(
        "beck_n3.py",
        [
            "--particles",
            "2000",
            "--ensembles",
            "2",
            "--t",
            "20",
            "--samples",
            "200",
            "--warmup",
            "200",
            "--tail-q",
            "0.05",
            "--outdir",
            str(tmp_path / "figs"),
        ],
        tmp_path,
    )
    for k in ("n_velocities", "sigma_tail", "n_beta"):
        assert set(res[k]) >= {"mean", "hdi95", "r_hat", "ess"}
        assert len(res[k]["hdi95"]) == 2
    assert res["runtime_s"] > 0 and "scene" in res and "settings" in res
    assert (tmp_path / "figs" / "pdf_loglog.png").exists()
    assert (tmp_path / "figs" / "posteriors.png").exists()
    assert "verdict" in stdout


@pytest.mark.slow
def test_beck_n3_default_scene(tmp_path):
    """The default scene: n from the velocities and from beta = 1/S, 95% HDIs
    containing 3 (see benchmarks/inference.md for the measured finite-t bias)."""
    res, _ = _run("beck_n3.py", ["--no-figures"], tmp_path)
    lo, hi = res["n_velocities"]["hdi95"]
    assert lo <= 3.0 <= hi
    lo, hi = res["n_beta"]["hdi95"]
    assert lo <= 3.0 <= hi
    assert res["runtime_s"] < 180


@pytest.mark.slow
def test_impurity_tiny(tmp_path):
    res, _ = _run(
        "impurity.py",
        [
            "--particles",
            "2000",
            "--impurities",
            "2000",
            "--ensembles",
            "2",
            "--t",
            "10",
            "--mass-ratios",
            "0.5",
            "--samples",
            "200",
            "--warmup",
            "200",
        ],
        tmp_path,
    )
    assert {"fluid", "impurity"} <= set(res["rows"][0])


@pytest.mark.slow
def test_appendix_b_tiny(tmp_path):
    res, _ = _run(
        "appendix_b.py",
        [
            "--particles",
            "2000",
            "--impurities",
            "2000",
            "--ensembles",
            "1",
            "--t",
            "20",
            "--samples",
            "200",
            "--warmup",
            "200",
        ],
        tmp_path,
    )
    assert {"B2", "B3", "sigma_lorentzian", "sigma_tail"} <= set(res)


@pytest.mark.slow
def test_langevin_superstat_tiny(tmp_path):
    res, _ = _run(
        "langevin_superstat.py",
        ["--steps", "100000", "--gamma-tau", "100", "--samples", "300", "--warmup", "300"],
        tmp_path,
    )
    assert res["best_class"] in ("chi2", "inv_chi2", "lognormal")
    assert "n_chi2" in res
