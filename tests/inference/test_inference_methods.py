"""``fit(method="binned" | "svi" | "subsample")`` against full NUTS on the same data.

Each approximate method is compared with ``method="nuts"`` (exact likelihood)
on one fixed data set, for every headline parameter:

* posterior mean: ``|mean_m - mean_nuts| < Z sqrt(mcse_m^2 + mcse_nuts^2 + s^2) + a``
  where ``s`` (a standard deviation) and ``a`` (a deterministic allowance) are
  the method's own, known deviation from the exact posterior (below), and
  Z = 4.21 (two-sided false alarm 2.5e-5 per comparison);
* posterior sd: the ratio ``sd_m / sd_nuts`` within a stated band, widened by
  Z times the Monte Carlo error of the ratio.

Each test makes four comparisons (mean and sd of the two headline parameters),
so the per-comparison rate 2.5e-5 gives a total false-alarm rate of at most
1e-4 per test (Bonferroni, whatever their correlation).

Monte Carlo standard errors come from the draws themselves: ``mcse(mean) =
sd / sqrt(ESS_mean)`` and ``mcse(sd) = sd((x - mean)^2) / sqrt(ESS) / (2 sd)``
(arviz ESS; SVI's draws are iid from the guide).

Known deviations:

* binned: the histogram likelihood is the exact likelihood of coarsened data.
  By the law of total variance, ``E[theta | bins] = E[E[theta | x] | bins]``,
  so ``mean_nuts - mean_binned`` has mean zero and variance ``Var(theta | bins)
  - E[Var(theta | x) | bins]`` (the information the bins lose). That
  variance is computed here deterministically, from the Laplace (Hessian)
  covariances of both log posteriors at their modes (its absolute value: at one
  data set the observed-information difference may come out negative); the
  same Laplace ratio predicts ``sd_binned / sd_nuts``, which is tested to
  within Z times its MCSE.
* svi: the method minimises KL(q || posterior) over Gaussian q in the
  unconstrained coordinates; its exact target q* is computed here
  deterministically (the KL by 24 x 24 Gauss-Hermite nodes under q, minimised
  by BFGS), and the SVI draws are compared with q*, not with NUTS. The guide
  is the last Adam iterate, which keeps moving by about ``svi_lr`` per step in
  each unconstrained coordinate: its location has a spread ``s = svi_lr
  |d theta / d u|``, and its scale (softplus of an unconstrained parameter,
  softplus(z) ~ e^z for the scales here, all below 0.1) a relative spread
  ``svi_lr``; so ``|mean - mean*| < Z sqrt(mcse^2 + s^2)`` and ``|sd / sd* - 1| <
  Z sqrt(se_ratio^2 + svi_lr^2)``.
* subsample (HMCECS, perturbed approach with a Taylor control variate): the
  chain targets ``p(theta) E_u exp(l_hat(theta, u))``, ``l_hat`` the
  difference estimator of the log-likelihood with its variance correction
  ``-sigma^2 / 2`` (numpyro's ``perturbed_method``). For a Gaussian estimator
  of known variance that is the exact posterior; what remains (the variance
  estimated from the subsample, the estimator's skewness) perturbs the log
  density by less than ``delta = max sigma^2(theta)`` over the posterior while
  ``sigma^2 <= 1``, with ``sigma^2(theta) = N^2 / m Var_i(l_i - q_i)`` the
  estimator's variance (``l_i`` the point's log-likelihood, ``q_i`` its Taylor
  proxy around the mode), computed here at the NUTS draws. A log-density
  perturbation bounded by ``delta`` moves the mean by at most ``sd (e^{2 delta}
  - 1)`` and scales the sd by a factor in ``[e^-delta, e^delta]``: those are the
  allowance and the band.

Data sizes are kept small (N = 2000): compilation dominates each fit
(about 15-20 s on the development machine, 2 shared cores).
"""

from __future__ import annotations

import arviz as az
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from numpyro.infer.util import log_density
from scipy import optimize, stats

from superstat.inference import BinnedNUTS, GridQuadrature, SubsampleHMC, fit
from superstat.models import beck_marginal, chi2_beta, make_binned

