"""Coverage of the time-series superstatistics interval for n (docs/theory.md §7.2-§7.4).

For each n and each source of series, ``--replicas`` series with fresh seeds
are analysed by :func:`superstat.inference.analyze_series` (the whole
pipeline: kurtosis time scale, window sums, correlation handling, composite
weight, grid posterior of the chi-square window-sum model) and the fraction of 95%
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

Writes the block ``timeseries`` of ``benchmarks/calibration_timeseries.md`` and the
raw results to ``benchmarks/calibration_timeseries_n.json`` (``--n-from-json`` writes the
block from them again).

The replicas are fitted with ``method="grid"`` by default (the default of
``analyze_series``: quadrature on a grid, the posterior integrated over the noise of
the composite weight), and ``--nuts-check`` replicas per case are refitted with NUTS
(at the estimated weight) so that the two can be compared in the same table.

Run: ``python benchmarks/calibration_timeseries.py`` (about 10-20 minutes on 2 cores).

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
(``--width-T``); with the posterior integrated over the noise of the weight, also the
spread of ``z_post`` (the posterior's own standardisation).

Holding times comparable to the window (``--study straddle``, block ``straddle``):
series as in ``--study classes`` at the last of ``--class-holds``, for the cases whose
coverage falls there, analysed with the kurtosis window and with the shorter window the
note of ``analyze_series`` advises; coverage of the true class's parameters for both
(raw results ``calibration_timeseries_straddle.json``, ``--from-json`` rebuilds).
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
    cover = _cover(res, law, truth) if law in res.params else {}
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


STRADDLE_BINS = (0.0, 0.15, 0.25, 0.35, 0.5, 1.0)


def _straddle_rows(out):
    """Coverage of the true class's parameters against the fraction of windows that hold a
    change of beta, ``1 - exp(-T/H)`` (``H`` the mean holding time), pooled over classes."""
    ok = [r for r in out if "refused" not in r and r.get("cover")]
    if not ok:
        return []
    lines = ["", "Coverage of the true class's parameters (95% HDI) against the fraction of "
             "windows that hold a change of beta, `1 - exp(-T/H)` (T the window, H the mean "
             "holding time), all classes pooled: `shape` is n (chi2, inv_chi2) or s "
             "(lognormal), `location` beta0 or mu. `estimated fraction`: the mean of "
             "`2 w / (1 + w)` (w the composite weight; `2 / (tau + 1)` with `tau = 1/w` "
             "windows per independent beta, the estimate a user sees, "
             "superstat.inference.timeseries.straddle_note).", "",
             "| mean holding time | fraction of windows holding a change | analyses | "
             "estimated fraction | shape covered | location covered |",
             "|---|---|---|---|---|---|"]
    for hold in sorted({r["hold"] for r in ok}, reverse=True):
        for lo, hi in zip(STRADDLE_BINS[:-1], STRADDLE_BINS[1:], strict=True):
            rs = [r for r in ok if r["hold"] == hold
                  and lo <= 1.0 - math.exp(-r["T"] / r["hold"]) < hi]
            if not rs:
                continue
            shape = [r["cover"]["n" if r["law"] != "lognormal" else "s"] for r in rs]
            loc = [r["cover"]["beta0" if r["law"] != "lognormal" else "mu"] for r in rs]
            est = np.mean([2 * r["weight"] / (1 + r["weight"]) for r in rs])
            lines.append(f"| {hold} | [{lo:.2f}, {hi:.2f}) | {len(rs)} | {est:.2f} | "
                         f"{sum(shape)}/{len(rs)} ({sum(shape) / len(rs):.2f}) | "
                         f"{sum(loc)}/{len(rs)} ({sum(loc) / len(rs):.2f}) |")
    return lines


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
    lines += _straddle_rows(out)
    if done < 20:
        lines.insert(0, f"**Reduced study: {done} replicas per case (the full study has 20).**")
    load = os.getloadavg()[0]
    if note is None:
        note = f"{wall / 60:.1f} min wall, {args.workers} worker(s), load average " \
               f"{load:.1f} at the end"
    _publish(args, argv, "classes", lines, note, raw_path=args.class_json,
             rebuilt=bool(args.from_json),
             payload=lambda: {"wall_min": wall / 60, "load": load, "results": out})
    print("\n".join(lines))
    return out


STRADDLE_CASES = [("chi2", 10.0), ("inv_chi2", 10.0), ("lognormal", 0.5)]


def _cover(res, law, truth):
    """Does each 95% HDI of the true class cover its parameter (beta in units of 1/rms^2)?"""
    r2 = res.rms ** 2
    scaled = dict(truth)
    if "beta0" in scaled:
        scaled["beta0"] = truth["beta0"] * r2
    else:
        scaled["mu"] = truth["mu"] + math.log(r2)
    return {k: bool(res.params[law][k]["hdi95"][0] <= v <= res.params[law][k]["hdi95"][1])
            for k, v in scaled.items()}


def _straddle_job(job):
    _setup()
    from superstat.inference import analyze_series
    from superstat.inference.timeseries import straddle_fraction

    law, a, hold, rep, size, seed = job
    rng = np.random.default_rng([seed, rep, int(a * 100), hold, len(law)])
    u, truth = beta_series(rng, law, a, BETA0, size, hold)
    cls = ("chi2",) if law == "chi2" else ("chi2", law)
    t0 = time.perf_counter()
    res = analyze_series(u, seed=rep, classes=cls)
    frac, h_est = straddle_fraction(res.window, res.weight["tau_int"])
    t2 = max(4, int(math.floor(0.1 * h_est)))
    short = analyze_series(u, T=t2, seed=rep, classes=cls)
    return {"law": law, "a": a, "hold": hold, "rep": rep, "size": size, "T": res.window,
            "tau": res.weight["tau_int"], "frac_est": frac, "hold_est": h_est,
            "noted": any("beta changes inside" in n for n in res.notes),
            "cover": _cover(res, law, truth), "T_short": short.window,
            "cover_short": _cover(short, law, truth),
            "noted_short": any("beta changes inside" in n for n in short.notes),
            "seconds": time.perf_counter() - t0}


def straddle_study(args, argv):
    """Holding times comparable to the window: coverage with the kurtosis window and with
    the shorter window the note of analyze_series advises (a tenth of the holding time
    estimated from the windows per independent beta)."""
    t0 = time.perf_counter()
    hold = args.class_holds[-1]
    source = None
    if args.from_json:
        with open(args.from_json[0]) as fh:
            rec = json.load(fh)
        out = rec["results"]
        source = (f"table from the raw results of `{rec['command']}` ({rec['wall_min']:.1f} "
                  f"min wall, load average {rec['load']:.1f} at the end)")
        hold = out[0]["hold"]
    else:
        jobs = [(law, a, hold, r, args.class_size, args.seed)
                for r in range(args.rep_start, args.rep_start + args.replicas)
                for law, a in STRADDLE_CASES]
        out = []
        pool = mp.get_context("spawn").Pool(args.workers)
        try:
            for r in pool.imap(_straddle_job, jobs):
                out.append(r)
                print(r["law"], r["a"], r["rep"], r["T"], r["T_short"], r["cover"],
                      r["cover_short"], f"{r['seconds']:.0f} s", flush=True)
                if time.perf_counter() - t0 > 60 * args.max_minutes:
                    break
        finally:
            pool.terminate()
        # whole rounds only (every case the same number of replicas)
        out = out[: len(out) // len(STRADDLE_CASES) * len(STRADDLE_CASES)]
    wall = time.perf_counter() - t0
    size = out[0]["size"]
    lines = [f"Series of {size} samples, beta renewed after geometric holding times of mean "
             f"{hold} samples (as in the block `classes`); each analysed twice with its own "
             "class and the chi-square class: with the kurtosis window, and with the window "
             "that the note of `analyze_series` advises, a tenth of the holding time "
             "estimated from the windows per independent beta "
             "(`superstat.inference.timeseries.straddle_fraction`). Coverage: 95% HDI of the "
             "true class's parameters.", "",
             "| true class | shape | replicas | kurtosis T (mean) | fraction holding a change "
             "(true / estimated) | noted | shape covered | location covered | advised T "
             "(mean) | fraction holding a change (true) | shape covered | location covered |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for law, a in STRADDLE_CASES:
        rs = [r for r in out if r["law"] == law and r["a"] == a]
        if not rs:
            continue
        sk, lk = ("n", "beta0") if law != "lognormal" else ("s", "mu")
        R = len(rs)
        f_true = np.mean([1 - math.exp(-r["T"] / hold) for r in rs])
        f_short = np.mean([1 - math.exp(-r["T_short"] / hold) for r in rs])
        lines.append(
            f"| {law} | {'n' if law != 'lognormal' else 's'} = {a:g} | {R} | "
            f"{np.mean([r['T'] for r in rs]):.0f} | {f_true:.2f} / "
            f"{np.mean([r['frac_est'] for r in rs]):.2f} | {sum(r['noted'] for r in rs)} | "
            f"{sum(r['cover'][sk] for r in rs)} | {sum(r['cover'][lk] for r in rs)} | "
            f"{np.mean([r['T_short'] for r in rs]):.0f} | {f_short:.2f} | "
            f"{sum(r['cover_short'][sk] for r in rs)} | "
            f"{sum(r['cover_short'][lk] for r in rs)} |")
    R = min(len([r for r in out if r["law"] == law]) for law, _ in STRADDLE_CASES)
    lines += ["", f"With exact intervals the count of {R} covering is Binomial({R}, 0.95), "
              f"99% band [{_band(R)[0]}, {_band(R)[1]}]. `noted`: analyses whose notes say "
              "that beta changes inside many windows."]
    _publish_results(args, argv, "straddle", lines, source, wall, out,
                     raw_path=os.path.join(HERE, "calibration_timeseries_straddle.json"),
                     rebuilt=bool(args.from_json))
    return out


def _width_job(job):
    _setup()
    from superstat.inference import analyze_series

    seed, rep, u, T = job
    res = analyze_series(u, T=T, seed=rep, classes="chi2")
    w = res.weight
    log_n = np.log(res.fits["chi2"].draws["n"]).ravel()
    return {"seed": seed, "rep": rep, "T": res.window, "mean": res.n["mean"], "sd": res.n["sd"],
            "lo": res.n["hdi95"][0], "hi": res.n["hdi95"][1], "fixed": T is not None,
            "weight": w["weight"], "tau_int": w["tau_int"], "n_mle": w["n_mle"],
            "sd_log_n": w["sd_log_n"], "nu": w["nu"], "post_mean_log_n": float(log_n.mean()),
            "post_sd_log_n": float(log_n.std(ddof=1)), "n_windows": int(res.sums.size)}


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
    post = all("post_sd_log_n" in r for r in rs)
    if post:  # the posterior's own standardisation (the weight's noise integrated out)
        zp = np.array([(r["post_mean_log_n"] - math.log(n_true)) / r["post_sd_log_n"]
                       for r in rs])
        far = int(np.sum(np.abs(zp) > 2.6))
    else:
        far = int(np.sum(np.abs(z) > 2.6))
    w = np.array([r["weight"] for r in rs])
    wfar = f"{np.median(w[np.abs(z) > 2.0]):.3f}" if np.any(np.abs(z) > 2.0) else "-"
    clo, chi = _band(R)
    return (f"| {label} | {R} | {np.mean([r['T'] for r in rs]):.0f} | {cov} [{clo}, {chi}] | "
            f"{m.mean():.3f} | {m.std(ddof=1) / sd:.2f} | {z.std(ddof=1):.2f} | "
            + (f"{zp.std(ddof=1):.2f} | {zp.mean():+.2f} +- {zp.std(ddof=1) / math.sqrt(R):.2f} "
               "| " if post else "")
            + f"[{math.sqrt(lo_q / (R - 1)):.2f}, {math.sqrt(hi_q / (R - 1)):.2f}] | {far} | "
            f"{np.median(w):.3f} | {w.std(ddof=1) / w.mean():.2f} | {wfar} |"
            + (f" {np.median([r['nu'] for r in rs]):.1f} |" if post else ""))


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
    post = all("post_sd_log_n" in r for r in out)
    lines = [f"Langevin series, n = 3, {R} replicas of {args.blocks * args.hold} samples per "
             f"seed (mean holding time {args.hold} samples, gamma = {GAMMA:g}, dt = {DT:g}); "
             "chi-square class, grid route.", "",
             "| seed, T | replicas | mean T | covered [99% band] | mean n | ratio: sd of "
             "posterior means / RMS posterior sd | sd of z"
             + (" (sandwich sd) | sd of z_post | mean of z_post" if post else "")
             + " | 99% band of either ratio (exact posteriors) | abs("
             + ("z_post" if post else "z") + ") > 2.6 | median weight | relative sd of the "
             "weight | median weight where abs(z) > 2 |" + (" median nu |" if post else ""),
             "|---|---|---|---|---|---|---|---|---|---|---|---|" + ("---|---|---|" if post else "")]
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
    if post:
        lines += ["", "z_post = (posterior mean of log n - log 3) / posterior sd of log n: the "
                  "posterior integrated over the noise of the composite weight (nu degrees of "
                  "freedom, column `median nu`; analyze_series' default weight_noise=True). "
                  "z has the sd of Student's t with nu degrees of freedom, sqrt(nu / (nu - "
                  "2)), when the weight's noise is the excess; z_post has sd 1 when the "
                  "integrated posterior is calibrated, and mean 0 when n is unbiased (windows "
                  "that straddle a change of beta bias n high by a fraction of order T/H, H "
                  "the mean holding time: docs/theory.md §7.3)."]
    _publish_results(args, argv, "width", lines, source, wall, out,
                     raw_path=os.path.join(HERE, "calibration_timeseries_width.json"),
                     rebuilt=bool(args.width_from_json))
    return out



def _publish(args, argv, block, lines, note, *, raw_path, rebuilt, payload):
    """Write ``block`` of ``args.out`` (unless ``--no-write``) and, for a fresh run (not
    ``rebuilt`` from a json), the raw results beside it: the command and ``payload()`` (called
    only then: the wall time, load and results of the run)."""
    sys.path.insert(0, HERE)
    from _blocks import write_generated

    if args.no_write:
        return
    write_generated(args.out, block, "calibration_timeseries.py", argv, note, lines, "")
    if not rebuilt:
        cmd = "python benchmarks/calibration_timeseries.py " + " ".join(
            sys.argv[1:] if argv is None else argv)
        with open(raw_path, "w") as fh:
            json.dump({"command": cmd.strip(), **payload()}, fh, indent=1)



def _publish_results(args, argv, block, lines, source, wall, out, *, raw_path, rebuilt):
    """:func:`_publish` a study's block with the run's note (``source`` when rebuilt from a
    json) and raw ``out``; print the lines."""
    load = os.getloadavg()[0]
    note = source or (f"{wall / 60:.1f} min wall, {args.workers} worker(s), load average "
                      f"{load:.1f} at the end")
    _publish(args, argv, block, lines, note, raw_path=raw_path, rebuilt=rebuilt,
             payload=lambda: {"wall_min": wall / 60, "load": load, "results": out})
    print("\n".join(lines))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--study", default="n", choices=["n", "classes", "width", "straddle"],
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
                    help="--study classes, straddle: stop after this many minutes and keep "
                         "the whole rounds of replicas done")
    ap.add_argument("--width-T", type=int, nargs="+", default=[50],
                    help="fixed windows for --study width besides the kurtosis T (0: none)")
    ap.add_argument("--width-seeds", type=int, nargs="+", default=None,
                    help="seeds of the replica sets of --study width (default: --seed)")
    ap.add_argument("--n-from-json", default=None,
                    help="default study: write the block timeseries from these raw results")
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
    if args.study == "straddle":
        return straddle_study(args, argv)
    return n_study(args, argv)


def n_study(args, argv):
    """Coverage of n over replicas (block ``timeseries``; module docstring)."""
    t_start = time.perf_counter()
    source_note = None
    if args.n_from_json:
        with open(args.n_from_json) as fh:
            rec = json.load(fh)
        out, truth, corr, st = rec["results"], rec["truth"], rec["correlation"], rec["settings"]
        corr = [(T, e) for T, e in corr]
        source_note = (f"table from the raw results of `{rec['command']}` "
                       f"({rec['wall_min']:.1f} min wall, {st['workers']} worker(s), load "
                       f"average {rec['load']:.1f} at the end)")
        wall, load = None, None
    else:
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
                          f"[{r['lo']:.3f}, {r['hi']:.3f}] "
                          f"{'covers' if r['covers'] else 'MISSES'} ({r['seconds']:.0f} s)",
                          flush=True)
        else:
            out = [_analyse(j) for j in jobs]
        corr = _correlation_table(lang["series"], lang["n"], (10, 25, 50)) if lang else []
        wall = time.perf_counter() - t_start
        load = os.getloadavg()[0]
        st = {k: getattr(args, k) for k in ("blocks", "hold", "num_warmup", "num_samples",
                                            "method", "nuts_check", "workers")}
    lines = _n_lines(out, truth, corr, st)
    print("\n".join(lines))
    note = source_note or (f"{wall / 60:.1f} min wall, {args.workers} worker(s), load average "
                           f"{load:.1f} at the end")
    _publish(args, argv, "timeseries", lines, note,
             raw_path=os.path.join(HERE, "calibration_timeseries_n.json"),
             rebuilt=bool(args.n_from_json),
             payload=lambda: {"wall_min": wall / 60, "load": load, "settings": st, "truth": truth,
                      "correlation": corr, "results": out})
    return out


def _n_z_lines(out, truth):
    """Pooled spread of the standardised posterior means per source (bias removed)."""
    from scipy.stats import chi2 as chi2_law

    lines = ["", "Standardised posterior means `z = (posterior mean - n) / posterior sd`, "
             "pooled over the values of n of each source, each case centred on its own mean "
             "(so the bias of n is left out): sd of z with the 99% band of exact "
             "posteriors.", "",
             "| source | replicas | sd of z | 99% band |", "|---|---|---|---|"]
    for src in sorted({c.split()[0] for c in truth}):
        zs, dof = [], 0
        for case, n in truth.items():
            if case.split()[0] != src:
                continue
            z = np.array([(r["mean"] - n) / r["sd"] for r in out if r["case"] == case])
            zs.append(z - z.mean())
            dof += z.size - 1
        z = np.concatenate(zs)
        lo, hi = np.sqrt(chi2_law.ppf([0.005, 0.995], dof) / dof)
        lines.append(f"| {src} | {z.size} | {math.sqrt(float(np.sum(z * z)) / dof):.2f} | "
                     f"[{lo:.2f}, {hi:.2f}] |")
    return lines


def _n_lines(out, truth, corr, st):
    """The lines of block ``timeseries`` from the raw results."""
    lines = []
    lines.append(f"Series: {st['blocks']} mean holding times of {st['hold']} samples each "
                 f"({st['blocks'] * st['hold']} samples), beta0 = {BETA0:g}; Langevin: gamma = "
                 f"{GAMMA:g}, dt = {DT:g}. Replicas fitted with method = {st['method']} "
                 "(analyze_series' default: the posterior integrated over the noise of the "
                 "composite weight)"
                 + (f"; NUTS {st['num_warmup']} warm-up + {st['num_samples']} draws x 2 chains "
                    "per NUTS check" if st["nuts_check"] else "; no NUTS check "
                    "(`--nuts-check 0`)") + ". Interval: 95% HDI of n.")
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
    lines += _n_z_lines(out, truth)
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
        lines.append(f"The same series refitted with NUTS ({st['nuts_check']} replica(s) per "
                     f"case): posterior of n by {st['method']} against NUTS.")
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
        lines.append("Correlated samples (Langevin, n = 3, 8 series, maximum-likelihood n, "
                     "mean +- standard error), fixed short windows:")
        lines.append("")
        lines.append("| T | none (k = T - 1) | thin (every m-th sample) | acf (effective k, c) |")
        lines.append("|---|---|---|---|")
        for T, e in corr:
            lines.append(f"| {T} | " + " | ".join(
                f"{e[k][0]:.3f} +- {e[k][1]:.3f}" for k in ("none", "thin", "acf")) + " |")
    return lines


if __name__ == "__main__":
    main()
