"""Checks of user input, run in Python before anything is traced or compiled.

Every public entry point validates its concrete arguments with these helpers,
so that bad input raises a :class:`ValueError` that names the parameter and its
allowed range, instead of surfacing later as a silent NaN. Values that are JAX
tracers (for example inside a numpyro model or under ``jax.grad``) cannot be
inspected and are passed through unchecked.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

__all__ = [
    "is_concrete",
    "check_finite",
    "check_real",
    "check_range",
    "check_positive",
    "check_int",
    "check_array",
    "check_choice",
]


def is_concrete(value) -> bool:
    """True if ``value`` can be inspected now (not a JAX tracer)."""
    try:
        import jax.core

        if isinstance(value, jax.core.Tracer):
            return False
    except Exception:  # pragma: no cover - jax is a hard dependency
        pass
    return True


def _fmt_interval(lo, hi, lo_open, hi_open) -> str:
    left = "(" if lo_open else "["
    right = ")" if hi_open else "]"
    lo_s = "-inf" if lo is None else f"{lo:g}"
    hi_s = "inf" if hi is None else f"{hi:g}"
    return f"{left}{lo_s}, {hi_s}{right}"


def check_real(name: str, value) -> float:
    """Return ``value`` as a Python float, or raise naming ``name``."""
    if isinstance(value, bool):
        raise ValueError(f"{name} must be a real number, got the bool {value!r}")
    try:
        arr = np.asarray(value)
    except Exception as exc:  # pragma: no cover - defensive
        raise ValueError(f"{name} must be a real number, got {value!r}") from exc
    if arr.ndim != 0 or not np.issubdtype(arr.dtype, np.number) or np.iscomplexobj(arr):
        raise ValueError(f"{name} must be a real scalar, got {value!r}")
    return float(arr)


def check_finite(name: str, value) -> float:
    """A finite real scalar."""
    if not is_concrete(value):
        return value
    x = check_real(name, value)
    if not math.isfinite(x):
        raise ValueError(f"{name} must be finite, got {x!r}")
    return x


def check_range(
    name: str,
    value,
    lo: float | None = None,
    hi: float | None = None,
    *,
    lo_open: bool = False,
    hi_open: bool = False,
) -> float:
    """A finite real scalar in the interval given by ``lo``, ``hi``.

    Example: ``check_range("r", 1.5, 0.0, 1.0)`` raises
    ``ValueError: r must be in [0, 1], got 1.5``.
    """
    if not is_concrete(value):
        return value
    x = check_finite(name, value)
    bad = (
        (lo is not None and (x < lo or (lo_open and x == lo)))
        or (hi is not None and (x > hi or (hi_open and x == hi)))
    )
    if bad:
        raise ValueError(f"{name} must be in {_fmt_interval(lo, hi, lo_open, hi_open)}, got {x!r}")
    return x


def check_positive(name: str, value) -> float:
    """A finite real scalar > 0."""
    return check_range(name, value, 0.0, None, lo_open=True)


def check_int(name: str, value, lo: int | None = None, hi: int | None = None) -> int:
    """A Python integer (numpy integers accepted) in ``[lo, hi]``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    v = int(value)
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        raise ValueError(f"{name} must be an integer in {_fmt_interval(lo, hi, False, False)}, got {v}")
    return v


def check_array(name: str, value, *, ndim: int | Sequence[int] | None = None, min_size: int = 1):
    """A finite real numpy array (copied from ``value``).

    Raises naming ``name`` if the array is empty, holds NaN or inf, is complex
    or has the wrong number of dimensions.
    """
    if not is_concrete(value):
        return value
    arr = np.asarray(value)
    if not np.issubdtype(arr.dtype, np.number) or np.iscomplexobj(arr):
        raise ValueError(f"{name} must be a real array, got dtype {arr.dtype}")
    if ndim is not None:
        allowed = (ndim,) if isinstance(ndim, int) else tuple(ndim)
        if arr.ndim not in allowed:
            raise ValueError(f"{name} must have ndim in {allowed}, got shape {arr.shape}")
    if arr.size < min_size:
        raise ValueError(f"{name} must hold at least {min_size} values, got {arr.size}")
    n_bad = int(np.size(arr) - np.count_nonzero(np.isfinite(arr)))
    if n_bad:
        raise ValueError(f"{name} holds {n_bad} non-finite value(s) (NaN or inf)")
    return arr


def check_choice(name: str, value, choices: Sequence[str]) -> str:
    """One of a fixed set of strings."""
    if value not in choices:
        raise ValueError(f"{name} must be one of {sorted(choices)}, got {value!r}")
    return value
