"""Appendix A scene: dx = -gamma x dt + sqrt(a + b x^2) dW, Ito and Stratonovich readings.

KS tests on independent paths rejected below p = 1e-4; moment z-tests |z| < 4.4
(1e-5). The time-step bias of Euler-Maruyama at dt = 0.01 is
a/(2 gamma - gamma^2 dt - b) - a/(2 gamma - b) = +0.0045 for <x^2> (0.3 standard
errors here); the dt dependence is measured in test_euler_bias_of_second_moment.
"""

import jax
import numpy as np
import pytest
import scipy.stats as st

from superstat.langevin import MultiplicativeNoise, simulate_multiplicative

N = 20000
KW = dict(dt=0.01, n_steps=1000, n_paths=N, save_every=1000)


def _law(exponent, a, b):
    """(1 + b x^2/a)^-exponent as a scipy Student-t: nu = 2 exponent - 1, scale sqrt(a/(b nu))."""
    nu = 2 * exponent - 1
    return st.t(df=nu, scale=np.sqrt(a / (b * nu)))


@pytest.mark.parametrize("reading, gamma", [("ito", 1.0), ("stratonovich", 1.25)])
def test_test_point_law_and_second_moment(reading, gamma):
    """Ito at gamma = 1, a = 1, b = 0.5 and Stratonovich at gamma = 5/4 (the same law):
    stationary density (1 + x^2/2)^-3 (KS p > 1e-4) and <x^2> = 2/3 (z-test with the
    exact variance of x^2, <x^4> - <x^2>^2 = 4 - 4/9)."""
    run = simulate_multiplicative(jax.random.key(20), MultiplicativeNoise(gamma, 1.0, 0.5, reading),
                                  **KW)
    x = run.x[:, -1]
    assert st.kstest(x, _law(3.0, 1.0, 0.5).cdf).pvalue > 1e-4
    z = (np.mean(x**2) - 2 / 3) / np.sqrt((4 - 4 / 9) / N)
    assert abs(z) < 4.4, np.mean(x**2)


def test_stratonovich_reading_differs_at_same_parameters():
    """Stratonovich at gamma = 1, a = 1, b = 0.5: exponent gamma/b + 1/2 = 5/2, not 3.
    KS accepts (1 + x^2/2)^-5/2 (p > 1e-4) and rejects the Ito law (p < 1e-6)."""
    run = simulate_multiplicative(jax.random.key(21), MultiplicativeNoise(1.0, 1.0, 0.5,
                                                                          "stratonovich"), **KW)
    x = run.x[:, -1]
    assert st.kstest(x, _law(2.5, 1.0, 0.5).cdf).pvalue > 1e-4
    assert st.kstest(x, _law(3.0, 1.0, 0.5).cdf).pvalue < 1e-6


@pytest.mark.slow
def test_euler_bias_of_second_moment():
    """Ito EM at dt = 0.2, 0.1, 0.05: stationary <x^2> matches the discrete-time value
    a/(2 gamma - gamma^2 dt - b) (|z| < 4.4 with the exact variance of x^2 at dt -> 0)."""
    for dt in (0.2, 0.1, 0.05):
        n = int(round(20 / dt))
        run = simulate_multiplicative(jax.random.key(22), MultiplicativeNoise(1.0, 1.0, 0.5),
                                      dt=dt, n_steps=n, n_paths=4 * N, save_every=n)
        m = np.mean(run.x[:, -1] ** 2)
        pred = 1 / (2 - dt - 0.5)
        assert abs((m - pred) / np.sqrt(4 / (4 * N))) < 4.4, (dt, m, pred)


def test_reference_laws_match_the_theory_module():
    """The scipy forms used above agree with superstat.theory."""
    from superstat.theory import langevin_stationary as theory
    x = np.linspace(-20, 20, 81)
    for reading, gamma, expo in (("ito", 1.0, 3.0), ("stratonovich", 1.0, 2.5),
                                 ("stratonovich", 1.25, 3.0)):
        ours = _law(expo, 1.0, 0.5).logpdf(x)
        np.testing.assert_allclose(theory.appendix_a_logpdf(x, gamma, 1.0, 0.5, reading), ours,
                                   rtol=1e-10, atol=1e-12)
    assert np.isclose(float(theory.appendix_a_second_moment(1.0, 1.0, 0.5, "ito")), 2 / 3)
    assert np.isclose(float(theory.appendix_a_second_moment(1.25, 1.0, 0.5, "stratonovich")), 2 / 3)
