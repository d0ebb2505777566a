"""Pure inelastic Maxwell gas (Eq. (2)) and the batch scheme's own stationary state."""

import numpy as np
import pytest
import scipy.integrate as si

from superstat.theory import (
    batch_flatness_after,
    batch_stationary_cf,
    batch_stationary_flatness,
    batch_tail_exponent,
    batch_temperature_factor,
    flatness,
    scaling_cf,
    scaling_pdf,
    temperature_decay_rate,
)


def test_scaling_pdf_moments_and_cf():
    l = np.linspace(-40, 40, 16001)
    v = np.exp(l)
    p = np.asarray(scaling_pdf(v)) * v
    assert abs(2 * np.trapezoid(p, l) - 1) < 1e-10
    assert abs(2 * np.trapezoid(p * v * v, l) - 1) < 1e-9  # tail c^-2 of the integrand: cut at e^40
    assert abs(2 * np.trapezoid(p * v, l) - 2 / np.pi) < 1e-10
    for k in [0.0, 0.3, 1.0, 4.0]:
        ref = (
            2 * si.quad(lambda c: float(scaling_pdf(c)), 0, np.inf, weight="cos", wvar=k)[0]
            if k > 0
            else 1.0
        )
        assert abs(float(scaling_cf(k)) - ref) < 1e-9


def test_rates():
    assert float(temperature_decay_rate(0.0)) == 0.5 and float(temperature_decay_rate(1.0)) == 0.0
    assert float(batch_temperature_factor(1.0, 0.0)) == 0.5
    assert float(batch_temperature_factor(0.0, 0.3)) == 1.0
    with pytest.raises(ValueError, match="r must be in"):
        temperature_decay_rate(1.5)


def test_flatness_law_is_continuum_limit_of_batch_recursion():
    """K(t) of the Boltzmann gas = lim f->0 of the exact batch fourth-moment recursion,
    t = f*steps."""
    for r in [0.0, 0.5, 0.9]:
        for t in [1.0, 10.0, 50.0]:
            f = 1e-5
            got = float(batch_flatness_after(t / f, f, r, K0=3.0))
            ref = float(flatness(t, r, K0=3.0))
            assert abs(got / ref - 1) < 1e-3


def test_batch_exponent_limits():
    r = np.array([0.0, 0.3, 0.9, 0.999])
    np.testing.assert_allclose(np.asarray(batch_tail_exponent(0.0, r)), 3.0, atol=1e-12)
    np.testing.assert_allclose(np.asarray(batch_tail_exponent(1e-9, r)), 3.0, atol=1e-6)
    np.testing.assert_allclose(np.asarray(batch_tail_exponent(0.5, r)), 4.0, atol=1e-10)
    assert np.all(np.isinf(np.asarray(batch_tail_exponent(1.0, r))))
    s = np.asarray(batch_tail_exponent(np.array([0.01, 0.1, 0.3, 0.7, 0.9, 0.99]), 0.5))
    assert np.all(np.diff(s) > 0)  # steeper tails for larger f
    # the root satisfies lambda^s = 1 - f + f (p^s + q^s)
    f, rr = 0.3, 0.2
    s = float(batch_tail_exponent(f, rr))
    p, q = (1 - rr) / 2, (1 + rr) / 2
    lam = np.sqrt(1 - f * (1 - rr**2) / 2)
    assert abs(lam**s - (1 - f + f * (p**s + q**s))) < 1e-13


def test_batch_r1_refused_and_r0_fine():
    with pytest.raises(ValueError, match="r must be in.*exchange"):
        batch_tail_exponent(0.3, 1.0)
    assert np.isfinite(float(batch_tail_exponent(0.3, 0.0)))


def test_batch_flatness_recursion_converges_to_stationary():
    for f in [0.6, 0.75, 0.9, 1.0]:
        got = float(batch_flatness_after(1e5, f, 0.4, K0=3.0))
        assert abs(got - 3.0 / (2 * f - 1)) < 1e-9
        assert float(batch_stationary_flatness(f, 0.4)) == pytest.approx(3 / (2 * f - 1), rel=1e-14)
    assert np.isinf(float(batch_stationary_flatness(0.5, 0.4)))


