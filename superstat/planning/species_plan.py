r"""Settings and theory values for the Beck test on the Mixture and Impurity scenes.

The counterpart of :mod:`superstat.planning.beck_plan` for scenes with two
populations (docs/theory.md §10). For each species it gives

* what the theory predicts for the far tail: the tail exponent ``s``
  (``P_a(c) ~ |c|^-(s+1)``) and the ``n`` and ``sigma`` it implies if the
  Beck relations held, ``n_theory = s`` (Eq. (18): ``n = 2 sigma - 1``) and
  ``sigma_theory = (s + 1)/2`` (the Lorentzian ``(1 + c^2)^-sigma`` falls
  like ``c^-2 sigma``). Mixture: ``s`` from
  :func:`superstat.theory.mixture_tail_exponent`, common to both species
  (§3.3). Impurity: ``s = 3``, the fluid's, when
  ``1 - |Q|^3 - 3P(1-P) > 0`` (§4.5), else the Kesten root of
  ``|Q|^s = 1 - s P(1-P)``; the fluid is the pure gas (``s = 3``);
* whether the species has a Student-t law at all (``student_t_law``): only a
  species that is the pure gas does (a mixture of equal masses and
  restitutions; the fluid of an impurity scene; an impurity with ``|Q| = P``
  or ``1 - P``, whose scaled law is the fluid's, docs/theory.md §10.1).
  Otherwise its law is a Gaussian scale mixture whose ``beta = 1/S`` is not
  chi-square, and the intervals test a model that does not hold;
* the pseudo-true values (what each fit converges to, docs/theory.md §8.1)
  under the species' mean-field law at time ``t`` (``expected``) and in its
  late-time state (``truth``), from :func:`superstat.planning.species_cf`;
  hence the expected finite-time bias ``expected - truth`` and the model
  bias ``truth - theory`` (the distance of the fitted n or sigma from the
  tail exponent's value, at this tail fraction ``q``).

Time. The late-time state is located by doubling ``t`` until no pseudo-true
value moves by more than ``max(STATIONARY_TOL, 0.1 rho sd_min)`` (``sd_min``
the smallest expected posterior sd of the run; up to ``t = 10^6``, each
doubling one lookup of the continuous-time path, whose cost does not grow
with ``t``, :mod:`superstat.planning.cf_ode`); the planner then takes the
shortest time on the grid ``t_j = 10 * 2^(j/4)`` (by bisection on ``log t``)
at which every species' finite-time bias is at most ``rho`` times its
expected posterior sd (the Fisher sd of Eq. (2) at that species' number of
points, as for the pure gas). The run's cost (collisions at a nominal rate)
is estimated before any simulation; a plan beyond ``budget_s`` says so, with
the cost and the settings the late-time state needs. Scenes with no Beck test
(an elastic mixture or fluid, an impurity with ``|Q| >= Q_c``, a species of
fewer than 2 particles) are refused before any work. The mixture's
temperature relaxation rate ``mu2 - mu1`` (the gap between the eigenvalues
of the linear equations of §3.2) is reported beside it: the time to relax
comes from the mean-field equations, not from trial.

Not predicted: the finite-N bias of a species (the pure-gas law of
``beck_plan.FINITE_N_BIAS`` is measured for one species; the impurity's and
the mixture species' excesses are measured, not modelled, in
benchmarks/finite_n_species.md), and the between-ensemble scatter.
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import numpy as np

from superstat._validation import check_choice, check_int, check_positive, check_range
from superstat.planning import cf_ode
from superstat.planning import estimands as es
from superstat.planning.species_cf import species_cf

__all__ = [
    "SpeciesTheory",
    "SpeciesPlan",
    "scene_theory",
    "plan_species_run",
    "stationary_values",
    "pseudo_true_species",
    "NOMINAL_RATE",
    "STATIONARY_TOL",
]

NOMINAL_RATE = {"exact": 1.5e6, "batch": 5.0e6, "exact-numba": 2.0e7, "batch-numba": 1.5e7}
"""Collisions per second of ``simulate`` (pairs, plus impurity events), measured on 2 CPU
cores; ``*-numba``: the compiled CPU backend (as in
:data:`superstat.planning.beck_plan.NOMINAL_RATE`)."""
STATIONARY_TOL = 2e-4
KEYS = ("n_velocities", "n_beta", "sigma_tail")
_T_GRID = tuple(float(10.0 * 2.0 ** (j / 4.0)) for j in range(0, 94))  # 10 .. 1.0e8


class SpeciesTheory(NamedTuple):
    """What the theory says about one species (no simulation involved).

    ``tail_exponent`` s; ``n_theory = s``; ``sigma_theory = (s + 1)/2``;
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


