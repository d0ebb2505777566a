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
   it (:func:`models.lorentzian_tail_ensembles`, ``b`` free on ``(0, inf)``),
   which is exact for Eq. (2) (``sigma = 2``, ``b = 1``) at every threshold:
   no threshold bias at any ``q``, unlike a pure power law's ``-0.72 / xmin^2``
   (docs/theory.md §7.1);
3. ``n`` from ``beta``: the chi-square of Eq. (10) per ensemble
   (:func:`models.chi2_beta_ensembles`).

Then :func:`superstat.inference.verdict` on ``n`` and ``2 sigma - 1``
(Eq. (18)). With fewer than ``MIN_ENSEMBLES`` ensembles the between-ensemble
scatter cannot be learnt; the pooled models are used and the result says so.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from superstat._validation import check_choice, check_int, check_range

__all__ = [
    "BeckAnalysis",
    "beck_analysis",
    "check_beck_options",
    "check_ensemble_data",
    "ensemble_tail",
    "MIN_ENSEMBLES",
    "MIN_PARTICLES",
    "MIN_TAIL",
    "TWO_STAGE",
]

MIN_ENSEMBLES = 4
MIN_PARTICLES = 100
"""Particles per ensemble below which no fit is tried (measured on Eq. (2):
at 50 particles the per-ensemble Student-t fit fails for 6% of the
ensembles, at 100 for none of 240)."""
MIN_TAIL = 50
"""Speeds above the tail threshold, per ensemble, below which the tail fit is
refused (measured on Eq. (2), 240 ensembles each: with 20 tail points 9% of
the per-ensemble fits run off to the Gaussian limit ``sigma, b -> inf``, with
50 about 1%, with 100 none)."""
TWO_STAGE = "two-stage"
"""The ``method`` of the two-stage fit (the default from ``MIN_ENSEMBLES`` ensembles on)."""
ON_FAIL = ("warn", "raise", "ignore")
class BeckAnalysis(NamedTuple):
    """Posteriors of the Beck test.

    ``fits``: ``{"n_velocities", "sigma_tail", "n_beta"}`` -> :class:`Fit`;
    ``beck_velocities``/``beck_beta``: :class:`BeckVerdict`; ``xmin``, ``q``:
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


def check_ensemble_data(name: str, value, *, positive: bool = False,
                        min_particles: int = MIN_PARTICLES) -> np.ndarray:
    """``value`` as a float64 ``(ensembles, particles)`` array, or a ValueError naming ``name``.

    Refused, each with its own message: a ragged list, a non-numeric or
    complex array, a shape other than ``(E, N)``, no ensemble, fewer than
    ``min_particles`` particles per ensemble, NaN, inf, and for
    ``positive=True`` (``beta = 1/S``) values ``<= 0``. Nothing is fitted here.
    """
    try:
        a = np.asarray(value)
    except ValueError as exc:  # numpy refuses a ragged list of lists
        raise ValueError(
            f"{name} must be a rectangular (ensembles, particles) array: its rows have "
            f"different lengths ({exc})"
        ) from None
    if a.dtype == object:
        raise ValueError(
            f"{name} must be a rectangular (ensembles, particles) array of numbers, got "
            f"an object array of shape {a.shape} (ragged rows or non-numeric entries)"
        )
    if a.dtype == np.bool_ or not np.issubdtype(a.dtype, np.number) or np.iscomplexobj(a):
        raise ValueError(f"{name} must hold real numbers, got dtype {a.dtype}")
    if a.ndim != 2:
        raise ValueError(f"{name} must have shape (ensembles, particles), got {a.shape}")
    E, N = a.shape
    if E < 1:
        raise ValueError(f"{name} holds no ensemble (shape {a.shape})")
    if N < min_particles:
        raise ValueError(
            f"{name} holds {N} particle(s) per ensemble: too few, the fits need at least "
            f"{min_particles} per ensemble"
        )
    a = a.astype(np.float64)
    n_nan = int(np.sum(np.isnan(a)))
    if n_nan:
        raise ValueError(
            f"{name} holds {n_nan} NaN value(s) (first in ensemble "
            f"{int(np.argwhere(np.isnan(a))[0, 0])}); every value must be finite"
        )
    n_inf = int(np.sum(np.isinf(a)))
    if n_inf:
        raise ValueError(
            f"{name} holds {n_inf} infinite value(s) (first in ensemble "
            f"{int(np.argwhere(np.isinf(a))[0, 0])}); every value must be finite"
        )
    if positive and np.any(a <= 0):
        raise ValueError(
            f"{name} must be > 0 (beta = 1/S), holds {int(np.sum(a <= 0))} value(s) <= 0"
        )
    return a


def check_beck_options(n_ensembles: int, *, q: float = 0.1, method="auto", prior: str = "gamma",
                       num_warmup: int = 400, num_samples: int = 1000, num_chains: int = 2,
                       seed: int = 0, on_fail: str = "warn") -> dict:
    """Check the options of :func:`beck_analysis` for ``n_ensembles`` ensembles, before any data.

    Returns the checked options. ``method``: ``"auto"`` (the two-stage fit from
    ``MIN_ENSEMBLES`` ensembles on, else :func:`superstat.inference.fit`'s own
    ``"auto"``), ``"two-stage"`` (needs ``MIN_ENSEMBLES`` ensembles), or any
    method :func:`superstat.inference.fit` takes (a name or a method object,
    passed on unchanged): then the fits are that method's, on the hierarchical
    models of :mod:`models.ensembles` (``MIN_ENSEMBLES`` ensembles or more) or
    on the pooled models. Raises ValueError naming the option and its allowed
    values; the callers of a simulation can run it before simulating.
    """
    from superstat.models.priors import PRIORS

    E = check_int("n_ensembles", n_ensembles, 1)
    q = check_range("q", q, 0.0, 1.0, lo_open=True, hi_open=True)
    check_choice("prior", prior, PRIORS)
    check_int("num_warmup", num_warmup, 1)
    check_int("num_samples", num_samples, 1)
    check_int("num_chains", num_chains, 2)
    from superstat.inference.fit import SEED_MAX

    check_int("seed", seed, 0, SEED_MAX)
    if not isinstance(on_fail, str):
        raise ValueError(f"on_fail must be one of {list(ON_FAIL)}, got {on_fail!r}")
    check_choice("on_fail", on_fail, ON_FAIL)
    if isinstance(method, str) and method in ("auto", TWO_STAGE):
        if method == TWO_STAGE and E < MIN_ENSEMBLES:
            raise ValueError(
                f"method={TWO_STAGE!r} needs at least {MIN_ENSEMBLES} ensembles, got "
                f"{E}; use method='auto' (the pooled fits)"
            )
    else:
        from superstat.inference.methods import METHOD_NAMES, resolve_method

        try:
            resolve_method(method)
        except ValueError:
            raise ValueError(
                f"method must be 'auto', {TWO_STAGE!r} or a method of superstat.inference.fit "
                f"(one of {list(METHOD_NAMES)}, or a method object), got {method!r}"
            ) from None
    return dict(q=q, method=method, prior=prior, num_warmup=num_warmup,
                num_samples=num_samples, num_chains=num_chains, seed=seed, on_fail=on_fail)


def ensemble_tail(c, q: float):
    """Speeds above the common threshold after per-ensemble median scaling.

    Returns ``(x, xmin)``: ``x`` of shape ``(E, K)`` padded with ``nan`` (``K`` the
    largest count above ``xmin`` of one ensemble).
    """
    c = check_ensemble_data("c", c, min_particles=1)
    q = check_range("q", q, 0.0, 1.0, lo_open=True, hi_open=True)
    a = np.abs(c)
    med = np.median(a, axis=1, keepdims=True)
    if not np.all(med > 0):
        e = int(np.flatnonzero(~(med[:, 0] > 0))[0])
        raise ValueError(
            f"c: ensemble {e} has median |c| = 0 (half its velocities or more are 0): "
            "cannot scale it"
        )
    a = a / med * float(np.median(a))
    xmin = float(np.quantile(a, 1.0 - q))
    above = a > xmin
    k = int(np.max(np.sum(above, axis=1)))
    x = np.where(above, a, np.nan)
    x = -np.sort(-np.nan_to_num(x, nan=-np.inf), axis=1)[:, :k]
    x[~np.isfinite(x)] = np.nan
    return x, xmin


def _check_tail_counts(x, q: float, n_particles: int) -> None:
    """Refuse a tail fraction that leaves fewer than ``MIN_TAIL`` speeds in an ensemble's tail."""
    k = np.sum(np.isfinite(x), axis=1)
    if x.shape[1] == 0 or int(np.min(k)) < MIN_TAIL:
        kmin = int(np.min(k)) if x.shape[1] else 0
        e = int(np.argmin(k)) if x.shape[1] else 0
        raise ValueError(
            f"q = {q!r} leaves {kmin} speed(s) above the tail threshold in ensemble {e}; the "
            f"tail fit needs at least {MIN_TAIL} per ensemble: with {n_particles} particles "
            f"per ensemble q must be in about [{min(1.0, 1.5 * MIN_TAIL / n_particles):.3g}, 1)"
        )


