"""Time to a posterior of Beck's n with ESS >= 400, per speed-accuracy setting.

For N = 10^4, 10^5, 10^6 Student-t velocities with n = 3 (scaled to unit
variance, as the scaled gas velocities of Eq. (2)), each method of
``superstat.inference.fit`` (``nuts``, ``binned``, ``svi``, ``subsample``) is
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
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time

import numpy as np


def _time_method(method, v, seed):
    from models import beck_marginal
    from superstat.inference import fit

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
            return total, s, samples
        samples *= 2


START, END = "<!-- BEGIN bench_inference -->", "<!-- END bench_inference -->"


def _write_section(path, body):
    """Replace the generated section of ``path`` (kept between markers), keep the rest."""
    text = open(path).read() if os.path.exists(path) else "# Inference benchmarks\n\n"
    block = f"{START}\n{body}\n{END}"
    if START in text and END in text:
        a, b = text.index(START), text.index(END) + len(END)
        text = text[:a] + block + text[b:]
    else:
        text = text.rstrip() + "\n\n" + block + "\n"
    with open(path, "w") as fh:
        fh.write(text)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true")
    p.add_argument("--sizes", type=int, nargs="+", default=None)
    p.add_argument("--methods", nargs="+", default=["nuts", "binned", "svi", "subsample"])
    p.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "inference.md"))
    args = p.parse_args(argv)
    import superstat

    superstat.enable_x64()
    from scipy import stats

    from superstat.inference import pareto_conjugate, tail_data

    sizes = args.sizes or ([1000, 10_000] if args.quick else [10_000, 100_000, 1_000_000])
    load_before = os.getloadavg()
    rows, peers = [], []
    for N in sizes:
        rng = np.random.default_rng(N)
        v = rng.standard_t(3.0, N) / np.sqrt(3.0)
        for m in args.methods:
            wall, s, samples = _time_method(m, v, seed=1)
            rows.append((N, m, wall, s.ess, samples, s.mean, s.sd, (s.mean - 3.0) / s.sd))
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
    cmd = " ".join(["python benchmarks/bench_inference.py", *(argv if argv is not None else sys.argv[1:])])
    lines = [
        f"Command: `{cmd}`. "
        f"Machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}; "
        f"load average (1 min) {load_before[0]:.1f} before, {load_after[0]:.1f} after (cores "
        "shared with other jobs unless both are below 1). "
        "Data: Student-t, n = 3, unit variance (seed = N). Wall time includes compilation; "
        "2 chains, 500 warm-up, draws doubled until ESS(n) >= 400.",
        "",
        "| N | method | wall s | ESS(n) | draws/chain | mean n | sd n | bias / sd |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r[0]} | {r[1]} | {r[2]:.1f} | {r[3]:.0f} | {r[4]} | {r[5]:.4f} | "
            f"{r[6]:.4f} | {r[7]:+.2f} |"
        )
    lines += ["", "| N | peer | wall s | estimate |", "|---|---|---|---|"]
    for r in peers:
        lines.append(f"| {r[0]} | {r[1]} | {r[2]:.2f} | {r[3]:.4f} |")
    _write_section(args.out, "\n".join(lines))
    print("wrote", args.out)


if __name__ == "__main__":
    main()