# The NUTS reference fits are cached for the module's comparisons: one xdist worker
# runs the module (--dist loadgroup in pyproject.toml).
pytestmark = pytest.mark.xdist_group("inference_methods")

# two-sided normal quantile at 2.5e-5 per comparison: four per test, 1e-4 in all (4.21)
Z = float(stats.norm.isf(1e-4 / 4 / 2))
N = 2000
SUBSAMPLE = 200


def _mc(draws):
    """(mean, sd, mcse(mean), mcse(sd)) of (chain, draw) draws."""
    d = np.asarray(draws, np.float64)
    m, s = d.mean(), d.std()
    y = (d - m) ** 2
    e_mean = float(np.asarray(az.ess(d, method="mean")))
    e_sq = float(np.asarray(az.ess(y, method="mean")))
    return m, s, s / np.sqrt(e_mean), y.std() / np.sqrt(e_sq) / (2 * s)


# the models' latent sites and the headline quantities as functions of them
LATENT = {beck_marginal: ("n", "log_scale"), chi2_beta: ("n", "beta0")}
HEADLINE = {
    beck_marginal: {"n": lambda p: p[0], "beta0": lambda p: jnp.exp(-2.0 * p[1])},
    chi2_beta: {"n": lambda p: p[0], "beta0": lambda p: p[1]},
}
# d theta / d u for the unconstrained coordinate u of each latent site (log n, log_scale, log beta0)
DTHETA_DU = {
    beck_marginal: {"n": lambda m: m, "beta0": lambda m: 2.0 * m},
    chi2_beta: {"n": lambda m: m, "beta0": lambda m: m},
}


def _laplace_var(model, obs, start):
    """Laplace variances of the headline quantities: Hessian of -log p(latent | obs) at its mode.

    One compiled function per likelihood form; the mode by BFGS and the Hessian
    by central differences (step 1e-4 relative: truncation error ~1e-8, round-off
    ~1e-16 |f| / h^2 ~ 1e-5 relative for |f| ~ 1e3; both far below the sizes tested).
    """
    names = LATENT[model]
    f = jax.jit(lambda p: -log_density(model, (obs,), {}, dict(zip(names, p, strict=True)))[0])

    def fn(p):
        return float(f(jnp.asarray(p, jnp.float64)))

    res = optimize.minimize(fn, np.asarray(start, float), method="Nelder-Mead",
                            options={"xatol": 1e-9, "fatol": 1e-10, "maxiter": 4000})
    p0 = res.x
    h = 1e-4 * np.maximum(np.abs(p0), 1.0)
    d = len(p0)
    hess = np.empty((d, d))
    for i in range(d):
        for j in range(d):
            ei, ej = np.eye(d)[i] * h[i], np.eye(d)[j] * h[j]
            hess[i, j] = (fn(p0 + ei + ej) - fn(p0 + ei - ej) - fn(p0 - ei + ej)
                          + fn(p0 - ei - ej)) / (4 * h[i] * h[j])
    cov = np.linalg.inv(hess)
    out = {}
    for k, hk in HEADLINE[model].items():
        grad = np.asarray(jax.grad(hk)(jnp.asarray(p0)))
        out[k] = float(grad @ cov @ grad)
    return out


def _data(model):
    rng = np.random.default_rng(2)
    if model is beck_marginal:
        return rng.standard_t(3.0, N) / np.sqrt(3.0)  # n = 3, beta0 = 3 (Eq. (2))
    return rng.gamma(1.5, 2.0, N)  # chi-square superstatistics, n = 3, beta0 = 3


_CACHE = {}


def _fit(model, method):
    key = (model.__name__, repr(method))
    if method == "grid-full":
        return _CACHE[key]
    if key not in _CACHE:
        r = fit(model, _data(model), method=method, seed=1, on_fail="ignore")
        assert r.ok, (method, r.problems)  # diagnostics counted: every fit here must pass
        _CACHE[key] = r
    return _CACHE[key]


