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

Finite N. Where a scene's finite-N shift has been measured
(:data:`FINITE_N_MEASURED`: the seed's Appendix B mixture at ``m2/m1 = 1000``,
benchmarks/species_finite_n_light.md) the plan reports it per species
(``bias_finite_n``, at the plan's particle number, from the measured law) and
lists in ``finite_n_notes`` every quantity whose shift exceeds half the
interval's expected sd, measured too (the between-ensemble scatter of a light
species is several times the i.i.d. value, docs/theory.md §10.3). At the very
settings where replicas of the planned run measured the shifts
(:mod:`superstat.planning.species_calibration`) the plan carries them as
``calibration`` and the species analysis moves its intervals by them. Elsewhere
the finite-N bias of a species is not predicted (the pure-gas law of
``beck_plan.FINITE_N_BIAS`` is measured for one species; the impurity's and
the mixture species' excesses are measured, not modelled, in
benchmarks/finite_n_species.md), nor the between-ensemble scatter.
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

from superstat._validation import check_choice, check_int, check_positive, check_range
from superstat.planning import cf_ode
from superstat.planning import estimands as es
from superstat.planning.beck_plan import NOMINAL_RATE
from superstat.planning.species_calibration import OFFSET, calibration_for
from superstat.planning.species_cf import species_cf
from superstat.scenes import scene_theory
from superstat.theory.mixture import SpeciesTheory

__all__ = [
    "SpeciesTheory",
    "SpeciesPlan",
    "plan_species_run",
    "stationary_values",
    "pseudo_true_species",
    "STATIONARY_TOL",
    "FINITE_N_MEASURED",
    "finite_n_measured",
]

STATIONARY_TOL = 2e-4
KEYS = ("n_velocities", "n_beta", "sigma_tail")
FINITE_N_MEASURED = {
    ("Mixture", (1.0, 1000.0, 0.5, 0.95, 0.95, 0.95)): {
        "reference_particles": 5000,
        "species": {
            "1": {"bias": {"n_velocities": 0.387, "n_beta": 0.195, "sigma_tail": 0.129},
                  "bias_se": {"n_velocities": 0.118, "n_beta": 0.080, "sigma_tail": 0.067},
                  "sd_one_ensemble": {"n_velocities": 3.586, "n_beta": 1.182, "sigma_tail": 1.973},
                  "exponent": {"n_velocities": 1.0, "n_beta": 0.0, "sigma_tail": 1.0}},
            "2": {"bias": {"n_velocities": -0.006, "n_beta": -0.002, "sigma_tail": 0.010},
                  "bias_se": {"n_velocities": 0.004, "n_beta": 0.002, "sigma_tail": 0.008},
                  "sd_one_ensemble": {"n_velocities": 0.146, "n_beta": 0.047, "sigma_tail": 0.171},
                  "exponent": {"n_velocities": 1.0, "n_beta": 0.0, "sigma_tail": 1.0}},
        },
        "source": "benchmarks/species_finite_n_light.md",
    },
}
"""Measured finite-N shifts of the joint fit (one shape for the law pooled over the
ensembles, :func:`superstat.inference.ensemble_fit.joint_mle`) against the mean-field
pseudo-true value solved on a converged grid (the benchmark's table "Pseudo-true values
against the mean-field grid", which the planner's refined values follow, see
:func:`pseudo_true_species`), per scene (type name, field values) and
species: ``bias`` at ``reference_particles`` particles of the species per ensemble, scaling
as ``(reference / N_a)^exponent`` (per quantity: 0, a constant shift, 1/2 or 1, whichever
fits the measured sizes best), ``bias_se`` its standard error (scaled up by
``sqrt(chi2/dof)`` where the sizes scatter more than their errors); ``sd_one_ensemble``: the
jackknife standard error of the joint value times ``sqrt(E)`` at the reference size (the sd
of an ``E``-ensemble interval is it over ``sqrt(E)``, scaling as
``(reference / N_a)^(1/2)``). Written from ``python benchmarks/species_finite_n_light.py``
(its table "Finite-N law"): seven runs at the planner's t, 2500 particles (64 and 192
ensembles), 10^4 (2 x 64), 2 x 10^4 (32) and 4 x 10^4 (2 x 16). The light species' n from
beta is not a smooth function of N over them (docs/theory.md §10.3): its constant is a
measured excess, not a derived law. At the planner's own settings of the scene, 121
replicas of the planned run (benchmarks/species_replicas.md) measure the shifts far more
precisely, and differently (light n from beta none, n from the velocities and sigma
larger): there :data:`~superstat.planning.species_calibration.REPLICA_CALIBRATION` is used
instead, and this law only for other sizes, as a rough guide."""
_T_GRID = tuple(float(10.0 * 2.0 ** (j / 4.0)) for j in range(0, 94))  # 10 .. 1.0e8


