"""The opt-in persistent compilation cache: where it lives, and that it changes no result."""

import json
import os
import subprocess
import sys

import pytest

from superstat._cache import default_cache_dir

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_default_folder_is_per_user(monkeypatch, tmp_path):
    monkeypatch.setenv("SUPERSTAT_CACHE_DIR", str(tmp_path / "a"))
    assert default_cache_dir() == str(tmp_path / "a")
    monkeypatch.delenv("SUPERSTAT_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert default_cache_dir() == os.path.join(str(tmp_path / "xdg"), "superstat", "jax")
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert default_cache_dir().startswith(os.path.expanduser("~"))


CHILD = """
import json, sys
import numpy as np
import superstat
superstat.enable_x64()
superstat.enable_compilation_cache(sys.argv[1], min_compile_seconds=0.0)
import jax.monitoring
events = {}
def count(name, **kw):
    events[name] = events.get(name, 0) + 1
jax.monitoring.register_event_listener(count)
from superstat.models import beck_marginal
from superstat.inference import fit
v = np.random.default_rng(0).standard_t(3.0, 2000) / np.sqrt(3.0)
r = fit(beck_marginal, v, method="binned", num_warmup=100, num_samples=100, seed=1,
        on_fail="ignore")
print(json.dumps({"draws": np.asarray(r.draws("n")).ravel().tolist(),
                  "hits": events.get("/jax/compilation_cache/cache_hits", 0),
                  "misses": events.get("/jax/compilation_cache/cache_misses", 0)}))
"""


@pytest.mark.slow  # two fresh processes that compile NUTS: about 40 s
def test_second_process_reads_the_cache_and_gets_the_same_draws(tmp_path):
    env = dict(os.environ, PYTHONPATH=ROOT)
    folder = tmp_path / "cache"
    runs = []
    for _ in range(2):
        out = subprocess.run([sys.executable, "-c", CHILD, str(folder)], capture_output=True,
                             text=True, env=env, cwd=ROOT, timeout=600)
        assert out.returncode == 0, out.stderr[-2000:]
        runs.append(json.loads(out.stdout.strip().splitlines()[-1]))
        assert any(folder.iterdir())  # entries were written
    # JAX's own events: the first process compiled and wrote programs (misses; a program
    # built twice in one process is already a hit there); the second asked for the same
    # programs and found every one in the folder (all hits, no new write).
    assert runs[0]["misses"] > 0, runs[0]
    assert runs[1]["misses"] == 0, runs[1]
    assert runs[1]["hits"] == runs[0]["hits"] + runs[0]["misses"], (runs[0], runs[1])
    assert runs[0]["draws"] == runs[1]["draws"]


# ---------------------------------------------------------- the planner's memo, checked
@pytest.mark.parametrize("bad", [[float("nan")] * 6, [1.0, float("inf")], "2.5", 2.5, [],
                                 ["1.0", "2.0"], [True, 1.0], {"a": 1.0}, None])
def test_damaged_memo_entry_is_ignored_and_named(bad, tmp_path, monkeypatch):
    """A memo entry that is not a list of finite numbers is never used: lookup warns naming
    the file and returns None, so the planner recomputes the value."""
    from superstat import _cache
    from superstat.planning import _memo

    monkeypatch.setattr(_cache, "_VALUES_FOLDER", [str(tmp_path)])
    args = ("pseudo_true", 0.5, 40.0, "exact", 0.02, 0.1)
    path = _memo.memo_path()
    with open(path, "w") as fh:
        json.dump({_memo._key(args): bad}, fh)
    if bad is None:  # JSON null: no entry
        assert _memo.lookup(args) is None
        return
    with pytest.warns(UserWarning, match="damaged entry") as rec:
        assert _memo.lookup(args) is None
    assert path in str(rec[0].message)


def test_damaged_memo_entry_is_recomputed_by_the_planner(tmp_path, monkeypatch):
    """NaN values in the memo would change the plan; the planner recomputes and replaces
    them instead."""
    from superstat import _cache
    from superstat.planning import _memo, beck_plan
    from superstat.planning import estimands as es

    monkeypatch.setattr(_cache, "_VALUES_FOLDER", [str(tmp_path)])
    beck_plan._pseudo_true_cached.cache_clear()
    try:
        args = (0.5, 40.0, "exact", 0.02, 0.1)
        path = _memo.memo_path()
        with open(path, "w") as fh:
            fh.write(json.dumps({_memo._key(("pseudo_true",) + args):
                                 [float("nan")] * len(es.Estimands._fields)}))
        with pytest.warns(UserWarning, match="damaged entry"):
            e = beck_plan._pseudo_true_cached(*args)
        assert e == es.pseudo_true(0.5, 40.0, method="exact", fraction=0.02, q=0.1)
        with open(path) as fh:
            assert list(json.load(fh).values()) == [list(e)]
    finally:
        beck_plan._pseudo_true_cached.cache_clear()
