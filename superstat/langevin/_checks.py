"""Validation shared by the Langevin sources (concrete values only)."""

from __future__ import annotations

import jax
import numpy as np

from superstat._validation import check_each_range, is_concrete
from superstat.langevin._pytree import is_number

__all__ = ["positive_if_number", "range_if_number", "check_gamma_matches"]


def _concrete_value(value) -> bool:
    """A concrete number, list or array (tracers and JAX's pytree placeholders skip)."""
    if not is_concrete(value):
        return False
    return isinstance(value, (bool, int, float, str, bytes, list, tuple, np.number, np.ndarray,
                              jax.Array))


def positive_if_number(name, value):
    """Every element of a concrete ``value`` finite and > 0 (a one-element list is a number)."""
    if _concrete_value(value):
        check_each_range(name, value, 0.0, None, lo_open=True)


def range_if_number(name, value, lo=None, hi=None, **kw):
    """Every element of a concrete ``value`` finite and in the interval."""
    if _concrete_value(value):
        check_each_range(name, value, lo, hi, **kw)


def check_gamma_matches(source, gamma):
    """A source that names its own gamma must agree with the simulation's."""
    g = getattr(source, "gamma", None)
    if g is not None and is_number(g) and is_number(gamma) and float(g) != float(gamma):
        raise ValueError(
            f"{type(source).__name__}.gamma = {float(g)!r} differs from the simulation's "
            f"gamma = {float(gamma)!r}; give gamma once (the source's may be left as None)"
        )


def derived_temperature(v_rel, *, f_ab, gamma, scale):
    """T = 1/beta from a relative velocity, Eq. (8): T = f_ab^2 v_rel^2 / gamma.

    With ``scale`` given, T = scale * v_rel^2: the limit gamma -> 0 at fixed
    ratio (8), where the scale of beta is a free constant.
    """
    c = (f_ab * f_ab) / gamma if scale is None else scale
    return c * v_rel * v_rel
