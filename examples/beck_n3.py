"""Does Beck's n = 3 hold in the simulated 1D inelastic Maxwell gas?

The main job of the project. For a pure-gas scene (restitution ``--r``) it

1. **plans the run from the theory** (:func:`superstat.planning.plan_beck_run`):
   every setting the user does not give (time ``--t``, ``--particles``,
   ``--ensembles``) is chosen so that the expected finite-time (and, for
   ``--method batch``, time-step) bias of each inferred quantity is at most
   0.2 of its expected posterior sd; the bias comes from the exact mean-field
   law at time t (:mod:`superstat.planning.estimands`), so it is printed and
   written to the JSON next to each interval, with a loud warning and
   ``bias_warning: true`` when given settings break the rule;
2. simulates ``E`` independent gases (``superstat.collisions.simulate``, t
   counts collisions per particle), one snapshot each at the final time;
3. infers, with the ensembles as the independent units
   (:func:`superstat.inference.beck_analysis`, hierarchical models with a
   scale and a shape per ensemble): Beck's n from the scaled velocities
   (Student-t marginal, Eq. (12)); the tail exponent sigma from the speeds
   above the threshold leaving the fraction ``--tail-q`` (truncated
   generalised Lorentzian, no threshold bias for Eq. (2)); n from
   beta = 1/S, the per-particle inverse conditional variance (chi-square,
   Eq. (10));
4. runs the Beck test (n, 2 sigma - 1 from Eq. (18), their difference, 95%
   HDI, Savage-Dickey Bayes factor for n = 3), prints a table and saves figures.

Truth: the exact scheme's scaling state has n = 3, sigma = 2 for every r < 1;
the batch scheme's own stationary law has its own values
(:func:`superstat.planning.beck_plan.truth`), which the intervals then test.
Calibration over replicas: ``benchmarks/calibration.md``.

Other scenes (``--scene mixture`` or ``--scene impurity``): the same three
fits species by species (:func:`superstat.inference.species.species_beck`),
against the theory of each species (:func:`superstat.planning.species_plan.plan_species_run`,
docs/theory.md §10): the tail exponent s of :func:`superstat.theory.mixture_tail_exponent`
(mixture) or s = 3 (impurity, when ``1 - |Q|^3 - 3P(1-P) > 0``) implies
``n_theory = s`` and ``sigma_theory = (s + 1)/2``; the late-time pseudo-true
values of the mean-field law are what the fits converge to; t is chosen from
the mean-field equations. A mixture species and an impurity have no Student-t
law: the output says so (``student_t_law: false``).

Run: ``python examples/beck_n3.py [--r R] [--seed S] [--json out.json]``;
``python examples/beck_n3.py --scene mixture --mass-ratio 4 --p 0.5 --r 0.5``;
``python examples/beck_n3.py --scene impurity --r 0.5 --r0 0.5 --impurity-mass 3``.
"""

from __future__ import annotations

import json
import os
import sys
import time

import numpy as np

from superstat.reporting import integer, number, parser

_restitution = number(0.0, 1.0, hi_open=True)  # r = 1 is elastic: no cooling
_positive = number(0.0, None, lo_open=True)
_fraction = number(0.0, 1.0, lo_open=True)
_open_unit = number(0.0, 1.0, lo_open=True, hi_open=True)
_unit_closed = number(0.0, 1.0)
_int_at_least = integer


_MIXTURE_FLAGS = ("mass_ratio", "p", "r11", "r22", "r12")
_IMPURITY_FLAGS = ("impurity_mass", "r0", "impurities")


def _check_scene_flags(p, args):
    """Scene flags given with another scene, and impurity settings without a scaling state."""
    for scene, names in (("mixture", _MIXTURE_FLAGS), ("impurity", _IMPURITY_FLAGS)):
        if args.scene != scene:
            for n in names:
                if getattr(args, n) is not None:
                    p.error(f"--{n.replace('_', '-')} applies only to --scene {scene}")
    if args.scene == "impurity":
        M = 3.0 if args.impurity_mass is None else args.impurity_mass
        r0 = 0.5 if args.r0 is None else args.r0
        Q = (M - r0) / (M + 1.0)
        Qc = float(np.sqrt((1.0 + args.r**2) / 2.0))
        if abs(Q) >= Qc:
            # Q increases with M; |Q| < Qc <=> M < (Qc + r0)/(1 - Qc) (Q > 0 side)
            M_max = (Qc + r0) / (1.0 - Qc)
            p.error(
                f"--impurity-mass {M:g} with --r0 {r0:g} gives Q = {Q:.4f}, |Q| >= Q_c = "
                f"sqrt((1 + r^2)/2) = {Qc:.4f}: no scaling state (theta diverges); "
                f"--impurity-mass must be < {M_max:.4g} at these --r, --r0"
            )


