"""Appendix A: stationary law of dx = -gamma x dt + sqrt(a + b x^2) dW."""

import numpy as np
import pytest

from superstat.theory import (
    appendix_a_exponent,
    appendix_a_logpdf,
    appendix_a_pdf,
    appendix_a_second_moment,
)


def _moments(gamma, a, b, reading):
    l = np.linspace(-40, 40, 16001)
    x = np.exp(l)
    p = np.asarray(appendix_a_pdf(x, gamma, a, b, reading)) * x
    return 2 * np.trapezoid(p, l), 2 * np.trapezoid(p * x * x, l)


def test_reference_point():
    x = np.linspace(-20, 20, 41)
    lp = np.asarray(appendix_a_logpdf(x, 1.0, 1.0, 0.5))
    shape = -3 * np.log1p(x**2 / 2)
    np.testing.assert_allclose(lp - lp[20], shape - shape[20], atol=1e-13)
    assert float(appendix_a_second_moment(1.0, 1.0, 0.5)) == pytest.approx(2 / 3)
    assert float(appendix_a_exponent(1.0, 0.5)) == 3.0
    assert float(appendix_a_exponent(1.0, 0.5, "stratonovich")) == 2.5


@pytest.mark.parametrize("reading", ["ito", "stratonovich"])
@pytest.mark.parametrize("gamma,a,b", [(1.0, 1.0, 0.5), (2.0, 0.3, 0.2), (1.0, 2.0, 1e-9)])
def test_normalised_and_second_moment(reading, gamma, a, b):
    norm, m2 = _moments(gamma, a, b, reading)
    assert abs(norm - 1) < 1e-10
    assert m2 == pytest.approx(float(appendix_a_second_moment(gamma, a, b, reading)), rel=1e-8)


def test_b0_is_ornstein_uhlenbeck_and_infinite_moment():
    x = np.array([0.0, 0.5, 2.0])
    np.testing.assert_allclose(
        np.asarray(appendix_a_logpdf(x, 2.0, 1.0, 0.0)),
        -0.5 * np.log(2 * np.pi * 0.25) - x**2 / 0.5,
        atol=1e-14,
    )
    assert np.isinf(float(appendix_a_second_moment(1.0, 1.0, 2.0)))
    assert np.isinf(float(appendix_a_second_moment(1.0, 1.0, 1.0, "stratonovich")))
    with pytest.raises(ValueError, match="reading"):
        appendix_a_logpdf(0.0, 1.0, 1.0, 0.5, reading="klimontovich")
