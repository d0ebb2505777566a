r"""Tail exponent of the scaling state from 1e4 to 1e7 velocities: bias against width.

Data: ``N`` i.i.d. velocities of the scaling state, Eq. (2),
``P(c) = (2/pi) (1 + c^2)^-2``, i.e. Student-t with 3 degrees of freedom and
scale ``1/sqrt(3)`` (variance 1); truth ``sigma = 2``, ``n = 3`` and
``n - (2 sigma - 1) = 0`` (Eq. (18)).

Per replica, on one pooled sample:

- the tail: the speeds above the ``(1 - q)`` quantile of ``|c|``
  (:func:`superstat.inference.ensemble_tail`, the main job's rule, q = 0.1);
- ``sigma`` from the truncated generalised Lorentzian ``(1 + x^2/b)^-sigma`` above
  that threshold (:class:`models.LorentzianTail`, exact for Eq. (2) with
  ``b = 1`` at any threshold, docs/theory.md §7.1);
- ``n`` from the Student-t marginal of the velocities, Eq. (12) (binned, 200 bins);
- for comparison, ``sigma`` from a pure power law (Pareto) above the same
  threshold: the exact conjugate posterior of :func:`models.power_law_tail`
  (:func:`superstat.inference.pareto_conjugate`), whose bias is about
  ``-0.72 / xmin^2`` and does not shrink with ``N`` (docs/theory.md §7.1).

The Lorentzian and Student-t posteriors are the main job's stage-1 estimates
(:func:`superstat.inference.ensemble_fit.per_ensemble_mle`: exact
maximum likelihood by damped Newton and the Laplace approximation of the
likelihood in ``log(sigma - 1/2)``, ``log n``); each replica is one "ensemble".
Full NUTS (:func:`superstat.inference.fit`, what ``beck_analysis`` runs on a
single pooled sample) costs 20-45 s per replica on this machine, most of it
compilation, and is out of the compute budget for 65+ replicas; ``--nuts-check``
runs it on a few replicas and prints the two posteriors side by side.
``n`` and ``sigma`` are fitted separately, so the difference
``n - (2 sigma - 1)`` pairs independent draws of the two posteriors (as
:func:`superstat.inference.verdict` does).

Per size the table reports, for each quantity: coverage of the 95% HDI over
``R`` replicas with the central 99% binomial band, the mean bias in units of
its standard error over replicas (``z``; |z| > 3 is suspicious), the ratio of
the mean posterior sd to the scatter of the posterior means (1 when
calibrated), and the median seconds per fit (compilation excluded).

Run (writes the block of benchmarks/tail_sweep.md, and every replica's posterior
summary and seconds, the raw results, to benchmarks/tail_sweep.json)::

    python benchmarks/tail_sweep.py --replicas 20 --replicas-1e7 20
    python benchmarks/tail_sweep.py --from-json benchmarks/tail_sweep.json   # table only
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
if HERE not in sys.path:  # also when loaded by file name (tests/inference/test_tail_sweep.py)
    sys.path.insert(0, HERE)

from _blocks import (  # noqa: E402
    dump_json,
    finish_record,
    load_note,
    roundtrip,
    start_record,
    stored_block,
    write_block_text,
)

TRUTH = {"sigma": 2.0, "n": 3.0, "diff": 0.0, "sigma_pl": 2.0, "diff_pl": 0.0}
LABEL = {
    "sigma": "sigma, Lorentzian tail",
    "n": "n, Student-t",
    "diff": "n - (2 sigma - 1)",
    "sigma_pl": "sigma, pure power law",
    "diff_pl": "n - (2 sigma_pl - 1)",
}
NUM_DRAWS = 4000


def scaling_state(rng, n):
    """``n`` i.i.d. draws of Eq. (2): ``t_3 / sqrt(3)``."""
    return rng.standard_t(3, n) / np.sqrt(3.0)


def hdi(d, level=0.95):
    """Shortest interval holding ``level`` of the draws."""
    s = np.sort(np.ravel(d))
    k = int(np.floor(level * s.size))
    i = int(np.argmin(s[k:] - s[: s.size - k]))
    return float(s[i]), float(s[i + k])


def estimate(c, *, q=0.1, seed=0):
    """Posterior draws of sigma (Lorentzian), n, sigma (power law) from one sample ``c``.

    Returns ``(draws, seconds)``: dicts keyed by :data:`TRUTH`'s names and by
    ``"tail"``, ``"t"``, ``"pl"``.
    """
    from superstat.inference import ensemble_tail, pareto_conjugate
    from superstat.inference.ensemble_fit import per_ensemble_mle

    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    x, xmin = ensemble_tail(c[None, :], q)
    t_thr = time.perf_counter() - t0
    t0 = time.perf_counter()
    et = per_ensemble_mle("tail", x, xmin=xmin)
    t_tail = time.perf_counter() - t0 + t_thr
    t0 = time.perf_counter()
    ev = per_ensemble_mle("student_t", c[None, :])
    t_t = time.perf_counter() - t0
    if not (et.converged[0] and ev.converged[0]):
        raise RuntimeError(f"stage-1 fit did not converge (tail {et.converged}, t {ev.converged})")
    z = rng.standard_normal((3, NUM_DRAWS))
    sigma = 0.5 + np.exp(et.y[0] + et.se[0] * z[0])
    n = np.exp(ev.y[0] + ev.se[0] * z[1])
    t0 = time.perf_counter()
    xt = x[np.isfinite(x)]
    sh, rt = pareto_conjugate(xt, xmin)
    a = rng.gamma(sh, 1.0 / rt, NUM_DRAWS)
    t_pl = time.perf_counter() - t0 + t_thr
    sigma_pl = 0.5 * (a + 1.0)
    n2 = rng.permutation(n)
    draws = {"sigma": sigma, "n": n, "diff": n2 - (2.0 * sigma - 1.0),
             "sigma_pl": sigma_pl, "diff_pl": n2 - (2.0 * sigma_pl - 1.0), "xmin": xmin}
    return draws, {"tail": t_tail, "t": t_t, "pl": t_pl}


def summarize(rows, name):
    """Coverage, bias z, sd ratio of quantity ``name`` over replica rows."""
    truth = TRUTH[name]
    means = np.array([r[name]["mean"] for r in rows])
    sds = np.array([r[name]["sd"] for r in rows])
    cover = int(sum(r[name]["lo"] <= truth <= r[name]["hi"] for r in rows))
    R = len(rows)
    scatter = float(np.std(means, ddof=1))
    bias = float(np.mean(means) - truth)
    return {"R": R, "cover": cover, "bias": bias, "z": bias / (scatter / np.sqrt(R)),
            "sd": float(np.mean(sds)), "scatter": scatter, "ratio": float(np.mean(sds)) / scatter}


def sd_ratio_band(R, level=0.99):
    """Central ``level`` band of the sd ratio of a calibrated posterior over ``R`` replicas:
    the scatter of ``R`` normal means is ``sd sqrt(chi2_(R-1) / (R - 1))``."""
    from scipy import stats

    a = (1.0 - level) / 2.0
    return (float(np.sqrt((R - 1) / stats.chi2.isf(a, R - 1))),
            float(np.sqrt((R - 1) / stats.chi2.ppf(a, R - 1))))


def binomial_band(R, p=0.95, level=0.99):
    """Central ``level`` band of Binomial(R, p), as counts (lo, hi)."""
    from scipy import stats

    a = (1.0 - level) / 2.0
    return int(stats.binom.ppf(a, R, p)), int(stats.binom.isf(a, R, p))


def reduce(d, truth):
    lo, hi = hdi(d)
    return {"mean": float(np.mean(d)), "sd": float(np.std(d)), "lo": lo, "hi": hi}


def run_size(N, R, *, q=0.1, seed=0, log=print):
    rows, secs, xmins = [], [], []
    for j in range(R):
        c = scaling_state(np.random.default_rng([seed, N, j]), N)
        d, s = estimate(c, q=q, seed=j)
        rows.append({k: reduce(d[k], TRUTH[k]) for k in TRUTH})
        secs.append(s)
        xmins.append(d["xmin"])
        log(f"  N={N:.0e} replica {j}: sigma {rows[-1]['sigma']['mean']:.4f} "
            f"n {rows[-1]['n']['mean']:.4f} sigma_pl {rows[-1]['sigma_pl']['mean']:.4f} "
            f"({s['tail']:.2f} s + {s['t']:.2f} s)")
    return {"N": N, "R": R, "rows": rows, "secs": secs, "sec": median_seconds(secs),
            "xmins": [float(x) for x in xmins], "xmin": float(np.mean(xmins)),
            "stats": {k: summarize(rows, k) for k in TRUTH}}


def median_seconds(secs):
    """Median seconds per fit over the replicas after the first (which pays the compilation)."""
    return {k: float(np.median([s[k] for s in secs[1:]] or [secs[0][k]])) for k in secs[0]}


def nuts_check(N, seed=0, q=0.1):
    """One replica through ``beck_analysis`` (E = 1: full NUTS) next to the stage-1 posterior."""
    from superstat.inference import beck_analysis

    c = scaling_state(np.random.default_rng([seed, N, 0]), N)
    d, _ = estimate(c, q=q, seed=0)
    t0 = time.perf_counter()
    res = beck_analysis(c[None, :], q=q, seed=0)
    sec = time.perf_counter() - t0
    out = []
    for name, fit_name, site in (("sigma", "sigma_tail", "sigma"), ("n", "n_velocities", "n")):
        s = res.fits[fit_name].summary[site]
        lo, hi = hdi(d[name])
        out.append((N, LABEL[name], s.mean, s.hdi95, float(np.mean(d[name])), (lo, hi),
                    res.fits[fit_name].info["method"]))
    return out, sec


def table(results):
    lines = ["| N | R | xmin | quantity | 95% HDI coverage | 99% band | bias | bias z | "
             "mean post. sd | scatter of means | sd ratio | s / fit |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for res in results:
        lo, hi = binomial_band(res["R"])
        med = median_seconds(res["secs"])
        xmin = float(np.mean(res["xmins"]))
        for k in TRUTH:
            s = summarize(res["rows"], k)
            sec = {"sigma": med["tail"], "n": med["t"], "sigma_pl": med["pl"]}
            flag = "" if lo <= s["cover"] <= hi else " **out**"
            cost = f"{sec[k]:.3f}" if k in sec else ""
            lines.append(
                f"| {res['N']:.0e} | {res['R']} | {xmin:.3f} | {LABEL[k]} | "
                f"{s['cover']}/{s['R']}{flag} | [{lo}, {hi}] | {s['bias']:+.4f} | {s['z']:+.1f} | "
                f"{s['sd']:.4f} | {s['scatter']:.4f} | {s['ratio']:.2f} | {cost} |")
    return "\n".join(lines)


NAME = "tail_sweep"
HEAD = ("# Tail exponent from 1e4 to 1e7 velocities of Eq. (2)\n\n"
        "Coverage, bias and width of sigma (truncated Lorentzian tail above the 0.9 "
        "quantile), n (Student-t) and n - (2 sigma - 1), against a pure power law above "
        "the same threshold. Written by `benchmarks/tail_sweep.py`; see its docstring.\n\n")


def render(stored):
    """The lines of the block from the stored replicas (every replica's posterior summary
    and seconds per fit) and the NUTS checks."""
    body = table(stored["results"])
    body += ("\n\nCoverage out of the 99% binomial band is marked **out**. bias z = mean bias / "
             "(scatter of means / sqrt(R)). n and sigma are fitted separately; the differences "
             "pair independent draws. s / fit: median over replicas after the first "
             "(compilation excluded); the power-law fit is closed form. 99% band of the sd "
             "ratio of a calibrated posterior (sqrt((R - 1) / chi2_(R-1))): "
             + ", ".join(f"[{lo:.2f}, {hi:.2f}] for R = {R}" for R, (lo, hi) in
                         sorted({r["R"]: sd_ratio_band(r["R"]) for r in
                                 stored["results"]}.items()))
             + ".\n")
    if stored["checks"]:
        body += ("\nFull NUTS (`beck_analysis` on the pooled sample, E = 1) against the stage-1 "
                 "posterior used above, replica 0:\n\n"
                 "| N | quantity | NUTS mean | NUTS 95% HDI | stage-1 mean | stage-1 95% HDI | "
                 "NUTS method | NUTS s (both fits) |\n|---|---|---|---|---|---|---|---|\n")
        for rows, sec in stored["checks"]:
            for N, lab, m, h, m1, h1, meth in rows:
                body += (f"| {N:.0e} | {lab} | {m:.4f} | [{h[0]:.4f}, {h[1]:.4f}] | {m1:.4f} | "
                         f"[{h1[0]:.4f}, {h1[1]:.4f}] | {meth} | {sec:.0f} |\n")
    return body.rstrip().split("\n")


def note(stored):
    return (load_note(stored["run"]) + "; raw results (every replica's posterior summary and "
            "seconds) in benchmarks/tail_sweep.json (`--from-json` rebuilds this block)")


def block(stored):
    """The generated block (markers included) for the stored json ``stored``."""
    return stored_block(NAME, stored["run"], note(stored), render(stored))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", type=float, nargs="+", default=[1e4, 1e5, 1e6, 1e7])
    p.add_argument("--replicas", type=int, default=20, help="replicas per size below 1e7")
    p.add_argument("--replicas-1e7", type=int, default=20, help="replicas at N >= 1e7")
    p.add_argument("--q", type=float, default=0.1)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--nuts-check", type=float, nargs="*", default=[1e4, 1e5],
                   help="sizes at which one replica is also fitted by full NUTS")
    p.add_argument("--out", default=os.path.join(HERE, "tail_sweep.md"))
    p.add_argument("--json", default=os.path.join(HERE, "tail_sweep.json"),
                   help="raw results: every replica's posterior summary and seconds")
    p.add_argument("--from-json", default=None, metavar="PATH",
                   help="rewrite the block from a stored json (no fits)")
    args = p.parse_args(argv)
    if args.from_json:
        with open(args.from_json) as fh:
            write_block_text(args.out, NAME, block(json.load(fh)), HEAD)
        return None
    rec = start_record("tail_sweep.py", argv)

    import superstat

    superstat.enable_x64()
    results = []
    for N in args.sizes:
        N = int(N)
        R = args.replicas_1e7 if N >= 10_000_000 else args.replicas
        results.append(run_size(N, R, q=args.q, seed=args.seed))
    checks = []
    for N in args.nuts_check:
        rows, sec = nuts_check(int(N), seed=args.seed, q=args.q)
        checks.append((rows, sec))
    stored = roundtrip({"run": finish_record(rec), "q": args.q, "seed": args.seed,
                        "results": [{k: r[k] for k in ("N", "R", "rows", "secs", "xmins")}
                                    for r in results],
                        "checks": checks})
    dump_json(args.json, stored)
    write_block_text(args.out, NAME, block(stored), HEAD)
    print("\n".join(render(stored)))
    return results


if __name__ == "__main__":
    main()