def _parse(argv):
    p = parser(__doc__)
    p.add_argument("--scene", default="pure", choices=["pure", "mixture", "impurity"],
                   help="pure gas (default), binary mixture, or fluid with impurities")
    p.add_argument("--r", type=_restitution, default=0.5,
                   help="restitution coefficient, [0, 1) (r = 1 is elastic: no cooling; "
                        "mixture: default of r11, r22, r12; "
                        "impurity: the fluid's)")
    p.add_argument("--mass-ratio", type=_positive, default=None,
                   help="mixture: m2/m1 > 0 (default 4)")
    p.add_argument("--p", type=_open_unit, default=None,
                   help="mixture: number fraction of species 1, (0, 1) (default 0.5)")
    for n in ("r11", "r22", "r12"):
        p.add_argument(f"--{n}", type=_unit_closed, default=None,
                       help=f"mixture: restitution {n}, [0, 1] (default --r)")
    p.add_argument("--impurity-mass", type=_positive, default=None,
                   help="impurity: mass ratio M/m > 0 (default 3); |Q| < Q_c is required")
    p.add_argument("--r0", type=_unit_closed, default=None,
                   help="impurity: impurity-fluid restitution, [0, 1] (default 0.5)")
    p.add_argument("--impurities", type=_int_at_least(1), default=None,
                   help="impurity: test particles per ensemble (default: as many as --particles)")
    p.add_argument("--particles", type=_int_at_least(2), default=None,
                   help="particles per ensemble (default: planned)")
    p.add_argument("--ensembles", type=_int_at_least(1), default=None,
                   help="independent ensembles (default: planned, 8)")
    p.add_argument("--t", type=_positive, default=None,
                   help="time in collisions per particle (default: planned from the theory)")
    p.add_argument("--method", default="exact", choices=["exact", "batch"],
                   help="collision scheme (exact continuous time, or the batch scheme)")
    p.add_argument("--backend", default="auto", choices=["auto", "jax", "numba"],
                   help="collision backend: auto = the compiled CPU loop (numba) for the exact "
                        "scheme on a CPU, JAX otherwise (equal in law; seeded results differ)")
    p.add_argument("--fraction", type=_fraction, default=None,
                   help="batch scheme: fraction per step (default 0.02)")
    p.add_argument("--tail-q", type=_open_unit, default=0.1,
                   help="fraction of the speeds in the tail fit for sigma")
    p.add_argument("--inference", default="auto", choices=["auto", "nuts", "binned"],
                   help="auto: binned likelihood from 2e4 points on (same posterior, O(bins) cost)")
    p.add_argument("--budget", type=_positive, default=40.0,
                   help="seconds of simulation the planner may spend (nominal rate)")
    p.add_argument("--samples", type=_int_at_least(1), default=1000,
                   help="posterior draws per chain")
    p.add_argument("--warmup", type=_int_at_least(1), default=400,
                   help="warm-up iterations per chain")
    p.add_argument("--chains", type=_int_at_least(2), default=2)
    p.add_argument("--prior", default="gamma", choices=["gamma", "pc"], help="prior for n")
    p.add_argument("--seed", type=_int_at_least(0), default=0)
    p.add_argument("--outdir", default="beck_n3_output")
    p.add_argument("--json", default=None, help="write the headline numbers here")
    p.add_argument("--no-figures", action="store_true")
    p.add_argument("--quiet", action="store_true", help="print only warnings")
    p.add_argument("--compilation-cache", nargs="?", const="", default=None, metavar="DIR",
                   help="keep JAX's compiled programs between runs (JAX's persistent cache; "
                        "default folder: ~/.cache/superstat/jax, or $SUPERSTAT_CACHE_DIR), "
                        "so a second run "
                        "skips most compilation")
    args = p.parse_args(argv)
    _check_scene_flags(p, args)
    return args


def _run_settings(plan, run, args) -> dict:
    """The JSON ``settings`` every scene shares: sizes, time, what was planned, the scheme."""
    from superstat.collisions.numba_exact import choose_backend

    return {
        "n_particles": plan.n_particles,
        "n_ensembles": plan.n_ensembles,
        "t": plan.t,
        "planned": list(plan.chosen),
        "method": run.method,
        "backend": choose_backend(args.backend, run.method),
        "fraction": run.fraction if run.method == "batch" else None,
        "snapshots": "one per ensemble (last time)",
    }


