"""Impurity limit (Ben-Naim & Krapivsky; seed Eq. (3), (B1)-(B3)) and the Appendix B argument."""

import jax
import numpy as np
import pytest

from superstat.sampling import impurity_population
from superstat.theory import (
    impurity_A,
    impurity_B,
    impurity_B2,
    impurity_B2_closed,
    impurity_critical_Q,
    impurity_pdf,
    impurity_PQ,
    impurity_tail_amplitude,
    impurity_theta,
    impurity_truncation,
)

CASES = [(0.95, 0.95, 3.0), (0.5, 0.5, 2.0), (0.9, 0.5, 1.0), (0.3, 0.2, 0.7)]


@pytest.mark.parametrize("r,r0,mu", CASES)
def test_B2_recursion_equals_closed_form(r, r0, mu):
    P, Q = impurity_PQ(r, r0, mu)
    assert float(impurity_B2(P, Q)) == pytest.approx(float(impurity_B2_closed(P, Q)), rel=1e-12)
    assert float(impurity_B(2, P, Q)) == pytest.approx(float(impurity_B2_closed(P, Q)), rel=1e-12)
    assert abs(float(impurity_B(1, P, Q))) < 1e-14


def test_fluid_itself_is_eq2():
    """An 'impurity' identical to the fluid (M = m, r0 = r) has A_n = 0 for n >= 2 and B^(2) = 1."""
    P, Q = impurity_PQ(0.6, 0.6, 1.0)
    A = np.asarray(impurity_A(6, P, Q))
    np.testing.assert_allclose(A[2:], 0.0, atol=1e-15)
    c = np.linspace(0, 10, 21)
    np.testing.assert_allclose(
        np.asarray(impurity_pdf(c, P, Q)), 2 / np.pi / (1 + c**2) ** 2, atol=1e-15
    )


@pytest.mark.parametrize("r,r0,mu", CASES)
def test_theta_is_second_moment_of_eq3(r, r0, mu):
    """theta = 1 - 2 A_2 = sum_m B^(m) int c^2 (1+c^2)^-m dc; normalisation likewise (exact
    truncation)."""
    from math import gamma, pi, sqrt

    P, Q = impurity_PQ(r, r0, mu)
    n_max = 16  # the identity holds for every truncation; B^(m) loses ~4^m eps to cancellation
    m = np.arange(2, n_max + 2)
    B = np.asarray(impurity_B(m, P, Q, n_max=n_max)) * 2 / pi
    norm = sum(b * sqrt(pi) * gamma(k - 0.5) / gamma(k) for b, k in zip(B, m, strict=True))
    m2 = sum(b * sqrt(pi) * gamma(k - 1.5) / (2 * gamma(k)) for b, k in zip(B, m, strict=True))
    theta = float(impurity_theta(P, Q))
    assert abs(norm - 1) < 1e-10
    assert m2 == pytest.approx(theta, rel=1e-10)
    assert theta == pytest.approx(1 - 2 * float(impurity_A(2, P, Q)[2]), rel=1e-13)
    # the same through the velocity-space density (trapezoid in log c up to C, analytic c^-4
    # tail beyond)
    C = 1e4
    l = np.linspace(-30, np.log(C), 12001)
    c = np.exp(l)
    p = np.asarray(impurity_pdf(c, P, Q, optimal=False)) * c
    b2 = 2 / pi * float(impurity_B2_closed(P, Q))
    assert abs(2 * np.trapezoid(p, l) + 2 * b2 / (3 * C**3) - 1) < 1e-9
    assert 2 * np.trapezoid(p * c * c, l) + 2 * b2 / C == pytest.approx(theta, rel=1e-8)