class _Settings(NamedTuple):
    """What :func:`~superstat.planning.species_calibration.plan_key` reads of a plan."""

    scene: object
    method: str
    n_particles: int
    n_impurities: int
    n_ensembles: int
    t: float
    q: float


@functools.lru_cache(maxsize=1024)
def _pt(scene_key, t, method, fraction, q, step=cf_ode.STEP):
    scene = scene_key[0](*scene_key[1])
    k, G, _ = species_cf(scene, t, method=method, fraction=fraction, step=step)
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


def pseudo_true_species(scene, t, *, method="exact", fraction=0.02, q=0.1,
                        refine=False) -> dict:
    """``{species: {n_velocities, n_beta, sigma_tail}}``: pseudo-true values at time ``t``.

    ``refine=True`` (exact scheme only; the batch map has no grid in time): the
    mean-field law is solved again on a grid of half the step
    (:data:`superstat.planning.cf_ode.STEP` / 2) and the values are taken from
    it, n from beta extrapolated to a zero step as ``2 v(h/2) - v(h)``. A
    species whose tail exponent ``s`` is small has a ``|kappa|^(s - 2)`` kink at
    0 in its excess over the Gaussian, so the solver's error is first order in
    its step, and n from beta, a function of ``log E[beta] - E[log beta]`` with
    ``dn/dD ~ -n^2``, magnifies it: for the light species of the Appendix B
    mixture (n about 13.5) the value at the planner's step is 0.068 low, the
    extrapolated one within 0.001 of the grid-converged value
    (benchmarks/species_finite_n_light.md, table "Pseudo-true values against
    the mean-field grid"). The other two quantities converge non-monotonically
    there, so they take the finer grid's value without extrapolation. The
    first-order error holds once the tail (and its kink) has formed: earlier,
    where the error falls faster with the step, the extrapolation can overshoot
    by up to ``|v(h/2) - v(h)|`` (the same scene at t = 2000: steps 2, 1, 1/2
    give 17.767, 17.756, 17.755, the extrapolation 17.744). The planner uses it
    at the chosen t and in the late-time state.

    Example::

        >>> from superstat.scenes import Impurity
        >>> v = pseudo_true_species(Impurity(0.5, 0.5, 1.0), 200.0)   # Q = P: a fluid particle
        >>> round(v["impurity"]["n_beta"], 2)
        3.0
    """
    names = list(scene_theory(scene))
    key = (_key(scene), float(t), method, float(fraction), float(q))
    vals = [dict(v) for v in _pt(*key)]
    if refine and not cf_ode.uses_discrete_map(method):
        fine = _pt(*key, cf_ode.STEP / 2.0)
        for v, f in zip(vals, fine, strict=True):
            v["n_beta"] = 2.0 * f["n_beta"] - v["n_beta"]
            v["n_velocities"], v["sigma_tail"] = f["n_velocities"], f["sigma_tail"]
    return dict(zip(names, vals, strict=True))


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


