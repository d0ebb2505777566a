"""Inference methods as small objects, one per method, each able to run itself.

:func:`superstat.inference.fit` takes ``method=`` either as one of these
objects or as its short name (``"nuts"``, ``"binned"``, ``"svi"``,
``"subsample"``, ``"grid"``, ``"auto"``), which means the object with its
defaults. The options of a method are the fields of its object, and nothing
else: each object holds exactly the options its method uses and checks them
when it is made, so an option of another method cannot be passed::

    >>> from superstat.inference.methods import BinnedNUTS
    >>> BinnedNUTS(n_bins=400).n_bins
    400
    >>> BinnedNUTS(n_bins=1)
    Traceback (most recent call last):
    ...
    ValueError: n_bins must be an integer >= 2, got 1

Each object answers three questions about one fit (a :class:`Problem`: the
validated data, the model, the options of ``fit``):

- ``resolve(problem)``: the concrete method to run (itself, except for
  :class:`Auto`, which picks one by the rule in its docstring);
- ``validate(problem)``: raise ``ValueError`` for every option combination it
  cannot serve (a grouped model, pointwise log-likelihoods, ``ess_factor``,
  too many parameters, ...), before anything is compiled;
- ``run(problem, key, ...)``: the draws, as a :class:`Run`.

The measured cost and accuracy of each are in ``benchmarks/inference.md``.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from superstat._validation import check_choice, check_int, check_positive, check_range

__all__ = [
    "Method",
    "FullNUTS",
    "BinnedNUTS",
    "GaussianSVI",
    "SubsampleHMC",
    "GridQuadrature",
    "Auto",
    "Problem",
    "Run",
    "METHOD_NAMES",
    "resolve_method",
    "model_traits",
    "elbo_plateau",
    "guide_offset",
    "SVI_MAX_OFFSET",
    "SVI_CHECK_PARTICLES",
    "AUTO_BINNED_MIN_N",
    "SVI_PLATEAU_Z",
    "SVI_PLATEAU_NAT",
    "SVI_MIN_STEPS",
]

AUTO_BINNED_MIN_N = 20_000
"""``Auto`` bins the data from this many points on: the binned posterior equals
the full-data one within a small fraction of its width there
(tests/inference/test_inference_methods.py) and costs O(n_bins) per likelihood
evaluation instead of O(N)."""

SVI_PLATEAU_Z = 3.89
"""Two-sided normal quantile of the ELBO plateau test (false-alarm rate 1e-4)."""
SVI_PLATEAU_NAT = 0.05
"""A change of the mean loss below this many nats is a plateau whatever its significance:
moving a Gaussian guide by 0.3 posterior sd changes the ELBO by about 0.3^2 / 2 = 0.045 nat."""
SVI_MIN_STEPS = 200
"""Fewest SVI steps whose losses can be tested for a plateau (two windows of 20 or more)."""
SVI_MAX_OFFSET = 1.0
"""Largest accepted distance of the guide's location from the optimum of the ELBO, in
posterior sds (:func:`guide_offset`)."""
SVI_CHECK_PARTICLES = 256
"""Monte Carlo particles of the ELBO gradient in :func:`guide_offset`: its noise is about
``sqrt(d / 256) = 0.09`` sd for ``d = 2`` parameters, a tenth of :data:`SVI_MAX_OFFSET`."""

_CHAIN_METHODS = ("vectorized", "sequential", "parallel")


class Problem(NamedTuple):
    """One fit as the methods see it, fixed (and validated) before any work.

    ``x``: the data as float64 NumPy (grouped models: ``(ensembles, points)``,
    ``nan`` padding); ``obs``: the same as a JAX array of ``dtype``;
    ``n_points``: finite values; ``kw``: the model's keyword arguments;
    ``dims``: the latent dimensions in numpyro's unconstrained coordinates
    (from an abstract trace of the model); ``pointwise``: the model observes
    its data as a sample site with one term per point; ``quadrature`` and
    ``data_forms``: the model's traits (:func:`model_traits`).
    """

    model: Any
    x: np.ndarray
    obs: Any
    dtype: Any
    support: str
    grouped: bool
    n_points: int
    kw: dict
    ess_factor: float
    log_likelihood: bool
    dims: int
    pointwise: bool
    quadrature: bool
    data_forms: bool


class Run(NamedTuple):
    """What a method returns: draws by chain, divergences, whether they are MCMC draws
    (so r_hat applies), extra ``info`` for the result, and problems it found itself."""

    samples: dict
    n_divergent: int
    mcmc: bool
    info: dict
    problems: list


@functools.lru_cache(maxsize=1)
def _known_models() -> dict:
    """``model -> (quadrature, data_forms)`` for the models of :mod:`superstat.models`.

    ``quadrature``: at most three latent parameters with a smooth, single-peaked
    posterior, so :class:`GridQuadrature` serves it. ``data_forms``: the model
    passes its data through ``models.observe`` / ``observe_ensembles``, so it takes
    the binned, subsampled and weighted forms of the data.
    """
    import superstat.models as m
    from superstat.models import window_sums as w

    grid = (m.beck_marginal, m.gaussian, m.chi2_beta, m.inv_chi2_beta, m.lognormal_beta,
            m.generalised_lorentzian, m.power_law_tail, m.lorentzian_tail,
            m.small_beta_power_law, w.chi2_window_sums, w.inv_chi2_window_sums,
            w.lognormal_window_sums)
    other = (m.lorentzian_sum, m.beck_marginal_ensembles, m.chi2_beta_ensembles,
             m.lorentzian_tail_ensembles)
    return {**{f: (True, True) for f in grid}, **{f: (False, True) for f in other}}


def model_traits(model) -> tuple[bool, bool]:
    """``(quadrature, data_forms)`` of ``model``.

    The models of :mod:`superstat.models` are known (:func:`_known_models`); any
    model may declare either trait as a function attribute (``model.quadrature =
    True``: at most three latent parameters and a single-peaked posterior;
    ``model.data_forms = True``: its data go through ``superstat.models.observe``),
    which overrides. An unknown model has neither: ``Auto`` runs full NUTS on it.
    """
    q, f = _known_models().get(model, (False, False))
    return bool(getattr(model, "quadrature", q)), bool(getattr(model, "data_forms", f))


# --------------------------------------------------------------------------
# shared pieces
# --------------------------------------------------------------------------


def _check_mcmc(obj) -> None:
    check_range("target_accept", obj.target_accept, 0.0, 1.0, lo_open=True, hi_open=True)
    check_choice("chain_method", obj.chain_method, _CHAIN_METHODS)


def _split_kwargs(kw: dict):
    """Model options that fix code paths (str, int, bool, dict, None) vs traced numbers."""
    import jax.numpy as jnp

    static, dynamic = {}, {}
    for k, v in kw.items():
        if isinstance(v, (str, bool, int, dict, tuple, type(None))) and not isinstance(v, float):
            static[k] = v
        else:
            dynamic[k] = jnp.asarray(v)
    return static, dynamic


def _weighted(obs, p: Problem):
    """``obs`` with its log-likelihood scaled by ``ess_factor`` (unchanged at 1)."""
    if p.ess_factor == 1.0:
        return obs
    import jax.numpy as jnp

    from superstat.models.observations import Weighted

    return Weighted(obs, jnp.asarray(p.ess_factor, p.dtype))


def _split_key(key):
    import jax

    return jax.random.split(key)


class Method:
    """What every method object provides (see the module docstring)."""

    name = "method"
    weights = False  # takes ess_factor != 1
    grouped_ok = False  # takes grouped models, data (ensembles, points)

    def resolve(self, p: Problem) -> Method:
        return self

    def gives_pointwise(self, p: Problem) -> bool:
        """True if the run's draws are of the full-data posterior, so pointwise terms apply."""
        return False

    def validate(self, p: Problem) -> None:
        if p.grouped and not self.grouped_ok:
            raise ValueError(
                f"method={self.name!r}: a grouped model (data of shape (ensembles, points)) "
                "takes 'nuts', 'binned' or 'auto'"
            )
        if p.ess_factor != 1.0:
            if not self.weights:
                raise ValueError(
                    f"ess_factor={p.ess_factor:g} needs method 'nuts', 'binned', 'grid' or "
                    f"'auto', not {self.name!r}"
                )
            if not p.data_forms:
                raise ValueError(
                    "ess_factor != 1 needs a model whose data go through superstat.models.observe "
                    "(declare model.data_forms = True if it does)"
                )
        if p.log_likelihood:
            if not self.gives_pointwise(p):
                raise ValueError(
                    f"log_likelihood=True needs draws of the full-data posterior; {self!r} does "
                    "not give them: use 'nuts', GridQuadrature(n_bins=None) or 'auto'"
                )
            if not p.pointwise:
                raise ValueError(
                    "log_likelihood=True needs a model that observes its data as a sample site "
                    "(one term per point); this one adds its likelihood as a factor"
                )

    def run(self, p: Problem, key, *, num_chains: int, num_warmup: int,
            num_samples: int) -> Run:  # pragma: no cover - every method overrides it
        raise NotImplementedError


