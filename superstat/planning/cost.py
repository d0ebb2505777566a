"""What a setting costs: wall time of the collision Monte Carlo, measured here.

The throughput of :func:`superstat.collisions.simulate` depends on the
machine, the scheme, ``N``, ``E`` and ``f`` (per-step overhead matters at
small ``f N``), so it is measured, not assumed: :func:`measure_throughput`
compiles the setting once, then times two runs of different length and fits
``wall = fixed + per_collision * collisions``; a run of ``E`` ensembles of
``N`` particles to time ``t`` has ``E N t / 2`` pair collisions. Where the
two timings do not resolve the slope (another job on the cores made the short
run the slower), the long run's wall time over its collisions is taken, an
upper bound on the marginal cost.

The backend is part of the setting: ``backend="numba"`` (or ``"auto"`` on a
CPU with numba, for either scheme) measures the compiled loops of
:mod:`superstat.collisions.numba_exact` and
:mod:`superstat.collisions.numba_batch`, several times faster per collision
than the JAX schemes on a CPU (benchmarks/collisions.md), so a planner given
that backend sees its throughput, not the JAX one.
"""

from __future__ import annotations

import functools
import time
from typing import NamedTuple

import jax

from superstat._validation import check_choice, check_int, check_positive
from superstat.collisions.schemes import is_discrete

__all__ = ["Throughput", "measure_throughput", "predicted_seconds"]


class Throughput(NamedTuple):
    """Measured cost of one setting (wall seconds).

    seconds_per_collision: marginal cost of one pair collision.
    fixed_seconds: cost of a run that does no collisions (initial draw,
        observation, transfer), after compilation.
    compile_seconds: the first call's extra time.
    """

    seconds_per_collision: float
    fixed_seconds: float = 0.0
    compile_seconds: float = 0.0


@functools.lru_cache(maxsize=128)
def _measure(r, n_particles, n_ensembles, method, fraction, dtype, t_probe, backend="jax"):
    from superstat.collisions import simulate
    from superstat.scenes import PureGas

    scene = PureGas(r=r)
    kw = dict(n_particles=n_particles, n_ensembles=n_ensembles, method=method, dtype=dtype,
              observe=("velocities",))
    if is_discrete(method):
        kw["fraction"] = fraction
    if backend != "jax":
        kw["backend"] = backend

    def wall(t, seed):
        t0 = time.perf_counter()
        simulate(jax.random.key(seed), scene, times=[t], **kw)
        return time.perf_counter() - t0

    first = wall(t_probe, 0)
    short, long_ = t_probe / 4.0, t_probe
    w_short = min(wall(short, 1), wall(short, 2))
    w_long = min(wall(long_, 3), wall(long_, 4))
    coll = lambda t: n_ensembles * n_particles * t / 2.0  # noqa: E731
    per = (w_long - w_short) / (coll(long_) - coll(short))
    if per > 0.0:
        fixed = max(w_short - per * coll(short), 0.0)
    else:
        # timing noise (another job on the cores) hid the slope: charge the whole long probe
        # to its collisions, an upper bound on the marginal cost, and none to a fixed cost
        per, fixed = w_long / coll(long_), 0.0
    return Throughput(per, fixed, max(first - w_long, 0.0))


def measure_throughput(r, *, n_particles, n_ensembles=1, method="batch", fraction=0.02,
                       dtype="float64", t_probe=None, backend="jax") -> Throughput:
    """Cost of a pure-gas run with these settings, measured now (cached per setting).

    ``t_probe`` (the longer probe's time, collisions per particle) defaults
    to a value giving about 4e6 collisions (between t = 2 and t = 200).
    ``backend``: as in :func:`superstat.collisions.simulate`; ``"auto"`` is
    resolved here, so the cache holds the backend that ran.
    """
    check_int("n_particles", n_particles, 2)
    check_int("n_ensembles", n_ensembles, 1)
    check_choice("method", method, ("batch", "exact"))
    if t_probe is None:
        t_probe = min(200.0, max(2.0, 8e6 / (n_particles * n_ensembles)))
    check_positive("t_probe", t_probe)
    check_choice("backend", backend, ("jax", "numba", "auto"))
    from superstat.collisions.schemes import choose_backend

    backend = choose_backend(backend, method)
    return _measure(float(r), int(n_particles), int(n_ensembles), method, float(fraction),
                    str(dtype), float(t_probe), backend)


def predicted_seconds(
    throughput: Throughput, *, n_particles, n_ensembles, t, include_compile=False
) -> float:
    """Expected wall time of a run: fixed cost plus ``E N t / 2`` collisions at the measured rate.

    Compilation (once per setting and process) is added only if ``include_compile``.
    """
    sec = (throughput.fixed_seconds
           + throughput.seconds_per_collision * n_ensembles * n_particles * t / 2.0)
    return sec + (throughput.compile_seconds if include_compile else 0.0)
