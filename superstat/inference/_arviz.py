"""The few arviz calls the package makes, written to work with arviz 0.23 and 1.x.

arviz 1.x moved ``from_dict`` to a single dict-of-groups argument and returns
``xarray.DataTree``; 0.23 takes one keyword per group and returns
``InferenceData``. Statistics are taken on plain numpy arrays of shape
(chain, draw), which both lines accept.
"""

from __future__ import annotations

import warnings

import numpy as np

with warnings.catch_warnings():
    # arviz 0.23 opens the first import of each day with a FutureWarning about
    # its coming 1.0 refactor (arviz/__init__.py, ``_warn_once_per_day``). It
    # is about arviz's own API, which this module already adapts to, so it is
    # silenced here, for this one message and only while arviz is imported.
    warnings.filterwarnings(
        "ignore", message=r"\s*ArviZ is undergoing a major refactor", category=FutureWarning
    )
    import arviz as az

__all__ = ["az", "to_idata", "posterior_array", "hdi", "rhat", "ess", "ARVIZ_MAJOR"]

ARVIZ_MAJOR = int(az.__version__.split(".")[0])


def to_idata(posterior: dict, *, log_likelihood: dict | None = None, attrs: dict | None = None):
    """Arrays of shape (chain, draw, ...) to arviz InferenceData / DataTree."""
    post = {k: np.asarray(v) for k, v in posterior.items()}
    groups = {"posterior": post}
    if log_likelihood:
        groups["log_likelihood"] = {k: np.asarray(v) for k, v in log_likelihood.items()}
    if ARVIZ_MAJOR >= 1:  # pragma: no cover - not installed here
        idata = az.from_dict(groups)
    else:
        idata = az.from_dict(**groups)
    if attrs:
        try:
            idata.posterior.attrs.update({k: str(v) for k, v in attrs.items()})
        except Exception:  # pragma: no cover
            pass
    return idata


def posterior_array(idata, name: str) -> np.ndarray:
    """Draws of one posterior variable as a numpy array (chain, draw, ...)."""
    return np.asarray(idata.posterior[name].values)


def hdi(draws, prob: float = 0.95) -> tuple[float, float]:
    """Highest-density interval of (chain, draw) draws (shortest interval, as arviz)."""
    x = np.sort(np.ravel(draws))
    n = x.size
    k = int(np.floor(prob * n))
    if k < 1 or k >= n:
        return float(x[0]), float(x[-1])
    widths = x[k:] - x[: n - k]
    i = int(np.argmin(widths))
    return float(x[i]), float(x[i + k])


def rhat(draws) -> float:
    """Rank-normalised split r_hat (arviz)."""
    d = np.asarray(draws, dtype=np.float64)
    return float(np.asarray(az.rhat(d)))


def ess(draws) -> float:
    """Bulk effective sample size (arviz)."""
    d = np.asarray(draws, dtype=np.float64)
    return float(np.asarray(az.ess(d)))
