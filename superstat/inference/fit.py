"""Run a numpyro model on data and return its draws, diagnostics and arviz InferenceData.

One entry point, :func:`fit`, with four speed-accuracy settings (their measured
cost and bias are in ``benchmarks/inference.md``):

- ``"nuts"``: NUTS on the full data (exact likelihood), cost O(N) per gradient;
- ``"binned"``: NUTS on a histogram likelihood (:class:`models.Binned`), cost
  O(n_bins) per gradient after one O(N) binning pass;
- ``"svi"``: variational inference with a multivariate-normal guide in the
  unconstrained space; cheap, approximate (no r_hat: the draws are iid from
  the guide);
- ``"subsample"``: energy-conserving subsampling HMC (HMCECS, Dang et al.
  2019) with a Taylor-expansion control variate around the MAP, each step
  touching ``subsample_size`` points;
- ``"grid"``: the posterior by quadrature on a grid of nodes
  (:mod:`superstat.inference.grid`), for models of up to three parameters:
  deterministic, no warm-up, binned likelihood for large data.

Precision. With float32, the potential energy of 10^5..10^6 points is a sum
whose rounding error (~1e-7 relative, times a potential of order N) exceeds the
energy differences NUTS needs, and the step size collapses (on this project's
machine: no 400 iterations in 400 s at N = 10^6, against about 20 s in
float64). ``dtype=None`` therefore means float64 whenever JAX's 64-bit mode is
on (call :func:`superstat.enable_x64` first), and a :class:`PrecisionWarning`
is emitted when float32 is used with more than ``FLOAT32_MAX_N`` points.

At least two chains are always run, so r_hat is defined.
"""

from __future__ import annotations

import functools
import time
import warnings

import jax
import jax.numpy as jnp
import numpy as np
import numpyro
from numpyro import handlers
from numpyro.infer import HMCECS, MCMC, NUTS, SVI, Predictive, Trace_ELBO
from numpyro.infer import log_likelihood as _log_likelihood
from numpyro.infer.autoguide import AutoDelta, AutoMultivariateNormal

from superstat._precision import resolve_dtype
from superstat._validation import check_choice, check_int, check_range
from superstat.inference._arviz import posterior_array, to_idata
from superstat.inference._data import check_sample
from superstat.inference.diagnostics import check_diagnostics, summarize
from superstat.inference.methods import (
    Auto,
    resolve_method,
)
from superstat.models.observations import Subsample, Weighted, make_binned, make_binned_ensembles

__all__ = ["fit", "Fit", "METHODS", "PrecisionWarning", "FLOAT32_MAX_N"]

METHODS = ("nuts", "binned", "svi", "subsample", "grid", "auto")
FLOAT32_MAX_N = 100_000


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


def _split_kwargs(kw: dict):
    """Model options that fix code paths (str, int, bool, dict, None) vs traced numbers."""
    static, dynamic = {}, {}
    for k, v in kw.items():
        if isinstance(v, (str, bool, int, dict, tuple, type(None))) and not isinstance(v, float):
            static[k] = v
        else:
            dynamic[k] = jnp.asarray(v)
    return static, dynamic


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


def _nuts_sampler(model, static, cfg, num_warmup, num_samples, num_chains):
    """A fresh NUTS sampler for (model, options); ``cfg`` a FullNUTS or BinnedNUTS.

    A fresh object per fit: reusing one across fits of different data was
    measured to save no compilation here, and sharing a sampler's state between
    fits is a risk (a calibration test failed only when run after others that
    shared its sampler).
    """
    bound = functools.partial(model, **static) if static else model
    return MCMC(
        NUTS(bound, target_accept_prob=cfg.target_accept),
        num_warmup=num_warmup,
        num_samples=num_samples,
        num_chains=num_chains,
        chain_method=cfg.chain_method,
        progress_bar=False,
    )


def _scalar_sites(samples: dict) -> dict:
    return {k: v for k, v in samples.items() if np.ndim(v) == 2}


