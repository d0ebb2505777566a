"""The seed's Appendix B scene simulated: a binary mixture at p = 1/2, r = 0.95, light species 1.

Bettolo Marconi and Puglisi fitted ``(1 + c^2)^-eps`` to each species of this
mixture at a large mass ratio and found ``eps = 2`` for the heavy species and
``eps ~ 3`` for the light one (seed Eq. (4), docs/theory.md §3.4); the seed reads
the difference as ``B^(2) ~ 0`` (its Appendix B, docs/theory.md §4.6), while the
mean-field theory gives both species one tail exponent ``s``
(``P_a(c) ~ |c|^-(s+1)``, docs/theory.md §3.3), approached slowly. For
``m2/m1`` = 10, 100, 1000 (``m1 = 1``; every pair ``r = 0.95``; ``p = 1/2``) the
script simulates 8 independent gases (exact continuous-time scheme, compiled
loop), snapshots them at ``t = 250 * 2^j`` (t counts collisions per particle)
and, per species, fits by per-ensemble maximum likelihood (stage 1 of
``superstat.inference.ensemble_fit``, the main job's estimators):

* ``n`` from the velocities (Student-t marginal, seed Eq. (12));
* ``n`` from ``beta = 1/S`` (chi-square, Eq. (10));
* ``sigma`` of the truncated Lorentzian ``(1 + c^2/b)^-sigma`` above the
  fraction q = 0.1 and q = 0.01 of the species' speeds (``eps = sigma``;
  ``2 sigma - 1`` is the effective ``s``, Eq. (18));
* ``T1/T2`` (``T_a = m_a <v_a^2>``, units of T0), against the exact mean-field
  ratio at t, ``expm(A t)`` of the linear equations of docs/theory.md §3.2.

Each n is summarised by the harmonic mean over ensembles, ``1/mean(1/n)`` with
its delta-method standard error from the spread over ensembles (near a
Gaussian an ensemble's ``n`` or ``sigma`` may run off to any size, while
``1/n`` stays resolved); sigma also by one fit to the tail speeds of all
ensembles together (``pooled``: at q = 0.01 a species of 5000 speeds has only
50 above the threshold, too few for an unbiased fit per ensemble), with its
jackknife standard error over ensembles. Beside each: the mean-field
pseudo-true value at that t (``superstat.planning.species_plan.pseudo_true_species``,
docs/theory.md §10.2, whose continuous-time path, ``superstat.planning.cf_ode``,
costs about ``log t``; ``--theory-t-max`` limits it). The finite-N shift is
measured with a second, independent set of gases of N/4 particles,
``est(N/4) - est(N)``; under a ``N^(-2/3)`` law (benchmarks/finite_n.md) the
bias at N is 0.66 of it. The late-time state is the first grid time from which
every estimate of both species stays within 3 standard errors of its last
value; the plateau averages each ensemble over those times before the
spread across ensembles is taken. The times at which sigma passes Marconi &
Puglisi's values are interpolated on the grid. Costs: the simulation's seconds
for the whole run of each size (one run, snapshots at every t; the share of a
row at t is ``t / t_max`` of it, collisions being proportional to t), the
fits' seconds per row and the mean-field seconds per row (measured).

Writes the block ``appendix_b`` of ``benchmarks/appendix_b.md``, the raw
per-ensemble results to ``benchmarks/appendix_b.json`` (``--from-json``
rewrites the table and the figure from them without simulating) and the
figure ``benchmarks/appendix_b.png`` (effective exponents against t).
``--part simulation`` and ``--part mean-field`` run one half each (both may run
at once); each keeps the other's results in the json.

Run::

    python benchmarks/appendix_b.py            # the full run
    python benchmarks/appendix_b.py --quick    # a smoke run (m2/m1 = 100, 10; t = 250)
    python benchmarks/appendix_b.py --from-json

Measured on the 2-core development machine under a load average of about 20
(other jobs): the simulations 1393 s, the mean-field values 259 s (the
table's head).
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

from _blocks import command_and_machine, replace_block  # noqa: E402

NAME = "appendix_b"
R = 0.95
P = 0.5
MASS_RATIOS = (1000.0, 100.0, 10.0)  # run order: the seed's scene first
QS = (0.1, 0.01)
KEYS = ("n_velocities", "n_beta", "sigma_q0.1", "sigma_q0.01")
LABELS = {"n_velocities": "n (velocities)", "n_beta": "n (beta)",
          "sigma_q0.1": "sigma (q = 0.1)", "sigma_q0.01": "sigma (q = 0.01)"}
SPECIES = ("1", "2")  # 1 light (m1 = 1), 2 heavy
EPS_REPORTED = {"1": 3.0, "2": 2.0}  # Marconi & Puglisi's fitted eps, seed Eq. (4)
FULL = {"t_max": {"10": 8000.0, "100": 64000.0, "1000": 128000.0}}
HEAD = (
    "# Appendix B of the seed, simulated: the mixture p = 1/2, r = 0.95\n\n"
    "Per species, the maximum-likelihood estimates (summarised over ensembles, with the "
    "standard error from their spread) against the mean-field pseudo-true value at the same "
    "t, the finite-N shift and the cost of every row. Written by `benchmarks/appendix_b.py` "
    "(see its docstring); raw results in `appendix_b.json`, figure `appendix_b.png`.\n\n"
)
T_START = 250.0


def scene(m2):
    from superstat.scenes import Mixture

    return Mixture(1.0, float(m2), P, R, R, R)


def theory(m2) -> dict:
    """The late-time theory: tail exponent ``s`` (§3.3) and ``T1/T2`` (§3.2)."""
    from superstat.theory import mixture_tail_exponent, mixture_temperature_ratio

    a = (1.0, float(m2), P, R, R, R)
    s = float(mixture_tail_exponent(*a))
    return {"s": s, "sigma_theory": 0.5 * (s + 1.0),
            "T_ratio": float(mixture_temperature_ratio(*a))}


def impurity_limit(m2) -> dict:
    """The light species as a test particle (p -> 0, docs/theory.md §4.5): ``(P, Q)`` of
    Eq. (B1) for ``M/m = m1/m2`` and the perpetuity's ``c^-4`` tail amplitude (units of the
    fluid's), the project's reading of ``B^(2)`` where ``Q < 0``."""
    import superstat
    from superstat.theory import impurity_PQ, impurity_tail_amplitude

    superstat.enable_x64()
    Pf, Q = impurity_PQ(R, R, 1.0 / float(m2))
    return {"P": float(Pf), "Q": float(Q), "amplitude": float(impurity_tail_amplitude(Pf, Q))}


def mean_field_T_ratio(m2, t) -> float:
    """Exact mean-field ``T1/T2`` at time t from ``T(0) = (1, 1)`` (docs/theory.md §3.2):
    ``expm(A t) T(0)``, computed as ``expm((A + lambda I) t) T(0)`` (``lambda`` the cooling
    rate, so nothing underflows at large t; the ratio is unchanged)."""
    from scipy.linalg import expm

    from superstat.theory import mixture_rates

    a11, a12, a21, a22 = (float(x) for x in mixture_rates(1.0, float(m2), P, R, R, R))
    A = np.array([[-a11, a12], [a21, -a22]])
    lam = -float(np.max(np.linalg.eigvals(A).real))
    T = expm((A + lam * np.eye(2)) * float(t)) @ np.ones(2)
    return float(T[0] / T[1])


def grid(t_max) -> list[float]:
    """``250 * 2^j`` up to ``t_max``."""
    out, t = [], T_START
    while t <= t_max * (1 + 1e-12):
        out.append(t)
        t *= 2.0
    return out


def fit_snapshot(c, beta, species):
    """Per-ensemble estimates of one snapshot: ``{species: {key: list over ensembles}}``,
    and ``{species: {key: ensembles not converged}}``."""
    from superstat.inference.ensemble_fit import per_ensemble_mle
    from superstat.inference.pure_gas import ensemble_tail

    out, bad = {}, {}
    for a in SPECIES:
        sel = species == int(a)
        ca, ba = c[:, sel], beta[:, sel]
        fits = {"n_velocities": per_ensemble_mle("student_t", ca),
                "n_beta": per_ensemble_mle("chi2", ba)}
        pooled = {}
        for q in QS:
            x, xmin = ensemble_tail(ca, q)
            fits[f"sigma_q{q:g}"] = per_ensemble_mle("tail", x, xmin=xmin)
            pooled[f"sigma_q{q:g}"] = pooled_tail(x, xmin)
        est = {k: np.exp(f.y) + (0.5 if k.startswith("sigma") else 0.0) for k, f in fits.items()}
        out[a] = {k: [float(v) for v in est[k]] for k in KEYS}
        out[a]["pooled"] = pooled
        bad[a] = {k: int(np.sum(~np.asarray(fits[k].converged))) for k in KEYS}
    return out, bad


def pooled_tail(x, xmin) -> dict:
    """sigma of one fit to the tail speeds of all ensembles together (``all``) and of the E
    leave-one-ensemble-out sets (``loo``, for the jackknife standard error): at q = 0.01 an
    ensemble of 5000 speeds has 50 above the threshold, too few for an unbiased fit alone."""
    from superstat.inference.ensemble_fit import per_ensemble_mle

    E, K = x.shape
    sets = [x.reshape(-1)] + [np.delete(x, e, axis=0).reshape(-1) for e in range(E)]
    data = np.full((E + 1, E * K), np.nan)
    for i, v in enumerate(sets):
        data[i, :v.size] = v
    f = per_ensemble_mle("tail", data, xmin=xmin)
    sig = np.exp(f.y) + 0.5
    return {"all": float(sig[0]), "loo": [float(v) for v in sig[1:]],
            "converged": bool(np.all(f.converged))}


def run_size(m2, times, n_particles, n_ensembles, seed) -> dict:
    """Simulate one size to every time of ``times`` and fit every snapshot."""
    import jax

    from superstat.collisions import simulate

    t0 = time.perf_counter()
    run = simulate(jax.random.PRNGKey(seed), scene(m2), n_particles=n_particles,
                   n_ensembles=n_ensembles, times=times, method="exact", backend="numba",
                   observe=("velocities", "S", "temperature"))
    sim_s = time.perf_counter() - t0
    vel, S, species = np.asarray(run.velocities), np.asarray(run.S), np.asarray(run.species)
    lt = np.asarray(run.log_temperature)
    rows, fit_s = [], []
    for i in range(len(times)):
        t1 = time.perf_counter()
        row, bad = fit_snapshot(vel[:, i, :], 1.0 / S[:, i, :], species)
        row["not_converged"] = bad
        rows.append(row)
        fit_s.append(time.perf_counter() - t1)
        rows[-1]["T_ratio"] = [float(v) for v in np.exp(lt[:, i, 0] - lt[:, i, 1])]
    return {"n_particles": int(n_particles), "n_ensembles": int(n_ensembles), "seed": int(seed),
            "times_reached": [float(t) for t in run.times], "sim_seconds": sim_s,
            "fit_seconds": fit_s, "rows": rows}


def mean_field(m2, times, t_max) -> dict:
    """Mean-field pseudo-true values at the times up to ``t_max``, seconds per time."""
    from superstat.planning.species_plan import pseudo_true_species

    vals, secs = [], []
    for t in times:
        if t > t_max:
            break
        t0 = time.perf_counter()
        row = {a: {} for a in SPECIES}
        for q in QS:
            v = pseudo_true_species(scene(m2), t, method="exact", q=q)
            for a in SPECIES:
                row[a]["n_velocities"] = v[a]["n_velocities"]
                row[a]["n_beta"] = v[a]["n_beta"]
                row[a][f"sigma_q{q:g}"] = v[a]["sigma_tail"]
        vals.append(row)
        secs.append(time.perf_counter() - t0)
        print(f"  mean field m2/m1={m2:g} t={t:g}: {secs[-1]:.1f} s", flush=True)
    return {"values": vals, "seconds": secs}


# ---------------------------------------------------------------- reading the raw results


def mean_se(x):
    """Mean and standard error over ensembles (T1/T2)."""
    a = np.asarray(x, dtype=float)
    return float(a.mean()), float(a.std(ddof=1) / math.sqrt(a.size))


def summary(x) -> dict:
    """Harmonic summary of per-ensemble exponents: the mean of ``1/x`` over ensembles and its
    standard error (``inv``, ``inv_se``), and ``x_eff = 1/mean(1/x)`` with its delta-method
    standard error. ``1/x`` is what the data resolve near a Gaussian (``x -> inf``, where an
    ensemble's maximum-likelihood ``n`` or ``sigma`` may run off to any size), so it is
    averaged; ``resolved`` when its relative standard error is below 1/3, else ``lower`` is
    the one-sided 97.5% bound ``1/(inv + 2 inv_se)``."""
    a = 1.0 / np.asarray(x, dtype=float)
    a = a[np.isfinite(a)]  # a failed fit (nan) is left out; x = inf counts as 1/x = 0
    if a.size < 2:
        return {"inv": math.nan, "inv_se": math.nan, "x": math.nan, "se": math.nan,
                "resolved": False, "lower": math.nan}
    inv, inv_se = float(a.mean()), float(a.std(ddof=1) / math.sqrt(a.size))
    return {"inv": inv, "inv_se": inv_se, "x": 1.0 / inv, "se": inv_se / inv**2,
            "resolved": inv_se < inv / 3.0, "lower": 1.0 / (inv + 2.0 * inv_se)}


CAP = 1000.0  # lower bounds above this are shown as "> 1000": the fit ran off to a Gaussian


def _lower(v, digits=3):
    return f"> {min(v, CAP):.{digits}g}"


def _est(row, a, k, digits=3):
    d = summary(row[a][k])
    star = "*" if row["not_converged"][a][k] else ""
    if d["resolved"]:
        return f"{d['x']:.{digits}f} ± {d['se']:.{digits}f}{star}"
    return _lower(d["lower"], digits) + star


Z_LATE = 3.0  # about 5% family-wise over the 16 comparisons of one time (normal approximation)


def pooled(rows, a, k):
    """The pooled tail fit over ``rows`` (snapshots) as :func:`summary` gives it: ``1/sigma``
    averaged over the snapshots, its jackknife standard error over ensembles (leave one
    ensemble out of every snapshot's pooled fit), ``x = 1/mean(1/sigma)``; None where the json
    has no pooled fits."""
    got = [r[a].get("pooled", {}).get(k) for r in rows]
    if not got or any(g is None for g in got):
        return None
    inv = float(np.mean([1.0 / g["all"] for g in got]))
    loo = np.mean([1.0 / np.asarray(g["loo"]) for g in got], axis=0)
    E = loo.size
    inv_se = float(math.sqrt((E - 1) / E * np.sum((loo - loo.mean()) ** 2)))
    return {"inv": inv, "inv_se": inv_se, "x": 1.0 / inv, "se": inv_se / inv**2,
            "resolved": bool(inv_se < inv / 3.0), "lower": 1.0 / (inv + 2.0 * inv_se)}


def _pooled_cell(rows, a, k, digits=3):
    """The pooled sigma ± jackknife se, or ``> lower`` where ``1/sigma`` is not resolved."""
    p = pooled(rows, a, k)
    if p is None or not np.isfinite(p["inv"]):
        return "—"
    if p["resolved"]:
        return f"{p['x']:.{digits}f} ± {p['se']:.{digits}f}"
    return _lower(p["lower"], digits)


def _sigma_values(rows, a, k):
    """The sigma shown in the summary and the figure: pooled where stored, else harmonic."""
    out = []
    for r in rows:
        p = pooled([r], a, k)
        out.append(summary(r[a][k])["x"] if p is None else p["x"])
    return out


def late_index(case, z=Z_LATE):
    """First grid index from which every estimate of both species at N stays within ``z``
    combined standard errors (in ``1/x``) of the last time's, or None if only the last does."""
    rows = case["sizes"]["N"]["rows"]
    ok = []
    for row in rows:
        good = True
        for a in SPECIES:
            for k in KEYS:
                d, e = summary(row[a][k]), summary(rows[-1][a][k])
                if not abs(d["inv"] - e["inv"]) <= z * math.hypot(d["inv_se"], e["inv_se"]):
                    good = False
        ok.append(good)
    i = len(ok) - 1
    while i > 0 and ok[i - 1]:
        i -= 1
    return i if i < len(ok) - 1 else None


def plateau(case, a, k, i0) -> dict:
    """Harmonic summary over the times from index ``i0`` on: each ensemble's mean of ``1/x``
    over those snapshots, then mean and standard error across the (independent) ensembles,
    whatever the correlation between snapshots of one gas."""
    rows = case["sizes"]["N"]["rows"][i0:]
    per_ens = np.mean([1.0 / np.asarray(r[a][k], dtype=float) for r in rows], axis=0)
    return summary(1.0 / per_ens)


def crossing(times, values, level):
    """The t (log-linear interpolation) at which ``values`` first falls to ``level``, or None."""
    for i in range(1, len(values)):
        a, b = values[i - 1] - level, values[i] - level
        if np.isfinite(a) and np.isfinite(b) and a > 0 >= b:
            f = a / (a - b)
            return float(math.exp(math.log(times[i - 1]) + f * math.log(times[i] / times[i - 1])))
    return None


def _num(x, digits=3):
    return "—" if x is None or not np.isfinite(x) else f"{x:.{digits}f}"


def _shift(r1, r4, a, k):
    """``est(N/4) - est(N)`` from the two harmonic summaries, where both are resolved."""
    d1, d4 = summary(r1[a][k]), summary(r4[a][k])
    if not (d1["resolved"] and d4["resolved"]):
        return "—"
    return f"{d4['x'] - d1['x']:+.3f} ± {math.hypot(d1['se'], d4['se']):.3f}"


def mean_field_of(data, case):
    """Mean-field values and seconds aligned with ``case["times"]`` (None where not computed)."""
    got = data.get("mean_field", {}).get("cases", {}).get(f"{case['mass_ratio']:g}", {})
    at = {float(t): (v, s) for t, v, s in zip(got.get("times", []), got.get("values", []),
                                               got.get("seconds", []), strict=True)}
    pairs = [at.get(float(t), (None, None)) for t in case["times"]]
    return [p[0] for p in pairs], [p[1] for p in pairs]


def case_lines(case, data) -> list[str]:
    m2, th = case["mass_ratio"], case["theory"]
    times = case["times"]
    N, n4 = case["sizes"]["N"], case["sizes"]["N/4"]
    mf, mf_s = mean_field_of(data, case)
    mf_last = max([t for t, v in zip(times, mf, strict=True) if v is not None], default=0.0)
    li = late_index(case)
    if len(times) == 1:
        status = "one time only, not located"
    elif li is not None:
        status = (f"every estimate of both species is within {Z_LATE:g} standard errors of "
                  f"its t = {times[-1]:g} value from t = {times[li]:g} on")
    else:
        status = (f"the estimates at t = {times[-2]:g} and {times[-1]:g} are not all within "
                  f"{Z_LATE:g} standard errors: the budget (t <= {times[-1]:g}) ends before the "
                  "late-time state")
    imp = impurity_limit(m2)
    out = [f"### m2/m1 = {m2:g}: s = {th['s']:.4g} (sigma = (s + 1)/2 = "
           f"{th['sigma_theory']:.4g}), late-time T1/T2 = {th['T_ratio']:.6f}", "",
           f"Impurity limit of the light species (p -> 0, docs/theory.md §4.5): P = "
           f"{imp['P']:.4f}, Q = {imp['Q']:.4f} (Eq. (B1), outside Eq. (B3)'s domain Q >= 0), "
           f"c^-4 tail amplitude of the perpetuity {imp['amplitude']:.4g} (units of the "
           f"fluid's).", "",
           f"Simulated to t = {times[-1]:g} ({N['n_ensembles']} x {N['n_particles']} particles, "
           f"{N['sim_seconds']:.0f} s; finite-N set {n4['n_ensembles']} x {n4['n_particles']}, "
           f"{n4['sim_seconds']:.0f} s); mean field to t = {mf_last:g}. "
           f"Late-time state: {status}.", "",
           "| t | species | " + " | ".join(
               f"{LABELS[k]} | " + ("pooled | " if k.startswith("sigma") else "") + "mean field"
               for k in KEYS) + " |",
           "|---" * (2 + 2 * len(KEYS) + len(QS)) + "|"]
    for i, t in enumerate(times):
        for a in SPECIES:
            cells = []
            for k in KEYS:
                cells.append(_est(N["rows"][i], a, k))
                if k.startswith("sigma"):
                    cells.append(_pooled_cell([N["rows"][i]], a, k))
                cells.append(_num(mf[i][a][k]) if mf[i] is not None else "—")
            out.append(f"| {t:g} | {a} | " + " | ".join(cells) + " |")
    out += ["", f"Finite-N shift est(N = {n4['n_particles']}) - est(N = {N['n_particles']}) "
            "(± combined standard error), T1/T2 (mean ± standard error over ensembles) and the "
            "cost of the row:", "",
            "| t | species | " + " | ".join(f"shift {LABELS[k]}" for k in KEYS)
            + " | T1/T2 | mean field | sim. s (share) | fit s | mean-field s |",
            "|---" * (2 + len(KEYS) + 5) + "|"]
    for i, t in enumerate(times):
        for a in SPECIES:
            cells = [_shift(N["rows"][i], n4["rows"][i], a, k) for k in KEYS]
            if a == "1":
                rm, rs = mean_se(N["rows"][i]["T_ratio"])
                share = (N["sim_seconds"] + n4["sim_seconds"]) * t / times[-1]
                cells += [f"{rm:.5f} ± {rs:.5f}", f"{mean_field_T_ratio(m2, t):.5f}",
                          f"{share:.1f}",
                          f"{N['fit_seconds'][i] + n4['fit_seconds'][i]:.1f}",
                          f"{mf_s[i]:.1f}" if mf_s[i] is not None else "—"]
            else:
                cells += [""] * 5
            out.append(f"| {t:g} | {a} | " + " | ".join(cells) + " |")
    return out + [""]


def _cases(data):
    """The simulated cases in increasing mass ratio."""
    return sorted(data["simulation"]["cases"], key=lambda c: c["mass_ratio"])


def summary_lines(data) -> list[str]:
    """The times at which sigma passes Marconi & Puglisi's eps, the last values, the late-time
    plateau, each beside the mean field."""
    sk = ("sigma_q0.1", "sigma_q0.01")
    out = ["### Summary: where sigma passes eps = 2 (heavy, species 2) and 3 (light, species 1)",
           "", "t at which sigma first falls to Marconi & Puglisi's value (log-linear "
           "interpolation between grid points; — where it does not on the grid), in the "
           "simulation (pooled fit) and under the mean field, and both at the last t:", "",
           "| m2/m1 | s | (s + 1)/2 | species | eps (M&P) | "
           + " | ".join(f"t: sim. {LABELS[k]} = eps" for k in sk) + " | "
           + " | ".join(f"t: mean-field {LABELS[k]} = eps" for k in sk) + " | last t | "
           + " | ".join(f"sim. {LABELS[k]} | mean field" for k in sk) + " |",
           "|---" * 14 + "|"]
    late = ["", "Late-time plateau: each ensemble's harmonic mean over the times from the "
            "stated t to the last (the late-time state of the case's table, or the last time "
            "where it is not located), then mean ± standard error across the ensembles; "
            "pooled: the pooled fits averaged over those times, jackknife standard error; "
            "mean field: at the last t:", "",
            "| m2/m1 | species | from t | " + " | ".join(LABELS[k] for k in KEYS)
            + " | " + " | ".join(f"pooled {LABELS[k]}" for k in sk) + " | "
            + " | ".join(f"mean field {LABELS[k]}" for k in KEYS) + " |",
            "|---" * (3 + 2 * len(KEYS) + len(sk)) + "|"]
    for case in _cases(data):
        times, rows = case["times"], case["sizes"]["N"]["rows"]
        mf, _ = mean_field_of(data, case)
        have = [i for i, v in enumerate(mf) if v is not None]
        for a in SPECIES:
            cr = [_num(crossing(times, _sigma_values(rows, a, k), EPS_REPORTED[a]), 0)
                  for k in sk]
            cr += [_num(crossing([times[i] for i in have], [mf[i][a][k] for i in have],
                                 EPS_REPORTED[a]), 0) for k in sk]
            last = []
            for k in sk:
                last.append(_pooled_cell(rows[-1:], a, k) if pooled(rows[-1:], a, k)
                            else _est(rows[-1], a, k))
                last.append(_num(mf[-1][a][k]) if mf[-1] is not None else "—")
            out.append(f"| {case['mass_ratio']:g} | {case['theory']['s']:.4g} | "
                       f"{case['theory']['sigma_theory']:.4g} | {a} | {EPS_REPORTED[a]:g} | "
                       + " | ".join(cr) + f" | {times[-1]:g} | " + " | ".join(last) + " |")
            li = late_index(case)
            i0 = len(times) - 1 if li is None else li
            cells = []
            for k in KEYS:
                d = plateau(case, a, k, i0)
                cells.append(f"{d['x']:.3f} ± {d['se']:.3f}" if d["resolved"]
                             else _lower(d["lower"]))
            cells += [_pooled_cell(rows[i0:], a, k) for k in sk]
            cells += [_num(mf[-1][a][k]) if mf[-1] is not None else "—" for k in KEYS]
            late.append(f"| {case['mass_ratio']:g} | {a} | {times[i0]:g} | " + " | ".join(cells)
                        + " |")
    return out + late + [""]


LEGEND = (
    "Reading the tables: species 1 is the light one (m1 = 1), species 2 the heavy one. An "
    "estimate is the harmonic mean over ensembles of the per-ensemble maximum-likelihood "
    "value, `1/mean(1/x)` ± its delta-method standard error (1/x is what the data resolve "
    "near a Gaussian); `> x` is the one-sided 97.5% bound where 1/x is not resolved (relative "
    "error above 1/3; `> 1000`: the fit ran off towards the Gaussian limit); `*` marks a "
    "cell where some ensemble's fit did not converge. `mean field`: the pseudo-true value "
    "of the same fit under the mean-field law at that t (docs/theory.md §10.2), computed up "
    "to the stated t. `pooled`: one fit to the tail speeds of all ensembles together ± its "
    "jackknife (leave one ensemble out) standard error; the summary and the figure use it "
    "for sigma. The simulation's cost is that of one run per size with snapshots at every "
    "t; `sim. s (share)` is t/t_max of the two runs' seconds (collisions are proportional "
    "to t).")


def block(data) -> tuple[str, str, str]:
    """``(begin, end, body)`` of the generated block, from the raw results alone."""
    begin, end = f"<!-- BEGIN {NAME} -->", f"<!-- END {NAME} -->"
    sim = data["simulation"]
    s = sim["settings"]
    note = (f"exact scheme, compiled loop, {s['n_ensembles']} ensembles x {s['n_particles']} "
            f"particles (finite-N set {s['n_ensembles_small']} x {s['n_particles_small']}), "
            f"seed {s['seed']}; {sim['run_seconds']:.0f} s, load average "
            f"{sim['load_average']}" + ("" if sim.get("complete", True) else "; INCOMPLETE"))
    mf = data.get("mean_field")
    runs = [] if not mf else (mf.get("runs") or [mf])
    for run in runs:
        which = ("" if "mass_ratios" not in run else
                 " (m2/m1 = " + ", ".join(f"{m:g}" for m in run["mass_ratios"]) + ")")
        if run["command"] != sim["command"]:
            note += (f".  \nMean field{which}: `{run['command']}`; {mf['path']}, "
                     f"{run['run_seconds']:.0f} s, load average {run['load_average']}")
        else:
            note += f"; mean field {mf['path']}, {run['run_seconds']:.0f} s"
    lines = [LEGEND, ""] + summary_lines(data)
    for case in _cases(data):
        lines += case_lines(case, data)
    body = (f"{begin}\nCommand: `{sim['command']}`; {note}.  \nMachine: {sim['machine']}\n\n"
            + "\n".join(lines).rstrip("\n") + f"\n{end}")
    return begin, end, body


def write_table(data, path) -> None:
    begin, end, body = block(data)
    replace_block(path, begin, end, body, HEAD)


Y_TOP = 400.0  # top of the figure's exponent axis


def plot(data, path) -> None:
    """Effective exponents against t per mass ratio: n (velocities) and 2 sigma - 1."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    cases = _cases(data)
    fig, axes = plt.subplots(1, len(cases), figsize=(5.2 * len(cases), 4.6), squeeze=False)
    colours = {"1": "tab:orange", "2": "tab:blue"}
    name = {"1": "light (1)", "2": "heavy (2)"}
    style = {"n_velocities": ("o", "-"), "sigma_q0.1": ("s", "--"), "sigma_q0.01": ("^", ":")}
    for ax, case in zip(axes[0], cases, strict=True):
        times = np.asarray(case["times"])
        rows = case["sizes"]["N"]["rows"]
        mf = [v for v in mean_field_of(data, case)[0] if v is not None]
        for a in SPECIES:
            for k, (mk, ls) in style.items():
                sig = k.startswith("sigma")
                tr = (lambda v: 2.0 * v - 1.0) if sig else (lambda v: v)
                d = [summary(r[a][k]) for r in rows]
                res = np.array([x["resolved"] for x in d])
                inv = np.array([x["inv"] for x in d])
                ise = np.array([x["inv_se"] for x in d])
                pj = [pooled([r], a, k) if sig else None for r in rows]
                if sig and all(v is not None for v in pj):  # pooled fit and jackknife error
                    inv = np.array([v["inv"] for v in pj])
                    ise = np.array([v["inv_se"] for v in pj])
                    res = np.array([v["resolved"] for v in pj])
                    d = pj
                mid = tr(1.0 / inv)
                lo = tr(1.0 / (inv + ise))
                hi = tr(1.0 / np.maximum(inv - ise, 1e-12))
                lab = f"{name[a]}: " + ("n (velocities)" if not sig
                                        else f"2 sigma - 1 (q = {k[7:]})")
                ax.errorbar(times[res], mid[res], yerr=[(mid - lo)[res], (hi - mid)[res]],
                            marker=mk, ls="none", color=colours[a], ms=4, capsize=2, label=lab)
                if np.any(~res):  # lower bounds, drawn at the top edge where beyond it
                    low = np.minimum(tr(np.array([x["lower"] for x in d])), 0.9 * Y_TOP)
                    ax.plot(times[~res], low[~res], marker=6, ls="none", color=colours[a],
                            ms=6, alpha=0.7)
                if mf:
                    v = tr(np.array([r[a][k] for r in mf]))
                    ax.plot(times[:len(mf)], v, ls=ls, color=colours[a], lw=1)
        s = case["theory"]["s"]
        ax.axhline(s, color="k", lw=1.2, label=f"common asymptote s = {s:.4g}")
        if case["mass_ratio"] >= 1000:
            for a in SPECIES:
                ax.axhline(2 * EPS_REPORTED[a] - 1, color=colours[a], lw=0.8, alpha=0.6,
                           ls="-.", label=f"M&P eps = {EPS_REPORTED[a]:g}: 2 eps - 1")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_ylim(2.0, Y_TOP)
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_xlabel("t (collisions per particle)")
        ax.set_ylabel("effective exponent")
        ax.set_title(f"m2/m1 = {case['mass_ratio']:g}, p = 1/2, r = 0.95")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=6, loc="upper right")
    fig.suptitle("Points: simulation (n: harmonic mean ± s.e. over ensembles; sigma: pooled fit "
                 "± jackknife s.e.; triangles: lower bounds where unresolved, at the top edge "
                 "where beyond it); lines: mean-field pseudo-true values at t", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ---------------------------------------------------------------- main


def _parser():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true",
                   help="smoke run: m2/m1 = 10, 100, 8 x 1000 particles, t = 250, no mean field")
    p.add_argument("--part", choices=("all", "simulation", "mean-field"), default="all",
                   help="run the simulations, the mean-field values, or both (default); each "
                        "part keeps the other's results in the json")
    p.add_argument("--mass-ratios", type=float, nargs="+", default=None)
    p.add_argument("--t-max", type=float, nargs="+", default=None,
                   help="last time per mass ratio (default 8000, 64000, 128000)")
    p.add_argument("--theory-t-max", type=float, nargs="+", default=None,
                   help="mean-field values up to this t per mass ratio (default: every t; "
                        "0: none)")
    p.add_argument("--particles", type=int, default=None, help="N (default 10000)")
    p.add_argument("--ensembles", type=int, default=None, help="E (default 8)")
    p.add_argument("--small-ensembles", type=int, default=None,
                   help="ensembles of the N/4 set (default E; --quick: 4)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out-dir", default=HERE, help="where the .md, .json and .png go")
    p.add_argument("--from-json", action="store_true",
                   help="rewrite the table and figure from the json, no simulation")
    return p


def _per_mass(values, ms, default, name):
    out = list(values) if values else [default(m) for m in ms]
    if len(out) == 1:
        out = out * len(ms)
    if len(out) != len(ms):
        raise ValueError(f"{name} needs one value or one per mass ratio ({len(ms)})")
    return [float(v) for v in out]


def _settings(args) -> dict:
    quick = args.quick
    ms = args.mass_ratios or ([100.0, 10.0] if quick else list(MASS_RATIOS))
    for m in ms:
        if not m > 0:
            raise ValueError(f"--mass-ratios must be > 0, got {m}")
    tm = _per_mass(args.t_max, ms, lambda m: 250.0 if quick
                   else FULL["t_max"].get(f"{m:g}", 16000.0), "--t-max")
    last = dict(zip(ms, tm, strict=True))
    ttm = _per_mass(args.theory_t_max, ms, lambda m: 0.0 if quick else last[m],
                    "--theory-t-max")
    for t in tm:
        if not t >= T_START:
            raise ValueError(f"--t-max must be >= {T_START:g}, got {t}")
    for t in ttm:
        if not t >= 0:
            raise ValueError(f"--theory-t-max must be >= 0, got {t}")
    N = args.particles or (1000 if quick else 10000)
    E = args.ensembles or 8
    if N < 8 or N % 8:
        raise ValueError(f"--particles must be a positive multiple of 8, got {N}")
    if E < 2:
        raise ValueError(f"--ensembles must be >= 2, got {E}")
    E4 = args.small_ensembles or (4 if quick else E)
    if E4 < 2:
        raise ValueError(f"--small-ensembles must be >= 2, got {E4}")
    return {"mass_ratios": ms, "t_max": tm, "theory_t_max": ttm, "n_particles": N,
            "n_ensembles": E, "n_particles_small": N // 4, "n_ensembles_small": E4,
            "seed": args.seed, "quick": quick}


def _stamp(argv, t0) -> dict:
    cmd, machine = command_and_machine(os.path.basename(__file__), argv)
    return {"command": cmd, "machine": machine,
            "load_average": " ".join(f"{x:.1f}" for x in os.getloadavg()),
            "run_seconds": time.perf_counter() - t0}


def _update(path, section, value) -> dict:
    """Re-read the json, replace one section, write it back (the other part keeps its own)."""
    data = {}
    if os.path.exists(path):
        with open(path) as fh:
            data = json.load(fh)
    data[section] = value
    tmp = path + ".tmp"
    with open(tmp, "w") as fh:
        json.dump(data, fh, indent=1)
    os.replace(tmp, path)
    return data


def run_simulations(settings, argv, path) -> dict:
    t0 = time.perf_counter()
    cases = []
    for ci, m2 in enumerate(settings["mass_ratios"]):
        times = grid(settings["t_max"][ci])
        seed = settings["seed"] + 1000 * ci
        print(f"m2/m1 = {m2:g}: t = {times}", flush=True)
        big = run_size(m2, times, settings["n_particles"], settings["n_ensembles"], seed)
        print(f"  N = {settings['n_particles']}: {big['sim_seconds']:.0f} s", flush=True)
        small = run_size(m2, times, settings["n_particles_small"],
                         settings["n_ensembles_small"], seed + 500)
        print(f"  N = {settings['n_particles_small']}: {small['sim_seconds']:.0f} s", flush=True)
        cases.append({"mass_ratio": m2, "theory": theory(m2), "times": times,
                      "T_ratio_mean_field": [mean_field_T_ratio(m2, t) for t in times],
                      "sizes": {"N": big, "N/4": small}})
        done = ci + 1 == len(settings["mass_ratios"])
        data = _update(path, "simulation", {"settings": settings, **_stamp(argv, t0),
                                            "complete": done, "cases": cases})
    return data


def run_mean_field(settings, argv, path) -> dict:
    """Mean-field values of the given mass ratios; those of other mass ratios already in the
    json are kept, and each run's command is listed."""
    t0 = time.perf_counter()
    old = {}
    if os.path.exists(path):
        with open(path) as fh:
            old = json.load(fh).get("mean_field", {})
    runs = old.get("runs") or ([{k: old[k] for k in ("command", "machine", "load_average",
                                                     "run_seconds")}
                                | {"mass_ratios": sorted(float(m) for m in old["cases"])}]
                               if "command" in old else [])
    cases = dict(old.get("cases", {}))
    this = {"mass_ratios": [float(m) for m in settings["mass_ratios"]]}
    for r in runs:  # an earlier run keeps the mass ratios this one does not redo
        r["mass_ratios"] = [m for m in r["mass_ratios"] if m not in this["mass_ratios"]]
    runs = [r for r in runs if r["mass_ratios"]] + [this]
    out = {"path": "superstat.planning.species_plan.pseudo_true_species(method='exact'), "
                   "continuous-time path of superstat.planning.cf_ode",
           "cases": cases, "runs": runs}
    for ci, m2 in enumerate(settings["mass_ratios"]):
        t_max = settings["theory_t_max"][ci]
        times = [t for t in grid(settings["t_max"][ci]) if t <= t_max]
        mf = {"times": [], "values": [], "seconds": []}
        cases[f"{m2:g}"] = mf
        for t in times:
            got = mean_field(m2, [t], t)
            mf["times"].append(t)
            mf["values"] += got["values"]
            mf["seconds"] += got["seconds"]
            this.update(_stamp(argv, t0))
            _update(path, "mean_field", out)
    this.update(_stamp(argv, t0))
    return _update(path, "mean_field", out)


def paths(out_dir) -> dict:
    return {ext: os.path.join(out_dir, f"{NAME}.{ext}") for ext in ("md", "json", "png")}


def main(argv=None) -> dict:
    args = _parser().parse_args(argv)
    where = paths(args.out_dir)
    if args.from_json:
        with open(where["json"]) as fh:
            data = json.load(fh)
    else:
        settings = _settings(args)
        import superstat

        superstat.enable_x64()
        os.makedirs(args.out_dir, exist_ok=True)
        if args.part in ("all", "simulation"):
            data = run_simulations(settings, argv, where["json"])
        if args.part in ("all", "mean-field"):
            data = run_mean_field(settings, argv, where["json"])
    if "simulation" not in data:
        print("no simulation results yet: table not written")
        return data
    write_table(data, where["md"])
    plot(data, where["png"])
    print("\n".join(block(data)[2].splitlines()[:40]))
    return data


if __name__ == "__main__":
    main()
