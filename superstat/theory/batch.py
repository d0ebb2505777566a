r"""The discrete-step ("batch") inelastic Maxwell scheme: its own stationary state.

Scheme: at every step a fraction ``f`` of the particles is paired at random
and each pair collides once, ``v_i' = p v_i + q v_j`` (``p = (1 - r)/2``,
``q = 1 - p``); ``f -> 0`` with ``t = f * steps`` is the Poisson (Boltzmann)
dynamics, ``f = 1`` makes every particle collide exactly once per step.
Mean-field (``N -> inf``) characteristic function per step:
``F'(k) = (1 - f) F(k) + f F(p k) F(q k)``. The temperature shrinks by
``lambda^2 = 1 - f (1 - r^2)/2`` per step, and the scaled (unit-variance) state
``G(k) = F(k / sqrt(T))`` is stationary when

.. math:: G(\lambda k) = (1 - f) G(k) + f\, G(p k)\, G(q k).

Derivation: ``T' = (1 - f) T + f (p^2 + q^2) T`` gives ``lambda``; substitute
``F(k) = G(k sqrt T)`` into the step map and rename ``k``.

Small-``k`` analysis: ``G = 1 - k^2/2 + A |k|^s + ...`` balances the
non-analytic term when ``lambda^s = 1 - f + f (p^s + q^s)``; the velocity
density then has the tail ``P(c) ~ |c|^-(s+1)``. Facts (derived and checked
in the tests): ``s -> 3`` as ``f -> 0`` (Eq. (2)); ``s = 4`` exactly at
``f = 1/2`` for every ``r``; ``s`` grows without bound as ``f -> 1``, where no
root exists and the stationary state is the Gaussian. The fourth moment of the
stationary state is finite iff ``s > 4`` (``f > 1/2``), and then the flatness is
``3 / (2 f - 1)`` whatever ``r``.

Basin (the honest statement): at ``f = 1`` a Gaussian stays Gaussian, and
any finite-variance start has its excess flatness multiplied by
``(p^4 + q^4)/(p^2 + q^2)^2 < 1`` per step, so the Gaussian attracts it: the
``c^-4`` law is never reached at ``f = 1``. For ``0 < f < 1`` a Gaussian start
is not stationary and the iteration approaches the power-law state above,
slowly (the distance decays algebraically, like the ``1/t`` of the
continuous-time gas), which :func:`batch_stationary_cf` measures.
For ``r = 1`` the collision is an exchange, every law is stationary and
nothing is selected: the functions here refuse ``r = 1``.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from superstat._validation import check_int, check_range, is_concrete
from superstat.theory._checks import check_range_all
from superstat.theory._special import interp_uniform_cubic

__all__ = [
    "batch_tail_exponent",
    "batch_velocity_tail_exponent",
    "batch_stationary_flatness",
    "batch_flatness_after",
    "batch_stationary_cf",
    "batch_cf_step",
    "batch_temperature_factor",
]


def _check_fr(f, r, *, r_open=True):
    check_range_all("f", f, 0.0, 1.0)
    if r_open:
        try:
            check_range_all("r", r, 0.0, 1.0, hi_open=True)
        except ValueError as exc:
            raise ValueError(
                f"{exc}; at r = 1 collisions only exchange velocities, every law is stationary "
                "and no tail exponent is selected"
            ) from None
    else:
        check_range_all("r", r, 0.0, 1.0)


def batch_temperature_factor(f, r):
    """Factor by which ``T`` shrinks per step when a fraction ``f`` of particles collide.

    ``T_(k+1) = T_k (1 - f (1 - r^2)/2)``: a colliding particle's new
    variance is ``(p^2 + q^2) T = (1 - (1 - r^2)/2) T`` (mean-field;
    docs/theory.md §2.2). This is ``lambda^2`` of the module docstring.
    """
    check_range_all("f", f, 0.0, 1.0)
    check_range_all("r", r, 0.0, 1.0)
    return 1.0 - jnp.asarray(f) * (1.0 - jnp.asarray(r) ** 2) / 2.0


def _phi(x):
    """``-log1p(-x) - x = x^2/2 + x^3/3 + ...`` for ``0 <= x < 1``, without cancellation."""
    small = x < 0.1
    xs = jnp.where(small, x, 0.05)
    xb = jnp.where(small, 0.5, x)
    series = sum(xs**k / k for k in range(18, 1, -1))
    return jnp.where(small, series, -jnp.log1p(-xb) - xb)


def _psi(x):
    """``exp(-x) - 1 + x = x^2/2 - x^3/6 + ...`` for ``x >= 0``, without cancellation."""
    small = x < 0.1
    xs = jnp.where(small, x, 0.05)
    xb = jnp.where(small, 0.5, x)
    fact = [math.factorial(k) for k in range(13)]
    series = sum((-xs) ** k / fact[k] for k in range(12, 1, -1))
    return jnp.where(small, series, jnp.expm1(-xb) + xb)


def _balance(s, f, r):
    r"""``H(s) = 1 - p^s - q^s - (1 - lambda^s)/f``; its root ``s > 2`` is the tail exponent.

    ``H > 0`` on ``(2, s*)`` and ``< 0`` above; at ``f = 0`` the bracket is ``s a/2``.
    Computed without the cancellation of ``1 - q^s`` against ``(1 - lambda^s)/f``
    (both about ``s p`` while ``H`` is about ``s p^2``, which lost every digit
    near ``r = 1``): with ``A = -s log(1 - p)``, ``B = -(s/2) log(1 - 2 f p q)``,
    ``phi(x) = -log(1 - x) - x``, ``psi(x) = e^{-x} - 1 + x``, exactly

    .. math:: H = s\,[p^2 + \phi(p) - \phi(2fpq)/(2f)] - \psi(A) + \psi(B)/f - p^s,

    using ``p - pq = p^2``; every term is of order ``p^2`` (``f -> 0``: the
    ``phi(2fpq)`` and ``psi(B)`` terms vanish).
    """
    p = (1.0 - r) / 2.0
    q = 1.0 - p
    fpos = f > 0
    fs = jnp.where(fpos, f, 1.0)
    x = 2.0 * fs * p * q
    A = -s * jnp.log1p(-p)
    B = -0.5 * s * jnp.log1p(-x)
    cool_terms = jnp.where(fpos, -s * _phi(x) / (2.0 * fs) + _psi(B) / fs, 0.0)
    return s * (p * p + _phi(p)) - _psi(A) + cool_terms - p**s


@jax.jit
def _root_exponent(f, r):
    f = jnp.asarray(f, dtype=jnp.result_type(float, f))
    r = jnp.asarray(r, dtype=f.dtype)
    f, r = jnp.broadcast_arrays(f, r)
    fs = jax.lax.stop_gradient(f)
    rs = jax.lax.stop_gradient(r)
    lo = jnp.full(f.shape, jnp.log(1e-4), dtype=f.dtype)  # log(s - 2)
    hi = jnp.full(f.shape, jnp.log(1e6), dtype=f.dtype)

    def body(_, lohi):
        lo, hi = lohi
        mid = 0.5 * (lo + hi)
        pos = _balance(2.0 + jnp.exp(mid), fs, rs) > 0
        return jnp.where(pos, mid, lo), jnp.where(pos, hi, mid)

    lo, hi = jax.lax.fori_loop(0, 80, body, (lo, hi))
    s0 = 2.0 + jnp.exp(0.5 * (lo + hi))
    no_root = _balance(2.0 + jnp.exp(jnp.log(1e6)), fs, rs) >= 0
    # implicit-function gradient: one Newton step with the derivative held fixed
    s0 = jax.lax.stop_gradient(jnp.where(no_root, 3.0, s0))
    dH = jax.lax.stop_gradient(jax.grad(lambda s: jnp.sum(_balance(s, fs, rs)))(s0))
    s = s0 - _balance(s0, f, r) / jnp.where(dH == 0, 1.0, dH)
    return jnp.where(no_root, jnp.inf, s)


def batch_tail_exponent(f, r):
    """Exponent ``s`` of the singular term ``|k|^s`` of the stationary batch-scheme cf.

    The root ``s > 2`` of ``lambda^s = 1 - f + f (p^s + q^s)``, ``lambda^2 = 1 - f(1 - r^2)/2``;
    ``f = 0`` gives the Boltzmann value 3, ``f = 1/2`` gives 4, ``f = 1`` gives ``inf``
    (Gaussian). ``0 <= f <= 1``, ``0 <= r < 1``. Differentiable in ``f`` and ``r``
    (implicit function theorem). The velocity tail is ``P(c) ~ |c|^-(s+1)``.
    The balance is evaluated without cancellation (see ``_balance``), so the
    root stays accurate in float32 and float64 up to ``r -> 1`` and ``f -> 0``.

    Example::

        >>> round(float(batch_tail_exponent(0.5, 0.3)), 12)
        4.0
    """
    _check_fr(f, r)
    if is_concrete(f) and is_concrete(r):
        dtype = jnp.result_type(float, f)
        ra = np.asarray(r, dtype=np.float64)
        if np.any(ra.astype(dtype) >= 1.0):
            x = float(np.max(ra))
            raise ValueError(
                f"r must be < 1 after rounding to {np.dtype(dtype).name}, got r = {x!r}, which "
                f"rounds to 1 (collisions only exchange velocities there); use r <= "
                f"{1 - float(np.finfo(dtype).epsneg):.9g} or float64"
            )
    return _root_exponent(f, r)


def batch_velocity_tail_exponent(f, r):
    """Exponent of the stationary velocity tail ``P(c) ~ |c|^-(s+1)``: ``s + 1``."""
    return batch_tail_exponent(f, r) + 1.0


def batch_stationary_flatness(f, r):
    """Flatness ``<c^4>`` of the stationary batch state: ``3/(2f - 1)`` for ``f > 1/2``,
    else ``inf``.

    From the ``k^4`` balance ``lambda^4 m4 = (1 - f + f(p^4 + q^4)) m4 + 6 f p^2 q^2``;
    independent of ``r`` (checked against :func:`batch_flatness_after`).
    """
    _check_fr(f, r, r_open=False)
    f = jnp.asarray(f, dtype=jnp.result_type(float, f))
    fin = f > 0.5
    return jnp.where(fin, 3.0 / (2.0 * jnp.where(fin, f, 1.0) - 1.0), jnp.inf) + 0.0 * jnp.asarray(
        r
    )


def batch_flatness_after(steps, f, r, K0=3.0):
    """Flatness of the scaled batch state after ``steps`` steps (mean-field, N -> inf).

    ``K_(k+1) = [(1 - f + f(p^4 + q^4)) K_k + 6 f p^2 q^2] / lambda^4``; closed form
    ``K_k = K* + (K0 - K*) alpha^k`` with ``alpha = (1 - 2fa + f a^2/2)/(1 - fa)^2``,
    ``a = (1 - r^2)/2``, ``K* = 3/(2f - 1)``. As ``f -> 0`` with ``f * steps = t`` this is
    :func:`superstat.theory.flatness`.
    """
    _check_fr(f, r, r_open=False)
    check_range_all("steps", steps, 0.0, None)
    f = jnp.asarray(f, dtype=jnp.result_type(float, f))
    r = jnp.asarray(r, dtype=f.dtype)
    a = (1.0 - r * r) / 2.0
    lam4 = (1.0 - f * a) ** 2
    alpha = (1.0 - 2.0 * f * a + f * a * a / 2.0) / lam4
    beta = 1.5 * f * a * a / lam4
    steps = jnp.asarray(steps, dtype=f.dtype)
    # K_k = alpha^k K0 + beta (alpha^k - 1)/(alpha - 1), written stably near alpha = 1
    la = jnp.log(alpha)
    ak = jnp.exp(steps * la)
    geo = jnp.where(
        jnp.abs(la) > 1e-12,
        jnp.expm1(steps * la) / jnp.where(jnp.abs(la) > 1e-12, alpha - 1.0, 1.0),
        steps,
    )
    return ak * K0 + beta * geo


def _from_excess(E, h, x):
    """``G(x) = exp(-x^2/2) + x^2 E(x)`` with ``E`` interpolated (even, zero beyond the grid)."""
    Ep = jnp.concatenate([E[1:2], E, jnp.zeros(2, E.dtype)])
    return jnp.exp(-0.5 * x * x) + x * x * interp_uniform_cubic(x, -h, h, Ep, right=0.0)


def batch_cf_step(E, k_max, f, r):
    """One step of the scaled map ``G -> (1 - f) G(k/lambda) + f G(pk/lambda) G(qk/lambda)``.

    The cf is carried as its excess over the Gaussian, ``G(k) = exp(-k^2/2) + k^2 E(k)``,
    on the uniform grid ``k_i = i k_max/(m - 1)``, with ``E(0) = 0`` imposed: this
    pins the variance to 1 (the exact map conserves it; without the pin,
    interpolation error at the non-smooth ``|k|^s`` term makes the scale drift).
    ``E`` beyond ``k_max`` is taken as 0 (choose ``k_max`` where ``G`` is negligible).
    Returns the new ``E``.
    """
    m = E.shape[-1]
    h = k_max / (m - 1)
    k = jnp.arange(m) * h
    p = (1.0 - r) / 2.0
    q = 1.0 - p
    lam = jnp.sqrt(1.0 - f * (1.0 - r * r) / 2.0)
    Gn = (1.0 - f) * _from_excess(E, h, k / lam) + f * _from_excess(
        E, h, p * k / lam
    ) * _from_excess(E, h, q * k / lam)
    ks = jnp.where(k > 0, k, 1.0)
    # Points whose pre-image k/lambda falls within two cells of the grid end are
    # set to 0: there the cubic stencil runs off the grid, and for small f
    # (shift k_max (1/lambda - 1) > h) the clipped stencil amplified E at the
    # last points until it overflowed (measured: f = 0.005, 2001 points, 1e70
    # after 400 steps). G is below 1e-15 there for k_max = 40, so nothing is lost.
    inside = (k > 0) & (k / lam < k_max - 2.0 * h)
    return jnp.where(inside, (Gn - jnp.exp(-0.5 * k * k)) / (ks * ks), 0.0)


def batch_stationary_cf(k, f, r, *, steps=None, k_max=40.0, num=2001, init="scaling"):
    """Stationary cf of the batch scheme, by iterating :func:`batch_cf_step` on a ``k`` grid.

    Args:
      k: where to evaluate (any shape; 0 is returned beyond ``k_max``).
      f, r: fraction colliding per step, restitution (``0 < f <= 1``, ``0 <= r < 1``).
      steps: number of iterations (static); default ``ceil(100/f)`` capped at 20000.
      k_max, num: the grid.
      init: ``"scaling"`` (start from ``(1 + |k|) e^-|k|``, the ``f -> 0`` answer) or
        ``"gaussian"`` (start from ``exp(-k^2/2)``, as a simulation does).

    Returns:
      ``(G(k), info)`` with ``info = dict(sup_change, sup_dist_scaling)``: the sup norm
      of the last step's change of ``G`` (convergence) and the sup-norm distance of
      the result from ``(1 + |k|) e^-|k|`` on the grid (the bias of the setting).
    """
    check_range("f", f, 0.0, 1.0, lo_open=True)
    _check_fr(f, r)
    if init not in ("scaling", "gaussian"):
        raise ValueError(f"init must be 'scaling' or 'gaussian', got {init!r}")
    if steps is None:
        fv = float(f) if is_concrete(f) else 0.01
        steps = int(min(20000, max(1, round(100.0 / fv))))
    check_int("steps", steps, 1)
    check_int("num", num, 8)
    grid = jnp.linspace(0.0, k_max, num)
    h = k_max / (num - 1)
    gs = jnp.where(grid > 0, grid, 1.0)
    scal = (1.0 + grid) * jnp.exp(-grid)
    if init == "scaling":
        E0 = jnp.where(grid > 0, (scal - jnp.exp(-0.5 * grid**2)) / gs**2, 0.0)
    else:
        E0 = jnp.zeros_like(grid)

    def body(_, carry):
        E, _d = carry
        En = batch_cf_step(E, k_max, f, r)
        return En, jnp.max(jnp.abs(En - E) * grid**2)

    E, change = jax.lax.fori_loop(0, steps, body, (E0, jnp.asarray(0.0, E0.dtype)))
    kk = jnp.abs(jnp.asarray(k, dtype=E.dtype))
    val = jnp.where(kk > k_max, 0.0, _from_excess(E, h, kk))
    G = jnp.exp(-0.5 * grid**2) + grid**2 * E
    dist = jnp.max(jnp.abs(G - scal))
    return val, {"sup_change": change, "sup_dist_scaling": dist}
