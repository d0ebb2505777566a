"""Binary mixtures: rates, temperature ratio, cooling rate, common tail exponent."""

import numpy as np
import pytest
import scipy.linalg as sl

from superstat.theory import (
    mixture_cooling_rate,
    mixture_rates,
    mixture_tail_exponent,
    mixture_temperature_ratio,
)


@pytest.mark.parametrize("p,r", [(0.3, 0.6), (0.5, 0.0), (0.9, 0.95)])
def test_identical_species_reduce_to_pure_gas(p, r):
    assert float(mixture_tail_exponent(1.0, 1.0, p, r, r, r)) == pytest.approx(3.0, abs=1e-10)
    assert float(mixture_temperature_ratio(2.0, 2.0, p, r, r, r)) == pytest.approx(1.0, abs=1e-13)
    assert float(mixture_cooling_rate(1.0, 1.0, p, r, r, r)) == pytest.approx(
        (1 - r**2) / 2, abs=1e-13
    )


def test_ratio_and_rate_against_matrix_exponential():
    args = (10.0, 1.0, 0.5, 0.95, 0.9, 0.8)
    a11, a12, a21, a22 = (float(x) for x in mixture_rates(*args))
    A = np.array([[-a11, a12], [a21, -a22]])
    T = sl.expm(A * 200.0) @ np.array([1.0, 1.0])
    T2 = sl.expm(A * 201.0) @ np.array([1.0, 1.0])
    assert T[0] / T[1] == pytest.approx(float(mixture_temperature_ratio(*args)), rel=1e-9)
    assert np.log(T[0] / T2[0]) == pytest.approx(float(mixture_cooling_rate(*args)), rel=1e-9)
    R = float(mixture_temperature_ratio(*args))
    assert abs(a21 * R**2 + (a11 - a22) * R - a12) < 1e-12
    assert R != pytest.approx(1.0, abs=1e-3)  # no equipartition


def test_tail_exponent_is_a_root_and_differs_from_three():
    args = (1e3, 1.0, 0.5, 0.95, 0.95, 0.95)
    s = float(mixture_tail_exponent(*args))
    assert 2.0 < s < 6.0 and abs(s - 3.0) > 0.05
    from superstat.theory.mixture import _ratio_and_rate, _tail_balance

    lam = _ratio_and_rate(*args)[1]
    assert abs(float(_tail_balance(s, *args, lam))) < 1e-12


def test_mixture_validation():
    with pytest.raises(ValueError, match="p must be in"):
        mixture_rates(1.0, 1.0, 0.0, 0.5, 0.5, 0.5)
    with pytest.raises(ValueError, match="m1"):
        mixture_rates(-1.0, 1.0, 0.5, 0.5, 0.5, 0.5)
