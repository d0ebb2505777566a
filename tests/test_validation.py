import math

import numpy as np
import pytest

from superstat._validation import (
    check_array,
    check_choice,
    check_int,
    check_positive,
    check_range,
)


def test_range_message_names_parameter_and_interval():
    with pytest.raises(ValueError, match=r"r must be in \[0, 1\], got 1.5"):
        check_range("r", 1.5, 0.0, 1.0)
    with pytest.raises(ValueError, match=r"f must be in \(0, 1\]"):
        check_range("f", 0.0, 0.0, 1.0, lo_open=True)
    assert check_range("r", 1.0, 0.0, 1.0) == 1.0


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_rejected(bad):
    with pytest.raises(ValueError, match="gamma must be finite"):
        check_positive("gamma", bad)


def test_int_and_choice():
    with pytest.raises(ValueError, match="n_particles must be an integer"):
        check_int("n_particles", 2.5, lo=2)
    with pytest.raises(ValueError, match=r"n_particles must be an integer in \[2, inf\], got 1"):
        check_int("n_particles", 1, lo=2)
    with pytest.raises(ValueError, match="method must be one of"):
        check_choice("method", "rk4", ["exact", "euler"])


def test_array_checks():
    with pytest.raises(ValueError, match="v holds 1 non-finite"):
        check_array("v", np.array([1.0, np.nan]))
    with pytest.raises(ValueError, match="at least 1"):
        check_array("v", np.array([]))
    assert check_array("v", [1.0, 2.0]).shape == (2,)
