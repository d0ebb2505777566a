"""Speed and memory of the collision Monte Carlo against its peers.

Nanoseconds per pair collision (t counts collisions per particle, so N/2 of
them per unit t) for the pure gas at r = 0.5, velocities and S tracked:

* superstat, method="batch" at several f, and method="exact" (the driver
  ``superstat.collisions.driver.advance`` that ``simulate`` runs, on states from
  ``superstat.collisions.init``);
* a dedicated one-species JAX kernel (the same batch step with no driver, no
  species code, no renormalisation) -- the pure-gas scene must run as fast;
* (a) plain NumPy batch scheme, (b) numba sequential exact loop (one core).

Every entry is timed on the same work, ``--work`` collisions (default and
minimum 2e7; rounded to whole steps of K pairs), from an initial state drawn
before the clock starts (the draw is excluded for every entry, as is
compilation: each configuration runs once first). Each entry is repeated
``--repeats`` times (at least 3); the table gives the median ns per collision
and the range [min, max] of the repeats. The table and the memory table are
written between ``<!-- BEGIN bench_collisions -->`` and
``<!-- END bench_collisions -->`` in benchmarks/collisions.md (``--out``), with
the command and machine load inside the block.

    python benchmarks/bench_collisions.py            # N = 2^16, 2^20, 2^22
    python benchmarks/bench_collisions.py --quick    # N = 2^12, 2^16 (work 2e6: a smoke run)
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time

BEGIN, END = "<!-- BEGIN bench_collisions -->", "<!-- END bench_collisions -->"
MIN_WORK = 2e7


def main(argv=None):
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--quick", action="store_true", help="small sizes only")
    ap.add_argument("--sizes", type=int, nargs="*", help="log2 N values")
    ap.add_argument("--devices", type=int, default=1, help="host devices (ensemble sharding)")
    ap.add_argument("--ensembles", type=int, default=1)
    ap.add_argument("--work", type=float, default=MIN_WORK, help="collisions per timed run (>= 2e7)")
    ap.add_argument("--repeats", type=int, default=3, help="timed repeats per entry (>= 3)")
    ap.add_argument(
        "--out",
        default=os.path.join(os.path.dirname(__file__), "collisions.md"),
        help="markdown file; the tables replace the text between the BEGIN/END markers",
    )
    args = ap.parse_args(argv)
    if args.quick and args.work == MIN_WORK:
        args.work = 2e6
    if not args.quick and args.work < MIN_WORK:
        ap.error("--work must be >= 2e7 collisions (shorter runs time fixed costs, not the loop)")
    if args.repeats < 3:
        ap.error("--repeats must be >= 3")
    if args.devices > 1:
        os.environ["XLA_FLAGS"] = f"--xla_force_host_platform_device_count={args.devices}"
    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

    import jax
    import jax.numpy as jnp
    import numpy as np

    jax.config.update("jax_enable_x64", True)
    from benchmarks.peers import numba_exact, numpy_batch
    from superstat.collisions import init, make_config
    from superstat.collisions.driver import advance
    from superstat.collisions.feistel import feistel_indices
    from superstat.scenes import PureGas

    sizes = args.sizes or ([12, 16] if args.quick else [16, 20, 22])
    scene = PureGas(r=0.5)
    e = args.ensembles
    load_before = os.getloadavg()
    rows = []

    def repeat(run_once):
        """ns per collision of ``args.repeats`` timed calls of ``run_once() -> collisions``."""
        out = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            nc = run_once()
            out.append((time.perf_counter() - t0) / nc * 1e9)
        return out

    def ns_driver(n, method, f):
        cfg = make_config(scene, n_particles=n, method=method, fraction=f, observe=("S",))
        scene_j = jax.tree_util.tree_map(lambda v: jnp.asarray(v, cfg.dtype), scene)
        keys = jax.random.split(jax.random.key(1), e)
        states = jax.block_until_ready(jax.vmap(lambda k: init(k, scene_j, cfg))(keys))
        per_coll = cfg.n_pairs if method == "batch" else 1  # collisions per unit of the counter
        units = max(1, round(args.work / e / per_coll))
        big = cfg.units_per_block

        def go(u):
            out = advance(states, keys, scene_j, np.int32(u // big), np.int32(u % big), cfg=cfg)
            jax.block_until_ready(out)

        go(min(units, big + 1))  # compile

        def once():
            go(units)
            return e * units * per_coll

        return repeat(once)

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
            loop(x, jax.random.key(2), steps).block_until_ready()
            return steps * k

        return repeat(once)

    def ns_numpy(n, f):
        k = int(f * n / 2)
        steps = max(1, round(args.work / k))
        rng = np.random.default_rng(0)
        c0, s0 = rng.standard_normal(n), np.ones(n)

        def once():
            c, s = c0.copy(), s0.copy()  # O(N) copy, negligible against 2e7 collisions
            t0 = time.perf_counter()
            *_, nc = numpy_batch.loop_numpy_batch(c, s, 0.5, k, steps, rng)
            return nc, time.perf_counter() - t0

        return repeat_inner(once)

    def ns_numba(n):
        numba_exact.warm_up()
        n_coll = round(args.work)
        rng = np.random.default_rng(0)
        c0, s0 = rng.standard_normal(n), np.ones(n)

        def once():
            c, s = c0.copy(), s0.copy()
            t0 = time.perf_counter()
            numba_exact.loop_numba_exact(c, s, 0.5, n_coll)
            return n_coll, time.perf_counter() - t0

        return repeat_inner(once)

    def repeat_inner(once):
        out = []
        for _ in range(args.repeats):
            nc, dt = once()
            out.append(dt / nc * 1e9)
        return out

    for lg in sizes:
        n = 2**lg
        row = {"N": f"2^{lg}"}
        for f in (0.02, 0.1, 0.5):
            row[f"batch f={f}"] = ns_driver(n, "batch", f)
        row["dedicated kernel f=0.02"] = ns_dedicated(n, 0.02)
        row["exact"] = ns_driver(n, "exact", None)
        row["numpy batch f=0.02"] = ns_numpy(n, 0.02)
        try:
            row["numba exact (1 core)"] = ns_numba(n)
        except RuntimeError:
            row["numba exact (1 core)"] = [float("nan")] * args.repeats
        rows.append(row)
        print({k: v if k == "N" else [round(x, 1) for x in v] for k, v in row.items()}, flush=True)
    load_after = os.getloadavg()

    # memory: bytes of the state per particle
    mem = []
    for dtype in ("float64", "float32"):
        for method in ("batch", "exact"):
            cfg = make_config(scene, n_particles=2**16, method=method, dtype=dtype, observe=("S",))
            st = init(jax.random.key(0), scene, cfg)
            b = sum(a.nbytes for a in jax.tree_util.tree_leaves(st)) / 2**16
            mem.append((dtype, method, b, int(2**30 / b)))

    def cell(v):
        if any(x != x for x in v):
            return "n/a"
        return f"{statistics.median(v):.1f} [{min(v):.1f}, {max(v):.1f}]"

    cols = list(rows[0])
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for row in rows:
        lines.append("| " + " | ".join([row["N"]] + [cell(row[c]) for c in cols[1:]]) + " |")
    cmd = "python benchmarks/bench_collisions.py " + " ".join(
        argv if argv is not None else sys.argv[1:]
    )
    text = [
        f"Command: `{cmd.strip()}`. Machine: {platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} cores, jax {jax.__version__}, devices {len(jax.devices())}, "
        f"ensembles {e}, float64. Load average (1 min) {load_before[0]:.1f} before, "
        f"{load_after[0]:.1f} after: the cores were shared with other jobs unless both are "
        "below 1, which slows every column alike.",
        "",
        f"ns per pair collision, median [min, max] of {args.repeats} repeats, each on "
        f"{args.work:.2g} collisions (pure gas, r = 0.5, c and S; initial draw and "
        "compilation excluded):",
        "",
        *lines,
        "",
        "| dtype | method | state bytes / particle | particles per GiB |",
        "|---|---|---|---|",
        *[f"| {d} | {m} | {b:.1f} | {p:,} |" for d, m, b, p in mem],
        "",
    ]
    block = BEGIN + "\n" + "\n".join(text) + "\n" + END
    old = open(args.out).read() if os.path.exists(args.out) else ""
    if BEGIN in old and END in old:
        new = old[: old.index(BEGIN)] + block + old[old.index(END) + len(END) :]
    else:
        new = old + "\n" + block + "\n"
    with open(args.out, "w") as fh:
        fh.write(new)
    print("\n".join(text))


if __name__ == "__main__":
    main()
