"""The keyed bijection that draws the batch scheme's disjoint pairs."""

import jax
import numpy as np
import pytest
from scipy import stats

from superstat.collisions.feistel import _permute, feistel_indices, n_bits


@pytest.mark.parametrize("n", [2, 3, 5, 64, 1000, 1024, 4099])
def test_indices_are_distinct_and_in_range(n):
    for s in range(3):
        idx = np.asarray(feistel_indices(jax.random.key(s), n, n))
        assert idx.min() >= 0 and idx.max() < n
        assert len(np.unique(idx)) == n  # a permutation of [0, n)


def test_network_is_a_bijection_of_its_domain():
    bits = n_bits(1000)
    keys = jax.random.bits(jax.random.key(3), (4,), np.uint32)
    x = np.asarray(_permute(np.arange(2**bits, dtype=np.uint32), keys, bits))
    assert sorted(x.tolist()) == list(range(2**bits))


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
