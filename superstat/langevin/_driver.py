"""The Langevin chunk driver: a compiled scan of saves, chunked in Python for a progress bar.

:func:`scan_saves` runs ``n_saves * save_every`` steps of a model's
``advance(key, carry, params) -> carry`` and saves ``observe(carry)`` after
every ``save_every`` steps (one compilation per model, shape and
configuration: ``advance`` and ``observe`` are module-level functions, static
under ``jax.jit``). :func:`run_chunks` calls it on equal chunks of ``n`` saves
(``n`` a divisor of ``n_saves``, so the compiled function is reused) and
concatenates the saved outputs along axis 0. Each step draws its randomness
from ``fold_in(key, step)``, so the chunking does not change the result.
"""

from __future__ import annotations

from functools import partial

import jax
import numpy as np

__all__ = ["chunk_length", "run_chunks", "scan_saves"]


@partial(jax.jit, static_argnums=(0, 1), static_argnames=("n_saves", "save_every"))
def scan_saves(advance, observe, key, carry, params, *, n_saves, save_every):
    """``n_saves`` saves of ``observe(carry)``, ``save_every`` calls of ``advance`` apart."""

    def one_step(c, _):
        return advance(key, c, params), None

    def one_save(c, _):
        c, _ = jax.lax.scan(one_step, c, None, length=save_every)
        return c, observe(c)

    return jax.lax.scan(one_save, carry, None, length=n_saves)


def chunk_length(n_saves: int, progress: bool, target_chunks: int = 20) -> int:
    if not progress or n_saves <= 1:
        return n_saves
    want = max(1, -(-n_saves // target_chunks))
    for d in range(want, n_saves + 1):
        if n_saves % d == 0:
            return d
    return n_saves  # pragma: no cover


def run_chunks(chunk_fn, carry, n_saves: int, progress: bool, desc: str = "simulating"):
    n = chunk_length(n_saves, progress)
    outs = []
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=n_saves, desc=desc, unit="save")
    for _ in range(n_saves // n):
        carry, out = chunk_fn(carry, n)
        outs.append(out)
        if bar is not None:
            jax.block_until_ready(out)
            bar.update(n)
    if bar is not None:
        bar.close()
    if len(outs) == 1:
        return carry, outs[0]
    return carry, jax.tree_util.tree_map(lambda *xs: np.concatenate(xs, axis=0), *outs)
