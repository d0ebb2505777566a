r"""Two-stage hierarchical fits over independent ensembles.

Stage 1 (per ensemble, vectorised over the ensembles): the maximum-likelihood
estimate of the shape parameter of ensemble ``e`` with its nuisance parameters
free, and its standard error from the observed information (the Laplace
approximation of that ensemble's likelihood). The likelihood is the binned one
of :func:`models.make_binned_ensembles` for the whole-range models (200 bins in
``arctan(x / median)``, 6-point Gauss-Legendre inside each bin) and the exact
one for the tail model. It is computed in NumPy/SciPy
(:mod:`superstat.inference._stage1_numpy`): the negative log-likelihood of
every ensemble with its analytic gradient and Hessian in the two unconstrained
coordinates, so stage 1 compiles nothing and costs milliseconds. The
optimiser is a damped Newton iteration (60 steps from the common start
``theta_0``):

.. math::

    \theta \leftarrow \theta - \kappa (H + \lambda I)^{-1} g, \quad
    \lambda = 1.01 \max(0, -\lambda_{\min}(H)) + 10^{-9} |\mathrm{tr} H|, \quad
    \kappa = \min(1, 1 / \|(H + \lambda I)^{-1} g\|_\infty),

``g``, ``H`` the gradient and Hessian of ``-log L_e``; no coordinate moves more
than 1 per step. ``per_ensemble_mle(..., backend="jax")`` runs the same
iteration with JAX's automatic derivatives of the numpyro densities
(:func:`_neg_loglik`, a jitted, vmapped solver; seconds of XLA compilation per
likelihood); the tests check that both give the same likelihood, derivatives
and estimates.

Stage 2 (:func:`models.ensembles.random_effects`, a numpyro model): the
population value from the ``E`` estimates, with a between-ensemble spread
``tau`` learnt from their scatter. Its posterior has two dimensions, so it is
computed exactly on a grid (the model's own log density, from
``numpyro.infer.util.log_density``, on 241 x 121 points in ``(log theta, tau)``
around the estimates, checked to hold all but 1e-6 of the mass away from the
grid edges) and sampled from it: the draws are independent, and the
posterior costs milliseconds instead of a NUTS compilation per fit. Because
the ensembles are independent gases, this posterior has the width that the
replicas support, whatever the correlations between the particles of one gas
(docs/theory.md §8.3).

Shapes, per ensemble ``e``: Student-t ``(log n, log s)``; chi-square
``(log n, log beta0)``; truncated Lorentzian ``(log(sigma - 1/2), log(b / xmin^2))``
(``b`` unbounded, so that the model is exact for Eq. (2), ``b = 1``, at every
threshold ``xmin``).
The estimates enter stage 2 on the log scale (``log n``, ``log(sigma - 1/2)``),
where the Laplace approximation is most accurate.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

__all__ = ["EnsembleEstimates", "JointEstimate", "per_ensemble_mle", "joint_mle", "fit_ensembles",
           "KINDS", "METHODS"]

KINDS = ("student_t", "chi2", "tail")
METHODS = ("two-stage", "joint", "auto")
"""``fit_ensembles`` methods: ``"two-stage"`` (random effects over the per-ensemble
estimates; ``"auto"`` is it) and ``"joint"`` (one shape for the law pooled over the
ensembles, uncertainty from the ensembles' spread; see :func:`joint_mle`)."""


class EnsembleEstimates(NamedTuple):
    """Stage-1 results: ``y`` (E,) log-scale estimates, ``se`` (E,), ``converged`` (E,)."""

    kind: str
    y: np.ndarray
    se: np.ndarray
    theta: np.ndarray
    converged: np.ndarray


def _neg_loglik(kind, coord):
    """Negative log-likelihood of one ensemble, ``f(theta, *data)``."""
    import jax.numpy as jnp
    import numpyro.distributions as dist

    from superstat.models.observations import EnsembleBinned, ensemble_bin_log_probs
    from superstat.models.tail import LorentzianTail

    if kind == "tail":

        def f(th, x, xmin):
            sigma = 0.5 + jnp.exp(th[0])
            b = xmin * xmin * jnp.exp(th[1])
            ok = jnp.isfinite(x)
            lp = LorentzianTail(sigma, b, xmin).log_prob(jnp.where(ok, x, 2.0 * xmin))
            return -jnp.sum(jnp.where(ok, lp, 0.0))

        return f

    def f(th, edges, counts, scale):
        b = EnsembleBinned(edges, counts[None, :], scale[None], coord)
        n = jnp.exp(th[0])
        if kind == "student_t":
            d = dist.StudentT(n, 0.0, jnp.exp(th[1]))
        else:
            d = dist.Gamma(0.5 * n, 0.5 * n / jnp.exp(th[1]))
        lp = ensemble_bin_log_probs(d, b)[0]
        return -jnp.sum(jnp.where(counts > 0, counts * lp, 0.0))

    return f


_SOLVERS: dict = {}


def _solver(kind, coord):
    """A jitted, vmapped damped-Newton solver for ``kind`` (compiled once per shape)."""
    key = (kind, coord)
    if key in _SOLVERS:
        return _SOLVERS[key]
    import jax
    import jax.numpy as jnp

    f = _neg_loglik(kind, coord)

    def solve(th0, *d):
        g = lambda th: f(th, *d)  # noqa: E731

        def newton(_, th):
            gr = jax.grad(g)(th)
            H = jax.hessian(g)(th)
            lam = (jnp.maximum(0.0, -jnp.min(jnp.linalg.eigvalsh(H))) * 1.01
                   + 1e-9 * jnp.abs(jnp.trace(H)))
            step = jnp.linalg.solve(H + lam * jnp.eye(th.size), gr)
            # damped: no step longer than 1 in the log coordinates
            step = step * jnp.minimum(1.0, 1.0 / jnp.max(jnp.abs(step)))
            return th - step

        th = jax.lax.fori_loop(0, 60, newton, th0)
        return th, jax.hessian(g)(th), jax.grad(g)(th)

    if kind == "tail":
        axes = (None, 0, None)
    else:
        axes = (None, None, 0, 0)
    _SOLVERS[key] = jax.jit(jax.vmap(solve, in_axes=axes))
    return _SOLVERS[key]


def per_ensemble_mle(kind: str, data, *, xmin: float | None = None, n_bins: int = 200,
                     backend: str = "numpy") -> EnsembleEstimates:
    """Stage 1: per-ensemble MLE and standard error of the shape (see module docstring).

    ``data``: ``(E, N)``; for ``kind="tail"`` the speeds above ``xmin`` padded with nan.
    ``backend``: ``"numpy"`` (default; analytic gradients and Hessians,
    :mod:`superstat.inference._stage1_numpy`, nothing to compile) or ``"jax"``
    (automatic differentiation of the numpyro densities, a jitted, vmapped
    solver); both run the same damped Newton iteration on the same likelihood.
    An ensemble counts as converged when the score of the shape coordinate
    vanishes and its curvature is positive (the nuisance coordinate of the tail
    model may run off to ``b -> 0``, a pure power law, for a small tail);
    its standard error is then from the full inverse information where that
    is positive definite, else from the shape's own curvature.
    """
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
    if backend not in ("numpy", "jax"):
        raise ValueError(f"backend must be 'numpy' or 'jax', got {backend!r}")
    a = np.asarray(data, dtype=np.float64)
    if a.ndim != 2:
        raise ValueError(f"data must have shape (ensembles, points), got {a.shape}")
    if np.any(np.isinf(a)):
        raise ValueError(f"data holds {int(np.sum(np.isinf(a)))} infinite value(s)")
    if kind != "tail" and np.any(np.isnan(a)):
        # NaN is the padding of the tail's ragged rows only: elsewhere it is bad data
        raise ValueError(f"data holds {int(np.sum(np.isnan(a)))} NaN value(s) (kind={kind!r} "
                         "has no padding)")
    if kind == "chi2" and np.any(a <= 0):
        raise ValueError(f"data (beta) must be > 0, holds {int(np.sum(a <= 0))} value(s) <= 0")
    if kind == "tail":
        if xmin is None or not xmin > 0:
            raise ValueError("kind='tail' needs xmin > 0")
        if np.any(a <= xmin):
            raise ValueError(f"data (the tail) must be > xmin = {xmin!r}, holds "
                             f"{int(np.sum(a <= xmin))} value(s) <= xmin")
        b0 = min(1.0, 0.5 * xmin * xmin)
        th0 = np.array([np.log(1.5), np.log(b0 / (xmin * xmin))])
    elif kind == "student_t":
        th0 = np.array([np.log(4.0), np.log(np.nanmedian(np.abs(a)) / 0.74)])
    else:
        th0 = np.array([np.log(3.0), np.log(np.nanmean(a))])
    if backend == "numpy":
        from superstat.inference._stage1_numpy import solve_stage1
        from superstat.models.observations import ensemble_histograms

        if kind == "tail":
            theta, H, gr = solve_stage1("tail", th0, a, float(xmin))
        else:
            support = "real" if kind == "student_t" else "positive"
            edges, counts, scale, _ = ensemble_histograms(a, n_bins=n_bins, support=support)
            theta, H, gr = solve_stage1(kind, th0, edges, counts, scale)
    else:
        import jax.numpy as jnp

        from superstat.models.observations import make_binned_ensembles

        if kind == "tail":
            # pad the tail to a multiple of 512 columns: one compilation serves many sizes
            width = int(512 * math.ceil(a.shape[1] / 512))
            a = np.pad(a, ((0, 0), (0, width - a.shape[1])), constant_values=np.nan)
            theta, H, gr = _solver("tail", None)(jnp.asarray(th0), jnp.asarray(a), float(xmin))
        else:
            support = "real" if kind == "student_t" else "positive"
            b = make_binned_ensembles(a, n_bins=n_bins, support=support)
            theta, H, gr = _solver(kind, b.coord)(jnp.asarray(th0), b.edges, b.counts, b.scale)
    theta, H, gr = np.asarray(theta), np.asarray(H), np.asarray(gr)
    se = np.empty(theta.shape[0])
    for e in range(theta.shape[0]):
        w = np.linalg.eigvalsh(H[e])
        if np.all(w > 0):
            se[e] = math.sqrt(max(np.linalg.inv(H[e])[0, 0], 0.0))
        else:
            se[e] = 1.0 / math.sqrt(H[e][0, 0]) if H[e][0, 0] > 0 else np.nan
    score_ok = np.abs(gr[:, 0]) * se < 1e-4
    good = score_ok & np.isfinite(se) & (se > 0) & np.all(np.isfinite(theta), axis=1)
    return EnsembleEstimates(kind, theta[:, 0], se, theta, good)


class JointEstimate(NamedTuple):
    """:func:`joint_mle`: the common shape on its log scale ``y`` (``log n``, or
    ``log(sigma - 1/2)``), its jackknife standard error over the ensembles ``se``, the
    leave-one-ensemble-out estimates ``y_loo`` (E,), the standard error ``se_iid`` from the
    curvature (every point treated as independent) and ``converged``."""

    kind: str
    y: float
    se: float
    y_loo: np.ndarray
    se_iid: float
    converged: bool


def _joint_newton(fgh, th, n_iter: int = 100):
    """Newton iteration for one shape (column 0, common) and one nuisance per ensemble.

    ``fgh(theta (E, 2)) -> (f, g, H)`` per ensemble; the total is their sum, whose
    Hessian is an arrow (the shape row against a diagonal of nuisances), solved
    through its Schur complement ``s = sum H_00 - sum H_01^2 / H_11``; shifted by
    ``lam I`` until positive definite, no coordinate moving more than 1 per step.
    Returns ``(theta, s, score of the shape)``.
    """
    th = np.array(th, dtype=np.float64)
    th[:, 0] = th[0, 0]
    s = g1 = math.nan
    with np.errstate(all="ignore"):
        for _ in range(n_iter):
            _, g, H = fgh(th)
            A, b, D = float(np.sum(H[:, 0, 0])), H[:, 0, 1], H[:, 1, 1]
            g1, g2 = float(np.sum(g[:, 0])), g[:, 1]
            lam = 0.0
            scale = abs(A) + float(np.sum(np.abs(D))) + 1e-300
            while True:
                Dl = D + lam
                s = A + lam - float(np.sum(b * b / Dl))
                if np.all(Dl > 0) and s > 0:
                    break
                lam = max(2.0 * lam, 1e-9 * scale)
                if lam > 1e6 * scale:
                    return th, math.nan, math.nan
            d1 = (g1 - float(np.sum(b * g2 / Dl))) / s
            d2 = (g2 - b * d1) / Dl
            big = max(abs(d1), float(np.max(np.abs(d2))))
            k = min(1.0, 1.0 / big) if big > 0 else 1.0
            th[:, 0] -= k * d1
            th[:, 1] -= k * d2
            if big < 1e-10:
                break
        _, g, H = fgh(th)
        A, b, D = float(np.sum(H[:, 0, 0])), H[:, 0, 1], H[:, 1, 1]
        s = A - float(np.sum(b * b / D)) if np.all(D > 0) else math.nan
        g1 = float(np.sum(g[:, 0]))
    return th, s, g1


def joint_mle(kind: str, data, *, xmin: float | None = None, n_bins: int = 200) -> JointEstimate:
    """One shape for all ensembles: the maximum likelihood of the law pooled over them.

    ``"student_t"``, ``"chi2"``: the binned likelihoods of :func:`per_ensemble_mle`,
    summed over the ensembles with a common ``n`` and each ensemble's own scale
    (``s_e``, ``beta0_e``) free. ``"tail"``: the speeds above ``xmin`` of every
    ensemble (already in common units, :func:`superstat.inference.pure_gas.ensemble_tail`)
    in one truncated Lorentzian, ``sigma`` and ``b`` common. The pseudo-true values of
    :mod:`superstat.planning.estimands` are the limits of exactly these fits (one law,
    its scale free; docs/theory.md §8.1), whereas the random-effects mean of
    :func:`fit_ensembles`' two-stage fit is the mean of the per-ensemble ``log n_e``,
    which differs from it by about the variance of ``log n_e`` over ensembles
    (docs/theory.md §10.3). The standard error is the jackknife over ensembles
    (leave one out, refit), so it holds whatever the correlations inside a gas.
    """
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
    from superstat.inference._stage1_numpy import binned_nll, solve_stage1

    a = np.asarray(data, dtype=np.float64)
    if a.ndim != 2 or a.shape[0] < 2:
        raise ValueError(f"data must have shape (ensembles >= 2, points), got {a.shape}")
    E = a.shape[0]
    if kind == "tail":
        if xmin is None or not xmin > 0:
            raise ValueError("kind='tail' needs xmin > 0")
        rows = [r[np.isfinite(r)] for r in a]
        b0 = min(1.0, 0.5 * xmin * xmin)
        th0 = np.array([math.log(1.5), math.log(b0 / (xmin * xmin))])

        def pooled(keep):
            x = np.concatenate([rows[e] for e in keep])[None, :]
            th, H, g = solve_stage1("tail", th0, x, float(xmin))
            ok = bool(np.all(np.linalg.eigvalsh(H[0]) > 0))
            se = math.sqrt(np.linalg.inv(H[0])[0, 0]) if ok else math.nan
            return float(th[0, 0]), se, ok and abs(g[0, 0]) * se < 1e-4

        y, se_iid, conv = pooled(range(E))
        loo = [pooled([j for j in range(E) if j != e]) for e in range(E)]
    else:
        from superstat.models.observations import ensemble_histograms

        est = per_ensemble_mle(kind, a, n_bins=n_bins)
        support = "real" if kind == "student_t" else "positive"
        edges, counts, scale, _ = ensemble_histograms(a, n_bins=n_bins, support=support)
        th0 = est.theta.copy()
        th0[:, 0] = float(np.median(est.theta[:, 0]))

        def fgh_of(keep):
            return lambda th: binned_nll(kind, th, edges, counts[keep], scale[keep])

        def solve(keep, start):
            th, s, g1 = _joint_newton(fgh_of(keep), start)
            se = 1.0 / math.sqrt(s) if s > 0 else math.nan
            return th, float(th[0, 0]), se, bool(np.isfinite(se) and abs(g1) * se < 1e-4)

        th, y, se_iid, conv = solve(np.arange(E), th0)
        loo = []
        for e in range(E):
            keep = np.array([j for j in range(E) if j != e])
            loo.append(solve(keep, th[keep])[1:])
    y_loo = np.array([v[0] for v in loo])
    conv = conv and all(v[2] for v in loo)
    se_jk = math.sqrt((E - 1) / E * float(np.sum((y_loo - np.mean(y_loo)) ** 2)))
    return JointEstimate(kind, y, se_jk, y_loo, se_iid, bool(conv))


def stage2_log_density(mu, tau, y, se, *, site="n", prior="gamma", offset=0.0):
    """Log posterior density (unnormalised) of :func:`models.ensembles.random_effects`.

    In the coordinates ``(mu, tau)``, ``mu = log(theta - offset)``: the model's
    own priors (``n_prior(prior)`` for ``n``; ``2 sigma - 1 ~ Gamma(2, 0.1)`` for
    ``sigma``), ``tau ~ HalfNormal(TAU0)``, the Gaussian likelihood of the
    per-ensemble estimates, and the Jacobian of ``theta = exp(mu) + offset``.
    Evaluated eagerly on arrays (no compilation); the tests compare it with
    ``numpyro.infer.util.log_density`` of the model.
    """
    import numpyro.distributions as dist

    from superstat.models.ensembles import TAU0
    from superstat.models.priors import n_prior

    mu = np.asarray(mu, dtype=np.float64)
    tau = np.asarray(tau, dtype=np.float64)
    theta = np.exp(mu) + offset
    # grid points where exp(mu) underflows lie outside the prior's support: -inf there
    # (evaluated on a placeholder, so that numpyro is never given an out-of-support value)
    inside = (theta > 0) if site == "n" else (2.0 * theta - 1.0 > 0)
    if site == "n":
        lp = np.asarray(n_prior(prior).log_prob(np.where(inside, theta, 1.0)))
    else:
        m = np.where(inside, 2.0 * theta - 1.0, 1.0)
        lp = np.asarray(dist.Gamma(2.0, 0.1).log_prob(m)) + math.log(2.0)
    lp = np.where(inside, lp, -np.inf)
    lp = lp + mu + np.asarray(dist.HalfNormal(TAU0).log_prob(tau))
    var = se[None, :] ** 2 + tau.reshape(-1)[:, None] ** 2
    r = y[None, :] - mu.reshape(-1)[:, None]
    ll = -0.5 * np.sum(r * r / var + np.log(2 * math.pi * var), axis=1)
    return lp + ll.reshape(mu.shape)


def _grid_posterior(y, se, *, site, prior, offset, num_draws, seed):
    """Exact posterior of the 2-parameter stage-2 model on a grid; iid draws from it."""
    spread = max(float(np.std(y, ddof=1)), float(np.max(se)))
    mu = np.linspace(float(np.mean(y)) - 12 * spread, float(np.mean(y)) + 12 * spread, 241)
    tau = np.linspace(0.0, 8.0 * max(spread, 0.1 / 8), 121)[1:]
    M, Tg = np.meshgrid(mu, tau, indexing="ij")
    lp = stage2_log_density(M, Tg, y, se, site=site, prior=prior, offset=offset)
    lp = np.where(np.isfinite(lp), lp, -np.inf)
    lp -= lp.max()
    w = np.exp(lp)
    w /= w.sum()
    edge = w[0, :].sum() + w[-1, :].sum() + w[:, -1].sum()
    rng = np.random.default_rng(seed)
    idx = rng.choice(w.size, size=num_draws, p=w.ravel())
    i, j = np.unravel_index(idx, w.shape)
    dmu, dtau = mu[1] - mu[0], tau[1] - tau[0]
    mu_d = mu[i] + (rng.random(num_draws) - 0.5) * dmu
    tau_d = np.abs(tau[j] + (rng.random(num_draws) - 0.5) * dtau)
    return np.exp(mu_d) + offset, tau_d, float(edge)


def fit_ensembles(kind: str, data, *, xmin=None, prior: str = "gamma", n_bins: int = 200,
                  num_samples: int = 1000, num_chains: int = 2, seed: int = 0,
                  on_fail: str = "warn", backend: str = "numpy", method: str = "two-stage"):
    """Both stages: returns a :class:`superstat.inference.Fit` of the population value.

    Sites ``n`` (``kind`` ``"student_t"``/``"chi2"``) or ``sigma`` (``"tail"``), and ``tau``.
    ``fit.info["stage1"]`` holds the per-ensemble estimates; ``backend``: that of
    stage 1 (:func:`per_ensemble_mle`). ``method``: ``"two-stage"`` (or
    ``"auto"``), or ``"joint"``: the common shape of the law pooled over the
    ensembles (:func:`joint_mle`), its draws ``y + se t_(E-1)`` on the log scale
    (``se`` the jackknife over ensembles, a Student-t of ``E - 1`` degrees of
    freedom; the prior of ``n`` does not enter, its weight being negligible
    against thousands of points per ensemble), site ``tau`` absent. The two-stage
    posterior is exact, so an MCMC method does not apply here
    (:func:`superstat.inference.beck_analysis` takes one and fits the
    hierarchical models with it). Every argument is checked before stage 1; an
    ensemble whose maximum likelihood does not converge raises RuntimeError.
    """
    import time

    from superstat._validation import check_choice, check_int
    from superstat.inference.diagnostics import check_diagnostics, summarize
    from superstat.inference.fit import SEED_MAX, Fit
    from superstat.models.priors import PRIORS

    check_choice("kind", kind, KINDS)
    if not isinstance(method, str) or method not in METHODS:
        raise ValueError(
            "method must be 'two-stage' (or 'auto') or 'joint': fit_ensembles fits over "
            f"ensembles, got {method!r}; for an MCMC method use beck_analysis(method=...) or "
            "fit(...)"
        )
    check_choice("prior", prior, PRIORS)
    check_int("n_bins", n_bins, 2)
    check_int("num_samples", num_samples, 1)
    check_int("num_chains", num_chains, 1)
    check_int("seed", seed, 0, SEED_MAX)
    if not isinstance(on_fail, str):
        raise ValueError(f"on_fail must be one of ['ignore', 'raise', 'warn'], got {on_fail!r}")
    check_choice("on_fail", on_fail, ("warn", "raise", "ignore"))
    t0 = time.perf_counter()
    if method == "joint":
        return _fit_joint(kind, data, xmin=xmin, n_bins=n_bins, num_samples=num_samples,
                          num_chains=num_chains, seed=seed, on_fail=on_fail, t0=t0)
    est = per_ensemble_mle(kind, data, xmin=xmin, n_bins=n_bins, backend=backend)
    if not np.all(est.converged):
        bad = np.flatnonzero(~est.converged).tolist()
        what = {"tail": "the tail's speeds above xmin",
                "student_t": "the velocities", "chi2": "beta"}[kind]
        counts = np.sum(np.isfinite(np.asarray(data, dtype=np.float64)), axis=1)[bad].tolist()
        raise RuntimeError(
            f"per-ensemble maximum likelihood ({kind}) did not converge for ensembles {bad}, "
            f"with {counts} finite points of {what}; the likelihood has no interior maximum "
            "there (too few points, or data without a power-law tail): use more particles "
            "or, for the tail, a larger q"
        )
    if est.y.size < 2:
        raise ValueError("a two-stage fit needs at least 2 ensembles")
    site = "sigma" if kind == "tail" else "n"
    offset = 0.5 if kind == "tail" else 0.0
    kw = {"se": est.se, "site": site, "offset": offset}
    if site == "n":
        kw["prior"] = prior
    draws, tau, edge = _grid_posterior(est.y, est.se, site=site, prior=prior, offset=offset,
                                       num_draws=num_samples * num_chains, seed=seed)
    samples = {site: draws.reshape(num_chains, num_samples),
               "tau": tau.reshape(num_chains, num_samples)}
    summary = summarize(samples)
    problems = check_diagnostics(summary, (site,), mcmc=False, on_fail=on_fail)
    if edge > 1e-6:
        problems.append(f"grid posterior: {edge:.2g} of the mass at the grid edge")
    info = {
        "method": "two-stage (per-ensemble MLE, exact grid posterior)",
        "dtype": "float64",
        "n_data": int(np.sum(np.isfinite(np.asarray(data)))),
        "n_ensembles": int(est.y.size),
        "runtime_s": time.perf_counter() - t0,
        "n_divergent": 0,
        "stage1": {"estimate": (np.exp(est.y) + offset).tolist(), "se_log": est.se.tolist()},
        "two_stage": True,
    }
    return Fit(samples, summary, not problems, problems, info, attrs={"method": info["method"]})


def _fit_joint(kind, data, *, xmin, n_bins, num_samples, num_chains, seed, on_fail, t0):
    """``fit_ensembles(..., method="joint")``: see :func:`joint_mle`."""
    import time

    from superstat.inference.diagnostics import check_diagnostics, summarize
    from superstat.inference.fit import Fit

    a = np.asarray(data, dtype=np.float64)
    if a.ndim != 2 or a.shape[0] < 2:
        raise ValueError(f"a joint fit needs at least 2 ensembles, got data of shape {a.shape}")
    if kind == "tail" and (xmin is None or not xmin > 0):
        raise ValueError("kind='tail' needs xmin > 0")
    je = joint_mle(kind, a, xmin=xmin, n_bins=n_bins)
    if not (je.converged and math.isfinite(je.se) and je.se > 0):
        raise RuntimeError(
            f"joint maximum likelihood ({kind}) did not converge (or an ensemble left out "
            "changed nothing): too few points, or data without a power-law tail; use more "
            "particles or, for the tail, a larger q")
    E = a.shape[0]
    rng = np.random.default_rng(seed)
    offset = 0.5 if kind == "tail" else 0.0
    site = "sigma" if kind == "tail" else "n"
    y = je.y + je.se * rng.standard_t(E - 1, size=num_samples * num_chains)
    draws = np.exp(y) + offset
    samples = {site: draws.reshape(num_chains, num_samples)}
    summary = summarize(samples)
    problems = check_diagnostics(summary, (site,), mcmc=False, on_fail=on_fail)
    info = {
        "method": "joint (common shape, per-ensemble scale; jackknife over ensembles)",
        "dtype": "float64",
        "n_data": int(np.sum(np.isfinite(a))),
        "n_ensembles": int(E),
        "runtime_s": time.perf_counter() - t0,
        "n_divergent": 0,
        "joint": {"estimate": float(np.exp(je.y) + offset), "se_log": je.se,
                  "se_log_iid": je.se_iid,
                  "leave_one_out": (np.exp(je.y_loo) + offset).tolist()},
        "two_stage": False,
    }
    return Fit(samples, summary, not problems, problems, info, attrs={"method": info["method"]})
