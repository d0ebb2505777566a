r"""Binary mixture of inelastic Maxwell particles in 1D (docs/theory.md §3; seed Eq. (1)).

Species 1 (number fraction ``x1 = p``, mass ``m1``) and 2 (``x2 = 1 - p``, ``m2``);
every particle collides at rate 1 with a partner picked regardless of species
(``t`` counts collisions per particle). A collision changes
``v_a' = v_a - g_ab (v_a - v_b)``, ``g_ab = (1 + r_ab) m_b/(m_a + m_b)``.
Species temperatures ``T_a = m_a <v_a^2>`` obey ``dT/dt = -A T`` with

``a11 = p (1 - r11^2)/2 + (1 - p) g12 (2 - g12)``, ``a12 = (1 - p) g12^2 m1/m2``,
``a22 = (1 - p)(1 - r22^2)/2 + p g21 (2 - g21)``, ``a21 = p g21^2 m2/m1``,
``A = [[a11, -a12], [-a21, a22]]``. The late-time state has ``T1/T2 = R``, the
positive root of ``a21 R^2 + (a11 - a22) R - a12 = 0``, and both temperatures
decay at the common rate ``lambda = a11 - a12/R`` (the smallest eigenvalue of
``A``). Both species then share one tail exponent ``s``: ``P_a(c) ~ c^-(s+1)``,
with ``s > 2`` the non-trivial root of ``rho(K(s)) = 1 - s lambda/2``,
``K(s)_ab = delta_ab sum_c x_c |1 - g_ac|^s + x_b g_ab^s`` (``s = 2`` is always a root).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from superstat.theory._checks import check_positive_all, check_range_all

__all__ = [
    "mixture_rates",
    "mixture_temperature_ratio",
    "mixture_cooling_rate",
    "mixture_tail_exponent",
]


def _check(m1, m2, p, r11, r22, r12):
    check_positive_all("m1", m1)
    check_positive_all("m2", m2)
    check_range_all("p", p, 0.0, 1.0, lo_open=True, hi_open=True)
    for name, val in (("r11", r11), ("r22", r22), ("r12", r12)):
        check_range_all(name, val, 0.0, 1.0)


def _g(m1, m2, r12):
    g12 = (1.0 + r12) * m2 / (m1 + m2)
    g21 = (1.0 + r12) * m1 / (m1 + m2)
    return g12, g21


def mixture_rates(m1, m2, p, r11, r22, r12):
    """The rate coefficients ``(a11, a12, a21, a22)`` of the species temperatures.

    ``dT1/dt = -a11 T1 + a12 T2``, ``dT2/dt = a21 T1 - a22 T2`` (t: collisions
    per particle; ``T_a = m_a <v_a^2>``). ``p`` in (0, 1), restitutions in [0, 1].
    """
    _check(m1, m2, p, r11, r22, r12)
    return _rates(m1, m2, p, r11, r22, r12)


def _rates(m1, m2, p, r11, r22, r12):
    g12, g21 = _g(m1, m2, r12)
    a11 = p * (1.0 - r11**2) / 2.0 + (1.0 - p) * g12 * (2.0 - g12)
    a12 = (1.0 - p) * g12**2 * m1 / m2
    a22 = (1.0 - p) * (1.0 - r22**2) / 2.0 + p * g21 * (2.0 - g21)
    a21 = p * g21**2 * m2 / m1
    return a11, a12, a21, a22


def _ratio_and_rate(m1, m2, p, r11, r22, r12):
    a11, a12, a21, a22 = _rates(m1, m2, p, r11, r22, r12)
    disc = jnp.sqrt((a11 - a22) ** 2 + 4.0 * a12 * a21)
    lam = 0.5 * (a11 + a22 - disc)
    # R = 2 a12 / ((a11 - a22) + disc): the positive root, without cancellation when a11 > a22
    den = (a11 - a22) + disc
    R_a = 2.0 * a12 / jnp.where(den > 0, den, 1.0)
    R_b = (disc - (a11 - a22)) / (2.0 * jnp.where(a21 > 0, a21, 1.0))
    R = jnp.where(a11 - a22 >= 0, R_a, R_b)
    return R, lam


def mixture_temperature_ratio(m1, m2, p, r11, r22, r12):
    """Late-time ratio ``R = T1/T2`` (positive root of ``a21 R^2 + (a11 - a22) R - a12 = 0``).

    Equipartition (``R = 1``) fails in general: the zeroth law does not hold.

    Example::

        >>> round(float(mixture_temperature_ratio(1.0, 1.0, 0.5, 0.8, 0.8, 0.8)), 12)
        1.0
    """
    _check(m1, m2, p, r11, r22, r12)
    return _ratio_and_rate(m1, m2, p, r11, r22, r12)[0]


def mixture_cooling_rate(m1, m2, p, r11, r22, r12):
    """Common decay rate ``lambda = a11 - a12/R`` of both temperatures, ``T_a ~ exp(-lambda t)``."""
    _check(m1, m2, p, r11, r22, r12)
    return _ratio_and_rate(m1, m2, p, r11, r22, r12)[1]


def _tail_balance(s, m1, m2, p, r11, r22, r12, lam):
    g11 = (1.0 + r11) / 2.0
    g22 = (1.0 + r22) / 2.0
    g12, g21 = _g(m1, m2, r12)
    x1, x2 = p, 1.0 - p
    k11 = x1 * jnp.abs(1.0 - g11) ** s + x2 * jnp.abs(1.0 - g12) ** s + x1 * g11**s
    k22 = x1 * jnp.abs(1.0 - g21) ** s + x2 * jnp.abs(1.0 - g22) ** s + x2 * g22**s
    k12 = x2 * g12**s
    k21 = x1 * g21**s
    rho = 0.5 * (k11 + k22 + jnp.sqrt((k11 - k22) ** 2 + 4.0 * k12 * k21))
    return rho - 1.0 + 0.5 * s * lam


def mixture_tail_exponent(m1, m2, p, r11, r22, r12, *, s_max=200.0):
    """Common tail exponent ``s`` of the mixture: ``P_a(c) ~ |c|^-(s+1)`` for both species.

    The root ``s > 2`` of ``rho(K(s)) = 1 - s lambda/2`` (``rho``: Perron eigenvalue).
    One species (equal masses and restitutions) gives ``s = 3`` exactly. Found by a
    scan of ``[2, s_max]`` for the first sign change followed by bisection;
    ``inf`` if none below ``s_max`` (elastic limit). Differentiable (implicit function).
    Status: derived from the small-k expansion (docs/theory.md §3.3); the exponent itself
    has not yet been checked against a simulation.
    """
    _check(m1, m2, p, r11, r22, r12)
    check_positive_all("s_max - 2", s_max - 2.0)
    return _tail_exponent(m1, m2, p, r11, r22, r12, s_max)


@jax.jit
def _tail_exponent(m1, m2, p, r11, r22, r12, s_max):
    args = jnp.broadcast_arrays(
        *[jnp.asarray(x, dtype=jnp.result_type(float, x)) for x in (m1, m2, p, r11, r22, r12)]
    )
    sargs = [jax.lax.stop_gradient(a) for a in args]
    lam_s = _ratio_and_rate(*sargs)[1]
    grid = 2.0 + jnp.exp(jnp.linspace(jnp.log(1e-3), jnp.log(s_max - 2.0), 400))
    vals = jax.vmap(lambda s: _tail_balance(s, *sargs, lam_s))(grid)  # (400, ...)
    neg0 = vals[0] < 0  # expected sign just above the trivial root
    change = (vals[1:] < 0) != neg0
    idx = jnp.argmax(change, axis=0)
    found = jnp.any(change, axis=0)
    lo = grid[idx]
    hi = grid[jnp.minimum(idx + 1, grid.shape[0] - 1)]

    def body(_, lohi):
        lo, hi = lohi
        mid = 0.5 * (lo + hi)
        same = (_tail_balance(mid, *sargs, lam_s) < 0) == neg0
        return jnp.where(same, mid, lo), jnp.where(same, hi, mid)

    lo, hi = jax.lax.fori_loop(0, 60, body, (lo, hi))
    s0 = jax.lax.stop_gradient(jnp.where(found, 0.5 * (lo + hi), 3.0))
    dF = jax.grad(lambda s: jnp.sum(_tail_balance(s, *sargs, lam_s)))(s0)
    lam = _ratio_and_rate(*args)[1]
    s = s0 - _tail_balance(s0, *args, lam) / jnp.where(dF == 0, 1.0, dF)
    return jnp.where(found, s, jnp.inf)
