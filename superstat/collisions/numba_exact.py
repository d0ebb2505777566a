"""The exact scheme as a compiled sequential loop on the CPU (optional numba).

``simulate(..., method="exact", backend="numba")`` runs this module instead of
the vectorised JAX step of :mod:`superstat.collisions.exact`. It applies the
same process, the i.i.d. event stream of that module one event at a time (so
it is exact by construction), but draws the stream from its own counter-based
generator, so its seeded results differ from the JAX backend's (equal in law,
not member by member). Members run in parallel over the CPU cores (threads,
each a contiguous share of the members; the loop releases the GIL); each
member is sequential.

The stream. Event ``u`` (``u = 0, 1, ...`` counts the member's events since
``t = 0``) uses the 64-bit word ``h_u = mix(seed + (u + 1) * phi)``, the
``u``-th output of SplitMix64 (Steele, Lea & Flood 2014) started at the
member's seed (its two JAX key words). The fluid pair is
``i = lemire(lo32(h_u), N)``, ``j = (i + 1 + lemire(hi32(h_u), N - 1)) mod N``,
with Lemire's (2019) multiply-and-reject map to ``[0, n)``, exactly uniform; a
rejected half (probability ``< n / 2^32``) is redrawn from
``w <- mix(w + phi)``, a bijection without the fixed point that ``mix``
alone has at ``w = 0`` (a zero half, probability ``2^-32`` per event, would
otherwise be redrawn forever). Impurity scene: a second word ``mix(h_u ^ c)``
chooses an impurity event with probability ``n_imp / (N/2 + n_imp)`` (53-bit
uniform) and its impurity ``k`` and fluid partner ``w`` (the impurities, or
the passive species of a scene of one's own: the gains of both are read from
the tables by the rows' codes). Because event ``u`` is a function of
``(seed, u)`` alone, a run stopped and resumed (checkpoints) gives
bit-identical results, and :func:`events` reproduces the stream for tests.

Speed: rows ``[c, S]`` are packed (one cache line per particle), the indices
of the next ``LOOKAHEAD`` events are drawn ahead and their rows prefetched
(``llvm.prefetch``), so at large N the loop waits on several cache misses at
once instead of one. Renormalisation (as
:func:`superstat.collisions.state.renormalise`) at every block boundary.

Example::

    >>> from superstat.collisions.numba_exact import available
    >>> isinstance(available(), bool)
    True
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from superstat.collisions.state import S_SPAN

__all__ = [
    "available", "need_numba", "host_arguments", "advance_host", "events",
    "member_seeds", "coefficient_tables", "Tables", "run_members",
]

try:  # optional: the package installs and runs without numba
    import numba
    from llvmlite import ir
    from numba import types
    from numba.core import cgutils
    from numba.extending import intrinsic
except ImportError:  # pragma: no cover - depends on the environment
    numba = None

LOOKAHEAD = 16  # events drawn (and rows prefetched) ahead of the one applied
_PHI = 0x9E3779B97F4A7C15
_M1 = 0xBF58476D1CE4E5B9
_M2 = 0x94D049BB133111EB
_IMP = 0xD1B54A32D192ED03  # decorrelates the impurity word from the pair word


def available() -> bool:
    """True when numba is importable (``pip install numba``)."""
    return numba is not None


# --- the stream in plain Python (tests, and the specification) --------------

_MASK = (1 << 64) - 1


def _mix_py(z):
    z = (z ^ (z >> 30)) * _M1 & _MASK
    z = (z ^ (z >> 27)) * _M2 & _MASK
    return z ^ (z >> 31)


def _lemire_py(w, n):
    """``(value, word)``: ``w``'s 32-bit halves mapped to [0, n), redrawing on reject."""
    thresh = ((1 << 32) - n) % n
    m = (w & 0xFFFFFFFF) * n
    while (m & 0xFFFFFFFF) < thresh:
        w = _mix_py((w + _PHI) & _MASK)
        m = (w & 0xFFFFFFFF) * n
    return m >> 32


