"""Calibration of the species Beck test (Mixture and Impurity scenes) against theory.

For each case, ``R`` independent replicas of what ``examples/beck_n3.py
--scene mixture|impurity`` does (planner's time for the given size, exact
collision Monte Carlo, two-stage hierarchical fits of n from the velocities,
sigma from the tail and n from beta = 1/S, species by species), and the
coverage of each 95% HDI of

* the late-time pseudo-true value of the mean-field law (what the fit
  converges to; :func:`superstat.planning.species_plan.stationary_values`), and
* the tail exponent's implication, ``n_theory = s``, ``sigma_theory = (s + 1)/2``
  (a Student-t law would make the two the same),

with the central 99% band of Binomial(R, 0.95). All replicas of a case run as
one ``simulate`` call (``R E`` ensembles, split into replicas of ``E``).
Beside it: the mixture's ``log(T1/T2)``, the impurity's ``theta`` and its
exceedance ratio above 4 fluid rms (all from the same runs), and a tail
check of :func:`superstat.theory.mixture_tail_exponent` from one larger run
at several tail fractions.

Run: ``python benchmarks/calibration_species.py [--replicas 20] [--extreme]``
(writes the block of ``benchmarks/calibration_species.md``, ``--out`` elsewhere, and the
raw results, every replica's summaries, to ``benchmarks/calibration_species.json``;
``--from-json benchmarks/calibration_species.json`` rebuilds the block from them).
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
)

HERE = os.path.dirname(os.path.abspath(__file__))


def _band(R, p=0.95):
    from scipy import stats

    return int(stats.binom.ppf(0.005, R, p)), int(stats.binom.ppf(0.995, R, p))


def _cases():
    from superstat.scenes import Impurity, Mixture

    return [
        ("mixture m2/m1=4, p=0.5, r=0.5", Mixture(1.0, 4.0, 0.5, 0.5, 0.5, 0.5), {}),
        ("impurity r=0.5, r0=0.5, M/m=3 (Q=+0.625)", Impurity(0.5, 0.5, 3.0), {}),
        ("impurity r=0.5, r0=0.8, M/m=0.2 (Q=-0.5)", Impurity(0.5, 0.8, 0.2), {}),
    ]


def run_case(label, scene, *, replicas, n_particles, n_ensembles, seed, q):
    import jax

    from superstat.collisions import simulate
    from superstat.collisions.simulation import GasRun  # noqa: F401
    from superstat.inference.species import species_beck
    from superstat.planning.species_plan import plan_species_run

    t0 = time.perf_counter()
    plan = plan_species_run(scene, n_particles=n_particles, n_ensembles=n_ensembles, q=q)
    t_plan = time.perf_counter() - t0
    kw = {"n_impurities": plan.n_impurities} if plan.n_impurities else {}
    big = simulate(
        jax.random.PRNGKey(seed),
        scene,
        n_particles=plan.n_particles,
        times=[plan.t],
        n_ensembles=replicas * n_ensembles,
        method="exact",
        observe=("velocities", "S"),
        backend="auto",
        **kw,
    )
    t_sim = time.perf_counter() - t0 - t_plan
    import dataclasses

    results = []
    for i in range(replicas):
        sl = slice(i * n_ensembles, (i + 1) * n_ensembles)
        sub = dataclasses.replace(
            big,
            velocities=big.velocities[sl],
            S=big.S[sl],
            impurity_velocities=None
            if big.impurity_velocities is None
            else big.impurity_velocities[sl],
            impurity_S=None if big.impurity_S is None else big.impurity_S[sl],
        )
        results.append(species_beck(sub, plan, q=q, num_samples=1000, seed=seed + i))
    t_all = time.perf_counter() - t0
    return {
        "label": label,
        "plan": plan,
        "results": results,
        "times": {"plan": t_plan, "simulation": t_sim, "total": t_all},
    }


def tail_check(scene, *, n_particles, n_ensembles, t, qs, seed):
    """sigma at several tail fractions from one large run, against pseudo-true and (s + 1)/2."""
    import jax

    from superstat.collisions import simulate
    from superstat.inference.ensemble_fit import fit_ensembles
    from superstat.inference.pure_gas import ensemble_tail
    from superstat.inference.species import species_arrays
    from superstat.planning.species_plan import pseudo_true_species
    from superstat.scenes import scene_theory

    t0 = time.perf_counter()
    run = simulate(
        jax.random.PRNGKey(seed),
        scene,
        n_particles=n_particles,
        times=[t],
        n_ensembles=n_ensembles,
        method="exact",
        observe=("velocities", "S"),
    )
    t_sim = time.perf_counter() - t0
    th = scene_theory(scene)
    rows = []
    for name, (c, _) in species_arrays(run).items():
        for q in qs:
            x, xmin = ensemble_tail(c, q)
            f = fit_ensembles("tail", x, xmin=xmin, num_samples=1000, seed=seed)
            s = f.summary["sigma"]
            pt = pseudo_true_species(scene, t, q=q)[name]["sigma_tail"]
            rows.append(
                {
                    "species": name,
                    "q": q,
                    "mean": float(s.mean),
                    "hdi95": [float(s.hdi95[0]), float(s.hdi95[1])],
                    "pseudo_true": pt,
                    "sigma_theory": th[name].sigma_theory,
                    "n_tail": int(np.isfinite(x).sum()),
                }
            )
    return {
        "rows": rows,
        "t": t,
        "n_particles": n_particles,
        "n_ensembles": n_ensembles,
        "s": th["1"].tail_exponent,
        "seconds": time.perf_counter() - t0,
        "sim_seconds": t_sim,
    }


def extreme_theory(ts):
    """The extreme mixture p = 1/2, r = 0.95, m2/m1 = 1000: theory only (no simulation)."""
    from superstat.planning.species_plan import pseudo_true_species
    from superstat.scenes import Mixture, scene_theory

    sc = Mixture(1.0, 1000.0, 0.5, 0.95, 0.95, 0.95)
    th = scene_theory(sc)
    rows = []
    t0 = time.perf_counter()
    for t in ts:
        v = pseudo_true_species(sc, t)
        rows.append({"t": t, **{f"{a}_{k}": v[a][k] for a in v for k in v[a]}})
    return {
        "s": th["1"].tail_exponent,
        "extra": th["1"].extra,
        "rows": rows,
        "seconds": time.perf_counter() - t0,
    }


def _fmt_cov(k, R, band):
    flag = "" if band[0] <= k <= band[1] else " **out**"
    return f"{k}/{R}{flag}"


def _finite_n_laws():
    """The fitted finite-N laws of benchmarks/finite_n_species.json ({} when absent); the
    run keeps a copy in its own json, so its block is rebuilt with the laws it used."""
    path = os.path.join(HERE, "finite_n_species.json")
    if not os.path.exists(path):
        return {}
    with open(path) as fh:
        return json.load(fh).get("laws", {})


NAME = "calibration_species"
HEAD = "# Calibration of the species Beck test (Mixture, Impurity) against theory\n\n"


def note(stored):
    return (load_note(stored["run"]) + "; raw results (every replica's summaries) in "
            "benchmarks/calibration_species.json (`--from-json` rebuilds this block)")


def block(stored):
    """The generated block (markers included) for the stored json ``stored``."""
    return stored_block(NAME, stored["run"], note(stored), render(stored))


def write_page(path, body):
    """The whole page: its title and the block (the script writes every line of it)."""
    with open(path, "w") as fh:
        fh.write(HEAD + body + "\n")


def render(stored):
    """The lines of the block from the stored runs (every replica's summaries)."""
    replicas = stored["replicas"]
    cases, tail, extreme = stored["cases"], stored["tail"], stored["extreme"]
    band = _band(replicas)
    L = []
    L.append(
        f"Replicas per case: {replicas}; central 99% band of Binomial({replicas}, 0.95): "
        f"[{band[0]}, {band[1]}] covering intervals (a count outside is marked **out**).\n"
    )
    L.append(
        "Columns: `theory` is n_theory = s or sigma_theory = (s + 1)/2 from the tail exponent s; "
        "`pseudo` the late-time pseudo-true value of the mean-field law (what the fit converges "
        "to); `mean` the average posterior mean over replicas (its standard error `se`); "
        "`sd ratio` the mean posterior sd over the scatter of posterior means (1 when "
        "calibrated); `exp.bias` the planner's pseudo-true value at t minus the theory value; "
        "`cov(pseudo)`, `cov(theory)` the number of 95% HDIs covering each; "
        "`fin.N` the finite-N excess over the pseudo-true value expected at this N, "
        "`C (5000/N)^(2/3)` with C fitted on independent runs at N = 5000 .. 40000 "
        "(`benchmarks/finite_n_species.md`, written by `python benchmarks/finite_n_species.py`), "
        "and `cov(pseudo+fin.N)` the HDIs covering the pseudo-true value plus it. "
        "`Student-t`: whether the theory gives the species a Student-t law.\n"
    )
    L.append("## Coverage\n")
    L.append(
        "| case | t | N x E | species | Student-t | quantity | theory | pseudo | mean | se | "
        "sd ratio | exp.bias | cov(pseudo) | cov(theory) | fin.N | cov(pseudo+fin.N) |"
    )
    L.append("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    laws = stored["finite_n_laws"]
    for c in cases:
        plan, res = c["plan"], c["results"]
        R = len(res)
        size = (
            f"{plan['n_particles']}"
            + (f"+{plan['n_impurities']}" if plan["n_impurities"] else "")
            + f" x {plan['n_ensembles']}"
        )
        for a in plan["species"]:
            for k in ("n_velocities", "sigma_tail", "n_beta"):
                means = np.array([r["species"][a][k]["mean"] for r in res])
                widths = np.array(
                    [r["species"][a][k]["hdi95"][1] - r["species"][a][k]["hdi95"][0] for r in res]
                )
                sd_post = float(np.mean(widths)) / (2 * 1.96)
                scat = float(np.std(means, ddof=1))
                kp = sum(r["species"][a]["covers_pseudo_true"][k] for r in res)
                kt = sum(r["species"][a]["covers_theory"][k] for r in res)
                d = res[0]["species"][a]
                th = d["sigma_theory"] if k == "sigma_tail" else d["n_theory"]
                law = laws.get(c["label"], {}).get(a, {}).get(k)
                if law is None:
                    fin, kf = "n/a", "n/a"
                else:
                    ex = law["C"] * (5000.0 / plan["n_particles"]) ** (2.0 / 3.0)
                    tv = d["pseudo_true"][k] + ex
                    hits = sum(
                        r["species"][a][k]["hdi95"][0] <= tv <= r["species"][a][k]["hdi95"][1]
                        for r in res
                    )
                    fin, kf = f"{ex:+.4f}", _fmt_cov(hits, R, band)
                L.append(
                    f"| {c['label']} | {plan['t']:.4g} | {size} | {a} | "
                    f"{'yes' if d['student_t_law'] else 'no'} | {k} | {th:.4f} | "
                    f"{d['pseudo_true'][k]:.4f} | {means.mean():.4f} | {scat / np.sqrt(R):.4f} | "
                    f"{sd_post / scat:.2f} | {d['expected_bias'][k]:+.4f} | "
                    f"{_fmt_cov(kp, R, band)} | {_fmt_cov(kt, R, band)} | {fin} | {kf} |"
                )
    L.append("")
    L.append("## Species quantities the theory predicts exactly (same runs)\n")
    L.append("| case | quantity | measured (mean over replicas) | se | theory |")
    L.append("|---|---|---|---|---|")
    for c in cases:
        res = c["results"]
        ms = [r["measured"] for r in res]
        if "log_T1_over_T2" in ms[0]:
            v = np.array([m["log_T1_over_T2"] for m in ms])
            L.append(
                f"| {c['label']} | log(T1/T2) | {v.mean():.4f} | "
                f"{v.std(ddof=1) / np.sqrt(v.size):.4f} "
                f"| {ms[0]['log_T1_over_T2_theory']:.4f} |"
            )
        if "theta" in ms[0]:
            v = np.array([m["theta"] for m in ms])
            L.append(
                f"| {c['label']} | theta = <w^2>/<v^2> | {v.mean():.4f} | "
                f"{v.std(ddof=1) / np.sqrt(v.size):.4f} | {ms[0]['theta_theory']:.4f} |"
            )
            v = np.array([m["exceedance_ratio"] for m in ms])
            L.append(
                f"| {c['label']} | P(abs(w) > {ms[0]['exceedance_ratio_x0']:g})/P(abs(v) > "
                f"{ms[0]['exceedance_ratio_x0']:g}) (fluid rms) | {v.mean():.4f} | "
                f"{v.std(ddof=1) / np.sqrt(v.size):.4f} | {ms[0]['exceedance_ratio_theory']:.4f} "
                f"(mean-field law at t); c^-4 amplitude (x -> inf) "
                f"{ms[0]['tail_amplitude_theory']:.4f} |"
            )
    L.append("")
    L.append("## Run times\n")
    L.append("| case | plan (s) | simulation (s) | total (s) |")
    L.append("|---|---|---|---|")
    for c in cases:
        tt = c["times"]
        L.append(
            f"| {c['label']} | {tt['plan']:.1f} | {tt['simulation']:.1f} | {tt['total']:.1f} |"
        )
    L.append("")
    if tail is not None:
        L.append("## Tail exponent of the mixture against `mixture_tail_exponent`\n")
        L.append(
            f"One run of {tail['n_ensembles']} ensembles x {tail['n_particles']} particles, "
            f"t = {tail['t']:.4g}, m2/m1 = 4, p = 0.5, r = 0.5 (s = {tail['s']:.4f}, "
            f"(s + 1)/2 = {0.5 * (tail['s'] + 1):.4f}); sigma of the truncated Lorentzian "
            f"above the fraction q of each species' speeds (two-stage fit), against the "
            f"pseudo-true value of the mean-field law at that q. {tail['seconds']:.0f} s "
            f"({tail['sim_seconds']:.0f} s simulation).\n"
        )
        L.append(
            "| species | q | tail points | sigma mean | 95% HDI | pseudo-true | (s+1)/2 "
            "| 2 sigma - 1 |"
        )
        L.append("|---|---|---|---|---|---|---|---|")
        for r in tail["rows"]:
            L.append(
                f"| {r['species']} | {r['q']:g} | {r['n_tail']} | {r['mean']:.4f} | "
                f"[{r['hdi95'][0]:.4f}, {r['hdi95'][1]:.4f}] | {r['pseudo_true']:.4f} | "
                f"{r['sigma_theory']:.4f} | {2 * r['mean'] - 1:.3f} |"
            )
        L.append("")
    if extreme is not None:
        L.append("## The extreme mixture p = 1/2, r = 0.95, m2/m1 = 1000 (theory only)\n")
        e = extreme["extra"]
        L.append(
            f"s = {extreme['s']:.4f}; temperature relaxation rate mu2 - mu1 = "
            f"{e['temperature_relaxation_rate']:.4f} "
            f"(time {e['temperature_relaxation_time']:.1f}); "
            f"pseudo-true values of the mean-field law (q = 0.1) at increasing t "
            f"({extreme['seconds']:.0f} s):\n"
        )
        keys = [k for k in extreme["rows"][0] if k != "t"]
        L.append("| t | " + " | ".join(keys) + " |")
        L.append("|---|" + "---|" * len(keys))
        for r in extreme["rows"]:
            L.append(f"| {r['t']:g} | " + " | ".join(f"{r[k]:.4f}" for k in keys) + " |")
        L.append("")
    return L


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--replicas", type=int, default=20)
    p.add_argument("--particles", type=int, default=None,
                   help="particles per ensemble (default: the job's own choice, the planner's)")
    p.add_argument("--ensembles", type=int, default=8)
    p.add_argument("--tail-q", type=float, default=0.1)
    p.add_argument("--seed", type=int, default=1000)
    p.add_argument("--no-tail-check", action="store_true")
    p.add_argument(
        "--extreme",
        action="store_true",
        help="add the theory table of p = 1/2, r = 0.95, m2/m1 = 1000 (minutes)",
    )
    p.add_argument("--out", default=os.path.join(HERE, "calibration_species.md"))
    p.add_argument("--json", default=os.path.join(HERE, "calibration_species.json"),
                   help="raw results: every replica's summaries, the run's times and load")
    p.add_argument("--from-json", default=None, metavar="PATH",
                   help="rewrite the block from a stored json (no simulation)")
    args = p.parse_args(argv)
    if args.from_json:
        with open(args.from_json) as fh:
            write_page(args.out, block(json.load(fh)))
        return
    if args.replicas < 2:
        p.error("--replicas must be >= 2")
    rec = start_record("calibration_species.py", argv)

    import superstat

    superstat.enable_x64()
    cases = []
    for i, (label, scene, _) in enumerate(_cases()):
        c = run_case(
            label,
            scene,
            replicas=args.replicas,
            n_particles=args.particles,
            n_ensembles=args.ensembles,
            seed=args.seed + 100 * i,
            q=args.tail_q,
        )
        print(f"{label}: t = {c['plan'].t:.4g}, {c['times']}", flush=True)
        cases.append(c)
    tail = None
    if not args.no_tail_check:
        tail = tail_check(
            _cases()[0][1],
            n_particles=100_000,
            n_ensembles=8,
            t=cases[0]["plan"].t,
            qs=(0.1, 0.03, 0.01),
            seed=args.seed + 7,
        )
        print(f"tail check: {tail['seconds']:.0f} s", flush=True)
    extreme = extreme_theory((500.0, 1000.0, 2000.0, 4000.0, 8000.0)) if args.extreme else None
    stored = roundtrip({
        "run": finish_record(rec),
        "replicas": args.replicas,
        "finite_n_laws": _finite_n_laws(),
        "cases": [
            {
                "label": c["label"],
                "plan": {"t": c["plan"].t, "n_particles": c["plan"].n_particles,
                         "n_impurities": c["plan"].n_impurities,
                         "n_ensembles": c["plan"].n_ensembles,
                         "species": list(c["plan"].species)},
                "times": c["times"],
                "results": c["results"],
            }
            for c in cases
        ],
        "tail": tail,
        "extreme": extreme,
    })
    dump_json(args.json, stored)
    write_page(args.out, block(stored))
    print("wrote", args.out, "and", args.json)


if __name__ == "__main__":
    main()
