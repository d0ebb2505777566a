"""Small helpers for the scripts that report results: flags, summaries, JSON.

Used by the examples and the calibration scripts, so that every script writes
the same JSON entries (``{"mean", "hdi95", "r_hat", "ess"}`` per quantity, or
:meth:`~superstat.inference.ParamSummary.as_dict`), rejects a bad flag with an
argparse error that names the flag and its allowed range, and reads as the
science it does rather than as its boilerplate.

Example::

    >>> p = parser(__doc__)
    >>> _ = p.add_argument("--r", type=number(0.0, 1.0), default=0.5)
    >>> p.parse_args(["--r", "0.9"]).r
    0.9
    >>> number(0.0, None, lo_open=True)("-1")
    Traceback (most recent call last):
    ...
    argparse.ArgumentTypeError: must be a finite number > 0, got -1.0
"""

from __future__ import annotations

import argparse
import json
import math
import os

__all__ = [
    "entry",
    "covers",
    "parser",
    "number",
    "integer",
    "output_file",
    "output_folder",
    "setup",
    "interval_line",
    "print_table",
    "print_intervals",
    "write_json",
    "print_species_report",
    "species_report_lines",
]


def entry(summary) -> dict:
    """``{"mean", "hdi95", "r_hat", "ess"}`` of a :class:`~superstat.inference.ParamSummary`."""
    return {
        "mean": float(summary.mean),
        "hdi95": [float(summary.hdi95[0]), float(summary.hdi95[1])],
        "r_hat": float(summary.r_hat),
        "ess": float(summary.ess),
    }


def covers(interval, value) -> bool:
    """Whether ``interval = (lo, hi)`` contains ``value``."""
    return bool(float(interval[0]) <= float(value) <= float(interval[1]))


# ----------------------------------------------------------------- command line
def parser(doc: str) -> argparse.ArgumentParser:
    """An ``ArgumentParser`` described by the first line of a script's docstring."""
    return argparse.ArgumentParser(description=doc.strip().splitlines()[0])


def _outside(x, lo, hi, lo_open, hi_open) -> bool:
    return (lo is not None and (x < lo or (lo_open and x == lo))) or (
        hi is not None and (x > hi or (hi_open and x == hi))
    )


def number(lo=None, hi=None, *, lo_open=False, hi_open=False):
    """An argparse ``type`` for a finite float in the interval from ``lo`` to ``hi``.

    A value outside gives ``error: argument --flag: must be a finite number in
    [lo, hi], got x`` (or ``> lo`` for a one-sided range; argparse names the
    flag), before any work is done.
    """
    from superstat._validation import _fmt_interval  # numpy: only when a range is printed

    if hi is None and lo is not None:
        where = f"{'>' if lo_open else '>='} {lo:g}"
    elif lo is None and hi is not None:
        where = f"{'<' if hi_open else '<='} {hi:g}"
    else:
        where = "in " + _fmt_interval(lo, hi, lo_open or lo is None, hi_open or hi is None)

    def convert(text):
        try:
            x = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a number {where}, got {text!r}") from None
        if not math.isfinite(x) or _outside(x, lo, hi, lo_open, hi_open):
            raise argparse.ArgumentTypeError(f"must be a finite number {where}, got {x!r}")
        return x

    convert.__name__ = "number"  # argparse's message for a failed conversion uses it
    return convert


def integer(lo=None, hi=None):
    """An argparse ``type`` for an integer in ``[lo, hi]`` (``lo``/``hi`` None: unbounded)."""

    def convert(text):
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            if hi is None:
                raise argparse.ArgumentTypeError(f"must be an integer >= {lo}, got {v}")
            from superstat._validation import _fmt_interval

            raise argparse.ArgumentTypeError(
                f"must be an integer in {_fmt_interval(lo, hi, False, False)}, got {v}"
            )
        return v

    convert.__name__ = "integer"
    return convert


def _writable(folder) -> str | None:
    """``None`` when a file can be created in ``folder``, else why not (a real probe: the
    permission bits do not tell for root or for a read-only mount)."""
    import tempfile

    try:
        fd, tmp = tempfile.mkstemp(dir=folder, suffix=".probe")
    except OSError as exc:
        return exc.strerror or str(exc)
    os.close(fd)
    os.remove(tmp)
    return None


