"""Speed and memory of the collision Monte Carlo against its peers.

Nanoseconds per pair collision (t counts collisions per particle, so N/2 of
them per unit t) for the pure gas at r = 0.5, velocities and S tracked:

* superstat, method="batch" at several f, and method="exact" (the driver
  ``superstat.collisions.driver.advance`` that ``simulate`` runs, on states from
  ``superstat.collisions.init``); the exact scheme also with 0.6 sqrt(N)
  candidates per step instead of the default 1.2 sqrt(N) (another random
  stream, the same law), and with ``backend="numba"`` for both schemes
  (``advance_host`` of ``superstat.collisions.numba_exact`` and
  ``superstat.collisions.numba_batch``, what ``simulate`` runs for that
  backend) for one member and for two members (one per core);
* a dedicated one-species JAX kernel (the same batch step with no driver, no
  species code, no renormalisation) -- the pure-gas scene must run as fast;
* peers: (a) plain NumPy batch scheme, (b) numba sequential exact loop (one
  core, benchmarks/peers/numba_exact.py).

Every entry is timed on the same work, ``--work`` collisions (default and
minimum 2e7; rounded to whole steps of K pairs), from an initial state drawn
before the clock starts (the draw is excluded for every entry, as is
compilation: each configuration runs once first). The repeats are
interleaved (repeat 1 of every entry, then repeat 2, ...) so that a change in
the machine's load falls on all entries alike; the table gives the median ns
per collision and the range [min, max] of ``--repeats`` (at least 3). The
tables are written between ``<!-- BEGIN bench_collisions -->`` and
``<!-- END bench_collisions -->`` in benchmarks/collisions.md (``--out``), with
the command and machine load inside the block.

``--default-route``: what a user gets from ``superstat.simulate`` with no
backend given (``backend="auto"``), for both schemes (exact, batch f = 0.02),
against the same numba loop peer, at N = 2^20 (``--sizes`` for others), float64,
observing S: each entry is the whole ``simulate`` call to the time giving
``--work`` collisions (the initial draw, the loop, the observation and the
result's assembly; compilation excluded), with the explicit JAX route of each
scheme beside it; ``--repeats`` (default 3; 5 is better) interleaved repeats,
the ratio to the peer per paired repeat. Written to the block
``bench_collisions_default`` of benchmarks/collisions.md, raw results in
benchmarks/collisions_default.json.

``--gpu``: float32 and float64, N = 2^20 .. 2^26, batch (f = 0.02) and exact
(JAX backend), on JAX's default accelerator, written to the block
``bench_collisions_gpu`` of benchmarks/collisions_gpu.md. Without an
accelerator it says so and times nothing; with ``--quick`` it then runs the
same code on the CPU at N = 2^10, 2^12 (a smoke test of the script, not
figures to report).

    python benchmarks/bench_collisions.py            # N = 2^16, 2^20, 2^22
    python benchmarks/bench_collisions.py --quick    # N = 2^12, 2^16 (work 2e6: a smoke run)
    python benchmarks/bench_collisions.py --gpu      # on an accelerator
    python benchmarks/bench_collisions.py --default-route --repeats 5   # simulate() vs peer
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import statistics
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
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

BEGIN, END = "<!-- BEGIN bench_collisions -->", "<!-- END bench_collisions -->"
GPU_BEGIN, GPU_END = "<!-- BEGIN bench_collisions_gpu -->", "<!-- END bench_collisions_gpu -->"
MIN_WORK = 2e7


def write_block(path, begin, end, text):
    """Replace the text between the markers in ``path`` (append the block if absent)."""
    block = begin + "\n" + "\n".join(text) + "\n" + end
    old = open(path).read() if os.path.exists(path) else ""
    if begin in old and end in old:
        new = old[: old.index(begin)] + block + old[old.index(end) + len(end) :]
    else:
        new = old + "\n" + block + "\n"
    with open(path, "w") as fh:
        fh.write(new)


def cell(v):
    if not v or any(x != x for x in v):
        return "n/a"
    return f"{statistics.median(v):.1f} [{min(v):.1f}, {max(v):.1f}]"


def table(rows):
    cols = list(rows[0])
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for row in rows:
        lines.append("| " + " | ".join([row["N"]] + [cell(row[c]) for c in cols[1:]]) + " |")
    return lines


def interleaved(entries, repeats):
    """``{name: [ns per collision] * repeats}``; ``entries``: name -> once() ->
    (collisions, seconds). Repeat r of every entry runs before repeat r + 1."""
    out = {name: [] for name in entries}
    for _ in range(repeats):
        for name, once in entries.items():
            if once is None:
                out[name].append(float("nan"))
                continue
            nc, dt = once()
            out[name].append(dt / nc * 1e9)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--quick", action="store_true", help="small sizes only")
    ap.add_argument("--gpu", action="store_true", help="accelerator table (float32/64, 2^20..2^26)")
    ap.add_argument("--default-route", action="store_true",
                    help="only simulate()'s default route (both schemes) against the numba "
                    "loop peer, N = 2^20 unless --sizes")
    ap.add_argument("--sizes", type=int, nargs="*", help="log2 N values")
    ap.add_argument("--devices", type=int, default=1, help="host devices (ensemble sharding)")
    ap.add_argument("--ensembles", type=int, default=1)
    ap.add_argument("--work", type=float, default=MIN_WORK,
                    help="collisions per timed run (>= 2e7)")
    ap.add_argument("--repeats", type=int, default=3, help="timed repeats per entry (>= 3)")
    ap.add_argument("--out", default=None,
                    help="markdown file (default benchmarks/collisions.md, or collisions_gpu.md "
                    "with --gpu); the tables replace the text between the BEGIN/END markers")
    ap.add_argument("--json", default=None,
                    help="raw results of the CPU tables (default: collisions.json beside --out)")
    ap.add_argument("--from-json", default=None, metavar="PATH",
                    help="rewrite the CPU block from a stored json (no timing)")
    args = ap.parse_args(argv)
    if args.from_json:
        with open(args.from_json) as fh:
            stored = json.load(fh)
        write_block_text(args.out or os.path.join(HERE, "collisions.md"),
                         DEFAULT_NAME if stored.get("default_route") else NAME, block(stored), "")
        return 0
    if args.quick and args.work == MIN_WORK:
        args.work = 2e6
    if not args.quick and args.work < MIN_WORK:
        ap.error("--work must be >= 2e7 collisions (shorter runs time fixed costs, not the loop)")
    if args.repeats < 3:
        ap.error("--repeats must be >= 3")
    if args.devices > 1:
        os.environ["XLA_FLAGS"] = f"--xla_force_host_platform_device_count={args.devices}"
    sys.path.insert(0, os.path.dirname(HERE))

    import jax

    jax.config.update("jax_enable_x64", True)
    if args.gpu:
        return main_gpu(args, argv)
    if args.default_route:
        return main_default(args, argv)
    return main_cpu(args, argv)


def ns_driver(scene, n, method, f, e, work, dtype="float64", n_candidates=None):
    """once() -> (collisions, seconds) of ``advance`` on pre-drawn states (compiled first)."""
    import jax
    import jax.numpy as jnp
    import numpy as np

    from superstat.collisions import init, make_config
    from superstat.collisions.driver import advance

    cfg = make_config(scene, n_particles=n, method=method, fraction=f, observe=("S",),
                      dtype=dtype)
    if n_candidates is not None:
        cfg = dataclasses.replace(cfg, n_candidates=n_candidates)
    scene_j = jax.tree_util.tree_map(lambda v: jnp.asarray(v, cfg.dtype), scene)
    keys = jax.random.split(jax.random.key(1), e)
    states = jax.block_until_ready(jax.vmap(lambda k: init(k, scene_j, cfg))(keys))
    per_coll = cfg.n_pairs if method == "batch" else 1  # collisions per unit of the counter
    units = max(1, round(work / e / per_coll))
    big = cfg.units_per_block

    def go(u):
        out = advance(states, keys, scene_j, np.int32(u // big), np.int32(u % big), cfg=cfg)
        jax.block_until_ready(out)

    go(min(units, big + 1))  # compile

    def once():
        t0 = time.perf_counter()
        go(units)
        return e * units * per_coll, time.perf_counter() - t0

    return once


def ns_simulate(n, method, backend, work):
    """once() -> (collisions, seconds) of one whole ``simulate`` call (backend None: the
    default) of one member to the time giving about ``work`` pair collisions, observing S."""
    import jax

    from superstat.collisions import simulate
    from superstat.scenes import PureGas

    kw = dict(n_particles=n, method=method, observe=("S",), dtype="float64")
    if backend is not None:
        kw["backend"] = backend
    t = 2.0 * work / n  # N t / 2 pair collisions

    def run(tt):
        return simulate(jax.random.key(1), PureGas(r=0.5), times=[tt], **kw)

    run(min(t, 2.0))  # compile (and numba's first call)

    def once():
        t0 = time.perf_counter()
        res = run(t)
        dt = time.perf_counter() - t0
        return n * float(res.times[-1]) / 2.0, dt  # the collisions of the time reached

    return once


def ns_peer(n, work):
    """once() of the plain numba loop of the exact process (benchmarks/peers/numba_exact.py)."""
    import numpy as np

    from benchmarks.peers import numba_exact

    if numba_exact.numba is None:
        return None
    numba_exact.warm_up()
    n_coll = round(work)
    rng = np.random.default_rng(0)
    c0, s0 = rng.standard_normal(n), np.ones(n)

    def once():
        c, s = c0.copy(), s0.copy()
        t0 = time.perf_counter()
        numba_exact.loop_numba_exact(c, s, 0.5, n_coll)
        return n_coll, time.perf_counter() - t0

    return once


DEFAULT_ENTRIES = {  # label -> (method, backend); backend None: simulate's default
    "simulate() default, exact": ("exact", None),
    "simulate() default, batch f=0.02": ("batch", None),
    "simulate() backend=jax, exact": ("exact", "jax"),
    "simulate() backend=jax, batch f=0.02": ("batch", "jax"),
}
DEFAULT_NAME = "bench_collisions_default"
TARGET = 4.0  # the default route at >= 4x the peer


def main_default(args, argv):
    """The default route of ``simulate`` against the peer (module docstring)."""
    import jax

    from superstat.collisions import simulate
    from superstat.scenes import PureGas

    out = args.out or os.path.join(HERE, "collisions.md")
    sizes = args.sizes or ([12] if args.quick else [20])
    rec = start_record("bench_collisions.py", argv)
    probe = simulate(jax.random.key(0), PureGas(r=0.5), n_particles=64, times=[0.0])
    rows = []
    for lg in sizes:
        n = 2**lg
        entries = {name: ns_simulate(n, m, b, args.work)
                   for name, (m, b) in DEFAULT_ENTRIES.items()}
        entries[PEER] = ns_peer(n, args.work)
        row = {"N": f"2^{lg}", **interleaved(entries, args.repeats)}
        rows.append(row)
        print({k: v if k == "N" else [round(x, 1) for x in v] for k, v in row.items()}, flush=True)
    stored = roundtrip({
        "default_route": True, "run": finish_record(rec), "repeats": args.repeats,
        "work": args.work, "jax": jax.__version__, "auto_backend": probe.backend,
        "auto_reason": probe.backend_reason, "rows": rows})
    dump_json(args.json or os.path.join(os.path.dirname(os.path.abspath(out)),
                                        "collisions_default.json"), stored)
    write_block_text(out, DEFAULT_NAME, block(stored), "")
    print("\n".join(render_default(stored)))
    return 0


def _ratios(row, name):
    """Peer time over the entry's, per paired repeat (repeat i of both ran back to back)."""
    return [p / x for p, x in zip(row[PEER], row[name], strict=True)]


