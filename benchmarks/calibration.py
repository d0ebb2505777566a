"""Simulation-based calibration of the whole Beck-test pipeline on the pure gas.

For each cell (restitution r, data size, scheme) the script runs ``R``
independent replicas of exactly what ``examples/beck_n3.py`` does with the
settings it leaves to the planner: plan (t from the theory), simulate ``E``
fresh ensembles, infer n (velocities), sigma (tail), n (beta = 1/S), and
records whether each 95% HDI, and that of ``n - (2 sigma - 1)``, covers the
truth (exact scheme: 3, 2, 3, 0; batch scheme: its own stationary values).
Coverage is reported with the central 99% binomial band for ``R`` draws at
p = 0.95, and, as the second side of the check, the ratio of the mean
posterior sd to the scatter of the posterior means over replicas (1 for a
calibrated posterior; its 99% band from the chi-square law of a sample
variance with ``R - 1`` degrees of freedom).

Replicas of a cell are simulated together (one ``simulate`` call with
``R E`` ensembles, split into ``R`` groups of ``E``; member results do not
depend on the batch, see ``superstat.collisions.simulate``), which is the
same work as ``R`` separate runs with less overhead. Results are cached per
cell in ``--cache`` so the study can be extended or resumed.

Run (writes the table between the markers of benchmarks/calibration.md)::

    python benchmarks/calibration.py --replicas 20

Across processes (one per host, JAX's multi-controller runtime): with
``--coordinator HOST:PORT --num-processes P --process-id p`` the script calls
``jax.distributed.initialize`` first, and process ``p`` of ``P`` runs the
contiguous share of every cell's replicas (``superstat.collisions.multiprocess.share``;
simulation and inference, ``simulate(..., processes="local")``). The replica
records are gathered to every process (JSON bytes through
``multihost_utils.process_allgather``) and equal those of a one-process run
with the same arguments but for their timings: replica ``j`` keeps its member
keys and its inference seed ``seed + j``. Process 0 reads the cache (and
passes it to the others) and alone writes the cache and the table.
``--coordinator auto`` lets ``jax.distributed.initialize()`` find its
arguments itself (SLURM, Open MPI). A size may also be given as ``ExN``
(``E`` ensembles of ``N`` particles), for small test cells.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
QUANT = ("n_velocities", "n_beta", "sigma_tail", "difference")
SIZES = {"8e4": (8, 10000), "6.4e5": (16, 40000)}


def size_of(size: str) -> tuple[int, int]:
    """``(E, N)`` of a size: a key of ``SIZES`` or ``"ExN"`` (E ensembles of N particles)."""
    if size in SIZES:
        return SIZES[size]
    e, sep, n = size.partition("x")
    if not (sep and e.isdigit() and n.isdigit() and int(e) >= 1 and int(n) >= 2):
        raise ValueError(f"size {size!r}: one of {list(SIZES)} or 'ExN' with E >= 1, N >= 2")
    return int(e), int(n)


def _size_arg(size: str) -> str:
    """argparse type of ``--sizes``: the size itself, once checked."""
    try:
        size_of(size)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None
    return size


def _size_rank(size: str) -> int:
    """Position of a size in ``SIZES`` (seeds, table order); ``ExN`` sizes after them."""
    return list(SIZES).index(size) if size in SIZES else len(SIZES)


def binomial_band(R: int, p: float = 0.95, level: float = 0.99) -> tuple[int, int]:
    """Central ``level`` band of Binomial(R, p): (lo, hi) counts."""
    from scipy import stats

    a = (1.0 - level) / 2.0
    return int(stats.binom.ppf(a, R, p)), int(stats.binom.isf(a, R, p))


def sd_ratio_band(R: int, level: float = 0.99) -> tuple[float, float]:
    """Band of (true sd / sample sd of R values) at ``level``: sqrt((R-1)/chi2)."""
    from scipy import stats

    a = (1.0 - level) / 2.0
    lo = np.sqrt((R - 1) / stats.chi2.isf(a, R - 1))
    hi = np.sqrt((R - 1) / stats.chi2.ppf(a, R - 1))
    return float(lo), float(hi)


def run_cell(r, size, method, R, seed0, *, samples=1000, warmup=400, quiet=True,
             backend="auto"):
    """R replicas of the main job on one cell; returns (plan, per-replica dicts by replica).

    In a ``jax.distributed`` job of several processes each process runs its
    contiguous share of the replicas and every process gets all the records.
    """
    import jax

    n_p = jax.process_count()
    if n_p == 1:
        return run_replicas(r, size, method, R, seed0, range(R), samples=samples,
                            warmup=warmup, quiet=quiet, backend=backend)
    from superstat.collisions.multiprocess import share

    lo, hi, _ = share(R, n_p, jax.process_index())
    print(f"  process {jax.process_index()} of {n_p} runs replicas {list(range(lo, hi))}",
          flush=True)
    plan, mine = run_replicas(r, size, method, R, seed0, range(lo, hi), samples=samples,
                              warmup=warmup, quiet=quiet, backend=backend)
    recs = [rec for part in allgather_json(mine) for rec in part]
    return plan, sorted(recs, key=lambda rec: rec["replica"])


def allgather_json(obj) -> list:
    """``obj`` of every process, by process index (JSON bytes through ``process_allgather``)."""
    import jax
    from jax.experimental import multihost_utils

    data = np.frombuffer(json.dumps(obj).encode(), np.uint8)
    sizes = np.asarray(multihost_utils.process_allgather(np.array([data.size], np.int32),
                                                         tiled=False)).reshape(-1)
    pad = np.zeros(max(int(sizes.max()), 1), np.uint8)
    pad[: data.size] = data
    allp = np.asarray(multihost_utils.process_allgather(pad, tiled=False))  # (P, max size)
    return [json.loads(allp[q, : sizes[q]].tobytes()) for q in range(jax.process_count())]


def run_replicas(r, size, method, R, seed0, replicas, *, samples=1000, warmup=400, quiet=True,
                 backend="auto"):
    """Replicas ``replicas`` (indices in 0 .. R - 1) of a cell of R; returns (plan, records).

    ``backend``: the collision backend of ``simulate`` (``"auto"``: compiled for the exact
    scheme, JAX for the batch scheme; ``"numba"`` compiles the batch scheme too).

    Replica ``j`` simulates from member keys ``keys[j E:(j + 1) E]`` of
    ``split(PRNGKey(seed0), R E)`` and infers with seed ``seed0 + j``, so its
    record does not depend on which replicas run beside it (timings apart).
    """
    import jax

    from superstat.collisions import simulate
    from superstat.inference import beck_analysis
    from superstat.planning import plan_beck_run
    from superstat.scenes import PureGas

    replicas = list(replicas)
    E, N = size_of(size)
    plan = plan_beck_run(r, method=method, n_particles=N, n_ensembles=E, backend=backend)
    keys = jax.random.split(jax.random.PRNGKey(seed0), R * E)
    t0 = time.perf_counter()
    c_parts, b_parts = [], []
    for j in replicas:  # one replica's members per call: the same member keys as one batch
        run = simulate(keys[j * E:(j + 1) * E], PureGas(r=r), n_particles=N, times=[plan.t],
                       n_ensembles=E, method=method, fraction=plan.fraction,
                       observe=("velocities", "S"), backend=backend, processes="local")
        # contiguous, like the slice of one concatenated array that the fit used to get
        c_parts.append(np.ascontiguousarray(np.asarray(run.velocities)[:, -1, :]))
        b_parts.append(1.0 / np.asarray(run.S)[:, -1, :])
        if not quiet:
            print(f"  simulated replica {j} ({time.perf_counter() - t0:.0f} s so far)", flush=True)
    t_sim = time.perf_counter() - t0
    out = []
    for i, j in enumerate(replicas):
        t1 = time.perf_counter()
        try:
            res = beck_analysis(c_parts[i], b_parts[i], q=plan.q, num_samples=samples,
                                num_warmup=warmup, seed=seed0 + j, on_fail="ignore")
        except RuntimeError as err:  # a replica whose fit failed counts as not covering
            nan = {"mean": float("nan"), "sd": float("nan"), "hdi95": [float("nan")] * 2}
            out.append({"replica": j, "t": plan.t, "ok": False, "problems": [str(err)],
                        **{k: dict(nan) for k in QUANT}})
            print(f"  replica {j}: FAILED ({err})", flush=True)
            continue
        rec = {"replica": j, "t": plan.t, "seconds_inference": time.perf_counter() - t1,
               "seconds_simulation_share": t_sim / len(replicas), "ok": True, "problems": []}
        for key, site in (("n_velocities", "n"), ("sigma_tail", "sigma"), ("n_beta", "n")):
            f = res.fits[key]
            s = f.summary[site]
            rec[key] = {"mean": s.mean, "sd": s.sd, "hdi95": list(s.hdi95)}
            rec["ok"] &= bool(f.ok)
            rec["problems"] += list(f.problems)
        d = res.beck_velocities.difference
        rec["difference"] = {"mean": d["mean"], "sd": d["sd"], "hdi95": list(d["hdi95"])}
        out.append(rec)
        if not quiet:
            print(f"  replica {j}: " + ", ".join(f"{k} {rec[k]['mean']:.3f}" for k in QUANT),
                  flush=True)
    return plan, out


def summarise(recs, *, truth, t, expected_bias) -> dict:
    """Coverage, sd ratio and mean excess of each quantity over ``truth`` (dicts by quantity)."""
    R = len(recs)
    lo, hi = binomial_band(R)
    rlo, rhi = sd_ratio_band(R)
    row = {"R": R, "t": t, "band": [lo, hi], "sd_ratio_band": [rlo, rhi],
           "failed_diagnostics": int(sum(not x["ok"] for x in recs))}
    inside = True
    for k in QUANT:
        tv = truth[k]
        cov = sum(x[k]["hdi95"][0] <= tv <= x[k]["hdi95"][1] for x in recs)
        means = np.array([x[k]["mean"] for x in recs if np.isfinite(x[k]["mean"])])
        sds = np.array([x[k]["sd"] for x in recs if np.isfinite(x[k]["sd"])])
        ratio = float(np.mean(sds) / np.std(means, ddof=1))
        z = float((np.mean(means) - tv) / (np.std(means, ddof=1) / np.sqrt(means.size)))
        row[k] = {"covered": int(cov), "sd_ratio": ratio, "mean": float(np.mean(means)),
                  "truth": tv, "z_mean": z, "expected_bias": expected_bias[k]}
        inside &= lo <= cov <= hi and rlo <= ratio <= rhi
    row["inside_band"] = bool(inside)
    return row


#: short names of the quantities, in the table's order
SHORT = {"n_velocities": "vel", "n_beta": "beta", "sigma_tail": "sigma", "difference": "diff"}


def outside(row) -> list:
    """What puts a cell outside its bands: ``"coverage <q>"`` for a count outside the
    binomial band, ``"sd ratio <q>"`` for a ratio outside its chi-square band."""
    lo, hi = row["band"]
    rlo, rhi = row["sd_ratio_band"]
    return ([f"coverage {SHORT[k]}" for k in QUANT if not lo <= row[k]["covered"] <= hi]
            + [f"sd ratio {SHORT[k]}" for k in QUANT if not rlo <= row[k]["sd_ratio"] <= rhi])


def _resummarise(key, row):
    """Recompute a cached cell's summary against the current truth (kept replicas, same plan)."""
    from superstat.planning.beck_plan import QUANTITIES, finite_n_bias, truth

    r, size, method = key.split("|")
    E, N = size_of(size)
    tv = truth(float(r), method=method, fraction=0.02)
    old = {k: row[k]["expected_bias"] for k in QUANTITIES}
    new = summarise(row["replicas"], truth=tv, t=row["t"], expected_bias=old)
    new["finite_n_law"] = finite_n_bias(N, float(r))
    return {**row, **new}


