"""A keyed pseudo-random bijection of ``[0, N)`` for drawing disjoint pairs.

The batch scheme needs, at every step, ``2K`` *distinct* random particle
indices. Drawing a random permutation per step costs ``O(N log N)``; instead the
indices are the images of the positions ``0 .. 2K-1`` under a bijection of
``[0, 2^b)`` (``b = ceil(log2 N)``): an 8-round Feistel network whose round
keys come fresh from ``jax.random.bits`` at every step. Images ``>= N`` are
mapped again (cycle walking) until they land in ``[0, N)``; since the map is a
bijection, the walk stays inside the cycle of the starting point and ends, and
distinct starts give distinct results. For ``N`` a power of two no walk is
needed; otherwise each walk is needed with probability ``< 1/2``.

Eight rounds: with four, the pairs formed by neighbouring positions are
measurably non-uniform for small ``N`` (chi-square p ~ 1e-47 at N = 12 over
6000 keys); with eight no bias was detected (tests/collisions/test_collisions_feistel.py).
The round function has two 32-bit multiplies and returns the high bits of the
second product; it replaced a three-multiply murmur3 finaliser (a third less
time for the network; both pass pair chi-square tests at N = 12 over three
seeds and at N = 40). A one-multiply round
failed the N = 12 pair test (p ~ 1e-15). Known limit: for N = 6 (a 3-bit
domain with a 1-bit half) the pairs are measurably non-uniform (p ~ 1e-12 over
6000 keys) with either round function.

The network splits ``x`` into a high part (``b - b//2`` bits) and a low part
(``b//2`` bits) and alternates ``hi ^= F(lo)`` and ``lo ^= F(hi)``; each round
is invertible whatever ``F`` is, so the whole map is a bijection.

Example::

    >>> import jax, numpy as np
    >>> idx = feistel_indices(jax.random.key(0), 10, 6)
    >>> len(set(np.asarray(idx).tolist()))
    6
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax import lax

__all__ = ["n_bits", "feistel_indices"]

N_ROUNDS = 8


def n_bits(n: int) -> int:
    """Bits of the Feistel domain for ``[0, n)``: ``max(2, ceil(log2 n))``."""
    return max(2, (int(n) - 1).bit_length())


def _round_fn(x, k):
    # Two multiplies: h = (x + k) C1, h ^= h >> 15, h *= C2; the high 15 bits
    # (the best-mixed ones of a product) are returned (half-widths are <= 15
    # bits since N <= 2^30). uint32 arithmetic wraps.
    h = (x + k) * jnp.uint32(0x9E3779B1)
    h = h ^ (h >> 15)
    return (h * jnp.uint32(0x85EBCA6B)) >> 17


def _permute(x, keys, bits):
    lo_bits = bits // 2
    hi_bits = bits - lo_bits
    lo_mask = jnp.uint32((1 << lo_bits) - 1)
    hi_mask = jnp.uint32((1 << hi_bits) - 1)
    lo = x & lo_mask
    hi = x >> lo_bits
    for r in range(N_ROUNDS):
        if r % 2 == 0:
            hi = hi ^ (_round_fn(lo, keys[r]) & hi_mask)
        else:
            lo = lo ^ (_round_fn(hi, keys[r]) & lo_mask)
    return (hi << lo_bits) | lo


def feistel_indices(key, n: int, size: int):
    """``size`` distinct pseudo-random indices in ``[0, n)`` (int32, shape (size,)).

    ``n`` and ``size`` are static (``size <= n``). Work is ``O(size)``: no sort
    and no per-element random numbers (eight 32-bit round keys per call).
    """
    bits = n_bits(n)
    keys = jax.random.bits(key, (N_ROUNDS,), jnp.uint32)
    x = _permute(jnp.arange(size, dtype=jnp.uint32), keys, bits)
    nn = jnp.uint32(n)

    def cond(y):
        return jnp.any(y >= nn)

    def body(y):
        return jnp.where(y >= nn, _permute(y, keys, bits), y)

    # The loop also runs (for zero iterations) when n is a power of two: its
    # result is a materialised array, which XLA cannot fuse into the gathers
    # that consume it. Without it XLA-CPU recomputed the whole network inside
    # every consumer (once per gathered element and per use), which made the
    # batch step about 4x slower (benchmarks/collisions.md).
    return lax.while_loop(cond, body, x).astype(jnp.int32)
