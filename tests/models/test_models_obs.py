"""The binned likelihood: bin probabilities by quadrature (no MCMC)."""

import jax.numpy as jnp
import numpy as np
import numpyro.distributions as dist
import pytest
from scipy import stats

from superstat.models.observations import bin_log_probs, make_binned


@pytest.mark.parametrize("n", [1.5, 3.0, 30.0])
def test_bin_probabilities_match_scipy(n):
    """Each bin's probability equals the Student-t CDF difference (scipy) to 1e-5
    absolute (measured: 1.5e-6 for n = 1.5, in the outermost bins, where the
    density in u = arctan(x/s0) has a cos^(n-1) cusp; 1e-15 for n >= 3)."""
    rng = np.random.default_rng(0)
    x = rng.standard_t(n, 5000)
    b = make_binned(x, n_bins=100)
    lp = np.asarray(bin_log_probs(dist.StudentT(n, 0.0, 1.0), b))
    edges_x = float(b.s0) * np.tan(np.asarray(b.edges_u))
    exact = np.diff(stats.t.cdf(edges_x, n))
    assert np.max(np.abs(np.exp(lp) - exact)) < 1e-5
    assert float(jnp.sum(b.counts)) == x.size


def test_positive_support_bins_gamma():
    rng = np.random.default_rng(1)
    x = rng.gamma(1.5, 1.0, 4000)
    b = make_binned(x, n_bins=80, support="positive")
    lp = np.asarray(bin_log_probs(dist.Gamma(1.5, 1.0), b))
    edges_x = float(b.s0) * np.tan(np.asarray(b.edges_u))
    edges_x[-1] = np.inf
    exact = np.diff(stats.gamma.cdf(edges_x, 1.5))
    assert np.max(np.abs(np.exp(lp) - exact)) < 1e-5
