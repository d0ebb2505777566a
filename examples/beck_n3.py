"""Does Beck's n = 3 hold in the simulated 1D inelastic Maxwell gas?

The main job of the project. It

1. simulates the default pure-gas scene with the collision Monte Carlo
   (``superstat.collisions.simulate``; r = 0.5, t counts collisions per
   particle), keeping one snapshot (the last time) per independent ensemble,
   (snapshots of one ensemble at successive times are correlated). Particles
   of one finite ensemble still share its fluctuations, so with ``--ess auto``
   (default, needs >= 3 ensembles) the log-likelihoods are scaled by the
   measured N_eff/N (``superstat.inference.ensemble_ess_factor``: scatter of
   per-ensemble estimates against the within-ensemble split-half scatter) and
   the posteriors are not over-confident;
2. infers Beck's n from the scaled velocities c = v/v0(t) with the Student-t
   marginal, Eq. (12) (``models.beck_marginal``);
3. infers the tail exponent sigma from the speeds above a threshold
   (``models.power_law_tail``, fraction rule q = 0.01; the threshold's
   influence is printed), P(c) ~ c^(-2 sigma), Eq. (4), (14);
4. infers n from beta = 1/S, the per-particle inverse conditional variance
   (chi-square, Eq. (10), ``models.chi2_beta``);
5. runs the Beck test (n, 2 sigma - 1 from Eq. (18), their difference, 95% HDI,
   Savage-Dickey Bayes factor for n = 3), prints a table and saves figures.

The default scene: r = 0.5, 16 independent ensembles of 5000 particles,
exact continuous-time scheme, one snapshot at t = 80, each ensemble rescaled
by its own median before pooling. Why these (measured, see
benchmarks/inference.md): the batch scheme at f = 0.02 has its own stationary
law, whose tail gives n = 2 sigma - 1 = 3.024 (theory,
``superstat.theory.batch_velocity_tail_exponent``), and the pooled fits
showed n from beta = 1/S at 3.04-3.10 with it; at t = 40 the shape is not yet
converged at the 1% level these 8 x 10^4 points resolve (n from beta 3.06-3.10);
and the sample temperature of a finite ensemble fluctuates by ~N^(-1/3), so raw
pooling mixes scales and biases n low (2.54-2.91 at N = 2500). With the
exact scheme at t = 80 and median rescaling the quick estimates were
n = 2.99-3.02 (velocities) and 2.98-3.03 (beta) over four runs.

Run: ``python examples/beck_n3.py [--json out.json] [--outdir DIR]``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np


def _parse(argv):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--r", type=float, default=0.5, help="restitution coefficient")
    p.add_argument("--particles", type=int, default=5000, help="particles per ensemble")
    p.add_argument("--ensembles", type=int, default=16, help="independent ensembles")
    p.add_argument("--t", type=float, default=80.0, help="time (collisions per particle)")
    p.add_argument("--method", default="exact", choices=["exact", "batch"],
                   help="collision scheme (exact continuous time, or the batch scheme)")
    p.add_argument("--fraction", type=float, default=None, help="batch scheme: fraction per step")
    p.add_argument("--rescale", default="median", choices=["median", "none"],
                   help="per-ensemble scale before pooling (see superstat.inference.independent_snapshots)")
    p.add_argument("--samples", type=int, default=1000, help="posterior draws per chain")
    p.add_argument("--warmup", type=int, default=500, help="warm-up iterations per chain")
    p.add_argument("--chains", type=int, default=2)
    p.add_argument("--tail-q", type=float, default=0.01, help="tail fraction for sigma (the threshold scan shows sigma reaching its plateau by q <= 0.01)")
    p.add_argument("--prior", default="gamma", choices=["gamma", "pc"], help="prior for n")
    p.add_argument(
        "--ess",
        default="auto",
        choices=["auto", "none"],
        help="scale the likelihood by the measured N_eff/N between ensembles",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--outdir", default="beck_n3_output")
    p.add_argument("--json", default=None, help="write the headline numbers here")
    p.add_argument("--no-figures", action="store_true")
    return p.parse_args(argv)


def _entry(s) -> dict:
    return {"mean": s.mean, "hdi95": [s.hdi95[0], s.hdi95[1]], "r_hat": s.r_hat, "ess": s.ess}


def main(argv=None) -> dict:
    args = _parse(argv)
    import jax

    import superstat
    from models import beck_marginal, chi2_beta, power_law_tail
    from models.priors import n_prior
    from superstat.collisions import simulate
    from superstat.inference import (
        beck_test,
        ensemble_ess_factor,
        fit,
        independent_snapshots,
        quick_n_chi2,
        quick_n_student_t,
        tail_data,
        threshold_scan,
    )
    from superstat.scenes import PureGas

    superstat.enable_x64()
    t0 = time.perf_counter()
    run = simulate(
        jax.random.PRNGKey(args.seed),
        PureGas(r=args.r),
        n_particles=args.particles,
        times=[args.t],
        n_ensembles=args.ensembles,
        method=args.method,
        fraction=args.fraction,
        observe=("velocities", "S"),
    )
    rescale = None if args.rescale == "none" else args.rescale
    c = independent_snapshots(np.asarray(run.velocities), rescale=rescale)
    beta = independent_snapshots(1.0 / np.asarray(run.S), rescale=rescale)
    t_sim = time.perf_counter() - t0
    k_v = k_b = 1.0
    if args.ess == "auto" and args.ensembles >= 3:
        E = args.ensembles
        k_v, _ = ensemble_ess_factor(c.reshape(E, -1), quick_n_student_t, seed=args.seed)
        k_b, _ = ensemble_ess_factor(beta.reshape(E, -1), quick_n_chi2, seed=args.seed)
    common = dict(
        num_samples=args.samples, num_warmup=args.warmup, num_chains=args.chains, seed=args.seed
    )
    fv = fit(beck_marginal, c, model_kwargs={"prior": args.prior}, ess_factor=k_v, **common)
    td = tail_data(c, q=args.tail_q)
    ft = fit(power_law_tail, td.x, model_kwargs={"xmin": td.xmin}, ess_factor=k_v, **common)
    fb = fit(
        chi2_beta,
        beta,
        model_kwargs={"prior": args.prior, "beta_guess": 3.0},
        ess_factor=k_b,
        **common,
    )
    prior = n_prior(args.prior)
    bt_v = beck_test(fv.draws("n"), ft.draws("sigma"), prior=prior)
    bt_b = beck_test(fb.draws("n"), prior=prior)
    scan = threshold_scan(c)
    runtime = time.perf_counter() - t0

    rows = [
        ("n (velocities, Eq. 12)", fv.summary["n"], fv.ok),
        ("sigma (tail, q=%g)" % args.tail_q, ft.summary["sigma"], ft.ok),
        ("n (beta = 1/S, Eq. 10)", fb.summary["n"], fb.ok),
    ]
    print(
        f"scene: PureGas(r={args.r}), {args.ensembles} ensembles x {args.particles} "
        f"particles, t = {args.t}; {c.size} velocities; simulation {t_sim:.1f} s"
    )
    print(f"effective sample size N_eff/N between ensembles: velocities {k_v:.3f}, beta {k_b:.3f}")
    print(f"{'quantity':<26}{'mean':>9}{'hdi95_lo':>10}{'hdi95_hi':>10}{'r_hat':>8}{'ess':>7}  ok")
    for name, s, ok in rows:
        print(
            f"{name:<26}{s.mean:9.4f}{s.hdi95[0]:10.4f}{s.hdi95[1]:10.4f}{s.r_hat:8.3f}"
            f"{s.ess:7.0f}  {'yes' if ok else 'NO'}"
        )
    for f in (fv, ft, fb):
        if not f.ok:
            print("!! DIAGNOSTICS FAILED:", "; ".join(f.problems))
    m = bt_v.two_sigma_minus_1
    d = bt_v.difference
    print(
        f"2 sigma - 1 (Eq. 18): mean {m['mean']:.3f}, 95% HDI [{m['hdi95'][0]:.3f}, {m['hdi95'][1]:.3f}]"
    )
    print(
        f"n - (2 sigma - 1): mean {d['mean']:.3f}, 95% HDI [{d['hdi95'][0]:.3f}, {d['hdi95'][1]:.3f}]"
    )
    print("verdict (velocities):", bt_v.verdict)
    print("verdict (beta = 1/S):", bt_b.verdict)
    print("tail threshold influence (fraction q: sigma mean [95%]):")
    for row in scan:
        print(
            f"  q={row['q']:<6} xmin={row['xmin']:.3f} k={row['k']:<6} sigma={row['sigma_mean']:.3f} "
            f"[{row['sigma_lo']:.3f}, {row['sigma_hi']:.3f}]"
        )
    print(f"runtime {runtime:.1f} s")

    out = {
        "n_velocities": _entry(fv.summary["n"]),
        "sigma_tail": _entry(ft.summary["sigma"]),
        "n_beta": _entry(fb.summary["n"]),
        "two_sigma_minus_1": m,
        "n_minus_two_sigma_minus_1": d,
        "beck_test_velocities": {
            "three_in_hdi95": bt_v.three_in_hdi95,
            "log10_bf_n3": bt_v.log10_bf_n3,
            "bf_method": bt_v.bf_method,
        },
        "beck_test_beta": {
            "three_in_hdi95": bt_b.three_in_hdi95,
            "log10_bf_n3": bt_b.log10_bf_n3,
            "bf_method": bt_b.bf_method,
        },
        "diagnostics_ok": bool(fv.ok and ft.ok and fb.ok),
        "tail_threshold_scan": scan,
        "runtime_s": runtime,
        "scene": {"kind": "PureGas", "r": args.r, "t": args.t},
        "settings": {
            "n_particles": args.particles,
            "n_ensembles": args.ensembles,
            "method": run.method,
            "fraction": run.fraction if run.method == "batch" else None,
            "rescale": args.rescale,
            "snapshots": "one per ensemble (last time)",
            "n_velocities": int(c.size),
            "num_samples": args.samples,
            "num_warmup": args.warmup,
            "num_chains": args.chains,
            "prior_n": args.prior,
            "tail_rule": f"fraction q={args.tail_q}",
            "xmin": td.xmin,
            "seed": args.seed,
            "dtype": fv.info["dtype"],
            "ess_factor_velocities": k_v,
            "ess_factor_beta": k_b,
        },
    }
    if not args.no_figures:
        _figures(args.outdir, c, fv, ft, fb)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=2)
    return out


def _figures(outdir, c, fv, ft, fb):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from scipy import stats

    os.makedirs(outdir, exist_ok=True)
    a = np.abs(c)
    edges = np.geomspace(max(a.min(), 1e-3), a.max(), 60)
    h, _ = np.histogram(a, edges)
    mid = np.sqrt(edges[1:] * edges[:-1])
    dens = h / (a.size * np.diff(edges)) / 2.0  # density of c per unit c (symmetric)
    n = fv.summary["n"].mean
    scale = fv.summary["beta0"].mean ** -0.5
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
        ax.axvline(2.0 if name == "sigma" else 3.0, color="C3")
        ax.set_xlabel(lab)
    fig.tight_layout()
    fig.savefig(os.path.join(outdir, "posteriors.png"), dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main(sys.argv[1:])
    sys.exit(0)
