"""``benchmarks/calibration.py`` across two local CPU processes (``jax.distributed``).

One tiny cell (3 replicas of 2 ensembles of 1000 particles, short chains) is
run once in one process and once across two: process 0 must run replicas 0
and 1, process 1 replica 2; the gathered per-replica records (timings apart)
and the table must equal the one-process run's, and only process 0 may write
the cache and the table.
"""

import contextlib
import importlib.util
import json
import os
import re
import socket
import subprocess
import sys
import time

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCRIPT = os.path.join(ROOT, "benchmarks", "calibration.py")
CELL = "0.5|2x1000|exact"
ARGS = ["--replicas", "3", "--r", "0.5", "--sizes", "2x1000", "--methods", "exact",
        "--seed", "11", "--samples", "100", "--warmup", "100"]
TIMEOUT_S = 900


def _calibration():
    spec = importlib.util.spec_from_file_location("calibration", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _env():
    env = dict(os.environ, PYTHONPATH=ROOT, JAX_PLATFORMS="cpu")
    env.pop("XLA_FLAGS", None)
    return env


def _command(out_dir, extra=()):
    out_dir.mkdir()
    return [sys.executable, SCRIPT, *ARGS, "--cache", str(out_dir / "cache.json"),
            "--out", str(out_dir / "calibration.md"), *extra]


def _wait(procs):
    """Until every process has ended, one has failed (a process left alone would wait in
    the gather for ever) or ``TIMEOUT_S`` has passed; then the rest are killed."""
    deadline = time.monotonic() + TIMEOUT_S
    try:
        while any(p.poll() is None for p in procs) and time.monotonic() < deadline:
            if any(p.returncode not in (None, 0) for p in procs):
                break
            time.sleep(1.0)
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()


def _run_all(commands, log_dir):
    """Run ``commands`` at once; returns their stdouts, or fails with every stderr."""
    with contextlib.ExitStack() as stack:
        logs = [(stack.enter_context(open(log_dir / f"out{i}.txt", "w+")),
                 stack.enter_context(open(log_dir / f"err{i}.txt", "w+")))
                for i in range(len(commands))]
        procs = []
        try:
            for c, (o, e) in zip(commands, logs, strict=True):
                procs.append(subprocess.Popen(c, cwd=ROOT, env=_env(), stdout=o, stderr=e,
                                              text=True))
        finally:
            _wait(procs)
        texts = []
        for o, e in logs:
            o.seek(0)
            e.seek(0)
            texts.append((o.read(), e.read()))
    report = "\n".join(f"process {i}: rc {p.returncode}\n{err[-3000:]}"
                       for i, (p, (_, err)) in enumerate(zip(procs, texts, strict=True)))
    assert all(p.returncode == 0 for p in procs), report
    return [out for out, _ in texts]


def _records(cache_path):
    """The cell's per-replica records without their timings, as canonical JSON (NaN-safe)."""
    recs = json.loads(cache_path.read_text())[CELL]["replicas"]
    bare = [{k: v for k, v in rec.items() if not k.startswith("seconds")} for rec in recs]
    return [json.dumps(rec, sort_keys=True) for rec in bare]


def _table(md_path):
    return [line for line in md_path.read_text().splitlines() if line.startswith("|")]


def test_sizes_accept_e_by_n():
    cal = _calibration()
    assert cal.size_of("8e4") == cal.SIZES["8e4"]
    assert cal.size_of("2x1000") == (2, 1000)
    for bad in ("2x", "x1000", "0x1000", "2x1", "2e3", "2.5x10"):
        with pytest.raises(ValueError):
            cal.size_of(bad)
    assert cal._size_rank("8e4") == 0 and cal._size_rank("2x1000") == len(cal.SIZES)


def test_allgather_json_one_process():
    cal = _calibration()
    obj = [{"replica": 0, "mean": float("nan"), "hdi95": [0.1, 2.0 / 3.0]}]
    got = cal.allgather_json(obj)
    assert len(got) == 1 and json.dumps(got[0]) == json.dumps(obj)


@pytest.mark.slow  # three fresh JAX processes and 6 short fits: a few minutes on 2 cores
def test_two_processes_equal_one_process(tmp_path):
    one = _command(tmp_path / "one")
    (out_one,) = _run_all([one], tmp_path / "one")
    assert "runs replicas" not in out_one  # one process: no split

    addr = f"127.0.0.1:{_free_port()}"
    two = [_command(tmp_path / f"p{i}", ["--coordinator", addr, "--num-processes", "2",
                                         "--process-id", str(i)]) for i in range(2)]
    outs = _run_all(two, tmp_path)
    ran = [re.findall(r"process (\d) of 2 runs replicas \[([\d, ]*)\]", out) for out in outs]
    assert ran == [[("0", "0, 1")], [("1", "2")]], ran

    assert not (tmp_path / "p1" / "cache.json").exists()
    assert not (tmp_path / "p1" / "calibration.md").exists()
    ref = _records(tmp_path / "one" / "cache.json")
    got = _records(tmp_path / "p0" / "cache.json")
    assert len(ref) == 3
    assert [json.loads(r)["replica"] for r in got] == [0, 1, 2]
    assert got == ref
    assert _table(tmp_path / "p0" / "calibration.md") == _table(tmp_path / "one" / "calibration.md")
    assert "2 processes" in (tmp_path / "p0" / "calibration.md").read_text()
