"""How much the prior for n moves the answer (Gamma(2, 0.1) against the PC prior)."""

import numpy as np
import pytest

from superstat.inference import prior_sensitivity
from superstat.models import beck_marginal

# two-sided false-alarm rate of each statistical check below, and its normal quantile
ALPHA = 1e-4
Z = 3.89


@pytest.mark.slow
def test_prior_sensitivity_small_with_data():
    """On 2e4 Student-t(3) points the two priors' posterior means of n differ by
    less than 0.5 posterior sd (both priors are smooth near n = 3, where the
    likelihood is sharp; measured 0.04 sd, benchmarks/inference.md). The Monte
    Carlo error of that shift is sqrt(1/ESS_1 + 1/ESS_2) ~ 0.04 sd at ESS ~ 1500,
    so a true shift of 0.04 exceeds 0.5 by chance at z ~ 11 (false alarm < 1e-20).

    Diagnostics are counted, not hidden: both fits must pass (r_hat <= 1.01,
    ESS >= 400, no divergence); 2000 draws per chain keep ESS(n) far above 400.
    Each posterior mean must lie within Z = 3.89 of its sd of the truth n = 3
    (two-sided 1e-4 each for a calibrated posterior; the sd includes the MCSE).
    """
    rng = np.random.default_rng(7)
    v = rng.standard_t(3.0, 20_000)
    out = prior_sensitivity(beck_marginal, v, seed=1, num_samples=2000, on_fail="ignore")
    print(out)
    failed = [p for p in ("gamma", "pc") if not out[p]["ok"]]
    assert not failed, (failed, out)
    assert out["shift_in_sd"] < 0.5
    for p in ("gamma", "pc"):
        assert abs(out[p]["mean"] - 3.0) < Z * out[p]["sd"], (p, out[p])
