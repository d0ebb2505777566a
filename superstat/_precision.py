"""Floating-point precision as an explicit, validated setting.

JAX computes in float32 unless 64-bit mode is on. A user who asks for
``dtype="float64"`` while 64-bit mode is off would silently get float32; this
module turns that into an error that says how to switch it on.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

__all__ = ["enable_x64", "resolve_dtype"]


def enable_x64(enabled: bool = True) -> None:
    """Switch JAX's 64-bit mode on (or off). Call before building arrays.

    ``enabled`` must be a bool (``True`` or ``False``; a numpy bool too): a string
    such as ``'False'`` is refused, not read as true.
    """
    import numpy as np

    if not isinstance(enabled, (bool, np.bool_)):
        raise ValueError(f"enabled must be True or False, got {enabled!r}")
    jax.config.update("jax_enable_x64", bool(enabled))


def resolve_dtype(dtype) -> jnp.dtype:
    """Map ``"float32"``/``"float64"`` (or numpy dtypes) to a JAX float dtype.

    Raises ``ValueError`` if ``dtype`` is not a real floating type, or if it is
    float64 while 64-bit mode is off.
    """
    try:
        dt = jnp.dtype(dtype)
    except TypeError as exc:
        raise ValueError(f"dtype must be 'float32' or 'float64', got {dtype!r}") from exc
    if dt not in (jnp.dtype("float32"), jnp.dtype("float64")):
        raise ValueError(f"dtype must be 'float32' or 'float64', got {dtype!r}")
    if dt == jnp.dtype("float64") and not jax.config.read("jax_enable_x64"):
        raise ValueError(
            "dtype='float64' needs JAX's 64-bit mode: call superstat.enable_x64() "
            "(or set JAX_ENABLE_X64=1) before building arrays"
        )
    return dt
