"""Coverage of the time-series superstatistics interval for n (docs/theory.md §7.2-§7.4).

For each n and each source of series, ``--replicas`` series with fresh seeds
are analysed by :func:`superstat.inference.analyze_series` (the whole
pipeline: kurtosis time scale, window sums, correlation handling, composite
weight, NUTS fit of the chi-square window-sum model) and the fraction of 95%
intervals (HDI) of n that cover the true n is recorded, with the binomial 99%
band of that fraction if the intervals were exact. Sources:

* ``iid``: :func:`superstat.inference.chi2_beta_series` (beta ~ chi-square(n),
  mean beta0, renewed after geometric holding times of mean ``--hold``
  samples; independent Gaussian samples given beta);
* ``langevin``: :func:`superstat.simulate_langevin` with
  ``BeckChiSquare(n, beta0, tau)`` (Eq. (7), exponential holding times of mean
  ``--hold`` samples), gamma = 1 and sampling step dt = 0.5, so consecutive
  samples are correlated (rho = exp(-gamma dt) = 0.61).

Also written: the interval width against the spread of the point estimate
over replicas, and (cheap, maximum likelihood only) the bias of n for the
Langevin series with short windows under the three ways of handling the
correlation of samples (``none``, ``thin``, ``acf``).

Writes the tables between ``<!-- BEGIN timeseries -->`` and
``<!-- END timeseries -->`` of ``benchmarks/calibration_timeseries.md``.

The replicas are fitted with ``method="svi"`` by default (a full-rank
Gaussian guide in the unconstrained space, adequate for this two-parameter,
nearly Gaussian posterior; NUTS costs about 5 times more here, mostly its
compilation per fit), and ``--nuts-check`` replicas per case are refitted with
NUTS so that the two can be compared in the same table.

Run: ``python benchmarks/calibration_timeseries.py`` (about 10-15 minutes on 2 cores).

Model choice (``--study classes``, block ``classes``): series whose beta is
chi-square (n = 3, 10), inverse chi-square (n = 3, 10) or log-normal
(s = 0.5, 1; mean of beta near 2), renewed after geometric holding times of
mean ``--class-holds`` samples (long against the window, and comparable to
it), each analysed by :func:`superstat.inference.analyze_series` with all
three classes (grid route). Written: the confusion table of the verdict
(docs/series.md: the class of largest LOO weight when that weight is at
least 0.9 and its lead passes :func:`superstat.inference.timeseries.lead_tests`,
else "undecided") against the true class, beside the verdict of the LOO
weight alone on the same analyses, and the coverage of the true class's two
parameters by their 95% HDIs. Replicas run in rounds (every case once per
round); ``--max-minutes`` stops after the last whole round within the time,
``--rep-start`` adds further replicas in another run, and ``--from-json``
writes the table from the raw results of several runs.

Interval width on Langevin series (``--study width``, block ``width``): for
replica sets of several seeds (``--width-seeds``), the ratio of the spread of
the posterior means of n to the RMS posterior sd, the spread of ``z = (log
n_mle - log n) / sd(log n)``, how often ``abs(z) > 2.6``, and the composite
weight (its median, its relative spread over replicas, and its median where
``abs(z) > 2``), with the kurtosis T and optionally fixed windows
(``--width-T``).
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing as mp
import os
import re
import sys
import time
import warnings

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
BEGIN, END = "<!-- BEGIN timeseries -->", "<!-- END timeseries -->"
BETA0 = 2.0
GAMMA, DT = 1.0, 0.5


def _setup():
    import jax

    jax.config.update("jax_enable_x64", True)


def _series(source, n, replicas, blocks, hold, seed):
    """``replicas`` series of ``blocks * hold`` samples with chi-square(n) beta."""
    if source == "iid":
        from superstat.inference.timeseries import chi2_beta_series

        ss = np.random.SeedSequence([seed, int(n * 1000), 1])
        return [
            chi2_beta_series(np.random.default_rng(s), n=n, beta0=BETA0, n_windows=blocks,
                             window=hold)[0]
            for s in ss.spawn(replicas)
        ]
    import jax

    import superstat
    from superstat.langevin import BeckChiSquare

    run = superstat.simulate_langevin(
        jax.random.key(seed * 7919 + int(n * 1000)),
        BeckChiSquare(n, BETA0, tau=hold * DT),
        gamma=GAMMA, dt=DT, n_steps=blocks * hold, n_paths=replicas,
    )
    return [np.asarray(run.v[i]) for i in range(replicas)]


def _analyse(job):
    _setup()
    from superstat.inference import DiagnosticsWarning, analyze_series

    case, rep, u, n_true, fit_kw, nuts_check = job
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DiagnosticsWarning)
        kw = {k: v for k, v in fit_kw.items() if k != "num_warmup" or fit_kw["method"] != "grid"}
        res = analyze_series(u, seed=rep, classes=("chi2",), **kw)
        nuts = None
        if nuts_check:
            kw = {k: v for k, v in fit_kw.items() if k != "method"}
            nuts = analyze_series(u, seed=rep, classes=("chi2",), method="nuts", **kw)
    s = res.n
    f = res.fits["chi2"]
    out = {}
    if nuts is not None:
        out = {"nuts_mean": nuts.n["mean"], "nuts_sd": nuts.n["sd"],
               "nuts_ok": bool(nuts.fits["chi2"].ok)}
    return out | {
        "case": case, "rep": rep, "mean": s["mean"], "sd": s["sd"], "lo": s["hdi95"][0],
        "hi": s["hdi95"][1], "covers": bool(s["hdi95"][0] <= n_true <= s["hdi95"][1]),
        "ok": bool(getattr(f, "ok", s["ess"] >= 400)),
        "problems": list(getattr(f, "problems", [])), "T": res.window, "k": res.dof,
        "c": res.scale, "weight": res.weight["weight"], "n_mle": res.weight["n_mle"],
        "seconds": time.perf_counter() - t0,
    }


def _band(N, p=0.95, level=0.99):
    from scipy.stats import binom

    a = (1 - level) / 2
    return int(binom.ppf(a, N, p)), int(binom.isf(a, N, p))


def _correlation_table(series, n_true, windows):
    """ML estimate of n, Langevin series, short windows: none / thin / acf."""
    from superstat.inference.timeseries import (
        composite_weight,
        effective_dof,
        window_autocorrelation,
        window_sums,
    )

    rows = []
    for T in windows:
        est = {"none": [], "thin": [], "acf": []}
        for u in series:
            rho = window_autocorrelation(u, T)
            Q, k = window_sums(u, T)
            est["none"].append(composite_weight(Q, k)["n_mle"])
            k2, c2 = effective_dof(rho, T)
            est["acf"].append(composite_weight(Q, k2, c2)["n_mle"])
            m = int(math.ceil(1 + 2 * np.sum(rho[1:])))
            Tt = max(4, round(T / m))
            Qt, kt = window_sums(u[::m], Tt)
            est["thin"].append(composite_weight(Qt, kt)["n_mle"])
        rows.append((T, {k: (float(np.mean(v)), float(np.std(v, ddof=1) / math.sqrt(len(v))))
                         for k, v in est.items()}))
    return rows


def beta_series(rng, law, a, beta0, size, hold):
    """Series of ``size`` samples whose beta follows ``law`` (chi2 / inv_chi2: shape n = a,
    mean beta0; lognormal: s = a, mu = log beta0 - s^2/2), renewed after geometric holding
    times of mean ``hold``; Gaussian samples given beta. Returns (u, true parameters)."""
    lengths = rng.geometric(1.0 / hold, size=4 * (size // hold) + 10)
    starts = np.cumsum(lengths)
    nb = int(np.searchsorted(starts, size)) + 1
    if law == "chi2":
        b = rng.gamma(0.5 * a, 2.0 * beta0 / a, size=nb)
        truth = {"n": a, "beta0": beta0}
    elif law == "inv_chi2":
        b = 1.0 / rng.gamma(0.5 * a + 1.0, 1.0 / (0.5 * a * beta0), size=nb)
        truth = {"n": a, "beta0": beta0}
    else:
        mu = math.log(beta0) - 0.5 * a * a
        b = np.exp(rng.normal(mu, a, size=nb))
        truth = {"mu": mu, "s": a}
    block = np.searchsorted(starts, np.arange(size), side="right")
    return rng.standard_normal(size) / np.sqrt(b[block]), truth


CLASS_CASES = [("chi2", 3.0), ("chi2", 10.0), ("inv_chi2", 3.0), ("inv_chi2", 10.0),
               ("lognormal", 0.5), ("lognormal", 1.0)]


def _class_job(job):
    _setup()
    from superstat.inference import analyze_series
    from superstat.inference.series_result import DECIDE_WEIGHT

    law, a, hold, rep, size, seed = job
    rng = np.random.default_rng([seed, rep, int(a * 100), hold, len(law)])
    u, truth = beta_series(rng, law, a, BETA0, size, hold)
    t0 = time.perf_counter()
    try:
        res = analyze_series(u, seed=rep)
    except (ValueError, RuntimeError) as exc:
        return {"law": law, "a": a, "hold": hold, "rep": rep, "size": size,
                "refused": str(exc)}
    r2 = res.rms ** 2
    scaled = dict(truth)
    if "beta0" in scaled:
        scaled["beta0"] = truth["beta0"] * r2
    else:
        scaled["mu"] = truth["mu"] + math.log(r2)
    cover = {}
    if law in res.params:
        for k, v in scaled.items():
            lo, hi = res.params[law][k]["hdi95"]
            cover[k] = bool(lo <= v <= hi)
    lw = res.loo_weights
    weight_only = res.best if lw and lw[res.best] >= DECIDE_WEIGHT and len(lw) == 3 \
        else "undecided"
    return {"law": law, "a": a, "hold": hold, "rep": rep, "size": size, "verdict": res.verdict,
            "verdict_weight_only": weight_only, "best": res.best, "weights": lw,
            "choice": res.choice, "elpd": res.elpd, "cover": cover, "T": res.window,
            "n_windows": int(res.sums.size), "weight": res.weight["weight"],
            "notes": list(res.notes), "seconds": time.perf_counter() - t0}


def _class_rows(out, verdict_key):
    names = ["chi2", "inv_chi2", "lognormal", "undecided"]
    rows = []
    for size, hold in sorted({(r["size"], r["hold"]) for r in out}, key=lambda t: (t[0], -t[1])):
        for law, a in CLASS_CASES:
            rs = [r for r in out if r["law"] == law and r["a"] == a and r["hold"] == hold
                  and r["size"] == size]
            ok = [r for r in rs if "refused" not in r]
            counts = {k: sum(r[verdict_key] == k for r in ok) for k in names}
            shape = f"n = {a:g}" if law != "lognormal" else f"s = {a:g}"
            rows.append((law, shape, size, hold, rs, ok, counts))
    return names, rows


def class_study(args, argv):
    """Confusion table and coverage per class (module docstring)."""
    t0 = time.perf_counter()
    per_round = len(args.class_holds) * len(CLASS_CASES)
    if args.from_json:
        # the table from stored raw results of earlier runs (each file: its command, its
        # wall time and its results)
        out, runs = [], []
        for path in args.from_json:
            with open(path) as fh:
                rec = json.load(fh)
            m = re.search(r"--class-size (\d+)", rec["command"])
            size = int(m.group(1)) if m else 100_000
            out += [{"size": size} | r for r in rec["results"]]
            runs.append(f"`{rec['command']}` ({rec['wall_min']:.1f} min wall, load average "
                        f"{rec['load']:.1f} at the end)")
        if len({(r["law"], r["a"], r["hold"], r["rep"], r["size"]) for r in out}) != len(out):
            raise SystemExit("the files repeat a replica (use distinct --rep-start)")
        done = None
        note = "table from the raw results of " + "; ".join(runs)
    else:
        jobs = [(law, a, hold, r, args.class_size, args.seed)
                for r in range(args.rep_start, args.rep_start + args.replicas)
                for hold in args.class_holds for law, a in CLASS_CASES]
        print(f"{len(jobs)} analyses", flush=True)
        out = []
        pool = mp.get_context("spawn").Pool(args.workers)
        try:
            for r in pool.imap(_class_job, jobs):
                out.append(r)
                print(r.get("law"), r.get("a"), r.get("hold"), r.get("rep"),
                      r.get("verdict", r.get("refused")), f"{r.get('seconds', 0):.0f} s",
                      flush=True)
                if time.perf_counter() - t0 > 60 * args.max_minutes:
                    break
        finally:
            pool.terminate()
        # keep whole replica rounds only (every cell the same number of replicas)
        done = len(out) // per_round
        out = out[: done * per_round]
        note = None
    wall = time.perf_counter() - t0
    from superstat.inference.series_result import CHOICE_ALPHA, DECIDE_WEIGHT

    names, rows = _class_rows(out, "verdict")
    _, rows_w = _class_rows(out, "verdict_weight_only")
    reps = sorted({len(r[4]) for r in rows})
    done = reps[0] if reps else 0
    lines = [f"Mean of beta near {BETA0:g}; {'/'.join(map(str, reps))} replicas per case "
             "(column `replicas`). Verdict: the class of largest LOO weight when that weight "
             f"is >= {DECIDE_WEIGHT} and its lead over each rival passes both conditions of "
             f"`lead_tests` at one-sided {CHOICE_ALPHA} (the lead in units of its standard "
             "error against Student's t, and the lead times the lower bound of the effective "
             "weight against log 9; docs/series.md), else undecided. Column `weight rule "
             "alone`: the verdict the LOO weight >= 0.9 gives alone (the former rule), on the "
             "same analyses.", "",
             "| samples | mean holding time | true class | shape | replicas | chi2 | inv_chi2 | "
             "lognormal | undecided | refused | wrong | weight rule alone: right / undecided "
             "/ wrong | coverage of the true class's parameters (95% HDI) | mean T | mean "
             "windows | mean weight |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    wrong_total, named_total, wrong_w_total = 0, 0, 0
    for (law, shape, size, hold, rs, ok, counts), (*_, counts_w) in zip(rows, rows_w,
                                                                      strict=True):
        cov = ", ".join(f"{k} {sum(r['cover'][k] for r in ok if k in r['cover'])}/"
                        f"{sum(k in r['cover'] for r in ok)}"
                        for k in (("n", "beta0") if law != "lognormal" else ("mu", "s")))
        wrong = sum(counts[k] for k in names[:3] if k != law)
        wrong_w = sum(counts_w[k] for k in names[:3] if k != law)
        wrong_total += wrong
        wrong_w_total += wrong_w
        named_total += sum(counts[k] for k in names[:3])
        lines.append(
            f"| {size} | {hold} | {law} | {shape} | {len(rs)} | "
            + " | ".join(str(counts[k]) for k in names)
            + f" | {len(rs) - len(ok)} | {wrong} | {counts_w[law]} / {counts_w['undecided']} / "
            f"{wrong_w} | {cov} | "
            + (f"{np.mean([r['T'] for r in ok]):.0f} | "
               f"{np.mean([r['n_windows'] for r in ok]):.0f} | "
               f"{np.mean([r['weight'] for r in ok]):.3f} |" if ok else " | | |"))
    lines += [""] + [f"Coverage band: with exact intervals the count of {n_} covering is "
                     f"Binomial({n_}, 0.95), 99% band [{_band(n_)[0]}, {_band(n_)[1]}]."
                     for n_ in reps]
    n_all = len(out)
    if n_all:
        # a one-sided upper 95% bound on the rate of wrong verdicts (Clopper-Pearson)
        from scipy.stats import beta as beta_law

        ub = float(beta_law.ppf(0.95, wrong_total + 1, n_all - wrong_total))
        lines.append(f"Wrong verdicts: {wrong_total} of {n_all} analyses ({named_total} named "
                     f"a class); upper 95% bound on the rate of wrong verdicts {ub:.3f}. "
                     f"The LOO weight alone: {wrong_w_total} wrong.")
    if done < 20:
        lines.insert(0, f"**Reduced study: {done} replicas per case (the full study has 20).**")
    load = os.getloadavg()[0]
    if note is None:
        note = f"{wall / 60:.1f} min wall, {args.workers} worker(s), load average " \
               f"{load:.1f} at the end"
    sys.path.insert(0, HERE)
    from _blocks import write_generated

    if not args.no_write:
        write_generated(args.out, "classes", "calibration_timeseries.py", argv, note, lines, "")
        if not args.from_json:
            cmd = "python benchmarks/calibration_timeseries.py " + " ".join(
                sys.argv[1:] if argv is None else argv)
            with open(args.class_json, "w") as fh:
                json.dump({"command": cmd.strip(), "wall_min": wall / 60, "load": load,
                           "results": out}, fh, indent=1)
    print("\n".join(lines))
    return out


def _width_job(job):
    _setup()
    from superstat.inference import analyze_series

    seed, rep, u, T = job
    res = analyze_series(u, T=T, seed=rep, classes="chi2")
    w = res.weight
    return {"seed": seed, "rep": rep, "T": res.window, "mean": res.n["mean"], "sd": res.n["sd"],
            "lo": res.n["hdi95"][0], "hi": res.n["hdi95"][1], "fixed": T is not None,
            "weight": w["weight"], "tau_int": w["tau_int"], "n_mle": w["n_mle"],
            "sd_log_n": w["sd_log_n"], "n_windows": int(res.sums.size)}


def _width_row(label, rs, n_true=3.0):
    """One row of the width table: coverage, the ratio of the spread of the posterior means to
    the RMS posterior sd, and z = (log n_mle - log n) / sandwich sd of log n per replica."""
    from scipy import stats

    R = len(rs)
    m = np.array([r["mean"] for r in rs])
    sd = math.sqrt(np.mean([r["sd"] ** 2 for r in rs]))
    cov = sum(r["lo"] <= n_true <= r["hi"] for r in rs)
    z = np.array([(math.log(r["n_mle"]) - math.log(n_true)) / r["sd_log_n"] for r in rs])
    lo_q, hi_q = stats.chi2.ppf([0.005, 0.995], R - 1)
    far = int(np.sum(np.abs(z) > 2.6))
    w = np.array([r["weight"] for r in rs])
    wfar = f"{np.median(w[np.abs(z) > 2.0]):.3f}" if np.any(np.abs(z) > 2.0) else "-"
    clo, chi = _band(R)
    return (f"| {label} | {R} | {np.mean([r['T'] for r in rs]):.0f} | {cov} [{clo}, {chi}] | "
            f"{m.mean():.3f} | {m.std(ddof=1) / sd:.2f} | {z.std(ddof=1):.2f} | "
            f"[{math.sqrt(lo_q / (R - 1)):.2f}, {math.sqrt(hi_q / (R - 1)):.2f}] | {far} | "
            f"{np.median(w):.3f} | {w.std(ddof=1) / w.mean():.2f} | {wfar} |")


def width_study(args, argv):
    """Langevin series, n = 3, from several seeds: posterior sd against the spread of the
    posterior means, the z of each replica, and the noise of the composite weight."""
    from scipy.stats import spearmanr

    t0 = time.perf_counter()
    seeds = list(args.width_seeds or [args.seed])
    Ts = [None] + [t for t in args.width_T if t > 0]
    source = None
    if args.width_from_json:
        with open(args.width_from_json) as fh:
            rec = json.load(fh)
        out = rec["results"]
        seeds = sorted({r["seed"] for r in out}, key=lambda v: (v != args.seed, v))
        Ts = [None] + sorted({r["T"] for r in out if r["fixed"]})
        source = (f"table from the raw results of `{rec['command']}` ({rec['wall_min']:.1f} "
                  f"min wall, load average {rec['load']:.1f} at the end)")
    else:
        jobs = []
        for sd_ in seeds:
            ser = _series("langevin", 3.0, args.replicas, args.blocks, args.hold, sd_)
            jobs += [(sd_, i, u, T) for T in Ts for i, u in enumerate(ser)]
        with mp.get_context("spawn").Pool(args.workers) as pool:
            out = list(pool.imap_unordered(_width_job, jobs))
    wall = time.perf_counter() - t0
    R = args.replicas
    lines = [f"Langevin series, n = 3, {R} replicas of {args.blocks * args.hold} samples per "
             f"seed (mean holding time {args.hold} samples, gamma = {GAMMA:g}, dt = {DT:g}); "
             "chi-square class, grid route.", "",
             "| seed, T | replicas | mean T | covered [99% band] | mean n | ratio: sd of "
             "posterior means / RMS posterior sd | sd of z | 99% band of either ratio "
             "(exact posteriors) | abs(z) > 2.6 | median weight | relative sd of the weight "
             "| median weight where abs(z) > 2 |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for T in Ts:
        tl = "kurtosis T" if T is None else f"T = {T}"
        for sd_ in seeds:
            rs = [r for r in out if r["seed"] == sd_ and r["fixed"] == (T is not None)
                  and (T is None or r["T"] == T)]
            lines.append(_width_row(f"{sd_}, {tl}", rs))
        if len(seeds) > 1:
            rs = [r for r in out if r["fixed"] == (T is not None) and (T is None or r["T"] == T)]
            lines.append(_width_row(f"all seeds, {tl}", rs))
    for T in Ts:
        rs = [r for r in out if r["fixed"] == (T is not None) and (T is None or r["T"] == T)]
        z = [abs(math.log(r["n_mle"]) - math.log(3.0)) / r["sd_log_n"] for r in rs]
        rho, pval = spearmanr(z, [r["weight"] for r in rs])
        lines += ["", f"{'Kurtosis T' if T is None else f'T = {T}'}, all {len(rs)} replicas: "
                  f"Spearman rank correlation of abs(z) with the composite weight {rho:+.2f} "
                  f"(two-sided p = {pval:.3f}; near 0 if the noise of the weight did not move z)."]
    lines += ["", "z = (log n_mle - log 3) / sd: the maximum-likelihood log n of the replica "
              "against the sandwich sd of log n that sets the interval (docs/theory.md §7.4); "
              "for calibrated intervals its sd over replicas is 1 and abs(z) > 2.6 happens in "
              "1% of replicas."]
    load = os.getloadavg()[0]
    note = source or (f"{wall / 60:.1f} min wall, {args.workers} worker(s), load average "
                      f"{load:.1f} at the end")
    sys.path.insert(0, HERE)
    from _blocks import write_generated

    if not args.no_write:
        write_generated(args.out, "width", "calibration_timeseries.py", argv, note, lines, "")
        if not args.width_from_json:
            cmd = "python benchmarks/calibration_timeseries.py " + " ".join(
                sys.argv[1:] if argv is None else argv)
            with open(os.path.join(HERE, "calibration_timeseries_width.json"), "w") as fh:
                json.dump({"command": cmd.strip(), "wall_min": wall / 60, "load": load,
                           "results": out}, fh, indent=1)
    print("\n".join(lines))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--study", default="n", choices=["n", "classes", "width"],
                    help="n: coverage of n (block timeseries); classes: model choice; "
                         "width: Langevin interval width")
    ap.add_argument("--class-size", type=int, default=100_000)
    ap.add_argument("--class-holds", type=int, nargs="+", default=[2000, 100])
    ap.add_argument("--rep-start", type=int, default=0,
                    help="--study classes: index of the first replica (to add replicas)")
    ap.add_argument("--class-json",
                    default=os.path.join(HERE, "calibration_timeseries_classes.json"),
                    help="--study classes: where the raw results go")
    ap.add_argument("--from-json", nargs="+", default=None,
                    help="--study classes: write the table from these raw results instead")
    ap.add_argument("--max-minutes", type=float, default=1e9,
                    help="--study classes: stop after this many minutes and keep the whole "
                         "rounds of replicas done")
    ap.add_argument("--width-T", type=int, nargs="+", default=[50],
                    help="fixed windows for --study width besides the kurtosis T (0: none)")
    ap.add_argument("--width-seeds", type=int, nargs="+", default=None,
                    help="seeds of the replica sets of --study width (default: --seed)")
    ap.add_argument("--width-from-json", default=None,
                    help="--study width: write the table from these raw results instead")
    ap.add_argument("--n", type=float, nargs="+", default=[1.5, 3.0, 10.0])
    ap.add_argument("--sources", nargs="+", default=["iid", "langevin"],
                    choices=["iid", "langevin"])
    ap.add_argument("--replicas", type=int, default=20)
    ap.add_argument("--blocks", type=int, default=200, help="mean holding times per series")
    ap.add_argument("--hold", type=int, default=2000, help="mean holding time of beta, samples")
    ap.add_argument("--num-warmup", type=int, default=300)
    ap.add_argument("--num-samples", type=int, default=600)
    ap.add_argument("--method", default="grid", choices=["grid", "svi", "nuts"],
                    help="fit method for the replicas (grid: quadrature, the default of "
                         "analyze_series; svi: full-rank Gaussian guide)")
    ap.add_argument("--nuts-check", type=int, default=1,
                    help="replicas per case also fitted with NUTS, to compare with --method")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=20240611)
    ap.add_argument("--out", default=os.path.join(HERE, "calibration_timeseries.md"))
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args(argv)
    _setup()
    if args.study == "classes":
        return class_study(args, argv)
    if args.study == "width":
        return width_study(args, argv)
    t_start = time.perf_counter()
    fit_kw = {"num_warmup": args.num_warmup, "num_samples": args.num_samples,
              "method": args.method}
    jobs, truth, lang = [], {}, {}
    for source in args.sources:
        for n in args.n:
            case = f"{source} n={n:g}"
            truth[case] = n
            ser = _series(source, n, args.replicas, args.blocks, args.hold, args.seed)
            if source == "langevin" and n == 3.0:
                lang = {"n": n, "series": ser[: min(8, len(ser))]}
            jobs += [(case, i, u, n, fit_kw, args.method != "nuts" and i < args.nuts_check)
                     for i, u in enumerate(ser)]
    print(f"{len(jobs)} analyses; series ready after {time.perf_counter() - t_start:.0f} s",
          flush=True)
    if args.workers > 1:
        with mp.get_context("spawn").Pool(args.workers) as pool:
            out = []
            for r in pool.imap_unordered(_analyse, jobs):
                out.append(r)
                print(f"{r['case']:>16} #{r['rep']:<2} n = {r['mean']:.3f} "
                      f"[{r['lo']:.3f}, {r['hi']:.3f}] {'covers' if r['covers'] else 'MISSES'} "
                      f"({r['seconds']:.0f} s)", flush=True)
    else:
        out = [_analyse(j) for j in jobs]
    corr = _correlation_table(lang["series"], lang["n"], (10, 25, 50)) if lang else []
    wall = time.perf_counter() - t_start

    lines = []
    cmd = "python benchmarks/calibration_timeseries.py" + (
        " " + " ".join(argv) if argv else (" " + " ".join(sys.argv[1:]) if sys.argv[1:] else ""))
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    lines.append(f"Command: `{cmd.strip()}` ({wall / 60:.1f} min wall on this machine, "
                 f"{args.workers} worker(s), load average {load:.1f} at the end).")
    lines.append("")
    lines.append(f"Series: {args.blocks} mean holding times of {args.hold} samples each "
                 f"({args.blocks * args.hold} samples), beta0 = {BETA0:g}; Langevin: gamma = "
                 f"{GAMMA:g}, dt = {DT:g}. NUTS {args.num_warmup} warm-up + {args.num_samples} "
                 "draws x 2 chains per NUTS fit; replicas fitted with method = "
                 f"{args.method}. Interval: 95% HDI of n.")
    lines.append("")
    lines.append("| case | replicas | covered | coverage | 99% band (exact intervals) | in band "
                 "| mean n (post.) | bias / sd | mean post. sd | sd of post. means | "
                 "mean T | k/T | weight | failed diagnostics |")
    lines.append("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for case in truth:
        rs = [r for r in out if r["case"] == case]
        N = len(rs)
        cov = sum(r["covers"] for r in rs)
        lo, hi = _band(N)
        means = np.array([r["mean"] for r in rs])
        sds = np.array([r["sd"] for r in rs])
        bias = (means.mean() - truth[case]) / sds.mean()
        lines.append(
            f"| {case} | {N} | {cov} | {cov / N:.2f} | [{lo}, {hi}] | "
            f"{'yes' if lo <= cov <= hi else 'NO'} | {means.mean():.3f} | {bias:+.2f} | "
            f"{sds.mean():.3f} | {means.std(ddof=1):.3f} | "
            f"{np.mean([r['T'] for r in rs]):.0f} | {np.mean([r['k'] / r['T'] for r in rs]):.2f} | "
            f"{np.mean([r['weight'] for r in rs]):.3f} | {sum(not r['ok'] for r in rs)} |"
        )
    lines.append("")
    lines.append("`k/T`: effective chi-square degrees of freedom per sample of a window "
                 "(1 - 1/T for independent samples with the window mean removed). `weight`: "
                 "the composite-likelihood weight; without it the intervals would be "
                 "narrower by about sqrt(weight). `bias / sd`: (mean of posterior means - n) / "
                 "mean posterior sd. A failed diagnostic is r_hat > 1.01, ESS < 400 or a "
                 "divergence on n or beta0.")
    checks = [r for r in out if "nuts_mean" in r]
    if checks:
        lines.append("")
        lines.append(f"The same series refitted with NUTS ({args.nuts_check} replica(s) per case): "
                     f"posterior of n by {args.method} against NUTS.")
        lines.append("")
        lines.append("| case | replica | mean (NUTS) | mean | (mean - NUTS) / sd | sd (NUTS) | sd "
                     "| sd / sd (NUTS) | NUTS diagnostics |")
        lines.append("|---|---|---|---|---|---|---|---|---|")
        for r in sorted(checks, key=lambda r: (r["case"], r["rep"])):
            lines.append(f"| {r['case']} | {r['rep']} | {r['nuts_mean']:.3f} | {r['mean']:.3f} | "
                         f"{(r['mean'] - r['nuts_mean']) / r['nuts_sd']:+.2f} | "
                         f"{r['nuts_sd']:.3f} | {r['sd']:.3f} | {r['sd'] / r['nuts_sd']:.3f} | "
                         f"{'ok' if r['nuts_ok'] else 'FAILED'} |")
    if corr:
        lines.append("")
        lines.append(f"Correlated samples (Langevin, n = {lang['n']:g}, "
                     f"{len(lang['series'])} series, maximum-likelihood n, mean +- standard "
                     "error), fixed short windows:")
        lines.append("")
        lines.append("| T | none (k = T - 1) | thin (every m-th sample) | acf (effective k, c) |")
        lines.append("|---|---|---|---|")
        for T, e in corr:
            lines.append(f"| {T} | " + " | ".join(
                f"{e[k][0]:.3f} +- {e[k][1]:.3f}" for k in ("none", "thin", "acf")) + " |")
    table = "\n".join(lines)
    print(table)
    if not args.no_write:
        _write(args.out, table)
    return out


def _write(path, table):
    head = ("# Calibration of time-series superstatistics\n\n"
            "Written by `benchmarks/calibration_timeseries.py`; theory in docs/theory.md "
            "§7.2-§7.4.\n\n")
    text = open(path).read() if os.path.exists(path) else head + f"{BEGIN}\n{END}\n"
    if BEGIN not in text:
        text += f"\n{BEGIN}\n{END}\n"
    pre, rest = text.split(BEGIN, 1)
    _, post = rest.split(END, 1)
    with open(path, "w") as fh:
        fh.write(pre + BEGIN + "\n" + table + "\n" + END + post)


if __name__ == "__main__":
    main()
