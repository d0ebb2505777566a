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

Run (writes its table between markers in benchmarks/finite_n_species.md)::

    python benchmarks/finite_n_species.py
    python benchmarks/finite_n_species.py --sizes 5000 10000 20000 --ensembles 96 64 48
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np
from _blocks import write_generated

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


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", type=int, nargs="+", default=[5000, 10000, 20000])
    p.add_argument("--ensembles", type=int, nargs="+", default=[96, 64, 48])
    p.add_argument("--cases", type=int, nargs="+", default=None,
                   help="indices into the case list (default: all)")
    p.add_argument("--out", default=os.path.join(HERE, "finite_n_species.md"))
    p.add_argument("--json", default=os.path.join(HERE, "finite_n_species.json"),
                   help="the fitted laws, read by benchmarks/calibration_species.py")
    args = p.parse_args(argv)
    if len(args.sizes) != len(args.ensembles):
        p.error("--sizes and --ensembles must have the same length")
    import jax

    import superstat
    from superstat.collisions import simulate
    from superstat.planning.species_plan import plan_species_run

    superstat.enable_x64()
    cases = _cases()
    chosen = range(len(cases)) if args.cases is None else args.cases
    lines, laws = [], {}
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
            rows.append((N, E, ex, time.perf_counter() - t0))
            print(label, N, E,
                  {a: {k: f"{v.mean():+.4f}" for k, v in d.items()} for a, d in ex.items()},
                  f"{rows[-1][-1]:.0f} s", flush=True)
        lines.append(f"### {label}, t = {t:.4g}\n")
        lines.append("| species | N | ensembles | n (velocities) | n (beta) | sigma | seconds |")
        lines.append("|---|---|---|---|---|---|---|")
        species = list(rows[0][2])
        for a in species:
            for N, E, ex, sec in rows:
                cells = " | ".join(f"{ex[a][k].mean():+.4f} "
                                   f"± {ex[a][k].std(ddof=1) / np.sqrt(E):.4f}"
                                   for k in KEYS)
                lines.append(f"| {a} | {N} | {E} | {cells} | {sec:.0f} |")
            law = []
            for k in KEYS:
                C, se, chi = fit_law([r[0] for r in rows], [r[2][a][k].mean() for r in rows],
                                     [r[2][a][k].std(ddof=1) / np.sqrt(r[1]) for r in rows])
                law.append(f"C = {C:+.4f} ± {se:.4f} (chi2/dof {chi:.2f})")
                laws.setdefault(label, {}).setdefault(a, {})[k] = {
                    "C": C, "se": se, "chi2_dof": chi,
                    "by_N": {str(r[0]): [float(r[2][a][k].mean()),
                                         float(r[2][a][k].std(ddof=1) / np.sqrt(r[1]))]
                             for r in rows}}
            lines.append(f"| {a} | law C (5000/N)^(2/3) | | " + " | ".join(law) + " | |")
        lines.append("")
    head = ("# Finite-N bias of the species estimates\n\n"
            "Mean excess of the per-ensemble maximum-likelihood estimates over the mean-field "
            "pseudo-true values at the planned time, ± its standard error over ensembles, and the "
            "amplitude C of the law `C (5000/N)^(2/3)` fitted to them.\n\n")
    write_generated(args.out, "finite_n_species", "finite_n_species.py", argv,
                    "exact scheme, impurities as many as fluid particles", lines, head)
    old = {}
    if os.path.exists(args.json):
        with open(args.json) as fh:
            old = json.load(fh)
    old.update(laws)
    with open(args.json, "w") as fh:
        json.dump(old, fh, indent=1)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