_NO_T = (
    "no Student-t law: the theory gives this species no chi-square beta (its S "
    "recursion is not the pure gas's), so n from the velocities, n from beta and "
    "2 sigma - 1 need not agree; the intervals test a model that does not hold, "
    "and they converge to the pseudo-true values ('truth'), not to n_theory, "
    "which only the far tail reaches"
)


@functools.singledispatch
def scene_theory(scene) -> dict:
    """``{species name: SpeciesTheory}`` for a Mixture or an Impurity scene."""
    raise TypeError(f"scene_theory needs a Mixture or Impurity scene, got {type(scene).__name__}")


def _register():
    import superstat.theory as th
    from superstat.scenes import Impurity, Mixture

    @scene_theory.register(Mixture)
    def _(scene):
        args = tuple(float(getattr(scene, f)) for f in ("m1", "m2", "p", "r11", "r22", "r12"))
        m1, m2, p, r11, r22, r12 = args
        s = float(th.mixture_tail_exponent(*args))
        R = float(th.mixture_temperature_ratio(*args))
        lam = float(th.mixture_cooling_rate(*args))
        a11, a12, a21, a22 = (float(x) for x in th.mixture_rates(*args))
        ev = np.sort(np.linalg.eigvals(np.array([[a11, -a12], [-a21, a22]])).real)
        pure = m1 == m2 and r11 == r22 == r12
        extra = {
            "temperature_ratio_T1_over_T2": R,
            "cooling_rate": lam,
            "temperature_relaxation_rate": float(ev[1] - ev[0]),
            "temperature_relaxation_time": float(1.0 / (ev[1] - ev[0])),
        }
        note = (
            "this mixture is the pure gas (equal masses and restitutions): Student-t, n = 3"
            if pure
            else _NO_T
        )
        return {
            name: SpeciesTheory(name, s, s, 0.5 * (s + 1.0), pure, note, extra)
            for name in ("1", "2")
        }

    @scene_theory.register(Impurity)
    def _(scene):
        r, r0, mu = float(scene.r), float(scene.r0), float(scene.mass_ratio)
        P, Q = (float(x) for x in th.impurity_PQ(r, r0, mu))
        Pp = P * (1.0 - P)
        theta = float(th.impurity_theta(P, Q))
        amp = float(th.impurity_tail_amplitude(P, Q))
        if 1.0 - abs(Q) ** 3 - 3.0 * Pp > 0:
            s = 3.0
        else:  # Kesten-Goldie root of |Q|^s = 1 - s P(1-P) in (2, 3]
            lo, hi = 2.0, 3.0
            for _ in range(80):
                mid = 0.5 * (lo + hi)
                if abs(Q) ** mid - (1.0 - mid * Pp) > 0:
                    hi = mid
                else:
                    lo = mid
            s = 0.5 * (lo + hi)
        # |Q| = P or 1 - P: the impurity law is the fluid's, rescaled (docs/theory.md §10.1)
        same = min(abs(abs(Q) - P), abs(abs(Q) - (1.0 - P))) < 1e-12
        extra = {
            "P": P,
            "Q": Q,
            "theta": theta,
            "T_imp_over_T_fluid": mu * theta,
            "tail_amplitude": amp,
            "series_B3_applies": Q >= 0,
        }
        fluid = SpeciesTheory(
            "fluid",
            3.0,
            3.0,
            2.0,
            True,
            "the fluid is the pure gas: Student-t, n = 3, sigma = 2",
            {},
        )
        note = (
            "|Q| = P or 1 - P: the impurity's law is the fluid's, rescaled: Student-t, n = 3"
            if same
            else _NO_T + "; its law is Eq. (3), a sum of (1 + c^2)^-m terms (Q >= 0), or the "
            "perpetuity of docs/theory.md §4.5 (any Q)"
        )
        if not math.isfinite(amp):
            note += (
                f"; 1 - |Q|^3 - 3P(1-P) <= 0, so the fluid-driven c^-4 tail has no finite "
                f"amplitude (tail_amplitude = inf): the impurity's own tail c^-(s+1) with "
                f"s = {s:.4g} < 3 dominates (docs/theory.md §4.5)")
        imp = SpeciesTheory("impurity", s, s, 0.5 * (s + 1.0), same, note, extra)
        return {"fluid": fluid, "impurity": imp}


