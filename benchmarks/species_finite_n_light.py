"""The light species of the seed's Appendix B mixture: finite N against the pooling of ensembles.

Scene: ``Mixture(m1 = 1, m2 = 1000, p = 1/2, r = 0.95 for every pair)`` (the
scene of ``examples/beck_n3.py --scene mixture --mass-ratio 1000 --r 0.95 --p 0.5``),
simulated (exact continuous-time scheme, compiled loop) to the time the species
planner chooses (``superstat.planning.species_plan.plan_species_run``; t counts
collisions per particle), at several particle numbers ``N`` per ensemble, each with
many independent ensembles. Per species (1 light, 2 heavy) and per quantity
(n from the velocities, seed Eq. (12); n from beta = 1/S, Eq. (10); sigma of the
truncated Lorentzian above q = 0.1, docs/theory.md §7.1) it reports:

* ``joint``: the maximum likelihood of one shape for the law pooled over all the
  ensembles, each ensemble's scale free
  (``superstat.inference.ensemble_fit.joint_mle``), ± its jackknife standard
  error over ensembles; this is the fit whose limit is the pseudo-true value
  (docs/theory.md §8.1, §10.3);
* ``geo``: ``exp(mean log x_e)`` of the per-ensemble estimates ``x_e`` (stage 1 of
  the two-stage fit): the population value that the two-stage random-effects
  fit estimates, ``harm`` their harmonic mean;
* ``sd log x_e``: the spread of the per-ensemble estimates on the log scale,
  beside ``se iid``, the mean standard error each ensemble's fit gives itself
  (points treated as independent): their ratio measures the correlations inside
  a gas;
* against the mean-field pseudo-true value at the same t, as the planner computes it
  (``superstat.planning.species_plan.pseudo_true_species(..., refine=True)``;
  ``--planner-values`` recomputes it for the json's t with the current planner).

Replica study: the ensembles of each size are cut into replicas of 8 (the
example's count) and each replica is analysed as the example does, by the
two-stage fit (``fit_ensembles(method="two-stage")``) and by the joint fit
(``method="joint"``, the species analysis's default); the table counts the 95%
intervals that cover the pseudo-true value, with the Clopper-Pearson 95% band
of the coverage.

Reference values. ``--converge`` solves the mean-field path at the runs' t with the
solver's grid refined (steps 2, 1, 1/2 of the planner's spacing; 2 is the planner's own)
and the tables compare the runs with the grid-converged values (first-order
extrapolation where the successive differences show first-order convergence,
:func:`extrapolate`); the light species' n from beta, whose value depends on
``log E[beta] - E[log beta]`` with ``dn/dD ~ -n^2``, is the one quantity whose planner
value is off by more than a few thousandths.

Finite-N law. The offsets ``joint - reference`` of every run are fitted as
``b (N_ref / N_a)^gamma`` (gamma = 0, 1/2, 1); the law fitted without the runs of
:data:`HELD_OUT_SEEDS` is checked on those runs' replicas (coverage of the reference plus
the law's shift, the law's standard error added to each interval, against the 1e-4 floor
of Binomial(R, 0.95)). Per ensemble the runs also keep the light species' statistic
``D = log mean(beta) - mean(log beta)`` and ``log(max S / median S)`` of the heavy
particles of the same gas; their correlation (table "What sets the light species' shape")
shows how far one gas's light law follows its own largest heavy latent variance.

Writes the block ``species_finite_n_light`` of ``benchmarks/species_finite_n_light.md``
and the raw results to ``benchmarks/species_finite_n_light.json`` (``--from-json``
rewrites the table from them). Each ``--size NxE`` run adds its results to the
json (seeds ``--seed``, ``--seed + 1``, ... for further runs of one size), so the
sizes can be run one at a time.

Run::

    python benchmarks/species_finite_n_light.py --size 2500x64 --seed 101
    python benchmarks/species_finite_n_light.py --size 10000x64 --seed 100
    python benchmarks/species_finite_n_light.py --size 10000x64 --seed 103
    python benchmarks/species_finite_n_light.py --size 40000x16 --seed 102
    python benchmarks/species_finite_n_light.py --size 2500x192 --seed 104
    python benchmarks/species_finite_n_light.py --size 40000x16 --seed 105
    python benchmarks/species_finite_n_light.py --converge
    python benchmarks/species_finite_n_light.py --planner-values
    python benchmarks/species_finite_n_light.py --from-json
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from _blocks import (  # noqa: E402
    finish_record,
    load_note,
    roundtrip,
    start_record,
    stored_block,
    write_block_text,  # noqa: E402
)

MD = os.path.join(HERE, "species_finite_n_light.md")
JS = os.path.join(HERE, "species_finite_n_light.json")
NAME = "species_finite_n_light"
KEYS = ("n_velocities", "n_beta", "sigma_tail")
KIND = {"n_velocities": "student_t", "n_beta": "chi2", "sigma_tail": "tail"}
LABEL = {"n_velocities": "n (velocities)", "n_beta": "n (beta)", "sigma_tail": "sigma (q = 0.1)"}
REPLICA = 8
Q = 0.1
HEAD = (
    "# The light species of the Appendix B mixture: finite N and the pooling of ensembles\n\n"
    "Written by `benchmarks/species_finite_n_light.py` (see its docstring); raw results in "
    "`species_finite_n_light.json`.\n\n"
)


def scene():
    from superstat.scenes import Mixture

    return Mixture(1.0, 1000.0, 0.5, 0.95, 0.95, 0.95)


def analyse_species(c, b):
    """All-ensemble joint and per-ensemble summaries, and the replicas' intervals."""
    from superstat.inference.ensemble_fit import fit_ensembles, joint_mle, per_ensemble_mle
    from superstat.inference.pure_gas import ensemble_tail

    out = {}
    x, xmin = ensemble_tail(c, Q)
    data = {"n_velocities": c, "n_beta": b, "sigma_tail": x}
    for key in KEYS:
        kind, off = KIND[key], (0.5 if key == "sigma_tail" else 0.0)
        xm = xmin if kind == "tail" else None
        je = joint_mle(kind, data[key], xmin=xm)
        est = per_ensemble_mle(kind, data[key], xmin=xm)
        ok = est.converged
        v = np.exp(est.y[ok]) + off
        reps = []
        for r in range(c.shape[0] // REPLICA):
            sl = slice(r * REPLICA, (r + 1) * REPLICA)
            row = {}
            for method in ("two-stage", "joint"):
                if kind == "tail":
                    d, xr = ensemble_tail(c[sl], Q)
                else:
                    d, xr = data[key][sl], None
                try:
                    f = fit_ensembles(kind, d, xmin=xr, method=method, on_fail="ignore")
                    s = f.summary["sigma" if kind == "tail" else "n"]
                    row[method] = [float(s.mean), float(s.hdi95[0]), float(s.hdi95[1])]
                except RuntimeError:  # an ensemble's fit without an interior maximum
                    row[method] = None
            reps.append(row)
        out[key] = {
            "joint": float(np.exp(je.y) + off),
            "joint_se": float(je.se * np.exp(je.y)),
            "joint_se_iid": float(je.se_iid * np.exp(je.y)),
            "geo": float(np.exp(np.mean(est.y[ok])) + off),
            "harm": float(1.0 / np.mean(1.0 / v)),
            "sd_log": float(np.std(est.y[ok], ddof=1)),
            "se_iid_log": float(np.mean(est.se[ok])),
            "n_converged": int(np.sum(ok)),
            "per_ensemble": (np.exp(est.y) + off).tolist(),
            "replicas": reps,
        }
    return out


def run_size(N, E, seed, t):
    import jax

    from superstat._precision import enable_x64
    from superstat.collisions import simulate
    from superstat.inference.species import species_arrays

    enable_x64()
    t0 = time.perf_counter()
    run = simulate(jax.random.PRNGKey(seed), scene(), n_particles=N, n_ensembles=E, times=[t],
                   method="exact", backend="numba", observe=("velocities", "S"))
    sim_s = time.perf_counter() - t0
    arrays = species_arrays(run)
    t1 = time.perf_counter()
    res = {a: analyse_species(c, b) for a, (c, b) in arrays.items()}
    return {"N": N, "E": E, "seed": seed, "t": t, "simulate_s": sim_s,
            "fit_s": time.perf_counter() - t1, "species": res,
            "per_ensemble": per_ensemble_stats(arrays)}


def per_ensemble_stats(arrays) -> dict:
    """Per ensemble: ``light_D``, the light species' ``log mean(beta) - mean(log beta)``
    (the statistic whose mean over ensembles fixes the chi-square fit's shape,
    ``log alpha - psi(alpha)``), and ``heavy_top``, ``log(max S_2 / median S_2)`` over the
    heavy particles of the gas (how far its largest latent variance stands out)."""
    b1, b2 = (np.asarray(arrays[a][1], float) for a in ("1", "2"))
    s2 = 1.0 / b2
    return {"light_D": (np.log(b1.mean(axis=1)) - np.log(b1).mean(axis=1)).tolist(),
            "heavy_top": np.log(s2.max(axis=1) / np.median(s2, axis=1)).tolist()}


GAMMAS = (0.0, 0.5, 1.0)
N_REF = 5000
HELD_OUT_SEEDS = (104, 105, 106)
"""Seeds of the runs made after the finite-N law was first fitted (seeds 100-103): the
law fitted without them is checked on their replicas (table "Held-out check")."""
STEPS = (2.0, 1.0, 0.5)
"""Grid steps of the mean-field solver (:func:`superstat.planning.cf_ode.solve`, in units
of the planner's grid spacing 0.02; 2 is the planner's own) for the grid-converged
pseudo-true values."""


def reference(data) -> dict:
    """The pseudo-true values the runs are compared with: grid-converged where
    ``--converge`` has been run (``pseudo_true_grid``), else the planner's."""
    g = data.get("pseudo_true_grid")
    return extrapolate(g)[0] if g else data["pseudo_true"]


def extrapolate(g) -> tuple[dict, dict, dict]:
    """``(value, error, ratio)`` per species and quantity from the values at the grid steps
    ``h``, ``h/2``, ``h/4`` of ``--converge``: ``ratio`` is ``(v(h) - v(h/2)) / (v(h/2) -
    v(h/4))`` (2 for a first-order error); where it lies in [1.5, 3] the value is
    extrapolated to a zero step as ``v(h/4) + (v(h/4) - v(h/2))`` (first order), elsewhere
    (no monotone first-order convergence to extrapolate) it is ``v(h/4)``; ``error`` is the
    last difference ``|v(h/4) - v(h/2)|`` in both cases."""
    if "values" not in g:  # reference values given directly
        return g["extrapolated"], {}, {}
    h1, h2, h3 = (f"{s:g}" for s in g["steps"])
    ext, err, ratio = {}, {}, {}
    for a in ("1", "2"):
        ext[a], err[a], ratio[a] = {}, {}, {}
        for k in KEYS:
            v1, v2, v3 = (g["values"][h][a][k] for h in (h1, h2, h3))
            rho = (v1 - v2) / (v2 - v3) if v2 != v3 else math.inf
            ratio[a][k] = rho
            ext[a][k] = v3 + (v3 - v2) if 1.5 <= rho <= 3.0 else v3
            err[a][k] = abs(v3 - v2)
    return ext, err, ratio


def _held_out(r) -> bool:
    return r["seed"] in HELD_OUT_SEEDS


def finite_n_law(data, a, k, gamma=None, runs=None):
    """``(b, se, chi2, dof, sd_one, gamma)``: the weighted least-squares fit of
    ``joint - reference = b (N_ref/N_a)^gamma`` over ``runs`` (default every run;
    ``gamma`` of ``GAMMAS`` with the smallest chi-square unless given), and the one-ensemble
    sd at ``N_ref`` (jackknife se times ``sqrt(E)``, scaled by ``(N_a/N_ref)^(1/2)``, mean
    over the runs). ``se`` is the weighted fit's, scaled up by ``sqrt(chi2/dof)`` where that
    exceeds 1 (a scatter of the runs larger than their standard errors)."""
    if gamma is None:
        fits = [finite_n_law(data, a, k, g, runs) for g in GAMMAS]
        return min(fits, key=lambda f: f[2])
    pt = reference(data)[a][k]
    xs, ys, ws, sds = [], [], [], []
    for r in (data["runs"].values() if runs is None else runs):
        v = r["species"][a][k]
        n_a = r["N"] // 2  # p = 1/2: each species has half the particles
        xs.append((N_REF / n_a) ** gamma)
        ys.append(v["joint"] - pt)
        ws.append(1.0 / v["joint_se"] ** 2)
        sds.append(v["joint_se"] * math.sqrt(r["E"]) / (N_REF / n_a) ** 0.5)
    x, y, w = np.array(xs), np.array(ys), np.array(ws)
    b = float(np.sum(w * x * y) / np.sum(w * x * x))
    se = float(1.0 / math.sqrt(np.sum(w * x * x)))
    chi2 = float(np.sum(w * (y - b * x) ** 2))
    dof = len(xs) - 1
    se *= max(1.0, math.sqrt(chi2 / dof)) if dof > 0 else 1.0
    return b, se, chi2, dof, float(np.mean(sds)), float(gamma)


def _binom_floor(R, p=0.95, alpha=1e-4) -> int:
    """The smallest count ``k`` of covering intervals out of ``R`` that a calibrated interval
    reaches with probability at least ``1 - alpha``: ``P(X < k) <= alpha``, X ~ Bin(R, p)."""
    from scipy import stats

    k = 0
    while k < R and stats.binom.cdf(k, R, p) <= alpha:
        k += 1
    return k


def converge_pseudo_true(t) -> dict:
    """The pseudo-true values at ``t`` with the mean-field solver's grid refined
    (:data:`STEPS`), and their extrapolation to a zero step.

    The planner's path (:func:`superstat.planning.species_plan.pseudo_true_species`) solves
    on every second node of the grid ``[0, 32]`` of spacing 0.02; the light species' law has
    a ``|kappa|^(s - 2)`` kink at 0 in its excess (s = 3.246), and its n from beta depends on
    ``log E[beta] - E[log beta]`` through ``dn/dD ~ -n^2``, so its value converges slowly
    (first order) in the step. ``extrapolated``: ``v(h) + (v(h) - v(2h))`` at the finest
    ``h`` (first order, checked by ``ratio``, the ratio of the last two differences, 2 for a
    first-order error); ``error``: the last difference ``|v(h) - v(2h)|``, a bound on the
    extrapolation's error when the ratio is near 2 (:func:`extrapolate`, applied when the
    tables are written: the json keeps the values at each step)."""
    from superstat.planning import cf_ode
    from superstat.planning import estimands as es
    from superstat.scenes import initial_variances

    sc = scene()
    ch = sc.channels()
    v0 = initial_variances(sc)
    var0 = tuple(v / max(v0) for v in v0)
    kgrid = np.linspace(0.0, cf_ode.K_MAX, cf_ode.NUM)
    values, secs = {}, {}
    for step in STEPS:
        t0 = time.perf_counter()
        G = cf_ode.solve(ch.weight, ch.g, var0, [float(t)], step=step).G(0)
        row = {}
        for i, a in enumerate(("1", "2")):
            row[a] = {"n_velocities": es.pseudo_true_student_t(kgrid, G[i])[0],
                      "n_beta": es.pseudo_true_chi2(kgrid, G[i]),
                      "sigma_tail": es.pseudo_true_tail(kgrid, G[i], q=Q)[0]}
        values[f"{step:g}"] = row
        secs[f"{step:g}"] = time.perf_counter() - t0
    return {"steps": list(STEPS), "values": values, "seconds": secs}


def _clopper(k, n, level=0.95):
    from scipy import stats

    a = 1.0 - level
    lo = 0.0 if k == 0 else float(stats.beta.ppf(a / 2, k, n - k + 1))
    hi = 1.0 if k == n else float(stats.beta.ppf(1 - a / 2, k + 1, n - k))
    return lo, hi


def _fmt(x, nd=3):
    return "—" if x is None or not math.isfinite(x) else f"{x:.{nd}f}"


def table(data) -> tuple[str, list]:
    runs = data["runs"]
    pt = reference(data)
    sizes = sorted({r["N"] for r in runs.values()})
    pl = data["pseudo_true"]
    lines = [
        f"Scene: Mixture(m1 = 1, m2 = 1000, p = 1/2, r11 = r22 = r12 = 0.95), exact scheme, "
        f"t = {data['t']:.6g}; q = {Q}. Species 1 is the light "
        "one. Pseudo-true values (mean field at that t, docs/theory.md §10.2), as the planner "
        "computes them (`species_plan.pseudo_true_species(..., refine=True)`"
        + (f"; `{data['pseudo_true_command']}`" if "pseudo_true_command" in data else "")
        + "): "
        + "; ".join(f"species {a}: " + ", ".join(f"{LABEL[k]} {pl[a][k]:.3f}" for k in KEYS)
                    for a in ("1", "2")) + ".",
        "",
    ]
    lines += grid_table(data)
    lines += [
        "### All ensembles of one size",
        "",
        "`joint`: one shape for the law pooled over the ensembles (each ensemble's scale "
        "free) ± jackknife standard error over ensembles; `offset`: joint − pseudo-true, in "
        "standard errors beside; `geo`: exp(mean log x_e) of the per-ensemble estimates (what "
        "the two-stage fit's population value estimates); `harm`: their harmonic mean; "
        "`sd log x_e` / `se iid`: spread of the per-ensemble estimates on the log scale and the "
        "standard error each ensemble's fit gives itself.",
        "",
        "| species | quantity | N | ensembles | pseudo-true | joint | offset | geo | harm | "
        "sd log x_e | se iid | ratio |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for a in ("1", "2"):
        for k in KEYS:
            for N in sizes:
                rs = [r for r in runs.values() if r["N"] == N]
                vals = [r["species"][a][k] for r in rs]
                E = sum(r["E"] for r in rs)
                # runs of one size are independent: inverse-variance mean of their joint values
                w = np.array([1.0 / v["joint_se"] ** 2 for v in vals])
                j = float(np.sum(w * [v["joint"] for v in vals]) / np.sum(w))
                jse = float(1.0 / math.sqrt(np.sum(w)))
                per = np.concatenate([np.asarray(v["per_ensemble"], float) for v in vals])
                off = 0.5 if k == "sigma_tail" else 0.0
                per = per[np.isfinite(per)]
                geo = float(np.exp(np.mean(np.log(per - off))) + off)
                harm = float(1.0 / np.mean(1.0 / per))
                sdl = float(np.mean([v["sd_log"] for v in vals]))
                sei = float(np.mean([v["se_iid_log"] for v in vals]))
                d = j - pt[a][k]
                lines.append(
                    f"| {a} | {LABEL[k]} | {N} | {E} | {pt[a][k]:.3f} | {j:.3f} ± {jse:.3f} | "
                    f"{d:+.3f} ({d / jse:+.1f}) | {geo:.3f} | {harm:.3f} | {sdl:.3f} | "
                    f"{sei:.3f} | {sdl / sei:.1f} |")
    lines += [
        "",
        f"### Replicas of {REPLICA} ensembles: coverage of the pseudo-true value by the 95% "
        "intervals",
        "",
        "`two-stage`: the random-effects fit over per-ensemble estimates; `joint`: one shape "
        "for the pooled law, Student-t interval of E - 1 degrees of freedom from the jackknife. "
        "`k/R`: intervals covering the pseudo-true value out of the replicas (a replica whose "
        "per-ensemble tail fit had no interior maximum counts as not covering); band: "
        "Clopper-Pearson 95%; `mean centre`: mean of the replicas' posterior means.",
        "",
        "| species | quantity | N | method | k/R | coverage band | mean centre |",
        "|---|---|---|---|---|---|---|",
    ]
    totals = {}
    for a in ("1", "2"):
        for k in KEYS:
            for N in sizes:
                reps = [rep for r in runs.values() if r["N"] == N
                        for rep in r["species"][a][k]["replicas"]]
                for m in ("two-stage", "joint"):
                    iv = [rep[m] for rep in reps]
                    cov = sum(1 for v in iv if v is not None and v[1] <= pt[a][k] <= v[2])
                    R = len(iv)
                    lo, hi = _clopper(cov, R)
                    cen = [v[0] for v in iv if v is not None]
                    tk = (a, N, m)
                    c0, r0 = totals.get(tk, (0, 0))
                    totals[tk] = (c0 + cov, r0 + R)
                    lines.append(f"| {a} | {LABEL[k]} | {N} | {m} | {cov}/{R} | "
                                 f"[{lo:.2f}, {hi:.2f}] | "
                                 f"{_fmt(float(np.mean(cen)) if cen else None)} |")
    lines += ["", "All three quantities together (not independent within a replica):", "",
              "| species | N | method | k/R | coverage band |", "|---|---|---|---|---|"]
    for (a, N, m), (cov, R) in sorted(totals.items()):
        lo, hi = _clopper(cov, R)
        lines.append(f"| {a} | {N} | {m} | {cov}/{R} | [{lo:.2f}, {hi:.2f}] |")
    lines += ["", "### Finite-N law fitted to every run", "",
              "Offsets `joint - pseudo-true` of every run (the grid-converged pseudo-true "
              "value where it has been computed), fitted by weighted least squares "
              "as `b (N_ref / N_a)^gamma` (N_a the species' particles per ensemble, "
              f"N_ref = {N_REF}) for gamma = 0 (a constant shift), 1/2 (the "
              "between-ensemble sd's own law: the shift in units of an interval's sd does not "
              "change with N) and 1 (the order of the finite-N corrections to the mean field), "
              "with the chi-square of each; ± the fit's standard error, scaled by "
              "sqrt(chi2/dof) where that exceeds 1; `law`: the gamma of the smallest "
              "chi-square; `sd one ensemble`: the joint fit's jackknife standard error times "
              "sqrt(E), scaled to N_ref as N_a^(-1/2), averaged over the runs. `law`, `b` and "
              "`sd one ensemble` are the values for "
              "`superstat.planning.species_plan.FINITE_N_MEASURED`.", "",
              "| species | quantity | b (gamma = 0) | chi2 / dof | b (gamma = 1/2) | chi2 / dof "
              "| b (gamma = 1) | chi2 / dof | law | sd one ensemble | b / (sd / sqrt 8) at N_ref |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
    for a in ("1", "2"):
        for k in KEYS:
            fs = [finite_n_law(data, a, k, g) for g in GAMMAS]
            b, _, _, _, sd1, g = finite_n_law(data, a, k)
            lines.append(f"| {a} | {LABEL[k]} | " + " | ".join(
                f"{f[0]:+.3f} ± {f[1]:.3f} | {f[2]:.2f} / {f[3]}" for f in fs)
                + f" | {g:g} | {sd1:.3f} | {b / (sd1 / math.sqrt(8.0)):+.2f} |")
    lines += held_out_table(data) + mechanism_table(data)
    lines += ["", "Commands of the runs: " + "; ".join(
        f"`{r['command']}`" for r in sorted(runs.values(), key=lambda r: (r["N"], r["seed"])))
        + "."]
    lines += ["", "Cost of each run: " + "; ".join(
        f"{r['N']} x {r['E']} (seed {r['seed']}): simulation {r['simulate_s']:.0f} s, fits "
        f"{r['fit_s']:.0f} s" for r in sorted(runs.values(), key=lambda r: (r["N"], r["seed"])))
        + "."]
    return lines


def grid_table(data) -> list:
    """The pseudo-true values against the mean-field solver's grid step (``--converge``)."""
    g = data.get("pseudo_true_grid")
    if not g:
        return []
    hs = [f"{h:g}" for h in g["steps"]]
    ext, err, ratio = extrapolate(g)
    lines = [
        "### Pseudo-true values against the mean-field grid",
        "",
        f"Command: `{g['command']}`. The mean-field path solved on every `h`-th node of the "
        "planner's grid (spacing 0.02 h; h = 2 is the planner's), at the runs' t; "
        "`ratio`: the ratio of the two successive differences (2 for a first-order error); "
        "`converged`: where the ratio lies in [1.5, 3], extrapolated to h = 0 as a "
        "first-order error (`v(h) + (v(h) - v(2h))` at the finest h), elsewhere the finest "
        "h's value; `error`: the last difference. The tables below compare the runs "
        "with the converged values. Seconds per solve: "
        + ", ".join(f"h = {h}: {g['seconds'][h]:.0f}" for h in hs) + ".",
        "",
        "| species | quantity | " + " | ".join(f"h = {h}" for h in hs)
        + " | ratio | converged | error |",
        "|---|---|" + "---|" * (len(hs) + 3),
    ]
    for a in ("1", "2"):
        for k in KEYS:
            lines.append(f"| {a} | {LABEL[k]} | " + " | ".join(
                f"{g['values'][h][a][k]:.4f}" for h in hs)
                + f" | {ratio[a][k]:.2f} | {ext[a][k]:.4f} | {err[a][k]:.4f} |")
    return lines + [""]


def held_out_table(data) -> list:
    """Coverage of the held-out runs' replicas against the reference value plus the finite-N
    law fitted to the other runs, the law's standard error added to each interval."""
    held = [r for r in data["runs"].values() if _held_out(r)]
    fit = [r for r in data["runs"].values() if not _held_out(r)]
    if not held or len(fit) < 2:
        return []
    pt = reference(data)
    lines = ["", "### Held-out check of the finite-N law", "",
             f"The law of the table above fitted to the runs of seeds other than "
             f"{', '.join(map(str, HELD_OUT_SEEDS))} only, and checked on the replicas of "
             f"{REPLICA} ensembles of those runs (fresh seeds, joint fit): `planner`: intervals "
             "covering the planner's pseudo-true value; `plain`: intervals covering the "
             "grid-converged pseudo-true value; `shifted`: intervals covering that value "
             "value plus the law's shift at the replica's N, each interval's half-width "
             "widened to `sqrt(h^2 + (1.96 se_b)^2)` by the law's standard error; `floor`: the "
             "smallest count a calibrated 95% interval reaches with probability 1 - 1e-4 "
             "(Binomial(R, 0.95)).", "",
             "| species | quantity | law (other runs) | R | planner | plain | shifted | floor |",
             "|---|---|---|---|---|---|---|---|"]
    for a in ("1", "2"):
        for k in KEYS:
            b, se_b, _, _, _, g = finite_n_law(data, a, k, runs=fit)
            plain = shifted = planner = R = 0
            for r in held:
                shift = b * (N_REF / (r["N"] // 2)) ** g
                for rep in r["species"][a][k]["replicas"]:
                    R += 1
                    iv = rep["joint"]
                    if iv is None:
                        continue
                    plain += iv[1] <= pt[a][k] <= iv[2]
                    planner += iv[1] <= data["pseudo_true"][a][k] <= iv[2]
                    c, h = 0.5 * (iv[1] + iv[2]), 0.5 * (iv[2] - iv[1])
                    shifted += abs(pt[a][k] + shift - c) <= math.hypot(h, 1.96 * se_b)
            lines.append(f"| {a} | {LABEL[k]} | {b:+.3f} ± {se_b:.3f} (gamma = {g:g}) | {R} | "
                         f"{planner}/{R} | {plain}/{R} | {shifted}/{R} | {_binom_floor(R)} |")
    return lines


def mechanism_table(data) -> list:
    """Per run: how the light species' shape in one gas follows its heavy particles' largest
    latent variance (runs that stored ``per_ensemble``)."""
    from scipy import stats

    rows = [r for r in data["runs"].values() if "per_ensemble" in r]
    if not rows:
        return []
    lines = ["", "### What sets the light species' shape in one gas", "",
             "Per ensemble: `D` = log mean(beta) - mean(log beta) of the light species (the "
             "chi-square fit solves log alpha - psi(alpha) = D, so a larger D is a smaller n) "
             "and `top` = log(max S / median S) over the heavy particles of the same gas. "
             "`corr`: their correlation over the ensembles of the run (Spearman's, beside it); "
             "`n (low top)` / `n (high top)`: the n of the mean D over the ensembles below / "
             "above the run's median `top`.", "",
             "| N | ensembles | seed | corr (D, top) | Spearman | n (low top) | n (high top) |",
             "|---|---|---|---|---|---|---|"]
    for r in sorted(rows, key=lambda r: (r["N"], r["seed"])):
        d = np.asarray(r["per_ensemble"]["light_D"])
        top = np.asarray(r["per_ensemble"]["heavy_top"])
        lo = top <= np.median(top)
        lines.append(
            f"| {r['N']} | {r['E']} | {r['seed']} | {np.corrcoef(d, top)[0, 1]:+.2f} | "
            f"{stats.spearmanr(d, top)[0]:+.2f} | {_n_of_D(float(np.mean(d[lo]))):.3f} | "
            f"{_n_of_D(float(np.mean(d[~lo]))):.3f} |")
    return lines


def _n_of_D(D: float) -> float:
    """n = 2 alpha of the Gamma law with log alpha - psi(alpha) = D."""
    from scipy import optimize, special

    u = optimize.brentq(lambda u: u - special.digamma(math.exp(u)) - D, -10.0, 30.0,
                        xtol=1e-13)
    return 2.0 * math.exp(u)


DOCS = os.path.join(os.path.dirname(HERE), "docs", "theory.md")
DOCS_NAME = "species_finite_n_light_summary"


def summary(data) -> list:
    """The short table of docs/theory.md §10.3 (from the same runs)."""
    runs, pt = data["runs"], reference(data)
    sizes = sorted({r["N"] for r in runs.values()})
    pl = data["pseudo_true"]
    head = "| species | quantity | pseudo-true (planner; converged) | " + " | ".join(
        f"joint, N = {N}" for N in sizes) + " | geo / joint (largest E) | sd / iid | " \
        "covered of R (joint; two-stage) |"
    lines = [
        f"Mixture m2/m1 = 1000, p = 1/2, r = 0.95, t = {data['t']:.6g}; joint: one shape for "
        "the pooled law ± jackknife se over all ensembles of a size; geo: the two-stage fit's "
        "estimand exp(mean log x_e); sd / iid: spread of the per-ensemble estimates over the "
        f"i.i.d. standard error; covered: 95% intervals of replicas of {REPLICA} ensembles "
        "covering the converged pseudo-true value, all sizes together; pseudo-true: the "
        "planner's value (its refined mean-field grid) and the grid-converged one the runs are "
        "compared with (full tables: benchmarks/species_finite_n_light.md).", "",
        head, "|" + "---|" * (head.count("|") - 1)]
    for a in ("1", "2"):
        for k in KEYS:
            cells = []
            for N in sizes:
                vals = [r["species"][a][k] for r in runs.values() if r["N"] == N]
                w = np.array([1.0 / v["joint_se"] ** 2 for v in vals])
                j = float(np.sum(w * [v["joint"] for v in vals]) / np.sum(w))
                cells.append(f"{j:.3f} ± {1.0 / math.sqrt(np.sum(w)):.3f}")
            big = max(runs.values(), key=lambda r: r["E"] * 100000 + r["N"])["species"][a][k]
            reps = [rep for r in runs.values() for rep in r["species"][a][k]["replicas"]]
            cov = {m: sum(1 for rep in reps if rep[m] is not None
                          and rep[m][1] <= pt[a][k] <= rep[m][2]) for m in ("joint", "two-stage")}
            lines.append(
                f"| {a} | {LABEL[k]} | {pl[a][k]:.3f}; {pt[a][k]:.3f} | " + " | ".join(cells)
                + f" | {big['geo']:.3f} / {big['joint']:.3f} | "
                f"{big['sd_log'] / big['se_iid_log']:.1f} | "
                f"{cov['joint']}/{len(reps)}; {cov['two-stage']}/{len(reps)} |")
    return lines


def block(data) -> str:
    """The block of benchmarks/species_finite_n_light.md (markers included) from the stored
    json: what ``--from-json`` writes."""
    rec = data["record"]
    return stored_block(NAME, rec, load_note(rec) + " (last run)", table(data))


def docs_block(data) -> str:
    """The block ``species_finite_n_light_summary`` of docs/theory.md (markers included) from
    the stored json: what this script writes there."""
    rec = data["record"]
    return stored_block(DOCS_NAME, rec, load_note(rec) + " (last run)", summary(data))


def write(data):
    write_block_text(MD, NAME, block(data), HEAD)
    if os.path.exists(DOCS) and MD == os.path.join(HERE, "species_finite_n_light.md"):
        write_block_text(DOCS, DOCS_NAME, docs_block(data), "")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--size", help="NxE: particles per ensemble x ensembles")
    p.add_argument("--seed", type=int, default=100)
    p.add_argument("--t", type=float, default=None, help="time (default: the planner's)")
    p.add_argument("--from-json", action="store_true")
    p.add_argument("--planner-values", action="store_true",
                   help="recompute the planner's pseudo-true values at the json's t")
    p.add_argument("--converge", action="store_true",
                   help="compute the grid-converged pseudo-true values at the json's t")
    p.add_argument("--json", default=None, help="raw results (default: beside the table)")
    p.add_argument("--md", default=None, help="the table's file")
    args = p.parse_args(argv)
    global JS, MD
    JS, MD = args.json or JS, args.md or MD
    data = {"runs": {}}
    if os.path.exists(JS):
        with open(JS) as fh:
            data = json.load(fh)
    if args.from_json:
        write(data)
        return data
    if args.planner_values:
        if "t" not in data:
            p.error("--planner-values needs runs in the json (their t)")
        from superstat._precision import enable_x64
        from superstat.planning.species_plan import pseudo_true_species

        enable_x64()
        rec = start_record(os.path.basename(__file__), argv if argv is not None else sys.argv[1:])
        data["pseudo_true"] = roundtrip(pseudo_true_species(scene(), data["t"], q=Q,
                                                            refine=True))
        data["pseudo_true_command"] = rec["command"]
        with open(JS, "w") as fh:
            json.dump(data, fh, indent=1)
        write(data)
        return data
    if args.converge:
        if "t" not in data:
            p.error("--converge needs runs in the json (their t)")
        rec = start_record(os.path.basename(__file__), argv if argv is not None else sys.argv[1:])
        g = converge_pseudo_true(data["t"])
        g["command"] = rec["command"]
        data["pseudo_true_grid"] = roundtrip(g)
        with open(JS, "w") as fh:
            json.dump(data, fh, indent=1)
        write(data)
        return data
    if not args.size:
        p.error("give --size NxE or --from-json")
    N, E = (int(v) for v in args.size.lower().split("x"))
    rec = start_record(os.path.basename(__file__), argv if argv is not None else sys.argv[1:])
    from superstat.planning.species_plan import plan_species_run, pseudo_true_species

    t = args.t
    if t is None:
        t = data.get("t") or plan_species_run(scene(), backend="numba").t
    if data.get("t") not in (None, t):
        p.error(f"the json holds runs at t = {data['t']}; give the same --t or move it away")
    data["t"] = t
    data["pseudo_true"] = pseudo_true_species(scene(), t, q=Q, refine=True)
    data["pseudo_true_command"] = rec["command"]
    one = run_size(N, E, args.seed, t)
    one["command"] = rec["command"]
    data["runs"][f"{N}x{E}s{args.seed}"] = one
    data["record"] = finish_record(rec)
    data = roundtrip(data)
    with open(JS, "w") as fh:
        json.dump(data, fh, indent=1)
    write(data)
    return data


if __name__ == "__main__":
    main()
