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
* ``exact reference``: a comparison (``assert_allclose``, ``pytest.approx``,
  ``isclose``, ``assert_array_almost_equal``) with a named independent
  reference that the test's own code calls: mpmath, scipy's special functions,
  quadrature or a distribution's pdf/cdf/moments, a closed form of
  ``superstat.theory``, or a function the test file defines whose name says
  it is the reference (``*exact*``, ``*reference*``, ``*closed_form*``,
  ``*analytic*``). A docstring alone ("exactly", "the exact value") does not
  make one: without the reference in the code the test counts as ``other``
  unless it states ``Kind: exact reference`` itself;
* ``other``: what none of the above recognises (plumbing: shapes, names,
  caching, layout). These are reported, not hidden; a test here that is in
  fact one of the kinds above can say so with a ``Kind:`` line.

A test states its kind itself with a docstring line ``Kind: <kind>``, which
takes precedence; otherwise it is classified from its source, in the order
above (a test that both checks a bad input and a value counts once, as the
first kind that applies). ``--list`` prints every test with its kind, and for
an exact reference the reference found (or ``Kind:`` when the test states
it); the summary says how many exact references each route gave.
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
#: a numerical comparison
_COMPARE = re.compile(r"(assert_allclose|approx\(|isclose\(|assert_array_almost_equal|"
                      r"assert_almost_equal)")
#: modules whose functions are independent references: arbitrary precision, special
#: functions and quadrature, the closed forms of the theory
_REF_MODULES = ("mpmath", "scipy.special", "scipy.integrate", "superstat.theory")
#: methods of a scipy.stats distribution that give its exact law or moments
_STATS_EXACT = {"pdf", "cdf", "sf", "ppf", "isf", "logpdf", "logcdf", "logsf", "moment",
                "mean", "var", "std", "expect", "entropy"}
#: a function of the test file that is the reference by its name
_REF_NAME = re.compile(r"(exact|reference|closed_form|analytic)")
_TAG = re.compile(r"^\s*Kind:\s*(.+?)\s*$", re.M)


def path_name(path: str, node: ast.FunctionDef) -> str:
    """File name and test name, where a bad-input test usually says what it is."""
    return os.path.basename(path) + "::" + node.name


def classify(path: str, node: ast.FunctionDef, source: str, refs=None) -> str:
    """The kind of one test function (see the module docstring); ``refs``: the file's
    :func:`references` (found from ``source`` when not given)."""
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
    if refs is None:
        refs = references(ast.parse(source))
    if exact_reference(node, source, refs):
        return "exact reference"
    return "other"


def _is_ref_module(mod: str) -> bool:
    return any(mod == m or mod.startswith(m + ".") for m in _REF_MODULES)


def references(tree: ast.Module) -> tuple[set, set, set]:
    """``(functions, modules, stats)`` of a test file that are independent references:
    names imported from :data:`_REF_MODULES` and the file's own functions named as
    references (``functions``); local names of those modules (``modules``) and of
    scipy.stats (``stats``, whose distributions' exact methods count)."""
    funcs, mods = set(), set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if _is_ref_module(a.name):
                    mods.add(a.asname or a.name)
        elif isinstance(node, ast.ImportFrom) and node.module:
            for a in node.names:
                if _is_ref_module(node.module):  # a function (or a submodule) of one
                    funcs.add(a.asname or a.name)
                    mods.add(a.asname or a.name)
                elif _is_ref_module(f"{node.module}.{a.name}"):
                    mods.add(a.asname or a.name)
    for node in tree.body:
        if (isinstance(node, ast.FunctionDef) and not node.name.startswith("test_")
                and _REF_NAME.search(node.name)):
            funcs.add(node.name)
    return funcs, mods, _stats_names(tree)


def _stats_names(tree: ast.Module) -> set:
    """Local names of scipy.stats in a file (``import scipy.stats as st``, ``from scipy
    import stats``)."""
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.asname or a.name for a in node.names if a.name == "scipy.stats"}
        elif isinstance(node, ast.ImportFrom) and node.module == "scipy":
            out |= {a.asname or a.name for a in node.names if a.name == "stats"}
    return out


def _root(expr) -> str:
    """The dotted name of an attribute chain (``a.b.c``), or "" when it is not one."""
    parts = []
    while isinstance(expr, ast.Attribute):
        parts.append(expr.attr)
        expr = expr.value
    if not isinstance(expr, ast.Name):
        return ""
    return ".".join([expr.id, *reversed(parts)])


def exact_reference(node: ast.FunctionDef, source: str, refs: tuple) -> str | None:
    """The named reference a test compares with, or None: its code must both compare
    (an ``assert`` or a numerical comparison) and call the reference (see the module
    docstring); the test's name and docstring are not read."""
    funcs, mods, stats_names = refs
    body = "\n".join(ast.get_source_segment(source, s) or "" for s in node.body)
    if not (_COMPARE.search(body) or any(isinstance(n, ast.Assert) for n in ast.walk(node))):
        return None
    for n in ast.walk(node):
        if not isinstance(n, ast.Call):
            continue
        name = _root(n.func)
        if not name:
            continue
        head, _, rest = name.partition(".")
        if name in funcs or (rest and head in mods):
            return name
        if (isinstance(n.func, ast.Attribute) and n.func.attr in _STATS_EXACT
                and head in stats_names and name.count(".") == 2):
            return name
    return None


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
            refs = references(tree)
            for node in tree.body:
                if isinstance(node, ast.FunctionDef) and node.name.startswith("test_"):
                    tag = _TAG.search(ast.get_docstring(node) or "")
                    why = "Kind:" if tag else exact_reference(node, source, refs) or ""
                    out.append((os.path.relpath(path, root), node.name,
                                classify(path, node, source, refs), why))
    return out


def main(argv=None) -> Counter:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--list", action="store_true", help="print every test with its kind")
    args = p.parse_args(argv)
    rows = collect()
    if args.list:
        for path, name, kind, why in rows:
            print(f"{kind:24s} {path}::{name}" + (f"  [{why}]" if kind == "exact reference"
                                                  else ""))
    counts = Counter(kind for _p, _n, kind, _w in rows)
    width = max(len(k) for k in KINDS)
    for k in KINDS:
        print(f"{k:{width}s} {counts[k]:4d}")
    print(f"{'total':{width}s} {len(rows):4d}")
    tagged = sum(kind == "exact reference" and why == "Kind:" for _p, _n, kind, why in rows)
    print(f"exact references: {counts['exact reference'] - tagged} found in the code (a "
          "comparison and a call of a named reference in the same test; the call is not "
          f"traced to the comparison), {tagged} stated by a Kind: line")
    return counts


if __name__ == "__main__":
    main()
