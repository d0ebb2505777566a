"""Plain-NumPy batch scheme (a fraction f of the particles collides per step).

The same scheme as ``superstat.collisions`` (method="batch"), written the
obvious NumPy way: a random choice of 2K distinct particles per step
(``Generator.choice(..., replace=False)``), one fancy-index gather and one
scatter of c and S. Pure gas, restitution r.
"""

from __future__ import annotations

import numpy as np


def run_numpy_batch(n, r, t, fraction, seed=0):
    """Simulate the pure gas to time t; returns (c, S, log_v0, n_collisions)."""
    rng = np.random.default_rng(seed)
    c = rng.standard_normal(n)
    s = np.ones(n)
    k = int(fraction * n / 2)
    steps = int(round(t * n / (2 * k)))
    return loop_numpy_batch(c, s, r, k, steps, rng)


def loop_numpy_batch(c, s, r, k, steps, rng):
    """The collision loop alone, in place on the initial state ``c``, ``s`` (K = ``k``
    pairs per step); returns (c, S, log_v0, n_collisions). Timed by the benchmark
    without the initial draw."""
    n = c.shape[0]
    eps = (1 + r) / 2
    p2, q2 = (1 - eps) ** 2, eps**2
    log_v0 = 0.0
    for i in range(steps):
        idx = rng.choice(n, 2 * k, replace=False)
        a, b = idx[:k], idx[k:]
        ca, cb = c[a], c[b]
        sa, sb = s[a], s[b]
        d = ca - cb
        c[a] = ca - eps * d
        c[b] = cb + eps * d
        s[a] = p2 * sa + q2 * sb
        s[b] = p2 * sb + q2 * sa
        if (i + 1) % max(1, n // (2 * k)) == 0:
            c -= c.mean()
            tt = np.mean(c * c)
            c /= np.sqrt(tt)
            s /= tt
            log_v0 += 0.5 * np.log(tt)
    return c, s, log_v0, steps * k