def _nuts_sampler(model, static, cfg, num_warmup, num_samples, num_chains):
    """A fresh NUTS sampler for (model, options); ``cfg`` a FullNUTS or BinnedNUTS.

    A fresh object per fit: reusing one across fits of different data was
    measured to save no compilation here, and sharing a sampler's state between
    fits is a risk (a calibration test failed only when run after others that
    shared its sampler).
    """
    from numpyro.infer import MCMC, NUTS

    bound = functools.partial(model, **static) if static else model
    return MCMC(
        NUTS(bound, target_accept_prob=cfg.target_accept),
        num_warmup=num_warmup,
        num_samples=num_samples,
        num_chains=num_chains,
        chain_method=cfg.chain_method,
        progress_bar=False,
    )


def _run_nuts(cfg, p: Problem, obs, key, num_chains, num_warmup, num_samples) -> Run:
    k_run, _ = _split_key(key)
    static, dynamic = _split_kwargs(p.kw)
    mcmc = _nuts_sampler(p.model, static, cfg, num_warmup, num_samples, num_chains)
    mcmc.run(k_run, _weighted(obs, p), extra_fields=("diverging",), **dynamic)
    samples = mcmc.get_samples(group_by_chain=True)
    n_div = int(np.sum(np.asarray(mcmc.get_extra_fields()["diverging"])))
    info = {"step_size": float(np.mean(np.asarray(mcmc.last_state.adapt_state.step_size)))}
    return Run(samples, n_div, True, info, [])


