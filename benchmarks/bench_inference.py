"""Time to a posterior of Beck's n with ESS >= 400, per speed-accuracy setting.

For N = 10^4, 10^5, 10^6 Student-t velocities with n = 3 (scaled to unit
variance, as the scaled gas velocities of Eq. (2)), each method of
``superstat.inference.fit`` (``auto``, the default, ``nuts``, ``binned``, ``svi``,
``subsample``) is
timed from the call to the returned posterior (compilation included), with
the draws per chain raised (doubling, up to 4000) until the bulk ESS of n is
>= 400. Reported: wall time, ESS, posterior mean and sd of n, and the bias
(mean - 3) in units of the posterior sd. Peers: scipy's maximum likelihood
``stats.t.fit`` (estimate and time), and the ``powerlaw`` package's tail fit
(estimate of the tail exponent, converted to sigma = alpha/2, and time; note
that powerlaw by default searches xmin over every distinct value, a cost
that grows faster than N, so it is run on at most 10^5 points) against
``superstat.inference.tail_data`` + the conjugate Pareto posterior (O(N log N)).

Run (rewrites the block between ``<!-- BEGIN bench_inference -->`` and
``<!-- END bench_inference -->`` in benchmarks/inference.md):

    python benchmarks/bench_inference.py            # 10^4, 10^5, 10^6
    python benchmarks/bench_inference.py --quick    # 10^3, 10^4

``--posterior-1e6`` (block ``bench_inference_1e6``): the posterior of n from
10^6 velocities by ``fit``'s default (``Auto``, which on Beck's marginal
with this many points is grid quadrature of the binned likelihood) and by
``fit(method="binned")`` (with ``--with-nuts``), each fit in a fresh Python process (so nothing
compiled earlier in this process helps), timed from the call to the returned
posterior (compilation included), against scipy's ``stats.t.fit`` of the same
data in this process; interleaved repeats. Each route runs with an empty
persistent compilation cache (``superstat.enable_compilation_cache`` on a
fresh folder) and again with the cache filled by the previous row. Raw
results go to ``benchmarks/inference_1e6.json``. ``--quick`` uses 10^5 velocities.

    python benchmarks/bench_inference.py --posterior-1e6

Each run keeps its raw results (``inference_methods.json``, ``inference_1e6.json``: every
row, with the command and the machine); ``--from-json`` rebuilds the blocks from them
without measuring:

    python benchmarks/bench_inference.py --from-json benchmarks/inference_methods.json \
        benchmarks/inference_1e6.json
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _blocks import (  # noqa: E402
    command_and_machine,
    dump_json,
    generated_body,
    roundtrip,
    write_block_text,
)

NAME, NAME_1E6 = "bench_inference", "bench_inference_1e6"


def _time_method(method, v, seed):
    from superstat.inference import fit
    from superstat.models import beck_marginal

    samples = 500
    total = 0.0
    while True:
        t0 = time.perf_counter()
        r = fit(
            beck_marginal,
            v,
            method=method,
            num_samples=samples,
            num_warmup=500,
            seed=seed,
            on_fail="ignore",
        )
        total += time.perf_counter() - t0  # every attempt counts towards the time
        s = r.summary["n"]
        if s.ess >= 400 or samples >= 4000:
            return total, s, samples, r.info["method"]
        samples *= 2


HEAD = "# Inference: measured figures\n"


def _note_methods(stored) -> str:
    lb, la = stored["load"]
    return (f"machine load average (1 min) {lb:.1f} before, {la:.1f} "
            "after (2 cores shared with other jobs unless both are below 1). Data: Student-t, "
            "n = 3, unit variance (seed = N). Wall time includes compilation; 2 chains, 500 "
            "warm-up, draws doubled until ESS(n) >= 400 (every attempt counted); 'method run': "
            "what fit ran (auto: its choice)")


def _lines_methods(stored) -> list:
    lines = [
        "| N | method | method run | wall s | ESS(n) | draws/chain | mean n | sd n | bias / sd |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in stored["rows"]:
        lines.append(
            f"| {r[0]} | {r[1]} | {r[8]} | {r[2]:.1f} | {r[3]:.0f} | {r[4]} | {r[5]:.4f} | "
            f"{r[6]:.4f} | {r[7]:+.2f} |"
        )
    lines += ["", "| N | peer | wall s | estimate |", "|---|---|---|---|"]
    for r in stored["peers"]:
        lines.append(f"| {r[0]} | {r[1]} | {r[2]:.2f} | {r[3]:.4f} |")
    return lines


def _note_1e6(stored) -> str:
    import statistics

    rows = stored["rows"]
    ref = statistics.median(r["wall"] for r in rows["scipy stats.t.fit (this process)"])
    default_w = [r["wall"] for r in rows["fit default (Auto), empty cache"]]
    verdict = ("at most" if statistics.median(default_w) <= ref else "MORE than")
    lb, la = stored["load"]
    return (f"machine load average (1 min) {lb:.1f} before, {la:.1f} "
            f"after (2 cores shared with other jobs unless both are below 1). Data: "
            f"{stored['n_data']:.0e} Student-t velocities, n = 3, unit variance (seed = N). Wall "
            f"s: median [min, max] of {stored['repeats']} interleaved repeats, from the call to "
            "the posterior, compilation included, each fit in a fresh process (its Python and "
            "JAX start-up not counted, nor scipy's import); posterior mean, sd, ESS and r_hat of "
            f"n from the last repeat (scipy: its estimate). The default, with an empty cache, "
            f"took {verdict} scipy's time (median against median)")


def _lines_1e6(stored) -> list:
    import statistics

    rows = stored["rows"]
    ref = statistics.median(r["wall"] for r in rows["scipy stats.t.fit (this process)"])
    lines = [
        "| route | method run | wall s | vs scipy | mean n | sd n | ESS(n) | r_hat | ok |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, rs in rows.items():
        w = [r["wall"] for r in rs]
        last = rs[-1]
        lines.append(
            f"| {name} | {last['method']} | {statistics.median(w):.2f} [{min(w):.2f}, "
            f"{max(w):.2f}] | {statistics.median(w) / ref:.2f}x | {last['mean']:.4f} | "
            f"{last['sd']:.4f} | {last['ess']:.0f} | {last['r_hat']:.3f} | {last['ok']} |"
        )
    return lines


def block(stored) -> str:
    """The block (markers included) that the stored json ``stored`` gives: ``bench_inference``
    for ``inference_methods.json``, ``bench_inference_1e6`` for ``inference_1e6.json`` (the
    one with ``n_data``); what ``--from-json`` writes."""
    if "n_data" in stored:
        return generated_body(NAME_1E6, stored["command"], _note_1e6(stored), stored["machine"],
                              _lines_1e6(stored))
    return generated_body(NAME, stored["command"], _note_methods(stored), stored["machine"],
                          _lines_methods(stored))

_CHILD = """
import json, sys, time
import numpy as np
import superstat
superstat.enable_x64()
if sys.argv[1]:
    superstat.enable_compilation_cache(sys.argv[1])
