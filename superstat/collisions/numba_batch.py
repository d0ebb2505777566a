"""The batch scheme as a compiled loop on the CPU (optional numba).

``simulate(..., method="batch", backend="numba")`` runs this module instead of
the JAX step of :mod:`superstat.collisions.batch`. It is the same scheme: at
every step ``K = floor(f N / 2)`` disjoint uniformly random pairs, then
(Impurity scene, or a passive species of a scene of one's own) every
passive row collides with probability ``2K/N`` with a uniform fluid partner,
its gain by the partner's code from the tables, the partner unchanged; a
step lasts ``dt = 2K/N`` units of t (t counts collisions per particle). The
pairs are drawn differently: step ``s`` takes the first ``2K`` *distinct*
values of its candidate stream (i.i.d. uniform
on ``[0, N)``; a repeat, probability below ``2K/N = f``, is skipped) and
pairs them in order, ``(p_0, p_1), (p_2, p_3), ...``. Sequential sampling
without replacement, so the pairs are exactly uniform, where the JAX route's
keyed Feistel bijection (:mod:`superstat.collisions.feistel`) is
pseudo-random. Seeded results differ from the JAX backend's (equal in law,
not member by member); a member's result depends only on its seed.

The stream, for a member with seed ``z`` (its two JAX key words, as in
:mod:`superstat.collisions.numba_exact`, "The stream"): step ``s`` has the
base word ``h_s = mix(z ^ B + (s + 1) phi)``; its candidates ``2v`` and
``2v + 1`` are Lemire's map to ``[0, N)`` of the low and high halves of
``mix(h_s + (v + 1) phi)``. Impurity ``k`` (of ``m``) uses
``h = mix(z ^ I + (s m + k + 1) phi)``: it collides when
``(h >> 11) 2^-53 < 2K/N``, with fluid partner ``lemire(mix(h), N)``.
:func:`step_indices` and :func:`impurity_draws` reproduce both for tests.

Speed: repeats are found with a bitset of ``N`` bits (in the L1 or L2 cache
up to ``N = 2^22``), cleared at every step; each accepted pair is applied at
once (disjoint pairs commute), with the rows of the candidates ``LOOKAHEAD``
ahead prefetched. Members run in parallel over the CPU cores
(:func:`superstat.collisions.numba_exact.run_members`); one member is
sequential. Renormalisation (as :func:`superstat.collisions.state.renormalise`)
at every block boundary and at every stop.

Example::

    >>> from superstat.collisions import numba_batch
    >>> idx = numba_batch.step_indices(12345, 0, 10, 3)   # needs numba
    >>> len(set(idx.tolist())) == len(idx) == 6
    True
"""

from __future__ import annotations

import numpy as np

from superstat.collisions import numba_exact

__all__ = ["advance_host", "step_indices", "impurity_draws"]

numba = numba_exact.numba
LOOKAHEAD = 16
_PHI = 0x9E3779B97F4A7C15
_BATCH = 0x5851F42D4C957F2D  # separates the pairs' stream from the others of the seed
_IMPS = 0x2545F4914F6CDD1D  # the impurities' stream


