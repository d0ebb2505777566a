"""The theory tour example runs with tiny arguments and writes its JSON and figure."""

import importlib.util
import json
import pathlib

import pytest


@pytest.mark.slow
def test_theory_tour_runs(tmp_path, mixture_temperature_law):
    path = pathlib.Path(__file__).resolve().parents[2] / "examples" / "theory_tour.py"
    spec = importlib.util.spec_from_file_location("theory_tour", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    js, png = tmp_path / "out.json", tmp_path / "tour.png"
    out = mod.main(["--json", str(js), "--plot", str(png), "--num", "2000", "--steps", "50"])
    assert png.stat().st_size > 1000
    saved = json.loads(js.read_text())
    assert saved["appendixB_theta"] == out["appendixB_theta"]
    # the printed theory against the closed forms written out here (the reference sheet):
    # theta = (1 - Q)^2 / (1 - Q^2 - 2 P (1 - P)) at the tour's P = 0.025, Q = -0.95, and the
    # mixture's late-time T1/T2, the positive root of a21 R^2 + (a11 - a22) R - a12 = 0
    P, Q = 0.025, -0.95
    assert out["appendixB_theta"] == pytest.approx((1 - Q) ** 2 / (1 - Q**2 - 2 * P * (1 - P)),
                                                   rel=1e-12)
    root, _, _ = mixture_temperature_law(1e3, 1.0, 0.5, 0.95, 0.95, 0.95)
    assert out["mixture_T1/T2_m1/m2=1000_p=0.5_r=0.95"] == pytest.approx(root, rel=1e-10)
    assert abs(saved["batch_velocity_tail_exponent_r0.5"]["f=0.5"] - 5.0) < 1e-9
