"""Priors for n: normalisation and the PC prior's tail statement (no MCMC)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from superstat.models.priors import PCStudentTDof, n_prior, pc_distance


def test_pc_prior_normalised():
    """Integral of the PC density over n > 2 is 1 (trapezoid on a log grid, error < 1e-3)."""
    p = PCStudentTDof(u=5.0, alpha=0.5)
    n = 2.0 + jnp.exp(jnp.linspace(np.log(1e-6), np.log(1e7), 20001))
    total = float(jnp.trapezoid(jnp.exp(p.log_prob(n)), n))
    assert abs(total - 1.0) < 1e-3


def test_pc_prior_tail_statement_and_sampler():
    """P(n < u) = alpha exactly (closed form), and the sampler agrees within 4.4 MC s.e.
    (two-sided false-alarm rate 1e-5)."""
    p = PCStudentTDof(u=5.0, alpha=0.3)
    assert float(p.cdf_below(5.0)) == pytest.approx(0.3, abs=1e-12)
    s = np.asarray(p.sample(jax.random.PRNGKey(3), (50_000,)))
    frac = np.mean(s < 5.0)
    se = np.sqrt(0.3 * 0.7 / s.size)
    assert abs(frac - 0.3) < 4.4 * se
    assert np.all(s > 2.0)


def test_pc_distance_monotone_and_limits():
    """d(n) decreases with n and vanishes as n -> infinity (t_n -> Gaussian)."""
    n = jnp.array([2.1, 3.0, 10.0, 100.0, 1e4])
    d = np.asarray(pc_distance(n))
    assert np.all(np.diff(d) < 0)
    assert d[-1] < 1e-3


def test_n_prior_names():
    assert float(n_prior("gamma").mean) == pytest.approx(20.0)
    with pytest.raises(ValueError, match="prior must be one of"):
        n_prior("flat")
    with pytest.raises(ValueError, match="alpha"):
        PCStudentTDof(5.0, 1.5)
