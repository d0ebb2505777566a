"""Speed and memory of the collision Monte Carlo against its peers.

Collisions per second (pair collisions; t counts collisions per particle, so
N/2 of them per unit t) for the pure gas at r = 0.5, velocities and S tracked:

* superstat, method="batch" at several f, and method="exact";
* a dedicated one-species JAX kernel (the same batch step with no driver, no
  species code) -- the pure-gas scene must run as fast;
* (a) plain NumPy batch scheme, (b) numba sequential exact loop (one core).

Compilation is excluded (each configuration is run once first). Writes a
markdown table into benchmarks/collisions.md (between the markers
``<!-- bench:start -->`` and ``<!-- bench:end -->``) and prints it.

    python benchmarks/bench_collisions.py            # N = 2^16, 2^20, 2^22
    python benchmarks/bench_collisions.py --quick    # N = 2^12, 2^16
    python benchmarks/bench_collisions.py --devices 2 --ensembles 2   # two host devices
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time


def main(argv=None):
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--quick", action="store_true", help="small sizes only")
    ap.add_argument("--sizes", type=int, nargs="*", help="log2 N values")
    ap.add_argument("--devices", type=int, default=1, help="host devices (ensemble sharding)")
    ap.add_argument("--ensembles", type=int, default=1)
    ap.add_argument("--work", type=float, default=2e7, help="collisions per timed run")
    ap.add_argument(
        "--out",
        default=os.path.join(os.path.dirname(__file__), "collisions.md"),
        help="markdown file; the table replaces the text between the bench markers",
    )
    args = ap.parse_args(argv)
    if args.devices > 1:
        os.environ["XLA_FLAGS"] = f"--xla_force_host_platform_device_count={args.devices}"
    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

    import jax
    import jax.numpy as jnp

    jax.config.update("jax_enable_x64", True)
    from benchmarks.peers import numba_exact, numpy_batch
    from superstat.collisions import init, make_config, simulate
    from superstat.collisions.feistel import feistel_indices
    from superstat.scenes import PureGas

    sizes = args.sizes or ([12, 16] if args.quick else [16, 20, 22])
    scene = PureGas(r=0.5)
    e = args.ensembles
    rows = []

    def timed(fn):
        t0 = time.perf_counter()
        out = fn()
        jax.block_until_ready(out)
        return time.perf_counter() - t0, out

    def rate_simulate(n, method, f):
        work_t = max(0.5, args.work / (n / 2) / e)
        kw = dict(n_particles=n, n_ensembles=e, method=method, fraction=f, observe=("S",))
        simulate(jax.random.key(0), scene, times=[0.0, 0.1], **kw)  # compile
        dt, run = timed(lambda: simulate(jax.random.key(1), scene, times=[0.0, work_t], **kw).S)
        return e * (n / 2) * work_t / dt

    def rate_dedicated(n, f):
        cfg = make_config(scene, n_particles=n, fraction=f, observe=("S",))
        k = cfg.n_pairs
        eps = 0.75
        steps = max(10, int(args.work / k))
        x = init(jax.random.key(0), scene, cfg).x

        @jax.jit
        def loop(x, key):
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

        loop(x, jax.random.key(1)).block_until_ready()
        dt, _ = timed(lambda: loop(x, jax.random.key(2)))
        return steps * k / dt

    def rate_numpy(n, f):
        t = max(0.05, min(2.0, 2e6 / (n / 2)))
        t0 = time.perf_counter()
        *_, nc = numpy_batch.run_numpy_batch(n, 0.5, t, f)
        return nc / (time.perf_counter() - t0)

    def rate_numba(n):
        numba_exact.warm_up()
        t = max(0.5, args.work / (n / 2))
        t0 = time.perf_counter()
        *_, nc = numba_exact.run_numba_exact(n, 0.5, t)
        return nc / (time.perf_counter() - t0)

    for lg in sizes:
        n = 2**lg
        row = {"N": f"2^{lg}"}
        for f in (0.02, 0.1, 0.5):
            row[f"batch f={f}"] = rate_simulate(n, "batch", f)
        row["dedicated kernel f=0.02"] = rate_dedicated(n, 0.02)
        row["exact"] = rate_simulate(n, "exact", None)
        row["numpy batch f=0.02"] = rate_numpy(n, 0.02)
        try:
            row["numba exact (1 core)"] = rate_numba(n)
        except RuntimeError:
            row["numba exact (1 core)"] = float("nan")
        rows.append(row)
        print(row, flush=True)

    # memory: bytes of the state per particle
    mem = []
    for dtype in ("float64", "float32"):
        for method in ("batch", "exact"):
            cfg = make_config(scene, n_particles=2**16, method=method, dtype=dtype, observe=("S",))
            st = init(jax.random.key(0), scene, cfg)
            b = sum(a.nbytes for a in jax.tree_util.tree_leaves(st)) / 2**16
            mem.append((dtype, method, b, int(2**30 / b)))

    cols = list(rows[0])
    lines = [
        "| " + " | ".join(cols) + " |",
        "|" + "---|" * len(cols),
    ]
    for row in rows:
        lines.append(
            "| " + " | ".join([row["N"]] + [f"{row[c] / 1e6:.2f}" for c in cols[1:]]) + " |"
        )
    cmd = "python benchmarks/bench_collisions.py " + " ".join(
        argv if argv is not None else sys.argv[1:]
    )
    text = [
        f"Command: `{cmd.strip()}`; {platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} cores, jax {jax.__version__}, devices {len(jax.devices())}, "
        f"ensembles {e}. Million pair collisions per second (pure gas, r = 0.5, c and S, float64).",
        "",
        *lines,
        "",
        "| dtype | method | state bytes / particle | particles per GiB |",
        "|---|---|---|---|",
        *[f"| {d} | {m} | {b:.1f} | {p:,} |" for d, m, b, p in mem],
        "",
    ]
    start, end = "<!-- bench:start -->", "<!-- bench:end -->"
    block = start + "\n" + "\n".join(text) + "\n" + end
    old = open(args.out).read() if os.path.exists(args.out) else ""
    if start in old and end in old:
        new = old[: old.index(start)] + block + old[old.index(end) + len(end) :]
    else:
        new = old + "\n" + block + "\n"
    with open(args.out, "w") as fh:
        fh.write(new)
    print("\n".join(text))


if __name__ == "__main__":
    main()
