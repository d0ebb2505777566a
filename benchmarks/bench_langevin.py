"""Speed and accuracy of the Langevin engine (superstat.langevin).

One command writes the markdown tables to benchmarks/langevin.md, between
generated markers, and keeps the raw results beside them in
benchmarks/langevin.json:

    python benchmarks/bench_langevin.py            # add --quick for a smoke run
    python benchmarks/bench_langevin.py --from-json benchmarks/langevin.json   # table only

1. Particle-steps per second on the same Ornstein-Uhlenbeck problem
   (gamma = 1, T = 1, dt = 0.01, paths x steps): the engine (exact step and
   Euler-Maruyama), a hand-written ``lax.scan`` Euler-Maruyama, a plain NumPy
   loop, and diffrax (Euler + UnsafeBrownianPath; batched state and vmapped
   paths) when diffrax is installed (``pip install superstat[bench]``).
2. Error versus cost: bias of the stationary <v^2> for the exact step and
   Euler-Maruyama at several dt (the exact step driven by the same normals is the
   control variate).
3. The stationary law versus gamma*tau (chi-square source, n = 3, beta0 = 3):
   Kolmogorov-Smirnov distance to the superstatistical marginal, Eq. (12).
4. Appendix A: Euler-Maruyama bias of <x^2> against the discrete-time value.
5. Self-consistent source: flatness of the ensemble from Gaussian and
   Student-t starts.

Timings are best-of-3 wall-clock times of compiled calls (compilation excluded).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np
import scipy.stats as st

jax.config.update("jax_enable_x64", True)
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from superstat.langevin import (  # noqa: E402
    BeckChiSquare,
    EulerMaruyama,
    ExactOU,
    FixedBeta,
    MultiplicativeNoise,
    SelfConsistent,
    simulate_langevin,
    simulate_multiplicative,
)


def best_of(fn, reps=3):
    fn()  # compile / warm up
    ts = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return min(ts)


def throughput(n_paths, n_steps, dtype):
    gamma, dt, T = 1.0, 0.01, 1.0
    rows = []
    key = jax.random.key(0)
    for name, integ in (("engine, ExactOU", ExactOU()), ("engine, EulerMaruyama", EulerMaruyama())):
        def run(integ=integ):
            r = simulate_langevin(key, FixedBeta(1 / T), gamma=gamma, dt=dt, n_steps=n_steps,
                                  n_paths=n_paths, save_every=n_steps, integrator=integ,
                                  v0=0.0, dtype=dtype)
            return r.v
        rows.append((name, best_of(run)))

    def run_rbg():
        k = jax.random.key(0, impl="unsafe_rbg")
        return simulate_langevin(k, FixedBeta(1 / T), gamma=gamma, dt=dt, n_steps=n_steps,
                                 n_paths=n_paths, save_every=n_steps, v0=0.0, dtype=dtype).v

    rows.append(("engine, ExactOU, key impl unsafe_rbg", best_of(run_rbg)))

    @jax.jit
    def scan_em(key):
        def body(v, k):
            z = jax.random.normal(k, v.shape, v.dtype)
            return v - gamma * dt * v + jnp.sqrt(2 * gamma * T * dt) * z, None
        v0 = jnp.zeros((n_paths,), dtype)
        v, _ = jax.lax.scan(body, v0, jax.random.split(key, n_steps))
        return v

    rows.append(("plain lax.scan Euler-Maruyama",
                 best_of(lambda: scan_em(key).block_until_ready())))

    def numpy_loop():
        rng = np.random.default_rng(0)
        v = np.zeros(n_paths, dtype)
        s = np.sqrt(2 * gamma * T * dt)
        for _ in range(n_steps):
            v = v - gamma * dt * v + s * rng.standard_normal(n_paths).astype(dtype)
        return v

    rows.append(("plain NumPy loop (vectorised over paths)", best_of(numpy_loop, reps=1)))
    try:
        import diffrax
        import lineax
    except ImportError:
        diffrax = None
    if diffrax is not None:
        t1 = n_steps * dt

        def solve_one(key, y0):
            bm = diffrax.UnsafeBrownianPath(shape=y0.shape, key=key)
            drift = diffrax.ODETerm(lambda t, y, a: -gamma * y)
            diff = diffrax.ControlTerm(
                lambda t, y, a: lineax.DiagonalLinearOperator(
                    jnp.full(y.shape, jnp.sqrt(2 * gamma * T), y.dtype)), bm)
            sol = diffrax.diffeqsolve(diffrax.MultiTerm(drift, diff), diffrax.Euler(), 0.0, t1,
                                      dt, y0, saveat=diffrax.SaveAt(t1=True),
                                      max_steps=n_steps + 2, adjoint=diffrax.ForwardMode())
            return sol.ys

        batched = jax.jit(lambda k: solve_one(k, jnp.zeros((n_paths,), dtype)))
        vmapped = jax.jit(lambda k: jax.vmap(solve_one)(jax.random.split(k, n_paths),
                                                        jnp.zeros((n_paths, 1), dtype)))
        rows.append(("diffrax Euler + UnsafeBrownianPath, batched state",
                     best_of(lambda: batched(key).block_until_ready())))
        rows.append(("diffrax Euler + UnsafeBrownianPath, vmapped paths",
                     best_of(lambda: vmapped(key).block_until_ready())))
    return [(name, t, n_paths * n_steps / t) for name, t in rows]


def error_vs_cost(n_paths, dts):
    out = []
    key = jax.random.key(3)
    for dt in dts:
        kw = dict(gamma=1.0, dt=float(dt), n_steps=400, n_paths=n_paths, save_every=400)
        em = simulate_langevin(key, FixedBeta(1.0), integrator=EulerMaruyama(), **kw)
        ex = simulate_langevin(key, FixedBeta(1.0), integrator=ExactOU(), **kw)
        d = em.v[:, -1] ** 2 - ex.v[:, -1] ** 2
        ex_bias = ex.v[:, -1] ** 2 - 1
        t_ex = best_of(lambda kw=kw: simulate_langevin(key, FixedBeta(1.0), **kw).v, reps=2)
        t_em = best_of(lambda kw=kw: simulate_langevin(key, FixedBeta(1.0),
                                                       integrator=EulerMaruyama(), **kw).v,
                       reps=2)
        out.append(dict(dt=dt, em_bias=d.mean(), em_se=d.std() / np.sqrt(n_paths),
                        em_theory=dt / (2 - dt), ex_bias=ex_bias.mean(),
                        ex_se=ex_bias.std() / np.sqrt(n_paths),
                        t_ex=t_ex / (400 * n_paths) * 1e9, t_em=t_em / (400 * n_paths) * 1e9))
    return out


def gamma_tau_bias(n_paths, gts):
    ref = st.t(df=3, scale=1 / np.sqrt(3.0))
    out = []
    for gt in gts:
        tau = gt
        dt = min(1.0, tau / 20)
        t_end = max(10 * tau, 20.0)
        n = int(round(t_end / dt))
        run = simulate_langevin(jax.random.key(11), BeckChiSquare(3.0, 3.0, tau), gamma=1.0,
                                dt=dt, n_steps=n, n_paths=n_paths, save_every=n, v0=0.0)
        v = run.v[:, -1]
        ks = st.kstest(v, ref.cdf)
        out.append(dict(gt=gt, dt=dt, t_end=t_end, D=ks.statistic, p=ks.pvalue,
                        tail=np.mean(np.abs(v) > 2), tail_ref=2 * ref.sf(2.0),
                        crit=np.sqrt(-np.log(1e-4 / 2) / (2 * n_paths))))
    return out


def appendix_a_bias(n_paths, dts):
    out = []
    for dt in dts:
        n = int(round(20 / dt))
        run = simulate_multiplicative(jax.random.key(22), MultiplicativeNoise(1.0, 1.0, 0.5),
                                      dt=dt, n_steps=n, n_paths=n_paths, save_every=n)
        m = np.mean(run.x[:, -1] ** 2)
        out.append(dict(dt=dt, m=m, se=np.sqrt((4 - 4 / 9) / n_paths), disc=1 / (1.5 - dt)))
    return out


def self_consistent(n_paths, tau=200.0):
    rng = np.random.default_rng(5)
    starts = {"Gaussian": rng.standard_normal(n_paths),
              "Student-t, Eq. (2) (n = 3)": rng.standard_t(3, n_paths)}
    out = []
    for name, v0 in starts.items():
        v0 = v0 / np.sqrt(np.mean(v0**2))
        run = simulate_langevin(jax.random.key(6), SelfConsistent(tau=tau), gamma=1.0, dt=2.0,
                                n_steps=400, n_paths=n_paths, save_every=50, v0=v0)
        for k, t in enumerate(run.times):
            a = np.sort(np.abs(run.v[:, k]))
            med = np.median(a)
            top = a[-(n_paths // 100):]  # Hill estimate of the tail exponent, top 1%
            hill = 1 / np.mean(np.log(top / a[-(n_paths // 100) - 1]))
            out.append(dict(start=name, t=t / tau, tail10=np.mean(a > 10 * med),
                            tail30=np.mean(a > 30 * med), hill=hill))
    return out


HERE = os.path.dirname(os.path.abspath(__file__))
TITLE = "# Langevin engine: speed and accuracy\n"


def measure(quick: bool) -> dict:
    """Every measurement of the benchmark, as plain numbers (the json kept beside the table)."""
    res = {"quick": quick, "throughput": []}
    for n_paths, n_steps in ((1000, 1000),) if quick else ((1000, 1000), (10000, 1000)):
        for dtype in ("float64", "float32"):
            rows = throughput(n_paths, n_steps, dtype)
            res["throughput"].append({"n_paths": n_paths, "n_steps": n_steps, "dtype": dtype,
                                      "rows": [[n, float(t), float(r)] for n, t, r in rows]})
            print(res["throughput"][-1], flush=True)
    res["error_vs_cost"] = error_vs_cost(4000 if quick else 40000, [0.4, 0.2, 0.1, 0.05, 0.025])
    res["gamma_tau"] = gamma_tau_bias(5000 if quick else 20000, [0.1, 1.0, 10.0, 100.0])
    res["gamma_tau_paths"] = 5000 if quick else 20000
    res["appendix_a"] = appendix_a_bias(20000 if quick else 80000, [0.2, 0.1, 0.05, 0.01])
    res["self_consistent"] = self_consistent(4000 if quick else 40000)
    return res


def render(res: dict) -> list:
    """The markdown lines of the generated block, from :func:`measure`'s results alone."""
    lines = []
    for blk in res["throughput"]:
        lines += [f"## OU throughput, {blk['n_paths']} paths x {blk['n_steps']} steps, "
                  f"{blk['dtype']}", "",
                  "| method | time (s) | particle-steps/s |", "|---|---:|---:|"]
        lines += [f"| {n} | {t:.4f} | {r:.3g} |" for n, t, r in blk["rows"]]
        lines.append("")
    ec = res["error_vs_cost"]
    lines += ["## Error versus cost (stationary <v^2> - 1, T = 1, gamma = 1, 400 steps)", "",
              "| dt | EM bias | EM theory dt/(2-dt) | exact-step bias | ns/particle-step exact | "
              "ns/particle-step EM |", "|---:|---:|---:|---:|---:|---:|"]
    lines += [f"| {r['dt']} | {r['em_bias']:.4f} +- {r['em_se']:.4f} | {r['em_theory']:.4f} | "
              f"{r['ex_bias']:.4f} +- {r['ex_se']:.4f} | {r['t_ex']:.1f} | {r['t_em']:.1f} |"
              for r in ec]
    slope = np.polyfit(np.log([r["dt"] for r in ec]), np.log([r["em_bias"] for r in ec]), 1)[0]
    lines += ["", f"EM weak order (log-log slope of the bias): {slope:.3f}.", ""]
    gtb = res["gamma_tau"]
    lines += ["## Stationary law versus gamma*tau (chi-square source n = 3, beta0 = 3)", "",
              "KS distance D of the velocities at t_end (one per path, from v = 0) to the "
              "Student-t marginal, Eq. (12); D_crit is the 1e-4 KS critical value.", "",
              "| gamma*tau | dt | t_end | D | p | D_crit | P(abs(v)>2) | exact |",
              "|---:|---:|---:|---:|---:|---:|---:|---:|"]
    lines += [f"| {r['gt']} | {r['dt']} | {r['t_end']} | {r['D']:.4f} | {r['p']:.2g} | "
              f"{r['crit']:.4f} | {r['tail']:.4f} | {r['tail_ref']:.4f} |" for r in gtb]
    lines.append("")
    aa = res["appendix_a"]
    lines += ["## Appendix A, Ito Euler-Maruyama (gamma = 1, a = 1, b = 0.5; exact <x^2> = 2/3)",
              "", "| dt | <x^2> measured | discrete-time value 1/(1.5 - dt) |", "|---:|---:|---:|"]
    lines += [f"| {r['dt']} | {r['m']:.4f} +- {r['se']:.4f} | {r['disc']:.4f} |" for r in aa]
    lines.append("")
    sc = res["self_consistent"]
    lines += ["## Self-consistent source (normalised, gamma*tau = 200)", "",
              "Tail fractions in units of the median |v| and a Hill estimate of the tail "
              "exponent alpha (P(|v| > x) ~ x^-alpha; top 1% of |v|). For reference: Gaussian "
              "P(>10 med) = 2e-11; Student-t n = 3 P(>10 med) = 4.6e-3, P(>30 med) = 1.8e-4, "
              "alpha = 3. For a finite flatness the map gives k -> 3k/2 + 9/2, so no "
              "finite-flatness law (the Gaussian included) is a fixed point; a power-law tail "
              "keeps its exponent, Eq. (16)-(18).",
              "", "| start | t/tau | P(abs(v) > 10 median) | P(abs(v) > 30 median) | Hill alpha |",
              "|---|---:|---:|---:|---:|"]
    lines += [f"| {r['start']} | {r['t']:.2f} | {r['tail10']:.2e} | {r['tail30']:.2e} | "
              f"{r['hill']:.2f} |" for r in sc]
    # what the tables say, read from the same results
    within = [r["ex_bias"] for r in ec if abs(r["ex_bias"]) <= 3 * r["ex_se"]]
    near = [r["gt"] for r in gtb if r["D"] < r["crit"]]
    far = [r["gt"] for r in gtb if r["D"] >= r["crit"]]
    lines += ["", "What the tables show:", "",
              f"- Exact step: the bias is within 3 standard errors of zero at {len(within)} of "
              f"{len(ec)} values of dt. Euler-Maruyama: bias dt/(2 - dt) at gamma = 1 (weak "
              "order 1).",
              f"- gamma*tau: D below D_crit (indistinguishable from Eq. (12) with "
              f"{res['gamma_tau_paths']} samples) at gamma*tau = "
              f"{', '.join(f'{g:g}' for g in near) or 'none'}; rejected at "
              f"{', '.join(f'{g:g}' for g in far) or 'none'} (the velocity averages over "
              "many temperatures and the law moves towards a Gaussian).",
              "- Timings are from the machine named above; on a shared machine they are only "
              "indicative."]
    return lines


