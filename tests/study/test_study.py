"""The one Python path: scheme objects, :func:`superstat.plan`, :func:`superstat.beck_test`.

The script ``examples/beck_n3.py`` is a thin command line over ``beck_test``:
for one seed the Python call and the script must write the same JSON, key by
key and value by value (the timings apart), which is what makes the printed
and saved results of the main job the library's own.
"""

import importlib.util
import json
from pathlib import Path

import pytest

import superstat
from superstat import Batch, Exact, Impurity, Mixture, PureGas
from superstat.collisions.schemes import as_scheme

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "examples" / "beck_n3.py"
TIMINGS = {"runtime_s"}


def _compare(a, b, path=""):
    """Every key of ``a`` and ``b`` equal, in the same order, except the timings."""
    if isinstance(a, dict):
        assert list(a) == list(b), (path, list(a), list(b))
        for k in a:
            if k not in TIMINGS:
                _compare(a[k], b[k], f"{path}/{k}")
    elif isinstance(a, list):
        assert len(a) == len(b), path
        for i, (u, v) in enumerate(zip(a, b, strict=True)):
            _compare(u, v, f"{path}[{i}]")
    else:
        assert a == b, (path, a, b)


def test_schemes_are_frozen_validated_objects():
    """Batch(fraction) is validated on construction; the short names map to the objects;
    a fraction with the exact scheme is refused, not ignored."""
    assert Batch(0.05).fraction == 0.05 and Exact().fraction is None
    assert as_scheme("batch") == Batch() and as_scheme(None) == Exact()
    assert as_scheme("batch", fraction=0.1) == Batch(0.1)
    for bad in (0.0, -0.1, 1.5, float("nan"), [0.1, 0.2]):
        with pytest.raises(ValueError, match="fraction"):
            Batch(bad)
    with pytest.raises(ValueError, match="fraction"):
        as_scheme("exact", fraction=0.1)
    with pytest.raises(ValueError, match="scheme"):
        as_scheme("euler")
    import dataclasses

    with pytest.raises(dataclasses.FrozenInstanceError):
        Batch(0.1).fraction = 0.2


def test_simulate_takes_a_scheme_object():
    """``simulate(scheme=Batch(f))`` is the same run as ``method="batch", fraction=f``
    (same key: bit-identical); giving both is refused."""
    import jax
    import numpy as np

    kw = {"n_particles": 256, "times": [1.0], "dtype": "float32", "observe": ("velocities",)}
    a = superstat.simulate(jax.random.key(0), PureGas(0.5), scheme=Batch(0.1), **kw)
    b = superstat.simulate(jax.random.key(0), PureGas(0.5), method="batch", fraction=0.1, **kw)
    np.testing.assert_array_equal(np.asarray(a.velocities), np.asarray(b.velocities))
    assert a.scheme == Batch(0.1)
    with pytest.raises(ValueError, match="scheme= or method="):
        superstat.simulate(jax.random.key(0), PureGas(0.5), scheme=Exact(), method="exact", **kw)


def test_one_plan_type_for_every_scene():
    """The pure gas, a mixture and an impurity each plan into one Plan type, with the same
    fields per species; the pure gas's truth is the scaling state's (n = 3, sigma = 2)."""
    p = superstat.plan(PureGas(0.5), n_particles=2000, n_ensembles=4, t=20.0)
    assert isinstance(p, superstat.Plan) and p.species == ("gas",)
    assert p.truth["gas"] == {"n_velocities": 3.0, "sigma_tail": 2.0, "n_beta": 3.0}
    assert p.chosen == () and p.t == 20.0 and p.scheme == Exact()
    assert not p.ok  # t = 20 is far too short at r = 0.5: the bias rule fails
    for a in p.species:  # the total bias is the sum of its causes
        for k, v in p.bias[a].items():
            assert v == pytest.approx(p.bias_time[a][k] + p.bias_finite_n[a][k], abs=1e-12)
    m = superstat.plan(Mixture(1.0, 4.0, 0.5, 0.5, 0.5, 0.5), n_particles=2000,
                       n_ensembles=4, t=20.0)
    assert m.species == ("1", "2") and type(m) is type(p)
    i = superstat.plan(Impurity(0.5, 0.5, 3.0), n_particles=2000, n_ensembles=4, t=20.0)
    assert i.species == ("fluid", "impurity") and i.n_impurities == 2000
    for plan in (p, m, i):
        json.dumps(plan.to_dict())
        assert plan.table().count("\n") >= 1 + 3 * len(plan.species)