def _compare(model, method, band, spread=None, allowance=None):
    ref, r = _fit(model, "nuts"), _fit(model, method)
    for k in HEADLINE[model]:
        m0, s0, e0, es0 = _mc(ref.draws(k))
        m1, s1, e1, es1 = _mc(r.draws(k))
        sp = spread(k, m0, s0) if spread else 0.0
        al = allowance(k, m0, s0) if allowance else 0.0
        tol = Z * np.sqrt(e0**2 + e1**2 + sp**2) + al
        ratio = s1 / s0
        se_ratio = ratio * np.hypot(es0 / s0, es1 / s1)
        lo, hi = band(k) if callable(band) else band
        print(f"{model.__name__} {method} {k}: mean {m1:.4f} vs {m0:.4f} (tol {tol:.4f}), "
              f"sd ratio {ratio:.3f} +- {se_ratio:.3f} (band {lo:.3f}..{hi:.3f})")
        assert abs(m1 - m0) < tol, (k, m1, m0, tol)
        assert lo - Z * se_ratio < ratio < hi + Z * se_ratio, (k, ratio, se_ratio, lo, hi)


def _binned_check(model, method="binned"):
    x = _data(model)
    ref = _fit(model, "nuts")
    start = [float(np.mean(ref.draws(n))) for n in LATENT[model]]
    v_exact = _laplace_var(model, jnp.asarray(x), start)
    v_binned = _laplace_var(model, make_binned(x, n_bins=200, support=model.support), start)
    # at one data set the observed-information difference estimates the lost variance with
    # an error of its own order (it can come out negative), so its absolute value is used
    lost = {k: abs(v_binned[k] - v_exact[k]) for k in v_exact}
    ratio = {k: np.sqrt(v_binned[k] / v_exact[k]) for k in v_exact}
    print("binned Laplace sd ratio", ratio, "lost variance", lost)
    _compare(
        model,
        BinnedNUTS(n_bins=200) if method == "binned" else GridQuadrature(n_bins=200),
        spread=lambda k, m, s: np.sqrt(lost[k]),
        band=lambda k: (ratio[k], ratio[k]),
    )


def _unconstrained(model):
    """``(U, constrain)``: the potential -log p(u | data) (Jacobians included) and the map
    from unconstrained ``u`` (the latent sites in LATENT order) to the constrained values."""
    from numpyro.infer.util import constrain_fn, potential_energy

    obs = jnp.asarray(_data(model))
    names = LATENT[model]

    def U(u):
        return potential_energy(model, (obs,), {}, dict(zip(names, u, strict=True)))

    def constrain(u):
        c = constrain_fn(model, (obs,), {}, dict(zip(names, u, strict=True)))
        return jnp.stack([c[k] for k in names])

    return U, constrain


def _svi_target(model):
    """The Gaussian q* = argmin KL(q || posterior) in the unconstrained coordinates, and the
    headline quantities' mean and sd under it (deterministic: 24 x 24 Gauss-Hermite nodes)."""
    U, constrain = _unconstrained(model)
    z1, w1 = np.polynomial.hermite_e.hermegauss(24)  # weight exp(-z^2 / 2)
    w1 = w1 / w1.sum()
    zz = jnp.asarray(np.stack(np.meshgrid(z1, z1, indexing="ij"), -1).reshape(-1, 2))
    ww = jnp.asarray(np.outer(w1, w1).ravel())

    def unpack(p):
        L = jnp.array([[jnp.exp(p[2]), 0.0], [p[3], jnp.exp(p[4])]])
        return p[:2], L

    def kl(p):  # KL(q || posterior) up to a constant: E_q[U] - entropy
        m, L = unpack(p)
        return ww @ jax.vmap(U)(m[None] + zz @ L.T) - (p[2] + p[4])

    vg = jax.jit(jax.value_and_grad(kl))
    ref = _fit(model, "svi")  # a start only: BFGS goes on to the optimum (gtol 1e-9)
    start = [float(np.mean(ref.draws(k))) if k == "log_scale"  # already unconstrained
             else float(np.log(np.mean(ref.draws(k)))) for k in LATENT[model]]
    p0 = np.concatenate([start, np.log([0.1, 0.05]), [0.0]])[[0, 1, 2, 4, 3]]
    res = optimize.minimize(lambda p: tuple(np.asarray(a, np.float64) for a in vg(p)), p0,
                            jac=True, method="BFGS", options={"gtol": 1e-9})
    m, L = unpack(jnp.asarray(res.x))
    theta = jax.vmap(constrain)(m[None] + zz @ L.T)
    out = {}
    for k, hk in HEADLINE[model].items():
        v = jax.vmap(hk)(theta)
        mu = float(ww @ v)
        out[k] = (mu, float(jnp.sqrt(ww @ (v - mu) ** 2)))
    return out