def _fit_jobs(hier, c, x, b, xmin, prior, common, tail_common) -> dict:
    """``{quantity: (model, data, fit options)}``: the fits of :func:`beck_analysis` on the
    hierarchical (``hier``) or the pooled path, n from beta only where ``b`` is given."""
    from superstat.models import (
        beck_marginal,
        beck_marginal_ensembles,
        chi2_beta,
        chi2_beta_ensembles,
        lorentzian_tail,
        lorentzian_tail_ensembles,
    )

    jobs = {}
    if hier:
        jobs["n_velocities"] = (beck_marginal_ensembles, c, {"prior": prior}, common)
        jobs["sigma_tail"] = (lorentzian_tail_ensembles, x, {"xmin": xmin}, tail_common)
    else:
        jobs["n_velocities"] = (beck_marginal, c.ravel(), {"prior": prior}, common)
        jobs["sigma_tail"] = (lorentzian_tail, x[np.isfinite(x)], {"xmin": xmin}, tail_common)
    if b is not None:
        kw = {"prior": prior, "beta_guess": float(np.mean(b))}
        jobs["n_beta"] = ((chi2_beta_ensembles, b, kw, common) if hier
                          else (chi2_beta, b.ravel(), kw, common))
    return {k: (m, d, {**opts, "model_kwargs": mk}) for k, (m, d, mk, opts) in jobs.items()}


