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

Run (each ``r`` writes its own table between its markers in benchmarks/finite_n.md)::

    python benchmarks/finite_n.py
    python benchmarks/finite_n.py --r 0 --t 120 --sizes 5000 10000 --ensembles 128 96
    python benchmarks/finite_n.py --r 0.9 --t 2000 --sizes 5000 --ensembles 96
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
from _blocks import write_generated

HERE = os.path.dirname(os.path.abspath(__file__))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--r", type=float, default=0.5)
    p.add_argument("--t", type=float, default=200.0)
    p.add_argument("--sizes", type=int, nargs="+", default=[2500, 5000, 10000, 20000])
    p.add_argument("--ensembles", type=int, nargs="+", default=[128, 96, 64, 64])
    p.add_argument("--out", default=os.path.join(HERE, "finite_n.md"))
    args = p.parse_args(argv)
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
        cells = []
        for kind, d, off, truth, kw in (
            ("student_t", c, 0.0, 3.0 + mf["n_velocities"], {}),
            ("chi2", beta, 0.0, 3.0 + mf["n_beta"], {}),
            ("tail", x, 0.5, 2.0 + mf["sigma_tail"], {"xmin": xmin}),
        ):
            est = np.exp(per_ensemble_mle(kind, d, **kw).y) + off
            cells.append((est.mean() - truth, est.std(ddof=1) / np.sqrt(E)))
        law = finite_n_bias(N, args.r)
        rows.append((N, E, cells, law, time.perf_counter() - t0))
        print(N, E, cells, f"{rows[-1][-1]:.0f} s", flush=True)
    lines = [
        f"Mean-field finite-time bias at t = {args.t:g} (removed below): n (velocities) "
        f"{mf['n_velocities']:+.4f}, n (beta) {mf['n_beta']:+.4f}, sigma {mf['sigma_tail']:+.4f}.",
        "",
        "| N | ensembles | n (velocities) - 3 | n (beta) - 3 | sigma - 2 "
        "| law: n, sigma | seconds |",
        "|---|---|---|---|---|---|---|",
    ]
    for N, E, cells, law, sec in rows:
        c = " | ".join(f"{m:+.4f} ± {s:.4f}" for m, s in cells)
        lines.append(f"| {N} | {E} | {c} | {law['n_velocities']:+.4f}, "
                     f"{law['sigma_tail']:+.4f} | {sec:.0f} |")
    head = ("# Finite-N bias of the Beck-test estimates\n\n"
            "Mean excess of the per-ensemble maximum-likelihood estimates over the mean-field "
            "values at the run's time, ± its standard error over ensembles, against the planner's "
            "law `C(r) (5000/N)^(2/3)` (`superstat.planning.beck_plan.FINITE_N_BIAS`). "
            "One table per restitution r.\n\n")
    write_generated(args.out, f"finite_n r={args.r:g}", "finite_n.py", argv,
                    f"exact scheme, r = {args.r:g}, t = {args.t:g}", lines, head)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
