"""Time to an answer: the main job against the pipeline a user would write by hand.

The question (examples/beck_n3.py, pure gas, r = 0.5): does Beck's n = 3
hold in the exact scheme's scaling state? Both pipelines simulate the same
setting, the one :func:`superstat.planning.plan_beck_run` chooses for about
``V`` velocities (``target_points=V``, budget unlimited), so they aim at the
same accuracy:

* **main job** (``examples/beck_n3.py``'s pipeline): ``plan_beck_run`` ->
  ``superstat.collisions.simulate(method="exact")`` -> ``beck_analysis``
  (hierarchical posteriors of n from the velocities, sigma from the tail, n
  from beta = 1/S, with r_hat, ESS and divergence checks), with
  ``simulate``'s compiled loop (``backend="numba"``) and with its JAX
  backend.
* **by hand**: the numba sequential exact loop (benchmarks/peers/numba_exact.py)
  per ensemble, each ensemble rescaled by its median |c|, scipy's
  ``stats.t.fit`` of the pooled velocities (n = df), and a Hill estimate of
  the tail exponent of the speeds (alpha = 2 sigma - 1 = n for Eq. (2)) from
  the top fraction q = 0.1, with a 95% percentile bootstrap interval (200
  resamples of the speeds).

Each pipeline runs in a fresh Python process (compilation included; the
interpreter and import start-up are reported apart), in two regimes, each
the same for both pipelines:

* **first run**: every cache empty (numba's in a new ``NUMBA_CACHE_DIR``, no
  JAX compilation cache), what a user pays on a new machine;
* **second run**: the caches filled by one earlier run of the same size
  (numba's for both pipelines, whose loops are ``cache=True``; for the main
  job also :func:`superstat.enable_compilation_cache`, which keeps JAX's
  compiled programs and the planner's values), what a user pays when the
  job is run again.

Three runs per cell up to 1e6 velocities (``--repeats``, ``--repeat-up-to``), the
median and range reported, and one run above, where the pipelines differ by
far more than their spread. The table compares whole pipelines, not loops;
besides the seconds after the imports it gives the whole child process
(interpreter, imports and exit included), which is what a user waits for.

    python benchmarks/time_to_answer.py                       # V = 8e4, 6e5
    python benchmarks/time_to_answer.py --sizes 80000 600000 5000000
    python benchmarks/time_to_answer.py --quick               # V = 8e3 (smoke run)

Writes the block ``time_to_answer`` of benchmarks/time_to_answer.md (``--out``) and
every run of every cell, the raw results, to benchmarks/time_to_answer.json;
``--from-json benchmarks/time_to_answer.json`` rebuilds the block from them.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)

from _blocks import (  # noqa: E402
    dump_json,
    finish_record,
    load_note,  # noqa: E402
    roundtrip,
    start_record,
    stored_block,
    write_block_text,
)

NAME = "time_to_answer"
HEAD = "# Time to an answer\n\n"

MAIN_JOB = r"""
import json, sys, time
t_start = time.perf_counter()
import jax
import numba  # noqa: F401  (imported by superstat on first use; here with the others,
import numpy as np  # as the hand pipeline imports its libraries before its clock starts)
import scipy.stats  # noqa: F401
import superstat
from superstat.collisions import simulate
from superstat.inference import beck_analysis
from superstat.planning import plan_beck_run
from superstat.scenes import PureGas
superstat.enable_x64()
V, backend = int(sys.argv[1]), sys.argv[2]
if len(sys.argv) > 3:
    superstat.enable_compilation_cache(sys.argv[3])
t0 = time.perf_counter()
plan = plan_beck_run(0.5, target_points=V, budget_s=1e9)
t1 = time.perf_counter()
run = simulate(jax.random.PRNGKey(0), PureGas(r=0.5), n_particles=plan.n_particles,
               times=[plan.t], n_ensembles=plan.n_ensembles, method="exact",
               fraction=plan.fraction, observe=("velocities", "S"), backend=backend)
c = np.asarray(run.velocities)[:, -1, :]
beta = 1.0 / np.asarray(run.S)[:, -1, :]
t2 = time.perf_counter()
res = beck_analysis(c, beta, q=0.1, method="auto", num_warmup=400, num_samples=1000,
                    num_chains=2, seed=0)
