"""Appendix B of the seed: is B^(2) small, and does the sampled range look like sigma ~ 3?

The seed argues that at the parameters of Marconi & Puglisi (very light
impurities, r = 0.95; Eq. (B1): P = (1 - r)/2, Q ~ -r) the coefficient B^(2)
of the leading term (1 + c^2)^-2 in Eq. (3) nearly cancels, Eq. (B2)-(B4), so
that over the range a simulation samples the law looks like the next term,
(1 + c^2)^-3, i.e. sigma ~ 3 in Eq. (4). Note (docs/theory.md §4.2) that
the series ansatz behind Eq. (B3) holds only for Q >= 0, and Q < 0 here, so
the claim is tested on simulated impurity velocities, not on the formula:

- the sum of Lorentzian powers (``models.lorentzian_sum``, m = 2..4, weights
  >= 0) gives posteriors of B^(2), B^(3), B^(4) in units where P is normalised;
- the generalised Lorentzian (``models.generalised_lorentzian``) gives the
  apparent sigma over the sampled range;
- the tail model gives sigma above the top-5% threshold.

Run: ``python examples/appendix_b.py [--json out.json]``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--r", type=float, default=0.95)
    p.add_argument("--mass-ratio", type=float, default=0.01, help="impurity over fluid mass")
    p.add_argument("--particles", type=int, default=10000)
    p.add_argument("--impurities", type=int, default=10000)
    p.add_argument("--ensembles", type=int, default=2)
    p.add_argument("--t", type=float, default=200.0)
    p.add_argument("--samples", type=int, default=1000)
    p.add_argument("--warmup", type=int, default=500)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", default=None)
    args = p.parse_args(argv)

    import jax

    import superstat
    from models import generalised_lorentzian, lorentzian_sum, power_law_tail
    from superstat.collisions import simulate
    from superstat.inference import fit, independent_snapshots, tail_data
    from superstat.scenes import Impurity

    superstat.enable_x64()
    t0 = time.perf_counter()
    run = simulate(
        jax.random.PRNGKey(args.seed),
        Impurity(r=args.r, r0=args.r, mass_ratio=args.mass_ratio),
        n_particles=args.particles,
        n_impurities=args.impurities,
        times=[args.t],
        n_ensembles=args.ensembles,
        observe=("velocities",),
    )
    c = independent_snapshots(np.asarray(run.impurity_velocities))
    c = c / np.sqrt(np.mean(c**2))
    common = dict(seed=args.seed, num_samples=args.samples, num_warmup=args.warmup)
    fs = fit(lorentzian_sum, c, **common)
    fg = fit(generalised_lorentzian, c, **common)
    td = tail_data(c, q=0.05)
    ft = fit(power_law_tail, td.x, model_kwargs={"xmin": td.xmin}, **common)
    Q = 1.0 - (1.0 + args.r) / (1.0 + args.mass_ratio)

    def e(s):
        return {"mean": s.mean, "hdi95": list(s.hdi95), "r_hat": s.r_hat, "ess": s.ess}

    out = {
        "B2": e(fs.summary["B2"]),
        "B3": e(fs.summary["B3"]),
        "B4": e(fs.summary["B4"]),
        "sigma_lorentzian": e(fg.summary["sigma"]),
        "sigma_tail": e(ft.summary["sigma"]),
        "P": (1 - args.r) / 2,
        "Q": Q,
        "runtime_s": time.perf_counter() - t0,
        "scene": {"r": args.r, "r0": args.r, "mass_ratio": args.mass_ratio, "t": args.t},
        "settings": {"impurities": args.impurities, "ensembles": args.ensembles},
    }
    print(f"P = {out['P']:.4f}, Q = {Q:.4f} (Eq. B1); {c.size} impurity velocities")
    for k in ("B2", "B3", "B4", "sigma_lorentzian", "sigma_tail"):
        s = out[k]
        print(
            f"{k:>18}: {s['mean']:.4f} [{s['hdi95'][0]:.4f}, {s['hdi95'][1]:.4f}] "
            f"r_hat {s['r_hat']:.3f} ess {s['ess']:.0f}"
        )
    print(f"runtime {out['runtime_s']:.1f} s")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=2)
    return out


if __name__ == "__main__":
    main(sys.argv[1:])
