"""The impurity tail is set by the fluid, Eq. (21)-(22) of the seed paper.

A light or heavy impurity (mass ratio M/m) in a granular fluid of restitution
r, colliding with restitution r0 (docs/theory.md §4.1; impurities are test
particles that do not act back on the fluid). Eq. (22): the relative velocity
v_imp - v_fluid has a tail set by the fluid alone, so the impurity inherits
the fluid's c^-4 tail (sigma_theory = 2) whatever M/m, with an amplitude and
a temperature ratio theta = <w^2>/<v^2> that depend on M/m.

For each mass ratio the script plans the run from the theory (time to the
late-time state of the mean-field law, sizes; ``superstat.planning.
species_plan``), simulates the exact scheme, and runs the species Beck test
(``superstat.inference.species.species_beck``): n from the velocities, sigma
from the tail (truncated generalised Lorentzian above the fraction q of each
species' speeds) and n from beta = 1/S, for fluid and impurity, each next to
the theory's value, the mean-field pseudo-true value at t and its expected
bias. The impurity has no Student-t law (the fit then measures a model that
does not hold); the script says so.

Run: ``python examples/impurity.py [--mass-ratios 0.5 2] [--json out.json]``.
"""

from __future__ import annotations

import sys
import time


def main(argv=None) -> dict:
    from superstat.reporting import integer, number, parser, setup, write_json

    p = parser(__doc__)
    p.add_argument("--r", type=number(0.0, 1.0, hi_open=True), default=0.5,
                   help="fluid restitution, in [0, 1)")
    p.add_argument("--r0", type=number(0.0, 1.0), default=0.5,
                   help="impurity-fluid restitution, in [0, 1]")
    p.add_argument("--mass-ratios", type=number(0.0, None, lo_open=True), nargs="+",
                   default=[0.5, 2.0], help="impurity mass over fluid mass, each > 0")
    p.add_argument("--particles", type=integer(2), default=None,
                   help="fluid particles per ensemble")
    p.add_argument("--impurities", type=integer(1), default=None, help="impurities per ensemble")
    p.add_argument("--ensembles", type=integer(1), default=None)
    p.add_argument("--t", type=number(0.0, None, lo_open=True), default=None,
                   help="time in mean collisions per particle (default: planned)")
    p.add_argument("--tail-q", type=number(0.0, 1.0, lo_open=True, hi_open=True), default=0.1)
    p.add_argument("--samples", type=integer(1), default=1000)
    p.add_argument("--warmup", type=integer(1), default=400)
    p.add_argument("--seed", type=integer(0), default=0)
    p.add_argument("--json", default=None)
    args = p.parse_args(argv)

    import jax

    from superstat.collisions import simulate
    from superstat.inference.species import species_beck
    from superstat.planning.species_plan import plan_species_run
    from superstat.reporting import print_species_report
    from superstat.scenes import Impurity
    from superstat.theory.impurity import impurity_critical_Q as critical_q

    setup()
    t0 = time.perf_counter()
    for mr in args.mass_ratios:  # refuse a mass ratio without a scaling state before any work
        Q = (mr - args.r0) / (mr + 1.0)
        if abs(Q) >= critical_q(args.r):
            p.error(f"--mass-ratios {mr:g} with --r0 {args.r0:g} gives |Q| = {abs(Q):.4f} >= "
                    f"Q_c = {critical_q(args.r):.4f} at --r {args.r:g}: no scaling state")
    rows = []
    for i, mr in enumerate(args.mass_ratios):
        scene = Impurity(r=args.r, r0=args.r0, mass_ratio=mr)
        plan = plan_species_run(scene, n_particles=args.particles, n_impurities=args.impurities,
                                n_ensembles=args.ensembles, t=args.t, q=args.tail_q)
        run = simulate(jax.random.PRNGKey(args.seed + i), scene, n_particles=plan.n_particles,
                       n_impurities=plan.n_impurities, times=[plan.t],
                       n_ensembles=plan.n_ensembles, method="exact",
                       observe=("velocities", "S"), backend="auto")
        res = species_beck(run, plan, q=args.tail_q, num_warmup=args.warmup,
                           num_samples=args.samples, seed=args.seed + i)
        print(f"\nM/m = {mr:g}: {plan.n_ensembles} ensembles x {plan.n_particles} fluid + "
              f"{plan.n_impurities} impurities, t = {plan.t:.4g} (planned: "
              f"{', '.join(plan.chosen) or 'none'})")
        print_species_report(res, plan, tail_q=args.tail_q)
        rows.append({"mass_ratio": mr, "t": plan.t, "n_particles": plan.n_particles,
                     "n_impurities": plan.n_impurities, "n_ensembles": plan.n_ensembles,
                     "bias_warning": not plan.ok, **res})
    out = {"rows": rows, "runtime_s": time.perf_counter() - t0,
           "scene": {"r": args.r, "r0": args.r0}, "tail_q": args.tail_q, "seed": args.seed}
    print(f"\nruntime {out['runtime_s']:.1f} s")
    write_json(args.json, out)
    return out


if __name__ == "__main__":
    main(sys.argv[1:])