def beck_analysis(
    c,
    beta=None,
    *,
    q: float = 0.1,
    method="auto",
    prior: str = "gamma",
    num_warmup: int = 400,
    num_samples: int = 1000,
    num_chains: int = 2,
    seed: int = 0,
    on_fail: str = "warn",
) -> BeckAnalysis:
    """Posteriors of n (velocities), sigma (tail) and n (beta) from ensemble data.

    Args:
      c: ``(E, N)`` scaled velocities, one snapshot per independent ensemble
        (``N >= MIN_PARTICLES``).
      beta: ``(E, N)`` per-particle ``1/S`` (optional; every value > 0).
      q: fraction of the speeds in the tail fit, in ``(0, 1)``: the truncated
        Lorentzian has no threshold bias for Eq. (2) at any ``q`` (``b`` is
        free on ``(0, inf)``); each ensemble needs ``MIN_TAIL`` speeds above the
        threshold.
      method: ``"auto"`` (the two-stage fit from ``MIN_ENSEMBLES`` ensembles on;
        below, :func:`superstat.inference.fit`'s own ``Auto()``, which picks the
        cheapest full-data posterior for each model), ``"two-stage"``, or a method of
        :func:`superstat.inference.fit` (name or object, passed on unchanged):
        its posterior of the hierarchical models (:mod:`models.ensembles`) from
        ``MIN_ENSEMBLES`` ensembles on, of the pooled models below.
      on_fail, num_warmup, num_samples, num_chains, seed, prior: as
        :func:`superstat.inference.fit` (``num_warmup`` does not enter the
        two-stage fit, which has no warm-up).

    Every argument is checked before any fit (:func:`check_beck_options`,
    :func:`check_ensemble_data`).

    Example::

        >>> import numpy as np, superstat
        >>> superstat.enable_x64()
        >>> c = np.random.default_rng(0).standard_t(3, (8, 3000)) / np.sqrt(3)
        >>> res = beck_analysis(c, q=0.1)        # doctest: +SKIP
        >>> res.summary("n_velocities").hdi95    # doctest: +SKIP
    """
    c = check_ensemble_data("c", c)
    E, N = c.shape
    opts = check_beck_options(E, q=q, method=method, prior=prior, num_warmup=num_warmup,
                              num_samples=num_samples, num_chains=num_chains, seed=seed,
                              on_fail=on_fail)
    q = opts["q"]
    b = None
    if beta is not None:
        b = check_ensemble_data("beta", beta, positive=True, min_particles=1)
        if b.shape != c.shape:
            raise ValueError(f"beta must have the shape of c {c.shape}, got {b.shape}")
    x, xmin = ensemble_tail(c, q)
    _check_tail_counts(x, q, N)

    from superstat.inference.ensemble_fit import fit_ensembles
    from superstat.inference.fit import check_fit, fit
    from superstat.inference.verdict import beck_verdict
    from superstat.models.priors import n_prior

    hier = E >= MIN_ENSEMBLES
    two_stage = hier and isinstance(method, str) and method in ("auto", TWO_STAGE)
    notes = []
    if not hier:
        notes.append(
            f"only {E} ensemble(s): the between-ensemble scatter cannot be learnt "
            f"(need >= {MIN_ENSEMBLES}); pooled models used, the intervals may be too narrow"
        )
    common = dict(num_warmup=num_warmup, num_samples=num_samples, num_chains=num_chains,
                  seed=seed, on_fail=on_fail, method=method)
    two = dict(num_samples=num_samples, num_chains=num_chains, seed=seed, on_fail=on_fail)
    if two_stage:
        fv = fit_ensembles("student_t", c, prior=prior, **two)
        ft = fit_ensembles("tail", x, xmin=xmin, **two)
    else:
        # the tail is q N points: full-data NUTS for "auto" (as before), and for "binned"
        # on the pooled path (a pooled tail has no binned form); any other method as named
        named = method if isinstance(method, str) else None
        tail_method = "nuts" if named == "auto" or (named == "binned" and not hier) else method
        tail_common = {**common, "method": tail_method}
        jobs = _fit_jobs(hier, c, x, b, xmin, prior, common, tail_common)
        for model, data, opts in jobs.values():  # every fit checked before the first runs
            check_fit(model, data, **opts)
        fv, ft = (fit(jobs[k][0], jobs[k][1], **jobs[k][2])
                  for k in ("n_velocities", "sigma_tail"))
    fits = {"n_velocities": fv, "sigma_tail": ft}
    pr = n_prior(prior)
    bt_v = beck_verdict(fv.draws("n"), ft.draws("sigma"), prior=pr)
    bt_b = None
    if b is not None:
        if two_stage:
            fb = fit_ensembles("chi2", b, prior=prior, **two)
        else:
            fb = fit(jobs["n_beta"][0], jobs["n_beta"][1], **jobs["n_beta"][2])
        fits["n_beta"] = fb
        bt_b = beck_verdict(fb.draws("n"), prior=pr)
    return BeckAnalysis(fits, bt_v, bt_b, xmin, q, hier, notes)
