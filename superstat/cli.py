"""The ``superstat`` command.

``superstat series FILE [--column NAME] [--json out.json] [--plot DIR]``: the
superstatistics of one series (:func:`superstat.inference.analyze_series`).
Reads ``.csv`` (a named column, or a number counted from 1), ``.npy`` or plain
text (:mod:`superstat.series_io`); says how many values it dropped and why;
prints the table of the result; writes its JSON and its three figures when
asked.

Treatments (docs/series.md):

- missing values (blank cells, ``nan``, ``NA``, non-finite numbers): dropped
  and counted, the series closed up over the gaps;
- a non-zero mean or a trend slower than the window: removed, each window's
  own mean is subtracted (``--no-demean`` keeps a known zero mean);
- outliers: kept (a spike gives its window a small beta; the classes' tails
  must explain it), and windows whose beta is over 1000 times from the median
  are counted in a note;
- too short a series (under 100 values or under 20 windows), a constant
  series or a constant stretch as long as a window: refused, naming the problem.

Exit status 0 on success, 2 on bad input (with the reason on stderr). Every
flag, the output paths (``--json`` a file in a writable folder, ``--plot`` a
folder that exists or can be created) and the file itself are checked before
the numerical stack (jax, numpyro) is imported, so a refusal is quick.
"""

from __future__ import annotations

import argparse
import json
import sys

from superstat.reporting import integer, output_file, output_folder

__all__ = ["main", "build_parser"]


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="superstat",
                                description="Superstatistics of granular gases and of series.")
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("series", help="superstatistics of one series read from a file",
                       description=__doc__.split("\n\n")[1])
    s.add_argument("file", help=".csv, .npy or plain text")
    s.add_argument("--column", default=None,
                   help="column name (CSV with a header) or number counted from 1")
    s.add_argument("--json", default=None, type=output_file,
                   help="write the result as JSON to this file")
    s.add_argument("--plot", default=None, type=output_folder,
                   help="write the three figures into this folder")
    s.add_argument("--T", type=integer(2), default=None,
                   help="window length in samples (default: local-kurtosis criterion)")
    s.add_argument("--classes", nargs="+", default=None,
                   choices=["chi2", "inv_chi2", "lognormal"],
                   help="classes to fit and compare (default: all three)")
    s.add_argument("--correlation", default="acf", choices=["acf", "thin", "none"])
    s.add_argument("--no-demean", action="store_true",
                   help="the series has a known zero mean: do not subtract window means")
    s.add_argument("--method", default="grid", choices=["grid", "nuts"],
                   help="grid quadrature (seconds, default) or NUTS with PSIS-LOO (minutes)")
    s.add_argument("--seed", type=integer(0), default=0)
    return p


def _series(args) -> int:
    from superstat.series_io import load_series

    try:
        loaded = load_series(args.file, args.column)
    except (ValueError, OSError) as exc:
        print(f"superstat series: error: {exc}", file=sys.stderr)
        return 2
    print(loaded.report())
    # the numerical stack only now, once the flags and the file are checked
    from superstat.inference.timeseries import CLASSES, analyze_series

    kw = {"T": args.T, "seed": args.seed, "correlation": args.correlation,
          "demean": not args.no_demean, "classes": tuple(args.classes or CLASSES),
          "method": args.method}
    try:
        res = analyze_series(loaded.values, **kw)
    except ValueError as exc:
        print(f"superstat series: error: {exc}", file=sys.stderr)
        return 2
    print(res.table())
    if args.json:
        out = res.to_dict()
        out["input"] = {"file": loaded.path, "column": loaded.column, "n_read": loaded.n_read,
                        "dropped": loaded.dropped}
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)
        print(f"JSON written to {args.json}")
    if args.plot:
        paths = res.plot(args.plot)
        print("figures: " + ", ".join(paths))
    return 0


def main(argv=None) -> int:
    """Entry point of the ``superstat`` console command; returns the exit status."""
    args = build_parser().parse_args(argv)
    if args.command == "series":
        return _series(args)
    return 2  # pragma: no cover - argparse requires a command


if __name__ == "__main__":
    sys.exit(main())