def render_default(stored):
    """The lines of the default-route block from its stored timings."""
    names = list(DEFAULT_ENTRIES)
    lines = [
        f"ns per pair collision of the whole `simulate` call, median [min, max] of "
        f"{stored['repeats']} interleaved repeats, each on {stored['work']:.2g} collisions "
        "(pure gas, r = 0.5, float64, one member, observing S; initial draw, observation and "
        f"assembly included, compilation excluded); the default backend here is "
        f"`{stored['auto_backend']}` ({stored['auto_reason']}):",
        "",
        *table([{k: row[k] for k in ["N", *names, PEER]} for row in stored["rows"]]),
        "",
        "Speed relative to the numba loop peer, per paired repeat, median [min, max] "
        f"(> 1 is faster; the target is the default route at {TARGET:g}x or more):",
        "",
        "| N | " + " | ".join(names) + " |",
        "|" + "---|" * (len(names) + 1),
    ]
    verdicts = []
    for row in stored["rows"]:
        cells = []
        for name in names:
            r = _ratios(row, name)
            cells.append(f"{statistics.median(r):.2f}x [{min(r):.2f}, {max(r):.2f}]")
        lines.append("| " + row["N"] + " | " + " | ".join(cells) + " |")
        for name in names[:2]:
            med = statistics.median(_ratios(row, name))
            verdicts.append(f"{name} at N = {row['N']}: {med:.2f}x, "
                            f"{'meets' if med >= TARGET else 'BELOW'} the {TARGET:g}x target")
    return lines + ["", *[f"- {v}" for v in verdicts]]