def _order(key):
    """The table's order of the cells: r, size, scheme."""
    r, size, method = key.split("|")
    return (float(r), _size_rank(size), size_of(size), method)


def table(rows: dict) -> str:
    lines = [
        "| r | scheme | backend | velocities | t (planned) | R | n (vel) | n (beta) | sigma "
        "| n - (2 sigma - 1) "
        "| sd ratio (vel / beta / sigma / diff) | 99% bands (coverage; sd ratio) | inside |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for key in sorted(rows, key=_order):
        row = rows[key]
        r, size, method = key.split("|")
        cov = " | ".join(f"{row[k]['covered']}/{row['R']}" for k in QUANT)
        ratios = " / ".join(f"{row[k]['sd_ratio']:.2f}" for k in QUANT)
        lines.append(
            f"| {r} | {method} | {row.get('backend', 'jax')} | {size} "
            f"| {row['t']:.4g} | {row['R']} "
            f"| {cov} | {ratios} "
            f"| [{row['band'][0]}, {row['band'][1]}]; [{row['sd_ratio_band'][0]:.3f}, "
            f"{row['sd_ratio_band'][1]:.3f}] "
            f"| {'yes' if row['inside_band'] else 'NO: ' + ', '.join(outside(row))} |"
        )
    return "\n".join(lines)


def findings(rows: dict) -> list:
    """The summary lines under the table: the cells outside their bands, the range of the sd
    ratios, and the largest mean excess over the truth (in standard errors of the mean)."""
    def cell(key):
        r, size, method = key.split("|")
        return f"r = {r}, {size}, {method}"

    out = [key for key in sorted(rows, key=_order) if not rows[key]["inside_band"]]
    ratios = {(key, k): rows[key][k]["sd_ratio"] for key in rows for k in QUANT}
    lo_k, hi_k = min(ratios, key=ratios.get), max(ratios, key=ratios.get)
    zs = sorted(((rows[key][k]["z_mean"], key, k) for key in rows for k in QUANT),
                key=lambda x: -abs(x[0]))
    z3 = sum(abs(z) > 3 for z, _, _ in zs)
    where = "; ".join(f"{cell(k)} ({', '.join(outside(rows[k]))})" for k in out)
    cov_in = sum(not any(o.startswith("coverage") for o in outside(rows[k])) for k in rows)
    lines = [f"Cells whose coverage is inside its binomial band for all four quantities: "
             f"{cov_in} of {len(rows)}. "
             f"Cells inside both bands for all four quantities: {len(rows) - len(out)} of "
             f"{len(rows)}" + (f"; outside: {where}" if out else "") + ".",
             f"sd ratios from {ratios[lo_k]:.2f} ({cell(lo_k[0])}, {SHORT[lo_k[1]]}) to "
             f"{ratios[hi_k]:.2f} ({cell(hi_k[0])}, {SHORT[hi_k[1]]}); largest per quantity: "
             + ", ".join(f"{SHORT[k]} {max(rows[key][k]['sd_ratio'] for key in rows):.2f}"
                         for k in QUANT) + ".",
             "Mean excess of the posterior means over the truth, in standard errors of their "
             f"mean over the replicas (z): |z| > 3 in {z3} of {len(zs)} (cell, quantity) pairs; "
             "largest: " + "; ".join(
                 f"{cell(key)}, {SHORT[k]}: {rows[key][k]['mean'] - rows[key][k]['truth']:+.3f}, "
                 f"z = {z:+.1f}" for z, key, k in zs[:2]) + "."]
    return lines


def block_text(rows, command, machine) -> str:
    """The block ``calibration`` (markers included): the commands of the cells, ``command``
    (the run that wrote it), the machine, the table and the findings under it."""
    begin, end = "<!-- BEGIN calibration -->", "<!-- END calibration -->"
    cmds = sorted({v.get("command", "python benchmarks/calibration.py") for v in rows.values()})
    cmd_lines = "  \n".join(f"`{c}`" for c in cmds)
    return (
        f"{begin}\nCommands (each cell is cached in calibration_results.json with the command that "
        f"ran it; this table was written by `{command}`):  \n{cmd_lines}  \nMachine: {machine}\n\n"
        f"{table(rows)}\n\n"
        "Coverage: replicas whose 95% HDI contains the truth; band: the central 99% band of "
        "Binomial(R, 0.95). sd ratio: mean posterior sd over the standard deviation of the "
        "posterior means across replicas (1 when calibrated; its band: the central 99% band "
        "of sqrt((R - 1) / chi2(R - 1))). inside: both the coverage and the sd ratio of all "
        "four quantities inside their bands.\n\n"
        + "  \n".join(findings(rows)) + f"\n{end}"
    )


def write_markdown(path, rows, command, machine):
    begin, end = "<!-- BEGIN calibration -->", "<!-- END calibration -->"
    body = block_text(rows, command, machine)
    text = open(path).read() if os.path.exists(path) else ""
    if begin in text and end in text:
        text = text[: text.index(begin)] + body + text[text.index(end) + len(end):]
    else:
        text = (text + "\n\n" if text else "") + body + "\n"
    with open(path, "w") as fh:
        fh.write(text)


def _initialize_runtime(coordinator, num_processes, process_id):
    """``jax.distributed.initialize`` when ``--coordinator`` is given (``"auto"``: found itself)."""
    if coordinator is None:
        return
    import jax

    if coordinator == "auto":
        jax.distributed.initialize()
    else:
        jax.distributed.initialize(coordinator_address=coordinator, num_processes=num_processes,
                                   process_id=process_id)


def _load_cache(path) -> dict:
    """The cache file as process 0 reads it, on every process (so all run the same cells)."""
    import jax

    cache = json.load(open(path)) if jax.process_index() == 0 and os.path.exists(path) else {}
    return cache if jax.process_count() == 1 else allgather_json(cache)[0]


def _store_cell(path, key, row) -> None:
    """Write one cell into the cache file, re-read first: two runs of different cells may
    share the file (each adds its own cells); replaced atomically."""
    cache = json.load(open(path)) if os.path.exists(path) else {}
    cache[key] = row
    tmp = f"{path}.{os.getpid()}.tmp"
    with open(tmp, "w") as fh:
        json.dump(cache, fh, indent=1)
    os.replace(tmp, path)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--replicas", type=int, default=20)
    p.add_argument("--r", type=float, nargs="+", default=[0.0, 0.5, 0.9])
    p.add_argument("--sizes", nargs="+", default=list(SIZES), type=_size_arg,
                   help=f"{', '.join(SIZES)} or ExN (E ensembles of N particles)")
    p.add_argument("--methods", nargs="+", default=["exact", "batch"], choices=["exact", "batch"])
    p.add_argument("--seed", type=int, default=1000)
    p.add_argument("--cache", default=os.path.join(HERE, "calibration_results.json"))
    p.add_argument("--out", default=os.path.join(HERE, "calibration.md"))
    p.add_argument("--samples", type=int, default=1000)
    p.add_argument("--warmup", type=int, default=400)
    p.add_argument("--backend", default="auto", choices=["auto", "jax", "numba"],
                   help="collision backend of the simulations (auto: numba for the exact "
                        "scheme, jax for the batch scheme)")
    p.add_argument("--coordinator", metavar="HOST:PORT",
                   help="run across processes: jax.distributed.initialize with this coordinator "
                        "('auto': let JAX find it, e.g. under SLURM); off by default")
    p.add_argument("--num-processes", type=int, metavar="P")
    p.add_argument("--process-id", type=int, metavar="p")
    args = p.parse_args(argv)
    _initialize_runtime(args.coordinator, args.num_processes, args.process_id)
    import platform

    import jax

    import superstat
    from superstat.collisions.schemes import choose_backend

    superstat.enable_x64()
    writer = jax.process_index() == 0
    cache = _load_cache(args.cache)
    cmd = ("python benchmarks/calibration.py "
           + " ".join(argv if argv is not None else sys.argv[1:])).strip()
    for size in args.sizes:
        for method in args.methods:
            for r in args.r:
                key = f"{r}|{size}|{method}"
                if key in cache and cache[key]["R"] >= args.replicas:
                    continue
                t0 = time.perf_counter()
                print(f"cell r={r} size={size} method={method}", flush=True)
                seed = (args.seed + int(1000 * r) + (0 if method == "exact" else 7)
                        + 131 * _size_rank(size))
                plan, recs = run_cell(r, size, method, args.replicas, seed,
                                      samples=args.samples, warmup=args.warmup, quiet=False,
                                      backend=args.backend)
                row = summarise(recs, truth=plan.truth, t=plan.t, expected_bias=plan.bias)
                row["seconds"] = time.perf_counter() - t0
                row["replicas"] = recs
                row["command"] = cmd
                row["backend"] = choose_backend(args.backend, method)
                cache[key] = row
                if writer:
                    _store_cell(args.cache, key, row)
                print(f"  {row['seconds']:.0f} s; inside band: {row['inside_band']}", flush=True)
    if not writer:
        return
    if os.path.exists(args.cache):  # with the cells other runs added meanwhile
        cache = {**cache, **json.load(open(args.cache))}
    rows = {k: _resummarise(k, v) for k, v in cache.items()}
    procs = f", {jax.process_count()} processes" if jax.process_count() > 1 else ""
    machine = f"{platform.machine()}, {os.cpu_count()} cores{procs}, jax {jax.__version__}, CPU"
    write_markdown(args.out, rows, cmd, machine)
    print(table(rows))


if __name__ == "__main__":
    main()
