"""Frozen dataclasses registered as JAX pytrees.

Physical quantities are data fields (traced, so they can be vmapped over,
differentiated and sampled); fields marked ``static`` fix shapes or Python
control flow and are part of the tree structure.
"""

from __future__ import annotations

import dataclasses

import jax
import numpy as np

__all__ = ["pytree_dataclass", "static_field", "is_number"]


def static_field(default=dataclasses.MISSING, **kwargs):
    """A dataclass field that is static (part of the pytree structure)."""
    return dataclasses.field(default=default, metadata={"static": True}, **kwargs)


def pytree_dataclass(cls):
    """Make ``cls`` a frozen dataclass and register it as a pytree."""
    cls = dataclasses.dataclass(frozen=True)(cls)
    data, meta = [], []
    for f in dataclasses.fields(cls):
        (meta if f.metadata.get("static", False) else data).append(f.name)
    return jax.tree_util.register_dataclass(cls, data_fields=data, meta_fields=meta)


def is_number(value) -> bool:
    """True for a concrete real scalar (Python, numpy or a concrete JAX 0-d array).

    Validation in ``__post_init__`` runs only on such values: tracers and the
    placeholders JAX puts in pytrees during transformations pass unchecked.
    """
    if isinstance(value, bool):
        return False
    if isinstance(value, (int, float, np.number)):
        return True
    if isinstance(value, (np.ndarray, jax.Array)):
        if isinstance(value, jax.core.Tracer):
            return False
        return np.ndim(value) == 0
    return False