def main(argv=None) -> dict:
    args = _parse(argv)
    if args.compilation_cache is not None:
        import superstat

        superstat.enable_compilation_cache(args.compilation_cache or None)
    if args.scene != "pure":
        return _main_species(args)
    import jax

    import superstat
    from superstat.collisions import simulate
    from superstat.inference import beck_analysis
    from superstat.planning import plan_beck_run
    from superstat.reporting import covers, entry
    from superstat.scenes import PureGas

    superstat.enable_x64()
    say = (lambda *a, **k: None) if args.quiet else print
    t0 = time.perf_counter()
    plan = plan_beck_run(
        args.r,
        method=args.method,
        fraction=args.fraction,
        n_particles=args.particles,
        n_ensembles=args.ensembles,
        t=args.t,
        q=args.tail_q,
        budget_s=args.budget,
        backend=args.backend,
    )
    t_plan = time.perf_counter() - t0
    run = simulate(
        jax.random.PRNGKey(args.seed),
        PureGas(r=args.r),
        n_particles=plan.n_particles,
        times=[plan.t],
        n_ensembles=plan.n_ensembles,
        method=args.method,
        fraction=plan.fraction,
        observe=("velocities", "S"),
        backend=args.backend,
    )
    c = np.asarray(run.velocities)[:, -1, :]
    beta = 1.0 / np.asarray(run.S)[:, -1, :]
    t_sim = time.perf_counter() - t0 - t_plan
    res = beck_analysis(
        c,
        beta,
        q=args.tail_q,
        method=args.inference,
        prior=args.prior,
        num_warmup=args.warmup,
        num_samples=args.samples,
        num_chains=args.chains,
        seed=args.seed,
    )
    runtime = time.perf_counter() - t0
    fv, ft, fb = res.fits["n_velocities"], res.fits["sigma_tail"], res.fits["n_beta"]
    bt_v, bt_b = res.beck_velocities, res.beck_beta
    d = bt_v.difference
    m = bt_v.two_sigma_minus_1

    chosen = ", ".join(plan.chosen) or "none"
    say(
        f"scene: PureGas(r={args.r}), {args.method} scheme, {plan.n_ensembles} ensembles x "
        f"{plan.n_particles} particles, t = {plan.t:.4g}; {c.size} velocities "
        f"(planned: {chosen}); plan {t_plan:.1f} s, simulation {t_sim:.1f} s"
    )
    rows = [
        ("n (velocities, Eq. 12)", "n_velocities", fv.summary["n"], fv.ok),
        (f"sigma (tail, q={args.tail_q:g})", "sigma_tail", ft.summary["sigma"], ft.ok),
        ("n (beta = 1/S, Eq. 10)", "n_beta", fb.summary["n"], fb.ok),
    ]
    say(f"{'quantity':<26}{'mean':>8}{'hdi95_lo':>10}{'hdi95_hi':>10}{'truth':>8}"
        f"{'exp.bias':>10}{'r_hat':>7}{'ess':>6}  ok")
    for name, key, s, ok in rows:
        say(
            f"{name:<26}{s.mean:8.4f}{s.hdi95[0]:10.4f}{s.hdi95[1]:10.4f}{plan.truth[key]:8.4f}"
            f"{plan.bias[key]:+10.4f}{s.r_hat:7.3f}{s.ess:6.0f}  {'yes' if ok else 'NO'}"
        )
    say(f"2 sigma - 1 (Eq. 18): mean {m['mean']:.3f}, "
        f"95% HDI [{m['hdi95'][0]:.3f}, {m['hdi95'][1]:.3f}]")
    say(
        f"n - (2 sigma - 1): mean {d['mean']:.3f}, "
        f"95% HDI [{d['hdi95'][0]:.3f}, {d['hdi95'][1]:.3f}]"
        f" (truth {plan.truth['difference']:+.4f}, expected bias {plan.bias['difference']:+.4f})"
    )
    say("verdict (velocities):", bt_v.verdict)
    say("verdict (beta = 1/S):", bt_b.verdict)
    for f in (fv, ft, fb):
        if not f.ok:
            print("!! DIAGNOSTICS FAILED:", "; ".join(f.problems))
    for note in res.notes:
        print("!! NOTE:", note)
    for note in plan.finite_n_notes:
        print("note (finite N):", note)
    if not plan.ok:
        print("!! WARNING: the expected bias is not small against the interval width; the "
              "intervals may exclude the truth for that reason alone:")
        for p in plan.problems:
            print("!!   " + p)
        print("!!   leave --t (and --particles) to the planner, or raise --t")
    say(f"runtime {runtime:.1f} s")

    intervals = {
        "n_velocities": fv.summary["n"],
        "sigma_tail": ft.summary["sigma"],
        "n_beta": fb.summary["n"],
    }
    out = {k: entry(v) for k, v in intervals.items()}
    out["two_sigma_minus_1"] = m
    out["n_minus_two_sigma_minus_1"] = d
    out["truth"] = plan.truth
    out["expected"] = plan.expected
    out["expected_bias"] = plan.bias
    out["expected_bias_time"] = plan.bias_time
    out["expected_bias_finite_n"] = plan.bias_finite_n
    out["finite_n_notes"] = plan.finite_n_notes
    out["expected_sd_iid"] = plan.sd
    out["bias_warning"] = not plan.ok
    out["bias_problems"] = plan.problems
    out["covers_truth"] = {
        **{k: covers(v.hdi95, plan.truth[k]) for k, v in intervals.items()},
        "difference": covers(d["hdi95"], plan.truth["difference"]),
    }
    out["beck_test_velocities"] = {
        "three_in_hdi95": bt_v.three_in_hdi95,
        "log10_bf_n3": bt_v.log10_bf_n3,
        "bf_method": bt_v.bf_method,
    }
    out["beck_test_beta"] = {
        "three_in_hdi95": bt_b.three_in_hdi95,
        "log10_bf_n3": bt_b.log10_bf_n3,
        "bf_method": bt_b.bf_method,
    }
    out["diagnostics_ok"] = bool(fv.ok and ft.ok and fb.ok)
    out["between_ensemble_tau"] = {
        k: entry(f.summary["tau"]) for k, f in res.fits.items() if "tau" in f.summary
    }
    out["notes"] = res.notes
    out["runtime_s"] = runtime
    out["scene"] = {"kind": "PureGas", "r": args.r, "t": plan.t}
    out["settings"] = {
        **_run_settings(plan, run, args),
        "n_velocities": int(c.size),
        "inference": fv.info["method"],
        "model": ("two-stage hierarchical (scale and shape per ensemble)" if res.hierarchical
                  else "pooled"),
        "num_samples": args.samples,
        "num_warmup": args.warmup,
        "num_chains": args.chains,
        "prior_n": args.prior,
        "tail_rule": f"fraction q={args.tail_q} after per-ensemble median scaling",
        "tail_model": "truncated Lorentzian (1 + x^2/b)^-sigma",
        "xmin": res.xmin,
        "seed": args.seed,
        "dtype": fv.info["dtype"],
        "predicted_simulation_s": plan.predicted_seconds,
    }
    if not args.no_figures:
        _figures(args.outdir, c, fv, ft, fb, plan.truth)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=2)
    return out