def main_cpu(args, argv):
    import jax
    import jax.numpy as jnp
    import numpy as np

    from benchmarks.peers import numpy_batch
    from superstat.collisions import init, make_config
    from superstat.collisions import numba_batch as host_batch
    from superstat.collisions import numba_exact as host_exact
    from superstat.collisions.feistel import feistel_indices
    from superstat.scenes import PureGas

    out = args.out or os.path.join(HERE, "collisions.md")
    sizes = args.sizes or ([12, 16] if args.quick else [16, 20, 22])
    scene = PureGas(r=0.5)
    e = args.ensembles
    rec = start_record("bench_collisions.py", argv)
    rows = []

    def ns_host(n, members, method="exact", f=None):
        """superstat's numba backend: ``advance_host`` of the scheme on states from init."""
        if not host_exact.available():
            return None
        cfg = make_config(scene, n_particles=n, method=method, fraction=f, observe=("S",))
        advance_host = host_batch.advance_host if method == "batch" else host_exact.advance_host
        per_coll = cfg.n_pairs if method == "batch" else 1  # collisions per unit of the counter
        keys = jax.random.split(jax.random.key(1), members)
        st0 = jax.vmap(lambda k: init(k, scene, cfg))(keys)
        st0 = jax.tree_util.tree_map(lambda a: np.array(a, order="C"), st0)
        seeds = host_exact.member_seeds(jax.random.key_data(keys))
        tabs = host_exact.coefficient_tables(scene, cfg, members)
        units = max(1, round(args.work / members / per_coll))
        advance_host(jax.tree_util.tree_map(np.copy, st0), seeds, tabs, 2, cfg)  # compile

        def once():
            st = jax.tree_util.tree_map(np.copy, st0)
            t0 = time.perf_counter()
            advance_host(st, seeds, tabs, units, cfg)
            return members * units * per_coll, time.perf_counter() - t0

        return once

    def ns_dedicated(n, f):
        cfg = make_config(scene, n_particles=n, fraction=f, observe=("S",))
        k = cfg.n_pairs
        eps = 0.75
        steps = max(1, round(args.work / k))
        x = jax.block_until_ready(init(jax.random.key(0), scene, cfg).x)

        @jax.jit
        def loop(x, key, steps):
            def body(i, x):
                idx = feistel_indices(jax.random.fold_in(key, i), n, 2 * k)
                r = x.at[idx].get(mode="promise_in_bounds", unique_indices=True)
                ca, cb, sa, sb = r[:k, 0], r[k:, 0], r[:k, 1], r[k:, 1]
                d = ca - cb
                new = jnp.concatenate(
                    [
                        jnp.stack([ca - eps * d, 0.0625 * sa + 0.5625 * sb], 1),
                        jnp.stack([cb + eps * d, 0.0625 * sb + 0.5625 * sa], 1),
                    ]
                )
                return x.at[idx].set(new, mode="promise_in_bounds", unique_indices=True)

            return jax.lax.fori_loop(0, steps, body, x)

        loop(x, jax.random.key(1), 2).block_until_ready()  # compile

        def once():
            t0 = time.perf_counter()
            loop(x, jax.random.key(2), steps).block_until_ready()
            return steps * k, time.perf_counter() - t0

        return once

    def ns_numpy(n, f):
        k = int(f * n / 2)
        steps = max(1, round(args.work / k))
        rng = np.random.default_rng(0)
        c0, s0 = rng.standard_normal(n), np.ones(n)

        def once():
            c, s = c0.copy(), s0.copy()  # O(N) copy, outside the clock
            t0 = time.perf_counter()
            *_, nc = numpy_batch.loop_numpy_batch(c, s, 0.5, k, steps, rng)
            return nc, time.perf_counter() - t0

        return once

    for lg in sizes:
        n = 2**lg
        entries = {}
        for f in (0.02, 0.1, 0.5):
            entries[f"batch f={f}"] = ns_driver(scene, n, "batch", f, e, args.work)
        entries["dedicated kernel f=0.02"] = ns_dedicated(n, 0.02)
        entries["exact"] = ns_driver(scene, n, "exact", None, e, args.work)
        kc = max(4, math.ceil(0.6 * math.sqrt(n)))
        entries["exact, 0.6 sqrt(N) candidates"] = ns_driver(
            scene, n, "exact", None, e, args.work, n_candidates=kc
        )
        entries["exact backend=numba"] = ns_host(n, e)
        entries["exact backend=numba, 2 members"] = ns_host(n, 2 * e)
        entries["batch f=0.02 backend=numba"] = ns_host(n, e, "batch", 0.02)
        entries["batch f=0.02 backend=numba, 2 members"] = ns_host(n, 2 * e, "batch", 0.02)
        entries["numpy batch f=0.02"] = ns_numpy(n, 0.02)
        entries[PEER] = ns_peer(n, args.work)
        row = {"N": f"2^{lg}", **interleaved(entries, args.repeats)}
        rows.append(row)
        print({k: v if k == "N" else [round(x, 1) for x in v] for k, v in row.items()}, flush=True)
    # memory: bytes of the state per particle
    mem = []
    for dtype in ("float64", "float32"):
        for method in ("batch", "exact"):
            cfg = make_config(scene, n_particles=2**16, method=method, dtype=dtype, observe=("S",))
            st = init(jax.random.key(0), scene, cfg)
            b = sum(a.nbytes for a in jax.tree_util.tree_leaves(st)) / 2**16
            mem.append((dtype, method, b, int(2**30 / b)))
    stored = roundtrip({
        "run": finish_record(rec), "devices": len(jax.devices()), "ensembles": e,
        "repeats": args.repeats, "work": args.work, "jax": jax.__version__,
        "rows": rows, "memory": mem})
    dump_json(args.json or os.path.join(os.path.dirname(os.path.abspath(out)),
                                        "collisions.json"), stored)
    write_block_text(out, NAME, block(stored), "")
    print("\n".join(render(stored)))


