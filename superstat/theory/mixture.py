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

from typing import NamedTuple

import jax
import jax.numpy as jnp

from superstat.theory._checks import check_positive_all, check_range_all

__all__ = [
    "mixture_rates",
    "mixture_temperature_ratio",
    "mixture_cooling_rate",
    "mixture_tail_exponent",
    "SpeciesTheory",
    "NO_STUDENT_T",
    "mixture_species_theory",
    "channel_rates",
    "channel_theory",
]


class SpeciesTheory(NamedTuple):
    """What the theory says about one species of a scene (no simulation involved).

    ``tail_exponent`` s (``P_a(c) ~ |c|^-(s+1)``); ``n_theory = s`` and
    ``sigma_theory = (s + 1)/2``, the Beck test's n and sigma if Eq. (18) held;
    ``student_t_law``: whether its velocity law is a Student-t (beta
    chi-square); ``note``: the plain statement for the report; ``extra``:
    scene quantities (temperature ratio, theta, tail amplitude, ...).
    """

    name: str
    tail_exponent: float
    n_theory: float
    sigma_theory: float
    student_t_law: bool
    note: str
    extra: dict


NO_STUDENT_T = (
    "no Student-t law: the theory gives this species no chi-square beta (its S "
    "recursion is not the pure gas's), so n from the velocities, n from beta and "
    "2 sigma - 1 need not agree; the intervals test a model that does not hold, "
    "and they converge to the pseudo-true values ('truth'), not to n_theory, "
    "which only the far tail reaches"
)
"""The report's note for a species without a Student-t law (docs/theory.md §10.1)."""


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


def mixture_species_theory(scene) -> dict:
    """``{"1", "2": SpeciesTheory}`` of a :class:`~superstat.scenes.Mixture` (§3.2-3.3).

    Common tail exponent :func:`mixture_tail_exponent`; ``extra``: the late-time
    ``T1/T2``, the cooling rate and the temperature relaxation rate ``mu2 - mu1``
    (the gap between the eigenvalues of the rate matrix) and its inverse. Only
    equal masses and restitutions (the pure gas) have a Student-t law.
    """
    import numpy as np

    args = tuple(float(getattr(scene, f)) for f in ("m1", "m2", "p", "r11", "r22", "r12"))
    m1, m2, p, r11, r22, r12 = args
    s = float(mixture_tail_exponent(*args))
    R = float(mixture_temperature_ratio(*args))
    lam = float(mixture_cooling_rate(*args))
    a11, a12, a21, a22 = (float(x) for x in mixture_rates(*args))
    ev = np.sort(np.linalg.eigvals(np.array([[a11, -a12], [-a21, a22]])).real)
    pure = m1 == m2 and r11 == r22 == r12
    extra = {
        "temperature_ratio_T1_over_T2": R,
        "cooling_rate": lam,
        "temperature_relaxation_rate": float(ev[1] - ev[0]),
        "temperature_relaxation_time": float(1.0 / (ev[1] - ev[0])),
    }
    note = ("this mixture is the pure gas (equal masses and restitutions): Student-t, n = 3"
            if pure else NO_STUDENT_T)
    return {name: SpeciesTheory(name, s, s, 0.5 * (s + 1.0), pure, note, extra)
            for name in ("1", "2")}


def channel_rates(channels):
    """The matrix ``B`` of ``d<v_a^2>/dt = -sum_b B_ab <v_b^2>`` from a scene's channels.

    ``B_ab = delta_ab (1 - sum_c w_ac (1 - g_ac)^2) - w_ab g_ab^2``: the second
    moment of the Boltzmann equation of docs/theory.md §10.2 (distinct particles
    uncorrelated, zero mean velocities). A float64 numpy array (species x species).
    For a :class:`~superstat.scenes.Mixture` it is :func:`mixture_rates` in the
    variances, ``[[a11, -a12 m2/m1], [-a21 m1/m2, a22]]``.
    """
    import numpy as np

    w = np.asarray(channels.weight, dtype=np.float64)
    g = np.asarray(channels.g, dtype=np.float64)
    return np.diag(1.0 - np.sum(w * (1.0 - g) ** 2, axis=1)) - w * g**2


def _reach(w, g, a):
    """The species ``a`` depends on: itself and, transitively, those it meets with g > 0."""
    seen, todo = {a}, [a]
    while todo:
        b = todo.pop()
        for c in range(w.shape[0]):
            if w[b, c] > 0 and g[b, c] != 0 and c not in seen:
                seen.add(c)
                todo.append(c)
    return sorted(seen)


def _channel_tail(w, g, lam, s_max=200.0):
    import numpy as np

    def f(s):
        k = np.diag(np.sum(w * np.abs(1.0 - g) ** s, axis=1)) + w * np.abs(g) ** s
        return float(np.max(np.abs(np.linalg.eigvals(k)))) - 1.0 + 0.5 * s * lam

    grid = 2.0 + np.exp(np.linspace(np.log(1e-3), np.log(s_max - 2.0), 400))
    vals = np.array([f(s) for s in grid])
    change = np.nonzero((vals[1:] < 0) != (vals[0] < 0))[0]
    if change.size == 0:
        return float("inf")
    lo, hi = grid[change[0]], grid[change[0] + 1]
    neg0 = vals[0] < 0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if (f(mid) < 0) == neg0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def channel_theory(scene) -> dict:
    """``{species: SpeciesTheory}`` of any Maxwell scene, from its channels alone.

    For each species ``a``, over the species it depends on (itself and those it
    meets, transitively: an impurity depends on the fluid, the fluid not on the
    impurity): the cooling rate ``lambda``, the smallest eigenvalue of
    :func:`channel_rates` (``T_a ~ exp(-lambda t)`` at late times), and the tail
    exponent ``s > 2``, the first root above the trivial ``s = 2`` of
    ``rho(K(s)) = 1 - s lambda/2``, ``K(s)_ab = delta_ab sum_c w_ac |1 - g_ac|^s +
    w_ab |g_ab|^s`` (docs/theory.md §3.3; for a mixture it is
    :func:`mixture_tail_exponent`, for an impurity the Kesten root of §4.5 or
    the fluid's 3). ``extra``: the cooling rate and ``T_a/T_first`` of the late
    state (the eigenvector of ``lambda``, ``T_a = m_a <v_a^2>``). Only a
    one-species scene is given a Student-t law.
    """
    import numpy as np

    ch = scene.channels()
    w = np.asarray(ch.weight, dtype=np.float64)
    g = np.asarray(ch.g, dtype=np.float64)
    B = channel_rates(ch)
    masses = np.array([float(m) for m in scene.masses])
    out = {}
    for a, name in enumerate(ch.names):
        idx = _reach(w, g, a)
        sub = np.ix_(idx, idx)
        ev, vec = np.linalg.eig(B[sub])
        j = int(np.argmin(ev.real))
        lam = float(ev[j].real)
        v2 = np.abs(vec[:, j].real)
        temps = masses[idx] * v2
        s = float(_channel_tail(w[sub], g[sub], lam))
        one = len(ch.names) == 1
        extra = {"cooling_rate": lam,
                 "temperature_ratios": {ch.names[i]: float(t / temps[0])
                                        for i, t in zip(idx, temps, strict=True)}}
        note = ("one species: the pure gas's Student-t law" if one else NO_STUDENT_T)
        out[name] = SpeciesTheory(name, s, s, 0.5 * (s + 1.0), one, note, extra)
    return out
