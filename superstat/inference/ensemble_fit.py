r"""Two-stage hierarchical fits over independent ensembles.

Stage 1 (per ensemble, vmapped): the maximum-likelihood estimate of the
shape parameter of ensemble ``e`` with its nuisance parameters free, and its
standard error from the observed information (the Laplace approximation of
that ensemble's likelihood). The likelihood is the binned one of
:func:`models.make_binned_ensembles` for the whole-range models (200 bins in
``arctan(x / median)``, Gauss-Legendre inside each bin) and the exact one for
the tail model. The optimiser is BFGS (``jax.scipy.optimize.minimize``) in
unconstrained coordinates, started from the scaling state's values.

Stage 2 (:func:`models.ensembles.random_effects`, a numpyro model): the
population value from the ``E`` estimates, with a between-ensemble spread
``tau`` learnt from their scatter. Its posterior has two dimensions, so it is
computed exactly on a grid (the model's own log density, from
``numpyro.infer.util.log_density``, on 241 x 121 points in ``(log theta, tau)``
around the estimates, checked to hold all but 1e-6 of the mass away from the
grid edges) and sampled from it: the draws are independent, and the
posterior costs milliseconds instead of a NUTS compilation per fit. Because the ensembles are independent
gases, this posterior has the width that the replicas support, whatever the
correlations between the particles of one gas (docs/theory.md §8.3).

Shapes, per ensemble ``e``: Student-t ``(log n, log s)``; chi-square
``(log n, log beta0)``; truncated Lorentzian ``(log(sigma - 1/2), logit(b / xmin^2))``.
The estimates enter stage 2 on the log scale (``log n``, ``log(sigma - 1/2)``),
where the Laplace approximation is most accurate.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["EnsembleEstimates", "per_ensemble_mle", "fit_ensembles", "KINDS"]

KINDS = ("student_t", "chi2", "tail")


class EnsembleEstimates(NamedTuple):
    """Stage-1 results: ``y`` (E,) log-scale estimates, ``se`` (E,), ``converged`` (E,)."""

    kind: str
    y: np.ndarray
    se: np.ndarray
    theta: np.ndarray
    converged: np.ndarray


def _loglik_fn(kind, xmin):
    import jax.numpy as jnp
    import numpyro.distributions as dist

    from models._obs import EnsembleBinned, _ensemble_bin_log_probs
    from models.tail import LorentzianTail

    if kind == "tail":

        def ll(th, x):
            sigma = 0.5 + jnp.exp(th[0])
            b = xmin * xmin / (1.0 + jnp.exp(-th[1]))
            ok = jnp.isfinite(x)
            lp = LorentzianTail(sigma, b, xmin).log_prob(jnp.where(ok, x, 2.0 * xmin))
            return jnp.sum(jnp.where(ok, lp, 0.0))

        return ll

    def ll(th, edges, counts, scale, coord):
        b = EnsembleBinned(edges, counts[None, :], scale[None], coord)
        n = jnp.exp(th[0])
        if kind == "student_t":
            d = dist.StudentT(n, 0.0, jnp.exp(th[1]))
        else:
            d = dist.Gamma(0.5 * n, 0.5 * n / jnp.exp(th[1]))
        lp = _ensemble_bin_log_probs(d, b)[0]
        return jnp.sum(jnp.where(counts > 0, counts * lp, 0.0))

    return ll


def per_ensemble_mle(kind: str, data, *, xmin: float | None = None, n_bins: int = 200) -> EnsembleEstimates:
    """Stage 1: per-ensemble MLE and standard error of the shape (see module docstring).

    ``data``: ``(E, N)``; for ``kind="tail"`` the speeds above ``xmin`` padded with nan.
    """
    import jax
    import jax.numpy as jnp

    from models._obs import make_binned_ensembles

    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
    a = np.asarray(data, dtype=np.float64)
    if a.ndim != 2:
        raise ValueError(f"data must have shape (ensembles, points), got {a.shape}")
    ll = _loglik_fn(kind, xmin)
    if kind == "tail":
        if xmin is None or not xmin > 0:
            raise ValueError("kind='tail' needs xmin > 0")
        th0 = jnp.array([np.log(1.5), 0.0])
        args = (jnp.asarray(a),)
        axes = (0,)
        f = lambda th, x: -ll(th, x)  # noqa: E731
    else:
        support = "real" if kind == "student_t" else "positive"
        b = make_binned_ensembles(a, n_bins=n_bins, support=support)
        if kind == "student_t":
            med = np.nanmedian(np.abs(a))
            th0 = jnp.array([np.log(4.0), np.log(med / 0.74)])
        else:
            th0 = jnp.array([np.log(3.0), np.log(np.nanmean(a))])
        coord = b.coord
        args = (b.counts, b.scale)
        axes = (0, 0)
        f = lambda th, counts, scale: -ll(th, b.edges, counts, scale, coord)  # noqa: E731

    def solve(*d):
        g = lambda th: f(th, *d)  # noqa: E731
        def newton(_, th):
            gr = jax.grad(g)(th)
            H = jax.hessian(g)(th)
            lam = jnp.maximum(0.0, -jnp.min(jnp.linalg.eigvalsh(H))) * 1.01 + 1e-12
            step = jnp.linalg.solve(H + lam * jnp.eye(th.size), gr)
            # damped: no step longer than 1 in the log coordinates
            step = step * jnp.minimum(1.0, 1.0 / jnp.max(jnp.abs(step)))
            return th - step

        th = jax.lax.fori_loop(0, 30, newton, th0)
        H = jax.hessian(g)(th)
        gr = jax.grad(g)(th)
        # converged: the Newton decrement is negligible and H is positive definite
        dec = gr @ jnp.linalg.solve(H, gr)
        ok = (dec < 1e-8) & (jnp.min(jnp.linalg.eigvalsh(H)) > 0)
        return th, H, ok

    theta, H, ok = jax.jit(jax.vmap(solve, in_axes=axes))(*args)
    theta, H, ok = np.asarray(theta), np.asarray(H), np.asarray(ok)
    cov = np.linalg.inv(H)
    se = np.sqrt(np.maximum(cov[:, 0, 0], 0.0))
    good = ok & np.isfinite(se) & (se > 0) & np.all(np.isfinite(theta), axis=1)
    return EnsembleEstimates(kind, theta[:, 0], se, theta, good)


def _grid_posterior(model, y, kw, *, num_draws, seed, offset):
    """Exact posterior of the 2-parameter stage-2 model on a grid; iid draws from it."""
    import jax
    import jax.numpy as jnp
    from numpyro.infer.util import log_density

    site = kw["site"]
    se = np.asarray(kw["se"])
    spread = max(float(np.std(y, ddof=1)), float(np.max(se)))
    mu = np.linspace(float(np.mean(y)) - 12 * spread, float(np.mean(y)) + 12 * spread, 241)
    tau = np.linspace(0.0, 8.0 * max(spread, 0.1 / 8), 121)[1:]
    M, Tg = np.meshgrid(mu, tau, indexing="ij")
    theta = np.exp(M) + offset
    if site == "n":
        params = {"n": jnp.asarray(theta.ravel()), "tau": jnp.asarray(Tg.ravel())}
    else:
        params = {"m": jnp.asarray(2.0 * theta.ravel() - 1.0), "tau": jnp.asarray(Tg.ravel())}
    yj = jnp.asarray(y)

    def one(p):
        return log_density(model, (yj,), kw, p)[0]

    lp = np.asarray(jax.jit(jax.vmap(one))(params)).reshape(M.shape)
    # density in (log theta - offset, tau): the Jacobian of theta = exp(mu) + offset
    lp = lp + M + (np.log(2.0) if site != "n" else 0.0)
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
                  num_samples: int = 1000, num_chains: int = 2, seed: int = 0, on_fail: str = "warn",
                  **unused):
    """Both stages: returns a :class:`superstat.inference.Fit` of the population value.

    Sites ``n`` (``kind`` ``"student_t"``/``"chi2"``) or ``sigma`` (``"tail"``), and ``tau``.
    ``fit.info["stage1"]`` holds the per-ensemble estimates. MCMC-only options
    (``num_warmup``, ``method``) are accepted and ignored: stage 2 is exact.
    """
    import time

    from models.ensembles import random_effects
    from superstat.inference._arviz import to_idata
    from superstat.inference.diagnostics import check_diagnostics, summarize
    from superstat.inference.fit import Fit

    t0 = time.perf_counter()
    est = per_ensemble_mle(kind, data, xmin=xmin, n_bins=n_bins)
    if not np.all(est.converged):
        bad = np.flatnonzero(~est.converged).tolist()
        raise RuntimeError(f"per-ensemble maximum likelihood did not converge for ensembles {bad}")
    if est.y.size < 2:
        raise ValueError("a two-stage fit needs at least 2 ensembles")
    site = "sigma" if kind == "tail" else "n"
    offset = 0.5 if kind == "tail" else 0.0
    kw = {"se": est.se, "site": site, "offset": offset}
    if site == "n":
        kw["prior"] = prior
    draws, tau, edge = _grid_posterior(random_effects, est.y, kw, num_draws=num_samples * num_chains,
                                       seed=seed, offset=offset)
    samples = {site: draws.reshape(num_chains, num_samples), "tau": tau.reshape(num_chains, num_samples)}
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
    idata = to_idata(samples, attrs={"method": info["method"]})
    return Fit(idata, summary, not problems, problems, info)
