"""Sum of Lorentzian powers, Eq. (3): impurity and mixture velocity laws.

``P(c) = sum_{m=2}^{M} B^(m) (1 + (c/v0)^2)^-m / v0``, the form of Ben-Naim &
Krapivsky (2002) for impurities in a granular fluid (seed Eq. (3)). Each power
is a normalisable density: ``(1 + x^2)^-m`` integrates to
``I_m = sqrt(pi) Gamma(m - 1/2) / Gamma(m)`` and is a Student-t with
``2m - 1`` degrees of freedom and scale ``1/sqrt(2m - 1)``. The model writes
P as a mixture with weights ``w_m = B^(m) I_m`` (Dirichlet(1,...,1) prior), so
it assumes every B^(m) >= 0; it reports ``B2, B3, ...``, in units where P is
normalised with v0 = 1. The leading tail is set by the lowest m with
``B^(m) > 0``: a tiny B^(2) makes the sampled range look like the m = 3 term,
sigma ~ 3 (the seed's Appendix B).

Prior on the scale: ``log v0 ~ Normal(log(scale_guess), 3)``.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import numpyro
import numpyro.distributions as dist
from jax.scipy.special import gammaln

from .observations import observe

__all__ = ["lorentzian_sum", "lorentzian_norm"]


def lorentzian_norm(m):
    """I_m = integral of (1 + x^2)^-m over the real line."""
    m = jnp.asarray(m, dtype=jnp.result_type(float))
    return jnp.exp(0.5 * jnp.log(jnp.pi) + gammaln(m - 0.5) - gammaln(m))


def lorentzian_sum(v, *, m_max: int = 4, scale_guess: float = 1.0):
    """Mixture of Lorentzian powers m = 2..m_max: sites ``w``, ``v0``; derived ``B2``..."""
    ms = np.arange(2, m_max + 1)
    w = numpyro.sample("w", dist.Dirichlet(jnp.ones(ms.size)))
    log_v0 = numpyro.sample("log_v0", dist.Normal(jnp.log(scale_guess), 3.0))
    v0 = jnp.exp(log_v0)
    numpyro.deterministic("v0", v0)
    norms = lorentzian_norm(ms)
    for i, m in enumerate(ms):
        numpyro.deterministic(f"B{m}", w[i] / norms[i])
    dfs = jnp.asarray(2.0 * ms - 1.0)
    comps = dist.StudentT(dfs, 0.0, v0 / jnp.sqrt(dfs))
    observe("v", dist.MixtureSameFamily(dist.Categorical(probs=w), comps), v)


lorentzian_sum.support = "real"
lorentzian_sum.headline = ("B2", "B3", "v0")
