r"""A Gaussian velocity law is not a fixed point of the derived-beta map, Eq. (19)-(20).

Sattin's derived route: take two velocities :math:`v_i, v_j` from a law
:math:`P(v)`, form :math:`v_{rel} = v_i - v_j`, set the temperature by Eq. (8),
:math:`1/\beta = f_{ab}^2 v_{rel}^2/\gamma`, and let the Langevin equation (7)
equilibrate at that temperature. If :math:`P(v)` is Gaussian,
:math:`v_{rel}` is Gaussian, :math:`P(\beta) \propto \beta^{-3/2} e^{-\beta_0/\beta}`
(Eq. (19)) and the velocities come out with the :math:`K_0` law of Eq. (20),
:math:`(a/\pi) K_0(a|v|)`, :math:`a = \sqrt{\gamma}/(\sqrt 2 f_{ab} v_0)`: exponential
tails, flatness 9 instead of 3. So the Gaussian is not reproduced.

This script shows it with the Langevin engine (:mod:`superstat.langevin`):

1. ``DerivedFromDensity("gaussian")`` at :math:`\gamma\tau \gg 1`: KS tests of the
   stationary velocities against the K0 law and against the Gaussian of equal
   variance, and their flatness.
2. ``SelfConsistent``: partners drawn from the ensemble itself, from a Gaussian
   start (whose initial temperatures already come from Gaussian pairs: one
   application of the map, flatness 9). Each application sends the flatness
   :math:`k \to 3k/2 + 9/2`, so with renewals at rate :math:`1/\tau`,
   :math:`dk/dt = (k/2 + 9/2)/\tau` and :math:`k(t) = 18 e^{t/(2\tau)} - 9`
   (20.7 at :math:`t = \tau`): the ensemble moves away from the Gaussian for good.
   (The sample flatness of such heavy-tailed laws is noisy and biased low.)

Time is in units of :math:`1/\gamma`. Run ``python examples/gaussian_not_fixed_point.py
--json out.json``; the plot (log-log density of :math:`|v|`) goes to ``--plot``.
"""

from __future__ import annotations

import json

import jax
import numpy as np
import scipy.special as sp
import scipy.stats as st

from superstat.langevin import DerivedFromDensity, SelfConsistent, simulate_langevin
from superstat.reporting import integer, number, parser, setup, write_json


def k0_cdf(x, a):
    x = np.asarray(x)
    return 0.5 + np.sign(x) * sp.iti0k0(a * np.abs(x))[1] / np.pi


def flatness(v):
    return float(np.mean(v**4) / np.mean(v**2) ** 2)


def main(argv=None):
    p = parser(__doc__)
    positive = number(0.0, None, lo_open=True)
    p.add_argument("--n-paths", type=integer(1), default=20000)
    p.add_argument("--gamma-tau", type=positive, default=100.0)
    p.add_argument("--steps-per-tau", type=integer(1), default=100)
    p.add_argument("--n-tau", type=positive, default=5.0, help="run length in units of tau")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", default=None, help="write headline numbers to this file")
    p.add_argument("--plot", default="gaussian_not_fixed_point.png")
    args = p.parse_args(argv)
    setup()

    gamma, v0, f_ab = 1.0, 1.0, 1.0
    tau = args.gamma_tau / gamma
    dt = tau / args.steps_per_tau
    n_steps = max(1, int(round(args.n_tau * args.steps_per_tau)))
    key = jax.random.key(args.seed)
    k1, k2, k3 = jax.random.split(key, 3)

    # 1. One application of the map: derived beta from Gaussian partners.
    src = DerivedFromDensity("gaussian", v0=v0, f_ab=f_ab, tau=tau)
    run = simulate_langevin(k1, src, gamma=gamma, dt=dt, n_steps=n_steps,
                            n_paths=args.n_paths, save_every=n_steps, v0=0.0)
    v = run.v[:, -1]
    a = np.sqrt(gamma) / (np.sqrt(2.0) * f_ab * v0)
    ks_k0 = st.kstest(v, lambda x: k0_cdf(x, a))
    ks_gauss = st.kstest(v, st.norm(scale=np.sqrt(np.mean(v**2))).cdf)

    # 2. Self-consistent ensemble from a Gaussian start, for one tau.
    n_sc = max(3, args.n_paths)
    v_start = np.asarray(jax.random.normal(k2, (n_sc,)))
    steps_sc = args.steps_per_tau
    sc = simulate_langevin(k3, SelfConsistent(tau=tau), gamma=gamma, dt=dt, n_steps=steps_sc,
                           n_paths=n_sc, save_every=steps_sc, v0=v_start)
    k_sc = flatness(sc.v[:, -1])

    out = {
        "n_paths": args.n_paths,
        "gamma_tau": args.gamma_tau,
        "ks_vs_k0": {"statistic": float(ks_k0.statistic), "pvalue": float(ks_k0.pvalue)},
        "ks_vs_gaussian": {"statistic": float(ks_gauss.statistic),
                           "pvalue": float(ks_gauss.pvalue)},
        "flatness_measured": flatness(v),
        "flatness_k0_theory": 9.0,
        "flatness_gaussian": 3.0,
        "self_consistent_flatness_at_tau": k_sc,
        "self_consistent_flatness_theory": float(18 * np.exp(0.5) - 9),
    }
    print(json.dumps(out, indent=2))
    write_json(args.json, out)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    speeds = np.abs(v)
    hi = max(speeds.max(), 1e-3)
    bins = np.logspace(np.log10(max(np.quantile(speeds, 0.001), 1e-4)), np.log10(hi), 40)
    dens, edges = np.histogram(speeds, bins=bins, density=True)
    mid = np.sqrt(edges[1:] * edges[:-1])
    grid = np.logspace(np.log10(bins[0]), np.log10(hi), 300)
    fig, ax = plt.subplots(figsize=(5.5, 4))
    ok = dens > 0
    ax.loglog(mid[ok], dens[ok], "o", ms=4, label="Langevin, derived beta (Gaussian partners)")
    ax.loglog(grid, 2 * a / np.pi * sp.k0(a * grid), label="K0 law, Eq. (20)")
    s = np.sqrt(np.mean(v**2))
    ax.loglog(grid, 2 * st.norm(scale=s).pdf(grid), "--", label="Gaussian, same variance")
    ax.loglog(grid, 2 * st.norm(scale=v0).pdf(grid), ":", label="input Gaussian P(v)")
    ax.set_ylim(max(dens[ok].min() / 10, 1e-8), None)
    ax.set_xlabel("|v|")
    ax.set_ylabel("density of |v|")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(args.plot, dpi=120)
    plt.close(fig)
    return out


if __name__ == "__main__":
    main()