def test_domain_errors_and_critical_mass():
    P, Q = impurity_PQ(0.95, 0.95, 1e-3)  # light impurity: Q ~ -r0 < 0
    assert float(Q) < 0
    for fn in (impurity_B2, impurity_B2_closed):
        with pytest.raises(ValueError, match="Q >= 0"):
            fn(P, Q)
    with pytest.raises(ValueError, match="Q >= 0"):
        impurity_pdf(1.0, P, Q)
    r = 0.7
    Qc = float(impurity_critical_Q(r))
    P = (1 - r) / 2
    assert np.isinf(float(impurity_theta(P, Qc + 1e-6)))
    assert float(impurity_theta(P, Qc - 1e-6)) > 1e4
    with pytest.raises(ValueError, match="Q_c"):
        impurity_pdf(1.0, P, Qc + 0.01)


def test_truncation_rule():
    """N* is the last n before the first n whose Eq. (B3) denominator 1 - Q^n - n P(1-P)
    is not positive (a plain loop here), and for 0 <= Q < 1 it is bracketed by the
    denominator's bounds 1 - Q - n P(1-P) <= den(n) < 1 - n P(1-P):
    ceil((1 - Q)/(P(1-P))) - 1 <= N* <= ceil(1/(P(1-P))) - 1."""
    import math

    P, Q = impurity_PQ(0.95, 0.95, 3.0)
    N = int(impurity_truncation(60, P, Q))
    P, Q = float(P), float(Q)
    den = lambda n: 1 - Q ** n - n * P * (1 - P)  # noqa: E731
    first_bad = next(n for n in range(1, 61) if den(n) <= 0)
    assert N == first_bad - 1
    assert 0 <= Q < 1
    w = P * (1 - P)
    assert math.ceil((1 - Q) / w) - 1 <= N <= math.ceil(1 / w) - 1


def test_tail_amplitude_equals_B2_for_nonnegative_Q_and_appendix_b_values():
    P, Q = impurity_PQ(0.9, 0.5, 1.0)
    assert float(impurity_tail_amplitude(P, Q)) == pytest.approx(
        float(impurity_B2_closed(P, Q)), rel=1e-14
    )
    # Appendix B: r = r0 = 0.95, very light impurity (M/m -> 0): Q -> -0.95
    P, Q = 0.025, -0.95
    Pp = P * (1 - P)
    # Appendix B uses Eq. (B2) here, outside its domain (Q < 0): the package refuses it
    for fn in (impurity_B2, impurity_B2_closed):
        with pytest.raises(ValueError, match="Q >= 0"):
            fn(P, Q)
    # the c^-4 tail amplitude that does hold for Q < 0 (perpetuity form, |Q| in the
    # denominator) is 106.7 fluid units, not ~0: the claimed cancellation does not occur
    amp = float(impurity_tail_amplitude(P, Q))
    assert amp == pytest.approx(1.95**3 / (1 - 0.95**3 - 3 * Pp), rel=1e-14)
    assert float(impurity_theta(P, Q)) == pytest.approx(1.95**2 / (1 - 0.95**2 - 2 * Pp), rel=1e-14)


def test_pdf_against_population_dynamics():
    """Eq. (3) (optimal truncation) vs the perpetuity sample: P(|W| < 0.5) and P(|W| > 3).

    Binomial z-scores, |z| < 4.4 (two-sided false-alarm 1e-5 each); fixed seed.
    """
    P, Q = impurity_PQ(0.95, 0.95, 3.0)
    W = np.asarray(
        impurity_population(jax.random.PRNGKey(3), P, Q, num=100_000, steps=40)
    )  # contraction 0.53 per step
    l = np.linspace(-25, 12, 8001)
    c = np.exp(l)
    dens = 2 * np.asarray(impurity_pdf(c, P, Q)) * c
    cdf = np.concatenate([[0], np.cumsum(0.5 * (dens[1:] + dens[:-1]) * np.diff(l))])
    for lo, hi in [(0.0, 0.5), (3.0, np.inf)]:
        pe = np.interp(min(hi, c[-1]), c, cdf) - np.interp(lo, c, cdf)
        if hi == np.inf:
            pe = 1 - np.interp(lo, c, cdf)
        ph = np.mean((np.abs(W) >= lo) & (np.abs(W) < hi))
        z = (ph - pe) / np.sqrt(pe * (1 - pe) / W.size)
        assert abs(z) < 4.4, (lo, hi, ph, pe, z)
