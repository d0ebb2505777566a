"""Speed against accuracy across the pipeline, measured in one run on one machine.

For every setting that trades speed for accuracy, sweep it and record wall
time and the error against an exact reference:

1. Collision Monte Carlo of the pure gas (r = 0.5, Gaussian start): scheme
   (batch at fraction f, or the exact continuous-time scheme), particles N,
   ensembles E, final time t, precision. Error: the median-scaled cf
   distance from Eq. (2) (``superstat.planning.cf_deviation``), beside what
   ``superstat.planning.expected_accuracy`` predicted for the setting, and the
   scheme's stationary tail-exponent bias (theory).
2. Langevin engine: integrator (exact OU step, Euler-Maruyama) and step dt for
   an OU process with beta = 1; error: stationary <v^2> - 1.
3. Inference of n from 10^5 Student-t(3) points: full NUTS, binned likelihood,
   SVI, subsampling HMC; error: posterior mean minus 3, and posterior sd.
4. The planner at work: on three scenes, the proposed settings for a target,
   run, against the target and against the default settings.

Writes the block of ``benchmarks/tradeoff.md`` (tables), ``benchmarks/tradeoff.png``
(error against time, Pareto fronts marked) and the raw results (every setting's
timings and errors) to ``benchmarks/tradeoff.json``; ``--from-json
benchmarks/tradeoff.json`` rebuilds the block and the figure from them.

Usage::

    python benchmarks/tradeoff.py            # full (about 10-20 minutes on 2 cores)
    python benchmarks/tradeoff.py --quick    # smoke run
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

import jax
import numpy as np

jax.config.update("jax_enable_x64", True)

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))
sys.path.insert(0, HERE)

from _blocks import (  # noqa: E402
    dump_json,
    finish_record,
    load_note,
    roundtrip,
    start_record,
    stored_block,
)

from superstat.collisions import DEFAULT_FRACTION, simulate  # noqa: E402
from superstat.planning import (  # noqa: E402
    cf_deviation,
    expected_accuracy,
    propose_settings,
)
from superstat.scenes import PureGas  # noqa: E402


def timed(fn, *a, **kw):
    t0 = time.perf_counter()
    out = fn(*a, **kw)
    return out, time.perf_counter() - t0


def pareto(points):
    """Indices of the points not dominated in (time, error), both minimised."""
    idx = sorted(range(len(points)), key=lambda i: (points[i][0], points[i][1]))
    front, best = [], math.inf
    for i in idx:
        if points[i][1] < best:
            front.append(i)
            best = points[i][1]
    return set(front)


# ---------------------------------------------------------------- collisions
def sweep_collisions(quick):
    r = 0.5
    schemes = [("batch", 0.5), ("batch", 0.2), ("batch", 0.05), ("batch", 0.02), ("exact", None)]
    sizes = [2**12] if quick else [2**12, 2**14]
    ts = [10.0] if quick else [10.0, 40.0]
    n_ens = 4 if quick else 8
    rows = []
    for (method, f), n, t in [(s, n, t) for s in schemes for n in sizes for t in ts]:
        for dtype in (["float64", "float32"]
                      if (method, f, n, t) == ("batch", 0.02, sizes[-1], ts[-1]) else ["float64"]):
            kw = dict(n_particles=n, n_ensembles=n_ens, times=[t], method=method, dtype=dtype,
                      observe=("velocities",))
            if f is not None:
                kw["fraction"] = f
            _, first = timed(simulate, jax.random.key(1), PureGas(r=r), **kw)
            run, wall = timed(simulate, jax.random.key(2), PureGas(r=r), **kw)
            d, se, dist = cf_deviation(run.velocities[:, -1, :])
            acc = expected_accuracy(r, n_particles=n, n_ensembles=n_ens, t=float(run.times[-1]),
                                    method=method, fraction=f or 0.02)
            rows.append(dict(method=method, f=f, N=n, E=n_ens, t=t, dtype=dtype, wall=wall,
                             compile=first - wall, dist=dist, se=float(se.max()),
                             pred_bias=float(np.max(np.abs(acc.bias))),
                             pred=acc.cf_distance, sigma_bias=acc.sigma_bias))
            print(f"collisions {method:5s} f={f} N={n} t={t} {dtype}: {wall:.2f}s dist={dist:.4f}",
                  flush=True)
    return rows


# ---------------------------------------------------------------- langevin
def sweep_langevin(quick):
    from superstat.langevin import EulerMaruyama, ExactOU, FixedBeta, simulate_langevin

    paths = 4000 if quick else 20000
    rows = []
    for integ in (ExactOU(), EulerMaruyama()):
        for dt in (0.4, 0.1, 0.025):
            n_steps = int(round(10.0 / dt))
            kw = dict(gamma=1.0, dt=dt, n_steps=n_steps, n_paths=paths, integrator=integ,
                      save_every=n_steps, v0=0.0)
            simulate_langevin(jax.random.key(0), FixedBeta(1.0), **kw)
            run, wall = timed(simulate_langevin, jax.random.key(1), FixedBeta(1.0), **kw)
            v = np.asarray(run.v)[:, -1]
            m2 = float(np.mean(v * v))
            # exact reference at t = 10 from v = 0: 1 - exp(-2 t)
            ref = -math.expm1(-2 * n_steps * dt)
            rows.append(dict(integrator=type(integ).__name__, dt=dt, steps=n_steps, paths=paths,
                             wall=wall, err=abs(m2 - ref),
                             se=float(np.std(v * v) / math.sqrt(paths)), bias=m2 - ref))
            print(f"langevin {type(integ).__name__} dt={dt}: {wall:.2f}s err={m2 - ref:+.4f}",
                  flush=True)
    return rows


# ---------------------------------------------------------------- inference
def sweep_inference(quick):
    import superstat
    from superstat.inference import fit
    from superstat.models import beck_marginal

    superstat.enable_x64()
    n_data = 10_000 if quick else 100_000
    v = np.random.default_rng(7).standard_t(3, n_data) / math.sqrt(3.0)
    rows = []
    for method in ("nuts", "binned", "svi", "subsample"):
        kw = dict(method=method, seed=0, num_warmup=300 if quick else 500,
                  num_samples=500 if quick else 1000, on_fail="ignore")
        res, wall = timed(fit, beck_marginal, v, **kw)
        n_draws = res.draws("n").ravel()
        s = res.summary["n"]
        rows.append(dict(method=method, N=n_data, wall=wall, bias=float(n_draws.mean() - 3.0),
                         sd=float(n_draws.std()), ess=float(getattr(s, "ess", float("nan")))))
        print(f"inference {method}: {wall:.1f}s bias={n_draws.mean() - 3:+.4f} "
              f"sd={n_draws.std():.4f}", flush=True)
    return rows


# ---------------------------------------------------------------- planner
def planner_demo(quick):
    cases = [(0.5, dict(cf_target=6e-3)), (0.0, dict(cf_target=6e-3)),
             (0.9, dict(cf_target=1e-2, sigma_bias_target=0.02))]
    if quick:
        cases = cases[:1]
    default = dict(n_particles=2**14, n_ensembles=8, times=[40.0], method="batch",
                   fraction=DEFAULT_FRACTION)
    rows = []
    for r, target in cases:
        prop, plan_s = timed(propose_settings, r, **target)
        kw = prop.settings.simulate_kwargs()
        kw["observe"] = ("velocities",)
        simulate(jax.random.key(5), PureGas(r=r), **kw)
        run, wall = timed(simulate, jax.random.key(6), PureGas(r=r), **kw)
        d, se, dist = cf_deviation(run.velocities[:, -1, :])
        simulate(jax.random.key(5), PureGas(r=r), observe=("velocities",), **default)
        drun, dwall = timed(simulate, jax.random.key(6), PureGas(r=r), observe=("velocities",),
                            **default)
        dd, dse, ddist = cf_deviation(drun.velocities[:, -1, :])
        st = prop.settings
        settings = dict(method=st.method, fraction=st.fraction, n_particles=st.n_particles,
                        n_ensembles=st.n_ensembles, t=st.t)
        rows.append(dict(r=r, target=target, settings=settings, predicted_s=prop.seconds,
                         wall=wall, dist=dist, se=float(se.max()), pred=prop.expected.cf_distance,
                         plan_s=plan_s, default_wall=dwall, default_dist=ddist))
        print(f"planner r={r} {target}: {prop.settings} -> {wall:.2f}s dist={dist:.4f}; "
              f"default {dwall:.2f}s dist={ddist:.4f}", flush=True)
    return rows


NAME = "tradeoff"
HEAD = "# Speed against accuracy\n\n"


def render(stored):
    """The lines of the block from the stored rows (every setting's timings and errors)."""
    col, lan, inf, plan = (stored[k] for k in ("collisions", "langevin", "inference", "planner"))
    lines = [f"{stored['platform']}; total {stored['total_s']:.0f} s. Wall times exclude "
             "compilation (a second, identical call is timed, once per setting). "
             "Rows marked * are on the Pareto front "
             "(no other row is both faster and more accurate).", ""]
    lines += ["## Collision Monte Carlo (pure gas, r = 0.5, Gaussian start)", "",
              "dist: measured max_k |d_k| (median-scaled cf vs Eq. (2), k = 0.5, 1, 2); "
              "se: its standard error; "
              "predicted bound: mean-field bias + 3 se from `expected_accuracy`; "
              "compile s is 0 where an earlier row compiled the same shapes; "
              "sigma bias: the scheme's stationary tail "
              "exponent minus 2 (theory).", "",
              "| | scheme | N | E | t | dtype | wall s | compile s | dist | se "
              "| predicted bias | predicted bound | sigma bias |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    front = pareto([(c["wall"], c["dist"]) for c in col])
    for i, c in enumerate(col):
        sch = "exact" if c["method"] == "exact" else f"batch f={c['f']}"
        lines.append(f"| {'*' if i in front else ''} | {sch} | {c['N']} | {c['E']} | {c['t']:g} "
                     f"| {c['dtype']} | {c['wall']:.2f} | "
                     f"{c['compile']:.1f} | {c['dist']:.4f} | {c['se']:.4f} "
                     f"| {c['pred_bias']:.4f} | {c['pred']:.4f} | {c['sigma_bias']:.3f} |")
    lines += ["", "## Langevin engine (OU, beta = 1, gamma = 1, t = 10 from v = 0)", "",
              "| | integrator | dt | steps | paths | wall s | <v^2> error | se |",
              "|---|---|---|---|---|---|---|---|"]
    front = pareto([(c["wall"], max(abs(c["bias"]), c["se"])) for c in lan])
    for i, c in enumerate(lan):
        lines.append(f"| {'*' if i in front else ''} | {c['integrator']} | {c['dt']} "
                     f"| {c['steps']} | {c['paths']} | {c['wall']:.3f} | {c['bias']:+.4f} "
                     f"| {c['se']:.4f} |")
    lines += ["", f"## Inference of n (Student-t, n = 3, {inf[0]['N'] if inf else 0} points)", "",
              "| | method | wall s | posterior mean - 3 | posterior sd | ESS |",
              "|---|---|---|---|---|---|"]
    front = pareto([(c["wall"], abs(c["bias"])) for c in inf])
    for i, c in enumerate(inf):
        lines.append(f"| {'*' if i in front else ''} | {c['method']} | {c['wall']:.1f} "
                     f"| {c['bias']:+.4f} | {c['sd']:.4f} | {c['ess']:.0f} |")
    lines += ["", "## The planner at work", "",
              "`propose_settings(r, target)` chooses the cheapest grid setting "
              "whose expected accuracy meets the "
              "target (margin: 3 standard errors per k); the run is then made and measured; "
              "predicted s excludes "
              "compilation, like the measured wall s. Default: batch f = "
              f"{stored['default_fraction']}, N = 2^14, E = 8, t = 40 (the scale of a typical "
              "run).", "",
              "| r | target | proposed | predicted s | wall s | dist (se) | meets "
              "| default wall s | default dist | default meets |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for c in plan:
        s = c["settings"]
        sch = "exact" if s["method"] == "exact" else f"batch f={s['fraction']:g}"
        tgt = ", ".join(f"{k.replace('_target', '')} <= {v:g}" for k, v in c["target"].items())
        ok = "yes" if c["dist"] <= c["target"].get("cf_target", math.inf) else "no"
        dok = "yes" if c["default_dist"] <= c["target"].get("cf_target", math.inf) else "no"
        lines.append(f"| {c['r']} | {tgt} | {sch}, N={s['n_particles']}, E={s['n_ensembles']}, "
                     f"t={s['t']:g} | {c['predicted_s']:.2f} | "
                     f"{c['wall']:.2f} | {c['dist']:.4f} ({c['se']:.4f}) | {ok} "
                     f"| {c['default_wall']:.2f} | {c['default_dist']:.4f} | {dok} |")
    lines += ["", "![error against time](tradeoff.png)"]
    return lines


def note(stored):
    return (load_note(stored["run"]) + "; raw results (every setting's timings and errors) in "
            "benchmarks/tradeoff.json (`--from-json` rebuilds this block and the figure)")


def block(stored):
    """The generated block (markers included) for the stored json ``stored``."""
    return stored_block(NAME, stored["run"], note(stored), render(stored))


def write_page(path, body):
    """The whole page: its title and the block (the script writes every line of it)."""
    with open(path, "w") as fh:
        fh.write(HEAD + body + "\n")


def plot(stored, path):
    col, lan, inf = stored["collisions"], stored["langevin"], stored["inference"]
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.5))
    for ax, rows, err, lab, title in (
        (axes[0], col, lambda c: c["dist"],
         lambda c: ("exact" if c["method"] == "exact" else f"f={c['f']}")
         + f" N={c['N']} t={c['t']:g}",
         "collisions: cf distance"),
        (axes[1], lan, lambda c: max(abs(c["bias"]), c["se"]),
         lambda c: f"{c['integrator']} dt={c['dt']}", "Langevin: |<v^2> error|"),
        (axes[2], inf, lambda c: abs(c["bias"]), lambda c: c["method"], "inference: |mean n - 3|"),
    ):
        if not rows:
            continue
        pts = [(c["wall"], err(c)) for c in rows]
        front = pareto(pts)
        for i, (x, y) in enumerate(pts):
            ax.scatter(x, y, c="C3" if i in front else "C0", s=30)
            ax.annotate(lab(rows[i]), (x, y), fontsize=6)
        fx = sorted(pts[i] for i in front)
        ax.plot([p[0] for p in fx], [p[1] for p in fx], "C3--", lw=1, label="Pareto front")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("wall time (s)")
        ax.set_title(title)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sizes (smoke run)")
    ap.add_argument("--skip", nargs="*", default=[],
                    choices=["collisions", "langevin", "inference", "planner"])
    ap.add_argument("--out", default=os.path.join(HERE, "tradeoff.md"))
    ap.add_argument("--json", default=os.path.join(HERE, "tradeoff.json"),
                    help="raw results: every setting's timings and errors")
    ap.add_argument("--from-json", default=None, metavar="PATH",
                    help="rewrite the block and the figure from a stored json (no runs)")
    args = ap.parse_args(argv)
    png = os.path.join(os.path.dirname(os.path.abspath(args.out)), "tradeoff.png")
    if args.from_json:
        with open(args.from_json) as fh:
            stored = json.load(fh)
        write_page(args.out, block(stored))
        plot(stored, png)
        return
    rec = start_record("tradeoff.py", argv)
    t0 = time.perf_counter()
    col = [] if "collisions" in args.skip else sweep_collisions(args.quick)
    lan = [] if "langevin" in args.skip else sweep_langevin(args.quick)
    inf = [] if "inference" in args.skip else sweep_inference(args.quick)
    plan = [] if "planner" in args.skip else planner_demo(args.quick)
    total = time.perf_counter() - t0
    stored = roundtrip({
        "run": finish_record(rec), "total_s": total, "default_fraction": DEFAULT_FRACTION,
        "platform": f"jax on {jax.devices()[0].platform}",
        "collisions": col, "langevin": lan, "inference": inf, "planner": plan})
    dump_json(args.json, stored)
    write_page(args.out, block(stored))
    plot(stored, png)
    print("\n".join(render(stored)))


if __name__ == "__main__":
    main()
