"""Time and accuracy of analyze_series next to the peer recipe, on series of known n.

The series: :func:`superstat.inference.chi2_beta_series` (beta ~ chi-square(n),
mean 2, redrawn after geometric holding times of mean ``--hold`` samples,
Gaussian samples given beta). Two sizes (default 5e3 and 1e6 samples).

* superstat: :func:`superstat.inference.analyze_series` with its defaults
  (kurtosis T, window sums with each window's beta integrated out, composite
  weight, grid posteriors of the three classes, LOO by quadrature). Timed in
  a fresh process per size, after the imports and before the first call, so
  the time includes every compilation; CPU time is the process's.
* peer recipe (the ``Superstatistics`` repositories of LRydin and of
  schaefer-benjamin): the same kurtosis T, the plug-in beta ``1/var`` of each
  window, ``scipy.stats.gamma.fit`` (location 0) and ``n = 2 x shape``. Its
  interval, for the coverage column: the Fisher interval of the shape,
  windows read as independent exact betas (what the recipe implies).

Accuracy over ``--replicas`` series per size: bias of the point estimate
(posterior mean; the peer's fit) against the true n, with its standard error,
and the coverage of the 95% interval (HDI; the peer's Fisher interval).

Writes the block ``series`` of ``benchmarks/series.md`` and the raw results to
``benchmarks/series.json``.

Run: ``python benchmarks/bench_series.py`` (minutes on 2 cores);
``python benchmarks/bench_series.py --from-json benchmarks/series.json`` rebuilds the block
from the stored results without measuring.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
BETA0 = 2.0


def _series(n, size, hold, seed):
    from superstat.inference import chi2_beta_series

    rng = np.random.default_rng(seed)
    return chi2_beta_series(rng, n=n, beta0=BETA0, n_windows=max(1, size // hold),
                            window=hold)[0][:size]


def peer(u):
    """The peer recipe: kurtosis T, plug-in window betas, scipy gamma fit; Fisher interval."""
    from scipy import stats
    from scipy.special import polygamma

    from superstat.inference import beta_per_window, long_time_scale

    T, _, _ = long_time_scale(u)
    b = beta_per_window(u, max(4, int(round(T))))
    a, _, _ = stats.gamma.fit(b, floc=0)
    se = math.sqrt(a / (b.size * (a * float(polygamma(1, a)) - 1.0)))
    return {"n": 2 * a, "lo": 2 * (a - 1.96 * se), "hi": 2 * (a + 1.96 * se), "T": T}


def _timing_child(size, n, hold, seed):
    """Run in a fresh process: time one analyze_series call (compilation included)."""
    import jax

    jax.config.update("jax_enable_x64", True)
    from superstat.inference import analyze_series

    u = _series(n, size, hold, seed)
    t0, c0 = time.perf_counter(), time.process_time()
    res = analyze_series(u, seed=0)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    t1, c1 = time.perf_counter(), time.process_time()
    analyze_series(u, seed=1)
    wall2, cpu2 = time.perf_counter() - t1, time.process_time() - c1
    t0, c0 = time.perf_counter(), time.process_time()
    pr = peer(u)
    peer_wall, peer_cpu = time.perf_counter() - t0, time.process_time() - c0
    return {"peer_cpu": peer_cpu, "size": size, "wall_first": wall, "cpu_first": cpu,
            "wall_second": wall2, "cpu_second": cpu2, "peer_wall": peer_wall, "n": res.n,
            "verdict": res.verdict, "peer_n": pr["n"], "windows": int(res.sums.size)}


def _accuracy(size, n, hold, replicas, seed):
    import jax

    jax.config.update("jax_enable_x64", True)
    from superstat.inference import analyze_series

    rows = []
    for r in range(replicas):
        u = _series(n, size, hold, seed + 1000 + r)
        try:
            res = analyze_series(u, seed=r)
            pr = peer(u)
        except ValueError as exc:  # e.g. the kurtosis never reaches 3 on a short series
            rows.append({"refused": str(exc)})
            continue
        lo, hi = res.n["hdi95"]
        rows.append({"mean": res.n["mean"], "covers": bool(lo <= n <= hi),
                     "peer": pr["n"], "peer_covers": bool(pr["lo"] <= n <= pr["hi"]),
                     "verdict": res.verdict})
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[5000, 1_000_000])
    ap.add_argument("--n", type=float, default=3.0)
    ap.add_argument("--hold", type=int, default=500, help="mean holding time, samples")
    ap.add_argument("--replicas", type=int, nargs="+", default=[20, 5],
                    help="accuracy replicas per size (one number per size)")
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--child", type=int, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--no-write", action="store_true")
    ap.add_argument("--from-json", default=None, metavar="PATH",
                    help="rebuild the block of series.md from stored results (no measurement)")
    args = ap.parse_args(argv)
    if args.from_json:
        sys.path.insert(0, HERE)
        from _blocks import write_block_text

        with open(args.from_json) as fh:
            write_block_text(os.path.join(HERE, "series.md"), NAME, block(json.load(fh)), HEAD)
        return None
    if args.child is not None:
        print(json.dumps(_timing_child(args.child, args.n, args.hold, args.seed)))
        return None
    t_start = time.perf_counter()
    timing, acc = [], {}
    for size in args.sizes:
        p = subprocess.run([sys.executable, os.path.abspath(__file__), "--child", str(size),
                            "--n", str(args.n), "--hold", str(args.hold), "--seed",
                            str(args.seed)], capture_output=True, text=True, check=True)
        timing.append(json.loads(p.stdout.strip().splitlines()[-1]))
        print(timing[-1], flush=True)
    for size, reps in zip(args.sizes, args.replicas, strict=False):
        if reps > 0:
            acc[size] = _accuracy(size, args.n, args.hold, reps, args.seed)
            print(size, acc[size][-1], flush=True)
    wall = time.perf_counter() - t_start
    sys.path.insert(0, HERE)
    from _blocks import command_and_machine, dump_json, roundtrip, write_block_text

    cmd, machine = command_and_machine("bench_series.py", argv)
    stored = roundtrip({"command": cmd, "machine": machine, "wall_s": wall,
                        "load_end": os.getloadavg()[0], "cores": os.cpu_count() or 1,
                        "timing": timing, "accuracy": {str(k): v for k, v in acc.items()},
                        "args": vars(args)})
    if not args.no_write:
        write_block_text(os.path.join(HERE, "series.md"), NAME, block(stored), HEAD)
        dump_json(os.path.join(HERE, "series.json"), stored)
    print(block(stored))
    return timing, acc


NAME = "series"
HEAD = ("# Superstatistics of a series: time and accuracy\n\n"
        "Written by `benchmarks/bench_series.py` (its docstring says what is "
        "timed and how); raw results in `benchmarks/series.json`.\n")


def render(stored) -> list:
    """The table lines of the block from the stored results."""
    args = stored["args"]
    lines = ["| samples | windows | superstat first call (s, wall / CPU) | second call "
             "(s, wall / CPU) | peer recipe (s, wall / CPU) | superstat n [95% HDI] | peer n |",
             "|---|---|---|---|---|---|---|"]
    for t in stored["timing"]:
        s = t["n"]
        lines.append(f"| {t['size']} | {t['windows']} | {t['wall_first']:.1f} / "
                     f"{t['cpu_first']:.1f} | {t['wall_second']:.1f} / {t['cpu_second']:.1f} | "
                     f"{t['peer_wall']:.2f} / {t.get('peer_cpu', float('nan')):.2f} | "
                     f"{s['mean']:.2f} [{s['hdi95'][0]:.2f}, "
                     f"{s['hdi95'][1]:.2f}] | {t['peer_n']:.2f} |")
    acc = stored["accuracy"]
    missing = [str(size) for size in args["sizes"] if str(size) not in acc]
    lines += ["", f"Accuracy on series of known n = {args['n']:g} (mean holding time "
              f"{args['hold']} samples): bias of the point estimate (mean over replicas minus n, "
              "+- its standard error) and coverage of the 95% interval.", "",
              "| samples | replicas | superstat bias | superstat coverage | peer bias | "
              "peer coverage (Fisher interval) |", "|---|---|---|---|---|---|"]
    for size, all_rows in acc.items():
        rows = [r for r in all_rows if "refused" not in r]
        if len(rows) < len(all_rows):
            lines.append(f"| {size} | {len(all_rows)} ({len(all_rows) - len(rows)} refused) "
                         "| | | | |")
        if not rows:
            continue
        m = np.array([r["mean"] for r in rows])
        q = np.array([r["peer"] for r in rows])
        R = len(rows)
        se_m = m.std(ddof=1) / math.sqrt(R) if R > 1 else float("nan")
        se_q = q.std(ddof=1) / math.sqrt(R) if R > 1 else float("nan")
        lines.append(f"| {size} | {R} | {m.mean() - args['n']:+.2f} +- {se_m:.2f} | "
                     f"{sum(r['covers'] for r in rows)}/{R} | {q.mean() - args['n']:+.2f} +- "
                     f"{se_q:.2f} | {sum(r['peer_covers'] for r in rows)}/{R} |")
    if missing:
        lines += ["", f"Accuracy not run at {', '.join(missing)} samples in this run."]
    return lines


def block(stored) -> str:
    """The block ``series`` (markers included) from the stored json: what ``--from-json``
    writes."""
    sys.path.insert(0, HERE)
    from _blocks import generated_body

    load, ncpu = stored["load_end"], stored["cores"]
    note = (f"{stored['wall_s'] / 60:.1f} min wall, load average {load:.1f} at the end on "
            f"{ncpu} cores"
            + (" (the machine was shared: wall times are upper bounds, CPU times are the "
               "process's own)" if load > ncpu else ""))
    return generated_body(NAME, stored["command"], note, stored["machine"], render(stored))


if __name__ == "__main__":
    main()
