r"""The derived superstatistics map of the seed, Eq. (13)-(20), as one operator.

Sattin's route (seed section IV, after Sattin & Salasnich): from a velocity
density ``P(v)``,

1. the relative velocity ``v_rel = v_i - v_j`` of two independent particles,
   ``P_rel = P * P`` (Eq. (15));
2. the inverse temperature of Eq. (8), ``1/beta = c v_rel^2`` (``c_beta`` in the code) with
   ``c = f_ab^2/gamma`` (the constant is arbitrary: "beta is defined but for a
   multiplicative constant"), so that, Eq. (13),
   ``P(beta) = P_rel((c beta)^(-1/2)) c^(-1/2) beta^(-3/2)``;
3. the new ``P(v) = int sqrt(beta/2pi) exp(-beta v^2/2) P(beta) dbeta``, Eq. (11).

Equivalently ``v' = sqrt(c) |v_rel| Z`` with ``Z`` standard normal -- the
population-dynamics form (:func:`superstat.sampling.derived_map_population_step`).

Facts established here (tests in ``tests/theory/test_theory_derived_map.py``):

(a) a tail ``P ~ A |v|^(-2 sigma)`` maps to ``A' |v|^(-2 sigma)`` for every
    ``sigma > 1/2``, Eq. (16)-(18), with ``A' = 2 A c^(sigma - 1/2) E|Z|^(2 sigma - 1)``;
(b) a Gaussian of variance ``T`` maps to the K0 law of Eq. (20),
    ``(a/pi) K0(a|v|)``, ``a = (2 c T)^(-1/2)``, which is not Gaussian;
(c) the bulk: since ``P_rel(0) > 0``, ``P(beta) ~ P_rel(0) c^(-1/2) beta^(-3/2)``
    as ``beta -> inf``, and the new density has a logarithmic singularity
    ``P'(v) ~ P_rel(0) sqrt(2/(pi c)) log(1/|v|)`` at ``v -> 0`` -- every iterate
    is unbounded at the origin, so no iterate is a chi-square (Student-t)
    marginal, whose density is finite at 0; :func:`log_singularity_coefficient`
    and :func:`bulk_distance_to_student` quantify this.

Numerics: ``P`` is carried as ``log P(|v|)`` on a uniform grid in ``l = log|v|``
(:class:`LogGrid`). Step 1 uses the partition of unity
``chi(u) + chi(w - u) = 1``, ``chi(u) = (w - u)^8 / (u^8 + (w - u)^8)`` on ``(0, w)``,
so ``P_rel(w) = 2 int P(u) P(w - u) chi(u) du`` needs nodes clustered only at
``u = 0`` (the grid itself, mirrored); step 3 is a trapezoidal rule in ``l``
with the small-``|v_rel|`` part done analytically (an exponential integral,
which produces the exact log singularity) and a power-law tail beyond the
grid. Off-grid values of ``log P`` come from cubic interpolation in ``l``.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax.scipy.special import logsumexp

from superstat._validation import check_choice, check_int, check_positive, check_range
from superstat.theory._special import interp_uniform_cubic

__all__ = [
    "LogGrid",
    "DerivedMapState",
    "DerivedMapInfo",
    "derived_map_init",
    "relative_velocity_logpdf",
    "induced_beta_logpdf",
    "superstat_from_relative",
    "derived_map_step",
    "iterate_derived_map",
    "local_log_slope",
    "log_singularity_coefficient",
    "bulk_distance_to_student",
    "median_abs",
]

_LOG_SQRT_2PI = 0.5 * math.log(2 * math.pi)


@dataclasses.dataclass(frozen=True)
class LogGrid:
    """Uniform grid in ``l = log|v|``: ``num`` points from ``lo`` to ``hi`` (static)."""

    lo: float = math.log(1e-8)
    hi: float = math.log(1e8)
    num: int = 737

    def __post_init__(self):
        check_int("num", self.num, 16)
        check_positive("hi - lo", self.hi - self.lo)

    @property
    def h(self) -> float:
        return (self.hi - self.lo) / (self.num - 1)

    @property
    def l(self):  # noqa: E743
        return jnp.linspace(self.lo, self.hi, self.num)

    @property
    def v(self):
        return jnp.exp(self.l)


class DerivedMapState(NamedTuple):
    """``log P(|v|)`` of a symmetric velocity density on a :class:`LogGrid`."""

    logp: jax.Array


class DerivedMapInfo(NamedTuple):
    """Per-step diagnostics: the constant ``c_beta`` of Eq. (8) used
    (``1/beta = c_beta v_rel^2``), ``P_rel(0)``, the norm before renormalising."""

    c_beta: jax.Array
    p_rel0: jax.Array
    norm: jax.Array


def derived_map_init(logpdf, grid: LogGrid = LogGrid()) -> DerivedMapState:
    """State from a symmetric log density ``logpdf(v)`` (e.g. a Student-t or a Gaussian)."""
    return DerivedMapState(jnp.asarray(logpdf(grid.v)))


def _eval_logp(logp, grid: LogGrid, l):
    """``log P`` at ``l`` (any shape): cubic inside, constant left, power law right."""
    h = grid.h
    slope = (logp[-1] - logp[-3]) / (2 * h)
    inside = interp_uniform_cubic(l, grid.lo, h, logp, left=logp[0], right=0.0)
    right = logp[-1] + slope * (l - grid.hi)
    return jnp.where(l > grid.hi, right, inside)


def _trap_logw(grid: LogGrid):
    lw = jnp.full((grid.num,), math.log(grid.h))
    return lw.at[0].add(-math.log(2.0)).at[-1].add(-math.log(2.0))


def _log_norm(logp, grid: LogGrid):
    """``log int P dv`` over the real line (grid + end pieces)."""
    l = grid.l
    slope = (logp[-1] - logp[-3]) / (2 * grid.h)  # tail ~ v^slope, slope < -1
    core = logsumexp(_trap_logw(grid) + l + logp)
    left = grid.lo + logp[0]
    right = grid.hi + logp[-1] - jnp.log(jnp.maximum(-(slope + 1.0), 1e-300))
    return math.log(2.0) + logsumexp(jnp.stack([core, left, right]))


def relative_velocity_logpdf(logp, grid: LogGrid = LogGrid()):
    """``log P_rel(|w|)`` on the grid and ``P_rel(0)``: the density of ``v_i - v_j``, Eq. (15).

    ``P_rel(w) = 2 int P(u) P(w - u) chi(u) du``, nodes ``u = +-e^l`` on the grid.
    """
    l = grid.l
    logw = _trap_logw(grid) + l + logp  # log(weight * u * P(u)) for u = e^l
    w = jnp.exp(l)[:, None]
    u = jnp.exp(l)[None, :]
    # u > 0 branch: P(w - u) chi(u), chi = (w-u)^8 / (u^8 + (w-u)^8) for u < w, 0 beyond
    d = w - u
    pos = d > 0
    dsafe = jnp.where(pos, d, 1.0)
    log_chi = jnp.where(pos, -jnp.logaddexp(0.0, 8.0 * (jnp.log(u) - jnp.log(dsafe))), -jnp.inf)
    lp_minus = jnp.where(pos, _eval_logp(logp, grid, jnp.log(dsafe)), -jnp.inf)
    t_pos = logw[None, :] + lp_minus + log_chi
    # u < 0 branch: P(w + |u|), chi = 1
    t_neg = logw[None, :] + _eval_logp(logp, grid, jnp.log(w + u))
    # |u| < e^lo: P(u) ~ P(e^lo), width 2 e^lo, times P(w)
    t_core = math.log(2.0) + grid.lo + logp[0] + logp
    out = math.log(2.0) + jnp.logaddexp(
        logsumexp(jnp.concatenate([t_pos, t_neg], axis=1), axis=1), t_core
    )
    p_rel0 = jnp.exp(_log_norm(2.0 * logp, grid))  # int P^2
    return out, p_rel0


def induced_beta_logpdf(logp_rel, c_beta, grid: LogGrid = LogGrid()):
    """Eq. (8), (13): ``log P(beta)`` at ``beta = 1/(c_beta w^2)`` for the grid's ``w``.

    Returns ``(log_beta, log P(beta))`` (``log_beta`` decreasing along the grid).
    ``P(beta) = P_rel((c_beta beta)^(-1/2)) c_beta^(-1/2) beta^(-3/2)`` (both signs of ``v_rel``).
    """
    log_beta = -jnp.log(c_beta) - 2.0 * grid.l
    return log_beta, logp_rel - 0.5 * jnp.log(c_beta) - 1.5 * log_beta


def superstat_from_relative(logp_rel, p_rel0, c_beta, v_log, grid: LogGrid = LogGrid()):
    """Eq. (11) with Eq. (13): ``log P'(v)`` at ``log|v| = v_log``, ``v' = sqrt(c_beta) |v_rel| Z``.

    ``P'(v) = (2/sqrt c_beta) int P_rel(e^l) phi(|v| e^-l / sqrt c_beta) dl``; below the grid
    ``P_rel = P_rel(0)`` gives ``(2/sqrt c_beta) P_rel(0) E1(x0^2/2) / (2 sqrt(2 pi))``,
    ``x0 = |v| e^-lo / sqrt c_beta``; above it the last slope continues.
    """
    l = grid.l
    half_logc = 0.5 * jnp.log(c_beta)
    x = jnp.exp(v_log[:, None] - l[None, :] - half_logc)
    body = (
        logsumexp(_trap_logw(grid)[None, :] + logp_rel[None, :] - 0.5 * x * x, axis=1)
        - _LOG_SQRT_2PI
    )
    x0sq = jnp.exp(2.0 * (v_log - grid.lo - half_logc))
    e1 = jax.scipy.special.exp1(0.5 * x0sq)
    low = jnp.log(p_rel0) + jnp.log(0.5 * e1) - _LOG_SQRT_2PI
    slope = (logp_rel[-1] - logp_rel[-3]) / (2 * grid.h)
    xh = jnp.exp(v_log - grid.hi - half_logc)
    high = logp_rel[-1] - jnp.log(-slope) - 0.5 * xh * xh - _LOG_SQRT_2PI
    return math.log(2.0) - half_logc + logsumexp(jnp.stack([body, low, high]), axis=0)


def median_abs(logp, grid: LogGrid = LogGrid()):
    """Median of ``|v|`` for the state ``logp`` (linear interpolation of the CDF in ``l``)."""
    l = grid.l
    dens = 2.0 * jnp.exp(l + logp)  # density of l
    cdf = jnp.concatenate([jnp.zeros(1), jnp.cumsum(0.5 * (dens[1:] + dens[:-1]) * grid.h)])
    cdf = cdf + 2.0 * jnp.exp(grid.lo + logp[0])
    cdf = cdf / jnp.exp(_log_norm(logp, grid))
    return jnp.exp(jnp.interp(0.5, cdf, l))


def derived_map_step(
    state: DerivedMapState, grid: LogGrid = LogGrid(), *, scale="median", c_beta=0.5
):
    """One application of the derived map ``P -> P_rel -> P(beta) -> P'``, Eq. (13)-(18).

    Args:
      state: ``log P(|v|)`` on ``grid``.
      scale: how the free constant ``c_beta`` of Eq. (8) (``1/beta = c_beta v_rel^2``) is
        chosen: ``"fixed"`` (use ``c_beta``), ``"variance"`` (``c_beta = 1/2``, which keeps a
        finite variance fixed: ``<v'^2> = 2 c_beta <v^2>``)
        or ``"median"`` (keep the median of ``|v|``: needed for ``sigma <= 3/2`` where
        the variance is infinite).
      c_beta: the constant for ``scale="fixed"``.

    Returns:
      ``(new_state, DerivedMapInfo)``. The new density is renormalised on the grid;
      ``info.norm`` is its quadrature norm before that (a check of the numerics).
    """
    check_choice("scale", scale, ("fixed", "variance", "median"))
    check_range("c_beta", c_beta, 0.0, None, lo_open=True)
    logp = state.logp
    logp_rel, p_rel0 = relative_velocity_logpdf(logp, grid)
    if scale == "median":
        trial = superstat_from_relative(logp_rel, p_rel0, 1.0, grid.l, grid)
        c_used = (median_abs(logp, grid) / median_abs(trial, grid)) ** 2
    elif scale == "variance":
        c_used = jnp.asarray(0.5)
    else:
        c_used = jnp.asarray(c_beta, dtype=logp.dtype)
    new = superstat_from_relative(logp_rel, p_rel0, c_used, grid.l, grid)
    lognorm = _log_norm(new, grid)
    return DerivedMapState(new - lognorm), DerivedMapInfo(c_used, p_rel0, jnp.exp(lognorm))


def iterate_derived_map(
    state: DerivedMapState, n_iter: int, grid: LogGrid = LogGrid(), *, scale="median", c_beta=0.5
):
    """``n_iter`` applications of :func:`derived_map_step`; returns all iterates (leading axis)."""
    check_int("n_iter", n_iter, 1)

    def body(s, _):
        s2, info = derived_map_step(s, grid, scale=scale, c_beta=c_beta)
        return s2, (s2.logp, info)

    _, (logps, infos) = jax.lax.scan(body, state, None, length=n_iter)
    return DerivedMapState(logps), infos


def local_log_slope(logp, grid: LogGrid = LogGrid()):
    """``d log P / d log|v|`` on the grid (centred differences): ``-2 sigma`` in a power-law
    tail."""
    return jnp.gradient(logp, grid.h, axis=-1)


def log_singularity_coefficient(logp, grid: LogGrid = LogGrid(), v1=1e-6, v2=1e-5):
    """``[P(v1) - P(v2)] / log(v2/v1)``: the coefficient of ``log(1/|v|)`` near the origin.

    Fact (c): for an iterate of the map it tends to ``P_rel(0) sqrt(2/(pi c))`` of the
    previous step; a density finite at 0 (any Student-t) gives ``~0``.
    """
    l = grid.l
    p1 = jnp.exp(jnp.interp(math.log(v1), l, logp))
    p2 = jnp.exp(jnp.interp(math.log(v2), l, logp))
    return (p1 - p2) / math.log(v2 / v1)


def bulk_distance_to_student(logp, n, grid: LogGrid = LogGrid(), v_max=10.0):
    """L1 distance over ``|v| < v_max`` between the state and the Student-t (Eq. (12))
    with ``n`` degrees of freedom and the same median of ``|v|``.

    Quantifies fact (c): the iterates keep the tail ``sigma = (n + 1)/2`` but their bulk
    is not the chi-square marginal.
    """
    from scipy import stats

    from superstat.theory.marginals import beck_marginal_logpdf

    v = grid.v
    q75 = float(stats.t.ppf(0.75, float(n)))  # median |t_n| at unit scale
    scale = median_abs(logp, grid) / q75
    beta0 = 1.0 / scale**2
    diff = jnp.abs(jnp.exp(logp) - jnp.exp(beck_marginal_logpdf(v, n, beta0)))
    integrand = jnp.where(v <= v_max, diff * v, 0.0)
    return 2.0 * jnp.sum(integrand) * grid.h