NOTE = "raw results in benchmarks/langevin.json (`--from-json` rebuilds this block)"


def block(stored: dict) -> str:
    """The generated block (markers included) for the stored json ``stored``."""
    sys.path.insert(0, HERE)
    from _blocks import generated_body

    cmd = "python benchmarks/bench_langevin.py" + "".join(" " + a for a in stored["argv"])
    return generated_body("bench_langevin", cmd, NOTE, stored["machine"],
                          render(stored["results"]))


def write(stored: dict, out: str) -> None:
    """Write the generated block of ``out`` from the stored results."""
    sys.path.insert(0, HERE)
    from _blocks import replace_block

    name = "bench_langevin"
    replace_block(out, f"<!-- BEGIN {name} -->", f"<!-- END {name} -->", block(stored), TITLE)


def main(argv=None):
    p = argparse.ArgumentParser(description="Langevin engine benchmarks")
    p.add_argument("--quick", action="store_true", help="small sizes (smoke run)")
    p.add_argument("--out", default=os.path.join(HERE, "langevin.md"))
    p.add_argument("--json", default=os.path.join(HERE, "langevin.json"),
                   help="raw results, written beside the table ('' for none)")
    p.add_argument("--from-json", default=None, metavar="PATH",
                   help="rebuild the block from stored results (no measurement)")
    args = p.parse_args(argv)
    if args.from_json:
        with open(args.from_json) as fh:
            write(json.load(fh), args.out)
        return
    sys.path.insert(0, HERE)
    from _blocks import command_and_machine

    given = sys.argv[1:] if argv is None else list(argv)
    res = json.loads(json.dumps(measure(args.quick), default=float))
    stored = {"argv": given, "machine": command_and_machine("bench_langevin.py", given)[1],
              "results": res}
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(stored, fh, indent=1)
    write(stored, args.out)
    print("\n".join(render(res)))


if __name__ == "__main__":
    main()
