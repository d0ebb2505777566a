import math

import numpy as np
import pytest

from superstat._validation import (
    check_array,
    check_choice,
    check_each_range,
    check_in_dtype,
    check_int,
    check_positive,
    check_range,
    show,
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
    with pytest.raises(ValueError, match=r"n_particles must be an integer in \[2, inf\), got 1"):
        check_int("n_particles", 1, lo=2)
    with pytest.raises(ValueError, match="method must be one of"):
        check_choice("method", "rk4", ["exact", "euler"])


def test_array_checks():
    with pytest.raises(ValueError, match="v holds 1 non-finite"):
        check_array("v", np.array([1.0, np.nan]))
    with pytest.raises(ValueError, match="at least 1"):
        check_array("v", np.array([]))
    assert check_array("v", [1.0, 2.0]).shape == (2,)


def test_one_element_list_or_array_is_a_number():
    assert check_range("q", [0.1], 0.0, 1.0) == 0.1
    assert check_range("q", np.array([0.1]), 0.0, 1.0) == 0.1
    with pytest.raises(ValueError, match=r"^q must be in \[0, 1\], got 1.5"):
        check_range("q", [1.5], 0.0, 1.0)
    with pytest.raises(ValueError, match=r"^q must be a real number, got 2 values"):
        check_range("q", [0.1, 0.2], 0.0, 1.0)


def test_an_infinite_end_prints_open_and_values_print_as_plain_numbers():
    with pytest.raises(ValueError) as info:
        check_positive("t", np.float64(-1.0))
    assert str(info.value) == "t must be in (0, inf), got -1.0"
    with pytest.raises(ValueError) as info:
        check_int("n", np.float64(1.0))
    assert str(info.value) == "n must be an integer, got 1.0"
    assert show(np.float32(2.5)) == "2.5" and show("a") == "'a'"


def test_inf_is_called_an_overflow():
    with pytest.raises(ValueError, match=r"^m must be in \(0, inf\), got inf: out of range, an "
                                         "overflow"):
        check_each_range("m", np.float32(np.inf), 0.0, None, lo_open=True)
    with pytest.raises(ValueError, match=r"^m = 1e\+40 is out of the range of float32 \(it would "
                                         r"overflow to inf\)"):
        check_in_dtype("m", 1e40, "float32")


@pytest.mark.parametrize("bad", ["False", "True", 0, 1, None])
def test_enable_x64_takes_only_a_bool(bad):
    import jax

    from superstat._precision import enable_x64

    before = jax.config.read("jax_enable_x64")
    with pytest.raises(ValueError, match=r"^enabled must be True or False"):
        enable_x64(bad)
    assert jax.config.read("jax_enable_x64") == before
