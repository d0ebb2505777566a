"""``benchmarks/bench_collisions.py --gpu`` runs, and says when no accelerator is present.

The accelerator table itself needs an accelerator; here the flag is run on
whatever JAX finds, at the tiny ``--quick`` sizes, in a subprocess.
"""

import os
import subprocess
import sys

import jax
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


@pytest.mark.slow  # about 60 s on the 2-core development machine under load
def test_gpu_flag_smoke(tmp_path):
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
    if jax.default_backend() == "cpu":
        out2 = tmp_path / "none.md"
        res = subprocess.run(cmd[:3] + ["--out", str(out2)], capture_output=True, text=True,
                             cwd=ROOT, timeout=300)
        assert res.returncode == 0 and "No accelerator present" in res.stdout
        assert not out2.exists()