_register()


@functools.lru_cache(maxsize=1024)
def _pt(scene_key, t, method, fraction, q):
    scene = scene_key[0](*scene_key[1])
    k, G, _ = species_cf(scene, t, method=method, fraction=fraction)
    out = []
    for row in G:
        n_v, _ = es.pseudo_true_student_t(k, row)
        n_b = es.pseudo_true_chi2(k, row)
        sig, _, _ = es.pseudo_true_tail(k, row, q=q)
        out.append({"n_velocities": n_v, "n_beta": n_b, "sigma_tail": sig})
    return tuple(out)


def _key(scene):
    import dataclasses

    return (type(scene), tuple(float(getattr(scene, f.name)) for f in dataclasses.fields(scene)))


def pseudo_true_species(scene, t, *, method="exact", fraction=0.02, q=0.1) -> dict:
    """``{species: {n_velocities, n_beta, sigma_tail}}``: pseudo-true values at time ``t``.

    Example::

        >>> from superstat.scenes import Impurity
        >>> v = pseudo_true_species(Impurity(0.5, 0.5, 1.0), 200.0)   # Q = P: a fluid particle
        >>> round(v["impurity"]["n_beta"], 2)
        3.0
    """
    names = list(scene_theory(scene))
    vals = _pt(_key(scene), float(t), method, float(fraction), float(q))
    return dict(zip(names, [dict(v) for v in vals], strict=True))


def stationary_values(
    scene, *, method="exact", fraction=0.02, q=0.1, t0=25.0, t_max=1.0e6, tol=STATIONARY_TOL
):
    """Late-time pseudo-true values and the time ``t_stat`` at which they were found.

    Doubles ``t`` from ``t0`` until no value moves by more than ``tol``;
    returns ``(values, t_stat, converged)``.
    """
    t = float(t0)
    prev = pseudo_true_species(scene, t, method=method, fraction=fraction, q=q)
    while t < t_max:
        t *= 2.0
        cur = pseudo_true_species(scene, t, method=method, fraction=fraction, q=q)
        move = max(abs(cur[a][k] - prev[a][k]) for a in cur for k in KEYS)
        if move <= tol:
            return cur, t, True
        prev = cur
    return prev, t, False


def _sd(n_points: float, q: float) -> dict:
    f = es.fisher_sd(q)
    return {
        "n_velocities": f["n_velocities"] / math.sqrt(n_points),
        "n_beta": f["n_beta"] / math.sqrt(n_points),
        "sigma_tail": f["sigma_tail"] / math.sqrt(q * n_points),
    }


class SpeciesPlan(NamedTuple):
    """Settings of a species Beck-test run and the theory's values for each species.

    ``species[name]`` is a dict with the :class:`SpeciesTheory` fields and
    ``truth`` (late-time pseudo-true values), ``expected`` (at ``t``),
    ``bias_time`` (``expected - truth``), ``bias_model`` (``truth - theory``,
    the theory being ``n_theory`` for both n and ``sigma_theory`` for sigma),
    ``expected_bias`` (``expected - theory``: what an interval's centre is
    expected to miss ``n_theory`` / ``sigma_theory`` by), ``sd`` (Fisher sd
    at the species' points) and ``n_points``.
    """

    scene: object
    method: str
    fraction: float | None
    n_particles: int
    n_impurities: int
    n_ensembles: int
    t: float
    q: float
    species: dict
    t_stationary: float
    stationary_converged: bool
    ok: bool
    problems: list
    chosen: tuple
    predicted_seconds: float
    not_predicted: list
    within_budget: bool = True


def _counts(scene, N, n_imp):
    from superstat.scenes import Mixture

    if isinstance(scene, Mixture):
        p = float(scene.p)
        n1 = int(round(p * N))  # as superstat.collisions.kernels.n_species1
        if n1 < 2 or N - n1 < 2:
            raise ValueError(
                f"p must leave each species at least 2 particles: p in "
                f"[{1.5 / N:.3g}, {1.0 - 1.5 / N:.3g}] for n_particles = {N}, got p = {p:g} "
                f"({n1} and {N - n1} particles)")
        return {"1": n1, "2": N - n1}
    return {"fluid": N, "impurity": n_imp}


