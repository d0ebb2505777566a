"""Smoke tests: they show that a script or a flag runs end to end, and check
nothing it measures.

Every other test in the suite checks a value against an exact reference, a
stated false-alarm rate, a bad input or bit-identity (tests/conftest.py says
how); the few tests that only run something are kept here, named as such, so
that they are never counted as checks (tests/count_tests.py).
"""

import json
import os
import subprocess
import sys

import jax
import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_smoke_simulate_gas_example(tmp_path):
    """examples/simulate_gas.py with tiny arguments writes its JSON and PDF."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "simulate_gas", os.path.join(ROOT, "examples", "simulate_gas.py")
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out, pdf = tmp_path / "s.json", tmp_path / "s.pdf"
    mod.main(["--quick", "--method", "batch", "--json", str(out), "--plot", str(pdf)])
    summary = json.loads(out.read_text())
    assert pdf.stat().st_size > 1000
    assert np.isfinite(summary["beta_mean"]) and summary["t"] == pytest.approx(5.0)


@pytest.mark.slow  # about 60 s on the 2-core development machine under load
def test_smoke_bench_collisions_gpu_flag(tmp_path):
    """``benchmarks/bench_collisions.py --gpu`` runs, and says when no accelerator is
    present. The accelerator table itself needs an accelerator; here the flag is run
    on whatever JAX finds, at the tiny ``--quick`` sizes, in a subprocess."""
    out = tmp_path / "gpu.md"
    cmd = [sys.executable, os.path.join(ROOT, "benchmarks", "bench_collisions.py"), "--gpu",
           "--quick", "--work", "2e4", "--sizes", "10", "--out", str(out)]
    res = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    text = out.read_text()
    assert "<!-- BEGIN bench_collisions_gpu -->" in text
    assert "<!-- END bench_collisions_gpu -->" in text
    for col in ("batch f=0.02 float32", "exact float32", "batch f=0.02 float64", "exact float64"):
        assert col in text
    if jax.default_backend() == "cpu":
        assert "No accelerator present" in res.stdout
        assert "NO ACCELERATOR" in text
        # without --quick and without an accelerator nothing is timed and nothing written
        out2 = tmp_path / "none.md"
        res = subprocess.run(cmd[:3] + ["--out", str(out2)], capture_output=True, text=True,
                             cwd=ROOT, timeout=300)
        assert res.returncode == 0 and "No accelerator present" in res.stdout
        assert not out2.exists()


@pytest.mark.slow
def test_smoke_gaussian_not_fixed_point_example(tmp_path):
    """examples/gaussian_not_fixed_point.py with tiny settings writes its JSON and plot
    (its law at these settings has no exact reference; the K0 law of one generation is
    tested in tests/langevin/test_langevin_superstat.py)."""
    import importlib.util
    import json
    import pathlib

    path = pathlib.Path(ROOT) / "examples" / "gaussian_not_fixed_point.py"
    spec = importlib.util.spec_from_file_location("gaussian_not_fixed_point", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = mod.main(["--n-paths", "500", "--steps-per-tau", "10", "--n-tau", "2",
                    "--json", str(tmp_path / "o.json"), "--plot", str(tmp_path / "p.png")])
    assert json.loads((tmp_path / "o.json").read_text())["n_paths"] == 500
    assert (tmp_path / "p.png").stat().st_size > 0
    assert out["ks_vs_gaussian"]["statistic"] > out["ks_vs_k0"]["statistic"]


def _run_example(script, args, tmp_path, timeout=600):
    """Run ``examples/<script>`` with ``--json`` in a fresh interpreter; return its JSON."""
    out = tmp_path / "out.json"
    cmd = [sys.executable, os.path.join(ROOT, "examples", script), *args, "--json", str(out)]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=tmp_path)
    assert p.returncode == 0, p.stdout + p.stderr
    return json.loads(out.read_text()), p.stdout


@pytest.mark.slow
def test_smoke_appendix_b_example(tmp_path):
    """examples/appendix_b.py with tiny arguments writes the fitted Lorentzian-sum
    coefficients and both tail exponents."""
    res, _ = _run_example(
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
def test_smoke_langevin_superstat_example(tmp_path):
    """examples/langevin_superstat.py with tiny arguments writes its chi-square fit."""
    res, _ = _run_example(
        "langevin_superstat.py",
        ["--steps", "100000", "--gamma-tau", "100", "--samples", "300", "--warmup", "300"],
        tmp_path,
    )
    assert "n_chi2" in res
