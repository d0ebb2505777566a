r"""The Beck test on ensembles of a simulated gas: n, sigma and n from beta.

Input: scaled velocities ``c`` and per-particle ``beta = 1/S`` of ``E``
independent ensembles (arrays of shape ``(E, N)``, one snapshot each).
Three posteriors, each treating the ensembles as the independent units
(docs/theory.md §8.3), by the two-stage hierarchical fit of
:mod:`superstat.inference.ensemble_fit` (per-ensemble maximum likelihood with
its own nuisance scale, then a random-effects posterior of the population
value, exact on a grid):

1. ``n`` from the velocities: the Student-t marginal of Eq. (12), scale and
   shape ``n_e`` per ensemble around the population ``n``;
2. ``sigma`` from the tail: each ensemble's speeds divided by its own median
   speed, the common threshold ``xmin`` leaving the fraction ``q`` of all
   speeds above it, and the truncated Lorentzian ``(1 + x^2/b)^-sigma`` above
   it (:func:`models.lorentzian_tail_ensembles`), whose threshold bias for
   Eq. (2) is zero, unlike a pure power law's ``-0.72 / xmin^2``
   (docs/theory.md §7.1);
3. ``n`` from ``beta``: the chi-square of Eq. (10) per ensemble
   (:func:`models.chi2_beta_ensembles`).

Then :func:`superstat.inference.beck_test` on ``n`` and ``2 sigma - 1``
(Eq. (18)). With fewer than ``MIN_ENSEMBLES`` ensembles the between-ensemble
scatter cannot be learnt; the pooled models are used and the result says so.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from superstat._validation import check_int, check_range

__all__ = ["BeckAnalysis", "beck_analysis", "ensemble_tail", "MIN_ENSEMBLES"]

MIN_ENSEMBLES = 4


class BeckAnalysis(NamedTuple):
    """Posteriors of the Beck test.

    ``fits``: ``{"n_velocities", "sigma_tail", "n_beta"}`` -> :class:`Fit`;
    ``beck_velocities``/``beck_beta``: :class:`BeckTest`; ``xmin``, ``q``:
    the tail threshold (units of the data after per-ensemble median scaling)
    and fraction; ``hierarchical``: whether the ensemble models were used;
    ``notes``: what the user should know.
    """

    fits: dict
    beck_velocities: object
    beck_beta: object
    xmin: float
    q: float
    hierarchical: bool
    notes: list

    def summary(self, name: str):
        site = "sigma" if name == "sigma_tail" else "n"
        return self.fits[name].summary[site]


def ensemble_tail(c, q: float):
    """Speeds above the common threshold after per-ensemble median scaling.

    Returns ``(x, xmin)``: ``x`` of shape ``(E, K)`` padded with ``nan`` (``K`` the
    largest count above ``xmin`` of one ensemble).
    """
    a = np.abs(np.asarray(c, dtype=np.float64))
    med = np.median(a, axis=1, keepdims=True)
    if not np.all(med > 0):
        raise ValueError("an ensemble has median |c| = 0: cannot scale it")
    a = a / med * float(np.median(a))
    xmin = float(np.quantile(a, 1.0 - q))
    above = a > xmin
    k = int(np.max(np.sum(above, axis=1)))
    x = np.where(above, a, np.nan)
    x = -np.sort(-np.nan_to_num(x, nan=-np.inf), axis=1)[:, :k]
    x[~np.isfinite(x)] = np.nan
    return x, xmin


def beck_analysis(
    c,
    beta=None,
    *,
    q: float = 0.1,
    method: str = "auto",
    prior: str = "gamma",
    num_warmup: int = 400,
    num_samples: int = 1000,
    num_chains: int = 2,
    seed: int = 0,
    on_fail: str = "warn",
) -> BeckAnalysis:
    """Posteriors of n (velocities), sigma (tail) and n (beta) from ensemble data.

    Args:
      c: ``(E, N)`` scaled velocities, one snapshot per independent ensemble.
      beta: ``(E, N)`` per-particle ``1/S`` (optional).
      q: fraction of the speeds in the tail fit.
      method: passed to :func:`superstat.inference.fit` (``"auto"``: binned from
        ``AUTO_BINNED_MIN_N`` points on).

    Example::

        >>> import numpy as np, superstat
        >>> superstat.enable_x64()
        >>> c = np.random.default_rng(0).standard_t(3, (8, 3000)) / np.sqrt(3)
        >>> res = beck_analysis(c, q=0.1)        # doctest: +SKIP
        >>> res.summary("n_velocities").hdi95    # doctest: +SKIP
    """
    from superstat.inference.beck_test import beck_test
    from superstat.inference.ensemble_fit import fit_ensembles
    from superstat.inference.fit import fit
    from superstat.models import beck_marginal, chi2_beta, lorentzian_tail
    from superstat.models.priors import n_prior

    c = np.asarray(c, dtype=np.float64)
    if c.ndim != 2:
        raise ValueError(f"c must have shape (ensembles, particles), got {c.shape}")
    q = check_range("q", q, 0.0, 1.0, lo_open=True, hi_open=True)
    check_int("num_chains", num_chains, 2)
    E = c.shape[0]
    hier = E >= MIN_ENSEMBLES
    notes = []
    if not hier:
        notes.append(
            f"only {E} ensemble(s): the between-ensemble scatter cannot be learnt "
            f"(need >= {MIN_ENSEMBLES}); pooled models used, the intervals may be too narrow"
        )
    common = dict(num_warmup=num_warmup, num_samples=num_samples, num_chains=num_chains,
                  seed=seed, on_fail=on_fail, method=method)
    x, xmin = ensemble_tail(c, q)
    two = dict(num_samples=num_samples, num_chains=num_chains, seed=seed, on_fail=on_fail)
    if hier:
        fv = fit_ensembles("student_t", c, prior=prior, **two)
        ft = fit_ensembles("tail", x, xmin=xmin, **two)
    else:
        fv = fit(beck_marginal, c.ravel(), model_kwargs={"prior": prior}, **common)
        xt = x[np.isfinite(x)]
        ft = fit(lorentzian_tail, xt, model_kwargs={"xmin": xmin},
                 **{**common, "method": "nuts"})
    fits = {"n_velocities": fv, "sigma_tail": ft}
    pr = n_prior(prior)
    bt_v = beck_test(fv.draws("n"), ft.draws("sigma"), prior=pr)
    bt_b = None
    if beta is not None:
        b = np.asarray(beta, dtype=np.float64)
        if b.shape != c.shape:
            raise ValueError(f"beta must have the shape of c {c.shape}, got {b.shape}")
        kw = {"prior": prior, "beta_guess": float(np.mean(b))}
        if hier:
            fb = fit_ensembles("chi2", b, prior=prior, **two)
        else:
            fb = fit(chi2_beta, b.ravel(), model_kwargs=kw, **common)
        fits["n_beta"] = fb
        bt_b = beck_test(fb.draws("n"), prior=pr)
    return BeckAnalysis(fits, bt_v, bt_b, xmin, q, hier, notes)
