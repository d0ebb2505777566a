"""fit(): the Beck test on Gaussian data, light calibration, precision, diagnostics, SVI
convergence."""

import numpy as np
import pytest

from superstat.inference import DiagnosticsWarning, PrecisionWarning, beck_verdict, fit
from superstat.models import beck_marginal


@pytest.mark.slow
def test_gaussian_data_excludes_n3():
    """On 5000 Gaussian points the posterior of n is large (its 95% HDI lies above
    20) and the Beck test excludes n = 3 with a decisive Bayes factor."""
    v = np.random.default_rng(0).standard_normal(5000)
    r = fit(beck_marginal, v, seed=1)
    assert r.ok, r.problems
    assert r.summary["n"].hdi95[0] > 20
    bt = beck_verdict(r.draws("n"))
    assert not bt.three_in_hdi95
    assert bt.log10_bf_n3 < -5


@pytest.mark.parametrize("n_true", [1.5, pytest.param(30.0, marks=pytest.mark.slow)])
def test_light_calibration(n_true):
    """One synthetic Student-t set per n, fitted by the default method: the truth lies
    within 4.4 posterior sd of the posterior mean (two-sided false-alarm 1e-5 if the
    posterior is close to normal). Coverage over many seeds: test_default_coverage in
    tests/inference/test_fit_coverage.py (slow)."""
    rng = np.random.default_rng(int(n_true * 10))
    v = 2.0 * rng.standard_t(n_true, 20_000)
    r = fit(beck_marginal, v, seed=2, model_kwargs={"scale_guess": 2.0})
    assert r.ok, r.problems
    s = r.summary["n"]
    assert abs(s.mean - n_true) < 4.4 * s.sd


def test_float32_sum_is_too_coarse_for_large_n():
    """Why large data need float64: the float32 log-likelihood of 10^6 points
    (about -1.8e6 nat) is resolved only to its float32 spacing, 0.125 nat, the size
    of the energy errors NUTS accepts or rejects on, whatever the order of the sum;
    the float64 sum is within (N - 1) u64 sum|l_i| of math.fsum of the float64
    terms (exact to one rounding): Higham's bound for any order of summation,
    2e-4 nat here, far below that scale. A sum done in float32 anywhere would be
    off by more (its own spacing is 0.125 nat)."""
    import math

    import jax.numpy as jnp
    import numpyro.distributions as dist

    v = np.random.default_rng(0).standard_t(3, 1_000_000)
    exact = math.fsum(np.asarray(dist.StudentT(3.0).log_prob(jnp.asarray(v, jnp.float64))))
    lp32 = float(jnp.sum(dist.StudentT(jnp.float32(3.0)).log_prob(jnp.asarray(v, jnp.float32))))
    lp64 = float(jnp.sum(dist.StudentT(3.0).log_prob(jnp.asarray(v, jnp.float64))))
    assert abs(np.spacing(np.float32(lp32))) >= 0.1
    l_abs = math.fsum(np.abs(np.asarray(dist.StudentT(3.0).log_prob(jnp.asarray(v)))))
    bound64 = (v.size - 1) * np.finfo(np.float64).eps / 2 * l_abs
    assert bound64 < 1e-3  # the scale the docstring states
    assert abs(lp64 - exact) <= bound64


@pytest.mark.slow
def test_float32_large_data_warns(monkeypatch):
    import sys

    fit_mod = sys.modules["superstat.inference.fit"]
    monkeypatch.setattr(fit_mod, "FLOAT32_MAX_N", 100)
    v = np.random.default_rng(0).standard_t(3, 200).astype(np.float32)
    with pytest.warns(PrecisionWarning, match="float64"):
        r = fit(beck_marginal, v, method="nuts", dtype="float32", num_warmup=50, num_samples=50,
                on_fail="ignore")
    assert r.info["dtype"] == "float32"


@pytest.mark.slow
def test_failed_diagnostics_are_loud():
    """Too few NUTS draws: ESS < 400, a DiagnosticsWarning, ok False."""
    v = np.random.default_rng(0).standard_t(3, 200)
    with pytest.warns(DiagnosticsWarning, match="DIAGNOSTICS FAILED"):
        r = fit(beck_marginal, v, method="nuts", num_warmup=50, num_samples=50)
    assert not r.ok
    assert any("ESS(n)" in p for p in r.problems)


@pytest.mark.slow
def test_svi_that_has_not_converged_is_flagged():
    """300 SVI steps leave the guide far from the posterior (from the prior's median
    n ~ 17 towards n ~ 3 at about lr per step in log n): the result is not ok and says
    that SVI did not converge (the guide's offset from the ELBO optimum is about 25
    posterior sd against the accepted 1; its Monte Carlo noise is about 0.1 sd)."""
    from superstat.inference import GaussianSVI

    v = np.random.default_rng(2).standard_t(3.0, 2000) / np.sqrt(3.0)
    r = fit(beck_marginal, v, method=GaussianSVI(steps=300), seed=1, num_samples=250,
            on_fail="ignore")
    assert not r.ok
    assert any("svi: not converged" in p for p in r.problems), r.problems
    assert r.info["guide_offset_sd"] > 1.0
