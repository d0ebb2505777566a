"""Bad data: a ValueError naming the problem, before anything is compiled."""

import numpy as np
import pytest

from superstat.inference import fit, tail_data
from superstat.models import beck_marginal, chi2_beta


@pytest.mark.parametrize(
    "data, match",
    [
        (np.array([1.0, np.nan] * 20), "non-finite"),
        (np.array([1.0, np.inf] * 20), "non-finite"),
        (np.array([]), "empty"),
        (np.ones(100), "constant"),
        (np.arange(5.0), "too few"),
    ],
)
def test_bad_velocities(data, match):
    with pytest.raises(ValueError, match=match):
        fit(beck_marginal, data)


def test_negative_beta():
    with pytest.raises(ValueError, match="must be > 0"):
        fit(chi2_beta, np.linspace(-1, 1, 50))


def test_too_few_tail_points():
    v = np.random.default_rng(0).standard_t(3, 500)
    with pytest.raises(ValueError, match="too few points for the tail"):
        tail_data(v, q=0.05, min_tail=50)
    with pytest.raises(ValueError, match="too few points for the tail"):
        tail_data(v[:60], rule="ks", min_tail=50)


def test_bad_options():
    v = np.random.default_rng(0).standard_t(3, 500)
    with pytest.raises(ValueError, match="num_chains"):
        fit(beck_marginal, v, num_chains=1)
    with pytest.raises(ValueError, match="method"):
        fit(beck_marginal, v, method="gibbs")
    with pytest.raises(ValueError, match="binned"):
        from superstat.models import power_law_tail

        fit(power_law_tail, np.abs(v) + 1, method="binned", model_kwargs={"xmin": 1.0})