def output_file(text):
    """An argparse ``type`` for a file to be written after the work: not a folder, in a
    folder that exists and is writable (checked now, so the results are not lost)."""
    path = os.path.abspath(text)
    if os.path.isdir(path):
        raise argparse.ArgumentTypeError(f"{text} is a folder: give a file path such as "
                                         "out.json")
    folder = os.path.dirname(path)
    if not os.path.isdir(folder):
        raise argparse.ArgumentTypeError(f"{text}: its folder {folder} does not exist")
    why = _writable(folder) or (None if not os.path.exists(path) or os.access(path, os.W_OK)
                                else "the file is read-only")
    if why:
        raise argparse.ArgumentTypeError(f"{text} cannot be written: writing in {folder} "
                                         f"fails ({why})")
    return text


def output_folder(text):
    """An argparse ``type`` for a folder to be written after the work: an existing
    writable folder, or one that can be created (its nearest existing parent a
    writable folder); checked now, so the results are not lost."""
    path = os.path.abspath(text)
    if os.path.exists(path) and not os.path.isdir(path):
        raise argparse.ArgumentTypeError(f"{text} is a file, not a folder")
    parent = path
    while not os.path.exists(parent):
        parent = os.path.dirname(parent)
    if not os.path.isdir(parent):
        raise argparse.ArgumentTypeError(f"{text} cannot be created: {parent} is a file")
    why = _writable(parent)
    if why:
        raise argparse.ArgumentTypeError(f"{text} cannot be created: writing in {parent} "
                                         f"fails ({why})")
    return text


def setup(*, x64: bool = True) -> None:
    """What every example does before computing: 64-bit floats in JAX (``x64=True``)."""
    if x64:
        from superstat._precision import enable_x64

        enable_x64()


# ----------------------------------------------------------------- printing and JSON
def _get(s, key):
    return s[key] if isinstance(s, dict) else getattr(s, key)


def interval_line(s, digits: int = 4) -> str:
    """``mean [lo, hi] r_hat x ess y`` of a summary (a ``ParamSummary`` or its dict)."""
    lo, hi = _get(s, "hdi95")
    return (
        f"{float(_get(s, 'mean')):.{digits}f} [{float(lo):.{digits}f}, {float(hi):.{digits}f}] "
        f"r_hat {float(_get(s, 'r_hat')):.3f} ess {float(_get(s, 'ess')):.0f}"
    )


def print_table(rows: dict, width: int = 0) -> None:
    """One ``name: value`` line per entry, the names right-aligned in ``width`` columns."""
    for k, v in rows.items():
        print(f"{k:>{width}}: {v}")


def print_intervals(summaries: dict, width: int = 18, digits: int = 4) -> None:
    """One :func:`interval_line` per named summary, the names right-aligned in ``width``."""
    for k, s in summaries.items():
        print(f"{k:>{width}}: {interval_line(s, digits)}")


def write_json(path, obj) -> None:
    """Write ``obj`` to ``path`` as indented JSON; nothing when ``path`` is falsy."""
    if path:
        with open(path, "w") as fh:
            json.dump(obj, fh, indent=2)


def print_species_report(res, plan, *, tail_q: float, say=print) -> None:
    """The species Beck test as a table per species, against theory and the mean-field law.

    ``res`` from :func:`superstat.inference.species.species_beck`, ``plan``
    from :func:`superstat.planning.species_plan.plan_species_run`. ``say``
    prints the table (``lambda *a: None`` to keep quiet); the lines that must
    be seen (a species without a Student-t law, notes, a bias warning) are
    printed whatever ``say`` is.
    """
    for always, line in species_report_lines(res, plan, tail_q=tail_q):
        (print if always else say)(line)


