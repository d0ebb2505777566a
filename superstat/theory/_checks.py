"""Validation of possibly-array parameters, built on :mod:`superstat._validation`.

Scalars go through ``check_range``; concrete arrays are checked element by
element with the same message format. Tracers pass through unchecked.
"""

from __future__ import annotations

import numpy as np

from superstat._validation import check_range, is_concrete

__all__ = ["check_range_all", "check_positive_all", "check_finite_all"]


def check_range_all(name, value, lo=None, hi=None, *, lo_open=False, hi_open=False):
    """Every element of ``value`` is finite and in the interval; returns ``value``."""
    if not is_concrete(value):
        return value
    arr = np.asarray(value)
    if arr.ndim == 0:
        check_range(name, value, lo, hi, lo_open=lo_open, hi_open=hi_open)
        return value
    if not np.issubdtype(arr.dtype, np.number) or np.iscomplexobj(arr):
        raise ValueError(f"{name} must be real, got dtype {arr.dtype}")
    for x in arr.ravel():
        if (
            not np.isfinite(x)
            or (lo is not None and (x < lo or (lo_open and x == lo)))
            or (hi is not None and (x > hi or (hi_open and x == hi)))
        ):
            check_range(name, float(x), lo, hi, lo_open=lo_open, hi_open=hi_open)
    return value


def check_positive_all(name, value):
    """Every element finite and > 0."""
    return check_range_all(name, value, 0.0, None, lo_open=True)


def check_finite_all(name, value):
    """Every element finite (NaN and inf rejected)."""
    return check_range_all(name, value)
