"""Beck's Langevin equation with chi-square beta: recover n from the time series.

Eq. (7) of the seed with a fluctuating inverse temperature beta, redrawn from
the chi-square law Eq. (10) (n degrees of freedom, mean beta0) on a time scale
tau much longer than the relaxation time 1/gamma (``superstat.langevin``).
The superstatistical analysis of one tagged particle's velocity series
(``superstat.inference.analyze_series``: local-kurtosis time scale T,
window sums of squares with each window's beta integrated out, effective
degrees of freedom for the within-window Ornstein-Uhlenbeck correlations,
a composite-likelihood weight for windows that share a beta, Bayesian fits
of chi-square / inverse-chi-square / log-normal and their LOO comparison;
docs/theory.md §7.2-§7.4) should prefer the chi-square class; the coverage of
its interval for n is measured in benchmarks/calibration_timeseries.md.

Run: ``python examples/langevin_superstat.py [--json out.json]``.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from superstat.reporting import integer, interval_line, number, parser, setup, write_json


def main(argv=None) -> dict:
    p = parser(__doc__)
    positive = number(0.0, None, lo_open=True)
    p.add_argument("--n", type=positive, default=3.0)
    p.add_argument("--beta0", type=positive, default=1.0)
    p.add_argument("--gamma-tau", type=positive, default=200.0, help="tau in units of 1/gamma")
    p.add_argument("--dt", type=positive, default=0.1, help="time step, units of 1/gamma")
    p.add_argument("--steps", type=integer(1), default=400_000)
    p.add_argument("--samples", type=integer(1), default=1000)
    p.add_argument("--warmup", type=integer(1), default=500, help="NUTS warm-up (--method nuts)")
    p.add_argument("--method", choices=["grid", "nuts"], default="grid",
                   help="grid quadrature (seconds) or NUTS with PSIS-LOO (minutes)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", default=None)
    args = p.parse_args(argv)

    import jax

    from superstat.inference import analyze_series
    from superstat.langevin import BeckChiSquare, simulate_langevin

    setup()
    t0 = time.perf_counter()
    run = simulate_langevin(
        jax.random.PRNGKey(args.seed),
        BeckChiSquare(n=args.n, beta0=args.beta0, tau=args.gamma_tau),
        gamma=1.0,
        dt=args.dt,
        n_steps=args.steps,
        n_paths=1,
    )
    u = np.asarray(run.v)[0]
    kw = {"num_warmup": args.warmup} if args.method == "nuts" else {}
    res = analyze_series(u, seed=args.seed, num_samples=args.samples, method=args.method, **kw)
    out = {
        "n_chi2": res.n,
        "T_samples": res.T,
        "n_windows": int(res.sums.size),
        "best_class": res.best,
        "verdict": res.verdict,
        "elpd": res.elpd,
        "loo_weights": res.loo_weights,
        "analysis": res.to_dict(),
        "runtime_s": time.perf_counter() - t0,
        "scene": {"n": args.n, "beta0": args.beta0, "gamma_tau": args.gamma_tau, "dt": args.dt},
        "settings": {"steps": args.steps, "samples": args.samples, "method": args.method},
    }
    print(f"T = {res.T:.1f} samples ({res.T * args.dt:.1f}/gamma), {res.sums.size} windows")
    print(res.table())
    print(f"n (chi-square): {interval_line(res.n, 3)}; true n = {args.n}; verdict: {res.verdict}")
    print(f"runtime {out['runtime_s']:.1f} s")
    write_json(args.json, out)
    return out


if __name__ == "__main__":
    main(sys.argv[1:])
