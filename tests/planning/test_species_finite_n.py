"""The measured finite-N law of a species in the species planner (docs/theory.md §10.3)."""

from __future__ import annotations

import math

import pytest

from superstat.planning import species_plan as sp
from superstat.scenes import Impurity, Mixture

APPB = Mixture(1.0, 1000.0, 0.5, 0.95, 0.95, 0.95)
TABLE = sp.FINITE_N_MEASURED[("Mixture", (1.0, 1000.0, 0.5, 0.95, 0.95, 0.95))]


def test_measured_law_scales_as_stated():
    """At the reference size the bias is the table's value and the interval sd its one-ensemble
    sd over sqrt(E); at 4 times the particles the bias scales by 4^-exponent (the quantity's
    own) and the sd by 1/2 (identities of the stated law)."""
    ref = TABLE["reference_particles"]
    for E in (4, 8):
        bias, sd = sp.finite_n_measured(APPB, {"1": ref, "2": ref}, E)
        b4, sd4 = sp.finite_n_measured(APPB, {"1": 4 * ref, "2": 4 * ref}, E)
        for a in ("1", "2"):
            for k in sp.KEYS:
                b0 = TABLE["species"][a]["bias"][k]
                s0 = TABLE["species"][a]["sd_one_ensemble"][k]
                gam = TABLE["species"][a]["exponent"][k]
                assert bias[a][k] == pytest.approx(b0, rel=1e-12)
                assert sd[a][k] == pytest.approx(s0 / math.sqrt(E), rel=1e-12)
                assert b4[a][k] == pytest.approx(bias[a][k] * 4.0 ** -gam, rel=1e-12, abs=0)
                assert sd4[a][k] == pytest.approx(sd[a][k] / 2.0, rel=1e-12)


def test_unmeasured_scenes_have_no_prediction():
    """Another mass ratio, another restitution, an impurity scene: no measured law (None)."""
    for scene in (Mixture(1.0, 100.0, 0.5, 0.95, 0.95, 0.95),
                  Mixture(1.0, 1000.0, 0.5, 0.9, 0.95, 0.95), Impurity(0.5, 0.5, 3.0)):
        names = ("fluid", "impurity") if isinstance(scene, Impurity) else ("1", "2")
        assert sp.finite_n_measured(scene, dict.fromkeys(names, 5000), 8) is None


def test_notes_name_the_quantity_and_what_more_particles_do(monkeypatch):
    """A shift above half the sd gives one note naming the species and the quantity, its ratio
    to the sd, and what more particles do, by the measured exponent gamma of the shift
    (N^-gamma against the sd's N^-1/2): gamma > 1/2, the factor (2 ratio)^(1/(gamma - 1/2))
    that brings it to half the sd; 0 < gamma <= 1/2, no particle number does; gamma = 0,
    it does not fall at all. A shift below half the sd gives none. Each branch is run:
    the table's own exponents (1 for n_velocities, 0 for n_beta) and one set to 1/2."""
    sd = {"n_velocities": 1.0, "n_beta": 1.0, "sigma_tail": 1.0}
    exps = TABLE["species"]["1"]["exponent"]
    assert exps["n_velocities"] > 0.5 and exps["n_beta"] == 0.0
    bias = {"n_velocities": 0.6, "n_beta": 0.1, "sigma_tail": 0.0}
    notes = sp._finite_n_notes(APPB, "1", bias, sd, 5000, 8, 30.0, 10000)
    assert len(notes) == 1
    assert "species 1, n_velocities" in notes[0] and "0.60 of the interval's sd" in notes[0]
    grow = (2 * 0.6) ** (1.0 / (exps["n_velocities"] - 0.5))
    assert f"at {grow:.3g} times the particles (n_particles = {10000 * grow:.3g}" in notes[0]
    notes = sp._finite_n_notes(APPB, "1", dict(bias, n_beta=0.7), sd, 5000, 8, 30.0, 10000)
    assert len(notes) == 2 and "species 1, n_beta" in notes[1]
    assert "it does not fall with more particles" in notes[1]
    monkeypatch.setitem(exps, "n_velocities", 0.5)
    notes = sp._finite_n_notes(APPB, "1", bias, sd, 5000, 8, 30.0, 10000)
    assert len(notes) == 1 and "it falls no faster than the sd" in notes[0]


@pytest.mark.slow
@pytest.mark.xdist_group("appendix_b_plan")  # one worker plans the scene for the group
def test_plan_of_the_measured_scene_carries_the_law():
    """plan_species_run on the Appendix B scene at sizes other than the planner's own (where
    no replica calibration applies, superstat.planning.species_calibration) reports, per
    species, the measured law at its sizes (equal to finite_n_measured's, an identity), a
    note for every quantity whose shift exceeds half the measured sd, and one saying that
    the intervals are not calibrated."""
    p = sp.plan_species_run(APPB, backend="numba", n_particles=12000)
    counts = {"1": p.n_particles // 2, "2": p.n_particles - p.n_particles // 2}
    bias, sd = sp.finite_n_measured(APPB, counts, p.n_ensembles)
    n_over = 0
    for a in ("1", "2"):
        assert p.species[a]["calibration"] is None
        assert p.species[a]["bias_finite_n"] == bias[a]
        assert p.species[a]["sd_measured"] == sd[a]
        n_over += sum(abs(bias[a][k]) > 0.5 * sd[a][k] for k in sp.KEYS)
    assert len(p.finite_n_notes) == n_over + 1
    assert "no finite-N calibration" in p.finite_n_notes[-1]
