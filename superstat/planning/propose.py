r"""Cheapest settings that meet an accuracy target, and the proof that they do.

Given a pure-gas scene and a target --- the median-scaled cf distance from
Eq. (2) (:mod:`superstat.planning.measures`) and/or the bias of the tail
exponent sigma --- :func:`propose_settings` searches a grid of schemes
(batch at several ``f``, exact), particle numbers ``N``, ensembles ``E`` and
final times ``t``, keeps the settings whose *expected* accuracy
(:func:`superstat.planning.predict.expected_accuracy`: the exact mean-field
bias at that time and step, plus twice the standard error of ``N E``
particles) meets the target, and returns the one with the smallest *measured*
cost (:mod:`superstat.planning.cost`).

Accuracy model, stated: ``max_k (|bias_k| + z se_k) <= target`` with
``z = 3`` by default (so each measured ``|d_k|`` exceeds the target with
probability below 0.14%, and the maximum over the three k below 0.4%),
where bias is the N = infinity law at time t and se the sampling error; the
O(1/N) finite-N bias is not in the model (it is measured in the tests to be
below the noise for N >= 2^10).
"""

from __future__ import annotations

import itertools
from typing import NamedTuple

import numpy as np

from superstat._validation import check_choice, check_finite, check_int, check_positive, check_range
from superstat.collisions.schemes import is_discrete
from superstat.planning.cost import measure_throughput, predicted_seconds
from superstat.planning.predict import ExpectedAccuracy, expected_accuracy

__all__ = ["Settings", "Proposal", "propose_settings", "DEFAULT_GRID"]


class Settings(NamedTuple):
    """Settings of a pure-gas run (pass to :func:`superstat.collisions.simulate`)."""

    method: str
    fraction: float
    n_particles: int
    n_ensembles: int
    t: float
    backend: str = "jax"

    def simulate_kwargs(self) -> dict:
        """The arguments of ``simulate``, the backend the setting was costed at included."""
        kw = dict(method=self.method, n_particles=self.n_particles, n_ensembles=self.n_ensembles,
                  times=[self.t], backend=self.backend)
        if is_discrete(self.method):
            kw["fraction"] = self.fraction
        return kw


class Proposal(NamedTuple):
    """A proposed setting, its expected accuracy and expected wall time (seconds, after
    compilation)."""

    settings: Settings
    expected: ExpectedAccuracy
    seconds: float


DEFAULT_GRID = dict(
    schemes=(("batch", 0.5), ("batch", 0.2), ("batch", 0.1), ("batch", 0.05), ("batch", 0.02),
             ("exact", 0.0)),
    n_particles=(2**10, 2**12, 2**14, 2**16),
    n_ensembles=(1, 2, 4, 8, 16, 32),
    t=(10.0, 20.0, 40.0, 80.0, 160.0),
)


def _check_grid(grid):
    """The grid, merged with :data:`DEFAULT_GRID`; every entry one that ``simulate`` accepts."""
    if grid is not None and not isinstance(grid, dict):
        raise ValueError(f"grid must be a dict with keys {sorted(DEFAULT_GRID)}, got {grid!r}")
    unknown = sorted(set(grid or {}) - set(DEFAULT_GRID))
    if unknown:
        raise ValueError(
            f"grid has unknown keys {unknown}; allowed keys are {sorted(DEFAULT_GRID)}"
        )
    g = dict(DEFAULT_GRID, **(grid or {}))
    for key in DEFAULT_GRID:
        try:
            n_vals = len(g[key])
        except TypeError:
            raise ValueError(
                f"grid[{key!r}] must be a non-empty sequence, got {g[key]!r}"
            ) from None
        if n_vals == 0:
            raise ValueError(f"grid[{key!r}] must be a non-empty sequence, got {g[key]!r}")
    for n in g["n_particles"]:
        check_int("grid['n_particles'] entry", n, 2, 2**30)
    for e in g["n_ensembles"]:
        check_int("grid['n_ensembles'] entry", e, 1, 2**31 - 1)
    for t in g["t"]:
        check_range("grid['t'] entry", t, 0.0, None, lo_open=True)
    for scheme in g["schemes"]:
        if not (isinstance(scheme, (tuple, list)) and len(scheme) == 2):
            raise ValueError(
                f"grid['schemes'] entries must be (method, fraction) pairs, got {scheme!r}"
            )
        method, f = scheme
        check_choice("grid['schemes'] method", method, ("batch", "exact"))
        if is_discrete(method):
            check_range("grid['schemes'] fraction", f, 0.0, 1.0, lo_open=True)
            for n in g["n_particles"]:
                if int(f * n / 2) < 1:
                    raise ValueError(
                        f"grid['schemes'] fraction {f:g} with n_particles={n} "
                        "pairs nobody per step: "
                        f"need fraction >= {2 / n:g}"
                    )
        else:
            check_finite("grid['schemes'] fraction", f)
    return g