def _check_scene(scene, n_impurities):
    """Refuse, before any work, scenes without a Beck test to plan."""
    import superstat.theory as th
    from superstat.scenes import Mixture

    if isinstance(scene, Mixture):
        if n_impurities is not None:
            raise ValueError(
                f"n_impurities is an Impurity-scene setting; got n_impurities={n_impurities!r} "
                "for a Mixture (leave it None)")
        if float(scene.r11) == float(scene.r22) == float(scene.r12) == 1.0:
            raise ValueError(
                "r11 = r22 = r12 = 1 (elastic mixture): no cooling, the Gaussian start is the "
                "equilibrium (Maxwell) law at every time, so n and sigma are infinite and there "
                "is no Beck test to plan; give some restitution r < 1")
        return
    r, r0, mu = float(scene.r), float(scene.r0), float(scene.mass_ratio)
    if r == 1.0:
        raise ValueError(
            "r must be < 1 for an Impurity plan: an elastic fluid (r = 1) stays Gaussian, so "
            "n and sigma are infinite and there is no Beck test to plan")
    P, Q = (float(x) for x in th.impurity_PQ(r, r0, mu))
    qc = math.sqrt(1.0 - 2.0 * P * (1.0 - P))
    if not abs(Q) < qc:
        # Q = (mu - r0)/(mu + 1) is increasing in mu: |Q| < Q_c for mu in (lo, hi)
        lo = max(0.0, (r0 - qc) / (1.0 + qc))
        hi = (r0 + qc) / (1.0 - qc) if qc < 1 else math.inf
        raise ValueError(
            f"mass_ratio must give |Q| < Q_c = sqrt((1 + r^2)/2) = {qc:.6g} (Q = "
            f"(mass_ratio - r0)/(mass_ratio + 1) = {Q:.6g}): mass_ratio in ({lo:.6g}, {hi:.6g}) "
            f"at r = {r:g}, r0 = {r0:g}; beyond it the impurity has no scaling state with a "
            "finite temperature ratio (docs/theory.md §4.4)")


