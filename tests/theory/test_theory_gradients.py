"""Gradients with respect to parameters are finite and match central finite differences.

The theory is used inside numpyro models, so every density and exponent must
differentiate cleanly in its continuous parameters.
"""

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from superstat.theory import (
    appendix_a_logpdf,
    batch_tail_exponent,
    beck_marginal_logpdf,
    chi2_beta_logpdf,
    impurity_B2,
    impurity_pdf,
    impurity_theta,
    inv_chi2_beta_logpdf,
    k0_marginal_logpdf,
    lognormal_beta_logpdf,
    mixture_cooling_rate,
    mixture_tail_exponent,
    mixture_temperature_ratio,
    superstat_marginal_logpdf,
)

CASES = [
    ("beck n", lambda n: beck_marginal_logpdf(2.3, n, 1.5), 3.0),
    ("beck n large", lambda n: beck_marginal_logpdf(2.3, n, 1.5), 1e6),
    ("beck beta0", lambda b: beck_marginal_logpdf(2.3, 3.0, b), 1.5),
    ("k0 beta0", lambda b: k0_marginal_logpdf(3.0, b), 0.8),
    ("chi2 n", lambda n: chi2_beta_logpdf(0.7, n, 1.2), 4.0),
    ("inv chi2 beta0", lambda b: inv_chi2_beta_logpdf(0.7, 4.0, b), 1.2),
    ("lognormal s", lambda s: lognormal_beta_logpdf(0.7, 0.1, s), 0.6),
    (
        "quadrature n",
        lambda n: superstat_marginal_logpdf(4.0, partial(chi2_beta_logpdf, n=n, beta0=2.0)),
        3.0,
    ),
    ("batch f", lambda f: batch_tail_exponent(f, 0.5), 0.3),
    ("batch r", lambda r: batch_tail_exponent(0.3, r), 0.5),
    ("mixture ratio m1", lambda m: mixture_temperature_ratio(m, 1.0, 0.5, 0.9, 0.9, 0.9), 5.0),
    ("mixture rate r12", lambda r: mixture_cooling_rate(5.0, 1.0, 0.5, 0.9, 0.9, r), 0.8),
    ("mixture s m1", lambda m: mixture_tail_exponent(m, 1.0, 0.5, 0.95, 0.95, 0.95), 1e3),
    ("impurity theta Q", lambda q: impurity_theta(0.1, q), 0.4),
    ("impurity B2 Q", lambda q: impurity_B2(0.1, q), 0.4),
    ("impurity pdf Q", lambda q: impurity_pdf(1.3, 0.1, q), 0.4),
    ("appendix A b", lambda b: appendix_a_logpdf(1.1, 1.0, 1.0, b), 0.5),
    ("appendix A gamma", lambda g: appendix_a_logpdf(1.1, g, 1.0, 0.5, "stratonovich"), 1.0),
]


@pytest.mark.parametrize("name,fn,x0", CASES, ids=[c[0] for c in CASES])
def test_gradient_matches_finite_difference(name, fn, x0):
    g = float(jax.grad(lambda x: jnp.asarray(fn(x)))(x0))
    h = 1e-5 * max(1.0, abs(x0))
    fd = (float(fn(x0 + h)) - float(fn(x0 - h))) / (2 * h)
    assert np.isfinite(g)
    assert g == pytest.approx(fd, rel=2e-6, abs=1e-9)


def test_gradients_under_jit_and_vmap_of_beck():
    f = jax.jit(jax.vmap(jax.grad(lambda n, v: beck_marginal_logpdf(v, n, 1.0)), in_axes=(0, None)))
    ns = [0.5, 3.0, 1e4, 1e8]
    g = np.asarray(f(jnp.array(ns), 1.7))
    # jit and vmap change nothing: each entry is the plain gradient at that n, to
    # round-off (XLA may fuse the operations differently: 64 eps relative) where the
    # gradient is not a cancellation; at n = 1e4 and 1e8 it is (terms of order 1/n,
    # result of order 1/n^2), so there it is checked against the derivative alone
    plain = np.array([float(jax.grad(lambda n: beck_marginal_logpdf(1.7, n, 1.0))(n)) for n in ns])
    np.testing.assert_allclose(g[:2], plain[:2], rtol=64 * np.finfo(np.float64).eps)
    # and both are the derivative: central difference, h = 1e-5 n (truncation (h/n)^2,
    # round-off eps |f| / (h |f'|): below 1e-9 relative here), as in
    # test_gradient_matches_finite_difference
    for n, gn in zip(ns, g, strict=True):
        h = 1e-5 * n
        fd = (float(beck_marginal_logpdf(1.7, n + h, 1.0))
              - float(beck_marginal_logpdf(1.7, n - h, 1.0))) / (2 * h)
        assert gn == pytest.approx(fd, rel=2e-6, abs=1e-9), (n, gn, fd)
