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
    what the priors' slopes predict. To first order in the posterior sd s (Laplace),
    a prior p moves the posterior mean by s^2 d/dn log p(n) at the mode, so the two
    means differ by s^2 |Delta|, Delta = d/dn log(p_gamma / p_pc) at n = 3 (computed
    here by autodiff: 0.645), i.e. by s |Delta| posterior sd (second order: that
    squared). The Monte Carlo error of the shift in sd is at most sqrt(2 / 400)
    (ESS >= 400 in each fit), so the shift must lie below
    s |Delta| (1 + s |Delta|) + Z sqrt(2/400), Z = 3.89 (one-sided < 1e-4).

    Diagnostics are counted, not hidden: both fits must pass (r_hat <= 1.01,
    ESS >= 400, no divergence); 2000 draws per chain keep ESS(n) far above 400.
    Each posterior mean must lie within Z = 3.89 of its sd of the truth n = 3
    (two-sided 1e-4 each for a calibrated posterior; the sd includes the MCSE).
    """
    import jax

    from superstat.models import n_prior

    rng = np.random.default_rng(7)
    v = rng.standard_t(3.0, 20_000)
    out = prior_sensitivity(beck_marginal, v, seed=1, num_samples=2000, on_fail="ignore")
    print(out)
    failed = [p for p in ("gamma", "pc") if not out[p]["ok"]]
    assert not failed, (failed, out)
    delta = abs(float(jax.grad(lambda n: n_prior("gamma").log_prob(n)
                               - n_prior("pc").log_prob(n))(3.0)))
    first = max(out["gamma"]["sd"], out["pc"]["sd"]) * delta
    assert out["shift_in_sd"] < first * (1 + first) + Z * np.sqrt(2 / 400), (out, first)
    for p in ("gamma", "pc"):
        assert abs(out[p]["mean"] - 3.0) < Z * out[p]["sd"], (p, out[p])
