"""Frozen dataclasses registered as JAX pytrees (scenes, Langevin sources, integrators).

Physical quantities are data fields (traced, so they can be vmapped over,
differentiated and sampled); fields marked ``static`` fix shapes or Python
control flow and are part of the tree structure.

Example::

    >>> @pytree_dataclass
    ... class Gas:
    ...     r: float
    ...     n: int = static_field(3)
    >>> import jax
    >>> jax.tree_util.tree_leaves(Gas(r=0.5))
    [0.5]
"""

from __future__ import annotations

import dataclasses

import jax

__all__ = ["pytree_dataclass", "static_field"]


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