def _main_species(args) -> dict:
    """The Beck test on a Mixture or Impurity scene, species by species, against theory."""
    import jax

    import superstat
    from superstat.collisions import simulate
    from superstat.inference.species import species_beck
    from superstat.planning.species_plan import plan_species_run
    from superstat.reporting import print_species_report
    from superstat.scenes import Impurity, Mixture

    superstat.enable_x64()
    say = (lambda *a, **k: None) if args.quiet else print
    t0 = time.perf_counter()
    if args.scene == "mixture":
        r11, r22, r12 = (args.r if v is None else v for v in (args.r11, args.r22, args.r12))
        scene = Mixture(m1=1.0, m2=4.0 if args.mass_ratio is None else args.mass_ratio,
                        p=0.5 if args.p is None else args.p, r11=r11, r22=r22, r12=r12)
        extra_kw = {}
        # both species non-empty, checked before anything is compiled (planner's N if not given)
        N = args.particles or 80_000 // (args.ensembles or 8)
        if not 1 <= int(round(scene.p * N)) <= N - 1:
            raise SystemExit(f"error: --p {scene.p:g} with {N} particles leaves a species empty: "
                             f"--p must be in [{0.5 / N:.6g}, {1 - 0.5 / N:.6g}]")
    else:
        scene = Impurity(r=args.r, r0=0.5 if args.r0 is None else args.r0,
                         mass_ratio=3.0 if args.impurity_mass is None else args.impurity_mass)
    plan = plan_species_run(scene, method=args.method, fraction=args.fraction,
                            n_particles=args.particles, n_impurities=args.impurities,
                            n_ensembles=args.ensembles, t=args.t, q=args.tail_q)
    if args.scene == "impurity":
        extra_kw = {"n_impurities": plan.n_impurities}
    t_plan = time.perf_counter() - t0
    run = simulate(jax.random.PRNGKey(args.seed), scene, n_particles=plan.n_particles,
                   times=[plan.t], n_ensembles=plan.n_ensembles, method=args.method,
                   fraction=plan.fraction, observe=("velocities", "S"), backend=args.backend,
                   **extra_kw)
    t_sim = time.perf_counter() - t0 - t_plan
    res = species_beck(run, plan, q=args.tail_q, method=args.inference, prior=args.prior,
                       num_warmup=args.warmup, num_samples=args.samples,
                       num_chains=args.chains, seed=args.seed)
    runtime = time.perf_counter() - t0
    kind = type(scene).__name__
    fields = {f: float(getattr(scene, f)) for f in scene.__dataclass_fields__}
    say(f"scene: {kind}({', '.join(f'{k}={v:g}' for k, v in fields.items())}), {args.method} "
        f"scheme, {plan.n_ensembles} ensembles x {plan.n_particles} particles"
        + (f" + {plan.n_impurities} impurities" if plan.n_impurities else "")
        + f", t = {plan.t:.4g} (planned: {', '.join(plan.chosen) or 'none'}; late-time state "
        f"of the mean-field law by t = {plan.t_stationary:g}); plan {t_plan:.1f} s, "
        f"simulation {t_sim:.1f} s")
    print_species_report(res, plan, tail_q=args.tail_q, say=say)
    meas = res["measured"]
    say(f"runtime {runtime:.1f} s")
    out = {
        "species": res["species"],
        "student_t_law": {a: d["student_t_law"] for a, d in res["species"].items()},
        "measured": meas,
        "theory": {
            **plan.species[list(plan.species)[-1]]["extra"],
            "t_stationary": plan.t_stationary,
            "stationary_converged": plan.stationary_converged,
        },
        "not_predicted": plan.not_predicted,
        "bias_warning": not plan.ok,
        "bias_problems": plan.problems,
        "diagnostics_ok": res["diagnostics_ok"],
        "notes": res["notes"],
        "runtime_s": runtime,
        "scene": {"kind": kind, **fields, "t": plan.t},
        "settings": {
            **_run_settings(plan, run, args),
            "n_impurities": plan.n_impurities,
            "num_samples": args.samples,
            "num_warmup": args.warmup,
            "num_chains": args.chains,
            "prior_n": args.prior,
            "tail_rule": f"fraction q={args.tail_q} after per-ensemble median scaling",
            "seed": args.seed,
            "predicted_simulation_s": plan.predicted_seconds,
        },
    }
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=2)
    return out


