"""Finite-N bias of the per-ensemble estimates of n and sigma on the pure gas.

The one-particle law of a finite gas of N particles is not the mean-field
law: for each N the script simulates E ensembles (exact scheme, r = 0.5,
t = 200, long enough that the mean-field finite-time bias is below 0.003,
see ``superstat.planning.pseudo_true``), estimates n (velocities, Student-t),
n (beta = 1/S, chi-square) and sigma (truncated Lorentzian tail, q = 0.1)
per ensemble by maximum likelihood (stage 1 of
``superstat.inference.ensemble_fit``), and reports the mean excess over the
scaling-state values 3, 3, 2 with its standard error (scatter over
ensembles), after removing the mean-field finite-time bias at ``t``
(``superstat.planning.expected_bias``, shown in its own column). The
planner's ``FINITE_N_BIAS`` law ``C(r) (5000/N)^(2/3)`` comes from these
tables, one per ``r``.

Run (each ``r`` writes its own table between its markers in benchmarks/finite_n.md and
every ensemble's estimates, the raw results, to benchmarks/finite_n_r<r>.json;
``--from-json benchmarks/finite_n_r0.5.json`` rebuilds a table from them)::

    python benchmarks/finite_n.py
    python benchmarks/finite_n.py --r 0 --t 120 --sizes 5000 10000 --ensembles 128 96
    python benchmarks/finite_n.py --r 0.9 --t 2000 --sizes 5000 --ensembles 96
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np
from _blocks import (
    dump_json,
    finish_record,
    load_note,
    roundtrip,
    start_record,
    stored_block,
    write_block_text,
)

HERE = os.path.dirname(os.path.abspath(__file__))


HEAD = ("# Finite-N bias of the Beck-test estimates\n\n"
        "Mean excess of the per-ensemble maximum-likelihood estimates over the mean-field "
        "values at the run's time, ± its standard error over ensembles, against the planner's "
        "law `C(r) (5000/N)^(2/3)` (`superstat.planning.beck_plan.FINITE_N_BIAS`). "
        "One table per restitution r.\n\n")
KEYS = ("n_velocities", "n_beta", "sigma_tail")


def json_path(r: float) -> str:
    """The raw results of the table for restitution ``r`` (one json per table)."""
    return os.path.join(HERE, f"finite_n_r{r:g}.json")


def name(stored: dict) -> str:
    return f"finite_n r={stored['r']:g}"


def render(stored: dict) -> list:
    """The lines of the table from the stored per-ensemble estimates."""
    mf = stored["mean_field_bias"]
    lines = [
        f"Mean-field finite-time bias at t = {stored['t']:g} (removed below): n (velocities) "
        f"{mf['n_velocities']:+.4f}, n (beta) {mf['n_beta']:+.4f}, sigma {mf['sigma_tail']:+.4f}.",
        "",
        "| N | ensembles | n (velocities) - 3 | n (beta) - 3 | sigma - 2 "
        "| law: n, sigma | seconds |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in stored["rows"]:
        cells = []
        for k in KEYS:
            d = np.asarray(row["estimates"][k], float) - row["truth"][k]
            cells.append(f"{d.mean():+.4f} ± {d.std(ddof=1) / np.sqrt(d.size):.4f}")
        law = row["law"]
        lines.append(f"| {row['N']} | {row['E']} | {' | '.join(cells)} | "
                     f"{law['n_velocities']:+.4f}, {law['sigma_tail']:+.4f} | "
                     f"{row['seconds']:.0f} |")
    return lines


def note(stored: dict) -> str:
    return (f"exact scheme, r = {stored['r']:g}, t = {stored['t']:g}; seconds: simulation and "
            "fits of one row (the first row includes compilation); " + load_note(stored["run"])
            + "; raw per-ensemble estimates in benchmarks/"
            + os.path.basename(json_path(stored["r"])) + " (`--from-json` rebuilds this block)")


def block(stored: dict) -> str:
    """The generated block (markers included) for the stored json ``stored``."""
    return stored_block(name(stored), stored["run"], note(stored), render(stored))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--r", type=float, default=0.5)
    p.add_argument("--t", type=float, default=200.0)
    p.add_argument("--sizes", type=int, nargs="+", default=[2500, 5000, 10000, 20000])
    p.add_argument("--ensembles", type=int, nargs="+", default=[128, 96, 64, 64])
    p.add_argument("--out", default=os.path.join(HERE, "finite_n.md"))
    p.add_argument("--json", default=None,
                   help="raw results: every ensemble's estimates (default "
                   "benchmarks/finite_n_r<r>.json)")
    p.add_argument("--from-json", default=None, metavar="PATH",
                   help="rewrite the block of a stored json (no simulation)")
    args = p.parse_args(argv)
    if args.from_json:
        with open(args.from_json) as fh:
            stored = json.load(fh)
        write_block_text(args.out, name(stored), block(stored), HEAD)
        return
    if len(args.sizes) != len(args.ensembles):
        p.error("--sizes and --ensembles must have the same length")
    rec = start_record("finite_n.py", argv)
    import jax

    import superstat
    from superstat.collisions import simulate
    from superstat.inference.ensemble_fit import per_ensemble_mle
    from superstat.inference.pure_gas import ensemble_tail
    from superstat.planning.beck_plan import expected_bias, finite_n_bias
    from superstat.scenes import PureGas

    superstat.enable_x64()
    _, mf = expected_bias(args.r, args.t, method="exact")
    rows = []
    for N, E in zip(args.sizes, args.ensembles, strict=True):
        t0 = time.perf_counter()
        run = simulate(jax.random.PRNGKey(N), PureGas(r=args.r), n_particles=N, times=[args.t],
                       n_ensembles=E, method="exact", observe=("velocities", "S"))
        c = np.asarray(run.velocities)[:, -1, :]
        beta = 1.0 / np.asarray(run.S)[:, -1, :]
        x, xmin = ensemble_tail(c, 0.1)
        est, truth = {}, {}
        for kind, key, d, off, base, kw in (
            ("student_t", "n_velocities", c, 0.0, 3.0, {}),
            ("chi2", "n_beta", beta, 0.0, 3.0, {}),
            ("tail", "sigma_tail", x, 0.5, 2.0, {"xmin": xmin}),
        ):
            est[key] = np.exp(per_ensemble_mle(kind, d, **kw).y) + off
            truth[key] = base + mf[key]
        rows.append({"N": N, "E": E, "estimates": est, "truth": truth,
                     "law": finite_n_bias(N, args.r), "seconds": time.perf_counter() - t0})
        print(N, E, {k: f"{v.mean() - truth[k]:+.4f}" for k, v in est.items()},
              f"{rows[-1]['seconds']:.0f} s", flush=True)
    stored = roundtrip({"run": finish_record(rec), "r": args.r, "t": args.t,
                        "mean_field_bias": mf, "rows": rows})
    dump_json(args.json or json_path(args.r), stored)
    write_block_text(args.out, name(stored), block(stored), HEAD)
    print("\n".join(render(stored)))


if __name__ == "__main__":
    main()