# --------------------------------------------------------------------------
# the methods
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class FullNUTS(Method):
    """NUTS on the full data: the exact likelihood, O(N) per gradient.

    ``chain_method``: numpyro's ``"vectorized"`` (both chains in lock-step in
    one process; fastest measured on 2 cores), ``"sequential"`` or ``"parallel"``.
    """

    target_accept: float = 0.8
    chain_method: str = "vectorized"
    name = "nuts"
    weights = True
    grouped_ok = True

    def __post_init__(self):
        _check_mcmc(self)

    def gives_pointwise(self, p):
        return True

    def run(self, p, key, *, num_chains, num_warmup, num_samples):
        return _run_nuts(self, p, p.obs, key, num_chains, num_warmup, num_samples)


@dataclass(frozen=True)
class BinnedNUTS(Method):
    """NUTS on a histogram likelihood (``models.Binned``, or ``models.EnsembleBinned``
    for a grouped model): the exact likelihood of the binned data.

    O(n_bins) per gradient after one O(N) binning pass. A model over the whole
    range (``support`` ``"real"`` or ``"positive"``), or a grouped tail model
    with ``model_kwargs={"xmin": ...}``.
    """

    n_bins: int = 200
    target_accept: float = 0.8
    chain_method: str = "vectorized"
    name = "binned"
    weights = True
    grouped_ok = True

    def __post_init__(self):
        check_int("n_bins", self.n_bins, 2, None)
        _check_mcmc(self)

    def validate(self, p):
        super().validate(p)
        if not p.data_forms:
            raise ValueError(
                "method='binned' needs a model whose data go through superstat.models.observe "
                "(declare model.data_forms = True if it does)"
            )
        if p.support == "tail" and not p.grouped:
            raise ValueError(
                "method='binned' needs a model over the whole range, not a tail model"
            )
        if p.grouped and p.support == "tail" and "xmin" not in p.kw:
            raise ValueError("a grouped tail model needs model_kwargs={'xmin': ...}")

    def observations(self, p):
        from superstat.models.observations import make_binned, make_binned_ensembles

        if p.grouped:
            return make_binned_ensembles(p.x, n_bins=self.n_bins, support=p.support,
                                         xmin=p.kw.get("xmin"), dtype=p.dtype)
        return make_binned(p.x, n_bins=self.n_bins, support=p.support, dtype=p.dtype)

    def run(self, p, key, *, num_chains, num_warmup, num_samples):
        return _run_nuts(self, p, self.observations(p), key, num_chains, num_warmup,
                         num_samples)


