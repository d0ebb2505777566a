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
    """Central difference with h = 1e-5 max(1, |x0|): truncation (h/x0)^2 |f^(3)/f'| / 6
    and round-off eps |f| / (h |f'|), both below 1e-7 relative for these smooth
    functions where the gradient is not small against f (checked: |f'| max(1, |x0|) >
    1e-3 |f|; a case failing that belongs with the large-n test below); relative
    tolerance 2e-6, no absolute floor."""
    g = float(jax.grad(lambda x: jnp.asarray(fn(x)))(x0))
    h = 1e-5 * max(1.0, abs(x0))
    fd = (float(fn(x0 + h)) - float(fn(x0 - h))) / (2 * h)
    assert abs(g) * max(1.0, abs(x0)) > 1e-3 * abs(float(fn(x0))), (g, fn(x0))
    assert g == pytest.approx(fd, rel=2e-6, abs=0.0)


def _beck_dlogp_dn(v, n, beta0):
    """d/dn of log[Gamma((n+1)/2)/Gamma(n/2) sqrt(beta0/(pi n)) (1 + beta0 v^2/n)^-(n+1)/2]
    at 60 significant digits (mpmath's numerical derivative of the closed form)."""
    import mpmath as mp

    with mp.workdps(60):
        v, beta0 = mp.mpf(v), mp.mpf(beta0)

        def f(m):
            return (mp.loggamma((m + 1) / 2) - mp.loggamma(m / 2)
                    + mp.log(beta0 / (mp.pi * m)) / 2 - (m + 1) / 2 * mp.log1p(beta0 * v * v / m))

        return float(mp.diff(f, mp.mpf(n)))


def _large_n_rtol(n):
    """The gradient in n is a sum of terms of order 1/n (digamma difference, -1/(2n), the
    log1p term) that cancel to O(1/n^2): round-off eps/n in the terms is eps n relative in
    the result. Bound: 64 eps max(1, n)."""
    return 64 * np.finfo(np.float64).eps * max(1.0, n)


@pytest.mark.parametrize("v, beta0", [(2.3, 1.5), (1.7, 1.0)])
def test_beck_gradient_in_n_against_mpmath(v, beta0):
    """d log p / dn of Beck's marginal from 0.5 to 1e8 against the closed form at 60
    digits, in relative terms (the gradient falls to 1e-15 at n = 1e8, far below any
    absolute tolerance)."""
    for n in (0.5, 3.0, 1e4, 1e6, 1e8):
        g = float(jax.grad(lambda m: beck_marginal_logpdf(v, m, beta0))(n))
        ref = _beck_dlogp_dn(v, n, beta0)
        assert g == pytest.approx(ref, rel=_large_n_rtol(n), abs=0.0), (n, g, ref)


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
    # and both are the derivative: the closed form at 60 digits, relative tolerance as in
    # test_beck_gradient_in_n_against_mpmath (the gradient is 4e-17 at n = 1e8)
    for n, gn in zip(ns, g, strict=True):
        ref = _beck_dlogp_dn(1.7, n, 1.0)
        assert gn == pytest.approx(ref, rel=_large_n_rtol(n), abs=0.0), (n, gn, ref)
