"""Validation shared by the Langevin sources (concrete values only)."""

from __future__ import annotations

from superstat._validation import check_each_range, is_inspectable, is_number

__all__ = ["positive_if_number", "range_if_number", "check_gamma_matches"]


def positive_if_number(name, value):
    """Every element of a concrete ``value`` finite and > 0 (a one-element list is a number)."""
    if is_inspectable(value):
        check_each_range(name, value, 0.0, None, lo_open=True)


def range_if_number(name, value, lo=None, hi=None, **kw):
    """Every element of a concrete ``value`` finite and in the interval."""
    if is_inspectable(value):
        check_each_range(name, value, lo, hi, **kw)


def check_gamma_matches(source, gamma):
    """A source that names its own gamma must agree with the simulation's."""
    g = getattr(source, "gamma", None)
    if g is not None and is_number(g) and is_number(gamma) and float(g) != float(gamma):
        raise ValueError(
            f"{type(source).__name__}.gamma = {float(g)!r} differs from the simulation's "
            f"gamma = {float(gamma)!r}; give gamma once (the source's may be left as None)"
        )