def elbo_plateau(losses) -> str | None:
    """``None`` if the SVI losses end on a plateau, else the problem, in words.

    The last fifth of the ``S`` losses is split into two windows of ``W = S // 10``
    steps, A then B. On a plateau (Adam's iterate jittering about the optimum at a
    fixed learning rate) the mean loss is the same in both, so ``d = mean(A) -
    mean(B)`` over its standard error ``se = sqrt(var(A)/ESS(A) + var(B)/ESS(B))``
    (ESS: the bulk effective size of each window, for autocorrelated losses) is
    about standard normal; ``|d| > SVI_PLATEAU_Z se`` happens by chance with
    probability 1e-4. A run is flagged when ``|d|`` is both that significant and
    above :data:`SVI_PLATEAU_NAT` (a still-falling loss: the guide still moves;
    a rising one: the learning rate is too large). Non-finite losses and fewer
    than :data:`SVI_MIN_STEPS` steps are flagged too.
    """
    from superstat.inference._arviz import ess

    loss = np.asarray(losses, np.float64).ravel()
    s = loss.size
    if not np.all(np.isfinite(loss[-max(1, s // 5):])):
        return "svi: the loss is not finite at the end of the run"
    w = s // 10
    if s < SVI_MIN_STEPS:
        return (f"svi: {s} steps are too few to test the loss for a plateau "
                f"(need >= {SVI_MIN_STEPS})")
    a, b = loss[s - 2 * w: s - w], loss[s - w:]
    d = float(np.mean(a) - np.mean(b))
    var = 0.0
    for win in (a, b):
        e = ess(win[None, :])
        var += float(np.var(win, ddof=1)) / max(e if np.isfinite(e) else 1.0, 1.0)
    se = float(np.sqrt(var))
    if abs(d) > max(SVI_PLATEAU_Z * se, SVI_PLATEAU_NAT):
        trend = "still falls" if d > 0 else "rises"
        return (f"svi: not converged: the mean loss {trend} by {abs(d):.3g} nat between the "
                f"last two tenths of the {s} steps ({abs(d) / max(se, 1e-300):.1f} standard "
                "errors); raise steps or lower lr")
    return None


def guide_offset(model, guide, params, obs, kw, key) -> float:
    r"""Distance of a multivariate-normal guide's location from the ELBO's optimum, in sds.

    With ``g`` the gradient of the negative ELBO with respect to the guide's
    location (:data:`SVI_CHECK_PARTICLES` reparameterised particles) and ``L`` the
    guide's scale (Cholesky factor), the offset is :math:`\|L^T g\|`. For a
    Gaussian posterior of covariance :math:`\Sigma` the negative ELBO is
    :math:`\tfrac12 (m - \mu)^T \Sigma^{-1} (m - \mu)` plus terms free of the
    location ``m``, so :math:`g = \Sigma^{-1}(m - \mu)`, and where the guide has
    found the posterior's covariance (:math:`L L^T = \Sigma`) the offset is the
    Mahalanobis distance :math:`\sqrt{(m - \mu)^T \Sigma^{-1} (m - \mu)}` of the
    location from the optimum: how many posterior sds it still has to move.
    """
    import jax
    import jax.numpy as jnp
    from numpyro.infer import Trace_ELBO

    elbo = Trace_ELBO(num_particles=SVI_CHECK_PARTICLES)

    def loss(loc):
        return elbo.loss(key, {**params, "auto_loc": loc}, model, guide, obs, **kw)

    g = jax.jit(jax.grad(loss))(params["auto_loc"])  # one compiled call, not op by op
    return float(jnp.linalg.norm(params["auto_scale_tril"].T @ g))


@dataclass(frozen=True)
class GaussianSVI(Method):
    """Variational inference, multivariate-normal guide in the unconstrained space.

    Approximate (its draws are i.i.d. from the guide: no r_hat), and not the
    full-data posterior, so ``log_likelihood=True`` is refused. Convergence is
    tested twice, on the losses (:func:`elbo_plateau`) and on the gradient of the
    ELBO at the end (:func:`guide_offset` at most :data:`SVI_MAX_OFFSET` posterior
    sd, in ``Fit.info["guide_offset_sd"]``); a run that fails either has
    ``Fit.ok`` False and says so in ``Fit.problems``.
    """

    steps: int = 3000
    lr: float = 0.01
    name = "svi"

    def __post_init__(self):
        check_int("steps", self.steps, 1, None)
        check_positive("lr", self.lr)

    def run(self, p, key, *, num_chains, num_warmup, num_samples):
        import jax
        import jax.numpy as jnp
        import numpyro
        from numpyro import handlers
        from numpyro.infer import SVI, Predictive, Trace_ELBO
        from numpyro.infer.autoguide import AutoMultivariateNormal

        k_run, k_post = _split_key(key)
        model, xj, kw = p.model, p.obs, p.kw
        guide = AutoMultivariateNormal(model)
        svi = SVI(model, guide, numpyro.optim.Adam(self.lr), Trace_ELBO())
        res = svi.run(k_run, self.steps, xj, progress_bar=False, **kw)
        latent = guide.sample_posterior(
            k_post, res.params, sample_shape=(num_chains * num_samples,)
        )
        dets = []

        def names(xs):  # traced abstractly: the deterministic sites, nothing compiled
            tr = handlers.trace(handlers.seed(model, 0)).get_trace(xs, **kw)
            dets.extend(k for k, s in tr.items() if s["type"] == "deterministic")
            return jnp.zeros(())

        jax.make_jaxpr(names)(xj)
        extra = Predictive(model, posterior_samples=latent, return_sites=dets)(k_post, xj, **kw)
        flat = {**latent, **extra}
        samples = {
            k: np.asarray(v).reshape((num_chains, num_samples) + np.shape(v)[1:])
            for k, v in flat.items()
        }
        problems = [q for q in (elbo_plateau(res.losses),) if q]
        k_check = jax.random.fold_in(k_post, 1)
        offset = guide_offset(model, guide, res.params, xj, kw, k_check)
        if not offset <= SVI_MAX_OFFSET:
            problems.append(
                f"svi: not converged: the guide's location is {offset:.3g} posterior sd from the "
                f"optimum of the ELBO (at most {SVI_MAX_OFFSET:g} accepted); raise steps or "
                "lower lr"
            )
        info = {"final_loss": float(res.losses[-1]), "guide_offset_sd": offset}
        return Run(samples, 0, False, info, problems)


@dataclass(frozen=True)
class SubsampleHMC(Method):
    """Energy-conserving subsampling HMC (HMCECS) with a Taylor control variate around the MAP.

    ``size`` points per step (fewer than the data); the MAP comes from
    ``svi_steps`` Adam steps at ``svi_lr``. Its chains target a perturbed
    posterior, so ``log_likelihood=True`` and ``ess_factor`` are refused.
    """

    size: int = 1000
    svi_steps: int = 3000
    svi_lr: float = 0.01
    target_accept: float = 0.8
    chain_method: str = "sequential"
    name = "subsample"

    def __post_init__(self):
        check_int("size", self.size, 1, None)
        check_int("svi_steps", self.svi_steps, 1, None)
        check_positive("svi_lr", self.svi_lr)
        _check_mcmc(self)
        if self.chain_method == "vectorized":
            raise ValueError("chain_method='vectorized' is not available for HMCECS: "
                             "use 'sequential' or 'parallel'")

    def validate(self, p):
        super().validate(p)
        if not p.data_forms:
            raise ValueError(
                "method='subsample' needs a model whose data go through superstat.models.observe "
                "(declare model.data_forms = True if it does)"
            )
        if self.size >= p.x.size:
            raise ValueError(f"subsample size={self.size} must be < the data size {p.x.size}")

    def run(self, p, key, *, num_chains, num_warmup, num_samples):
        import jax
        import numpyro
        from numpyro.infer import HMCECS, MCMC, NUTS, SVI, Trace_ELBO
        from numpyro.infer.autoguide import AutoDelta

        from superstat.models.observations import Subsample

        k_run, _ = _split_key(key)
        k_map, k_run = jax.random.split(k_run)
        model, kw = p.model, p.kw
        guide = AutoDelta(model)
        svi = SVI(model, guide, numpyro.optim.Adam(self.svi_lr), Trace_ELBO())
        sub = Subsample(p.obs, int(self.size))
        res = svi.run(k_map, self.svi_steps, sub, progress_bar=False, **kw)
        ref = guide.median(res.params)
        kernel = HMCECS(
            NUTS(model, target_accept_prob=self.target_accept),
            num_blocks=max(1, min(100, self.size // 10)),
            proxy=HMCECS.taylor_proxy(ref),
        )
        mcmc = MCMC(kernel, num_warmup=num_warmup, num_samples=num_samples,
                    num_chains=num_chains, chain_method=self.chain_method, progress_bar=False)
        mcmc.run(k_run, sub, **kw)
        return Run(mcmc.get_samples(group_by_chain=True), 0, True, {}, [])


@dataclass(frozen=True)
class GridQuadrature(Method):
    """The posterior on a grid of nodes (:mod:`superstat.inference.grid`): models of <= 3
    parameters.

    Deterministic: the mode and Hessian by Newton's method, then the exact
    (binned, for ``n_bins`` not None and a whole-range model) log posterior on
    ``points`` nodes per axis over ``span`` Laplace sds, widened while the
    grid's faces hold mass; i.i.d. draws from the gridded density. No warm-up,
    no chains to mix; its log evidence is in ``Fit.info["log_evidence"]``.
    ``points=None``: 401, 81, 41 nodes per axis in 1, 2, 3 dimensions. With
    ``n_bins=None`` (or a tail model) the posterior is that of the full data and
    pointwise log-likelihoods are available. ``fallback``: a method run instead
    when the grid cannot hold the posterior (no mode found, mass on the grid's
    faces), noted in ``Fit.info["fallback"]``; None: such a fit raises
    :class:`superstat.inference.grid.GridError`.
    """

    n_bins: int | None = 200
    points: int | None = None
    span: float = 7.0
    fallback: Method | None = None
    name = "grid"
    weights = True

    def __post_init__(self):
        if self.n_bins is not None:
            check_int("n_bins", self.n_bins, 2, None)
        if self.points is not None:
            check_int("points", self.points, 3, 2001)
        check_range("span", self.span, 2.0, 50.0)
        fb = self.fallback
        if fb is not None and (not isinstance(fb, Method)
                               or isinstance(fb, (Auto, GridQuadrature))):
            raise ValueError(
                f"fallback must be None or a method object other than Auto and GridQuadrature, "
                f"got {self.fallback!r}"
            )

    def _binned(self, p) -> bool:
        return self.n_bins is not None and p.support != "tail"

    def gives_pointwise(self, p):
        return not self._binned(p)

    def validate(self, p):
        from superstat.inference.grid import MAX_DIMS

        super().validate(p)
        if not 1 <= p.dims <= MAX_DIMS:
            raise ValueError(
                f"method='grid' takes models with at most {MAX_DIMS} latent dimensions; this one "
                f"has {p.dims}; use 'nuts' or 'binned'"
            )
        if self._binned(p) and not p.data_forms:
            raise ValueError(
                "GridQuadrature(n_bins=...) needs a model whose data go through "
                "superstat.models.observe; use GridQuadrature(n_bins=None) or declare "
                "model.data_forms = True"
            )
        if self.fallback is not None:
            self.fallback.validate(p)

    def run(self, p, key, *, num_chains, num_warmup, num_samples):
        from superstat.inference.grid import GridError, grid_posterior
        from superstat.models.observations import make_binned

        k_run, _ = _split_key(key)
        if self._binned(p):
            obs = make_binned(p.x, n_bins=self.n_bins, support=p.support, dtype=p.dtype)
        else:
            obs = p.obs
        try:
            samples, info = grid_posterior(p.model, _weighted(obs, p), p.kw, key=k_run,
                                           num_chains=num_chains, num_samples=num_samples,
                                           points=self.points, span=self.span)
        except GridError as exc:
            if self.fallback is None:
                raise
            r = self.fallback.run(p, key, num_chains=num_chains, num_warmup=num_warmup,
                                  num_samples=num_samples)
            info = {**r.info, "method": self.fallback.name, "settings": self.fallback,
                    "fallback": f"grid quadrature failed ({exc}); ran {self.fallback!r}"}
            return r._replace(info=info)
        return Run(samples, 0, False, info, [])


@dataclass(frozen=True)
class Auto(Method):
    """The cheapest method that gives the full-data posterior for the model and the data.

    The rule, for ``N`` finite data points (``min_n`` = :data:`AUTO_BINNED_MIN_N`):

    1. a grouped model (data ``(ensembles, points)``): :class:`BinnedNUTS` from
       ``min_n`` points on (a whole-range model, or a tail model given ``xmin``),
       :class:`FullNUTS` below;
    2. a model that quadrature serves (:func:`model_traits`: a model of
       :mod:`superstat.models` with at most three parameters, or one that
       declares ``quadrature = True``; at most 3 latent dimensions):
       :class:`GridQuadrature`, on the binned likelihood (``n_bins``) from
       ``min_n`` points on for a whole-range model, on the full data below, for
       a tail model, and whenever pointwise log-likelihoods are asked for; if
       the grid cannot hold the posterior, full NUTS runs instead
       (``fallback``);
    3. a model with a binned form (``data_forms``, whole range), ``N >= min_n``
       and no pointwise log-likelihoods asked for: :class:`BinnedNUTS`;
    4. otherwise :class:`FullNUTS`.

    The binned likelihood is the exact likelihood of the data coarsened to
    ``n_bins`` bins; from ``min_n`` points on its posterior equals the full-data
    one within a small fraction of its width (tests/inference/test_inference_methods.py).
    ``grid=False`` leaves rule 2 out.
    """

    n_bins: int = 200
    min_n: int = AUTO_BINNED_MIN_N
    grid: bool = True
    target_accept: float = 0.8
    chain_method: str = "vectorized"
    name = "auto"
    weights = True
    grouped_ok = True

    def __post_init__(self):
        check_int("n_bins", self.n_bins, 2, None)
        check_int("min_n", self.min_n, 1, None)
        if not isinstance(self.grid, bool):
            raise ValueError(f"grid must be True or False, got {self.grid!r}")
        _check_mcmc(self)

    def choose(self, p: Problem) -> tuple[Method, str]:
        """``(method, reason)``: the concrete method for ``p`` and the rule that chose it."""
        from superstat.inference.grid import MAX_DIMS

        nuts = FullNUTS(self.target_accept, self.chain_method)
        binned = BinnedNUTS(self.n_bins, self.target_accept, self.chain_method)
        big = p.n_points >= self.min_n
        if p.grouped:
            if big and p.data_forms and (p.support != "tail" or "xmin" in p.kw):
                return binned, f"grouped model, {p.n_points} >= {self.min_n} points: binned"
            return nuts, "grouped model: full NUTS"
        whole = p.support != "tail"
        bin_it = big and whole and p.data_forms and not p.log_likelihood
        if self.grid and p.quadrature and 1 <= p.dims <= MAX_DIMS:
            g = GridQuadrature(n_bins=self.n_bins if bin_it else None, fallback=nuts)
            how = "binned likelihood" if bin_it else "full data"
            return g, f"{p.dims}-parameter model served by quadrature: grid on the {how}"
        if bin_it:
            return binned, f"{p.n_points} >= {self.min_n} points, binned form: binned NUTS"
        return nuts, "full NUTS"

    def resolve(self, p):
        return self.choose(p)[0]

    def gives_pointwise(self, p):
        return self.resolve(p).gives_pointwise(p)

    def validate(self, p):
        self.resolve(p).validate(p)

    def run(self, p, key, *, num_chains, num_warmup, num_samples):
        return self.resolve(p).run(p, key, num_chains=num_chains, num_warmup=num_warmup,
                                   num_samples=num_samples)


_BY_NAME = {
    c.name: c for c in (FullNUTS, BinnedNUTS, GaussianSVI, SubsampleHMC, GridQuadrature, Auto)
}
METHOD_NAMES = tuple(_BY_NAME)


def resolve_method(method) -> Method:
    """A method object from ``method``: an object (returned as it is) or a short name
    (the object with its defaults). Anything else raises ``ValueError``."""
    if isinstance(method, Method):
        return method
    if not isinstance(method, str):
        raise ValueError(
            f"method must be a method object ({', '.join(c.__name__ for c in _BY_NAME.values())})"
            f" or one of {list(METHOD_NAMES)}, got {method!r}"
        )
    check_choice("method", method, METHOD_NAMES)
    return _BY_NAME[method]()


def replace(method, **changes):
    """A copy of a method object with some fields changed (``dataclasses.replace``)."""
    return dataclasses.replace(method, **changes)