def _svi_check(model, lr=0.01):
    target = _svi_target(model)
    r = _fit(model, "svi")
    for k in HEADLINE[model]:
        m_star, s_star = target[k]
        m1, s1, e1, es1 = _mc(r.draws(k))
        sp = lr * DTHETA_DU[model][k](m_star)
        tol = Z * np.sqrt(e1**2 + sp**2)
        ratio, se_ratio = s1 / s_star, es1 / s_star
        band = Z * np.hypot(se_ratio, lr)
        print(f"{model.__name__} svi {k}: mean {m1:.4f} vs q* {m_star:.4f} (tol {tol:.4f}), "
              f"sd ratio to q* {ratio:.3f} (band 1 +- {band:.3f})")
        assert abs(m1 - m_star) < tol, (k, m1, m_star, tol)
        assert abs(ratio - 1.0) < band, (k, ratio, band)


def _ecs_delta(model, m=None):
    """``max sigma^2(theta)`` over the NUTS draws: the variance of HMCECS's difference
    estimator of the log-likelihood, ``N^2 / m Var_i(l_i - q_i)``, ``q_i`` the second-order
    Taylor expansion of point ``i``'s log-likelihood in the unconstrained coordinates around
    the posterior mode."""
    from numpyro.infer.util import log_likelihood, unconstrain_fn

    m = m or SUBSAMPLE
    x = jnp.asarray(_data(model))
    names = LATENT[model]
    U, constrain = _unconstrained(model)

    def ll_points(u):
        c = constrain(u)
        lp = log_likelihood(model, {k: c[i][None] for i, k in enumerate(names)}, x)
        return next(iter(lp.values()))[0]

    ref = _fit(model, "nuts")
    u_draws = []
    flat = {k: ref.draws(k).ravel() for k in names}
    for j in range(0, flat[names[0]].size, 10):  # every 10th draw: 200 points of the posterior
        u = unconstrain_fn(model, (x,), {}, {k: flat[k][j] for k in names})
        u_draws.append([float(u[k]) for k in names])
    u_draws = np.asarray(u_draws)
    mode = optimize.minimize(lambda u: float(U(jnp.asarray(u))), u_draws.mean(0),
                             method="Nelder-Mead", options={"xatol": 1e-10, "fatol": 1e-10}).x
    m0 = jnp.asarray(mode)
    l0, g0 = ll_points(m0), jax.jacfwd(ll_points)(m0)
    h0 = jax.jacfwd(jax.jacfwd(ll_points))(m0)

    def sigma2(u):
        d = u - m0
        q = l0 + g0 @ d + 0.5 * jnp.einsum("nij,i,j->n", h0, d, d)
        return x.size**2 / m * jnp.var(ll_points(u) - q)

    return float(np.max(np.asarray(jax.vmap(sigma2)(jnp.asarray(u_draws)))))


def _subsample_check(model):
    delta = _ecs_delta(model)
    print(f"{model.__name__} subsample: max sigma^2 over the posterior {delta:.3g}")
    assert delta <= 1.0, delta  # the bound below needs a small estimator variance
    _compare(model, SubsampleHMC(size=SUBSAMPLE), band=(np.exp(-delta), np.exp(delta)),
             allowance=lambda k, m, s: s * np.expm1(2.0 * delta))


@pytest.mark.slow
def test_binned_matches_nuts_student_t():
    """Binned (200 bins) vs NUTS, Beck's marginal on Student-t(3) data, N = 2000."""
    _binned_check(beck_marginal)


def test_svi_matches_its_exact_target_student_t():
    """SVI (multivariate-normal guide) vs the exact KL-optimal Gaussian, Beck's marginal,
    N = 2000 (bounds in the module docstring)."""
    _svi_check(beck_marginal)