def _event_py(seed, u, n, n_imp, p_imp):
    h = _mix_py((seed + (u + 1) * _PHI) & _MASK)
    if n_imp:
        g = _mix_py(h ^ _IMP)
        if (g >> 11) * 2.0**-53 < p_imp:
            g2 = _mix_py(g)
            k = _lemire_py(g2, n_imp)
            w = _lemire_py(g2 >> 32, n)
            return n + k, w
    i = _lemire_py(h, n)
    j = (i + 1 + _lemire_py(h >> 32, n - 1)) % n
    return i, j


def events(seed: int, start: int, count: int, n_particles: int, n_impurities: int = 0):
    """Events ``start .. start + count - 1`` of the stream of ``seed``, int64 (count, 2).

    Pure Python (slow): the reference the compiled loop is tested against.
    """
    p_imp = n_impurities / (n_particles / 2.0 + n_impurities)
    return np.array(
        [_event_py(int(seed), u, n_particles, n_impurities, p_imp)
         for u in range(start, start + count)],
        dtype=np.int64,
    ).reshape(count, 2)


def member_seeds(key_data) -> np.ndarray:
    """uint64 seeds from JAX key data (members, 2) uint32: ``k0 * 2^32 + k1``."""
    kd = np.asarray(key_data, dtype=np.uint64).reshape(-1, 2)
    return (kd[:, 0] << np.uint64(32)) | kd[:, 1]


class Tables(NamedTuple):
    """The compiled loop's per-member coefficient tables and the scene's loop code ``kind``."""

    codes: np.ndarray
    gab: np.ndarray
    gba: np.ndarray
    mass: np.ndarray
    kind: int


def coefficient_tables(scene, cfg, n_members):
    """Per member: species code of each row and ``g_ab``, ``g_ba`` by code pair.

    Codes: 0 species 1 (or the pure gas), 1 species 2, 2 impurity; for a scene
    of one's own, the species' index (a passive species' rows included, with
    ``g_ba = 0``). Returns
    :class:`Tables` ``(codes (members, rows) int8, gab (members, 3, 3), gba
    (members, 3, 3), mass (members, 3), kind)`` in float64, from seed Eq. (1) as in
    :func:`superstat.collisions.kernels.pair_coefficients`; each scene's rules
    module builds its own (``compiled_tables``).
    """
    from superstat.collisions.rules import rules_for

    rules = rules_for(scene)
    return Tables(*rules.compiled_tables(scene, cfg, n_members), kind=rules.compiled_kind)


# --- the compiled loop -------------------------------------------------------

