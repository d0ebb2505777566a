r"""Derived sources of beta (Sattin and Salasnich): Eq. (8) from a relative velocity.

At each renewal (rate :math:`1/\tau`) a path meets a partner; with
:math:`v_{rel} = v_i - v_j` the temperature becomes, Eq. (8),

.. math:: T = 1/\beta = f_{ab}^2 v_{rel}^2 / \gamma ,

or :math:`T = \mathrm{scale}\; v_{rel}^2` when ``scale`` is given: the limit
:math:`\gamma \to 0` at fixed ratio (8), where the scale of :math:`\beta` is a
free constant. ``gamma`` is the simulation's (pass it to
:func:`simulate_langevin`); a source may repeat it, and then the two must agree.
A :math:`v_{rel} = 0` gives :math:`T = 0` (:math:`\beta = \infty`), which the
integrators handle without dividing by zero.

Example::

    src = DerivedFromDensity("gaussian", v0=1.0, tau=100.0)   # Eq. (19)-(20): K0 law
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from superstat._pytree import pytree_dataclass, static_field
from superstat._validation import check_array, check_choice, is_concrete, is_number
from superstat.langevin._checks import positive_if_number, range_if_number
from superstat.langevin._gamma import log_gamma_variates
from superstat.langevin.beck import _Source

__all__ = ["DerivedFromDensity", "FromSamples", "derived_temperature"]

_DENSITIES = ("student_t", "gaussian")


def derived_temperature(v_rel, *, f_ab, gamma, scale):
    r"""T = 1/beta from a relative velocity, Eq. (8): :math:`T = f_{ab}^2 v_{rel}^2 / \gamma`.

    With ``scale`` given, :math:`T = \mathrm{scale}\; v_{rel}^2`: the limit
    :math:`\gamma \to 0` at fixed ratio (8), where the scale of beta is a free
    constant. Units as in :func:`~superstat.langevin.simulate_langevin` (T is a
    velocity variance, unit mass; ``gamma`` a rate).

    Example::

        >>> float(derived_temperature(2.0, f_ab=1.0, gamma=4.0, scale=None))
        1.0
    """
    c = (f_ab * f_ab) / gamma if scale is None else scale
    return c * v_rel * v_rel


def _check_common(src):
    positive_if_number("f_ab", src.f_ab)
    positive_if_number("tau", src.tau)
    if src.scale is not None:
        positive_if_number("scale", src.scale)
    if src.gamma is not None:
        positive_if_number("gamma", src.gamma)


@pytree_dataclass
class DerivedFromDensity(_Source):
    r""":math:`v_i, v_j` drawn independently from a given velocity law, Eq. (14)-(20).

    ``density="student_t"``: :math:`P(v) \propto [1 + (v/v_0)^2]^{-\sigma}`,
    Eq. (14) (a Student-t with :math:`2\sigma - 1` degrees of freedom and scale
    :math:`v_0/\sqrt{2\sigma-1}`; needs :math:`\sigma > 1/2`).
    ``density="gaussian"``: :math:`P(v) \propto e^{-v^2/(2 v_0^2)}` (``sigma``
    unused). Then :math:`v_{rel} \sim \mathcal N(0, 2v_0^2)` and for
    :math:`\gamma\tau \gg 1` the stationary law is Eq. (20),
    :math:`(a/\pi) K_0(a|v|)` with :math:`a = \sqrt{\gamma}/(\sqrt 2 f_{ab} v_0)`
    (i.e. :math:`\beta_0 = \gamma / (4 f_{ab}^2 v_0^2)` in Eq. (20)).
    """

    density: str = static_field("student_t")
    sigma: float = 2.0
    v0: float = 1.0
    f_ab: float = 1.0
    tau: float = 1.0
    scale: float | None = None
    gamma: float | None = None

    def __post_init__(self):
        check_choice("density", self.density, _DENSITIES)
        if self.density == "student_t":
            range_if_number("sigma", self.sigma, 0.5, None, lo_open=True)
        positive_if_number("v0", self.v0)
        _check_common(self)

    def _draw_v(self, key, shape, dtype):
        v0 = jnp.asarray(self.v0, dtype)
        if self.density == "gaussian":
            return v0 * jax.random.normal(key, shape, dtype)
        nu = 2 * jnp.asarray(self.sigma, dtype) - 1
        kz, kg = jax.random.split(key)
        # Student-t with nu dof over sqrt(nu): Z / sqrt(2 G), G ~ Gamma(nu/2)
        lg = log_gamma_variates(kg, nu / 2, shape, dtype)
        return v0 * jax.random.normal(kz, shape, dtype) * jnp.exp(-0.5 * (lg + jnp.log(2.0)))

    def draw_T(self, key, v, size, gamma, dtype):
        vv = self._draw_v(key, (2, size), dtype)
        return derived_temperature(vv[0] - vv[1], f_ab=self.f_ab, gamma=gamma, scale=self.scale)


@pytree_dataclass
class FromSamples(_Source):
    r""":math:`v_i, v_j` drawn (with replacement) from given velocity samples.

    ``velocities``: any array (flattened), e.g. a snapshot of the collision Monte
    Carlo. If ``partner_velocities`` is given, :math:`v_i` comes from
    ``velocities`` and :math:`v_j` from ``partner_velocities`` (an impurity
    meeting the fluid, Eq. (21)-(22)); otherwise both come from ``velocities``,
    at two different indices. ``partner_f`` (same shape as the partner pool)
    gives a per-partner :math:`f_{ab}` (a mixture, where :math:`f_{ab}` depends
    on the partner's species); otherwise ``f_ab`` is used.
    """

    velocities: jax.Array = None
    partner_velocities: jax.Array | None = None
    partner_f: jax.Array | None = None
    f_ab: float = 1.0
    tau: float = 1.0
    scale: float | None = None
    gamma: float | None = None

    def __post_init__(self):
        if self.velocities is None:
            raise ValueError("velocities must be given (an array of velocity samples)")
        for name in ("velocities", "partner_velocities", "partner_f"):
            val = getattr(self, name)
            if val is None and name != "velocities":
                continue
            if not is_concrete(val) or not _is_array_like(val):
                continue
            min_size = 2 if (name == "velocities" and self.partner_velocities is None) else 1
            arr = check_array(name, val, min_size=min_size)
            object.__setattr__(self, name, jnp.asarray(arr).reshape(-1))
        if _is_array_like(self.partner_f) and is_concrete(self.partner_f):
            pool = self.velocities if self.partner_velocities is None else self.partner_velocities
            if _is_array_like(pool) and np.size(pool) != np.size(self.partner_f):
                raise ValueError(
                    f"partner_f must have one value per partner velocity ({np.size(pool)}), "
                    f"got {np.size(self.partner_f)}"
                )
            if np.any(np.asarray(self.partner_f) < 0):
                raise ValueError("partner_f must be >= 0")
        _check_common(self)

    def draw_T(self, key, v, size, gamma, dtype):
        ki, kj = jax.random.split(key)
        pool_i = jnp.asarray(self.velocities, dtype)
        m = pool_i.shape[0]
        i = jax.random.randint(ki, (size,), 0, m)
        if self.partner_velocities is None:
            pool_j = pool_i
            j = (i + jax.random.randint(kj, (size,), 1, m)) % m
        else:
            pool_j = jnp.asarray(self.partner_velocities, dtype)
            j = jax.random.randint(kj, (size,), 0, pool_j.shape[0])
        f = self.f_ab if self.partner_f is None else jnp.asarray(self.partner_f, dtype)[j]
        return derived_temperature(pool_i[i] - pool_j[j], f_ab=f, gamma=gamma, scale=self.scale)


def _is_array_like(x):
    return isinstance(x, (np.ndarray, jax.Array, list, tuple)) or is_number(x)