if numba is not None:
    _U64 = numba.uint64
    _mix = numba_exact._mix
    _lemire = numba_exact._lemire
    _prefetch = numba_exact._prefetch
    _renormalise = numba_exact._renormalise
    _collide = numba_exact._collide

    @numba.njit(inline="always")
    def _word(base, v):
        """Word ``v`` of a step's stream; its halves are candidates ``2v`` and ``2v + 1``."""
        return _mix(base + _U64(v + 1) * _U64(_PHI))

    @numba.njit(inline="always")
    def _impurity(seed, s, k, m):
        h = _mix((seed ^ _U64(_IMPS)) + _U64(s * m + k + 1) * _U64(_PHI))
        return np.float64(h >> _U64(11)) * 1.1102230246251565e-16, _mix(h)

    @numba.njit(inline="always")
    def _step(x, counts, taken, seed, s, n, k, n_imp, p_hit, kind, codes, gab, gba, track_s,
              track_counts, ring, out):
        """Apply batch step ``s`` of the member's stream to ``x`` in place.

        ``taken``: a bitset of the particles drawn in this step (cleared
        here); when ``out`` has room (tests) the accepted indices are written
        to it in order.
        """
        taken[:] = 0
        mask = LOOKAHEAD - 1
        base = _mix((seed ^ _U64(_BATCH)) + _U64(s + 1) * _U64(_PHI))
        for v in range(0, LOOKAHEAD, 2):
            w = _word(base, v >> 1)
            c0 = _lemire(w, n)
            c1 = _lemire(w >> _U64(32), n)
            ring[v] = c0
            ring[v + 1] = c1
            _prefetch(x, c0)
            _prefetch(x, c1)
        e00 = gab[0, 0]
        v = 0
        got = 0
        a = 0
        while got < 2 * k:
            if v & 1 == 0:  # refill the two slots LOOKAHEAD ahead from one word
                w = _word(base, (v + LOOKAHEAD) >> 1)
                c0 = _lemire(w, n)
                c1 = _lemire(w >> _U64(32), n)
                _prefetch(x, c0)
                _prefetch(x, c1)
            c = ring[v & mask]
            ring[v & mask] = c0 if v & 1 == 0 else c1
            v += 1
            word = taken[c >> 6]
            bit = np.uint64(1) << np.uint64(c & 63)
            if word & bit:  # drawn before in this step: rejected (probability < 2K/N)
                continue
            taken[c >> 6] = word | bit
            if got < out.size:
                out[got] = c
            if got & 1 == 0:
                a = c
            else:
                if kind == 0:
                    ga = e00
                    gb = e00
                else:
                    ga = gab[codes[a], codes[c]]
                    gb = gba[codes[a], codes[c]]
                _collide(x, a, c, ga, gb, track_s)
                if track_counts:
                    counts[a] += 1
                    counts[c] += 1
            got += 1
        for j in range(n_imp):
            u, w = _impurity(seed, s, j, n_imp)
            if u < p_hit:
                a = n + j
                b = _lemire(w, n)
                _collide(x, a, b, gab[codes[a], codes[b]], gba[codes[a], codes[b]], track_s)
                if track_counts:
                    counts[a] += 1

    @numba.njit
    def _step_indices(seed, s, n, k):
        x = np.zeros((n, 1))
        taken = np.zeros((n + 63) // 64, np.uint64)
        out = np.empty(2 * k, np.int64)
        gab = np.zeros((3, 3))
        _step(x, np.zeros(1, np.int32), taken, seed, s, n, k, 0, 0.0, 0, np.zeros(n, np.int8),
              gab, gab, False, False, np.empty(LOOKAHEAD, np.int64), out)
        return out

    @numba.njit(nogil=True, cache=True)
    def _advance(e0, e1, x, counts, log_v0, s_exp, block, within, n_steps, seeds, target, big,
                 n, k, n_imp, kind, codes, gab, gba, mass, track_s, track_counts):
        p_hit = 2.0 * k / n
        for e in range(e0, e1):
            ring = np.empty(LOOKAHEAD, np.int64)
            taken = np.zeros((n + 63) // 64, np.uint64)
            out = np.empty(0, np.int64)
            xe = x[e]
            ce = counts[e]
            blk = np.int64(block[e])
            wit = np.int64(within[e])
            s = np.int64(n_steps[e])
            while blk * big + wit < target:
                stop = min(big, target - blk * big)
                for _ in range(wit, stop):
                    _step(xe, ce, taken, seeds[e], s, n, k, n_imp, p_hit, kind, codes[e],
                          gab[e], gba[e], track_s, track_counts, ring, out)
                    s += 1
                wit = stop
                dl, ks = _renormalise(xe, n, 1 if kind == 1 else 0, codes[e], mass[e], track_s)
                log_v0[e] += dl
                s_exp[e] += ks
                if wit >= big:
                    blk += 1
                    wit = 0
            block[e] = blk
            within[e] = wit
            n_steps[e] = s


def step_indices(seed: int, s: int, n: int, k: int) -> np.ndarray:
    """The ``2K`` distinct particle indices of step ``s`` of ``seed``'s stream
    (pairs ``(idx[q], idx[K + q])``), int64 (2K,)."""
    numba_exact.need_numba()
    return _step_indices(np.uint64(seed), np.int64(s), np.int64(n), np.int64(k))


def impurity_draws(seed: int, s: int, n: int, k: int, n_imp: int):
    """``(hit, partner)`` of step ``s``'s impurity draws, in plain Python (the
    specification the compiled loop is tested against)."""
    mix = numba_exact._mix_py
    mask = (1 << 64) - 1
    hit, partner = [], []
    for j in range(n_imp):
        h = mix(((seed ^ _IMPS) + (s * n_imp + j + 1) * _PHI) & mask)
        hit.append((h >> 11) * 2.0**-53 < 2.0 * k / n)
        partner.append(numba_exact._lemire_py(mix(h), n))
    return np.array(hit), np.array(partner, np.int64)


def advance_host(states, seeds, tables, target: int, cfg):
    """Advance host batch states (NumPy, batched over members, in place) to
    step ``target`` (steps since t = 0), renormalising at every block boundary
    and at the stop, like :func:`superstat.collisions.driver.advance`.

    ``states``: a :class:`~superstat.collisions.batch.BatchState` of writable
    NumPy arrays (``x`` C-contiguous); ``seeds`` from
    :func:`superstat.collisions.numba_exact.member_seeds`; ``tables`` from
    :func:`superstat.collisions.numba_exact.coefficient_tables`.
    """
    counts, codes, kind, coeffs = numba_exact.host_arguments(states, tables, cfg)
    numba_exact.run_members(
        _advance, states.x.shape[0], states.x, counts, states.log_v0, states.S_exp, states.block,
        states.within, states.n_steps, seeds,
        np.int64(target), np.int64(cfg.units_per_block), np.int64(cfg.n_particles),
        np.int64(cfg.n_pairs), np.int64(cfg.n_impurities), kind, codes, *coeffs,
        cfg.track_S, cfg.track_counts,
    )
    return states
