"""Superstatistical analysis of a time series (Beck, Cohen & Swinney, PRE 72, 056133 (2005)).

Steps, for a series u(t) sampled at equal steps (t counts samples):

1. Long time scale T by the local-kurtosis criterion: the mean over windows of
   length dt of the window's kurtosis ``<(u - <u>)^4> / <(u - <u>)^2>^2``,
   kappa(dt), equals 3 (the Gaussian value) at dt = T. Windows here are
   non-overlapping (O(N) per dt, where the original slides them); kappa is
   evaluated on a log-spaced grid of dt and T is interpolated in log dt at
   the first crossing of 3. (The sample kurtosis of m Gaussian points is
   biased low, about ``3 (m - 1)/(m + 1)``; as in the original criterion the
   target is 3 itself, so short windows never cross it by bias alone.)
2. beta per window of length T: ``beta = 1 / var(window)``.
3. Bayesian fits of the three classes (chi-square, inverse chi-square,
   log-normal; :mod:`models.beta`) to the betas and their PSIS-LOO comparison,
   with the posterior of n from the chi-square fit.

Peers that do steps 1-2 without uncertainty: the ``Superstatistics``
repositories of LRydin and of schaefer-benjamin on GitHub.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from superstat._validation import check_int
from superstat.inference._data import check_sample

__all__ = [
    "local_kurtosis",
    "long_time_scale",
    "beta_per_window",
    "SuperstatAnalysis",
    "superstat_analysis",
    "chi2_beta_series",
]


def local_kurtosis(u, window: int) -> float:
    """Mean kurtosis of the non-overlapping windows of ``window`` samples."""
    u = np.asarray(u, dtype=np.float64)
    m = u.size // window
    w = u[: m * window].reshape(m, window)
    d = w - w.mean(axis=1, keepdims=True)
    m2 = np.mean(d**2, axis=1)
    m4 = np.mean(d**4, axis=1)
    ok = m2 > 0
    return float(np.mean(m4[ok] / m2[ok] ** 2))


def long_time_scale(u, windows=None) -> tuple[float, np.ndarray, np.ndarray]:
    """T where the local kurtosis first reaches the Gaussian value; also (windows, kappa)."""
    u = check_sample("u", u, min_size=100)
    if windows is None:
        windows = np.unique(np.geomspace(8, max(16, u.size // 20), 40).astype(int))
    windows = np.asarray(windows)
    kappa = np.array([local_kurtosis(u, int(w)) for w in windows])
    target = 3.0
    excess = kappa - target
    idx = np.nonzero(excess >= 0)[0]
    if idx.size == 0:
        raise ValueError(
            "local kurtosis never reaches the Gaussian value over the windows tried: "
            "the series shows no superstatistical time-scale separation"
        )
    i = int(idx[0])
    if i == 0:
        return float(windows[0]), windows, kappa
    lw = np.log(windows[i - 1 : i + 1])
    e = excess[i - 1 : i + 1]
    T = float(np.exp(lw[0] + (0 - e[0]) * (lw[1] - lw[0]) / (e[1] - e[0])))
    return T, windows, kappa


def beta_per_window(u, T: int) -> np.ndarray:
    """1 / variance of each non-overlapping window of ``T`` samples."""
    u = check_sample("u", u, min_size=2 * T)
    T = check_int("T", int(T), 2, None)
    m = u.size // T
    w = u[: m * T].reshape(m, T)
    return 1.0 / np.var(w, axis=1, ddof=1)


class SuperstatAnalysis(NamedTuple):
    T: float
    windows: np.ndarray
    kappa: np.ndarray
    betas: np.ndarray
    fits: dict  # class name -> Fit
    comparison: object  # arviz compare DataFrame
    best: str
    n: dict  # posterior summary of n (chi-square fit)


def superstat_analysis(u, *, T=None, seed: int = 0, on_fail: str = "warn", **fit_kwargs):
    """Steps 1-3 of the module docstring; ``T`` overrides the kurtosis criterion."""
    from models import chi2_beta, inv_chi2_beta, lognormal_beta
    from superstat.inference.compare import compare_models
    from superstat.inference.fit import fit

    u = check_sample("u", u, min_size=100)
    if T is None:
        T, windows, kappa = long_time_scale(u)
    else:
        windows, kappa = np.array([]), np.array([])
    Ti = max(2, int(round(T)))
    betas = beta_per_window(u, Ti)
    if betas.size < 20:
        raise ValueError(f"only {betas.size} windows of length {Ti}: need at least 20 for the fits")
    guess = float(np.mean(betas))
    fits = {}
    for name, model in (
        ("chi2", chi2_beta),
        ("inv_chi2", inv_chi2_beta),
        ("lognormal", lognormal_beta),
    ):
        fits[name] = fit(
            model,
            betas,
            seed=seed,
            log_likelihood=True,
            on_fail=on_fail,
            model_kwargs={"beta_guess": guess},
            **fit_kwargs,
        )
    table, best = compare_models(fits)
    s = fits["chi2"].summary["n"]
    return SuperstatAnalysis(float(T), windows, kappa, betas, fits, table, best, s.as_dict())


def chi2_beta_series(rng, *, n: float, beta0: float, n_windows: int, window: int):
    """Test series with a known beta process: beta ~ chi-square(n, mean beta0),
    redrawn at the renewal times of a Bernoulli process with mean holding time
    ``window`` samples (so blocks are not aligned with any analysis window);
    given beta the samples are iid Gaussian with variance 1/beta.

    Returns (u, betas_per_sample), both of length n_windows * window.
    """
    size = n_windows * window
    lengths = rng.geometric(1.0 / window, size=4 * n_windows + 10)
    starts = np.cumsum(lengths)
    n_blocks = int(np.searchsorted(starts, size)) + 1
    betas = rng.gamma(0.5 * n, 2.0 * beta0 / n, size=n_blocks)
    block = np.searchsorted(starts, np.arange(size), side="right")
    b = betas[block]
    u = rng.standard_normal(size) / np.sqrt(b)
    return u, b
