"""What a setting costs: wall time of the collision Monte Carlo, measured here.

The throughput of :func:`superstat.collisions.simulate` depends on the
machine, the scheme, ``N`` and ``f`` (per-step overhead matters at small
``f N``), so it is measured, not assumed: :func:`measure_throughput` times a
short run after compilation and returns seconds per pair collision; a run of
``E`` ensembles of ``N`` particles to time ``t`` costs about
``E N t / 2`` pair collisions plus one compilation.
"""

from __future__ import annotations

import functools
import time
from typing import NamedTuple

import jax
import numpy as np

from superstat._validation import check_choice, check_int, check_positive

__all__ = ["Throughput", "measure_throughput", "predicted_seconds"]


class Throughput(NamedTuple):
    """Measured cost of one setting.

    seconds_per_collision: wall seconds per pair collision, after compilation.
    compile_seconds: time of the first (compiling) call minus a run's time.
    """

    seconds_per_collision: float
    compile_seconds: float


@functools.lru_cache(maxsize=128)
def _measure(r, n_particles, method, fraction, dtype, t_probe):
    from superstat.collisions import simulate
    from superstat.scenes import PureGas

    scene = PureGas(r=r)
    kw = dict(n_particles=n_particles, times=[t_probe], method=method, dtype=dtype, observe=("velocities",))
    if method == "batch":
        kw["fraction"] = fraction
    key = jax.random.key(0)
    t0 = time.perf_counter()
    simulate(key, scene, **kw)
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    simulate(jax.random.key(1), scene, **kw)
    run = time.perf_counter() - t0
    collisions = n_particles * t_probe / 2.0
    return Throughput(run / collisions, max(first - run, 0.0))


def measure_throughput(r, *, n_particles, method="batch", fraction=0.02, dtype="float64", t_probe=None):
    """Seconds per pair collision of a pure-gas run with these settings, measured now.

    ``t_probe`` (time of the probe run, collisions per particle) defaults to a
    value giving about 2e6 collisions. Results are cached per setting.
    """
    check_int("n_particles", n_particles, 2)
    check_choice("method", method, ("batch", "exact"))
    if t_probe is None:
        t_probe = float(np.clip(4e6 / n_particles, 2.0, 200.0))
    check_positive("t_probe", t_probe)
    return _measure(float(r), int(n_particles), method, float(fraction), str(dtype), float(t_probe))


def predicted_seconds(throughput: Throughput, *, n_particles, n_ensembles, t) -> float:
    """Expected wall time of a run: ``E N t / 2`` collisions at the measured rate, plus compilation."""
    return throughput.seconds_per_collision * n_ensembles * n_particles * t / 2.0 + throughput.compile_seconds