def _figures(outdir, c, fv, ft, fb, truth):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from scipy import stats

    os.makedirs(outdir, exist_ok=True)
    a = np.abs(np.ravel(c))
    edges = np.geomspace(max(a.min(), 1e-3), a.max(), 60)
    h, _ = np.histogram(a, edges)
    mid = np.sqrt(edges[1:] * edges[:-1])
    dens = h / (a.size * np.diff(edges)) / 2.0  # density of c per unit c (symmetric)
    n = fv.summary["n"].mean
    scale = float(np.sqrt((n - 2.0) / n)) if n > 2 else float(np.median(a))
    fig, ax = plt.subplots(figsize=(6, 4.5))
    ax.loglog(mid[h > 0], dens[h > 0], "k.", label="simulation")
    ax.loglog(mid, 2 / np.pi / (1 + mid**2) ** 2, "C0-", label="Eq. (2)")
    ax.loglog(mid, stats.t.pdf(mid, n, scale=scale), "C1--", label=f"Beck marginal, n={n:.2f}")
    ax.loglog(mid, stats.norm.pdf(mid), "C2:", label="Gaussian")
    ax.set_ylim(max(dens[h > 0].min() / 3, 1e-12), 1)
    ax.set_xlabel("|c| = |v| / v0(t)")
    ax.set_ylabel("P(c)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(os.path.join(outdir, "pdf_loglog.png"), dpi=110)
    plt.close(fig)
    fig, axs = plt.subplots(1, 3, figsize=(11, 3.3))
    for ax, (f, name, lab) in zip(
        axs,
        ((fv, "n", "n (velocities)"), (ft, "sigma", "sigma (tail)"), (fb, "n", "n (beta = 1/S)")),
        strict=True,
    ):
        ax.hist(f.draws(name).ravel(), bins=40, density=True, color="0.6")
        key = {"n (velocities)": "n_velocities", "sigma (tail)": "sigma_tail"}.get(lab, "n_beta")
        ax.axvline(truth[key], color="C3")
        ax.set_xlabel(lab)
    fig.tight_layout()
    fig.savefig(os.path.join(outdir, "posteriors.png"), dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main(sys.argv[1:])
    sys.exit(0)
