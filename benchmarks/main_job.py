"""The main job's headline table in the README, written from the job's own JSON.

Runs ``examples/beck_n3.py`` on its default scene (r = 0.5, planned settings)
with ``--seed 0 --json benchmarks/main_job.json`` and writes the block
``main_job`` of README.md from that JSON: per quantity the posterior mean,
95% HDI, the value it should cover, the expected bias (finite time plus
finite N, from the plan) and the sampler's r_hat and ESS.

Run: ``python benchmarks/main_job.py`` (about a minute on 2 cores);
``python benchmarks/main_job.py --from-json`` rewrites the block from the
stored JSON without running the job.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
JSON = os.path.join(HERE, "main_job.json")
README = os.path.join(ROOT, "README.md")
ARGS = ["--seed", "0", "--no-figures", "--quiet"]


def render(res: dict) -> list:
    """The table's lines from the job's JSON (``examples/beck_n3.py --json``)."""
    rows = [("n (velocities, Eq. 12)", "n_velocities"),
            (f"sigma (tail, q = {res['settings']['tail_rule'].split('q=')[1].split()[0]})",
             "sigma_tail"),
            ("n (beta = 1/S, Eq. 10)", "n_beta")]
    out = ["| quantity | mean | 95% HDI | truth | expected bias (time + finite N) | r_hat | ESS |",
           "|---|---|---|---|---|---|---|"]
    for label, k in rows:
        e = res[k]
        out.append(f"| {label} | {e['mean']:.3f} | [{e['hdi95'][0]:.3f}, {e['hdi95'][1]:.3f}] "
                   f"| {res['truth'][k]:g} | {res['expected_bias'][k]:+.3f} | {e['r_hat']:.3f} "
                   f"| {e['ess']:.0f} |")
    d = res["n_minus_two_sigma_minus_1"]
    out.append(f"| n - (2 sigma - 1) (Eq. 18) | {d['mean']:.3f} | [{d['hdi95'][0]:.3f}, "
               f"{d['hdi95'][1]:.3f}] | {res['truth']['difference']:g} | "
               f"{res['expected_bias']['difference']:+.3f} | | |")
    s = res["settings"]
    out += ["", f"Planned: {s['n_ensembles']} ensembles x {s['n_particles']} particles, "
                f"t = {s['t']:.4g}, {s['method']} scheme, {s['backend']} backend; verdicts: "
                f"n = 3 in the 95% HDI of n (velocities) "
                f"{'yes' if res['beck_test_velocities']['three_in_hdi95'] else 'no'}, "
                f"(beta) {'yes' if res['beck_test_beta']['three_in_hdi95'] else 'no'}."]
    return out


def write(res: dict, path: str = README) -> None:
    sys.path.insert(0, HERE)
    from _blocks import generated_body, replace_block

    cmd = "python benchmarks/main_job.py (runs python examples/beck_n3.py " + " ".join(ARGS) + \
        " --json benchmarks/main_job.json)"
    machine = res.get("_machine", "unknown")
    body = generated_body("main_job", cmd, "the job's own JSON", machine, render(res))
    replace_block(path, "<!-- BEGIN main_job -->", "<!-- END main_job -->", body)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--from-json", action="store_true",
                   help="rewrite the README block from benchmarks/main_job.json")
    args = p.parse_args(argv)
    if not args.from_json:
        subprocess.run([sys.executable, os.path.join(ROOT, "examples", "beck_n3.py"), *ARGS,
                        "--json", JSON], check=True, cwd=ROOT)
        sys.path.insert(0, HERE)
        from _blocks import command_and_machine

        res = json.load(open(JSON))
        res["_machine"] = command_and_machine("main_job.py", [])[1]
        with open(JSON, "w") as fh:
            json.dump(res, fh, indent=2)
    write(json.load(open(JSON)))


if __name__ == "__main__":
    main()
