"""Checks of user input, run in Python before anything is traced or compiled.

Every public entry point validates its concrete arguments with these helpers,
so that bad input raises a :class:`ValueError` that names the parameter and its
allowed range, instead of surfacing later as a silent NaN. Values that are JAX
tracers (for example inside a numpyro model or under ``jax.grad``) cannot be
inspected and are passed through unchecked.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence

import numpy as np

__all__ = [
    "is_concrete",
    "is_inspectable",
    "is_number",
    "show",
    "check_finite",
    "check_real",
    "check_range",
    "check_positive",
    "check_int",
    "check_array",
    "check_choice",
    "values_of",
    "check_each_range",
    "check_in_dtype",
    "check_key",
    "check_memory",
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


def is_inspectable(value) -> bool:
    """True for a concrete number, string, list or array that validation can look at.

    False for a JAX tracer, ``None`` and the placeholders JAX puts in pytrees
    during transformations (``object()`` leaves and the like), which pass
    unchecked.
    """
    import jax

    if not is_concrete(value):
        return False
    return isinstance(value, (bool, int, float, str, bytes, list, tuple, np.number, np.ndarray,
                              jax.Array))


def is_number(value) -> bool:
    """True for a concrete real scalar (Python, numpy or a concrete JAX 0-d array).

    Validation in ``__post_init__`` runs only on such values: tracers and the
    placeholders JAX puts in pytrees during transformations pass unchecked.
    """
    import jax

    if isinstance(value, bool):
        return False
    if isinstance(value, (int, float, np.number)):
        return True
    if isinstance(value, (np.ndarray, jax.Array)):
        if not is_concrete(value):
            return False
        return np.ndim(value) == 0
    return False


def show(value) -> str:
    """``value`` for a message: numpy and JAX scalars as plain numbers (``1.0``, not
    ``np.float64(1.0)``), anything else as its ``repr``."""
    if isinstance(value, (np.generic, np.ndarray)) and np.ndim(value) == 0:
        value = value.item()
    return repr(value)


def _fmt_interval(lo, hi, lo_open, hi_open) -> str:
    # an infinite end is never attained: "(0, inf)", not "(0, inf]"
    left = "(" if lo_open or lo is None else "["
    right = ")" if hi_open or hi is None else "]"
    def fmt(x):
        return str(x) if isinstance(x, (int, np.integer)) else f"{x:g}"

    lo_s = "-inf" if lo is None else fmt(lo)
    hi_s = "inf" if hi is None else fmt(hi)
    return f"{left}{lo_s}, {hi_s}{right}"


def check_real(name: str, value) -> float:
    """Return ``value`` as a Python float, or raise naming ``name``.

    A one-element list or array is checked like the number it holds.
    """
    vals = values_of(name, value)
    if vals is None:  # a tracer
        return value
    if vals.size != 1:
        raise ValueError(f"{name} must be a real number, got {vals.size} values: {value!r}")
    return float(vals[0])


def check_finite(name: str, value) -> float:
    """A finite real scalar."""
    if not is_concrete(value):
        return value
    x = check_real(name, value)
    if math.isinf(x):
        raise ValueError(f"{name} must be finite, got {x!r}: out of range, an overflow "
                         "(float32 holds magnitudes up to 3.4e38, float64 up to 1.8e308)")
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
        raise ValueError(f"{name} must be an integer, got {show(value)}")
    v = int(value)
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        raise ValueError(
            f"{name} must be an integer in {_fmt_interval(lo, hi, False, False)}, got {v}"
        )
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


def values_of(name: str, value):
    """The elements of a concrete number, list, tuple or array, as a float64 array.

    A one-element list or array is a number here, and a longer one (a sweep) is
    checked element by element. Raises naming ``name`` for strings, ``None``,
    bools, complex or non-numeric values. Returns ``None`` for a JAX tracer.
    """
    if not is_concrete(value):
        return None
    if isinstance(value, (str, bytes)) or value is None:
        raise ValueError(f"{name} must be a real number (or an array of them), got {value!r}")
    if isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be a real number, got the bool {show(value)}")
    try:
        arr = np.asarray(value)
    except Exception as exc:
        raise ValueError(
            f"{name} must be a real number (or an array of them), got {value!r}"
        ) from exc
    if arr.dtype == object:
        try:
            arr = arr.astype(np.float64)
        except (TypeError, ValueError) as exc:
            raise ValueError(
                f"{name} must be a real number (or an array of them), got {value!r}"
            ) from exc
    if arr.dtype == np.bool_ or not np.issubdtype(arr.dtype, np.number) or np.iscomplexobj(arr):
        raise ValueError(f"{name} must be real, got {show(value)} (dtype {arr.dtype})")
    if arr.size == 0:
        raise ValueError(f"{name} must hold at least one value, got an empty array")
    return np.ravel(arr).astype(np.float64)


def check_each_range(name, value, lo=None, hi=None, *, lo_open=False, hi_open=False):
    """Every element of ``value`` (number, list or array) finite and in the interval.

    Tracers pass through; returns ``value`` unchanged.
    """
    try:
        vals = values_of(name, value)
    except ValueError as exc:
        raise ValueError(f"{exc}; {name} must be in "
                         f"{_fmt_interval(lo, hi, lo_open, hi_open)}") from None
    if vals is None:
        return value
    for x in vals.tolist():
        if not math.isfinite(x) or (lo is not None and (x < lo or (lo_open and x == lo))) or (
            hi is not None and (x > hi or (hi_open and x == hi))
        ):
            where = "" if vals.size == 1 else " (one element of the array)"
            why = (": out of range, an overflow (float32 holds magnitudes up to 3.4e38, "
                   "float64 up to 1.8e308)" if math.isinf(x) else "")
            raise ValueError(
                f"{name} must be in {_fmt_interval(lo, hi, lo_open, hi_open)}{where}, got {x!r}"
                + why
            )
    return value


def check_in_dtype(name, value, dtype, *, allow_zero=False):
    """Every element of ``value`` representable in ``dtype`` without overflow or underflow.

    float32 holds magnitudes in about [1.2e-38, 3.4e38]; a value outside becomes
    inf (or 0) and then NaN downstream. Raises naming ``name``, the dtype and its
    range; tracers pass through.
    """
    vals = values_of(name, value)
    if vals is None:
        return value
    fi = np.finfo(np.dtype(dtype))
    mag = np.abs(vals)
    bad_hi = mag > float(fi.max)
    bad_lo = (mag > 0) & (mag < float(fi.tiny)) if not allow_zero else np.zeros_like(bad_hi)
    if np.any(bad_hi) or np.any(bad_lo):
        x = float(vals[np.argmax(bad_hi | bad_lo)])
        what = "overflow to inf" if abs(x) > float(fi.max) else "underflow to 0"
        raise ValueError(
            f"{name} = {x!r} is out of the range of {np.dtype(dtype).name} (it would {what}): "
            f"magnitudes must be in [{float(fi.tiny):g}, {float(fi.max):g}]; use "
            "dtype='float64' (superstat.enable_x64()) or rescale"
        )
    return value


def check_key(name: str, key):
    """A JAX PRNG key: a typed key array (``jax.random.key(seed)``) or raw ``uint32``
    key data (``jax.random.PRNGKey(seed)``, shape ``(..., 2)``). Returns ``key``.

    Raises naming ``name`` for anything else (a string, ``None``, a plain int seed,
    a float array), before anything is traced.
    """
    import jax
    import jax.numpy as jnp

    if not is_concrete(key):
        return key
    hint = "make one with jax.random.key(seed)"
    if isinstance(key, jax.Array) and jnp.issubdtype(key.dtype, jax.dtypes.prng_key):
        return key
    if isinstance(key, (str, bytes, bool, int, float)) or key is None:
        raise ValueError(f"{name} must be a JAX PRNG key ({hint}), got {key!r}")
    try:
        arr = np.asarray(key)
    except Exception as exc:
        raise ValueError(f"{name} must be a JAX PRNG key ({hint}), got {key!r}") from exc
    width = np.asarray(jax.random.key_data(jax.random.key(0))).shape[-1]
    if arr.dtype != np.uint32 or arr.ndim < 1 or arr.shape[-1] != width:
        raise ValueError(
            f"{name} must be a JAX PRNG key ({hint}) "
            f"or raw uint32 key data of shape (..., {width}), "
            f"got dtype {arr.dtype} and shape {arr.shape}"
        )
    return key


def _available_bytes() -> int | None:
    """Memory of the default device (bytes), or the host's physical memory."""
    try:
        import jax

        stats = jax.devices()[0].memory_stats()
        if stats and stats.get("bytes_limit"):
            return int(stats["bytes_limit"])
    except Exception:  # pragma: no cover - backend dependent
        pass
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover - platform dependent
        return None


def check_memory(what: str, n_bytes: float, advice: str) -> None:
    """Refuse a run whose arrays would not fit in memory, naming the settings in ``what``."""
    avail = _available_bytes()
    if avail is not None and n_bytes > avail:
        raise ValueError(
            f"{what} needs about {n_bytes / 2**30:.3g} GiB of arrays, more than the "
            f"{avail / 2**30:.3g} GiB of memory here; {advice}"
        )
