r"""The batch scheme's mean-field law at a step count: iterates of its scaled map.

The batch scheme with fraction ``f`` is a discrete map (docs/theory.md §2.5):
from a Gaussian start, ``steps = t / f`` iterations of
``G -> (1 - f) G(k/lambda) + f G(pk/lambda) G(qk/lambda)``
(:func:`superstat.theory.batch_cf_step`) give the law of the scaled velocity
at ``t`` collisions per particle, exactly in the mean-field limit. Paths are
cached per ``(r, f)`` and continued from the latest step count below the one
asked for.
"""

from __future__ import annotations

import functools

import numpy as np

__all__ = ["batch_cf_grid", "K_MAX", "NUM"]

K_MAX = 40.0
NUM = 2001
_K_MAX, _NUM = K_MAX, NUM

_PATHS: dict = {}  # (r, f) -> {steps: excess E on the grid}, to continue from


@functools.lru_cache(maxsize=1)
def _advance_fn():
    import jax

    from superstat.theory import batch_cf_step

    @jax.jit
    def run(E, r, f, n):
        return jax.lax.fori_loop(0, n, lambda _, e: batch_cf_step(e, _K_MAX, f, r), E)

    return run


def _advance(E, r, f, n):
    return _advance_fn()(E, r, f, n)


def batch_cf_grid(r: float, f: float, steps: int) -> np.ndarray:
    """Mean-field cf of the batch scheme after ``steps`` steps from a Gaussian, on the grid.

    Iterates :func:`superstat.theory.batch_cf_step` (the theory module's
    scaled map), continuing from the latest cached step count below ``steps``.
    """
    import jax
    import jax.numpy as jnp

    k = np.linspace(0.0, _K_MAX, _NUM)
    with jax.enable_x64(True):
        path = _PATHS.setdefault((r, f), {0: jnp.zeros(_NUM, jnp.float64)})
        if steps not in path:
            start = max(s for s in path if s <= steps)
            path[steps] = _advance(path[start], r, f, steps - start)
        E = np.asarray(path[steps], dtype=float)
    return np.exp(-0.5 * k * k) + k * k * E
