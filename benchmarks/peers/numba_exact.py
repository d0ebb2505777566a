"""A compiled sequential loop of the exact algorithm (numba, one core).

Random pairs (i, j), i != j uniform, applied one at a time; time advances by
2/N per collision. Velocities and conditional variances S, renormalised once
per unit of t. Needs the ``bench`` extra (numba).
"""

from __future__ import annotations

import numpy as np

try:
    import numba
except ImportError:  # pragma: no cover - optional
    numba = None


def _loop(c, s, n_coll, eps, seed):
    np.random.seed(seed)  # noqa: NPY002 (numba supports the legacy API)
    n = c.shape[0]
    p2 = (1 - eps) ** 2
    q2 = eps * eps
    block = n // 2
    log_v0 = 0.0
    for step in range(n_coll):
        i = np.random.randint(0, n)  # noqa: NPY002
        j = np.random.randint(0, n - 1)  # noqa: NPY002
        if j >= i:
            j += 1
        d = c[i] - c[j]
        c[i] -= eps * d
        c[j] += eps * d
        si = s[i]
        sj = s[j]
        s[i] = p2 * si + q2 * sj
        s[j] = p2 * sj + q2 * si
        if (step + 1) % block == 0:
            m = 0.0
            for x in range(n):
                m += c[x]
            m /= n
            tt = 0.0
            for x in range(n):
                c[x] -= m
                tt += c[x] * c[x]
            tt /= n
            f = 1.0 / np.sqrt(tt)
            for x in range(n):
                c[x] *= f
                s[x] /= tt
            log_v0 += 0.5 * np.log(tt)
    return log_v0


_jit_loop = numba.njit(cache=False)(_loop) if numba is not None else None


def run_numba_exact(n, r, t, seed=0):
    """Simulate the pure gas to time t; returns (c, S, log_v0, n_collisions)."""
    if _jit_loop is None:
        raise RuntimeError("numba is not installed (pip install superstat[bench])")
    rng = np.random.default_rng(seed)
    c = rng.standard_normal(n)
    s = np.ones(n)
    n_coll = int(round(t * n / 2))
    log_v0 = _jit_loop(c, s, n_coll, (1 + r) / 2, seed)
    return c, s, log_v0, n_coll


def loop_numba_exact(c, s, r, n_coll, seed=0):
    """The compiled collision loop alone, in place on ``c``, ``s`` (the initial draw
    excluded, as the benchmark times it); returns log_v0."""
    if _jit_loop is None:
        raise RuntimeError("numba is not installed (pip install superstat[bench])")
    return _jit_loop(c, s, int(n_coll), (1 + r) / 2, seed)


def warm_up():
    if _jit_loop is not None:
        _jit_loop(np.array([1.0, -1.0, 0.5, -0.5]), np.ones(4), 4, 0.75, 0)
