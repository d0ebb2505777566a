r"""Settings for the Beck test on the pure gas, chosen from the theory.

A run of ``E`` ensembles of ``N`` particles to time ``t`` answers the Beck
test well when the bias of each inferred quantity (its pseudo-true value at
time ``t`` minus the answer of the scaling state, :mod:`superstat.planning.estimands`)
is small against the width its posterior will have. This module predicts both
and picks the cheapest settings that satisfy

.. math:: |\mathrm{bias}_j(t)| \le \rho\, \mathrm{sd}_j(N E), \qquad j \in
   \{n_{vel}, n_\beta, \sigma, n_{vel} - (2\sigma - 1)\},

with ``rho = 0.2`` by default (a 95% interval then covers with probability
above 94.5%). ``sd_j`` is the i.i.d. (Fisher) posterior sd at ``N E``
points (:func:`superstat.planning.estimands.fisher_sd`); the real width is
larger, since particles of one gas are correlated (docs/theory.md §8.3), so
the rule is conservative.

Truth. Exact scheme: the scaling state of Eq. (2), ``n = 3``, ``sigma = 2``
for every ``r < 1``. Batch scheme with fraction ``f``: the scheme has its own
stationary law, the limit of its mean-field path; the truth is the
pseudo-true value of each quantity under that law (for ``f = 0.02`` within
0.04 of the exact values, :mod:`superstat.planning.stationary`), and its tail
exponent (:func:`superstat.theory.batch_velocity_tail_exponent`) is reported
beside it. Exact scheme: the mean-field law at ``t`` is the continuous-time
equation integrated by :mod:`superstat.planning.cf_ode` (cost growing like
``log t``, so every ``r < 1`` is planned in seconds); its limit is Eq. (2),
and the finite-time bias is measured from the pseudo-true values of Eq. (2)'s
cf on the same grid, so the quadrature error of the functionals cancels.

Cost: ``E N t / 2`` pair collisions at a nominal rate per scheme measured on
the development machine (2 CPU cores), ``NOMINAL_RATE``; the budget is for
the simulation only. The cost is estimated before anything is simulated; a
plan whose cost exceeds the budget says so in ``problems`` (with the cost and
the settings the rule needs) and has ``within_budget = False``.

Time ``t`` counts collisions per particle.
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import numpy as np

from superstat._validation import check_choice, check_int, check_positive, check_range
from superstat.collisions.schemes import is_discrete
from superstat.planning import _memo, cf_ode
from superstat.planning import estimands as es
from superstat.planning import stationary as st

__all__ = ["BeckPlan", "plan_beck_run", "pure_gas_of", "expected_bias", "truth", "NOMINAL_RATE",
           "QUANTITIES"]

NOMINAL_RATE = {"exact": 1.5e6, "batch": 5.0e6, "exact-numba": 2.0e7, "batch-numba": 1.5e7}
"""Pair collisions (and impurity events) per second of ``simulate`` at
``N ~ 5000 - 40000``, ``E = 8 - 16`` (float64, 2 cores).

``"exact-numba"``: the exact scheme on the compiled CPU backend
(``backend="numba"``), measured at 4.6e7/s (16 x 40000 particles to t = 160,
load 3.4) and 3.5e7-6.4e7/s in benchmarks/collisions.md; ``"batch-numba"``:
the batch scheme there, 4.4e7/s on one member and 6.4e7/s on two at
N = 2^16 (benchmarks/collisions.md, a slow day for the machine). The nominal
rates are below the measured ones to leave room for compilation and shared
cores."""

QUANTITIES = ("n_velocities", "n_beta", "sigma_tail", "difference")
MIN_PARTICLES = 2000
"""Fewest particles per ensemble the planner proposes: below it the per-ensemble
estimates carry a finite-N bias (measured +0.1 in n at N = 1250, none
detectable at N >= 5000; benchmarks/calibration.md)."""

FINITE_N_BIAS = {
    0.0: {"n_velocities": 0.058, "n_beta": 0.0, "sigma_tail": 0.073},
    0.5: {"n_velocities": 0.037, "n_beta": 0.0, "sigma_tail": 0.050},
    0.9: {"n_velocities": 0.026, "n_beta": 0.0, "sigma_tail": 0.032},
}
"""Finite-N bias ``C(r)`` of each per-ensemble estimate at N = 5000, scaling as ``(5000/N)^(2/3)``.

