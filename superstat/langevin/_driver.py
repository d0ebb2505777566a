"""Python-level chunking of a compiled scan: one compilation, a progress bar.

``run_chunks(chunk_fn, carry, n_saves, progress)`` calls ``chunk_fn(carry,
n)`` on equal chunks of ``n`` saves (``n`` a divisor of ``n_saves``, so the
compiled function is reused) and concatenates the saved outputs along axis 0.
"""

from __future__ import annotations

import jax
import numpy as np

__all__ = ["chunk_length", "run_chunks"]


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