PEER = "numba exact loop (peer, 1 core)"
RATIO_COLS = ["batch f=0.02", "exact", "exact backend=numba", "exact backend=numba, 2 members",
              "batch f=0.02 backend=numba", "batch f=0.02 backend=numba, 2 members"]
NAME = "bench_collisions"


def render(stored):
    """The lines of the block from the stored timings (every repeat of every entry)."""
    rows = stored["rows"]
    ratio_lines = ["| N | " + " | ".join(RATIO_COLS) + " |", "|" + "---|" * (len(RATIO_COLS) + 1)]
    for row in rows:
        ref = statistics.median(row[PEER])
        vals = [ref / statistics.median(row[c]) if row[c] and not any(x != x for x in row[c])
                else float("nan") for c in RATIO_COLS]
        ratio_lines.append(
            "| " + row["N"] + " | " + " | ".join("n/a" if v != v else f"{v:.2f}x" for v in vals)
            + " |"
        )
    return [
        f"ns per pair collision, median [min, max] of {stored['repeats']} interleaved repeats, "
        f"each on {stored['work']:.2g} collisions (pure gas, r = 0.5, c and S; initial draw and "
        "compilation excluded; \"2 members\": the same total work split over two members, "
        "one per core):",
        "",
        *table(rows),
        "",
        "Speed relative to the numba loop (its median time over each entry's; > 1 is faster):",
        "",
        *ratio_lines,
        "",
        "| dtype | method | state bytes / particle | particles per GiB |",
        "|---|---|---|---|",
        *[f"| {d} | {m} | {b:.1f} | {p:,} |" for d, m, b, p in stored["memory"]],
    ]