t3 = time.perf_counter()
fv, ft = res.fits["n_velocities"], res.fits["sigma_tail"]
s_n, s_sig = fv.summary["n"], ft.summary["sigma"]
print(json.dumps(dict(
    startup=t0 - t_start, plan=t1 - t0, simulate=t2 - t1, infer=t3 - t2, total=t3 - t0,
    N=plan.n_particles, E=plan.n_ensembles, t=plan.t, velocities=int(c.size),
    n=s_n.mean, n_lo=s_n.hdi95[0], n_hi=s_n.hdi95[1],
    alpha=2 * s_sig.mean - 1, alpha_lo=2 * s_sig.hdi95[0] - 1, alpha_hi=2 * s_sig.hdi95[1] - 1,
    ok=bool(all(f.ok for f in res.fits.values())))))
"""

BY_HAND = r"""
import json, sys, time
t_start = time.perf_counter()
import numpy as np
from scipy import stats
sys.path.insert(0, sys.argv[5])
import numba
from benchmarks.peers import numba_exact as peer
from benchmarks.peers.numba_exact import run_numba_exact
peer._jit_loop = numba.njit(cache=True)(peer._loop)  # kept in NUMBA_CACHE_DIR, as superstat's
N, E, T = int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3])
q = float(sys.argv[4])
t0 = time.perf_counter()
cs = []
for e in range(E):
    c, s, log_v0, _ = run_numba_exact(N, 0.5, T, seed=e)
    cs.append(c / np.median(np.abs(c)))
v = np.concatenate(cs)
t1 = time.perf_counter()
df, _, _ = stats.t.fit(v, floc=0.0)
t2 = time.perf_counter()
speeds = np.abs(v)

def hill(x, k):
    top = np.partition(x, x.size - k - 1)[x.size - k - 1:]
    xk = top.min()
    return k / np.sum(np.log(top[top > xk] / xk))

k = int(q * speeds.size)
alpha = hill(speeds, k)
rng = np.random.default_rng(0)
boot = [hill(speeds[rng.integers(0, speeds.size, speeds.size)], k) for _ in range(200)]
lo, hi = np.percentile(boot, [2.5, 97.5])
t3 = time.perf_counter()
print(json.dumps(dict(startup=t0 - t_start, simulate=t1 - t0, tfit=t2 - t1, hill=t3 - t2,
                      total=t3 - t0, n=df, alpha=alpha, alpha_lo=lo, alpha_hi=hi)))
