"""The package's shape: no import cycles between its modules, one state per scheme."""

from __future__ import annotations

import ast
from pathlib import Path

import jax

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "superstat"


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _top_level_imports(path: Path, name: str, modules: set, *, everywhere=False) -> set:
    """Project modules imported at module level (``everywhere``: also inside functions)."""
    tree = ast.parse(path.read_text())
    out = set()
    pkg = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    for node in (ast.walk(tree) if everywhere else tree.body):
        targets = []
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = pkg.split(".")[: len(pkg.split(".")) - (node.level - 1)]
                base = ".".join(up + ([base] if base else []))
            subs = [f"{base}.{a.name}" for a in node.names if f"{base}.{a.name}" in modules]
            # "from pkg import sub" depends on the submodule; "from mod import f" on mod
            targets = subs if len(subs) == len(node.names) else [base] + subs
        for t in targets:
            # a module's own ancestor packages are always initialised first: not an edge
            if t in modules and t != name and not name.startswith(t + "."):
                out.add(t)
    return out


def test_no_import_cycles_between_modules():
    """Module-level imports inside superstat/ form a DAG. Edges: ``import a.b`` and
    ``from a import b`` (b a module) to ``a.b``, ``from a import f`` to ``a``; a module's
    own parent packages are not edges (Python initialises them first), imports inside
    functions are not counted (deferred on purpose)."""
    assert not _cycles(everywhere=False), _cycles(everywhere=False)


def _cycles(everywhere: bool) -> list:
    files = [p for p in PKG.rglob("*.py")]
    modules = {_module_name(p) for p in files}
    graph = {_module_name(p): _top_level_imports(p, _module_name(p), modules,
                                                 everywhere=everywhere) for p in files}
    state, stack, cycles = {}, [], []

    def visit(u):
        state[u] = 1
        stack.append(u)
        for v in sorted(graph[u]):
            if state.get(v) == 1:
                cycles.append(stack[stack.index(v):] + [v])
            elif state.get(v) is None:
                visit(v)
        stack.pop()
        state[u] = 2

    for m in sorted(graph):
        if state.get(m) is None:
            visit(m)
    return cycles


def test_no_import_cycles_also_inside_functions():
    """The same graph with every import, also those made inside functions, is a DAG: a
    deferred import is a choice of when to pay, never a way round a cycle."""
    assert not _cycles(everywhere=True), _cycles(everywhere=True)


def test_no_import_through_the_root_package():
    """Inside superstat/ no module imports the root package (``import superstat``,
    ``from superstat import x``): each names the module it needs, so no arrow runs up the
    layers through the root's re-exports. Docstring examples are not code and not counted."""
    bad = []
    for p in PKG.rglob("*.py"):
        if p == PKG / "__init__.py":
            continue
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, ast.Import) and any(a.name == "superstat" for a in node.names):
                bad.append(f"{p.relative_to(ROOT)}:{node.lineno}: import superstat")
            if isinstance(node, ast.ImportFrom) and node.module == "superstat" and not node.level:
                bad.append(f"{p.relative_to(ROOT)}:{node.lineno}: from superstat import ...")
    assert not bad, bad


def test_top_level_surface_is_small_and_resolves():
    """The top level holds what a user starts from, and every name in it resolves."""
    import superstat

    for name in superstat.__all__:
        assert getattr(superstat, name) is not None, name
    for start in ("PureGas", "Mixture", "Impurity", "Exact", "Batch", "simulate", "plan",
                  "beck_test", "fit", "analyze_series", "simulate_langevin", "enable_x64",
                  "enable_compilation_cache"):
        assert start in superstat.__all__, start
    classes = [n for n in superstat.__all__ if n[:1].isupper()]
    assert len(superstat.__all__) <= 32 and len(classes) <= 10, superstat.__all__


def test_each_subpackage_states_its_all():
    """Every subpackage of superstat/ states ``__all__``, and every name in it resolves."""
    import importlib

    for init in sorted(PKG.glob("*/__init__.py")):
        mod = importlib.import_module(_module_name(init))
        assert hasattr(mod, "__all__"), mod.__name__
        for name in mod.__all__:
            assert hasattr(mod, name), (mod.__name__, name)


def test_each_scheme_has_its_own_state():
    """The batch state carries no exact-scheme fields; both start from the same rows."""
    from superstat.collisions import BatchState, ExactState, init, make_config
    from superstat.scenes import PureGas

    assert set(BatchState._fields) == {"x", "log_v0", "block", "within", "n_steps", "counts",
                                       "S_exp"}
    assert set(ExactState._fields) == set(BatchState._fields) | {"pending", "table"}
    key = jax.random.key(3)
    sb = init(key, PureGas(r=0.5), make_config(PureGas(r=0.5), n_particles=64, method="batch"))
    se = init(key, PureGas(r=0.5), make_config(PureGas(r=0.5), n_particles=64, method="exact"))
    assert isinstance(sb, BatchState) and isinstance(se, ExactState)
    assert (sb.x == se.x).all()
