"""Small helpers that turn posterior summaries into the numbers a report prints.

Used by the examples and the calibration scripts, so that every script writes
the same JSON entries: ``{"mean", "hdi95", "r_hat", "ess"}`` per quantity.
"""

from __future__ import annotations

__all__ = ["entry", "covers"]


def entry(summary) -> dict:
    """``{"mean", "hdi95", "r_hat", "ess"}`` of a :class:`~superstat.inference.ParamSummary`."""
    return {
        "mean": float(summary.mean),
        "hdi95": [float(summary.hdi95[0]), float(summary.hdi95[1])],
        "r_hat": float(summary.r_hat),
        "ess": float(summary.ess),
    }


def covers(interval, value) -> bool:
    """Whether ``interval = (lo, hi)`` contains ``value``."""
    return bool(float(interval[0]) <= float(value) <= float(interval[1]))
