"""Does Beck's n = 3 hold in the simulated 1D inelastic Maxwell gas?

The main job of the project, a command line over :func:`superstat.beck_test`,
which plans the run from the exact mean-field theory (settings not given are
chosen so that the expected finite-time bias of each quantity is at most 0.2
of its posterior sd; the bias is printed next to each interval, with a loud
warning and ``bias_warning: true`` when given settings break the rule),
simulates ``E`` independent gases (t counts collisions per particle) and
infers, with the ensembles as the independent units: Beck's n from the scaled
velocities (Student-t marginal, Eq. (12)), the tail exponent sigma above the
threshold leaving the fraction ``--tail-q`` (truncated generalised Lorentzian,
Eq. (14)) and n from beta = 1/S (chi-square, Eq. (10)); then the Beck test
(n = 3, Eq. (18) n = 2 sigma - 1, Savage-Dickey Bayes factor).

Truth: the exact scheme's scaling state has n = 3, sigma = 2 for every r < 1;
the batch scheme has its own stationary values. ``--scene mixture`` and
``--scene impurity`` run the same fits species by species against each
species' theory (docs/theory.md §10; a mixture species or an impurity has no
Student-t law, and the output says so). Calibration: benchmarks/calibration.md.

Run: ``python examples/beck_n3.py [--r R] [--seed S] [--json out.json]``;
``python examples/beck_n3.py --scene mixture --mass-ratio 4 --p 0.5 --r 0.5``;
``python examples/beck_n3.py --scene impurity --r 0.5 --r0 0.5 --impurity-mass 3``.
"""

from __future__ import annotations

import argparse
import re
import sys

from superstat.reporting import integer, number, output_file, output_folder, parser

SCENE_FLAGS = {"mixture": ("mass_ratio", "p", "r11", "r22", "r12"),
               "impurity": ("impurity_mass", "r0", "impurities")}


def _parse(argv):
    p = parser(__doc__)
    a = p.add_argument
    a("--scene", default="pure", choices=["pure", "mixture", "impurity"],
      help="pure gas (default), binary mixture, or fluid with impurities")
    a("--r", type=number(0.0, 1.0, hi_open=True), default=0.5,
      help="restitution, [0, 1) (r = 1 is elastic: no cooling); mixture: default of r11, r22, "
           "r12; impurity: the fluid's")
    a("--mass-ratio", type=number(0.0, None, lo_open=True), help="mixture: m2/m1 > 0 (default 4)")
    a("--p", type=number(0.0, 1.0, lo_open=True, hi_open=True),
      help="mixture: number fraction of species 1, (0, 1) (default 0.5)")
    for n in ("r11", "r22", "r12"):
        a(f"--{n}", type=number(0.0, 1.0), help=f"mixture: restitution {n}, [0, 1] (default --r)")
    a("--impurity-mass", type=number(0.0, None, lo_open=True),
      help="impurity: mass ratio M/m > 0 (default 3); |Q| < Q_c is required")
    a("--r0", type=number(0.0, 1.0), help="impurity: impurity-fluid restitution (default 0.5)")
    a("--impurities", type=integer(1), help="impurity: test particles per ensemble "
                                            "(default: as many as --particles)")
    a("--particles", type=integer(2), help="particles per ensemble (default: planned)")
    a("--ensembles", type=integer(1), help="independent ensembles (default: planned, 8)")
    a("--t", type=number(0.0, None, lo_open=True),
      help="time in collisions per particle (default: planned from the theory)")
    a("--method", default="exact", choices=["exact", "batch"],
      help="collision scheme (exact continuous time, or the batch scheme)")
    a("--backend", default="auto", choices=["auto", "jax", "numba"],
      help="collision backend: auto = the compiled CPU loop (numba) of either scheme on a "
           "CPU, JAX otherwise (equal in law; seeded results differ)")
    a("--fraction", type=number(0.0, 1.0, lo_open=True),
      help="batch scheme only: fraction per step (default 0.02)")
    a("--tail-q", type=number(0.0, 1.0, lo_open=True, hi_open=True), default=0.1,
      help="fraction of the speeds in the tail fit for sigma")
    a("--inference", default="auto", choices=["auto", "nuts", "binned"],
      help="auto: binned likelihood from 2e4 points on (same posterior, O(bins) cost)")
    a("--budget", type=number(0.0, None, lo_open=True), default=40.0,
      help="seconds of simulation the run may take at the nominal rate: planned settings "
           "fit it, given ones predicted to cost more are refused before any work")
    a("--samples", type=integer(1), default=1000, help="posterior draws per chain")
    a("--warmup", type=integer(1), default=400, help="warm-up iterations per chain")
    a("--chains", type=integer(2), default=2)
    a("--prior", default="gamma", choices=["gamma", "pc"], help="prior for n")
    a("--seed", type=integer(0), default=0)
    a("--outdir", default="beck_n3_output")
    a("--json", default=None, help="write the headline numbers here")
    a("--no-figures", action="store_true")
    a("--quiet", action="store_true", help="print only warnings")
    a("--compilation-cache", nargs="?", const="", default=None, metavar="DIR",
      help="keep JAX's compiled programs between runs (default folder: ~/.cache/superstat/jax, "
           "or $SUPERSTAT_CACHE_DIR), so a second run skips most compilation")
    args = p.parse_args(argv)
    for scene, names in SCENE_FLAGS.items():
        for n in names:
            if args.scene != scene and getattr(args, n) is not None:
                p.error(f"--{n.replace('_', '-')} applies only to --scene {scene}")
    if args.fraction is not None and args.method != "batch":
        p.error("--fraction applies only to --method batch")
    # the outputs are written after minutes of work: checked now, before any of it
    for flag, value, check in (("--json", args.json, output_file),
                               ("--outdir", None if args.no_figures else args.outdir,
                                output_folder)):
        if value is not None:
            try:
                check(value)
            except argparse.ArgumentTypeError as exc:
                p.error(f"argument {flag}: {exc}")
    return p, args