def note(stored):
    return (f"devices {stored['devices']}, ensembles {stored['ensembles']}, float64; "
            + load_note(stored["run"])
            + " (a shared machine slows every column alike); raw results (every repeat of "
            "every entry) in benchmarks/collisions.json (`--from-json` rebuilds this block)")


def block(stored):
    """The generated block (markers included) for the stored json ``stored`` (the
    default-route block for a json of ``--default-route``)."""
    if stored.get("default_route"):
        return stored_block(DEFAULT_NAME, stored["run"], load_note(stored["run"])
                            + "; raw results (every repeat of every entry) in "
                            "benchmarks/collisions_default.json (`--from-json` rebuilds this "
                            "block)", render_default(stored))
    return stored_block(NAME, stored["run"], note(stored), render(stored))


def main_gpu(args, argv):
    import jax

    from superstat.scenes import PureGas

    out = args.out or os.path.join(HERE, "collisions_gpu.md")
    backend = jax.default_backend()
    present = backend != "cpu"
    if not present:
        print(f"No accelerator present: JAX's default backend is {backend!r} "
              f"({jax.devices()[0].device_kind}); nothing timed.", flush=True)
        if not args.quick:
            return 0
        print("--quick: running the same code on the CPU at N = 2^10, 2^12 (a smoke test, "
              "not accelerator figures).", flush=True)
    sizes = args.sizes or ([10, 12] if not present else [20, 22, 24, 26])
    scene = PureGas(r=0.5)
    load_before = os.getloadavg()
    rows = []
    for lg in sizes:
        n = 2**lg
        work = max(args.work, 4.0 * n)  # at least 8 units of t: the loop, not the fixed costs
        entries = {}
        for dtype in ("float32", "float64"):
            entries[f"batch f=0.02 {dtype}"] = ns_driver(scene, n, "batch", 0.02, 1, work, dtype)
            entries[f"exact {dtype}"] = ns_driver(scene, n, "exact", None, 1, work, dtype)
        row = {"N": f"2^{lg}", **interleaved(entries, args.repeats)}
        rows.append(row)
        print({k: v if k == "N" else [round(x, 2) for x in v] for k, v in row.items()}, flush=True)
    load_after = os.getloadavg()
    dev = jax.devices()[0]
    cmd = "python benchmarks/bench_collisions.py " + " ".join(
        argv if argv is not None else sys.argv[1:]
    )
    rate = [
        f"| {row['N']} | " + " | ".join(
            f"{1e9 / statistics.median(row[c]):.3g}" for c in list(row)[1:]
        ) + " |"
        for row in rows
    ]
    text = [
        f"Command: `{cmd.strip()}`. Device: {dev.platform} {dev.device_kind} "
        f"({'accelerator' if present else 'NO ACCELERATOR: CPU smoke run, not GPU figures'}), "
        f"jax {jax.__version__}. Host load average (1 min) {load_before[0]:.1f} before, "
        f"{load_after[0]:.1f} after.",
        "",
        f"ns per pair collision, median [min, max] of {args.repeats} interleaved repeats, each on "
        f"max({args.work:.2g}, 4 N) collisions (pure gas, r = 0.5, c and S, one member; "
        "compilation excluded):",
        "",
        *table(rows),
        "",
        "Pair collisions per second (from the medians):",
        "",
        "| N | " + " | ".join(list(rows[0])[1:]) + " |",
        "|" + "---|" * len(rows[0]),
        *rate,
        "",
    ]
    write_block(out, GPU_BEGIN, GPU_END, text)
    print("\n".join(text))
    return 0


if __name__ == "__main__":
    sys.exit(main())