def test_plan_refusals_name_the_parameter():
    with pytest.raises(ValueError, match="n_impurities"):
        superstat.plan(PureGas(0.5), n_impurities=10)
    with pytest.raises(ValueError, match="n_impurities"):
        superstat.plan(Mixture(1.0, 4.0, 0.5, 0.5, 0.5, 0.5), n_impurities=10)
    with pytest.raises(ValueError, match="q"):
        superstat.plan(PureGas(0.5), q=1.5)
    with pytest.raises(ValueError, match="backend"):
        superstat.plan(PureGas(0.5), backend="gpu")
    with pytest.raises(TypeError, match="planner"):
        superstat.plan(object())


def test_beck_test_refuses_before_work(monkeypatch):
    """Bad options and a plan of another scene are refused before anything is simulated."""
    import superstat.collisions as col

    def boom(*a, **k):
        raise AssertionError("simulate reached")

    monkeypatch.setattr(col, "simulate", boom)
    p = superstat.plan(PureGas(0.5), n_particles=2000, n_ensembles=4, t=20.0)
    for kw, word in ((dict(seed=-1), "seed"), (dict(seed=1.5), "seed"),
                     (dict(num_samples=0), "num_samples"), (dict(num_chains=1), "num_chains"),
                     (dict(inference="bogus"), "inference"), (dict(prior="flat"), "prior")):
        with pytest.raises(ValueError, match=word):
            superstat.beck_test(PureGas(0.5), plan=p, **kw)
    with pytest.raises(ValueError, match="plan is for"):
        superstat.beck_test(PureGas(0.3), plan=p)
    with pytest.raises(ValueError, match="given with a plan"):
        superstat.beck_test(PureGas(0.5), plan=p, t=30.0)
    # the planner chose t and N for a budget it cannot meet: said, with the cost, before running
    poor = superstat.plan(PureGas(0.5), budget_s=1e-6)
    assert not poor.within_budget and poor.chosen
    with pytest.raises(ValueError, match="budget_s"):
        superstat.beck_test(PureGas(0.5), plan=poor)


def _script_json(tmp_path, args, capsys):
    """The script's ``main(argv)`` run in this process, as its command line calls it.

    In-process, so that both sides share one BLAS and one XLA configuration (an xdist
    worker runs OpenBLAS on one thread, a fresh interpreter on every core, and a sum
    reduced in another order differs in its last bits)."""
    spec = importlib.util.spec_from_file_location("beck_n3_script", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = tmp_path / "out.json"
    capsys.readouterr()
    mod.main([*args, "--no-figures", "--json", str(out)])
    return json.loads(out.read_text()), capsys.readouterr().out


def test_python_call_and_script_write_the_same_json(tmp_path, capsys):
    """Pure gas, one seed: ``beck_test(...).to_dict()`` equals the script's JSON key by key
    (timings apart), and ``.table()`` is the script's printout."""
    sizes = ["--particles", "2000", "--ensembles", "4", "--t", "20", "--samples", "400",
             "--warmup", "200", "--seed", "5"]
    from_script, stdout = _script_json(tmp_path, sizes, capsys)
    res = superstat.beck_test(PureGas(0.5), seed=5, n_particles=2000, n_ensembles=4, t=20.0,
                              num_samples=400, num_warmup=200)
    _compare(res.to_dict(), from_script)

    def untimed(text):  # the first and last lines carry the timings
        lines = text.strip().splitlines()
        return [lines[0].split("; plan")[0]] + lines[1:-1]

    assert untimed(res.table()) == untimed(stdout)
    paths = res.plot(tmp_path / "figs")
    assert all(Path(p).stat().st_size > 1000 for p in paths)


@pytest.mark.slow
@pytest.mark.parametrize("scene_args, scene", [
    (["--scene", "mixture", "--mass-ratio", "4", "--p", "0.5", "--r", "0.5"],
     Mixture(1.0, 4.0, 0.5, 0.5, 0.5, 0.5)),
    (["--scene", "impurity", "--r", "0.5", "--r0", "0.5", "--impurity-mass", "3"],
     Impurity(0.5, 0.5, 3.0)),
])
def test_python_call_and_script_agree_on_species_scenes(tmp_path, scene_args, scene, capsys):
    """Mixture and impurity: the same JSON from the Python call and the script."""
    sizes = ["--particles", "3000", "--ensembles", "4", "--t", "20", "--samples", "400",
             "--warmup", "200", "--seed", "2"]
    from_script, _ = _script_json(tmp_path, scene_args + sizes, capsys)
    res = superstat.beck_test(scene, seed=2, n_particles=3000, n_ensembles=4, t=20.0,
                              num_samples=400, num_warmup=200)
    _compare(res.to_dict(), from_script)
