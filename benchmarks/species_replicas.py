"""Replicas of the Appendix B example: the finite-N shift of each interval, and its calibration.

Scene: ``Mixture(m1 = 1, m2 = 1000, p = 1/2, r = 0.95 for every pair)``, the run of
``python examples/beck_n3.py --scene mixture --mass-ratio 1000 --r 0.95 --p 0.5`` as the
planner sets it (``superstat.plan``: exact scheme, its particles, ensembles and t; t
counts collisions per particle). Each replica is one fresh ``simulate`` call with
``jax.random.PRNGKey(seed)``, exactly the example's run for that ``--seed``, analysed
by the species analysis's joint fit (``superstat.inference.ensemble_fit.joint_mle``:
one shape for the law pooled over the ensembles, each ensemble's scale free,
jackknife standard error over ensembles; ``y`` below is its log-scale value,
``log n`` or ``log(sigma - 1/2)``).

Per species and quantity, against the late-time mean-field pseudo-true value that the
analysis compares the interval with (the plan's ``truth``, from the refined solver grid,
``species_plan.pseudo_true_species(refine=True)``; the run's t is chosen so that the value
at t is within a small part of the interval's width of it):

* ``shift``: the mean of ``y - log(pseudo-true)`` over the replicas, ± its standard
  error; beside it the same for the joint fit over groups of replicas pooled (4 and
  15 replicas: 32 and 120 ensembles), which separates a shift that more ensembles
  remove (the fit's small-sample bias) from one they do not (a finite-N property of
  each gas: the pseudo-true value is the N -> inf limit);
* ``sd(y) / rms se``: the spread of the replicas' values against the jackknife
  standard error they report (1 for a calibrated error);
* ``raw``: 95% intervals (Student t of E - 1 degrees of freedom, the analysis's)
  covering the pseudo-true value;
* held-out check: the shift measured on the replicas of ``--calibrate`` seeds only,
  applied to the others (``superstat.planning.species_calibration.calibrated_interval``:
  the interval moved by the shift, its standard error and the shift's added in
  quadrature), against the 1e-4 floor of Binomial(R, 0.95).

The table "Calibration" (every replica) holds the values of
``superstat.planning.species_calibration.REPLICA_CALIBRATION``.

Writes the block ``species_replicas`` of ``benchmarks/species_replicas.md`` and the raw
results to ``benchmarks/species_replicas.json`` (``--from-json`` rewrites the tables), and
its findings to the block ``species_replicas_summary`` of docs/theory.md §10.3.
``--cache DIR`` keeps each replica's arrays (``DIR/s<seed>.npz``) and reads them back
instead of simulating where they are there.

Run::

    python benchmarks/species_replicas.py --seeds 1000 1121 --calibrate 1001 1061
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
    write_block_text,
)

MD = os.path.join(HERE, "species_replicas.md")
JS = os.path.join(HERE, "species_replicas.json")
NAME = "species_replicas"
from species_finite_n_light import (  # noqa: E402  (the same scene, keys and counting)
    KEYS,
    KIND,
    LABEL,
    _clopper,
    scene,
)
from species_finite_n_light import _binom_floor as _floor  # noqa: E402

OFFSET = {"n_velocities": 0.0, "n_beta": 0.0, "sigma_tail": 0.5}
GROUPS = (4, 15)
HEAD = (
    "# Replicas of the Appendix B example: finite-N shifts and their calibration\n\n"
    "Written by `benchmarks/species_replicas.py` (see its docstring); raw results in "
    "`species_replicas.json`.\n\n"
)


def fits(arrays, q) -> dict:
    """``{species: {key: (y, se)}}``: the joint fits of the species analysis."""
    from superstat.inference.ensemble_fit import joint_mle
    from superstat.inference.pure_gas import ensemble_tail

    out = {}
    for a, (c, b) in arrays.items():
        x, xmin = ensemble_tail(c, q)
        data = {"n_velocities": (c, None), "n_beta": (b, None), "sigma_tail": (x, xmin)}
        out[a] = {}
        for k in KEYS:
            je = joint_mle(KIND[k], data[k][0], xmin=data[k][1])
            out[a][k] = [float(je.y), float(je.se)]
    return out


def replica(plan, seed, cache):
    """One replica's arrays ``{species: (c, beta)}`` (simulated, or read from ``cache``) and
    the simulation's wall time (None when read)."""
    import jax

    from superstat.collisions import simulate
    from superstat.inference.species import species_arrays

    path = None if cache is None else os.path.join(cache, f"s{seed}.npz")
    if path is not None and os.path.exists(path):
        z = np.load(path)
        names = sorted({k[1:] for k in z.files})
        return {a: (z["c" + a], z["b" + a]) for a in names}, None
    t0 = time.perf_counter()
    run = simulate(jax.random.PRNGKey(seed), plan.scene, **plan.simulate_kwargs(),
                   observe=("velocities", "S"))
    arrays = species_arrays(run)
    wall = time.perf_counter() - t0
    if path is not None:
        os.makedirs(cache, exist_ok=True)
        np.savez_compressed(path, **{f"c{a}": v[0] for a, v in arrays.items()},
                            **{f"b{a}": v[1] for a, v in arrays.items()})
    return arrays, wall


