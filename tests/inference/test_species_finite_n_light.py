"""The finite-N law and checks of benchmarks/species_finite_n_light.py (docs/theory.md §10.3).

The page's tables are rebuilt from its json by tests/benchmarks/test_generated_blocks.py;
these tests check the script's own arithmetic on inputs with a known answer (exact
identities, no sampling, so no false-alarm rate to state).
"""

from __future__ import annotations

import math
import os
import sys

import pytest
from scipy import special, stats

BENCH = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(
    __file__)))), "benchmarks")
sys.path.insert(0, BENCH)

import species_finite_n_light as fl  # noqa: E402


def _runs(law, gamma, se=0.1):
    """Synthetic runs whose joint values lie exactly on ``reference + law(N)``."""
    ref = {a: {k: 10.0 for k in fl.KEYS} for a in ("1", "2")}
    runs = {}
    for i, (N, E) in enumerate(((2500, 64), (10000, 64), (40000, 16), (20000, 32))):
        shift = law * (fl.N_REF / (N // 2)) ** gamma
        sp = {a: {k: {"joint": 10.0 + shift, "joint_se": se, "replicas": []} for k in fl.KEYS}
              for a in ("1", "2")}
        runs[f"r{i}"] = {"N": N, "E": E, "seed": 100 + i, "species": sp}
    return {"runs": runs, "pseudo_true": ref}


@pytest.mark.parametrize("gamma", fl.GAMMAS)
def test_law_fit_recovers_an_exact_law(gamma):
    """Offsets exactly on ``b (N_ref/N_a)^gamma`` give back ``b`` and ``gamma`` with zero
    chi-square, and the one-ensemble sd ``se sqrt(E) (N_a/N_ref)^(1/2)`` averaged over the
    runs."""
    data = _runs(0.3, gamma)
    b, se, chi2, dof, sd1, g = fl.finite_n_law(data, "1", "n_beta")
    assert g == gamma
    assert b == pytest.approx(0.3, abs=1e-12)
    assert chi2 == pytest.approx(0.0, abs=1e-20)
    assert dof == 3 and se > 0
    want = sum(0.1 * math.sqrt(r["E"]) * math.sqrt((r["N"] // 2) / fl.N_REF)
               for r in data["runs"].values()) / 4
    assert sd1 == pytest.approx(want, rel=1e-12)


def test_law_uses_the_grid_converged_reference():
    """Where the json holds grid-converged pseudo-true values the offsets are taken from
    them, not from the planner's."""
    data = _runs(0.0, 0.0)
    data["pseudo_true_grid"] = {"extrapolated": {a: {k: 9.9 for k in fl.KEYS}
                                                 for a in ("1", "2")}}
    b, *_ = fl.finite_n_law(data, "1", "n_beta", 0.0)
    assert b == pytest.approx(0.1, abs=1e-12)


@pytest.mark.parametrize("R", [2, 8, 24, 30, 64])
def test_binomial_floor_is_the_1e4_quantile(R):
    """``P(X < floor) <= 1e-4 < P(X < floor + 1)`` for X ~ Binomial(R, 0.95)."""
    k = fl._binom_floor(R)
    assert (k == 0 or stats.binom.cdf(k - 1, R, 0.95) <= 1e-4)
    assert k == R or stats.binom.cdf(k, R, 0.95) > 1e-4


@pytest.mark.parametrize("n", [3.0, 13.5, 200.0])
def test_n_of_D_inverts_the_gamma_shape_equation(n):
    """``log alpha - psi(alpha) = D`` at ``alpha = n/2`` gives back n."""
    D = math.log(n / 2) - float(special.digamma(n / 2))
    assert fl._n_of_D(D) == pytest.approx(n, rel=1e-10)
