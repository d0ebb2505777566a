"""The stop schedule of a run: where it observes, where it checkpoints.

A run counts in units of its scheme (batch steps or exact events;
``cfg.units_per_t`` per unit of t). It stops at every observation time and, when
checkpointing, every ``checkpoint_every`` units of t (rounded to a whole number
of blocks, at least one), so the stops, and hence the renormalisation points,
do not depend on where a run was interrupted.
"""

from __future__ import annotations

from typing import NamedTuple

__all__ = ["Schedule", "stop_schedule"]


class Schedule(NamedTuple):
    """``units``: the observation times in units (one per requested time, repeats kept);
    ``stops``: sorted distinct units at which the run stops; ``chunk``: units between
    checkpoints (None without a checkpoint); ``big``: units per block; ``per_t``:
    units per unit of t.
    """

    units: list
    stops: list
    chunk: int | None
    big: int
    per_t: float
    observed_units: frozenset

    def observed(self, u) -> bool:
        """True when stop ``u`` is an observation time."""
        return u in self.observed_units

    def checkpoints_at(self, u) -> bool:
        """True when a checkpoint is written at stop ``u`` (every chunk, and the end)."""
        return self.chunk is not None and (u % self.chunk == 0 or u == self.stops[-1])


def stop_schedule(cfg, times, *, checkpoint_every=None) -> Schedule:
    """The :class:`Schedule` of ``times`` (sorted, non-negative t) under ``cfg``.

    ``checkpoint_every=None``: no checkpoint stops. Raises ``ValueError`` when a
    time is beyond the int32 block counter.
    """
    per_t = cfg.units_per_t
    big = cfg.units_per_block
    units = [int(round(float(t) * per_t)) for t in times]
    if units[-1] >= big * (2**31 - 1):
        raise ValueError(
            f"times must be below {big * (2**31 - 1) / per_t:g} (the int32 block counter), "
            f"got {float(times[-1]):g}"
        )
    chunk = None if checkpoint_every is None else max(1, int(round(checkpoint_every))) * big
    stops = set(units)
    if chunk:
        stops |= set(range(chunk, units[-1], chunk))
    return Schedule(units=units, stops=sorted(stops), chunk=chunk, big=big, per_t=per_t,
                    observed_units=frozenset(units))