def species_report_lines(res, plan, *, tail_q: float) -> list:
    """The lines of :func:`print_species_report` as ``[(always, text)]``: ``always`` marks
    the lines to show even when quiet."""
    out = []

    def say(line):
        out.append((False, line))

    def shout(line):
        out.append((True, line))

    names = {"n_velocities": "n (velocities)", "sigma_tail": f"sigma (tail, q={tail_q:g})",
             "n_beta": "n (beta = 1/S)"}
    for a, d in res["species"].items():
        say(f"species {a}: {d['n_particles']} particles per ensemble; tail exponent s = "
            f"{d['tail_exponent_theory']:.4f} -> n_theory {d['n_theory']:.4f}, sigma_theory "
            f"{d['sigma_theory']:.4f}")
        if not d["student_t_law"]:
            shout(f"!! species {a}: NO STUDENT-T LAW. {d['note']}")
        say(f"  {'quantity':<24}{'mean':>8}{'hdi95_lo':>10}{'hdi95_hi':>10}{'theory':>8}{'cov':>5}"
            f"{'pseudo':>8}{'cov':>5}{'exp.bias':>10}{'(time)':>9}{'r_hat':>7}{'ess':>6}")
        cal = d.get("calibrated")
        for k in ("n_velocities", "sigma_tail", "n_beta"):
            e = d[k]
            th = d["sigma_theory"] if k == "sigma_tail" else d["n_theory"]
            mean, hdi = (cal[k]["estimate"], cal[k]["hdi95"]) if cal else (e["mean"], e["hdi95"])
            say(f"  {names[k]:<24}{mean:8.4f}{hdi[0]:10.4f}{hdi[1]:10.4f}"
                f"{th:8.4f}{'yes' if d['covers_theory'][k] else 'NO':>5}"
                f"{d['pseudo_true'][k]:8.4f}{'yes' if d['covers_pseudo_true'][k] else 'NO':>5}"
                f"{d['expected_bias'][k]:+10.4f}{d['expected_bias_time'][k]:+9.4f}"
                f"{e['r_hat']:7.3f}{e['ess']:6.0f}")
        if cal:
            c0 = next(iter(cal.values()))
            say(f"  (calibrated: moved by the finite-N shifts measured over {c0['replicas']} "
                f"replicas of these settings, {c0['source']}; the fit's own: "
                + "; ".join(f"{names[k]} {d[k]['mean']:.4f} [{d[k]['hdi95'][0]:.4f}, "
                            f"{d[k]['hdi95'][1]:.4f}] pseudo "
                            f"{'yes' if d['covers_pseudo_true_uncalibrated'][k] else 'NO'}"
                            for k in ("n_velocities", "sigma_tail", "n_beta")) + ")")
    say("exp.bias: pseudo-true value at t minus the theory value; (time): pseudo-true at t "
        "minus late-time pseudo-true. Not predicted: " + "; ".join(plan.not_predicted))
    for note in getattr(plan, "finite_n_notes", ()):
        shout("!! finite N: " + note)
    meas = res["measured"]
    if "theta" in meas:
        say(f"theta = <w^2>/<v^2>: {meas['theta']:.4f} +- {meas['theta_se'] or float('nan'):.4f} "
            f"(theory {meas['theta_theory']:.4f}); exceedance ratio above "
            f"{meas['exceedance_ratio_x0']:g}"
            f" fluid rms: {meas['exceedance_ratio']:.3f} +- {meas['exceedance_ratio_se']:.3f} "
            f"(mean-field law {meas['exceedance_ratio_theory']:.3f}"
            + (f"; c^-4 amplitude as x -> inf: {meas['tail_amplitude_theory']:.3f})"
               if "tail_amplitude_theory" in meas else ")"))
    for key in meas:  # log_T{a}_over_T{b} of every pair the analysis measured
        if not (key.startswith("log_T") and key.endswith("_theory")):
            continue
        base = key[: -len("_theory")]
        a, b = base[len("log_T"):].split("_over_T", 1)
        se = meas.get(base + "_se") or float("nan")
        say(f"log(T{a}/T{b}): {meas[base]:.4f} +- {se:.4f} (theory {meas[key]:.4f})")
    for note in res["notes"]:
        shout("!! NOTE: " + note)
    if not plan.ok:
        shout("!! WARNING: the expected finite-time bias is not small against the interval width:")
        for pr in plan.problems:
            shout("!!   " + pr)
    return out