def test_batch_stationary_cf_f1_attracts_to_gaussian():
    """f = 1 from the non-Gaussian Eq. (2) cf: the iteration ends at the Gaussian (basin
    statement)."""
    k = np.linspace(0, 5, 11)
    G, info = batch_stationary_cf(k, 1.0, 0.5, steps=400)
    np.testing.assert_allclose(np.asarray(G), np.exp(-(k**2) / 2), atol=1e-8)
    assert float(info["sup_change"]) < 1e-10


def _flatness(num):
    k = np.array([0.02, 0.04, 0.06, 0.08, 0.1])
    G, info = batch_stationary_cf(k, 0.9, 0.5, steps=600, num=num)
    assert float(info["sup_change"]) < 1e-12
    # -log G = k^2/2 - (K - 3) k^4 / 24 + O(k^6)   (s ~ 17 > 6, no visible singular term)
    y = (-np.log(np.asarray(G)) - k**2 / 2) / k**4
    return 3 - 24 * np.polyfit(k**2, y, 1)[1]


@pytest.mark.slow  # two grids of 600 steps: about 20 s
def test_batch_stationary_cf_fourth_moment_matches_closed_form():
    """f = 0.9: the k^4 coefficient of the iterated cf gives flatness 3/(2f-1) = 3.75.

    Numerical accuracy: the k-grid (2001 points on [0, 40]) is the error source
    (the O(k^6) term is fitted, and round-off in -log G / k^4 is 1e-16 / 1.6e-7 =
    6e-10 at k = 0.02). For a grid error converging at order p >= 2 in the spacing,
    the error of the default grid is at most |K(h) - K(h/2)| / (1 - 2^-p) <=
    (4/3) |K(h) - K(h/2)| (a-posteriori bound from the grid of twice the points)."""
    K, K_fine = _flatness(2001), _flatness(4001)
    assert abs(K - 3.75) <= 4 / 3 * abs(K - K_fine) + 1e-8, (K, K_fine)


@pytest.mark.slow  # 10500 steps in all: about 20 s
def test_batch_stationary_cf_small_f_close_to_eq2():
    """The bias of the batch scheme vanishes linearly as f -> 0 (sup norm of the cf).

    d(f) = a f + b f^2 + d0, where d0 is the grid's own floor (it does not vanish
    with f); the floor cancels in the differences d(2f) - d(f), whose ratio over
    successive halvings is 2^p for a bias of order p. Three values of f give p,
    which must round to 1 (order 0, a bias that does not vanish, gives p near 0,
    order 2 gives p near 2)."""
    d = [float(batch_stationary_cf(0.0, f, 0.5, steps=st)[1]["sup_dist_scaling"])
         for f, st in ((0.2, 1500), (0.1, 3000), (0.05, 6000))]
    p = np.log2((d[0] - d[1]) / (d[1] - d[2]))
    assert d[0] > d[1] > d[2] > 0 and round(p) == 1, (d, p)


def test_batch_cf_small_f_is_stable():
    """f -> 0 (f = 0.002, 10^4 steps): the iteration stays finite and bounded.

    Before the grid-end guard in batch_cf_step the excess overflowed at the
    last grid points for f <= 0.005 with 2001 points. The result must also be
    continuous in f: at equal t the cf differs from f = 0.004 by O(f).
    """
    import numpy as np

    from superstat.theory import batch_stationary_cf

    k = np.array([0.5, 1.0, 2.0])
    g1, i1 = batch_stationary_cf(k, 0.002, 0.5, steps=10_000, init="gaussian")
    g2, _ = batch_stationary_cf(k, 0.004, 0.5, steps=5_000, init="gaussian")
    assert np.all(np.isfinite(np.asarray(g1))) and float(i1["sup_change"]) < 1e-3
    assert np.max(np.abs(np.asarray(g1) - np.asarray(g2))) < 5e-3
