"""The two collision schemes by name: each one's state, ``init`` and all-members step.

``cfg.method`` picks the module (:mod:`superstat.collisions.batch`,
:mod:`superstat.collisions.exact`); this is the one place that maps the name
to the code, so a third scheme is one new module plus an entry here.
"""

from __future__ import annotations

from superstat.collisions import batch, exact

__all__ = ["SCHEMES", "scheme", "init"]

SCHEMES = {"batch": batch, "exact": exact}


def scheme(cfg):
    """The module of the scheme ``cfg.method``."""
    return SCHEMES[cfg.method]


def init(key, scene, cfg, *, jax_stream: bool = True):
    """One member's initial state in the scheme of ``cfg`` (``BatchState`` or ``ExactState``);
    ``jax_stream=False`` skips what only the JAX step reads (see ``exact.init``)."""
    return scheme(cfg).init(key, scene, cfg, jax_stream=jax_stream)
