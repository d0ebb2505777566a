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

import sys
import time

import numpy as np

from superstat.reporting import integer, number, parser, print_intervals, setup, write_json


def main(argv=None) -> dict:
    p = parser(__doc__)
    p.add_argument("--r", type=number(0.0, 1.0), default=0.95)
    p.add_argument("--mass-ratio", type=number(0.0, None, lo_open=True), default=0.01,
                   help="impurity over fluid mass")
    p.add_argument("--particles", type=integer(2), default=10000)
    p.add_argument("--impurities", type=integer(1), default=10000)
    p.add_argument("--ensembles", type=integer(1), default=2)
    p.add_argument("--t", type=number(0.0, None, lo_open=True), default=200.0)
    p.add_argument("--samples", type=integer(1), default=1000)
    p.add_argument("--warmup", type=integer(1), default=500)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", default=None)
    args = p.parse_args(argv)

    import jax

    from superstat.collisions import simulate
    from superstat.inference import fit, independent_snapshots, tail_data
    from superstat.models import generalised_lorentzian, lorentzian_sum, power_law_tail
    from superstat.scenes import Impurity

    setup()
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
    out = {
        "B2": fs.summary["B2"].as_dict(),
        "B3": fs.summary["B3"].as_dict(),
        "B4": fs.summary["B4"].as_dict(),
        "sigma_lorentzian": fg.summary["sigma"].as_dict(),
        "sigma_tail": ft.summary["sigma"].as_dict(),
        "P": (1 - args.r) / 2,
        "Q": Q,
        "runtime_s": time.perf_counter() - t0,
        "scene": {"r": args.r, "r0": args.r, "mass_ratio": args.mass_ratio, "t": args.t},
        "settings": {"impurities": args.impurities, "ensembles": args.ensembles},
    }
    print(f"P = {out['P']:.4f}, Q = {Q:.4f} (Eq. B1); {c.size} impurity velocities")
    print_intervals({k: out[k] for k in ("B2", "B3", "B4", "sigma_lorentzian", "sigma_tail")})
    print(f"runtime {out['runtime_s']:.1f} s")
    write_json(args.json, out)
    return out


if __name__ == "__main__":
    main(sys.argv[1:])
