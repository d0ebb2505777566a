"""Posterior summaries and convergence checks (r_hat, ESS, HDI).

A headline parameter fails if ``r_hat > 1.01`` or its bulk ESS < 400 (the
thresholds of Vehtari et al., Bayesian Analysis 16, 667 (2021)), or if NUTS
reported divergent transitions. A failing run says so loudly: a
:class:`DiagnosticsWarning` (or an error with ``on_fail="raise"``), and
``Fit.ok`` is False.

r_hat is the rank-normalised split-R-hat and ESS the bulk effective sample
size of that paper, computed in NumPy (:mod:`superstat.inference._arviz`,
equal to arviz's ``az.rhat`` / ``az.ess`` defaults to rounding), so a summary
imports neither arviz nor numba.
"""

from __future__ import annotations

import warnings
from typing import NamedTuple

import numpy as np

from superstat.inference._arviz import ess, hdi, rhat

__all__ = [
    "ParamSummary",
    "DiagnosticsWarning",
    "DiagnosticsError",
    "summarize",
    "check_diagnostics",
    "RHAT_MAX",
    "ESS_MIN",
]

RHAT_MAX = 1.01
ESS_MIN = 400


class DiagnosticsWarning(UserWarning):
    """A posterior whose convergence diagnostics failed."""


class DiagnosticsError(RuntimeError):
    """Raised instead of the warning when ``on_fail="raise"``."""


class ParamSummary(NamedTuple):
    mean: float
    sd: float
    hdi95: tuple[float, float]
    r_hat: float
    ess: float

    def as_dict(self) -> dict:
        return {
            "mean": self.mean,
            "sd": self.sd,
            "hdi95": [self.hdi95[0], self.hdi95[1]],
            "r_hat": self.r_hat,
            "ess": self.ess,
        }


def summarize(samples: dict) -> dict:
    """ParamSummary for every scalar site of ``samples`` (arrays (chain, draw))."""
    out = {}
    for name, d in samples.items():
        d = np.asarray(d)
        if d.ndim != 2:
            continue
        out[name] = ParamSummary(
            mean=float(np.mean(d)),
            sd=float(np.std(d)),
            hdi95=hdi(d, 0.95),
            r_hat=rhat(d) if d.shape[0] >= 2 else float("nan"),
            ess=ess(d),
        )
    return out


def check_diagnostics(
    summary: dict, headline, *, n_divergent: int = 0, mcmc: bool = True, on_fail: str = "warn",
    extra=(),
) -> list[str]:
    """List the failed checks for the headline parameters; warn or raise if any.

    ``extra``: problems a method found itself (e.g. an SVI loss without a plateau),
    listed first and treated like the others.
    """
    problems = list(extra)
    for name in headline:
        if name not in summary:
            continue
        s = summary[name]
        if mcmc and not (s.r_hat <= RHAT_MAX):
            problems.append(f"r_hat({name}) = {s.r_hat:.3f} > {RHAT_MAX}")
        if not (s.ess >= ESS_MIN):
            problems.append(f"ESS({name}) = {s.ess:.0f} < {ESS_MIN}")
    if n_divergent:
        problems.append(f"{n_divergent} divergent transition(s)")
    if problems and on_fail != "ignore":
        msg = "POSTERIOR DIAGNOSTICS FAILED: " + "; ".join(problems)
        if on_fail == "raise":
            raise DiagnosticsError(msg)
        warnings.warn(msg, DiagnosticsWarning, stacklevel=3)
    return problems
