"""Validation of data samples before any model is traced or compiled."""

from __future__ import annotations

import numpy as np

from superstat._validation import check_array

__all__ = ["check_sample"]


def check_sample(name: str, x, *, min_size: int = 10, support: str = "real") -> np.ndarray:
    """Return ``x`` as a flat float64 array, or raise ValueError naming the problem.

    Checks, in order: empty, non-finite (NaN or inf), too few values, constant,
    and for ``support="positive"`` values <= 0.
    """
    arr = np.asarray(x)
    if arr.size == 0:
        raise ValueError(f"{name} is empty: need at least {min_size} values")
    arr = check_array(name, arr, min_size=1).astype(np.float64).ravel()
    if arr.size < min_size:
        raise ValueError(f"{name} holds {arr.size} value(s): too few, need at least {min_size}")
    if np.all(arr == arr[0]):
        raise ValueError(f"{name} is constant (every value is {arr[0]!r}): nothing to fit")
    if support in ("positive", "tail") and np.any(arr <= 0):
        raise ValueError(f"{name} must be > 0, holds {int(np.sum(arr <= 0))} value(s) <= 0")
    return arr
