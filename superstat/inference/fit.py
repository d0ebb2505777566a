"""Run a numpyro model on data and return its draws, diagnostics and arviz InferenceData.

One entry point, :func:`fit`. How the posterior is computed is a method object of
:mod:`superstat.inference.methods`, which runs itself (their measured cost and
bias are in ``benchmarks/inference.md``):

- :class:`~superstat.inference.methods.Auto` (the default, ``"auto"``): the
  cheapest of the others that gives the full-data posterior for the model and
  the data size (its docstring states the rule: grid quadrature for the
  models of at most three parameters, the binned likelihood from
  ``AUTO_BINNED_MIN_N`` points on for a model with a binned form, NUTS otherwise);
- :class:`~superstat.inference.methods.FullNUTS` (``"nuts"``): NUTS on the full
  data (exact likelihood), cost O(N) per gradient;
- :class:`~superstat.inference.methods.BinnedNUTS` (``"binned"``): NUTS on a
  histogram likelihood (:class:`models.Binned`), cost O(n_bins) per gradient
  after one O(N) binning pass;
- :class:`~superstat.inference.methods.GaussianSVI` (``"svi"``): variational
  inference with a multivariate-normal guide in the unconstrained space; cheap,
  approximate (no r_hat: the draws are iid from the guide), tested for a plateau
  of its loss;
- :class:`~superstat.inference.methods.SubsampleHMC` (``"subsample"``):
  energy-conserving subsampling HMC (HMCECS, Dang et al. 2019) with a
  Taylor-expansion control variate around the MAP;
- :class:`~superstat.inference.methods.GridQuadrature` (``"grid"``): the
  posterior by quadrature on a grid of nodes (:mod:`superstat.inference.grid`),
  for models of up to three parameters: deterministic, no warm-up.

Every argument, and every combination of the method with the model, the data
and the options, is checked before anything is compiled: bad values and
combinations that a method cannot serve raise ``ValueError`` naming them.

Precision. With float32, the potential energy of 10^5..10^6 points is a sum
whose rounding error (~1e-7 relative, times a potential of order N) exceeds the
energy differences NUTS needs, and the step size collapses (on this project's
machine: no 400 iterations in 400 s at N = 10^6, against about 20 s in
float64). ``dtype=None`` therefore means float64 whenever JAX's 64-bit mode is
on (call :func:`superstat.enable_x64` first), and a :class:`PrecisionWarning`
is emitted when float32 NUTS is used with more than ``FLOAT32_MAX_N`` points.

At least two chains are always run, so r_hat is defined.
"""

from __future__ import annotations

import time
import warnings

import jax
import jax.numpy as jnp
import numpy as np
from numpyro import handlers
from numpyro.infer import log_likelihood as _log_likelihood

from superstat._precision import resolve_dtype
from superstat._validation import check_choice, check_int, check_range, values_of
from superstat.inference._arviz import posterior_array, to_idata
from superstat.inference._data import check_sample
from superstat.inference.diagnostics import check_diagnostics, summarize
from superstat.inference.methods import (
    Auto,
    FullNUTS,
    Problem,
    SubsampleHMC,
    model_traits,
    resolve_method,
)

__all__ = ["fit", "check_fit", "Fit", "METHODS", "PrecisionWarning", "FLOAT32_MAX_N", "SEED_MAX"]

METHODS = ("nuts", "binned", "svi", "subsample", "grid", "auto")
FLOAT32_MAX_N = 100_000
SEED_MAX = 2**32 - 1
"""Largest ``seed``: JAX's key from an integer holds 32 bits of it."""


class PrecisionWarning(UserWarning):
    """float32 used where the likelihood sum is too large for it."""