FLAGS = {"mass_ratio": "--impurity-mass", "n_particles": "--particles", "q": "--tail-q", "p": "--p",
         "n_ensembles": "--ensembles", "n_impurities": "--impurities", "budget_s": "--budget"}


def _as_flags(message: str) -> str:
    """The library's message with its parameter names as this script's flags."""
    return re.sub(r"\b(" + "|".join(FLAGS) + r")\b", lambda m: FLAGS[m.group(1)], message)


def _scene(args):
    from superstat import Impurity, Mixture, PureGas

    if args.scene == "pure":
        return PureGas(r=args.r)
    if args.scene == "mixture":
        r11, r22, r12 = (args.r if v is None else v for v in (args.r11, args.r22, args.r12))
        return Mixture(m1=1.0, m2=4.0 if args.mass_ratio is None else args.mass_ratio,
                       p=0.5 if args.p is None else args.p, r11=r11, r22=r22, r12=r12)
    return Impurity(r=args.r, r0=0.5 if args.r0 is None else args.r0,
                    mass_ratio=3.0 if args.impurity_mass is None else args.impurity_mass)


def main(argv=None) -> dict:
    import superstat
    from superstat.collisions.schemes import as_scheme
    from superstat.study.beck import check_before_run

    p, args = _parse(argv)
    try:  # a setting the library refuses is a usage error, raised before any work
        if args.compilation_cache is not None:
            superstat.enable_compilation_cache(args.compilation_cache or None)
        scene = _scene(args)
        plan = superstat.plan(scene, as_scheme(args.method, fraction=args.fraction),
                              n_particles=args.particles, n_ensembles=args.ensembles,
                              n_impurities=args.impurities, t=args.t, q=args.tail_q,
                              budget_s=args.budget, backend=args.backend)
        opts = dict(prior=args.prior, num_samples=args.samples, num_warmup=args.warmup,
                    num_chains=args.chains)
        check_before_run(plan, method=args.inference, seed=args.seed, **opts)
    except ValueError as e:
        p.error(_as_flags(str(e)))
    res = superstat.beck_test(scene, seed=args.seed, plan=plan, inference=args.inference, **opts)
    print(res.table(quiet=args.quiet))
    if not args.no_figures:
        res.plot(args.outdir)
    if args.json:
        res.write_json(args.json)
    return res.to_dict()


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]) and 0)