if numba is not None:

    @intrinsic
    def _prefetch(typingctx, arr, idx):
        """``llvm.prefetch`` (read, high locality) of ``arr[idx, 0]``."""
        sig = types.void(arr, idx)

        def codegen(context, builder, signature, args):
            aryty = signature.args[0]
            ary = context.make_array(aryty)(context, builder, args[0])
            zero = context.get_constant(types.intp, 0)
            ptr = cgutils.get_item_pointer(context, builder, aryty, ary, [args[1], zero])
            i8p = ir.IntType(8).as_pointer()
            i32 = ir.IntType(32)
            fnty = ir.FunctionType(ir.VoidType(), [i8p, i32, i32, i32])
            fn = cgutils.get_or_insert_function(builder.module, fnty, "llvm.prefetch.p0")
            builder.call(fn, [builder.bitcast(ptr, i8p), i32(0), i32(3), i32(1)])
            return context.get_dummy_value()

        return sig, codegen

    _U64 = numba.uint64

    @numba.njit(inline="always")
    def _mix(z):
        z = (z ^ (z >> _U64(30))) * _U64(_M1)
        z = (z ^ (z >> _U64(27))) * _U64(_M2)
        return z ^ (z >> _U64(31))

    # Not inlined at numba's level (LLVM still decides): inlining its rejection loop
    # into every copy of `_event` doubled the loop's one-time compilation (4.4 s
    # against 2.0 s on a 2-core x86 machine) and gained no speed (interleaved A/B
    # of both loops, 2e7 collisions at N = 2^16 and 2^20: equal within the noise).
    @numba.njit
    def _lemire(w, n):
        nn = _U64(n)
        m = (w & _U64(0xFFFFFFFF)) * nn
        if (m & _U64(0xFFFFFFFF)) < nn:  # rare: only then can the draw be rejected
            thresh = (_U64(4294967296) - nn) % nn
            while (m & _U64(0xFFFFFFFF)) < thresh:
                w = _mix(w + _U64(_PHI))
                m = (w & _U64(0xFFFFFFFF)) * nn
        return np.int64(m >> _U64(32))

    @numba.njit(inline="always")
    def _event(seed, u, n, n_imp, p_imp):
        h = _mix(seed + _U64(u + 1) * _U64(_PHI))
        if n_imp > 0:
            g = _mix(h ^ _U64(_IMP))
            if np.float64(g >> _U64(11)) * 1.1102230246251565e-16 < p_imp:
                g2 = _mix(g)
                k = _lemire(g2, n_imp)
                w = _lemire(g2 >> _U64(32), n)
                return n + k, w
        i = _lemire(h, n)
        j = i + 1 + _lemire(h >> _U64(32), n - 1)
        if j >= n:
            j -= n
        return i, j

    @numba.njit(inline="always")
    def _collide(x, a, b, ga, gb, track_s):
        """Seed Eq. (1) on rows ``a``, ``b`` in place: ``c_a -= g_ab d``,
        ``c_b += g_ba d`` (``d = c_a - c_b``), and S alike with squared gains."""
        xa = x[a, 0]
        xb = x[b, 0]
        d = xa - xb
        x[a, 0] = xa - ga * d
        x[b, 0] = xb + gb * d
        if track_s:
            sa = x[a, 1]
            sb = x[b, 1]
            ha = 1.0 - ga
            hb = 1.0 - gb
            x[a, 1] = ha * ha * sa + ga * ga * sb
            x[b, 1] = hb * hb * sb + gb * gb * sa

    @numba.njit(inline="always")
    def _renormalise(x, n, kind, codes, mass, track_s):
        """As :func:`superstat.collisions.state.renormalise`; returns ``(log(T)/2, k)``,
        ``k`` the power of two taken out of S (0 unless S left ``2^+-S_SPAN``)."""
        sm = 0.0
        s1 = 0.0
        s2 = 0.0
        ms = 0.0
        for p in range(n):
            m = mass[codes[p]] if kind == 1 else 1.0
            c = x[p, 0]
            sm += m
            s1 += m * c
            s2 += m * c * c
            if track_s:
                ms += m * x[p, 1]
        u = s1 / sm
        t = (s2 - u * s1) / n
        s = 1.0 / np.sqrt(t)
        us = u * s
        k = 0
        if track_s:
            level = np.log2(ms / n) - np.log2(t)
            if abs(level) > S_SPAN and np.isfinite(level):
                k = int(np.round(level))
            s_sq = math.ldexp(s * s, -k)
            for p in range(x.shape[0]):
                x[p, 0] = x[p, 0] * s - us
                x[p, 1] = x[p, 1] * s_sq
        else:
            for p in range(x.shape[0]):
                x[p, 0] = x[p, 0] * s - us
        return 0.5 * np.log(t), k

    @numba.njit(inline="always")
    def _run(x, counts, seed, u0, u1, n, n_imp, p_imp, kind, codes, gab, gba, track_s,
             track_counts, ring):
        """Apply events ``u0 .. u1 - 1`` of the member's stream to ``x`` in place."""
        mask = LOOKAHEAD - 1
        for v in range(u0, min(u0 + LOOKAHEAD, u1)):
            a, b = _event(seed, v, n, n_imp, p_imp)
            ring[v & mask, 0] = a
            ring[v & mask, 1] = b
            _prefetch(x, a)
            _prefetch(x, b)
        e00 = gab[0, 0]
        for u in range(u0, u1):
            a = ring[u & mask, 0]
            b = ring[u & mask, 1]
            v = u + LOOKAHEAD
            if v < u1:
                na, nb = _event(seed, v, n, n_imp, p_imp)
                ring[v & mask, 0] = na
                ring[v & mask, 1] = nb
                _prefetch(x, na)
                _prefetch(x, nb)
            if kind == 0:
                ga = e00
                gb = e00
            else:
                ca_ = codes[a]
                cb_ = codes[b]
                ga = gab[ca_, cb_]
                gb = gba[ca_, cb_]
            _collide(x, a, b, ga, gb, track_s)
            if track_counts:
                counts[a] += 1
                counts[b] += 1

    @numba.njit(nogil=True, cache=True)
    def _advance(e0, e1, x, counts, log_v0, s_exp, block, within, seeds, target, big, n, n_imp,
                 kind, codes, gab, gba, mass, track_s, track_counts):
        p_imp = n_imp / (n / 2.0 + n_imp)
        for e in range(e0, e1):
            ring = np.empty((LOOKAHEAD, 2), np.int64)
            xe = x[e]
            ce = counts[e]
            ke = kind
            blk = np.int64(block[e])
            wit = np.int64(within[e])
            while blk * big + wit < target:
                stop = min(big, target - blk * big)
                _run(xe, ce, seeds[e], blk * big + wit, blk * big + stop, n, n_imp, p_imp, ke,
                     codes[e], gab[e], gba[e], track_s, track_counts, ring)
                wit = stop
                dl, k = _renormalise(xe, n, 1 if ke == 1 else 0, codes[e], mass[e], track_s)
                log_v0[e] += dl
                s_exp[e] += k
                if wit >= big:
                    blk += 1
                    wit = 0
            block[e] = blk
            within[e] = wit


