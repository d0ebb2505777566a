"""A tour of superstat.theory: the exact answers the simulations are checked against.

Prints a few headline numbers and saves one figure:

* left: the inelastic Maxwell scaling state, seed Eq. (2), which is Beck's
  chi-square marginal with n = 3 (Eq. (12)), against the K0 law of Eq. (20)
  that a Gaussian is sent to by the derived map (all at unit variance);
* right: the velocity tail exponent s + 1 of the batch scheme (a fraction f
  of particles colliding per step) against f, for several restitutions r:
  4 (Eq. (2)) only as f -> 0, 5 at f = 1/2, and no power law at f = 1.

It also re-examines the Appendix B argument of the seed: at its parameters
(r = r0 = 0.95, very light impurity) Q = -0.95 < 0, outside the domain of
Eq. (B3); Eq. (B2) evaluated there anyway gives B^(2) ~ 4.2, not ~0, and
the correct c^-4 amplitude (perpetuity representation) is ~107 in fluid units.
A population-dynamics sample of the impurity velocity (superstat.sampling) gives the effective
exponent eps of a (1 + c^2)^-eps fit over the range a sample of that size reaches.

References: seed paper (Sattin), Eq. (2), (3), (12), (20), (B1)-(B3);
Ben-Naim & Krapivsky, PRE 66, 011309 (2002); Beck, PRL 87, 180601 (2001).

Usage: python examples/theory_tour.py [--json out.json] [--plot tour.png] [--num N] [--steps K]
"""

from __future__ import annotations

import math

import jax
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from superstat.reporting import integer, parser, print_table, setup, write_json  # noqa: E402

setup()

from superstat import sampling  # noqa: E402
from superstat import theory as th  # noqa: E402


def effective_exponent(w, theta, n_min_per_bin=10):
    """Fit log P(c) = const - eps log(1 + c^2) on c = |w|/sqrt(theta) in [1, c_max]."""
    c = np.abs(w) / math.sqrt(theta)
    c_max = np.quantile(c, 1 - 20.0 / c.size)
    edges = np.geomspace(1.0, c_max, 25)
    counts, _ = np.histogram(c, edges)
    mid = np.sqrt(edges[1:] * edges[:-1])
    keep = counts >= n_min_per_bin
    dens = counts[keep] / np.diff(edges)[keep]
    slope = np.polyfit(np.log1p(mid[keep] ** 2), np.log(dens), 1)[0]
    return float(-slope), float(c_max)


def _time(fn, *a, repeat=5):
    import time

    jax.block_until_ready(fn(*a))  # compile
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*a))
        best = min(best, time.perf_counter() - t0)
    return best


def bench(path):
    """Best-of-5 wall times of jitted calls (after compilation); writes a markdown table."""
    import platform
    from functools import partial

    import jax.numpy as jnp

    v6 = jnp.linspace(-50.0, 50.0, 1_000_000)
    v3 = jnp.linspace(-50.0, 50.0, 1_000)
    f = partial(th.chi2_beta_logpdf, n=3.0, beta0=3.0)
    grid = th.LogGrid()
    st = th.derived_map_init(lambda v: th.beck_marginal_logpdf(v, 3.0, 3.0), grid)
    rows = [
        (
            "beck_marginal_logpdf, 1e6 points",
            jax.jit(lambda v: th.beck_marginal_logpdf(v, 3.0, 3.0)),
            v6,
        ),
        ("k0_marginal_logpdf, 1e6 points", jax.jit(lambda v: th.k0_marginal_logpdf(v, 0.5)), v6),
        (
            "superstat_marginal_logpdf (3201 nodes), 1e3 points",
            jax.jit(lambda v: th.superstat_marginal_logpdf(v, f)),
            v3,
        ),
        (
            "batch_tail_exponent, 1e3 (f, r)",
            jax.jit(lambda x: th.batch_tail_exponent(x, 0.5)),
            jnp.linspace(0, 0.99, 1000),
        ),
        ("derived_map_step (737-point grid)", jax.jit(lambda s: th.derived_map_step(s, grid)), st),
        (
            "batch_stationary_cf, 1000 steps, 2001 k-points",
            jax.jit(lambda f_: th.batch_stationary_cf(1.0, f_, 0.5, steps=1000)[0]),
            jnp.asarray(0.2),
        ),
    ]
    lines = [
        f"Machine: {platform.processor() or platform.machine()}, {jax.devices()[0].platform}, "
        f"jax {jax.__version__}",
        "",
        "| call | best of 5 (ms) |",
        "|---|---|",
    ]
    for name, fn, arg in rows:
        lines.append(f"| {name} | {1e3 * _time(fn, arg):.2f} |")
    text = "\n".join(lines) + "\n"
    with open(path, "w") as fh:
        fh.write(text)
    print(text)


