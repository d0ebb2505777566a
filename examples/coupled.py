r"""Does a tagged particle driven by the running gas show superstatistics?

Seed Eq. (5)-(8) read each collision kick as the noise of a Langevin equation,
dw = -gamma w dt + a dW with a = |f v_rel| held between the tagged particle's
collisions (Poisson, rate lambda = 1) and 1/beta = a^2/(2 gamma) the variance
the velocity relaxes to (``superstat.langevin.coupled``; w and the gas's c in
units of v0(t), gamma in the scaled frame). beta is renewed at every
collision, so a superstatistical law needs gamma >> lambda: then the tagged
law is the Gaussian mixture over the gas's amplitudes, Eq. (13), kurtosis
3 K_a. For gamma << lambda the kicks average out and the bulk is Gaussian
(kurtosis -> 3); in between the stationary kurtosis is

    kappa = (6 gamma K_a + 3 lambda) / (2 gamma + lambda),  K_a = <a^4>/<a^2>^2

(finite K_a; docs/theory.md, time-scale separation). For every gamma and
variant (``seed``: v_rel = c_i - c_j of a gas pair; ``self_consistent``:
v_rel = w - c_j) the script runs E gases of N particles (r, Gaussian start)
with M tagged particles each to time t = t_gas + 5/min(gamma, 1), prints
<w^2> against <a^2>/(2 gamma) and kappa against the law at the run's own
K_a, and fits, with the gases as the units (``superstat.inference.
beck_analysis``), Beck's n from the tagged velocities at the last time
(Student-t, Eq. (12)), the tail exponent sigma and Eq. (18)'s
n - (2 sigma - 1). The self-consistent variant has a finite <w^2> =
f^2/(2 gamma - f^2) only for 2 gamma > f^2.

Run: ``python examples/coupled.py [--gammas 0.01,0.1,1,10,100] [--json out.json]``.
"""

from __future__ import annotations

import math
import time

from superstat.reporting import entry, integer, number, output_file, parser, setup, write_json


def _floats(text):
    vals = [float(x) for x in text.split(",") if x.strip()]
    if not vals or any(not math.isfinite(v) or v <= 0 for v in vals):
        import argparse

        raise argparse.ArgumentTypeError(f"must be a comma list of numbers > 0, got {text!r}")
    return vals


def _variants(text):
    vals = [x.strip() for x in text.split(",") if x.strip()]
    if not vals or any(v not in ("seed", "self_consistent") for v in vals):
        import argparse

        raise argparse.ArgumentTypeError(f"must be a comma list of seed, self_consistent; "
                                         f"got {text!r}")
    return vals


def run_one(key, args, gamma, variant):
    """One coupled run and its summary row (and the Beck fits unless ``args.no_fits``)."""
    from superstat.langevin.coupled import coupled
    from superstat.scenes import PureGas

    t = args.t + 5.0 / min(gamma, 1.0)
    t0 = time.perf_counter()
    run = coupled(key, PureGas(r=args.r), n_particles=args.particles, n_tagged=args.tagged,
                  gamma=gamma, t=t, n_saves=1, n_ensembles=args.ensembles, variant=variant)
    row = {"variant": variant, "gamma": gamma, **run.rows()[-1],
           "sim_s": time.perf_counter() - t0}
    if not args.no_fits:
        from superstat.inference import beck_analysis

        t0 = time.perf_counter()
        res = beck_analysis(run.velocities[:, -1], q=args.q, seed=args.seed, on_fail="warn")
        v = res.beck_velocities
        row.update(n_velocities=entry(res.summary("n_velocities")),
                   sigma_tail=entry(res.summary("sigma_tail")),
                   difference={"mean": v.difference["mean"], "hdi95": v.difference["hdi95"]},
                   three_in_hdi95=bool(v.three_in_hdi95), fit_s=time.perf_counter() - t0)
    return row


def print_rows(rows, say=print):
    """The table: one line per (variant, gamma)."""
    say(f"{'variant':<16}{'gamma':>8}{'<w^2>':>10}{'<a^2>/2g':>10}{'kappa':>9}{'law':>9}"
        f"{'K_a':>9}{'n (vel.)':>20}{'sigma':>20}{'n-(2s-1)':>9}")
    for r in rows:
        fits = ""
        if "n_velocities" in r:
            n, s = r["n_velocities"], r["sigma_tail"]
            fits = (f"{n['mean']:>7.3f} [{n['hdi95'][0]:.2f},{n['hdi95'][1]:.2f}]"
                    f"{s['mean']:>7.3f} [{s['hdi95'][0]:.2f},{s['hdi95'][1]:.2f}]"
                    f"{r['difference']['mean']:>9.3f}")
        say(f"{r['variant']:<16}{r['gamma']:>8g}{r['w2']:>10.4g}{r['a2_over_2gamma']:>10.4g}"
            f"{r['kappa']:>9.4g}{r['kappa_law']:>9.4g}{r['K_a']:>9.4g}  {fits}")
    fitted = [r for r in rows if "n_velocities" in r]
    if fitted:
        def where(test):
            return ", ".join(f"{r['variant']} {r['gamma']:g}" for r in fitted if test(r)) or "none"

        say(f"n = 3 in the 95% HDI of n (Beck's chi-square beta): "
            f"{where(lambda r: r['three_in_hdi95'])}")
        say("n - (2 sigma - 1) = 0 in its 95% HDI (Eq. 18): " + where(
            lambda r: r["difference"]["hdi95"][0] <= 0.0 <= r["difference"]["hdi95"][1]))


def main(argv=None) -> dict:
    p = parser(__doc__)
    p.add_argument("--r", type=number(0.0, 1.0), default=0.5, help="restitution of the gas")
    p.add_argument("--particles", type=integer(100), default=4096, help="gas particles N")
    p.add_argument("--tagged", type=integer(1), default=2000, help="tagged particles M per gas")
    p.add_argument("--ensembles", type=integer(1), default=8, help="independent gases E")
    p.add_argument("--t", type=number(0.0, None, lo_open=True), default=40.0,
                   help="the gas's warm-up; each run goes to t + 5/min(gamma, 1)")
    p.add_argument("--gammas", type=_floats, default=[0.01, 0.1, 1.0, 10.0, 100.0],
                   help="gamma/lambda values, comma list")
    p.add_argument("--variants", type=_variants, default=["seed", "self_consistent"])
    p.add_argument("--q", type=number(0.0, 1.0, lo_open=True, hi_open=True), default=0.1,
                   help="tail fraction of the sigma fit")
    p.add_argument("--no-fits", action="store_true", help="skip the Beck fits")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", type=output_file, default=None)
    args = p.parse_args(argv)

    import jax

    setup()
    rows = []
    for i, variant in enumerate(args.variants):
        for j, gamma in enumerate(args.gammas):
            key = jax.random.fold_in(jax.random.key(args.seed), 1000 * i + j)
            rows.append(run_one(key, args, gamma, variant))
    print_rows(rows)
    out = {"settings": {k: getattr(args, k) for k in ("r", "particles", "tagged", "ensembles",
                                                      "t", "gammas", "variants", "q", "seed")},
           "runs": rows}
    if args.json:
        write_json(args.json, out)
    return out


if __name__ == "__main__":
    main()
