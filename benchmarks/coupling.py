"""The Beck test of tagged particles driven by the running gas, across gamma/lambda.

Runs ``examples/coupled.py`` (its default settings: r = 0.5, 8 gases of 4096
particles with 2000 tagged particles each, gamma/lambda = 0.01, 0.1, 1, 10,
100, both variants) in this process and keeps every run's row (moments,
kurtosis against the law, the fits of n from the tagged velocities, sigma and
n - (2 sigma - 1)) in ``benchmarks/coupling.json``; writes the page
``benchmarks/coupling.md`` (its block generated from that json) and the
figure ``benchmarks/coupling.png`` (n and sigma against gamma/lambda).

Run: ``python benchmarks/coupling.py`` (a few minutes on 2 cores);
``python benchmarks/coupling.py --from-json`` rebuilds the page and the figure
from the stored json.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)

from _blocks import (  # noqa: E402
    dump_json,
    finish_record,
    load_note,
    roundtrip,
    start_record,
    stored_block,
)

NAME = "coupling"
JSON = os.path.join(HERE, "coupling.json")
PAGE = os.path.join(HERE, "coupling.md")
FIG = os.path.join(HERE, "coupling.png")
HEAD = """# A tagged particle driven by the running gas: the Beck test across gamma/lambda

Tagged particles obey seed Eq. (7) inside the loop of the running gas
(`superstat.langevin.coupled`, docs/theory.md §11): the amplitude
`a = |f v_rel|` is renewed at each tagged particle's collision (rate
lambda = 1), `v_rel = c_i - c_j` of a gas pair (`seed`) or `w - c_j`
(`self_consistent`). Columns: `<w^2>` beside `<a^2>/(2 gamma)` (equal in the
stationary state, §11.2); the kurtosis `kappa` beside the law
`(6 gamma K_a + 3)/(2 gamma + 1)` at the run's sample `K_a` (§11.4; the law
needs a finite `K_a`, and a gas near its scaling state has none, so these two
columns need not agree here); Beck's n from the tagged velocities
(Student-t, Eq. (12)), the tail exponent sigma and Eq. (18)'s
`n - (2 sigma - 1)`, with 95% HDIs. The seed's Beck values are n = 3,
sigma = 2. Figure: `coupling.png` (n and sigma against gamma/lambda). The
reading lines under the table are generated from the json.

"""


def render(stored) -> list:
    """The table's lines from the stored runs."""
    s = stored["settings"]
    out = [f"r = {s['r']:g}; {s['ensembles']} gases x {s['particles']} particles, "
           f"{s['tagged']} tagged particles each; each run to t = {s['t']:g} + 5/min(gamma, 1); "
           f"the fits use the tagged velocities at the last time (the gases as the units), "
           f"tail fraction q = {s['q']:g}.", "",
           "| variant | gamma/lambda | <w^2> | <a^2>/(2 gamma) | kappa | law at K_a | K_a "
           "| n (velocities) [95% HDI] | sigma [95% HDI] | n - (2 sigma - 1) [95% HDI] "
           "| n = 3 in HDI |",
           "|---|---|---|---|---|---|---|---|---|---|---|"]

    def iv(e):
        return f"{e['mean']:.3f} [{e['hdi95'][0]:.3f}, {e['hdi95'][1]:.3f}]"

    for r in stored["runs"]:
        out.append(f"| {r['variant']} | {r['gamma']:g} | {r['w2']:.4g} | "
                   f"{r['a2_over_2gamma']:.4g} | {r['kappa']:.4g} | {r['kappa_law']:.4g} | "
                   f"{r['K_a']:.4g} | {iv(r['n_velocities'])} | {iv(r['sigma_tail'])} | "
                   f"{iv(r['difference'])} | {'yes' if r['three_in_hdi95'] else 'no'} |")

    def where(test):
        hits = [f"{r['variant']} {r['gamma']:g}" for r in stored["runs"] if test(r)]
        return ", ".join(hits) or "none"

    def covers(e, v):
        return e["hdi95"][0] <= v <= e["hdi95"][1]

    out += ["", f"n = 3 inside the 95% HDI of n: {where(lambda r: r['three_in_hdi95'])}. "
            f"sigma = 2 inside its HDI: {where(lambda r: covers(r['sigma_tail'], 2.0))}. "
            f"Eq. (18), n - (2 sigma - 1) = 0 inside its HDI: "
            f"{where(lambda r: covers(r['difference'], 0.0))}. "
            f"<w^2> above 1e3 (no stationary variance; the self-consistent variant needs "
            f"2 gamma > f^2): {where(lambda r: r['w2'] > 1e3)}."]
    return out


def block(stored) -> str:
    """The generated block (markers included) for the stored json."""
    return stored_block(NAME, stored["run"], load_note(stored["run"]), render(stored))


def plot(stored, path=FIG) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for k, (name, truth, label) in enumerate([("n_velocities", 3.0, "n (velocities, Eq. 12)"),
                                              ("sigma_tail", 2.0, "sigma (tail)")]):
        ax = axes[k]
        for i, variant in enumerate(stored["settings"]["variants"]):
            rows = [r for r in stored["runs"] if r["variant"] == variant]
            g = np.array([r["gamma"] for r in rows]) * (1.08 if i else 1.0)
            m = np.array([r[name]["mean"] for r in rows])
            lo = np.array([r[name]["hdi95"][0] for r in rows])
            hi = np.array([r[name]["hdi95"][1] for r in rows])
            ax.errorbar(g, m, yerr=[m - lo, hi - m], fmt="o-", capsize=3, label=variant)
        ax.axhline(truth, color="k", ls=":", lw=0.8, label=f"Beck/seed value {truth:g}")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("gamma / lambda")
        ax.set_ylabel(label + ", 95% HDI")
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write(stored) -> None:
    with open(PAGE, "w") as fh:
        fh.write(HEAD + block(stored) + "\n")
    plot(stored)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--from-json", action="store_true",
                   help="rebuild the page and the figure from benchmarks/coupling.json")
    args = p.parse_args(argv)
    if not args.from_json:
        spec = importlib.util.spec_from_file_location(
            "example_coupled", os.path.join(ROOT, "examples", "coupled.py"))
        ex = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(ex)
        rec = start_record("coupling.py", argv)
        out = ex.main([])
        stored = roundtrip({**out, "run": finish_record(rec)})
        dump_json(JSON, stored)
    import json

    with open(JSON) as fh:
        write(json.load(fh))


if __name__ == "__main__":
    main()