from superstat.models import beck_marginal
from superstat.inference import fit
v = np.load(sys.argv[2])
t0 = time.perf_counter()
opts = dict(num_warmup=int(sys.argv[3]), num_samples=int(sys.argv[4]), seed=1, on_fail="ignore")
if sys.argv[5] != "default":
    opts["method"] = sys.argv[5]
r = fit(beck_marginal, v, **opts)
wall = time.perf_counter() - t0
s = r.summary["n"]
print(json.dumps(dict(wall=wall, mean=s.mean, sd=s.sd, ess=s.ess, r_hat=s.r_hat, ok=r.ok,
                      method=r.info["method"], settings=repr(r.info["settings"]))))
"""


def posterior_1e6(args, argv):
    """The ``--posterior-1e6`` table (see the module docstring)."""
    import json
    import subprocess
    import tempfile

    from scipy import stats

    n_data = 100_000 if args.quick else 1_000_000
    rng = np.random.default_rng(n_data)
    v = rng.standard_t(3.0, n_data) / np.sqrt(3.0)
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    tmp = tempfile.mkdtemp(prefix="bench_inference_")
    data = os.path.join(tmp, "v.npy")
    np.save(data, v)
    env = dict(os.environ, PYTHONPATH=root + os.pathsep + os.environ.get("PYTHONPATH", ""))

    def child(cache, warmup, draws, method="binned"):
        out = subprocess.run([sys.executable, "-c", _CHILD, cache, data, str(warmup), str(draws),
                              method],
                             capture_output=True, text=True, env=env, cwd=root, check=True)
        return json.loads(out.stdout.strip().splitlines()[-1])

    scipy_row = "scipy stats.t.fit (this process)"
    routes = {"fit default (Auto), empty cache": ("default", 500, 1000, "d"),
              "fit default (Auto), filled cache": ("default", 500, 1000, "d")}
    if args.with_nuts:
        routes.update({"binned NUTS 500+1000, empty cache": ("binned", 500, 1000, "b"),
                       "binned NUTS 500+1000, filled cache": ("binned", 500, 1000, "b")})
    rows = {scipy_row: [], **{k: [] for k in routes}}
    load_before = os.getloadavg()
    for rep in range(args.repeats):
        t0 = time.perf_counter()
        df, _, _ = stats.t.fit(v, floc=0.0)
        rows[scipy_row].append(
            dict(wall=time.perf_counter() - t0, mean=df, sd=float("nan"), ess=float("nan"),
                 r_hat=float("nan"), ok=True, method="scipy", settings="floc=0"))
        for name, (method, warm, draws, tag) in routes.items():
            cache = os.path.join(tmp, f"cache-{tag}{rep}")
            rows[name].append(child(cache, warm, draws, method))
        print({k: round(r[-1]["wall"], 2) for k, r in rows.items()}, flush=True)
    load_after = os.getloadavg()
    cmd, machine = command_and_machine("bench_inference.py", argv)
    stored = roundtrip({"command": cmd, "machine": machine, "n_data": n_data,
                        "repeats": args.repeats, "load": [load_before[0], load_after[0]],
                        "rows": rows})
    dump_json(os.path.join(os.path.dirname(args.out), "inference_1e6.json"), stored)
    write_block_text(args.out, NAME_1E6, block(stored), HEAD)
    print(block(stored))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true")
    p.add_argument("--posterior-1e6", action="store_true", help="the 10^6-point table only")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--with-nuts", action="store_true",
                   help="--posterior-1e6: add binned NUTS rows (minutes per repeat)")
    p.add_argument("--sizes", type=int, nargs="+", default=None)
    p.add_argument("--methods", nargs="+",
                   default=["auto", "nuts", "binned", "grid", "svi", "subsample"])
    p.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "inference.md"))
    p.add_argument("--from-json", nargs="+", default=None, metavar="PATH",
                   help="rebuild the blocks from stored results (inference_methods.json, "
                        "inference_1e6.json); nothing is measured")
    args = p.parse_args(argv)
    if args.from_json:
        for path in args.from_json:
            with open(path) as fh:
                stored = json.load(fh)
            write_block_text(args.out, NAME_1E6 if "n_data" in stored else NAME, block(stored),
                             HEAD)
        return None
    import superstat

    superstat.enable_x64()
    if args.posterior_1e6:
        return posterior_1e6(args, argv)
    from scipy import stats

    from superstat.inference import pareto_conjugate, tail_data

    sizes = args.sizes or ([1000, 10_000] if args.quick else [10_000, 100_000, 1_000_000])
    load_before = os.getloadavg()
    rows, peers = [], []
    for N in sizes:
        rng = np.random.default_rng(N)
        v = rng.standard_t(3.0, N) / np.sqrt(3.0)
        for m in args.methods:
            wall, s, samples, ran = _time_method(m, v, seed=1)
            rows.append((N, m, wall, s.ess, samples, s.mean, s.sd, (s.mean - 3.0) / s.sd, ran))
            print(rows[-1], flush=True)
        t0 = time.perf_counter()
        df, loc, scale = stats.t.fit(v, floc=0.0)
        peers.append((N, "scipy stats.t.fit (n)", time.perf_counter() - t0, df))
        t0 = time.perf_counter()
        td = tail_data(v, q=0.05)
        sh, rt = pareto_conjugate(td.x, td.xmin)
        peers.append(
            (
                N,
                "tail_data + conjugate (sigma, q=0.05)",
                time.perf_counter() - t0,
                0.5 * (sh / rt + 1.0),
            )
        )
        try:
            import powerlaw

            if N <= 10_000:  # its xmin search over every distinct value: 27 s at 10^4, superlinear
                t0 = time.perf_counter()
                f = powerlaw.Fit(np.abs(v), verbose=False)
                peers.append(
                    (
                        N,
                        "powerlaw.Fit (sigma = alpha/2)",
                        time.perf_counter() - t0,
                        f.power_law.alpha / 2.0,
                    )
                )
        except ImportError:
            peers.append(
                (N, "powerlaw (not installed: pip install powerlaw)", float("nan"), float("nan"))
            )
        print(peers[-3:], flush=True)
    load_after = os.getloadavg()
    cmd, machine = command_and_machine("bench_inference.py", argv)
    stored = roundtrip({"command": cmd, "machine": machine, "rows": rows, "peers": peers,
                        "load": [load_before[0], load_after[0]]})
    dump_json(os.path.join(os.path.dirname(args.out), "inference_methods.json"), stored)
    write_block_text(args.out, NAME, block(stored), HEAD)
    print("wrote", args.out)


if __name__ == "__main__":
    main()
