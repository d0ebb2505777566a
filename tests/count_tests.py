"""Count the test functions of the suite by kind, and print the counts.

    python tests/count_tests.py [--list]

The kinds (tests/conftest.py says how each is written):

* ``smoke``: only shows that something runs; every such test lives in
  tests/test_smoke.py;
* ``bad input``: a bad argument must raise (``pytest.raises``, a ValueError
  or TypeError checked by a shared function), a bad flag must exit with an error, or the
  file or test says so in its name (bad, refused, rejected, invalid, damaged);
* ``stated-rate statistical``: a Monte Carlo check whose docstring states its
  false-alarm rate (``1e-4``, ``1e-5`` ... or "false alarm") or that takes its
  bound from a scipy.stats quantile or the shared fixtures (``z_max``,
  ``t_bound``);
* ``bit-identity``: two routes compared with ``assert_array_equal`` (or said
  to be bit-identical) and nothing else statistical;
* ``exact reference``: a comparison with a closed form, an independent
  computation or a stated numerical-accuracy bound (``assert_allclose``,
  ``pytest.approx``, or a docstring that names the exact value, the
  reference or the round-off bound);
* ``other``: what none of the above recognises (plumbing: shapes, names,
  caching, layout). These are reported, not hidden; a test here that is in
  fact one of the kinds above can say so with a ``Kind:`` line.

A test states its kind itself with a docstring line ``Kind: <kind>``, which
takes precedence; otherwise it is classified from its source, in the order
above (a test that both checks a bad input and a value counts once, as the
first kind that applies). ``--list`` prints every test with its kind.
"""

from __future__ import annotations

import argparse
import ast
import os
import re
from collections import Counter

HERE = os.path.dirname(os.path.abspath(__file__))
KINDS = (
    "exact reference", "stated-rate statistical", "bad input", "bit-identity", "smoke", "other"
)

_RATE = re.compile(r"(false[- ]alarm|\b1e-[4-9]\b|\b[0-9.]+e-[5-9]\b|\brate\b.*\b1e-)", re.I)
_STATS = re.compile(r"\b(stats\.(norm|t|chi2|binom|f|ncx2|ks_2samp|kstest)\b|z_max|t_bound|"
                    r"Z_MAX|z_score|ALPHA|coverage_floor|same_law)")
_EXACT_BODY = re.compile(r"(assert_allclose|approx\(|isclose|quad\(|==\s*-?[0-9])")
_EXACT_DOC = re.compile(r"(exact|closed form|closed-form|reference|round-off|roundoff|"
                        r"equals|identit|scipy|quadrature|to \d+e-\d+|within \d)", re.I)
_TAG = re.compile(r"^\s*Kind:\s*(.+?)\s*$", re.M)


def path_name(path: str, node: ast.FunctionDef) -> str:
    """File name and test name, where a bad-input test usually says what it is."""
    return os.path.basename(path) + "::" + node.name


def classify(path: str, node: ast.FunctionDef, source: str) -> str:
    """The kind of one test function (see the module docstring)."""
    doc = ast.get_docstring(node) or ""
    tag = _TAG.search(doc)
    if tag and tag.group(1).lower() in KINDS:
        return tag.group(1).lower()
    if os.path.basename(path) == "test_smoke.py":
        return "smoke"
    body = ast.get_source_segment(source, node) or ""
    if (any(w in body for w in ("pytest.raises", "SystemExit", "ValueError", "TypeError"))
            or re.search(r"(bad|refus|reject|invalid|damage)", path_name(path, node), re.I)):
        return "bad input"
    if _RATE.search(doc) or _STATS.search(body):
        return "stated-rate statistical"
    if "assert_array_equal" in body or re.search(r"bit[- ](for[- ]bit|identical)", doc, re.I):
        return "bit-identity"
    if _EXACT_BODY.search(body) or _EXACT_DOC.search(doc):
        return "exact reference"
    return "other"


def collect(root: str = HERE):
    """``(relative path, test name, kind)`` for every ``test_*`` function under ``root``."""
    out = []
    for d, _dirs, files in sorted(os.walk(root)):
        for f in sorted(files):
            if not (f.startswith("test_") and f.endswith(".py")):
                continue
            path = os.path.join(d, f)
            source = open(path).read()
            tree = ast.parse(source)
            for node in tree.body:
                if isinstance(node, ast.FunctionDef) and node.name.startswith("test_"):
                    out.append((os.path.relpath(path, root), node.name,
                                classify(path, node, source)))
    return out


def main(argv=None) -> Counter:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--list", action="store_true", help="print every test with its kind")
    args = p.parse_args(argv)
    rows = collect()
    if args.list:
        for path, name, kind in rows:
            print(f"{kind:24s} {path}::{name}")
    counts = Counter(kind for _p, _n, kind in rows)
    width = max(len(k) for k in KINDS)
    for k in KINDS:
        print(f"{k:{width}s} {counts[k]:4d}")
    print(f"{'total':{width}s} {len(rows):4d}")
    return counts


if __name__ == "__main__":
    main()