Measured (``python benchmarks/finite_n.py``, one table per r in
benchmarks/finite_n.md; exact scheme, the mean-field bias at the run's time
removed): the one-particle law of a finite gas has a lighter tail than the
mean-field law. At r = 0.5 (t = 200, N = 2500 to 20000, 64-128 ensembles):
+0.064, +0.045, +0.024, +0.010 in n (velocities) and +0.075, +0.039, +0.024,
+0.019 in sigma (standard errors 0.014-0.024); the ``N^(-2/3)`` law fits all
four within their errors. At r = 0 (t = 120, N = 5000 and 10000): n +0.049,
+0.046, sigma +0.075, +0.043 (se 0.017-0.021), amplitudes 0.058 and 0.073
(inverse-variance means of the two, scaled to N = 5000). At r = 0.9
(t = 1800, N = 5000, 96 ensembles): n +0.026 +- 0.012, sigma +0.032 +- 0.015.
The bias falls with r; between the three restitutions it is interpolated
linearly. n from beta = 1/S shows none (|bias| < 0.013, within 1.7 se).
Each amplitude is known to 25-45%. It is reported, not removed from the
estimates."""
FINITE_N_EXPONENT = 2.0 / 3.0

_T_GRID = tuple(float(10.0 * 2.0 ** (j / 4.0)) for j in range(0, 94))  # 10 .. 1.0e8
PATH_ACCURACY = 3e-4
"""Accuracy of the pseudo-true values on the mean-field path (the grid's second-order
error near k = 0 during the approach, up to 3e-4 at r = 0.5, docs/theory.md §2.4;
a bias rule below it is refused as not meaningful)."""
MIN_PLAN_FRACTION = 0.005
"""Smallest batch fraction planned: the batch map's path costs ``t / f`` steps, and
below it the path to the scheme's stationary law takes more than about 1e6 steps
(the batch law is then within ``O(f)`` of the exact scheme's)."""
BATCH_R_MAX = 0.95
"""Largest restitution at which a batch-scheme plan follows the batch map's own path.

Beyond it the path to the times the rule needs takes more than 1e6 steps (``t / f``;
``t`` near 2e4 at r = 0.97 and 2e5 at r = 0.99 for 8e4 points), so the plan's
finite-time bias is that of the continuous-time path (:mod:`superstat.planning.cf_ode`,
measured from its own limit), taken from the batch scheme's stationary values
(:func:`superstat.planning.stationary.batch_fixed_point`). The two paths relax alike
but not identically: at r = 0.95 and 8e4 points the stand-in plans t = 7241 where the
batch path plans 6089, one grid step longer (its n (beta) bias is 0.0039 against the
path's 0.0022, 0.12 posterior sd apart; ``tests/planning/test_planning_stationary.py``)."""


class BeckPlan(NamedTuple):
    """Settings of a Beck-test run and what they are expected to give.

    ``bias`` and ``sd`` map each of ``QUANTITIES`` to its expected bias (the
    sum of ``bias_time``, finite time and time step from the mean-field
    theory, and ``bias_finite_n``, the measured finite-N law) and i.i.d.
    posterior sd; ``truth`` to the value the interval should cover (the
    ``N -> inf`` answer); ``ok`` is False when some ``|bias_time| > rho sd``
    or the cost exceeds the budget (``problems`` says which; the planner's
    choice of t meets the rule), and
    ``finite_n_notes`` lists the quantities whose finite-N bias exceeds half
    a posterior sd;
    ``chosen`` lists the settings the planner picked (the others were given);
    ``within_budget`` is False when ``predicted_seconds`` exceeds the budget
    (``problems`` then gives the cost and the settings the rule needs).
    """

    r: float
    method: str
    fraction: float | None
    n_particles: int
    n_ensembles: int
    t: float
    q: float
    truth: dict
    expected: dict
    bias: dict
    bias_time: dict
    bias_finite_n: dict
    sd: dict
    ok: bool
    problems: list
    finite_n_notes: list
    chosen: tuple
    predicted_seconds: float
    within_budget: bool = True

    def as_dict(self) -> dict:
        d = self._asdict()
        d["chosen"] = list(self.chosen)
        return d


def _values(e: es.Estimands) -> dict:
    return {
        "n_velocities": e.n_velocities,
        "n_beta": e.n_beta,
        "sigma_tail": e.sigma_tail,
        "difference": e.n_velocities - (2.0 * e.sigma_tail - 1.0),
    }


@functools.lru_cache(maxsize=64)
def _truth_cached(r, method, fraction, q):
    return truth(r, method=method, fraction=fraction, q=q)


def truth(r, *, method="exact", fraction=0.02, q=0.1) -> dict:
    """The values a calibrated interval should cover (see module docstring).

    Batch scheme: the pseudo-true values of its stationary law, the limit of
    the mean-field path (:func:`superstat.planning.stationary.stationary_values`).
    """
    if not is_discrete(method):
        return {"n_velocities": 3.0, "n_beta": 3.0, "sigma_tail": 2.0, "difference": 0.0}
    import jax

    with jax.enable_x64(True):
        v = st.stationary_values(float(r), float(fraction), float(q))
    return _with_difference(v)


def _with_difference(v: dict) -> dict:
    out = {k: float(v[k]) for k in ("n_velocities", "n_beta", "sigma_tail")}
    out["difference"] = out["n_velocities"] - (2.0 * out["sigma_tail"] - 1.0)
    return out


def _sd(n_total: float, q: float) -> dict:
    f = es.fisher_sd(q)
    sv = f["n_velocities"] / math.sqrt(n_total)
    ss = f["sigma_tail"] / math.sqrt(q * n_total)
    return {
        "n_velocities": sv,
        "n_beta": f["n_beta"] / math.sqrt(n_total),
        "sigma_tail": ss,
        "difference": math.sqrt(sv * sv + 4.0 * ss * ss),
    }


@functools.lru_cache(maxsize=512)
def _pseudo_true_cached(r, t, method, fraction, q):
    args = ("pseudo_true", r, t, method, fraction, q)
    stored = _memo.lookup(args)
    if stored is not None and len(stored) == len(es.Estimands._fields):
        return es.Estimands(*stored)
    e = es.pseudo_true(r, t, method=method, fraction=fraction, q=q)
    _memo.store(args, e)
    return e


def expected_bias(
    r, t, *, method="exact", fraction=0.02, q=0.1, truth_values=None
) -> tuple[dict, dict]:
    """``(expected, bias)``: pseudo-true values at ``t`` and their distance from the truth.

    Exact scheme: the bias is measured from the pseudo-true values of Eq. (2)'s
    cf on the planner's grid (the limit of the continuous-time path), so the
    quadrature error of the functionals cancels
    (:func:`superstat.planning.stationary.exact_floor`); ``expected`` is the
    truth plus that bias.
    """
    path = _path_method(r, method)
    e = _pseudo_true_cached(float(r), float(t), path, float(fraction), float(q))
    raw = _values(e)
    tv = truth_values or truth(r, method=method, fraction=fraction, q=q)
    ref = tv if path == method else truth(r, method=path)
    if not is_discrete(path):
        floor = dict(_floor_cached(float(r), float(q)))
        floor["difference"] = floor["n_velocities"] - 2.0 * floor["sigma_tail"]
    else:
        floor = dict.fromkeys(QUANTITIES, 0.0)
    bias = {k: raw[k] - ref[k] - floor[k] for k in QUANTITIES}
    return {k: tv[k] + bias[k] for k in QUANTITIES}, bias


def _path_method(r, method) -> str:
    """The scheme whose mean-field path gives the finite-time bias (see ``BATCH_R_MAX``)."""
    return "exact" if is_discrete(method) and float(r) > BATCH_R_MAX else method


@functools.lru_cache(maxsize=64)
def _floor_cached(r, q):
    import jax

    with jax.enable_x64(True):
        return st.exact_floor(r, q)


def finite_n_bias(n_particles: int, r: float = 0.5) -> dict:
    """Expected finite-N bias of each quantity for ensembles of ``n_particles`` at
    restitution ``r``.

    ``C(r) (5000/N)^(2/3)`` with ``C`` interpolated linearly in ``r`` between
    the restitutions of ``FINITE_N_BIAS`` (constant beyond them).
    """
    f = (5000.0 / float(n_particles)) ** FINITE_N_EXPONENT
    rs = sorted(FINITE_N_BIAS)
    b = {k: float(np.interp(float(r), rs, [FINITE_N_BIAS[x][k] for x in rs])) * f
         for k in ("n_velocities", "n_beta", "sigma_tail")}
    b["difference"] = b["n_velocities"] - 2.0 * b["sigma_tail"]
    return b


def _meets(bias, sd, rho):
    return [k for k in QUANTITIES if not abs(bias[k]) <= rho * sd[k]]


def _t_needed(r, n_total, *, method, fraction, q, rho, tv, t_max=math.inf):
    """Shortest grid time meeting the rule at ``n_total`` points, or None on the grid.

    Past the transient the biases fall like ``1/t`` (docs/theory.md §8.2), so
    the rule, once met, stays met: the search probes grid indices 0, 1, 3,
    7, ... (the batch map's path: 0, 4, 8, ..., doubling t, since its cost
    grows with t) until the rule holds, then bisects (on ``log t``, the grid being
    geometric with ratio ``2^(1/4)``) between the last failing and the first
    passing index. Each probe is one lookup of the mean-field path (its cost
    does not grow with ``t`` for the exact scheme).
    """
    sd = _sd(n_total, q)
    grid = np.asarray([x for x in _T_GRID if x <= t_max] or _T_GRID[:1])
    path = _path_method(r, method)
    floor_beta = 0.0 if is_discrete(path) else _floor_cached(float(r), float(q))["n_beta"]
    ref_beta = tv["n_beta"] if path == method else 3.0

    def holds(i):
        t = float(grid[i])
        # n from beta is a closed form of the law (no fit): where it alone breaks the rule
        # (a law still near the Gaussian, n in the thousands) the answer is known without
        # the three fits, and is the same answer (the rule needs every quantity)
        k, G = es.mean_field_cf(float(r), t, path, float(fraction))
        b_beta = es.pseudo_true_chi2(k, G) - ref_beta - floor_beta
        if not abs(b_beta) / (rho * sd["n_beta"]) <= 1.0:
            return False
        _, b = expected_bias(r, t, method=method, fraction=fraction, q=q, truth_values=tv)
        return max(abs(b[k]) / (rho * sd[k]) for k in QUANTITIES) <= 1.0

    if holds(0):
        return float(grid[0])
    # the batch map's path costs t / f steps, so its probes double t (4 grid steps) and
    # never overshoot the answer by more than 2x; the continuous-time path's probes cost
    # the same at every t and double the index
    discrete = is_discrete(path)
    lo, step = 0, (4 if discrete else 1)
    while True:
        hi = min(lo + step, grid.size - 1)
        if holds(hi):
            break
        if hi == grid.size - 1:
            return None
        lo, step = hi, (step if discrete else 2 * step)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if holds(mid):
            hi = mid
        else:
            lo = mid
    return float(grid[hi])


def pure_gas_of(scene):
    """The :class:`~superstat.PureGas` whose mean-field law is that of a one-species scene.

    A scene of one species (the scene protocol, docs/scenes.md) collides with
    one gain ``g = g_11``: ``v' = v - g (v - v_partner)`` for both particles
    of a pair (Eq. (5); for particles of mass ``m`` and restitution ``r``,
    ``g = (1 + r) m/(m + m) = (1 + r)/2``: the mass cancels). The velocities
    start Gaussian with ``<v^2> = 1/m`` and every collision is linear in
    them, so the run is the pure gas's of restitution ``r = 2 g - 1``
    (seed Eq. (1)) scaled by ``m^(-1/2)``, and its scaled law, the
    pseudo-true values and the finite-N law are the pure gas's. Returns
    ``PureGas(r = 2 g - 1)``; a :class:`~superstat.PureGas` is returned as it is.

    Refused (``ValueError``, before any work): not one species, a passive
    species, fractions other than ``(1,)``, a gain outside ``[1/2, 1)``
    (``r = 2 g - 1`` in ``[0, 1)``: ``g = 1`` is elastic, no cooling and no
    Beck test; ``g < 1/2`` is a restitution below 0, not planned), a sweep
    (a gain of more than one value), and whatever the scene's own
    ``check_mean_field()`` refuses.

    Example::

        >>> from superstat import PureGas
        >>> pure_gas_of(PureGas(r=0.5)).r
        0.5
    """
    from superstat.scenes import PureGas

    if isinstance(scene, PureGas):
        return scene
    name = type(scene).__name__
    species = tuple(getattr(scene, "species", ()))
    if len(species) != 1:
        raise ValueError(f"the scene must have one species to be planned as a pure gas, got "
                         f"{len(species)} ({species}) for a {name}")
    passive = getattr(scene, "is_passive", None)
    if passive is not None and any(passive()):
        raise ValueError(f"the one species of a {name} must not be passive (passive = "
                         f"{tuple(passive())}): a passive species needs a fluid to meet")
    x = np.asarray(scene.fractions, dtype=np.float64).ravel()
    if x.size != 1 or float(x[0]) != 1.0:
        raise ValueError(f"fractions of a one-species scene must be (1,), got {tuple(x)} "
                         f"for a {name}")
    g = np.asarray(scene.gains, dtype=np.float64).ravel()
    if g.size != 1:
        raise ValueError(f"gains[0][0] of a {name} must be one number to plan (a sweep is "
                         f"planned point by point), got {g.size} values")
    g = float(g[0])
    if not (math.isfinite(g) and 0.5 <= g < 1.0):
        raise ValueError(
            f"gains[0][0] (the gain g of {name}'s one species) must be in [0.5, 1), got {g!r}: "
            "the pure gas of restitution r = 2 g - 1 in [0, 1) (g = 1 is elastic, with no "
            "cooling and no Beck test; g < 1/2 is a restitution below 0)")
    check = getattr(scene, "check_mean_field", None)
    if check is not None:
        check()
    return PureGas(r=2.0 * g - 1.0)


def plan_beck_run(
    r,
    *,
    method: str = "exact",
    fraction: float | None = None,
    n_particles: int | None = None,
    n_ensembles: int | None = None,
    t: float | None = None,
    q: float = 0.1,
    rho: float = 0.2,
    budget_s: float = 40.0,
    target_points: int = 80_000,
    backend: str = "jax",
) -> BeckPlan:
    """Choose the settings the user did not give, and predict what they give.

    Args:
      r: restitution, ``0 <= r < 1``.
      method: ``"exact"`` or ``"batch"`` (then ``fraction``, default 0.02).
      n_particles, n_ensembles, t: fixed if given, chosen otherwise: ``E = 8``
        (fewer, larger ensembles: the finite-N bias falls like ``N^(-2/3)``),
        ``N`` the largest of ``target_points / E`` down to ``MIN_PARTICLES``
        whose needed time fits ``budget_s``, ``t`` the shortest time on a
        geometric grid (ratio ``2^(1/4)``) meeting the bias rule.
      q: tail fraction of the speeds for ``sigma``.
      rho: the bias rule's ratio.
      backend: the collision backend the run will use (``"jax"``, ``"numba"``
        or ``"auto"``, as in :func:`superstat.collisions.simulate`); it sets
        the nominal rate of the budget.

    Example::

        >>> p = plan_beck_run(0.5)
        >>> p.ok, p.n_ensembles
        (True, 8)
    """
    r = check_range("r", r, 0.0, 1.0, hi_open=True)
    check_choice("method", method, ("exact", "batch"))
    if cf_ode.uses_discrete_map(method):
        fraction = (0.02 if fraction is None
                    else check_range("fraction", fraction, MIN_PLAN_FRACTION, 1.0))
        if fraction == 1.0:
            raise ValueError(
                "fraction must be < 1 for a batch-scheme plan, got 1: when every particle "
                "collides at every step the map G -> G(pk/lambda) G(qk/lambda) has the "
                "Gaussian as its stationary law (central limit theorem; the tail exponent of "
                "superstat.theory.batch_velocity_tail_exponent is infinite), so n and sigma "
                "are infinite and there is no Beck test to plan")
    else:
        if fraction is not None:
            raise ValueError(
                f"fraction is a batch-scheme setting; got fraction={fraction!r} with "
                "method='exact' (leave it None)")
        fraction = None
    check_int("target_points", target_points, 2)
    if n_particles is not None:
        check_int("n_particles", n_particles, 2)
    if n_ensembles is not None:
        check_int("n_ensembles", n_ensembles, 1)
    if t is not None:
        t = check_positive("t", t)
    q = check_range("q", q, 0.0, 1.0, lo_open=True, hi_open=True)
    rho = check_positive("rho", rho)
    budget_s = check_positive("budget_s", budget_s)
    f_eff = 0.02 if fraction is None else fraction
    tv = dict(_truth_cached(float(r), method, float(f_eff), float(q)))
    from superstat.collisions.schemes import choose_backend

    check_choice("backend", backend, ("jax", "numba", "auto"))
    numba_backend = choose_backend(backend, method) == "numba"
    rate = NOMINAL_RATE[f"{method}-numba" if numba_backend else method]
    chosen = []
    E = n_ensembles
    if E is None:
        E = 8
        chosen.append("n_ensembles")
    if n_particles is None:
        chosen.append("n_particles")
        cands = [int(target_points // E)]
        while cands[-1] > MIN_PARTICLES:
            cands.append(max(MIN_PARTICLES, int(cands[-1] / 1.5)))
        cands = [max(c, MIN_PARTICLES) for c in cands]
    else:
        cands = [int(n_particles)]
    N = cands[-1]
    tt = t
    need_t = None
    if t is None and n_particles is None and len(cands) > 1:
        # the cost grows with N (so does the time needed): if even the smallest N is over
        # the budget, no larger one is tried
        small = _t_needed(r, cands[-1] * E, method=method, fraction=f_eff, q=q, rho=rho, tv=tv)
        if small is None or cands[-1] * E * small / 2.0 / rate > budget_s:
            cands = cands[-1:]
    for cand in cands:
        # the cost is estimated before anything is simulated: E N t / 2 at the nominal rate
        need = t if t is not None else _t_needed(
            r, cand * E, method=method, fraction=f_eff, q=q, rho=rho, tv=tv
        )
        need_t = need
        if need is None:
            need = _T_GRID[-1]
        N, tt = cand, need
        if cand * E * need / 2.0 / rate <= budget_s or n_particles is not None:
            break
    if t is None:
        chosen.append("t")
    exp, bias_t = expected_bias(r, tt, method=method, fraction=f_eff, q=q, truth_values=tv)
    sd = _sd(N * E, q)
    problems = [
        f"{k}: expected finite-time bias {bias_t[k]:+.4f} is {abs(bias_t[k]) / sd[k]:.2f} "
        f"posterior sd (rule: <= {rho})"
        for k in _meets(bias_t, sd, rho)
    ]
    floor = min(rho * sd[k] for k in QUANTITIES)
    if floor < PATH_ACCURACY:
        problems.append(
            f"the rule asks biases below {floor:.2g}, under the mean-field path's numerical "
            f"accuracy ({PATH_ACCURACY:g}, docs/theory.md §2.4): the chosen t is not "
            "meaningful at this rho")
    if t is None and need_t is None:
        problems.append(
            f"the rule cannot be met by t = {_T_GRID[-1]:.3g} with {N * E} points "
            f"(rho = {rho:g}); the plan takes the grid's end")
    seconds = N * E * tt / 2.0 / rate
    within = seconds <= budget_s
    if not within:
        problems.append(
            f"predicted cost {seconds:.3g} s exceeds budget_s = {budget_s:g} s: the rule needs "
            f"t = {tt:.4g} with n_particles = {N}, n_ensembles = {E} "
            f"({N * E * tt / 2.0:.3g} pair collisions at {rate:.2g}/s); give "
            f"budget_s >= {seconds:.3g}, fewer points or a larger rho")
    bn = finite_n_bias(N, r)
    bias = {k: bias_t[k] + bn[k] for k in QUANTITIES}
    finite_n_notes = [
        f"{k}: expected finite-N bias {bn[k]:+.4f} (N = {N} per ensemble) is "
        f"{abs(bn[k]) / sd[k]:.2f} posterior sd; fewer, larger ensembles reduce it"
        for k in QUANTITIES
        if abs(bn[k]) > 0.5 * sd[k]
    ]
    return BeckPlan(
        r=float(r),
        method=method,
        fraction=fraction,
        n_particles=int(N),
        n_ensembles=int(E),
        t=float(tt),
        q=float(q),
        truth=tv,
        expected=exp,
        bias=bias,
        bias_time=bias_t,
        bias_finite_n=bn,
        sd=sd,
        ok=not problems,
        problems=problems,
        finite_n_notes=finite_n_notes,
        chosen=tuple(chosen),
        predicted_seconds=seconds,
        within_budget=within,
    )