def plan_species_run(
    scene,
    *,
    method: str = "exact",
    fraction: float | None = None,
    n_particles: int | None = None,
    n_impurities: int | None = None,
    n_ensembles: int | None = None,
    t: float | None = None,
    q: float = 0.1,
    rho: float = 0.2,
    target_points: int = 80_000,
    budget_s: float = 40.0,
    backend: str = "jax",
) -> SpeciesPlan:
    """Choose the settings the user did not give and state the theory's values.

    Defaults: ``E = 8`` ensembles of ``N = target_points / E`` particles (and
    as many impurities), ``t`` the shortest grid time meeting the bias rule
    for every species (see the module docstring). ``budget_s``: seconds of
    simulation the plan may cost at the nominal rate of ``backend``
    (``"jax"``, ``"numba"`` or ``"auto"``); beyond it ``within_budget`` is
    False and ``problems`` gives the cost.

    Example::

        >>> from superstat.scenes import Mixture
        >>> p = plan_species_run(Mixture(1.0, 4.0, 0.5, 0.5, 0.5, 0.5))   # doctest: +SKIP
        >>> p.species["1"]["n_theory"]                                    # doctest: +SKIP
        4.0912...
    """
    from superstat.scenes import Impurity, Mixture

    if not isinstance(scene, (Mixture, Impurity)):
        raise TypeError(
            f"plan_species_run needs a Mixture or Impurity scene, got {type(scene).__name__}"
        )
    check_choice("method", method, ("exact", "batch"))
    if cf_ode.uses_discrete_map(method):
        fraction = (
            0.02 if fraction is None else check_range("fraction", fraction, 0.005, 1.0)
        )
    else:
        if fraction is not None:
            raise ValueError(
                f"fraction is a batch-scheme setting; got fraction={fraction!r} with "
                "method='exact' (leave it None)")
        fraction = None
    q = check_range("q", q, 0.0, 1.0, lo_open=True, hi_open=True)
    rho = check_positive("rho", rho)
    check_int("target_points", target_points, 2)
    budget_s = check_positive("budget_s", budget_s)
    check_choice("backend", backend, ("jax", "numba", "auto"))
    _check_scene(scene, n_impurities)
    from superstat.collisions.schemes import choose_backend

    numba_backend = choose_backend(backend, method) == "numba"
    rate = NOMINAL_RATE[f"{method}-numba" if numba_backend else method]
    chosen = []
    E = n_ensembles
    if E is None:
        E, _ = 8, chosen.append("n_ensembles")
    else:
        check_int("n_ensembles", E, 1)
    N = n_particles
    if N is None:
        N, _ = int(target_points // E), chosen.append("n_particles")
    else:
        check_int("n_particles", N, 2)
    n_imp = 0
    if isinstance(scene, Impurity):
        n_imp = n_impurities
        if n_imp is None:
            n_imp, _ = N, chosen.append("n_impurities")
        else:
            check_int("n_impurities", n_imp, 1)
    if t is not None:
        t = check_positive("t", t)
    f_eff = 0.02 if fraction is None else fraction
    kw = dict(method=method, fraction=f_eff, q=q)
    counts = _counts(scene, N, n_imp)
    theory = scene_theory(scene)
    sd = {a: _sd(counts[a] * E, q) for a in theory}
    # the late-time values need be known only to a small part of the interval width
    tol = max(STATIONARY_TOL, 0.1 * rho * min(v for d in sd.values() for v in d.values()))
    truth, t_stat, conv = stationary_values(scene, tol=tol, **kw)

    def bias_at(tt):
        ex = pseudo_true_species(scene, tt, **kw)
        return ex, {a: {k: ex[a][k] - truth[a][k] for k in KEYS} for a in theory}

    def holds(tt):
        _, b = bias_at(tt)
        return all(abs(b[a][k]) <= rho * sd[a][k] for a in theory for k in KEYS)

    if t is None:
        chosen.append("t")
        # bisection on log t over the grid up to t_stat (past the transient the
        # biases fall with t; at t_stat the late-time values are reached)
        grid = [x for x in _T_GRID if x < t_stat] + [t_stat]
        if holds(grid[0]):
            t = grid[0]
        else:
            lo, hi = 0, len(grid) - 1
            while hi - lo > 1:
                mid = (lo + hi) // 2
                if holds(grid[mid]):
                    hi = mid
                else:
                    lo = mid
            t = grid[hi]
    expected, bias_t = bias_at(t)
    problems = [
        f"species {a}, {k}: expected finite-time bias {bias_t[a][k]:+.4f} is "
        f"{abs(bias_t[a][k]) / sd[a][k]:.2f} posterior sd (rule: <= {rho})"
        for a in theory
        for k in KEYS
        if not abs(bias_t[a][k]) <= rho * sd[a][k]
    ]
    species = {}
    for a, th in theory.items():
        ref = {"n_velocities": th.n_theory, "n_beta": th.n_theory, "sigma_tail": th.sigma_theory}
        species[a] = {
            **th._asdict(),
            "n_points": counts[a] * E,
            "truth": truth[a],
            "expected": expected[a],
            "bias_time": bias_t[a],
            "bias_model": {k: truth[a][k] - ref[k] for k in KEYS},
            "expected_bias": {k: expected[a][k] - ref[k] for k in KEYS},
            "sd": sd[a],
        }
    pairs = (N / 2.0 + n_imp) * t * E
    seconds = pairs / rate
    within = seconds <= budget_s
    if not conv:
        problems.append(
            f"the late-time state was not reached by t = {t_stat:.3g} (values still moving by "
            f"more than {tol:.2g} over a doubling of t)")
    if not within:
        problems.append(
            f"predicted cost {seconds:.3g} s exceeds budget_s = {budget_s:g} s: the late-time "
            f"state needs t = {t:.4g} (stationary by t = {t_stat:.4g}) with n_particles = {N}, "
            f"n_ensembles = {E} ({pairs:.3g} collisions at {rate:.2g}/s); give budget_s >= "
            f"{seconds:.3g}, fewer points, a larger rho or backend='numba'")
    not_predicted = [
        "finite-N bias of a species (not predicted; measured: pure gas +0.04 in n and +0.05 in "
        "sigma at N = 5000, benchmarks/finite_n.md; impurity sigma +0.05 to +0.09 at N = 5000 "
        "to 40000, mixture species sigma -0.01 to -0.07, benchmarks/finite_n_species.md)",
        "the between-ensemble scatter (the hierarchical fit learns it)",
    ]
    return SpeciesPlan(
        scene=scene,
        method=method,
        fraction=fraction,
        n_particles=int(N),
        n_impurities=int(n_imp),
        n_ensembles=int(E),
        t=float(t),
        q=float(q),
        species=species,
        t_stationary=float(t_stat),
        stationary_converged=bool(conv),
        ok=not problems,
        problems=problems,
        chosen=tuple(chosen),
        predicted_seconds=seconds,
        not_predicted=not_predicted,
        within_budget=within,
    )