class Fit:
    """Result of :func:`fit`.

    ``idata``: arviz InferenceData (posterior group, chains x draws; a
    log_likelihood group when asked for), built from the stored draws on first
    access and kept (arviz is imported then, not before). ``draws(name)``: the
    draws of one site, shape (chain, draw, ...), read from the stored arrays.
    ``summary``: name -> ParamSummary (mean, sd, hdi95, r_hat, ess) for every
    scalar site. ``ok``: False if a headline diagnostic failed; ``problems``
    says which. ``info``: method, dtype, runtime_s, n_data, step size,
    divergences, settings.

    ``posterior``: name -> array (chain, draw, ...); an InferenceData is also
    accepted, then used as ``idata``. ``log_likelihood`` (name -> array
    (chain, draw, N)) and ``attrs`` (attributes of the posterior group) go
    into the InferenceData built from the draws.
    """

    __slots__ = ("summary", "ok", "problems", "info", "_posterior", "_log_likelihood",
                 "_attrs", "_idata")

    def __init__(self, posterior, summary: dict, ok: bool, problems: list, info: dict, *,
                 log_likelihood: dict | None = None, attrs: dict | None = None):
        if hasattr(posterior, "posterior"):  # an InferenceData (or DataTree) already built
            self._posterior = None
            self._idata = posterior
        else:
            self._posterior = {k: np.asarray(v) for k, v in posterior.items()}
            self._idata = None
        self._log_likelihood = (
            {k: np.asarray(v) for k, v in log_likelihood.items()} if log_likelihood else None
        )
        self._attrs = dict(attrs) if attrs else None
        self.summary = summary
        self.ok = ok
        self.problems = problems
        self.info = info

    @property
    def idata(self):
        """arviz InferenceData of the draws (built on first access; imports arviz)."""
        if self._idata is None:
            self._idata = to_idata(self._posterior, log_likelihood=self._log_likelihood,
                                   attrs=self._attrs)
        return self._idata

    def draws(self, name: str) -> np.ndarray:
        """Draws of site ``name``, shape (chain, draw, ...) (a copy)."""
        if self._posterior is None:
            return posterior_array(self._idata, name)
        return np.array(self._posterior[name])

    def table(self, names=None) -> str:
        names = names or list(self.summary)
        rows = [
            f"{'param':>10} {'mean':>10} {'hdi95_lo':>10} {'hdi95_hi':>10} {'r_hat':>7} {'ess':>7}"
        ]
        for k in names:
            s = self.summary[k]
            rows.append(
                f"{k:>10} {s.mean:10.4g} {s.hdi95[0]:10.4g} {s.hdi95[1]:10.4g} "
                f"{s.r_hat:7.3f} {s.ess:7.0f}"
            )
        return "\n".join(rows)

    def __repr__(self) -> str:
        sites = list(self._posterior) if self._posterior is not None else "idata"
        return (f"Fit(method={self.info.get('method')!r}, sites={sites}, ok={self.ok}, "
                f"problems={self.problems})")


def _scalar_sites(samples: dict) -> dict:
    return {k: v for k, v in samples.items() if np.ndim(v) == 2}


def _check_grouped(name, data, support, min_size):
    """Validate (E, N) ensemble data (``nan`` = padding); returns float64 array."""
    a = np.asarray(data, dtype=np.float64)
    if a.ndim != 2 or a.shape[0] < 1:
        raise ValueError(
            f"{name} must have shape (ensembles, points) for a grouped model, got {a.shape}"
        )
    if np.any(np.isinf(a)):
        raise ValueError(f"{name} holds inf values")
    ok = np.isfinite(a)
    counts = ok.sum(axis=1)
    if np.any(counts < min_size):
        raise ValueError(
            f"{name}: ensemble {int(np.argmin(counts))} holds {int(counts.min())} value(s), "
            f"need at least {min_size}"
        )
    if support in ("positive", "tail") and np.any(a[ok] <= 0):
        raise ValueError(f"{name} must be > 0, holds {int(np.sum(a[ok] <= 0))} value(s) <= 0")
    for e in range(a.shape[0]):
        row = a[e][ok[e]]
        if np.all(row == row[0]):
            raise ValueError(f"{name}: ensemble {e} is constant: nothing to fit")
    return a


def _check_data(model, data, support, grouped, min_size):
    """The data as float64 NumPy, validated (shape, values, support) before any work."""
    if grouped:
        return _check_grouped("data", data, support, min_size)
    try:
        nd = np.ndim(data)
    except ValueError as exc:  # a ragged list
        raise ValueError(f"data must be a 1-D array of numbers: {exc}") from None
    if nd != 1:
        raise ValueError(
            f"data must be a 1-D array of observations for {getattr(model, '__name__', model)!r},"
            f" got shape {np.shape(data)}; only a grouped model (model.grouped = True) takes "
            "(ensembles, points); pass np.ravel(data) if the values are one sample"
        )
    return check_sample("data", data, min_size=min_size, support=support)


def _scalar_option(kw, key):
    """``model_kwargs[key]`` as a float (a one-element list or array is a number)."""
    name = f"model_kwargs[{key!r}]"
    vals = values_of(name, kw[key])
    if vals is None:
        raise ValueError(f"{name} must be a concrete number, got a traced value")
    if vals.size != 1:
        raise ValueError(f"{name} must be one number, got {vals.size} values")
    return check_range(name, float(vals[0]), 0.0, None, lo_open=True)