def finite_n_measured(scene, counts: dict, n_ensembles: int):
    """``(bias, sd)`` per species from :data:`FINITE_N_MEASURED` at ``counts[a]`` particles
    of species ``a`` per ensemble and ``n_ensembles`` ensembles, or ``None`` where the scene
    has not been measured. A quantity without a resolved shift has bias 0.0."""
    import dataclasses

    key = (type(scene).__name__,
           tuple(float(getattr(scene, f.name)) for f in dataclasses.fields(scene)))
    m = FINITE_N_MEASURED.get(key)
    if m is None:
        return None
    ref = float(m["reference_particles"])
    bias, sd = {}, {}
    for a, d in m["species"].items():
        x = ref / float(counts[a])
        g = x ** 0.5 / math.sqrt(float(n_ensembles))
        bias[a] = {k: float(d["bias"][k]) * x ** float(d["exponent"][k]) for k in KEYS}
        sd[a] = {k: float(d["sd_one_ensemble"][k]) * g for k in KEYS}
    return bias, sd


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
    at the species' points; Eq. (2)'s, a lower bound), ``n_points``, and
    ``bias_finite_n`` and ``sd_measured`` (the measured finite-N shift and
    interval sd at the plan's sizes, :func:`finite_n_measured`; ``None`` where
    the scene has not been measured), and ``calibration`` (the shifts of
    :data:`~superstat.planning.species_calibration.REPLICA_CALIBRATION` measured over
    replicas of exactly these settings, ``{"shift_log": {key: (shift, se)}, "replicas",
    "source"}``, which the species analysis moves its intervals by; ``None`` elsewhere).
    ``finite_n_notes``: the quantities whose
    measured finite-N shift exceeds half the interval's sd, with what it
    would take to bring it below.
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
    finite_n_notes: tuple = ()


def _counts(scene, N, n_imp):
    """Particles per species (:meth:`superstat.scenes.SceneModel.sizes`); every species that
    acts back on its partners needs at least 2. A scene's own ``check_sizes(N, n_imp)``
    refuses first, naming its parameter (the Mixture's ``p``)."""
    check = getattr(scene, "check_sizes", None)
    if check is not None:
        check(N, n_imp)
    counts = scene.sizes(N, n_imp)
    short = [a for a, pas in zip(counts, scene.is_passive(), strict=True)
             if not pas and counts[a] < 2]
    if short:
        raise ValueError(
            f"n_particles = {N} leaves species {', '.join(short)} fewer than 2 particles "
            f"({counts}): give more particles")
    return counts