def _check_headline(model, x, kw, headline, grouped):
    """Unknown headline sites are an error (a typo would switch the diagnostics off)."""
    if not headline:
        return
    small = x[:, : min(x.shape[1], 16)] if grouped else x[: min(x.size, 16)]
    sites = set()

    def probe(xs):  # traced abstractly (make_jaxpr): the site names, nothing compiled
        tr = handlers.trace(handlers.seed(model, 0)).get_trace(xs, **kw)
        sites.update(k for k, v in tr.items() if v["type"] in ("sample", "deterministic"))
        return jnp.zeros(())

    jax.make_jaxpr(probe)(jnp.asarray(small))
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
    method="nuts",
    num_chains: int = 2,
    num_warmup: int = 500,
    num_samples: int = 1000,
    seed: int = 0,
    dtype=None,
    chain_method: str | None = None,
    model_kwargs: dict | None = None,
    log_likelihood: bool = False,
    n_bins: int | None = None,
    subsample_size: int | None = None,
    svi_steps: int | None = None,
    svi_lr: float | None = None,
    target_accept: float | None = None,
    headline=None,
    on_fail: str = "warn",
    min_size: int = 10,
    ess_factor: float = 1.0,
) -> Fit:
    """Posterior of ``model`` given ``data`` (a 1-D array of observations).

    Args:
        model: a function from :mod:`models` (first argument the data).
        data: the observations, validated here (NaN, inf, empty, constant and
            too-small samples raise ValueError before anything is compiled).
        method: a method object of :mod:`superstat.inference.methods`
            (``FullNUTS``, ``BinnedNUTS``, ``GaussianSVI``, ``SubsampleHMC``,
            ``GridQuadrature``, ``Auto``) or its short name ``"nuts"``,
            ``"binned"``, ``"svi"``, ``"subsample"``, ``"grid"``, ``"auto"``
            (defaults). ``Auto``: binned from
            ``AUTO_BINNED_MIN_N`` points on, full NUTS below; models with
            ``support="tail"`` always full NUTS unless grouped. Grouped models
            (``model.grouped``, data of shape ``(ensembles, points)``) take
            full or binned NUTS.
        num_chains: >= 2, so r_hat is defined.
        dtype: ``"float32"``/``"float64"``; None: float64 if x64 is on.
        chain_method, n_bins, subsample_size, svi_steps, svi_lr, target_accept:
            shortcuts for the fields of the method named by a string (an option
            the method does not take raises ``ValueError``).
        log_likelihood: store pointwise log-likelihoods (for LOO/WAIC;
            ``"nuts"`` only; memory chains x draws x N).
        headline: sites whose diagnostics decide ``ok`` (default
            ``model.headline``).
        on_fail: ``"warn"`` (DiagnosticsWarning), ``"raise"`` or ``"ignore"``.
        ess_factor: N_eff / N in (0, 1]; the log-likelihood is multiplied by it,
            so correlated data (e.g. particles of one finite ensemble sharing its
            fluctuations; :func:`superstat.inference.ensemble_ess_factor`) do not
            make the posterior over-confident. ``"nuts"``/``"binned"``/``"grid"`` only.

    Example:
        >>> import numpy as np, superstat
        >>> from superstat.models import beck_marginal
        >>> superstat.enable_x64()
        >>> v = np.random.default_rng(0).standard_t(3, 5000) / np.sqrt(3)
        >>> res = fit(beck_marginal, v, seed=1)   # doctest: +SKIP
        >>> res.summary["n"].hdi95                # doctest: +SKIP
    """
    cfg = resolve_method(
        method, n_bins=n_bins, subsample_size=subsample_size, svi_steps=svi_steps,
        svi_lr=svi_lr, target_accept=target_accept, chain_method=chain_method,
    )
    check_int("num_chains", num_chains, 2, None)
    check_int("num_warmup", num_warmup, 1, None)
    check_int("num_samples", num_samples, 1, None)
    check_choice("on_fail", on_fail, ("warn", "raise", "ignore"))
    support = getattr(model, "support", "real")
    grouped = bool(getattr(model, "grouped", False))
    if grouped:
        x = _check_grouped("data", data, support, min_size)
    else:
        x = check_sample("data", data, min_size=min_size, support=support)
    n_points = int(np.sum(np.isfinite(x)))
    if isinstance(cfg, Auto):
        cfg = cfg.choose(n_points, binnable=grouped or support != "tail")
    method = cfg.name
    if grouped and method not in ("nuts", "binned"):
        raise ValueError(f"method={method!r}: a grouped model takes 'nuts' or 'binned'")
    if dtype is None:
        dtype = "float64" if jax.config.read("jax_enable_x64") else "float32"
    dt = resolve_dtype(dtype)
    if dt == jnp.float32 and x.size > FLOAT32_MAX_N and method in ("nuts", "subsample"):
        warnings.warn(
            f"float32 NUTS on {x.size} points: the summed log-likelihood loses the "
            "precision NUTS needs and the step size collapses; call "
            "superstat.enable_x64() and use dtype='float64'",
            PrecisionWarning,
            stacklevel=2,
        )
    if method == "binned" and support == "tail" and not grouped:
        raise ValueError("method='binned' needs a model over the whole range, not a tail model")
    if method == "subsample" and cfg.size >= x.size:
        raise ValueError(f"subsample size={cfg.size} must be < the data size {x.size}")
    check_range("ess_factor", ess_factor, 0.0, 1.0, lo_open=True)
    if ess_factor != 1.0 and method not in ("nuts", "binned", "grid"):
        raise ValueError("ess_factor needs method='nuts', 'binned' or 'grid'")
    kw = dict(model_kwargs or {})
    headline = tuple(headline or getattr(model, "headline", ()))
    if grouped and method == "binned" and support == "tail" and "xmin" not in kw:
        raise ValueError("a grouped tail model needs model_kwargs={'xmin': ...}")
    _check_headline(model, x, kw, headline, grouped)
    key = jax.random.PRNGKey(seed)
    k_run, k_post = jax.random.split(key)
    xj = jnp.asarray(x, dtype=dt)

    t0 = time.perf_counter()
    info = {
        "method": method,
        "dtype": str(dt),
        "n_data": n_points,
        "num_chains": num_chains,
        "ess_factor": float(ess_factor),
        "settings": cfg,
    }
    if method in ("nuts", "binned"):
        if method == "binned" and grouped:
            obs = make_binned_ensembles(
                x, n_bins=cfg.n_bins, support=support, xmin=kw.get("xmin"), dtype=dt
            )
        elif method == "binned":
            obs = make_binned(x, n_bins=cfg.n_bins, support=support, dtype=dt)
        else:
            obs = xj
        if ess_factor != 1.0:
            obs = Weighted(obs, jnp.asarray(ess_factor, dt))
        static, dynamic = _split_kwargs(kw)
        mcmc = _nuts_sampler(model, static, cfg, num_warmup, num_samples, num_chains)
        mcmc.run(k_run, obs, extra_fields=("diverging",), **dynamic)
        samples = mcmc.get_samples(group_by_chain=True)
        n_div = int(np.sum(np.asarray(mcmc.get_extra_fields()["diverging"])))
        info["step_size"] = float(np.mean(np.asarray(mcmc.last_state.adapt_state.step_size)))
        is_mcmc = True
    elif method == "grid":
        from superstat.inference.grid import grid_posterior

        if cfg.n_bins is not None and support != "tail":
            obs = make_binned(x, n_bins=cfg.n_bins, support=support, dtype=dt)
        else:
            obs = xj
        if ess_factor != 1.0:
            obs = Weighted(obs, jnp.asarray(ess_factor, dt))
        samples, ginfo = grid_posterior(model, obs, kw, key=k_run, num_chains=num_chains,
                                        num_samples=num_samples, points=cfg.points, span=cfg.span)
        info.update(ginfo)
        n_div = 0
        is_mcmc = False
    elif method == "subsample":
        k_map, k_run = jax.random.split(k_run)
        guide = AutoDelta(model)
        svi = SVI(model, guide, numpyro.optim.Adam(cfg.svi_lr), Trace_ELBO())
        sub = Subsample(xj, int(cfg.size))
        res = svi.run(k_map, cfg.svi_steps, sub, progress_bar=False, **kw)
        ref = guide.median(res.params)
        kernel = HMCECS(
            NUTS(model, target_accept_prob=cfg.target_accept),
            num_blocks=max(1, min(100, cfg.size // 10)),
            proxy=HMCECS.taylor_proxy(ref),
        )
        mcmc = MCMC(
            kernel,
            num_warmup=num_warmup,
            num_samples=num_samples,
            num_chains=num_chains,
            chain_method="sequential" if cfg.chain_method == "vectorized" else cfg.chain_method,
            progress_bar=False,
        )
        mcmc.run(k_run, sub, **kw)
        samples = mcmc.get_samples(group_by_chain=True)
        n_div = 0
        is_mcmc = True
    else:  # svi
        guide = AutoMultivariateNormal(model)
        svi = SVI(model, guide, numpyro.optim.Adam(cfg.lr), Trace_ELBO())
        res = svi.run(k_run, cfg.steps, xj, progress_bar=False, **kw)
        latent = guide.sample_posterior(
            k_post, res.params, sample_shape=(num_chains * num_samples,)
        )
        tr = handlers.trace(handlers.seed(model, 0)).get_trace(xj, **kw)
        dets = [k for k, s in tr.items() if s["type"] == "deterministic"]
        extra = Predictive(model, posterior_samples=latent, return_sites=dets)(k_post, xj, **kw)
        flat = {**latent, **extra}
        samples = {
            k: np.asarray(v).reshape((num_chains, num_samples) + np.shape(v)[1:])
            for k, v in flat.items()
        }
        info["final_loss"] = float(res.losses[-1])
        n_div = 0
        is_mcmc = False
    samples = {k: np.asarray(v) for k, v in samples.items()}
    info["runtime_s"] = time.perf_counter() - t0
    info["n_divergent"] = n_div

    ll = None
    if log_likelihood:
        if method != "nuts":
            raise ValueError("log_likelihood=True needs method='nuts' (pointwise terms)")
        flat = {k: v.reshape((-1,) + v.shape[2:]) for k, v in samples.items()}
        lld = _log_likelihood(model, flat, xj, **kw)  # unweighted pointwise terms
        ll = {k: np.asarray(v).reshape((num_chains, num_samples, -1)) for k, v in lld.items()}
    summary = summarize(_scalar_sites(samples))
    problems = check_diagnostics(
        summary, headline, n_divergent=n_div, mcmc=is_mcmc, on_fail=on_fail
    )
    return Fit(samples, summary, not problems, problems, info, log_likelihood=ll,
               attrs={"method": method, "dtype": str(dt)})
