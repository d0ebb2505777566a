"""The theory tour example runs with tiny arguments and writes its JSON and figure."""

import importlib.util
import json
import pathlib

import pytest


@pytest.mark.slow
def test_theory_tour_runs(tmp_path):
    path = pathlib.Path(__file__).resolve().parents[2] / "examples" / "theory_tour.py"
    spec = importlib.util.spec_from_file_location("theory_tour", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    js, png = tmp_path / "out.json", tmp_path / "tour.png"
    out = mod.main(["--json", str(js), "--plot", str(png), "--num", "2000", "--steps", "50"])
    assert png.stat().st_size > 1000
    saved = json.loads(js.read_text())
    assert saved["appendixB_theta"] == out["appendixB_theta"]
    assert abs(saved["batch_velocity_tail_exponent_r0.5"]["f=0.5"] - 5.0) < 1e-9