def _check_scene(scene, n_impurities):
    """Refuse, before any work, scenes without a Beck test to plan, from the scene protocol.

    ``n_impurities`` needs a passive species; the scene's own ``check_mean_field()``
    refuses its parameters without a scaling state (the impurity's ``|Q| >= Q_c``,
    an elastic mixture or fluid) naming them; then every species must cool (the
    cooling rate of its theory, from the channels where the scene gives none,
    ``> 0``): without cooling the Gaussian start stays the law.
    """
    if n_impurities is not None and not any(scene.is_passive()):
        raise ValueError(
            f"n_impurities is an Impurity-scene setting (a passive species); got "
            f"n_impurities={n_impurities!r} for a {type(scene).__name__} (leave it None)")
    check = getattr(scene, "check_mean_field", None)
    if check is not None:
        check()
    lam = min(float(d.extra.get("cooling_rate", 1.0)) for d in scene_theory(scene).values())
    if not lam > 0:
        raise ValueError(
            f"the scene's cooling rate must be > 0 for a Beck test (got {lam:g}): without "
            "cooling the Gaussian start stays the law, n and sigma are infinite")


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
    from superstat.collisions.rules import follows_protocol

    if not follows_protocol(scene) or len(scene.species) < 2:
        raise TypeError(
            "plan_species_run needs a scene of two or more species (a Mixture, an Impurity or "
            f"a scene of one's own, docs/scenes.md), got {type(scene).__name__}; superstat.plan "
            "plans one species as the pure gas of its gain (superstat.planning.beck_plan."
            "pure_gas_of)"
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
    if any(scene.is_passive()):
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
    # the chosen t and the late-time values on a refined solver grid (pseudo_true_species:
    # refine), the values the intervals are compared with
    expected = pseudo_true_species(scene, t, refine=True, **kw)
    truth = pseudo_true_species(scene, t_stat, refine=True, **kw)
    bias_t = {a: {k: expected[a][k] - truth[a][k] for k in KEYS} for a in theory}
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
    fin = finite_n_measured(scene, counts, E)
    cal = calibration_for(_Settings(scene, method, N, n_imp, E, t, q))
    finite_n_notes = []
    for a in species:
        species[a]["bias_finite_n"] = None if fin is None else fin[0][a]
        species[a]["sd_measured"] = None if fin is None else fin[1][a]
        species[a]["calibration"] = None if cal is None else {
            "shift_log": dict(cal["species"][a]), "replicas": int(cal["replicas"]),
            "source": cal["source"]}
        if cal is not None:  # measured at these very settings: the shift in value units
            species[a]["bias_finite_n"] = {
                k: (truth[a][k] - OFFSET[k]) * math.expm1(cal["species"][a][k][0]) for k in KEYS}
        elif fin is not None:
            finite_n_notes += _finite_n_notes(scene, a, fin[0][a], fin[1][a], counts[a], E,
                                              seconds, N)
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
    if cal is not None:
        finite_n_notes.append(
            f"the intervals are moved by the finite-N shifts measured over {cal['replicas']} "
            f"replicas of these settings ({cal['source']}; bias_finite_n), the measurement's "
            "error added: they estimate the pseudo-true (N -> inf) values")
    elif fin is not None:
        finite_n_notes.append(
            "no finite-N calibration of the intervals at these settings (measured only at the "
            "planner's own, benchmarks/species_replicas.md): the intervals are the fit's own and "
            "are expected to sit by the shifts above from the pseudo-true values")
    not_predicted = [] if fin is not None else [
        "finite-N bias of a species (not predicted; measured for the pure gas in "
        "benchmarks/finite_n.md, for impurities and mixture species in "
        "benchmarks/finite_n_species.md, for the light species of the Appendix B mixture in "
        "benchmarks/species_finite_n_light.md)",
    ]
    not_predicted.append(
        "the between-ensemble scatter (the fits learn it from the ensembles; for a light "
        "species several times the i.i.d. value, docs/theory.md §10.3)")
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
        finite_n_notes=tuple(finite_n_notes),
    )


def _finite_n_notes(scene, a, bias, sd, n_a, E, seconds, N) -> list:
    """Statements for the quantities of species ``a`` whose measured finite-N shift exceeds
    half the interval's sd: how far the interval is expected to sit from the pseudo-true
    value and what more particles would do (the shift scales as ``N^-exponent``, the sd as
    ``N^-1/2``)."""
    import dataclasses

    key = (type(scene).__name__,
           tuple(float(getattr(scene, f.name)) for f in dataclasses.fields(scene)))
    m = FINITE_N_MEASURED[key]
    out = []
    for k in KEYS:
        if not abs(bias[k]) > 0.5 * sd[k]:
            continue
        gam = float(m["species"][a]["exponent"][k])
        ratio = abs(bias[k]) / sd[k]
        if gam > 0.5:
            grow = (2.0 * ratio) ** (1.0 / (gam - 0.5))  # N factor bringing the ratio to 1/2
            more = (f"it falls below half the sd at {grow:.3g} times the particles "
                    f"(n_particles = {N * grow:.3g}, about {seconds * grow:.3g} s at the same "
                    "ensembles)")
        elif gam > 0.0:
            more = ("it falls no faster than the sd with more particles, so no particle number "
                    "brings it below half the sd at these ensembles")
        else:
            more = ("it does not fall with more particles while the sd does, so no particle "
                    "number brings it below half the sd (more particles make it a larger part "
                    "of the interval)")
        out.append(
            f"species {a}, {k}: measured finite-N shift {bias[k]:+.3g} at {n_a} particles of "
            f"the species per ensemble is {ratio:.2f} of the interval's sd {sd[k]:.3g} "
            f"({E} ensembles; {m['source']}): the interval is expected to sit that far from "
            f"the pseudo-true value (the N -> inf answer); {more}")
    return out
