"""The impurity tail is set by the fluid, Eq. (21)-(22) of the seed paper.

A light or heavy impurity (mass ratio M/m) in a granular fluid of restitution
r, colliding with restitution r0 (docs/theory.md §4.1; impurities are test
particles that do not act back on the fluid). Eq. (22): the relative velocity
v_imp - v_fluid has a tail set by the fluid alone, so the impurity velocity
law inherits the fluid's exponent sigma whatever M/m. This script simulates
the impurity scene for a few mass ratios and infers sigma from the tails of
both populations (``models.power_law_tail``, fraction rule), printing the
posteriors side by side.

Run: ``python examples/impurity.py [--json out.json]``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--r", type=float, default=0.5)
    p.add_argument("--r0", type=float, default=0.5)
    p.add_argument("--mass-ratios", type=float, nargs="+", default=[0.5, 2.0])
    p.add_argument("--particles", type=int, default=10000)
    p.add_argument("--impurities", type=int, default=10000)
    p.add_argument("--ensembles", type=int, default=4)
    p.add_argument("--t", type=float, default=40.0)
    p.add_argument("--tail-q", type=float, default=0.05)
    p.add_argument("--samples", type=int, default=1000)
    p.add_argument("--warmup", type=int, default=500)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", default=None)
    args = p.parse_args(argv)

    import jax

    import superstat
    from superstat.collisions import simulate
    from superstat.inference import fit, independent_snapshots, tail_data
    from superstat.models import power_law_tail
    from superstat.scenes import Impurity

    superstat.enable_x64()
    t0 = time.perf_counter()
    rows = []
    for i, mr in enumerate(args.mass_ratios):
        run = simulate(
            jax.random.PRNGKey(args.seed + i),
            Impurity(r=args.r, r0=args.r0, mass_ratio=mr),
            n_particles=args.particles,
            n_impurities=args.impurities,
            times=[args.t],
            n_ensembles=args.ensembles,
            observe=("velocities",),
        )
        res = {"mass_ratio": mr}
        for label, arr in (("fluid", run.velocities), ("impurity", run.impurity_velocities)):
            c = independent_snapshots(np.asarray(arr))
            c = c / np.sqrt(np.mean(c**2))
            td = tail_data(c, q=args.tail_q)
            f = fit(
                power_law_tail,
                td.x,
                model_kwargs={"xmin": td.xmin},
                seed=args.seed,
                num_samples=args.samples,
                num_warmup=args.warmup,
            )
            s = f.summary["sigma"]
            res[label] = {
                "mean": s.mean,
                "hdi95": list(s.hdi95),
                "r_hat": s.r_hat,
                "ess": s.ess,
                "xmin": td.xmin,
                "ok": f.ok,
            }
        rows.append(res)
    out = {
        "rows": rows,
        "runtime_s": time.perf_counter() - t0,
        "scene": {"r": args.r, "r0": args.r0, "t": args.t},
        "settings": {
            "particles": args.particles,
            "impurities": args.impurities,
            "ensembles": args.ensembles,
            "tail_q": args.tail_q,
        },
    }
    print(f"{'M/m':>6} {'sigma fluid [95% HDI]':>28} {'sigma impurity [95% HDI]':>28}")
    for r in rows:
        f, m = r["fluid"], r["impurity"]
        print(
            f"{r['mass_ratio']:6.2f} {f['mean']:8.3f} [{f['hdi95'][0]:.3f}, {f['hdi95'][1]:.3f}]"
            f"      {m['mean']:8.3f} [{m['hdi95'][0]:.3f}, {m['hdi95'][1]:.3f}]"
        )
    print(f"runtime {out['runtime_s']:.1f} s")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=2)
    return out


if __name__ == "__main__":
    main(sys.argv[1:])
