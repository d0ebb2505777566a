r"""Hierarchical models for independent finite ensembles (one gas = one group).

Particles of one finite gas are not independent draws of its law: they share
the ensemble's sample temperature (by which ``c`` and ``S`` are scaled) and
their collision histories overlap, so a fit that pools ``E`` ensembles of
``N`` particles as ``E N`` independent points is over-confident (measured:
the scatter of per-ensemble estimates of n is 1.2x (velocities) to 1.5x
(beta = 1/S) the i.i.d. value at ``N = 5000``; docs/theory.md §8.3). The
ensembles themselves *are* independent. These models therefore give every
ensemble ``e`` its own nuisance scale and its own shape parameter,

.. math::

    \log n_e = \log n + \tau z_e, \qquad z_e \sim \mathcal N(0, 1), \qquad
    \tau \sim \mathrm{HalfNormal}(\tau_0),

so the between-ensemble scatter is learnt from the data (a random-effects
model, non-centred), and the posterior of the population value ``n`` has the
width that ``E`` independent replicas support, whatever the correlation
inside one gas. With ``tau -> 0`` it is the pooled model.

- :func:`beck_marginal_ensembles`: Student-t of Eq. (12) per ensemble, scale
  ``s_e`` free; sites ``n``, ``tau``.
- :func:`chi2_beta_ensembles`: chi-square Eq. (10) per ensemble, mean
  ``beta0_e`` free; sites ``n``, ``tau``.
- :func:`lorentzian_tail_ensembles`: the truncated generalised Lorentzian tail
  of :func:`models.tail.lorentzian_tail` per ensemble (speeds above a common
  ``xmin`` after each ensemble is divided by its own median speed), ``b``
  shared; sites ``sigma``, ``b``, ``tau``.

Data: an ``(E, N)`` array (full likelihood), or the per-ensemble histograms of
:func:`superstat.models.observations.make_binned_ensembles` (cost per gradient ``O(E n_bins)``).
Priors: n from :func:`models.priors.n_prior`; ``log s_e ~ Normal(log guess, 3)``;
``tau ~ HalfNormal(0.1)`` (a 10% spread of n between ensembles is already
far above what is measured; the data decide below it).
"""

from __future__ import annotations

import jax.numpy as jnp
import numpyro
import numpyro.distributions as dist

from .observations import observe_ensembles
from .priors import n_prior
from .tail import LorentzianTail, tail_scale

__all__ = [
    "beck_marginal_ensembles",
    "chi2_beta_ensembles",
    "lorentzian_tail_ensembles",
    "random_effects",
    "TAU0",
]

TAU0 = 0.1


def _n_groups(data) -> int:
    shape = getattr(data, "counts", data).shape
    return int(shape[0])


def _random_effect(name: str, centre, n_groups: int):
    """``exp(log centre + tau z_e)`` with ``tau ~ HalfNormal(TAU0)``, non-centred."""
    tau = numpyro.sample("tau", dist.HalfNormal(TAU0))
    with numpyro.plate("ensembles", n_groups):
        z = numpyro.sample("z_" + name, dist.Normal(0.0, 1.0))
    return centre * jnp.exp(tau * z)


def beck_marginal_ensembles(v, *, prior: str = "gamma", prior_kwargs=None,
                            scale_guess: float = 1.0):
    """Eq. (12) per ensemble with ``n_e`` around the population ``n``: sites ``n``, ``tau``."""
    E = _n_groups(v)
    n = numpyro.sample("n", n_prior(prior, **(prior_kwargs or {})))
    n_e = _random_effect("n", n, E)
    with numpyro.plate("ensembles", E):
        log_scale = numpyro.sample("log_scale", dist.Normal(jnp.log(scale_guess), 3.0))
    observe_ensembles("v", dist.StudentT(n_e[:, None], 0.0, jnp.exp(log_scale)[:, None]), v)


beck_marginal_ensembles.support = "real"
beck_marginal_ensembles.headline = ("n", "tau")
beck_marginal_ensembles.grouped = True


def chi2_beta_ensembles(beta, *, prior: str = "gamma", prior_kwargs=None, beta_guess: float = 1.0):
    """Eq. (10) per ensemble with ``n_e`` around the population ``n``: sites ``n``, ``tau``."""
    E = _n_groups(beta)
    n = numpyro.sample("n", n_prior(prior, **(prior_kwargs or {})))
    n_e = _random_effect("n", n, E)
    with numpyro.plate("ensembles", E):
        beta0 = numpyro.sample("beta0", dist.LogNormal(jnp.log(beta_guess), 3.0))
    observe_ensembles("beta", dist.Gamma(0.5 * n_e[:, None], (0.5 * n_e / beta0)[:, None]), beta)


chi2_beta_ensembles.support = "positive"
chi2_beta_ensembles.headline = ("n", "tau")
chi2_beta_ensembles.grouped = True


def lorentzian_tail_ensembles(x, *, xmin: float):
    """Truncated Lorentzian tail per ensemble, ``sigma_e`` around ``sigma``, ``b`` shared.

    ``x``: ``(E, K)`` speeds above ``xmin`` padded with ``nan`` (or the binned
    form). Sites ``sigma``, ``b`` (``b = xmin^2 y / (1 - y)``, ``y ~ Uniform(0, 1)``:
    every ``b > 0``, :func:`models.tail.tail_scale`), ``tau``.
    """
    E = _n_groups(x)
    m = numpyro.sample("m", dist.Gamma(2.0, 0.1))  # m = 2 sigma - 1 > 0
    numpyro.deterministic("sigma", 0.5 * (m + 1.0))
    b = tail_scale(xmin)
    m_e = _random_effect("m", m, E)
    observe_ensembles("x", LorentzianTail(0.5 * (m_e[:, None] + 1.0), b, xmin), x)


lorentzian_tail_ensembles.support = "tail"
lorentzian_tail_ensembles.headline = ("sigma", "tau")
lorentzian_tail_ensembles.grouped = True


def random_effects(y, se, *, prior: str = "gamma", prior_kwargs=None, site: str = "n",
                   offset: float = 0.0):
    r"""Second stage of the two-stage hierarchical model: population value from per-ensemble
    estimates.

    ``y_e = log(theta_e - offset)`` are the per-ensemble maximum-likelihood
    estimates (on the log scale) with standard errors ``se_e`` (from the
    observed information: the Laplace approximation of each ensemble's
    likelihood), and

    .. math:: y_e \sim \mathcal N(\log(\theta - \mathrm{offset}), \sqrt{se_e^2 + \tau^2}),
       \quad \tau \sim \mathrm{HalfNormal}(\tau_0)

    (the random effect ``log theta_e - log theta`` integrated out). Sites:
    ``site`` (``theta``; prior :func:`models.priors.n_prior` for ``"n"``, and
    for ``"sigma"`` the tail models' ``2 sigma - 1 ~ Gamma(2, 0.1)``) and ``tau``.
    """
    if site == "n":
        theta = numpyro.sample("n", n_prior(prior, **(prior_kwargs or {})))
    else:
        m = numpyro.sample("m", dist.Gamma(2.0, 0.1))
        theta = numpyro.deterministic(site, 0.5 * (m + 1.0))
    tau = numpyro.sample("tau", dist.HalfNormal(TAU0))
    sd = jnp.sqrt(se * se + tau * tau)
    with numpyro.plate("ensembles", y.shape[0]):
        numpyro.sample("y", dist.Normal(jnp.log(theta - offset), sd), obs=y)


random_effects.support = "real"
random_effects.headline = ("tau",)
