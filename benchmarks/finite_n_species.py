"""Finite-N bias of the species estimates (Impurity and Mixture scenes).

The pure-gas law of ``benchmarks/finite_n.py`` does not carry over to a
species whose tail is made by collisions with another species: an impurity
feels the fluid's finite-N tail and passes it on in its own way. For each
case and fluid size N (impurities: as many as fluid particles), the script
simulates E ensembles (exact scheme, the time the species planner picks
for that case, so the mean-field finite-time bias is the same one the
calibration meets), estimates n (velocities, Student-t), n (beta = 1/S)
and sigma (truncated Lorentzian above the fraction q = 0.1) per ensemble
and species by maximum likelihood (stage 1 of
``superstat.inference.ensemble_fit``), and reports the mean excess over the
mean-field pseudo-true values at that time
(``superstat.planning.species_plan.pseudo_true_species``) with its standard
error over ensembles. A last row per species fits the law
``C (5000/N)^(2/3)`` (the pure gas's exponent) by weighted least squares,
with the chi-square of the fit over its degrees of freedom.

Run (writes its table between markers in benchmarks/finite_n_species.md and
every ensemble's excess, the raw results, to benchmarks/finite_n_species.json)::

    python benchmarks/finite_n_species.py
    python benchmarks/finite_n_species.py --sizes 5000 10000 20000 40000 --ensembles 96 64 48 32
    python benchmarks/finite_n_species.py --from-json benchmarks/finite_n_species.json  # table only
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
KEYS = ("n_velocities", "n_beta", "sigma_tail")


def _cases():
    from superstat.scenes import Impurity, Mixture

    return [
        ("impurity r=0.5, r0=0.5, M/m=3 (Q=+0.625)", Impurity(0.5, 0.5, 3.0)),
        ("impurity r=0.5, r0=0.8, M/m=0.2 (Q=-0.5)", Impurity(0.5, 0.8, 0.2)),
        ("mixture m2/m1=4, p=0.5, r=0.5", Mixture(1.0, 4.0, 0.5, 0.5, 0.5, 0.5)),
    ]


def excess(run, t, scene, q=0.1):
    """``{species: {key: (per-ensemble estimates - pseudo-true at t)}}`` (arrays over ensembles)."""
    from superstat.inference.ensemble_fit import per_ensemble_mle
    from superstat.inference.pure_gas import ensemble_tail
    from superstat.inference.species import species_arrays
    from superstat.planning.species_plan import pseudo_true_species

    pt = pseudo_true_species(scene, t, q=q)
    out = {}
    for name, (c, beta) in species_arrays(run).items():
        x, xmin = ensemble_tail(c, q)
        est = {
            "n_velocities": np.exp(per_ensemble_mle("student_t", c).y),
            "n_beta": np.exp(per_ensemble_mle("chi2", beta).y),
            "sigma_tail": np.exp(per_ensemble_mle("tail", x, xmin=xmin).y) + 0.5,
        }
        out[name] = {k: est[k] - pt[name][k] for k in KEYS}
    return out


def fit_law(Ns, means, ses):
    """Weighted least squares of ``C (5000/N)^(2/3)``: ``(C, se(C), chi2/dof)``."""
    x = (5000.0 / np.asarray(Ns, float)) ** (2.0 / 3.0)
    w = 1.0 / np.asarray(ses, float) ** 2
    m = np.asarray(means, float)
    C = float(np.sum(w * x * m) / np.sum(w * x * x))
    se = float(1.0 / np.sqrt(np.sum(w * x * x)))
    dof = max(len(Ns) - 1, 1)
    return C, se, float(np.sum(w * (m - C * x) ** 2) / dof)


NAME = "finite_n_species"
HEAD = ("# Finite-N bias of the species estimates\n\n"
        "Mean excess of the per-ensemble maximum-likelihood estimates over the mean-field "
        "pseudo-true values at the planned time, ± its standard error over ensembles, and the "
        "amplitude C of the law `C (5000/N)^(2/3)` fitted to them.\n\n")


def _mean_se(v):
    v = np.asarray(v, float)
    return float(v.mean()), float(v.std(ddof=1) / np.sqrt(v.size))


def laws(stored: dict) -> dict:
    """``{case label: {species: {key: {"C", "se", "chi2_dof", "by_N"}}}}``: the law
    ``C (5000/N)^(2/3)`` fitted to the stored per-ensemble excesses (read by
    benchmarks/calibration_species.py)."""
    out = {}
    for case in stored["cases"]:
        rows = case["rows"]
        for a in rows[0]["excess"]:
            for k in KEYS:
                ms = [_mean_se(r["excess"][a][k]) for r in rows]
                C, se, chi = fit_law([r["N"] for r in rows], [m for m, _ in ms],
                                     [s for _, s in ms])
                out.setdefault(case["label"], {}).setdefault(a, {})[k] = {
                    "C": C, "se": se, "chi2_dof": chi,
                    "by_N": {str(r["N"]): list(m) for r, m in zip(rows, ms, strict=True)}}
    return out


def render(stored: dict) -> list:
    """The lines of the block from the stored per-ensemble excesses."""
    fitted = laws(stored)
    lines = []
    for case in stored["cases"]:
        rows = case["rows"]
        lines.append(f"### {case['label']}, t = {case['t']:.4g}\n")
        lines.append("| species | N | ensembles | n (velocities) | n (beta) | sigma | seconds |")
        lines.append("|---|---|---|---|---|---|---|")
        for a in rows[0]["excess"]:
            for r in rows:
                cells = " | ".join("{:+.4f} ± {:.4f}".format(*_mean_se(r["excess"][a][k]))
                                   for k in KEYS)
                lines.append(f"| {a} | {r['N']} | {r['E']} | {cells} | {r['seconds']:.0f} |")
            law = [f"C = {f['C']:+.4f} ± {f['se']:.4f} (chi2/dof {f['chi2_dof']:.2f})"
                   for f in (fitted[case["label"]][a][k] for k in KEYS)]
            lines.append(f"| {a} | law C (5000/N)^(2/3) | | " + " | ".join(law) + " | |")
        lines.append("")
    return lines


def note(stored: dict) -> str:
    return ("exact scheme, impurities as many as fluid particles; seconds: simulation and fits "
            "of one row (the first row of a case includes compilation); "
            + load_note(stored["run"])
            + "; raw per-ensemble excesses in benchmarks/finite_n_species.json "
              "(`--from-json` rebuilds this block)")


def block(stored: dict) -> str:
    """The generated block (markers included) for the stored json ``stored``."""
    return stored_block(NAME, stored["run"], note(stored), render(stored))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", type=int, nargs="+", default=[5000, 10000, 20000])
    p.add_argument("--ensembles", type=int, nargs="+", default=[96, 64, 48])
    p.add_argument("--cases", type=int, nargs="+", default=None,
                   help="indices into the case list (default: all)")
    p.add_argument("--out", default=os.path.join(HERE, "finite_n_species.md"))
    p.add_argument("--json", default=os.path.join(HERE, "finite_n_species.json"),
                   help="raw results: every ensemble's excess per row, and the fitted laws "
                   "(read by benchmarks/calibration_species.py)")
    p.add_argument("--from-json", default=None, metavar="PATH",
                   help="rewrite the block from a stored json (no simulation)")
    args = p.parse_args(argv)
    if args.from_json:
        with open(args.from_json) as fh:
            write_block_text(args.out, NAME, block(json.load(fh)), HEAD)
        return
    if len(args.sizes) != len(args.ensembles):
        p.error("--sizes and --ensembles must have the same length")
    rec = start_record("finite_n_species.py", argv)
    import jax

    import superstat
    from superstat.collisions import simulate
    from superstat.planning.species_plan import plan_species_run

    superstat.enable_x64()
    cases = _cases()
    chosen = range(len(cases)) if args.cases is None else args.cases
    out = []
    for ci in chosen:
        label, scene = cases[ci]
        plan = plan_species_run(scene, n_particles=10000, n_ensembles=8)
        t = plan.t
        rows = []
        for N, E in zip(args.sizes, args.ensembles, strict=True):
            t0 = time.perf_counter()
            kw = {"n_impurities": N} if plan.n_impurities else {}
            run = simulate(jax.random.PRNGKey(7919 * ci + N), scene, n_particles=N, times=[t],
                           n_ensembles=E, method="exact", observe=("velocities", "S"),
                           backend="auto", **kw)
            ex = excess(run, t, scene)
            rows.append({"N": N, "E": E, "seconds": time.perf_counter() - t0,
                         "excess": {a: {k: np.asarray(v).tolist() for k, v in d.items()}
                                    for a, d in ex.items()}})
            print(label, N, E,
                  {a: {k: f"{v.mean():+.4f}" for k, v in d.items()} for a, d in ex.items()},
                  f"{rows[-1]['seconds']:.0f} s", flush=True)
        out.append({"label": label, "t": t, "rows": rows})
    stored = roundtrip({"run": finish_record(rec), "cases": out})
    stored["laws"] = laws(stored)
    dump_json(args.json, stored)
    write_block_text(args.out, NAME, block(stored), HEAD)
    print("\n".join(render(stored)))


if __name__ == "__main__":
    main()