def _check_support(x, support, kw, grouped):
    """Data inside the support a tail model declares through its options (before work).

    ``xmin`` (the threshold of a tail model): > 0 and no value below it; ``beta_max``
    (the cut of a small-beta power law): > 0 and no value above it.
    """
    if support != "tail":
        return
    vals = x[np.isfinite(x)] if grouped else x
    if "xmin" in kw:
        xmin = _scalar_option(kw, "xmin")
        below = int(np.sum(vals < xmin))
        if below:
            raise ValueError(
                f"data hold {below} of {vals.size} value(s) below model_kwargs['xmin'] = {xmin:g}:"
                " a tail model's data are the values above its threshold (pass x[x >= xmin], or "
                "superstat.inference.tail_data)"
            )
    if "beta_max" in kw:
        bmax = _scalar_option(kw, "beta_max")
        above = int(np.sum(vals > bmax))
        if above:
            raise ValueError(
                f"data hold {above} of {vals.size} value(s) above model_kwargs['beta_max'] = "
                f"{bmax:g}: the model's data are the values below its cut"
            )


def _probe(model, x, kw, grouped) -> dict:
    """Trace the model abstractly on a few data points (nothing compiled or run).

    Returns ``sites`` (sample and deterministic), ``dims`` (latent dimensions in
    the unconstrained coordinates), ``pointwise`` (an observed sample site with one
    term per point). Raises ``ValueError`` if ``model`` is not a numpyro model of
    these data and options: it cannot be called so, or it samples no latent site,
    or it observes nothing.
    """
    from numpyro.distributions import Unit, biject_to

    small = x[:, : min(x.shape[1], 16)] if grouped else x[: min(x.size, 16)]
    found = {"sites": set(), "dims": 0, "observed": 0, "pointwise": False}

    def probe(xs):
        tr = handlers.trace(handlers.seed(model, 0)).get_trace(xs, **kw)
        for k, v in tr.items():
            if v["type"] == "deterministic":
                found["sites"].add(k)
            if v["type"] != "sample":
                continue
            found["sites"].add(k)
            if v["is_observed"]:
                found["observed"] += 1
                if not isinstance(v["fn"], Unit) and np.size(v["value"]) == small.size:
                    found["pointwise"] = True
            else:
                shape = jnp.shape(v["value"])
                try:
                    shape = biject_to(v["fn"].support).inverse_shape(shape)
                except Exception:  # a support without a bijection: count its values
                    pass
                found["dims"] += int(np.prod(shape, dtype=np.int64))
        return jnp.zeros(())

    name = getattr(model, "__name__", repr(model))
    if not callable(model):
        raise ValueError(f"model must be a numpyro model (a function), got {model!r}")
    try:
        jax.make_jaxpr(probe)(jnp.asarray(small))
    except Exception as exc:
        raise ValueError(
            f"model {name!r} cannot be run as a numpyro model on these data with "
            f"model_kwargs={kw!r}: {type(exc).__name__}: {exc}"
        ) from exc
    if found["dims"] == 0:
        raise ValueError(
            f"model {name!r} samples no latent site: fit needs a numpyro model (a function of "
            "the data that calls numpyro.sample for its parameters)"
        )
    if not found["observed"]:
        raise ValueError(f"model {name!r} observes nothing: its data enter no likelihood")
    return found


def _check_headline(headline, sites):
    """Unknown headline sites are an error (a typo would switch the diagnostics off)."""
    unknown = [h for h in headline if h not in sites]
    if unknown:
        raise ValueError(
            f"headline names site(s) {unknown} that the model does not have; "
            f"its sites: {sorted(sites)}"
        )