def grouped(plan, seeds, cache, size) -> dict:
    """The joint fits over ``size`` replicas pooled (their ensembles side by side)."""
    out = []
    for g in range(len(seeds) // size):
        parts = [replica(plan, s, cache)[0] for s in seeds[g * size:(g + 1) * size]]
        arrays = {a: (np.concatenate([p[a][0] for p in parts]),
                      np.concatenate([p[a][1] for p in parts])) for a in parts[0]}
        out.append(fits(arrays, plan.q))
    return out


def shift(rows, a, k, target) -> tuple[float, float]:
    y = np.array([r[a][k][0] for r in rows])
    return float(np.mean(y) - target), float(np.std(y, ddof=1) / math.sqrt(y.size))


def covered(rows, a, k, target, E, b=0.0, b_se=0.0) -> int:
    from superstat.planning.species_calibration import calibrated_interval

    n = 0
    for r in rows:
        y, se = r[a][k]
        lo, hi = calibrated_interval(y, se, E - 1, b, b_se)
        n += lo <= target <= hi
    return n


def table(data) -> list:
    from superstat.planning.species_calibration import calibration_key

    reps = data["replicas"]
    seeds = sorted(reps, key=int)
    rows = [reps[s] for s in seeds]
    cal = [reps[s] for s in seeds if data["calibrate"][0] <= int(s) < data["calibrate"][1]]
    test = [reps[s] for s in seeds if not data["calibrate"][0] <= int(s) < data["calibrate"][1]]
    E, pt = data["n_ensembles"], data["pseudo_true"]
    lines = [
        f"Scene: {data['scene']}, exact scheme, {E} ensembles x {data['n_particles']} "
        f"particles, t = {data['t']:.6g}, q = {data['q']} (the planner's settings); "
        f"{len(rows)} replicas, seeds {seeds[0]} to {seeds[-1]}; species 1 is the light one. "
        f"Simulation {data['simulate_s']:.0f} s in all, fits {data['fit_s']:.0f} s. "
        f"Calibration key: `{calibration_key(data['key'])}`.",
        "",
        "### Shifts and coverage",
        "",
        "`shift`: mean of `y - log(pseudo-true)` (y = log n, or log(sigma - 1/2)) ± its "
        "standard error; `x 4`, `x 15`: the same for the joint fit over 4 and 15 replicas "
        "pooled (32 and 120 ensembles); `value`: the pseudo-true value times `exp(shift)`; "
        "`raw`: 95% intervals covering the pseudo-true value (band: Clopper-Pearson 95%).",
        "",
        "| species | quantity | pseudo-true | shift (8 ensembles) | value | shift x 4 | shift x 15 "
        "| sd(y) / rms se | raw | band |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for a in sorted(pt):
        for k in KEYS:
            v = pt[a][k]
            target = math.log(v - OFFSET[k])
            b, bs = shift(rows, a, k, target)
            g = [shift(data["groups"][str(G)], a, k, target) for G in GROUPS]
            y = np.array([r[a][k][0] for r in rows])
            se = np.array([r[a][k][1] for r in rows])
            kc = covered(rows, a, k, target, E)
            lo, hi = _clopper(kc, len(rows))
            ratio = np.std(y, ddof=1) / np.sqrt(np.mean(se**2))
            lines.append(
                f"| {a} | {LABEL[k]} | {v:.4f} | {b:+.4f} ± {bs:.4f} | "
                f"{(v - OFFSET[k]) * math.exp(b) + OFFSET[k]:.3f} | {g[0][0]:+.4f} ± {g[0][1]:.4f} "
                f"| {g[1][0]:+.4f} ± {g[1][1]:.4f} | {ratio:.2f} "
                f"| {kc}/{len(rows)} | [{lo:.2f}, {hi:.2f}] |")
    lines += [
        "",
        f"### Held-out check (shift measured on seeds {data['calibrate'][0]} to "
        f"{data['calibrate'][1] - 1}, {len(cal)} replicas; checked on the other {len(test)})",
        "",
        "`calibrated`: intervals moved by the measured shift, with its standard error added in "
        "quadrature (`species_calibration.calibrated_interval`); `floor`: the smallest count a "
        "calibrated 95% interval reaches with probability 1 - 1e-4.",
        "",
        "| species | quantity | shift (calibration seeds) | raw | calibrated | floor |",
        "|---|---|---|---|---|---|",
    ]
    for a in sorted(pt):
        for k in KEYS:
            target = math.log(pt[a][k] - OFFSET[k])
            b, bs = shift(cal, a, k, target)
            lines.append(
                f"| {a} | {LABEL[k]} | {b:+.4f} ± {bs:.4f} | {covered(test, a, k, target, E)}/"
                f"{len(test)} | {covered(test, a, k, target, E, b, bs)}/{len(test)} | "
                f"{_floor(len(test))} |")
    lines += [
        "",
        "### Calibration (every replica): the values of `REPLICA_CALIBRATION`",
        "",
        "| species | quantity | shift | se | replicas |",
        "|---|---|---|---|---|",
    ]
    for a in sorted(pt):
        for k in KEYS:
            b, bs = shift(rows, a, k, math.log(pt[a][k] - OFFSET[k]))
            lines.append(f"| {a} | {LABEL[k]} | {b:+.4f} | {bs:.4f} | {len(rows)} |")
    return lines


def block(data) -> str:
    rec = data["record"]
    return stored_block(NAME, rec, load_note(rec), table(data))


DOCS = os.path.join(os.path.dirname(HERE), "docs", "theory.md")
DOCS_NAME = "species_replicas_summary"


def summary(data) -> list:
    """The findings of docs/theory.md §10.3 ("Replicas of the planned run itself") from the
    stored replicas: the same shifts, ratios and counts as the tables of the page."""
    reps = data["replicas"]
    seeds = sorted(reps, key=int)
    rows = [reps[s] for s in seeds]
    c0, c1 = data["calibrate"]
    cal = [reps[s] for s in seeds if c0 <= int(s) < c1]
    test = [reps[s] for s in seeds if not c0 <= int(s) < c1]
    E, pt, R = data["n_ensembles"], data["pseudo_true"], len(rows)
    big, p1 = GROUPS[-1] * E, scene().p
    st = {}
    for a in sorted(pt):
        for k in KEYS:
            target = math.log(pt[a][k] - OFFSET[k])
            y = np.array([r[a][k][0] for r in rows])
            se = np.array([r[a][k][1] for r in rows])
            b, bs = shift(rows, a, k, target)
            cb, cbs = shift(cal, a, k, target)
            kc = covered(rows, a, k, target, E)
            st[a, k] = {"b": b, "bs": bs, "ratio": float(np.std(y, ddof=1)
                                                        / np.sqrt(np.mean(se**2))),
                        "value": (pt[a][k] - OFFSET[k]) * math.exp(b) + OFFSET[k],
                        "pt": pt[a][k], "raw": kc, "hi": _clopper(kc, R)[1],
                        "g": shift(data["groups"][str(GROUPS[-1])], a, k, target),
                        "test_raw": covered(test, a, k, target, E),
                        "test_cal": covered(test, a, k, target, E, cb, cbs)}
    ratios = [v["ratio"] for v in st.values()]
    nb, nv, sg = st["1", "n_beta"], st["1", "n_velocities"], st["1", "sigma_tail"]
    zero = abs(nb["b"]) < 2.0 * nb["bs"]
    below = [v["hi"] < 0.95 for v in (nv, sg)]
    heavy = max(abs(st["2", k]["b"]) for k in KEYS)
    light, light_keys = ("1", "2"), ("n_velocities", "n_beta", "sigma_tail")

    def counts(a, m):
        return ", ".join(str(st[a, k][m]) for k in light_keys[:-1]) + \
            f" and {st[a, light_keys[-1]][m]}"

    return [
        f"From {R} replicas of {E} gases of {data['n_particles']} particles "
        f"({round(data['n_particles'] * p1)} of species 1, "
        f"{data['n_particles'] - round(data['n_particles'] * p1)} of species 2; "
        "`benchmarks/species_replicas.json`), "
        "shifts on the log scale ± their standard errors:",
        "",
        f"* The jackknife error over {E} gases is right: the replicas' values scatter by "
        f"{min(ratios):.2f} to {max(ratios):.2f} times the root-mean-square error they report, "
        "for every quantity of both species. The light species' between-gas scatter is large, "
        f"but the {E}-gas interval carries it.",
        f"* The light species' n from `beta` {'has no shift' if zero else 'has a shift'} at "
        f"this size: {nb['b']:+.4f} ± {nb['bs']:.4f} on the log scale ({nb['value']:.3f} "
        f"against {nb['pt']:.3f}), and its raw intervals cover {nb['raw']} of {R} times."
        + (" The constant shift of the finite-N law above does not hold here." if zero else ""),
        f"* The light species' n from the velocities and sigma (q = 0.1) have a shift: "
        f"{nv['b']:+.3f} ± {nv['bs']:.3f} and {sg['b']:+.3f} ± {sg['bs']:.3f} "
        f"({nv['value']:.2f} against {nv['pt']:.2f}; {sg['value']:.2f} against "
        f"{sg['pt']:.2f}). Their raw intervals cover {nv['raw']} and {sg['raw']} of {R} "
        "times" + (", below the 95% band (Clopper-Pearson)" if all(below) else "") + ". "
        f"Pooled over {big} gases into one fit the shift is {nv['g'][0]:+.3f} ± "
        f"{nv['g'][1]:.3f} and {sg['g'][0]:+.3f} ± {sg['g'][1]:.3f}: the part that pooling "
        "removes is a small-sample bias of the fit over few gases, the part that stays a "
        f"finite-N property of each gas. The heavy species' shifts are at most {heavy:.3f}.",
        f"* Held-out check: with the shifts measured on the {len(cal)} replicas of seeds {c0} "
        f"to {c1 - 1} and applied to the other {len(test)}, the calibrated intervals (below) "
        f"cover {counts(light[0], 'test_cal')} times for the light species (raw: "
        f"{counts(light[0], 'test_raw')}) and {counts(light[1], 'test_cal')} for the heavy "
        f"one. The 1e-4 floor of Binomial({len(test)}, 0.95) is {_floor(len(test))}.",
    ]


def docs_block(data) -> str:
    """The block ``species_replicas_summary`` of docs/theory.md (markers included) from the
    stored json: what this script writes there."""
    rec = data["record"]
    return stored_block(DOCS_NAME, rec, load_note(rec), summary(data))


def write(data) -> None:
    """Write the page's block, and the summary in docs/theory.md when the page is the
    project's own."""
    write_block_text(MD, NAME, block(data), HEAD)
    if os.path.exists(DOCS) and MD == os.path.join(HERE, "species_replicas.md"):
        write_block_text(DOCS, DOCS_NAME, docs_block(data), "")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, nargs=2, default=(1000, 1121), metavar=("FIRST", "END"))
    p.add_argument("--calibrate", type=int, nargs=2, default=(1001, 1061),
                   metavar=("FIRST", "END"), help="seeds whose shift the held-out check uses")
    p.add_argument("--cache", default=None, help="folder for each replica's arrays")
    p.add_argument("--from-json", action="store_true")
    p.add_argument("--json", default=None)
    p.add_argument("--md", default=None)
    args = p.parse_args(argv)
    global JS, MD
    JS, MD = args.json or JS, args.md or MD
    if args.from_json:
        with open(JS) as fh:
            data = json.load(fh)
        write(data)
        return data
    import superstat
    from superstat._precision import enable_x64
    from superstat.planning.species_calibration import plan_key

    enable_x64()
    rec = start_record(os.path.basename(__file__), argv if argv is not None else sys.argv[1:])
    plan = superstat.plan(scene())
    det = plan.detail
    seeds = list(range(*args.seeds))
    import tempfile

    cache = args.cache or tempfile.mkdtemp(prefix="species_replicas_")  # the groups read back
    reps, sim_s, fit_s = {}, 0.0, 0.0
    for i, s in enumerate(seeds):
        arrays, wall = replica(plan, s, cache)
        sim_s += wall or 0.0
        t0 = time.perf_counter()
        reps[str(s)] = fits(arrays, plan.q)
        fit_s += time.perf_counter() - t0
        print(f"replica {i + 1}/{len(seeds)} (seed {s})", flush=True)
    t0 = time.perf_counter()
    groups = {str(G): grouped(plan, seeds[len(seeds) % G:], cache, G)
              for G in GROUPS}
    fit_s += time.perf_counter() - t0
    pt = {a: dict(d["truth"]) for a, d in det.species.items()}
    data = {"scene": repr(scene()), "n_particles": det.n_particles,
            "n_ensembles": det.n_ensembles, "t": det.t, "q": det.q,
            "key": plan_key(det), "calibrate": list(args.calibrate),
            "pseudo_true": pt, "replicas": reps, "groups": groups,
            "simulate_s": sim_s, "fit_s": fit_s}
    data["record"] = finish_record(rec)
    data = roundtrip(data)
    with open(JS, "w") as fh:
        json.dump(data, fh, indent=1)
    write(data)
    return data


if __name__ == "__main__":
    main()
