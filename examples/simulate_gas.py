"""Simulate a cooling inelastic Maxwell gas and compare with Eq. (2).

Direct simulation of seed Eq. (1) (one species, restitution r; every particle
collides at rate 1, t counts collisions per particle) from Gaussian initial
velocities. The scaled velocities c = v / v0(t) approach the homogeneous
cooling state, Eq. (2): P(c) = (2/pi) (1 + c^2)^-2 (Baldassarri, Marconi &
Puglisi 2002; Ernst & Brito 2002), and beta = 1/S, the inverse of each
particle's conditional variance, approaches chi-square with 3 degrees of
freedom (docs/theory.md §2.7). The script prints the scale-free
statistics and saves a log-log plot of the |c| histogram against Eq. (2).

    python examples/simulate_gas.py --r 0.5 --t 40 --n 16384 --ensembles 4 --plot gas.pdf
    python examples/simulate_gas.py --quick --json out.json
"""

from __future__ import annotations

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from superstat.reporting import integer, number, parser, print_table, setup, write_json  # noqa: E402


def main(argv=None):
    ap = parser(__doc__)
    ap.add_argument("--r", type=number(0.0, 1.0), default=0.5, help="restitution coefficient")
    ap.add_argument("--t", type=number(0.0, None, lo_open=True), default=40.0,
                    help="collisions per particle")
    ap.add_argument("--n", type=integer(2), default=16384, help="particles per ensemble member")
    ap.add_argument("--ensembles", type=integer(1), default=4)
    ap.add_argument("--method", default="exact", choices=["exact", "batch"])
    ap.add_argument("--fraction", type=number(0.0, 1.0, lo_open=True), default=None,
                    help="batch fraction f")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--plot", default="simulate_gas.pdf", help="output PDF ('' for none)")
    ap.add_argument("--json", default=None, help="write the summary here")
    ap.add_argument("--quick", action="store_true", help="tiny run for tests")
    args = ap.parse_args(argv)
    if args.quick:
        args.t, args.n, args.ensembles = 5.0, 1024, 2

    import jax
    import numpy as np

    setup()
    from superstat.collisions import simulate
    from superstat.scenes import PureGas

    run = simulate(
        jax.random.key(args.seed),
        PureGas(r=args.r),
        n_particles=args.n,
        times=[args.t],
        n_ensembles=args.ensembles,
        method=args.method,
        fraction=args.fraction,
        observe=("velocities", "S", "temperature"),
    )
    c = run.velocities[:, -1]
    q = np.median(np.abs(c), axis=-1, keepdims=True)
    q_eq2 = 0.44161079170532863  # median |c| of Eq. (2)
    phi = float(np.cos(c / q * q_eq2).mean())
    beta = run.beta[:, -1] * (q / q_eq2) ** 2
    summary = {
        "r": args.r,
        "t": float(run.times[-1]),
        "n_particles": args.n,
        "n_ensembles": args.ensembles,
        "method": args.method,
        "ecf_k1_quantile_scaled": phi,
        "ecf_eq2_k1": float(2 * np.exp(-1.0)),
        "beta_mean": float(beta.mean()),
        "beta_second_moment": float((beta**2).mean()),
        "log_T_over_t": float(run.log_temperature[:, -1].mean() / run.times[-1]),
        "cooling_rate_theory": -(1 - args.r**2) / 2,
    }
    print_table(summary, width=24)
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        x = np.abs(c.ravel())
        edges = np.logspace(-2, np.log10(max(x.max(), 10.0)), 50)
        h, _ = np.histogram(x, edges, density=True)
        mid = np.sqrt(edges[1:] * edges[:-1])
        fig, ax = plt.subplots(figsize=(5, 4))
        ax.loglog(mid[h > 0], h[h > 0] / 2, "o", ms=3, label=f"simulation, t = {run.times[-1]:g}")
        ax.loglog(mid, 2 / np.pi / (1 + mid**2) ** 2, "-", label="Eq. (2)")
        ax.set_xlabel("|c| = |v| / v0(t)")
        ax.set_ylabel("P(c)")
        ax.legend()
        fig.tight_layout()
        fig.savefig(args.plot)
        plt.close(fig)
        summary["plot"] = args.plot
    write_json(args.json, summary)
    return summary


if __name__ == "__main__":
    main()