def fit(
    model,
    data,
    *,
    method="auto",
    num_chains: int = 2,
    num_warmup: int = 500,
    num_samples: int = 1000,
    seed: int = 0,
    dtype=None,
    model_kwargs: dict | None = None,
    log_likelihood: bool = False,
    headline=None,
    on_fail: str = "warn",
    min_size: int = 10,
    ess_factor: float = 1.0,
) -> Fit:
    """Posterior of ``model`` given ``data`` (a 1-D array of observations).

    Args:
        model: a numpyro model (a function whose first argument is the data),
            e.g. one of :mod:`superstat.models`. Its attributes ``support``
            (``"real"``, ``"positive"``, ``"tail"``), ``headline``, ``grouped``,
            and the traits ``quadrature`` / ``data_forms``
            (:func:`superstat.inference.methods.model_traits`) are read.
        data: the observations, validated here (NaN, inf, empty, constant,
            too-small samples, a shape other than 1-D (``(ensembles, points)``
            for a grouped model), values outside a tail model's threshold raise
            ValueError before anything is compiled).
        method: a method object (:class:`Auto`, :class:`FullNUTS`,
            :class:`BinnedNUTS`, :class:`GaussianSVI`, :class:`SubsampleHMC`,
            :class:`GridQuadrature`, from :mod:`superstat.inference`), which
            holds the method's options as its fields, or its short name
            ``"auto"``, ``"nuts"``, ``"binned"``, ``"svi"``, ``"subsample"``,
            ``"grid"`` (the object with its defaults). Default ``"auto"``:
            :class:`Auto`, whose docstring states how it picks.
        num_chains: >= 2, so r_hat is defined (the i.i.d. draws of ``"grid"``
            and ``"svi"`` are split into as many groups).
        num_warmup: warm-up iterations of the MCMC methods (``"nuts"``,
            ``"binned"``, ``"subsample"``; the others have none).
        num_samples: draws per chain, >= 1.
        seed: an integer in [0, 2^32 - 1].
        dtype: ``"float32"``/``"float64"``; None: float64 if x64 is on.
        model_kwargs: the model's keyword options (a dict).
        log_likelihood: store pointwise log-likelihoods (for LOO/WAIC; memory
            chains x draws x N). Only a method that gives the full-data
            posterior can (``"nuts"``, ``GridQuadrature(n_bins=None)``, and
            ``"auto"``, which then picks one); the others are refused.
        headline: sites whose diagnostics decide ``ok`` (default
            ``model.headline``).
        on_fail: ``"warn"`` (DiagnosticsWarning), ``"raise"`` or ``"ignore"``.
        min_size: fewest data points (per ensemble for a grouped model), >= 2.
        ess_factor: N_eff / N in (0, 1]; the log-likelihood is multiplied by it,
            so correlated data (e.g. particles of one finite ensemble sharing its
            fluctuations; :func:`superstat.inference.ensemble_ess_factor`) do not
            make the posterior over-confident. ``"nuts"``/``"binned"``/``"grid"``/
            ``"auto"`` only.

    ``Fit.info["method"]`` is the method that ran and ``Fit.info["settings"]``
    its object; with ``"auto"``, ``Fit.info["rule"]`` says why it was chosen.

    Example:
        >>> import numpy as np, superstat
        >>> from superstat.models import beck_marginal
        >>> superstat.enable_x64()
        >>> v = np.random.default_rng(0).standard_t(3, 5000) / np.sqrt(3)
        >>> res = fit(beck_marginal, v, seed=1)   # doctest: +SKIP
        >>> res.summary["n"].hdi95                # doctest: +SKIP
    """
    requested, cfg, problem, headline, dt, x = _prepare(
        model, data, method=method, num_chains=num_chains, num_warmup=num_warmup,
        num_samples=num_samples, seed=seed, dtype=dtype, model_kwargs=model_kwargs,
        log_likelihood=log_likelihood, headline=headline, on_fail=on_fail, min_size=min_size,
        ess_factor=ess_factor)
    kw = problem.kw
    if dt == jnp.float32 and x.size > FLOAT32_MAX_N and isinstance(cfg, (FullNUTS, SubsampleHMC)):
        warnings.warn(
            f"float32 NUTS on {x.size} points: the summed log-likelihood loses the "
            "precision NUTS needs and the step size collapses; call "
            "superstat.enable_x64() and use dtype='float64'",
            PrecisionWarning,
            stacklevel=2,
        )

    t0 = time.perf_counter()
    info = {
        "method": cfg.name,
        "dtype": str(dt),
        "n_data": problem.n_points,
        "num_chains": num_chains,
        "ess_factor": float(ess_factor),
        "settings": cfg,
    }
    if isinstance(requested, Auto):
        info["rule"] = requested.choose(problem)[1]
    run = cfg.run(problem, jax.random.PRNGKey(seed), num_chains=num_chains,
                  num_warmup=num_warmup, num_samples=num_samples)
    info.update(run.info)
    samples = {k: np.asarray(v) for k, v in run.samples.items()}
    info["runtime_s"] = time.perf_counter() - t0
    info["n_divergent"] = run.n_divergent

    ll = None
    if log_likelihood:
        flat = {k: v.reshape((-1,) + v.shape[2:]) for k, v in samples.items()}
        lld = _log_likelihood(model, flat, problem.obs, **kw)  # unweighted pointwise terms
        ll = {k: np.asarray(v).reshape((num_chains, num_samples, -1)) for k, v in lld.items()}
    summary = summarize(_scalar_sites(samples))
    problems = check_diagnostics(
        summary, headline, n_divergent=run.n_divergent, mcmc=run.mcmc, on_fail=on_fail,
        extra=run.problems,
    )
    return Fit(samples, summary, not problems, problems, info, log_likelihood=ll,
               attrs={"method": info["method"], "dtype": str(dt)})


