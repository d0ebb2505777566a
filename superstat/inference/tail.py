"""Choosing the tail threshold for the power-law tail model, and its influence.

Rules (both O(N log N): one sort, then O(1) or O(N) work per candidate):

- ``"fraction"`` (default): xmin is the order statistic leaving the top
  ``q`` fraction (default q = 0.05) of the speeds |v| above it. Simple,
  reproducible, the tail count grows with N.
- ``"ks"``: Clauset, Shalizi & Newman (SIAM Rev. 51, 661 (2009)) choose xmin
  minimising the Kolmogorov-Smirnov distance between the tail and its fitted
  Pareto law; here only over ``n_candidates`` (default 30) log-spaced
  candidates between the 50% and the top-``min_tail`` order statistics, each
  with the closed-form Pareto MLE from cumulative sums of log x (O(1)) and an
  O(k) KS distance, so the cost stays O(N log N), unlike a search over every
  order statistic (O(N^2)).

:func:`threshold_scan` refits the conjugate posterior over several fractions,
showing how sigma depends on the threshold: for Eq. (2) the local log-slope of
``(1 + c^2)^-2`` is ``-4 c^2 / (1 + c^2)``, so a finite threshold biases sigma
low by about ``1/(1 + xmin^2)``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from superstat._validation import check_choice, check_int, check_range
from superstat.inference._data import check_sample

__all__ = ["TailData", "tail_data", "threshold_scan", "pareto_conjugate"]


class TailData(NamedTuple):
    x: np.ndarray  # speeds above xmin
    xmin: float
    rule: str
    fraction: float  # fraction of the sample in the tail
    n_total: int


def _ks_pareto(xs_sorted, xmin, a):
    k = xs_sorted.size
    model = 1.0 - (xmin / xs_sorted) ** a
    emp_hi = np.arange(1, k + 1) / k
    emp_lo = np.arange(0, k) / k
    return float(max(np.max(np.abs(emp_hi - model)), np.max(np.abs(model - emp_lo))))


def tail_data(
    v,
    *,
    rule: str = "fraction",
    q: float = 0.05,
    min_tail: int = 50,
    n_candidates: int = 30,
) -> TailData:
    """Speeds |v| above the threshold chosen by ``rule`` (see module docstring).

    Raises ValueError if fewer than ``min_tail`` points would be in the tail.
    """
    check_choice("rule", rule, ("fraction", "ks"))
    check_range("q", q, 0.0, 1.0, lo_open=True, hi_open=True)
    check_int("min_tail", min_tail, 2, None)
    check_int("n_candidates", n_candidates, 2, None)
    s = np.sort(np.abs(check_sample("v", v, min_size=1)))
    n = s.size
    if rule == "fraction":
        k = int(np.floor(q * n))
        if k < min_tail:
            raise ValueError(
                f"too few points for the tail: q={q} of {n} values leaves {k} above the "
                f"threshold, need at least min_tail={min_tail}"
            )
        xmin = float(s[n - k - 1])
    else:
        if n // 2 < min_tail:
            raise ValueError(f"too few points for the tail: {n} values, need > {2 * min_tail}")
        ks = np.unique(np.geomspace(min_tail, n // 2, n_candidates).astype(int))
        logs = np.log(s)
        csum = np.cumsum(logs[::-1])  # sum of the top k logs = csum[k-1]
        best = (np.inf, None)
        for k in ks:
            xm = s[n - k - 1]
            if xm <= 0:
                continue
            a = k / (csum[k - 1] - k * np.log(xm))
            d = _ks_pareto(s[n - k :], xm, a)
            if d < best[0]:
                best = (d, k)
        k = int(best[1])
        xmin = float(s[n - k - 1])
    x = s[n - k :]
    x = x[x > xmin]
    if x.size < min_tail:
        raise ValueError(f"too few points for the tail: {x.size} above xmin, need {min_tail}")
    return TailData(x, xmin, rule, x.size / n, n)


def pareto_conjugate(x, xmin, a0: float = 2.0, b0: float = 0.5):
    """Exact posterior of a for the Pareto tail with the Gamma(a0, b0) prior.

    Returns (shape, rate) of the Gamma posterior of a = 2 sigma - 1.
    """
    x = np.asarray(x)
    return a0 + x.size, b0 + float(np.sum(np.log(x / xmin)))


def threshold_scan(v, fractions=(0.2, 0.1, 0.05, 0.02, 0.01, 0.005), *, min_tail: int = 50):
    """sigma (posterior mean and 95% central interval, conjugate) for each tail fraction.

    Returns a list of dicts with keys q, xmin, k, sigma_mean, sigma_lo, sigma_hi.
    """
    from scipy import stats

    out = []
    for q in fractions:
        try:
            td = tail_data(v, rule="fraction", q=q, min_tail=min_tail)
        except ValueError:
            continue
        sh, rt = pareto_conjugate(td.x, td.xmin)
        g = stats.gamma(sh, scale=1.0 / rt)
        out.append(
            {
                "q": q,
                "xmin": td.xmin,
                "k": int(td.x.size),
                "sigma_mean": 0.5 * (g.mean() + 1.0),
                "sigma_lo": 0.5 * (g.ppf(0.025) + 1.0),
                "sigma_hi": 0.5 * (g.ppf(0.975) + 1.0),
            }
        )
    return out
