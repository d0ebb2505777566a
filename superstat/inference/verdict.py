"""The Beck verdict from posterior draws: does n = 3 hold?

From the posterior of n (Beck marginal, Eq. (12), or the chi-square fit to
beta, Eq. (10)) and, optionally, of the tail exponent sigma (so that the fixed
point of Eq. (13)-(18), n = 2 sigma - 1, can be checked):

- posterior summaries of n, of 2 sigma - 1 and of their difference (draws of
  the two posteriors paired at random: they come from separate fits, so the
  difference treats them as independent);
- whether 3 lies in the 95% HDI of n;
- a Savage-Dickey Bayes factor for the nested hypothesis n = 3 against the
  free-n model: ``BF_01 = p(n = 3 | data) / p(n = 3)`` (Dickey 1971; Wagenmakers
  et al., Cogn. Psychol. 60, 158 (2010)). The posterior density at 3 is a
  Gaussian kernel density estimate of log n (Scott's bandwidth), transformed
  back (divide by 3); when 3 lies outside the range of the draws the KDE is
  not trusted and a normal fit to log n is used instead (``bf_method`` says
  which). The prior density at 3 is the prior's own.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from superstat.inference._arviz import hdi

__all__ = ["BeckVerdict", "beck_verdict", "savage_dickey"]


class BeckVerdict(NamedTuple):
    n: dict
    two_sigma_minus_1: dict | None
    difference: dict | None
    three_in_hdi95: bool
    log10_bf_n3: float  # log10 BF_01 (> 0 favours n = 3)
    bf_method: str
    verdict: str

    def as_dict(self) -> dict:
        return self._asdict()


def _summ(d) -> dict:
    d = np.ravel(d)
    lo, hi = hdi(d, 0.95)
    return {"mean": float(np.mean(d)), "sd": float(np.std(d)), "hdi95": [lo, hi]}


def savage_dickey(n_draws, prior_logpdf_at_3: float, value: float = 3.0) -> tuple[float, str]:
    """log10 of p(n = value | data) / p(n = value), and the density method used."""
    from scipy import stats

    y = np.log(np.ravel(n_draws))
    ly = np.log(value)
    if y.min() < ly < y.max():
        kde = stats.gaussian_kde(y)
        dens = float(kde(ly)[0]) / value
        method = "kde(log n)"
        if dens > 0:
            return (np.log(dens) - prior_logpdf_at_3) / np.log(10.0), method
    mu, sd = float(np.mean(y)), float(np.std(y))
    logdens = stats.norm.logpdf(ly, mu, sd) - np.log(value)
    return (logdens - prior_logpdf_at_3) / np.log(10.0), "normal fit to log n (3 outside draws)"


#: Fewest posterior draws accepted: an HDI and a kernel density need a sample.
MIN_DRAWS = 10


def _check_draws(name, draws, lower, what, *, constant_ok):
    """Finite real draws, all > ``lower``, at least MIN_DRAWS of them (and, unless
    ``constant_ok``, not all equal: a kernel density of one value is a spike)."""
    if draws is None or isinstance(draws, (str, bytes)):
        raise ValueError(f"{name} must be an array of posterior draws, got {draws!r}")
    try:
        arr = np.asarray(draws, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(
            f"{name} must be an array of real posterior draws, got {draws!r}"
        ) from None
    arr = np.ravel(arr)
    if arr.size < MIN_DRAWS:
        raise ValueError(f"{name} must hold at least {MIN_DRAWS} draws, got {arr.size}")
    n_bad = int(arr.size - np.count_nonzero(np.isfinite(arr)))
    if n_bad:
        raise ValueError(f"{name} must be finite, got {n_bad} NaN or inf draw(s)")
    if np.any(arr <= lower):
        raise ValueError(
            f"{name} must all be in ({lower:g}, inf) ({what}), "
            f"got a minimum of {float(arr.min())!r}"
        )
    if not constant_ok and float(np.ptp(arr)) <= 1e-12 * float(np.max(np.abs(arr))):
        raise ValueError(
            f"{name} must vary (a posterior sample), got {arr.size} draws all equal to "
            f"{float(arr[0])!r}"
        )
    return arr


def beck_verdict(n_draws, sigma_draws=None, *, prior=None, seed: int = 0) -> BeckVerdict:
    """Run the Beck test on posterior draws of n (and optionally sigma).

    ``prior``: the numpyro prior of n used in the fit (default Gamma(2, 0.1)).
    Draws are validated first (``ValueError`` naming the argument): finite, at
    least ``MIN_DRAWS``, ``n > 0`` and not all equal, ``sigma > 1/2``.
    """
    import numpyro.distributions as dist

    n = _check_draws("n_draws", n_draws, 0.0, "n > 0 (degrees of freedom)", constant_ok=False)
    prior = prior if prior is not None else dist.Gamma(2.0, 0.1)
    if not callable(getattr(prior, "log_prob", None)):
        raise ValueError(f"prior must be a numpyro distribution (with log_prob), got {prior!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    lp3 = float(prior.log_prob(3.0))
    lbf, method = savage_dickey(n, lp3)
    lo, hi = hdi(n, 0.95)
    inside = bool(lo <= 3.0 <= hi)
    ts = diff = None
    if sigma_draws is not None:
        s = _check_draws("sigma_draws", sigma_draws, 0.5, "sigma > 1/2 (normalisable tail)",
                         constant_ok=True)
        m = 2.0 * s - 1.0
        rng = np.random.default_rng(seed)
        k = min(n.size, m.size)
        diff_d = rng.permutation(n)[:k] - rng.permutation(m)[:k]
        ts, diff = _summ(m), _summ(diff_d)
    verdict = (
        f"n = 3 is {'inside' if inside else 'OUTSIDE'} the 95% HDI of n "
        f"[{lo:.3g}, {hi:.3g}]; Savage-Dickey log10 BF(n=3 : free n) = {lbf:.2f}"
    )
    return BeckVerdict(_summ(n), ts, diff, inside, float(lbf), method, verdict)