@pytest.mark.slow
def test_subsample_matches_nuts_student_t():
    """HMCECS with 200 of 2000 points per step vs NUTS, Beck's marginal (bounds from the
    estimator's variance, module docstring)."""
    _subsample_check(beck_marginal)


@pytest.mark.slow
@pytest.mark.parametrize("method", ["binned", "svi", "subsample"])
def test_methods_match_nuts_chi2_beta(method):
    """The same comparisons for the chi-square model of beta (positive support), N = 2000."""
    if method == "binned":
        _binned_check(chi2_beta)
    elif method == "svi":
        _svi_check(chi2_beta)
    else:
        _subsample_check(chi2_beta)


# --- grid quadrature -----------------------------------------------------------
# Its draws come from the piecewise-constant density on cells of width
# h = 2 * 7 / 80 = 0.175 whitened sds: variance + h^2/12 per whitened axis, so
# sd ratio in [1, 1.0013] for a linear function of the latent point; the
# headline quantities are smooth functions of it, band [0.995, 1.005].
GRID_BAND = (0.995, 1.005)


def test_grid_matches_nuts_full_data_student_t():
    """Grid on the exact likelihood (n_bins=None) vs NUTS, Beck's marginal, N = 2000."""
    _fit(beck_marginal, "nuts")  # the NUTS reference, cached for _compare
    r = fit(beck_marginal, _data(beck_marginal), method=GridQuadrature(n_bins=None), seed=1)
    assert r.ok, r.problems
    _CACHE[("beck_marginal", repr("grid-full"))] = r
    _compare(beck_marginal, "grid-full", band=GRID_BAND)


def test_grid_binned_matches_nuts_student_t():
    """Grid on the 200-bin likelihood vs NUTS: the binned check (lost information)."""
    _binned_check(beck_marginal, method="grid")


def test_grid_log_evidence_against_direct_quadrature():
    """log p(data) of the grid against scipy's adaptive 2-D quadrature of the same
    integrand (numpyro's log joint of Beck's marginal, N = 300), to 1e-3."""
    from scipy import integrate

    x = _data(beck_marginal)[:300]
    r = fit(beck_marginal, x, method=GridQuadrature(n_bins=None), seed=3)
    xj = jnp.asarray(x)
    f = jax.jit(lambda n, ls: log_density(beck_marginal, (xj,), {}, {"n": n, "log_scale": ls})[0])
    n0, l0 = float(np.mean(r.draws("n"))), float(np.mean(r.draws("log_scale")))
    sn, sl = float(np.std(r.draws("n"))), float(np.std(r.draws("log_scale")))
    c = float(f(n0, l0))
    val, err = integrate.dblquad(lambda ls, n: np.exp(float(f(n, ls)) - c),
                                 max(1e-6, n0 - 12 * sn), n0 + 12 * sn, l0 - 12 * sl, l0 + 12 * sl,
                                 epsabs=0, epsrel=1e-7)
    assert r.info["log_evidence"] == pytest.approx(c + np.log(val), abs=1e-3)


def test_grid_refusals():
    """Grouped models, more than three latent dimensions and bad options are refused by name."""
    import numpyro
    import numpyro.distributions as dist

    from superstat.models import beck_marginal_ensembles

    def four(v):
        a = [numpyro.sample(f"a{i}", dist.Normal(0.0, 1.0)) for i in range(4)]
        numpyro.sample("v", dist.Normal(a[0] + a[1] + a[2] + a[3], 1.0), obs=v)

    four.support = "real"
    x = _data(beck_marginal)[:200]
    with pytest.raises(ValueError, match="at most 3 latent dimensions"):
        fit(four, x, method=GridQuadrature(n_bins=None))
    with pytest.raises(ValueError, match="grouped"):
        fit(beck_marginal_ensembles, x.reshape(4, 50), method="grid")
    with pytest.raises(ValueError, match="points"):
        GridQuadrature(points=2)
    with pytest.raises(ValueError, match="span"):
        GridQuadrature(span=1.0)
    with pytest.raises(TypeError, match="subsample_size"):
        fit(beck_marginal, x, method="grid", subsample_size=10)