def advance_host(states, seeds, tables, target: int, cfg):
    """Advance host states (NumPy, batched over members, modified in place) to
    unit ``target`` (events since t = 0); renormalises at every block boundary
    and at the stop, like :func:`superstat.collisions.driver.advance`.

    ``states``: an :class:`~superstat.collisions.exact.ExactState` of writable NumPy
    arrays (``x`` float64 or float32, C-contiguous); ``seeds`` from
    :func:`member_seeds`; ``tables`` from :func:`coefficient_tables`.
    """
    counts, codes, kind, coeffs = host_arguments(states, tables, cfg)
    run_members(
        _advance, states.x.shape[0],
        states.x, counts, states.log_v0, states.S_exp, states.block, states.within,
        seeds, np.int64(target), np.int64(cfg.units_per_block), np.int64(cfg.n_particles),
        np.int64(cfg.n_impurities), kind, codes, *coeffs, cfg.track_S, cfg.track_counts,
    )
    return states


def run_members(kernel, n_members: int, *args) -> None:
    """``kernel(e0, e1, *args)`` over contiguous shares of the members, one share per
    thread (``min(n_members, NUMBA_NUM_THREADS)`` Python threads, the CPU count
    unless that variable is set; the kernels release the GIL, and numba's own
    thread pool is never started). Each member is sequential and touches only
    its own rows, so the result does not depend on the number of threads."""
    n_threads = max(1, min(int(n_members), int(numba.config.NUMBA_NUM_THREADS)))
    if n_threads == 1:
        kernel(np.int64(0), np.int64(n_members), *args)
        return
    from concurrent.futures import ThreadPoolExecutor

    edges = np.linspace(0, n_members, n_threads + 1).round().astype(np.int64)
    with ThreadPoolExecutor(max_workers=n_threads) as pool:
        jobs = [pool.submit(kernel, edges[i], edges[i + 1], *args) for i in range(n_threads)]
        for job in jobs:
            job.result()


def need_numba():
    """A clear error when numba is missing (before any work)."""
    if numba is None:
        raise RuntimeError("backend='numba' needs numba (pip install numba); use backend='jax'")


def host_arguments(states, tables, cfg):
    """What both compiled loops take besides the state: ``(counts, codes, kind, (gab, gba,
    mass))``, the coefficients in the state's dtype and ``counts`` a dummy (members, 1)
    array when ``cfg.track_counts`` is off. Raises when numba is missing."""
    need_numba()
    codes, gab, gba, mass, kind = tables
    dt = states.x.dtype
    counts = states.counts if cfg.track_counts else np.zeros((states.x.shape[0], 1), np.int32)
    return counts, codes, np.int64(kind), (gab.astype(dt), gba.astype(dt), mass.astype(dt))