def main(argv=None):
    ap = parser(__doc__)
    ap.add_argument("--json", default=None, help="write the headline numbers here")
    ap.add_argument("--plot", default="theory_tour.png", help="figure file (PNG)")
    ap.add_argument("--num", type=integer(1), default=100_000, help="impurity sample size")
    ap.add_argument("--steps", type=integer(1), default=1000, help="impurity population steps")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--bench", default=None, help="also time key functions; write a markdown table here"
    )
    args = ap.parse_args(argv)
    if args.bench:
        bench(args.bench)

    out = {}
    # batch scheme
    fs = np.array([0.0, 0.01, 0.1, 0.25, 0.5, 0.75, 0.9])
    out["batch_velocity_tail_exponent_r0.5"] = dict(
        zip(
            [f"f={f:g}" for f in fs],
            np.asarray(th.batch_velocity_tail_exponent(fs, 0.5)).round(6).tolist(),
            strict=True,
        )
    )
    # mixture
    out["mixture_s_m1/m2=1000_p=0.5_r=0.95"] = float(
        th.mixture_tail_exponent(1e3, 1.0, 0.5, 0.95, 0.95, 0.95)
    )
    out["mixture_T1/T2_m1/m2=1000_p=0.5_r=0.95"] = float(
        th.mixture_temperature_ratio(1e3, 1.0, 0.5, 0.95, 0.95, 0.95)
    )
    # Appendix B
    P, Q = 0.025, -0.95
    Pp = P * (1 - P)
    out["appendixB_Q"] = Q
    out["appendixB_formal_B2"] = (1 - Q) ** 3 / (1 - Q**3 - 3 * Pp)
    out["appendixB_tail_amplitude_fluid_units"] = float(th.impurity_tail_amplitude(P, Q))
    theta = float(th.impurity_theta(P, Q))
    out["appendixB_theta"] = theta
    w = np.asarray(
        sampling.impurity_population(
            jax.random.PRNGKey(args.seed), P, Q, num=args.num, steps=args.steps
        )
    )
    eps, c_max = effective_exponent(w, theta)
    out["appendixB_effective_eps"] = eps
    out["appendixB_fit_range_c"] = [1.0, c_max]
    out["appendixB_sample"] = {"num": args.num, "steps": args.steps, "seed": args.seed}
    print_table(out)

    # figure
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    c = np.geomspace(1e-2, 1e2, 400)
    a1.loglog(c, np.asarray(th.scaling_pdf(c)), label="Eq. (2) = Student-t, n = 3")
    a1.loglog(
        c, np.asarray(th.beck_marginal_pdf(c, 3.0, 3.0)), "--", label="chi-square marginal (Eq. 12)"
    )
    a1.loglog(c, np.asarray(th.k0_marginal_pdf(c, 0.5)), label="K0, Eq. (20)")
    a1.loglog(c, np.exp(-c * c / 2) / math.sqrt(2 * math.pi), ":", label="Gaussian")
    a1.set_ylim(1e-10, 10)
    a1.set_xlabel("c (unit variance)")
    a1.set_ylabel("P(c)")
    a1.legend(fontsize=8)
    f = np.linspace(0.0, 0.97, 200)
    for r in (0.0, 0.5, 0.9):
        a2.plot(f, np.asarray(th.batch_velocity_tail_exponent(f, r)), label=f"r = {r}")
    a2.set_xlabel("fraction f colliding per step")
    a2.set_ylabel("tail exponent s + 1 of P(c)")
    a2.axhline(4, color="k", lw=0.5)
    a2.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(args.plot, dpi=120)
    plt.close(fig)
    write_json(args.json, out)
    return out


if __name__ == "__main__":
    main()
