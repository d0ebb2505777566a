r"""What each estimator converges to at finite time: the pseudo-true n and sigma.

A fit of a model that does not hold exactly converges, as the data grow, to
the parameter that minimises the Kullback-Leibler divergence from the true law
(the *pseudo-true* value). For the pure gas started from Gaussian velocities,
the true law at time ``t`` is known exactly in the mean-field limit through
its characteristic function ``G(k, t)`` of the scaled velocity
``c = v / sqrt(T(t))`` (:func:`mean_field_cf`), so the pseudo-true values of
the three inferred quantities follow with no sampling (docs/theory.md §8):

* **n from the velocities** (Student-t of Eq. (12), free scale). With
  ``a = n s^2`` the expected log-likelihood per point is
  ``lgamma((n+1)/2) - lgamma(n/2) - log(pi a)/2 - (n+1)/2 M(a)``,
  ``M(a) = E log(1 + c^2/a)``. Writing ``log(1 + y) = int_0^inf e^-u (1 - e^-uy)/u du``
  and ``c = sqrt(S) z`` (``c`` is Gaussian given its conditional variance S,
  docs/theory.md §2.7),
  ``M(a) = int_0^inf e^-u/u (1 - H(sqrt(2u/a))) du`` with
  ``H(w) = E_z G(w |z|)``, z standard normal: smooth integrals of ``G`` only.
* **n from beta = 1/S** (chi-square Eq. (10), free mean). The Gamma-shape
  fit converges to ``alpha`` with ``log alpha - psi(alpha) = log E[beta] - E[log beta]``;
  ``E[beta] = int_0^inf k G(k) dk`` and ``E[log S] = int_0^inf (e^{-k^2/2} - G(k)) 2/k dk``
  (Frullani), both from ``G(k) = E exp(-k^2 S/2)``. ``n = 2 alpha``.
* **sigma from the tail** (:func:`models.lorentzian_tail`: the speeds above
  ``xmin`` follow ``(1 + x^2/b)^-sigma`` truncated at ``xmin``). The density
  comes from ``G`` by a cosine transform on the grid (its aliasing error is the
  density at ``2 pi / dk ~ 300``, about 1e-10), and ``(sigma, b)`` maximise
  the expected truncated log-likelihood. For Eq. (2) this is ``sigma = 2``,
  ``b = 1`` at every threshold, which a pure power law above ``xmin`` is not
  (docs/theory.md §7.1: its bias is about ``-0.72 / xmin^2``).

For Eq. (2) itself (``G = (1 + |k|) e^-|k|``) the three are exactly 3, 3 and 2;
the tests check this, and the finite-time values against simulations.

Time ``t`` counts collisions per particle; ``c`` has unit variance.
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import numpy as np
from scipy import integrate, optimize, special

from superstat._validation import check_choice, check_positive, check_range

__all__ = [
    "Estimands",
    "mean_field_cf",
    "scaling_cf_grid",
    "pseudo_true_student_t",
    "pseudo_true_chi2",
    "pseudo_true_tail",
    "tail_threshold",
    "pseudo_true",
    "fisher_sd",
]

_K_MAX = 40.0
_NUM = 2001
_K = np.linspace(0.0, _K_MAX, _NUM)
# Gauss-Legendre nodes from scipy: the same rule as numpy's leggauss, ten times
# faster to build at n = 400 (numpy's took about 1.4 s of every import)
_GL, _GLW = special.roots_legendre(400)
_Z = 6.0 * (_GL + 1.0)  # z in (0, 12): the Gaussian mass beyond 12 is 4e-33
_WZ = 6.0 * _GLW * 2.0 * np.exp(-0.5 * _Z**2) / math.sqrt(2.0 * math.pi)
_V = 3.5 * (_GL + 1.0)  # u = v^2 in (0, 49)
_WV = 3.5 * _GLW


class Estimands(NamedTuple):
    """Pseudo-true values of the inferred quantities (mean-field law at time t).

    n_velocities: Student-t n of the velocities. n_beta: chi-square n of
    beta = 1/S. sigma_tail: tail exponent of the truncated Lorentzian above the
    threshold ``xmin`` (in units of the rms velocity) that leaves the fraction
    ``q`` of the speeds above it. For the batch scheme the values of its
    stationary law are also given (``*_stationary``): the scheme's own answer.
    """

    n_velocities: float
    n_beta: float
    sigma_tail: float
    q: float
    xmin: float
    b_tail: float


def scaling_cf_grid() -> tuple[np.ndarray, np.ndarray]:
    """Eq. (2)'s characteristic function ``(1 + k) e^-k`` on the planner's grid."""
    return _K.copy(), (1.0 + _K) * np.exp(-_K)


@functools.lru_cache(maxsize=256)
def mean_field_cf(r: float, t: float, method: str = "exact", fraction: float = 0.02):
    """Mean-field cf ``G(k)`` of the scaled velocity at time ``t`` from a Gaussian start.

    Batch scheme: ``round(t / f)`` steps of its own scaled map
    (:func:`superstat.theory.batch_cf_step`); exact scheme: the
    continuous-time equation of docs/theory.md §2.3 integrated by
    :mod:`superstat.planning.cf_ode` (cost growing like ``log t``). Returns
    ``(k, G)`` on the uniform grid ``k in [0, 40]`` (2001 points). Cached.
    """
    from superstat.planning import batch_path, cf_ode

    r = check_range("r", r, 0.0, 1.0, hi_open=True)
    t = check_positive("t", t)
    check_choice("method", method, ("batch", "exact"))
    if cf_ode.uses_discrete_map(method):
        f = check_range("fraction", fraction, 0.0, 1.0, lo_open=True)
        return _K.copy(), batch_path.batch_cf_grid(r, f, max(1, int(round(t / f))))
    w, g = cf_ode.pure_gas_channels(r)
    G, _ = cf_ode.law(w, g, (1.0,), t)
    return _K.copy(), G[0]


def _one_minus_H(k, G, w):
    """``E_z [1 - G(w |z|)]`` for each w (z standard normal), by Gauss-Legendre in z.

    ``1 - G`` is evaluated as ``-expm1(-k^2/2) - k^2 E(k)`` with the excess
    ``E = (G - exp(-k^2/2)) / k^2`` interpolated, so that ``1 - H(w)`` keeps its
    relative accuracy as ``w -> 0`` (where it is ``w^2/2``).
    """
    w = np.asarray(w, dtype=float)
    kk = np.where(k > 0, k, 1.0)
    E = np.where(k > 0, (G - np.exp(-0.5 * k * k)) / (kk * kk), 0.0)
    E[0] = E[1] if k.size > 1 else 0.0
    arg = np.abs(w)[..., None] * _Z
    one_minus_g = -np.expm1(-0.5 * arg * arg) - arg * arg * np.interp(arg, k, E, right=0.0)
    one_minus_g = np.where(arg > k[-1], 1.0, one_minus_g)
    return np.sum(one_minus_g * _WZ, axis=-1)


_W = np.linspace(0.0, 60.0, 3001)


def _ratio_table(k, G):
    """``R(w) = (1 - H(w)) / w^2`` on ``w >= 0`` as a cubic spline (``R(0) = E[S]/2``).

    ``1 - H`` has a ``|w|^3`` term (the ``S^(-3/2)`` tail of S), so ``R`` has a
    kink at 0 as an even function but is smooth on ``w >= 0``, where the
    spline lives.
    """
    from scipy.interpolate import CubicSpline

    omh = _one_minus_H(k, G, _W[1:])
    R = np.concatenate([[0.5 * _second_moment(k, G)], omh / (_W[1:] ** 2)])
    return CubicSpline(_W, R)


def _second_moment(k, G):
    """``E[S] = E[c^2]`` from the excess ``E(k)``: ``1 - 2 E(0)`` (1 for unit variance)."""
    E1 = (G[1] - math.exp(-0.5 * k[1] ** 2)) / (k[1] ** 2)
    return 1.0 - 2.0 * E1


def _M(k, G, a, R=None):
    """``E log(1 + c^2 / a)`` (u = v^2 substitution: the integrand is smooth in v)."""
    if R is None:
        R = _ratio_table(k, G)
    v = _V
    w = v * math.sqrt(2.0 / a)
    Rw = np.where(w <= _W[-1], R(np.minimum(w, _W[-1])), 1.0 / np.maximum(w, 1.0) ** 2)
    integrand = 2.0 * np.exp(-v * v) * Rw * v * (2.0 / a)
    return float(np.sum(integrand * _WV))


def pseudo_true_student_t(k, G, start: float | None = None) -> tuple[float, float]:
    """``(n, a)``: the Student-t fit's limit, ``a = n s^2`` (s the scale).

    ``start``: a first guess of ``n`` (default 3, Eq. (2)'s value); the search
    begins at it with ``a = n - 2`` (the unit-variance Student-t's), which near a
    Gaussian law (``n`` in the thousands) saves most of the simplex's walk. The
    optimum does not depend on it (to the tolerance, 1e-7 in ``log n``).
    """
    R = _ratio_table(k, G)
    n0 = 3.0 if start is None or not (math.isfinite(start) and start > 0) else float(start)
    a0 = n0 - 2.0 if n0 > 3.0 else 1.0

    def negll(x):
        # constrained by construction: n = exp(x0) > 0, a = exp(x1) > 0
        if not (abs(x[0]) < 700 and abs(x[1]) < 700):
            return math.inf
        n, a = math.exp(x[0]), math.exp(x[1])
        val = -(
            special.gammaln(0.5 * (n + 1))
            - special.gammaln(0.5 * n)
            - 0.5 * math.log(math.pi * a)
            - 0.5 * (n + 1) * _M(k, G, a, R)
        )
        return val if math.isfinite(val) else math.inf

    res = optimize.minimize(negll, [math.log(n0), math.log(a0)], method="Nelder-Mead",
                            options={"xatol": 1e-7, "fatol": 1e-13, "maxiter": 2000})
    return float(math.exp(res.x[0])), float(math.exp(res.x[1]))


def pseudo_true_chi2(k, G) -> float:
    """n of the chi-square (Gamma, free mean) fit of beta = 1/S."""
    kk = np.where(k > 0, k, 1.0)
    e_beta = integrate.trapezoid(k * G, k)
    e_log_s = integrate.trapezoid(np.where(k > 0, (np.exp(-0.5 * k * k) - G) * 2.0 / kk, 0.0), k)
    rhs = math.log(e_beta) + e_log_s  # log E beta - E log beta
    if not rhs > 0:
        return math.inf
    if rhs < 1e-7:  # log a - psi(a) = 1/(2a) + 1/(12 a^2) + O(a^-4): a near-Gaussian law
        alpha = (1.0 + math.sqrt(1.0 + 2.0 * rhs / 3.0)) / (4.0 * rhs)
        return 2.0 * alpha
    # root in u = log(alpha): log a - psi(a) falls monotonically from +inf to 0
    u = optimize.brentq(lambda u: u - special.digamma(math.exp(u)) - rhs,
                        math.log(1e-8), math.log(1e9), xtol=1e-13, maxiter=500)
    return 2.0 * math.exp(u)


def tail_threshold(k, G, q: float) -> float:
    """The speed ``xmin`` with ``P(|c| > xmin) = q`` (units of the rms velocity).

    Root of the tail mass of :func:`_tail_moments` (Brent's method).
    """
    check_range("q", q, 0.0, 1.0, lo_open=True, hi_open=True)

    def excess(x):
        return float(np.sum(_tail_moments(k, G, x)[1])) - q

    # bracket around the quantile of Eq. (2), S(x) ~ 4/(3 pi) x^-3 far out
    guess = max((4.0 / (3.0 * math.pi * q)) ** (1.0 / 3.0), 0.05)
    lo, hi = 0.3 * guess, 3.0 * guess
    while excess(lo) < 0 and lo > 1e-4:
        lo *= 0.3
    while excess(hi) > 0 and hi < 1e4:
        hi *= 3.0
    return float(optimize.brentq(excess, lo, hi, xtol=1e-10, rtol=1e-10))


def _log_norm(sigma: float, b: float, xmin: float) -> float:
    """``log int_xmin^inf (1 + x^2/b)^-sigma dx`` for ``sigma > 1/2``, stable at every size.

    With ``y = 1/(1 + x^2/b)`` the integral is
    ``(sqrt(b)/2) int_0^y0 y^(a-1) (1 - y)^(-1/2) dy``, ``a = sigma - 1/2``,
    ``y0 = b/(b + xmin^2)``, and by the incomplete-beta identity
    ``int_0^y0 ... = y0^a (1 - y0)^(1/2) 2F1(a + 1/2, 1; a + 1; y0) / a``. Every
    factor is taken in logs; the ``2F1`` has positive parameters and ``0 < y0 < 1``,
    lies between 1 and ``(1 - y0)^(-1)``, and is computed by scipy, or (where
    scipy's value is not finite, very large ``a``) as
    ``a int_0^1 (1 - y0 u^(1/a))^(-1/2) du / (1 - y0)^(1/2)``: by Gauss-Laguerre
    quadrature in ``v = -a log u`` where the integrand varies on a scale
    ``a (1 - y0) >= 1/2`` (the case of a near-Gaussian law, whose fit has
    ``a (1 - y0)`` near ``xmin^2 / 2``), by adaptive quadrature otherwise.
    Returns ``inf`` outside the domain (``sigma <= 1/2``, ``b <= 0``).
    """
    if not (sigma > 0.5 and b > 0 and xmin > 0) or not math.isfinite(sigma * b):
        return math.inf
    a = sigma - 0.5
    y0 = b / (b + xmin * xmin)
    c = a * xmin * xmin / (b + xmin * xmin)  # a (1 - y0)
    f = math.nan if a >= 30.0 and c >= 1.0 else float(special.hyp2f1(a + 0.5, 1.0, a + 1.0, y0))
    if math.isfinite(f) and f > 0:
        log_int = a * math.log(y0) + 0.5 * math.log1p(-y0) - math.log(a) + math.log(f)
    elif c >= 0.5:
        # u = exp(-v / a): int_0^inf e^-v (1 - y0 e^(-v/a))^(-1/2) dv, smooth in v on the
        # scale a (1 - y0) >= 1/2, so Gauss-Laguerre (80 nodes) is within 1e-11 of it (within
        # 4e-14 of scipy's 2F1 for a >= 30, a (1 - y0) >= 1, where it is used first: scipy's
        # series is slow there and often not finite)
        val = float(np.sum(_LAG_W * (1.0 - y0 * np.exp(-_LAG_X / a)) ** -0.5))
        log_int = a * math.log(y0) - math.log(a) + math.log(val)
    else:
        val = integrate.quad(lambda u: (1.0 - y0 * u ** (1.0 / a)) ** -0.5, 0.0, 1.0,
                             limit=200)[0]
        log_int = a * math.log(y0) - math.log(a) + math.log(val)
    return 0.5 * math.log(b) - math.log(2.0) + log_int


_LAG_X, _LAG_W = special.roots_laguerre(80)
_TW, _TWW = special.roots_legendre(240)
_TW = 0.5 * (_TW + 1.0)  # w = xmin / x in (0, 1)
_TWW = 0.5 * _TWW


def _tail_moments(k, G, xmin: float, *, x_end: float = 100.0):
    """Nodes ``x`` above ``xmin`` and weights ``density * dx`` (Gauss-Legendre in ``w = xmin/x``).

    The density of ``|c|`` is the cosine transform of ``G`` on the grid up to
    ``x_end``; beyond it (where the grid's period ``2 pi / dk`` would alias) it
    is continued as ``A x^-4`` (Eq. (2)'s tail; a finite-time law falls
    faster, so this over-counts a mass below 1e-6 of the tail).
    """
    x = xmin / _TW
    kw = np.full(k.size, k[1] - k[0])
    kw[0] *= 0.5
    kw[-1] *= 0.5
    near = x <= x_end
    dens = np.empty_like(x)
    dens[near] = (2.0 / math.pi) * (np.cos(np.outer(x[near], k)) @ (kw * G))
    d_end = (2.0 / math.pi) * float(np.cos(x_end * k) @ (kw * G))
    dens[~near] = max(d_end, 0.0) * (x_end / x[~near]) ** 4
    dens = np.maximum(dens, 0.0)
    return x, dens * xmin / (_TW * _TW) * _TWW


def pseudo_true_tail(k, G, *, q: float, start: tuple | None = None) -> tuple[float, float, float]:
    """``(sigma, b, xmin)`` of the truncated-Lorentzian tail fit above the q-quantile.

    ``start``: a first guess ``(sigma, b)`` (default ``(1.5, 1)``). A Student-t
    of ``n`` degrees and ``a = n s^2`` is this model with ``sigma = (n + 1)/2``,
    ``b = a``, so the Student-t fit's limit is a close start (exact for
    Eq. (2)); the optimum does not depend on it (to the tolerance).
    """
    xmin = tail_threshold(k, G, q)
    x, wd = _tail_moments(k, G, xmin)
    mass = float(np.sum(wd))

    def expected_log(b):
        return float(np.sum(wd * np.log1p(x * x / b))) / mass

    def negll(p):
        # constrained by construction: sigma = 1/2 + exp(p0) > 1/2, b = exp(p1) > 0
        if not (abs(p[0]) < 700 and abs(p[1]) < 700):
            return math.inf
        sigma, b = 0.5 + math.exp(p[0]), math.exp(p[1])
        val = sigma * expected_log(b) + _log_norm(sigma, b, xmin)
        return val if math.isfinite(val) else math.inf

    s0, b0 = (1.5, 1.0) if start is None else (float(start[0]), float(start[1]))
    if not (math.isfinite(s0) and s0 > 0.5 and math.isfinite(b0) and b0 > 0):
        s0, b0 = 1.5, 1.0
    res = optimize.minimize(negll, [math.log(s0 - 0.5), math.log(b0)], method="Nelder-Mead",
                            options={"xatol": 1e-9, "fatol": 1e-15, "maxiter": 4000})
    return 0.5 + math.exp(res.x[0]), math.exp(res.x[1]), xmin


def pseudo_true(r, t, *, method="exact", fraction=0.02, q=0.1) -> Estimands:
    """Pseudo-true ``n`` (velocities), ``n`` (beta) and ``sigma`` of a pure-gas run.

    Example::

        >>> e = pseudo_true(0.5, 80.0)
        >>> abs(e.n_beta - 3.0) < 0.1
        True
    """
    k, G = mean_field_cf(float(r), float(t), method, float(fraction))
    return _fits(k, G, float(q))


def _fits(k, G, q):
    """The three fits to one law, each started from the one before (see their docstrings)."""
    n_b = pseudo_true_chi2(k, G)
    n_v, a = pseudo_true_student_t(k, G, start=n_b)
    sigma, b, xmin = pseudo_true_tail(k, G, q=q, start=(0.5 * (n_v + 1.0), a))
    return Estimands(n_v, n_b, sigma, float(q), xmin, b)


@functools.lru_cache(maxsize=16)
def fisher_sd(q: float = 0.1) -> dict:
    """Standard deviation per point (times sqrt(number of points)) of each estimate.

    Under Eq. (2), from the inverse Fisher information of each model with its
    nuisance parameters free: Student-t ``n`` (scale free; closed form), chi-square ``n``
    (mean free, closed form ``2 sqrt(alpha / (alpha psi'(alpha) - 1))``,
    ``alpha = 3/2``), and the tail ``sigma`` (``b`` free; per tail point, so
    divide by ``sqrt(q N)``), by a numerical Hessian of the expected
    log-likelihood. Returns a dict with keys ``n_velocities``, ``n_beta``,
    ``sigma_tail`` (per tail point) and ``cov_n_sigma`` (0: the tail fit and the
    whole-range fit are treated as independent for the difference).
    """
    a = 1.5
    sd_b = 2.0 * math.sqrt(a / (a * special.polygamma(1, a) - 1.0))
    # Student-t with n = 3, scale s = 1/sqrt(3), location known: the Fisher
    # information in closed form (Lange, Little & Taylor 1989, JASA 84, 881):
    # I_nn = [psi'(n/2) - psi'((n+1)/2)]/4 - (n+5)/(2n(n+1)(n+3)),
    # I_ns = -2/(s(n+1)(n+3)), I_ss = 2n/(s^2(n+3))
    n0, s0 = 3.0, 1.0 / math.sqrt(3.0)
    i_nn = 0.25 * (special.polygamma(1, n0 / 2) - special.polygamma(1, (n0 + 1) / 2)) - (
        (n0 + 5) / (2 * n0 * (n0 + 1) * (n0 + 3)))
    i_ns = -2.0 / (s0 * (n0 + 1) * (n0 + 3))
    i_ss = 2.0 * n0 / (s0 * s0 * (n0 + 3))
    fi = np.array([[i_nn, i_ns], [i_ns, i_ss]])
    sd_v = math.sqrt(np.linalg.inv(fi)[0, 0])
    # tail: truncated Lorentzian sigma = 2, b = 1 above the q-quantile of Eq. (2)
    k, G = scaling_cf_grid()
    xmin = tail_threshold(k, G, q)
    x, wd = _tail_moments(k, G, xmin)
    w = wd / float(np.sum(wd))

    def logp(sig, b):
        return -sig * np.log1p(x * x / b) - _log_norm(sig, b, xmin)

    h = 1e-4
    gs = (logp(2 + h, 1.0) - logp(2 - h, 1.0)) / (2 * h)
    gb = (logp(2.0, 1 + h) - logp(2.0, 1 - h)) / (2 * h)
    ft = np.array(
        [[np.sum(w * gs * gs), np.sum(w * gs * gb)], [np.sum(w * gb * gs), np.sum(w * gb * gb)]]
    )
    sd_t = math.sqrt(np.linalg.inv(ft)[0, 0])
    return {"n_velocities": sd_v, "n_beta": sd_b, "sigma_tail": sd_t, "xmin": xmin}