def check_fit(model, data, *, method="auto", **options):
    """Every check of :func:`fit` on these arguments, with nothing compiled or run.

    Raises the ``ValueError`` that :func:`fit` would raise (bad values, a method the
    model or the data cannot serve, an option the method does not take) and returns
    the method object that would run. A caller that fits several models (one data
    set each) checks them all first, so a method accepted by the first model and
    refused by a later one is refused before the first fit runs. ``options``: the
    other keyword arguments of :func:`fit`.

    Example::

        >>> import numpy as np
        >>> from superstat.models import beck_marginal
        >>> check_fit(beck_marginal, np.linspace(-3, 3, 500), method="nuts").name
        'nuts'
    """
    unknown = sorted(set(options) - set(_FIT_OPTIONS))
    if unknown:
        raise ValueError(f"check_fit got unknown option(s) {unknown}; fit takes {_FIT_OPTIONS}")
    return _prepare(model, data, method=method, **{**_FIT_DEFAULTS, **options})[1]


_FIT_DEFAULTS = dict(num_chains=2, num_warmup=500, num_samples=1000, seed=0, dtype=None,
                     model_kwargs=None, log_likelihood=False, headline=None, on_fail="warn",
                     min_size=10, ess_factor=1.0)
_FIT_OPTIONS = tuple(_FIT_DEFAULTS)


def _prepare(model, data, *, method, num_chains, num_warmup, num_samples, seed, dtype,
             model_kwargs, log_likelihood, headline, on_fail, min_size, ess_factor):
    """The checks of :func:`fit` (nothing compiled): ``(requested, cfg, problem, headline,
    dtype, x)``."""
    requested = resolve_method(method)
    check_int("num_chains", num_chains, 2, None)
    check_int("num_warmup", num_warmup, 1, None)
    check_int("num_samples", num_samples, 1, None)
    check_int("seed", seed, 0, SEED_MAX)
    check_int("min_size", min_size, 2, None)
    check_choice("on_fail", on_fail, ("warn", "raise", "ignore"))
    if not isinstance(log_likelihood, (bool, np.bool_)):
        raise ValueError(f"log_likelihood must be True or False, got {log_likelihood!r}")
    check_range("ess_factor", ess_factor, 0.0, 1.0, lo_open=True)
    if model_kwargs is not None and not isinstance(model_kwargs, dict):
        raise ValueError(f"model_kwargs must be a dict or None, got {model_kwargs!r}")
    kw = dict(model_kwargs or {})
    if dtype is None:
        dtype = "float64" if jax.config.read("jax_enable_x64") else "float32"
    dt = resolve_dtype(dtype)
    if isinstance(headline, str):
        headline = (headline,)
    headline = tuple(headline or getattr(model, "headline", ()))

    support = getattr(model, "support", "real")
    check_choice("model.support", support, ("real", "positive", "tail"))
    grouped = bool(getattr(model, "grouped", False))
    x = _check_data(model, data, support, grouped, min_size)
    _check_support(x, support, kw, grouped)
    probe = _probe(model, x, kw, grouped)
    _check_headline(headline, probe["sites"])
    quadrature, data_forms = model_traits(model)
    problem = Problem(
        model=model, x=x, obs=jnp.asarray(x, dtype=dt), dtype=dt, support=support,
        grouped=grouped, n_points=int(np.sum(np.isfinite(x))), kw=kw,
        ess_factor=float(ess_factor), log_likelihood=bool(log_likelihood), dims=probe["dims"],
        pointwise=probe["pointwise"], quadrature=quadrature, data_forms=data_forms,
    )
    cfg = requested.resolve(problem)
    cfg.validate(problem)
    return requested, cfg, problem, headline, dt, x
