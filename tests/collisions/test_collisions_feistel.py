"""The keyed bijection that draws the batch scheme's disjoint pairs."""

import jax
import numpy as np
import pytest
from scipy import stats

from superstat.collisions.feistel import N_ROUNDS, _permute, feistel_indices, n_bits


@pytest.mark.parametrize("n", [2, 3, 5, 64, 1000, 1024, 4099])
def test_indices_are_distinct_and_in_range(n):
    for s in range(3):
        idx = np.asarray(feistel_indices(jax.random.key(s), n, n))
        assert idx.min() >= 0 and idx.max() < n
        assert len(np.unique(idx)) == n  # a permutation of [0, n)


@pytest.mark.parametrize("n", [4, 6, 1000, 1024])
def test_network_is_a_bijection_of_its_domain(n):
    """The N_ROUNDS-round network (one key per round) permutes [0, 2^bits), every
    round key matters, and feistel_indices is that network (no walk for N = 2^b)."""
    bits = n_bits(n)
    keys = jax.random.bits(jax.random.key(3), (N_ROUNDS,), np.uint32)
    dom = np.arange(2**bits, dtype=np.uint32)
    x = np.asarray(_permute(dom, keys, bits))
    assert sorted(x.tolist()) == list(range(2**bits))
    # a changed key in any round changes the permutation (checked on 10-bit domains; a
    # 2- or 3-bit domain has so few permutations that a changed key may give the same one)
    for r in range(N_ROUNDS if bits >= 10 else 0):
        other = np.asarray(keys).copy()
        other[r] ^= np.uint32(0x5BD1E995)
        assert not np.array_equal(np.asarray(_permute(dom, other, bits)), x), r
    if n == 2**bits:
        key = jax.random.key(5)
        same = jax.random.bits(key, (N_ROUNDS,), np.uint32)
        np.testing.assert_array_equal(
            np.asarray(feistel_indices(key, n, n)), np.asarray(_permute(dom, same, bits))
        )


def test_images_are_uniform_and_pairs_unbiased():
    """Chi-square tests over 6000 keys at N = 12 (false-alarm rate 1e-5 each).

    The image of position 0 must be uniform over [0, 12), and the unordered
    pair formed by positions (0, 1) uniform over the 66 pairs.
    """
    n, reps = 12, 6000
    keys = jax.random.split(jax.random.key(11), reps)
    idx = np.asarray(jax.vmap(lambda k: feistel_indices(k, n, 2))(keys))
    counts = np.bincount(idx[:, 0], minlength=n)
    assert stats.chisquare(counts).pvalue > 1e-5
    a, b = np.minimum(idx[:, 0], idx[:, 1]), np.maximum(idx[:, 0], idx[:, 1])
    code = a * n + b
    pairs = [i * n + j for i in range(n) for j in range(i + 1, n)]
    pc = np.array([np.sum(code == c) for c in pairs])
    assert pc.sum() == reps
    assert stats.chisquare(pc).pvalue > 1e-5