def propose_settings(
    r,
    *,
    cf_target=None,
    sigma_bias_target=None,
    grid=None,
    dtype="float64",
    z=3.0,
    throughput=None,
    backend="jax",
) -> Proposal:
    """The cheapest grid setting whose expected accuracy meets the target(s).

    Args:
      r: restitution of the pure gas, ``0 <= r < 1``.
      cf_target: bound on the median-scaled cf distance from Eq. (2).
      sigma_bias_target: bound on ``|sigma_scheme - 2|``, the scheme's tail bias.
      grid: dict with keys ``schemes`` ((method, fraction) pairs), ``n_particles``,
        ``n_ensembles``, ``t``; default :data:`DEFAULT_GRID`.
      z: the number of standard errors of margin (see the module docstring), finite and > 0.
      throughput: optional callable ``(method, fraction, n_particles, n_ensembles) -> Throughput``
        (default: :func:`superstat.planning.cost.measure_throughput`, which runs
        short probes on this machine).
      backend: the exact scheme's backend (as in :func:`superstat.collisions.simulate`);
        its measured throughput is what the exact settings are costed at, and
        the proposal's ``simulate_kwargs()`` carries it.

    Raises ``ValueError`` if no setting on the grid meets the targets, and,
    before any work, for a bad ``r``, target, ``z`` or grid entry (sizes must be
    ones :func:`superstat.collisions.simulate` accepts: ``2 <= N <= 2**30``,
    ``E >= 1``, ``t > 0``, ``fraction`` in (0, 1] pairing someone).

    Example::

        >>> p = propose_settings(0.5, cf_target=5e-3)       # doctest: +SKIP
        >>> run = simulate(key, PureGas(0.5), **p.settings.simulate_kwargs())  # doctest: +SKIP
    """
    r = check_range("r", r, 0.0, 1.0, hi_open=True)
    if cf_target is None and sigma_bias_target is None:
        raise ValueError("give cf_target and/or sigma_bias_target")
    if cf_target is not None:
        check_positive("cf_target", cf_target)
    if sigma_bias_target is not None:
        check_positive("sigma_bias_target", sigma_bias_target)
    z = check_positive("z", z)
    g = _check_grid(grid)
    if throughput is None:

        def throughput(method, fraction, n, e):
            return measure_throughput(r, n_particles=n, n_ensembles=e, method=method,
                                      fraction=fraction, dtype=dtype,
                                      backend="jax" if is_discrete(method) else backend)

    feasible = []
    for (method, f), t in itertools.product(g["schemes"], g["t"]):
        # the bias does not depend on N, E: screen the scheme and time first
        acc_inf = expected_accuracy(r, n_particles=2**62, n_ensembles=1, t=t, method=method,
                                    fraction=f, z=z)
        if sigma_bias_target is not None and abs(acc_inf.sigma_bias) > sigma_bias_target:
            continue
        if cf_target is not None and np.max(np.abs(acc_inf.bias)) > cf_target:
            continue
        for n, e in itertools.product(g["n_particles"], g["n_ensembles"]):
            acc = expected_accuracy(r, n_particles=n, n_ensembles=e, t=t, method=method,
                                    fraction=f, z=z)
            if cf_target is not None and acc.cf_distance > cf_target:
                continue
            be = "jax" if is_discrete(method) else backend
            feasible.append((Settings(method, float(f), int(n), int(e), float(t), be), acc))
    if not feasible:
        raise ValueError("no setting on the grid meets the target; relax it or widen the grid")
    # rank by a collision count first, then measure the few cheapest candidates
    feasible.sort(key=lambda sa: sa[0].n_particles * sa[0].n_ensembles * sa[0].t)
    best = None
    seen = set()
    for s, acc in feasible:
        sig = (s.method, s.fraction, s.n_particles, s.n_ensembles)
        if len(seen) >= 8 and sig not in seen:
            continue
        seen.add(sig)
        thr = throughput(s.method, s.fraction, s.n_particles, s.n_ensembles)
        sec = predicted_seconds(thr, n_particles=s.n_particles, n_ensembles=s.n_ensembles, t=s.t)
        if best is None or sec < best.seconds:
            best = Proposal(s, acc, sec)
    return best