"""


def _child(code, *args, numba_cache):
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""),
               NUMBA_CACHE_DIR=numba_cache)
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True,
                         text=True, env=env, cwd=ROOT)
    wall = time.perf_counter() - t0
    if out.returncode != 0:
        raise RuntimeError(out.stderr[-3000:])
    res = json.loads(out.stdout.strip().splitlines()[-1])
    res["process_wall"] = wall
    return res


def _cell(runs, key) -> str:
    """``median [min, max]`` of ``key`` over repeated runs, or the one value."""
    v = sorted(r[key] for r in runs)
    med = v[len(v) // 2] if len(v) % 2 else 0.5 * (v[len(v) // 2 - 1] + v[len(v) // 2])
    return f"{med:.1f}" if len(v) == 1 else f"{med:.1f} [{v[0]:.1f}, {v[-1]:.1f}]"


def _fresh() -> str:
    """An empty folder for one cache (removed when the interpreter exits)."""
    import atexit
    import shutil
    import tempfile

    path = tempfile.mkdtemp(prefix="tta_")
    atexit.register(shutil.rmtree, path, ignore_errors=True)
    return path


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=float, nargs="+", default=None, help="velocities V")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--skip-jax-above", type=float, default=1e6,
                    help="skip the JAX-backend main job above this many velocities (its "
                    "simulation is the slow part on a CPU)")
    ap.add_argument("--repeats", type=int, default=3, help="runs per cell (median reported)")
    ap.add_argument("--repeat-up-to", type=float, default=1e6,
                    help="repeat only up to this many velocities (one run above)")
    ap.add_argument("--out", default=os.path.join(HERE, "time_to_answer.md"))
    ap.add_argument("--json", default=os.path.join(HERE, "time_to_answer.json"),
                    help="raw results: every run of every cell")
    ap.add_argument("--from-json", default=None, metavar="PATH",
                    help="rewrite the block from a stored json (no runs)")
    args = ap.parse_args(argv)
    if args.from_json:
        with open(args.from_json) as fh:
            write_block_text(args.out, NAME, block(json.load(fh)), HEAD)
        return
    sizes = [int(s) for s in (args.sizes or ([8000] if args.quick else [80_000, 600_000]))]
    rec = start_record("time_to_answer.py", argv)
    rows = []
    for V in sizes:
        reps = args.repeats if V <= args.repeat_up_to else 1
        mj = {}
        for backend in ("numba", "jax"):
            if backend == "jax" and V > args.skip_jax_above:
                mj[backend] = None
                continue
            mj[backend] = [_child(MAIN_JOB, V, backend, numba_cache=_fresh()) for _ in range(reps)]
            print(V, backend, mj[backend], flush=True)
        ref = mj["numba"][0]
        hand_args = (ref["N"], ref["E"], ref["t"], 0.1, ROOT)
        hand = {"first run": [_child(BY_HAND, *hand_args, numba_cache=_fresh())
                              for _ in range(reps)]}
        print(V, "by hand", hand["first run"], flush=True)
        jax_cache, numba_main, numba_hand = _fresh(), _fresh(), _fresh()
        _child(MAIN_JOB, V, "numba", jax_cache, numba_cache=numba_main)  # fills both caches
        mj["numba, second run"] = [_child(MAIN_JOB, V, "numba", jax_cache,
                                          numba_cache=numba_main) for _ in range(reps)]
        print(V, "main job, second run", mj["numba, second run"], flush=True)
        _child(BY_HAND, *hand_args, numba_cache=numba_hand)  # fills numba's cache
        hand["second run"] = [_child(BY_HAND, *hand_args, numba_cache=numba_hand)
                              for _ in range(reps)]
        print(V, "by hand, second run", hand["second run"], flush=True)
        rows.append({"V": V, "ref": ref, "main": mj, "hand": hand})
    stored = roundtrip({"run": finish_record(rec), "python": platform.python_version(),
                        "repeats": args.repeats, "repeat_up_to": args.repeat_up_to,
                        "rows": rows})
    dump_json(args.json, stored)
    write_block_text(args.out, NAME, block(stored), HEAD)
    print("\n".join(render(stored)))


def note(stored):
    return (f"Python {stored['python']}; " + load_note(stored["run"])
            + f". Each pipeline in a fresh process, {stored['repeats']} runs per cell up to "
            f"{stored['repeat_up_to']:.0e} velocities and one above (median [min, max] where "
            "repeated); seconds from after the imports to the answer (compilation included); "
            "start-up (interpreter and imports) apart; process = the whole child process, "
            "start-up included, as a user waits for it; raw results (every run of every cell) "
            "in benchmarks/time_to_answer.json (`--from-json` rebuilds this block)")


def render(stored):
    """The table's lines from the stored runs (every run of every cell)."""
    lines = [
        "| velocities | setting (E x N, t) | pipeline | simulate s | infer s | total s | "
        "start-up s | process s | n [95%] | alpha = 2 sigma - 1 [95%] | diagnostics |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in stored["rows"]:
        V, ref, mj, hand = row["V"], row["ref"], row["main"], row["hand"]
        setting = f"{ref['E']} x {ref['N']}, t = {ref['t']:.3g}"
        for backend, runs in mj.items():
            name = f"main job, simulate backend={backend}, first run"
            if "second" in backend:
                name = "main job, backend=numba, second run (caches filled)"
            if runs is None:
                lines.append(f"| {V:.0e} | {setting} | {name} | skipped (--skip-jax-above) "
                             "| | | | | | | |")
                continue
            r = runs[0]
            lines.append(
                f"| {V:.0e} | {setting} | {name} | {_cell(runs, 'simulate')} | "
                f"{_cell(runs, 'infer')} | {_cell(runs, 'total')} | {_cell(runs, 'startup')} | "
                f"{_cell(runs, 'process_wall')} | {r['n']:.3f} [{r['n_lo']:.3f}, "
                f"{r['n_hi']:.3f}] | {r['alpha']:.3f} [{r['alpha_lo']:.3f}, {r['alpha_hi']:.3f}] "
                f"| {'ok' if all(x['ok'] for x in runs) else 'FAILED'} |"
            )
        for which, runs in hand.items():
            h = runs[0]
            runs = [dict(x, infer=x["tfit"] + x["hill"]) for x in runs]
            lines.append(
                f"| {V:.0e} | {setting} | by hand: numba loop, t.fit, Hill + bootstrap, {which} | "
                f"{_cell(runs, 'simulate')} | {_cell(runs, 'infer')} | {_cell(runs, 'total')} | "
                f"{_cell(runs, 'startup')} | {_cell(runs, 'process_wall')} | {h['n']:.3f} (point) "
                f"| {h['alpha']:.3f} [{h['alpha_lo']:.3f}, {h['alpha_hi']:.3f}] | none |"
            )
    return lines


def block(stored):
    """The generated block (markers included) for the stored json ``stored``."""
    return stored_block(NAME, stored["run"], note(stored), render(stored))


if __name__ == "__main__":
    main()
