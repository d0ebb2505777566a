"""How much the prior for n moves the answer (Gamma(2, 0.1) against the PC prior)."""

import numpy as np
import pytest

from models import beck_marginal
from superstat.inference import prior_sensitivity


@pytest.mark.slow
def test_prior_sensitivity_small_with_data():
    """On 2e4 Student-t(3) points the two priors' posterior means of n differ by
    less than 0.5 posterior sd (both priors are smooth near n = 3, where the
    likelihood is sharp); the measured shift is printed by -s."""
    rng = np.random.default_rng(7)
    v = rng.standard_t(3.0, 20_000)
    out = prior_sensitivity(beck_marginal, v, seed=1, on_fail="ignore")
    print(out)
    assert out["shift_in_sd"] < 0.5
    for p in ("gamma", "pc"):
        lo, hi = out[p]["hdi95"]
        assert lo <= 3.0 <= hi
