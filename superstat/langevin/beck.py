r"""Beck's sources of beta: a prescribed law, renewed at rate 1/tau.

Each source keeps the temperature :math:`T = 1/\beta` of every path (never
:math:`\beta` itself, so that :math:`T = 0` is representable) and, at the
events of a Poisson process of rate :math:`1/\tau`, replaces it by a fresh,
independent draw from its law (Beck, Phys. Rev. Lett. 87, 180601 (2001)).
Units: :math:`T` is the variance of the velocity in local equilibrium
(mass and Boltzmann constant 1), :math:`\tau` is in the time units of the
simulation (the same units as :math:`1/\gamma`).

Example::

    src = BeckChiSquare(n=3.0, beta0=3.0, tau=100.0)   # Eq. (10); marginal Eq. (2)
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from superstat._pytree import pytree_dataclass
from superstat.langevin._checks import positive_if_number
from superstat.langevin._gamma import log_gamma_variates

__all__ = ["FixedBeta", "BeckChiSquare", "InverseChiSquare", "LogNormal"]


class _Source:
    """Shared interface: ``init_T(key, v, size, gamma, dtype)`` and
    ``draw_T(key, v, size, gamma, dtype)`` return ``size`` fresh temperatures
    (``v`` is the current ensemble, read only by :class:`SelfConsistent`);
    ``renews`` says whether T is renewed at rate 1/tau;
    ``needs_ensemble`` whether draws read the current velocities."""

    renews = True
    needs_ensemble = False

    def init_T(self, key, v, size, gamma, dtype):
        return self.draw_T(key, v, size, gamma, dtype)


@pytree_dataclass
class FixedBeta(_Source):
    r"""A constant :math:`\beta` (plain Ornstein-Uhlenbeck process), stationary variance 1/beta."""

    beta: float = 1.0
    renews = False

    def __post_init__(self):
        positive_if_number("beta", self.beta)

    def draw_T(self, key, v, size, gamma, dtype):
        return jnp.full((size,), 1.0 / jnp.asarray(self.beta, dtype), dtype)


@pytree_dataclass
class BeckChiSquare(_Source):
    r"""Chi-square :math:`\beta` with ``n`` degrees of freedom and mean ``beta0``, Eq. (10).

    For :math:`\gamma\tau \gg 1` the stationary velocity law is the Student-t
    marginal of Eq. (12), :math:`\propto (1 + \beta_0 v^2/n)^{-(n+1)/2}`.
    Drawn as :math:`\log\beta = \log\beta_0 - \log(n/2) + \log G`,
    :math:`G \sim \mathrm{Gamma}(n/2)` (batch Marsaglia-Tsang, in log space), so very small
    :math:`\beta` does not underflow.
    """

    n: float = 3.0
    beta0: float = 1.0
    tau: float = 1.0

    def __post_init__(self):
        positive_if_number("n", self.n)
        positive_if_number("beta0", self.beta0)
        positive_if_number("tau", self.tau)

    def draw_T(self, key, v, size, gamma, dtype):
        half_n = jnp.asarray(self.n, dtype) / 2
        lg = log_gamma_variates(key, half_n, (size,), dtype)
        log_beta = jnp.log(jnp.asarray(self.beta0, dtype)) - jnp.log(half_n) + lg
        return jnp.exp(-log_beta)


@pytree_dataclass
class InverseChiSquare(_Source):
    r"""Inverse-chi-square :math:`\beta` (Beck & Cohen, Physica A 322, 267 (2003)).

    Density :math:`f(\beta) = \frac{\beta_0}{\Gamma(n/2)} (n\beta_0/2)^{n/2}
    \beta^{-n/2-2} e^{-n\beta_0/(2\beta)}`, so that :math:`\langle\beta\rangle = \beta_0`;
    equivalently :math:`T = 1/\beta \sim \mathrm{Gamma}(\text{shape } n/2 + 1,
    \text{rate } n\beta_0/2)`, which is how it is drawn.
    """

    n: float = 3.0
    beta0: float = 1.0
    tau: float = 1.0

    def __post_init__(self):
        positive_if_number("n", self.n)
        positive_if_number("beta0", self.beta0)
        positive_if_number("tau", self.tau)

    def draw_T(self, key, v, size, gamma, dtype):
        n = jnp.asarray(self.n, dtype)
        lg = log_gamma_variates(key, n / 2 + 1, (size,), dtype)
        return jnp.exp(lg) / (n * jnp.asarray(self.beta0, dtype) / 2)


@pytree_dataclass
class LogNormal(_Source):
    r"""Log-normal :math:`\beta`: :math:`\log\beta \sim \mathcal N(\mu, s^2)`.

    So :math:`\langle\beta\rangle = e^{\mu + s^2/2}`; drawn as
    :math:`T = e^{-\mu - s Z}`.
    """

    mu: float = 0.0
    s: float = 1.0
    tau: float = 1.0

    def __post_init__(self):
        from superstat.langevin._checks import range_if_number

        range_if_number("mu", self.mu)
        positive_if_number("s", self.s)
        positive_if_number("tau", self.tau)

    def draw_T(self, key, v, size, gamma, dtype):
        z = jax.random.normal(key, (size,), dtype)
        return jnp.exp(-(jnp.asarray(self.mu, dtype) + jnp.asarray(self.s, dtype) * z))
