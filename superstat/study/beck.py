r"""The Beck test of a scene from Python: :func:`beck_test`.

Does Beck's superstatistics (chi-square beta with n = 3 degrees of freedom,
Eq. (10)-(12)) explain the velocities of a simulated inelastic Maxwell gas?
:func:`beck_test` does the whole job of ``examples/beck_n3.py`` in one call:

1. plans the run from the theory (:func:`superstat.plan`; skipped when a
   :class:`~superstat.study.plan.Plan` is given);
2. simulates the plan's ``E`` independent gases (:func:`superstat.simulate`,
   one snapshot each at the planned ``t``, collisions per particle);
3. infers, with the ensembles as the independent units, n from the scaled
   velocities (Student-t marginal, Eq. (12)), the tail exponent sigma above
   the threshold leaving the fraction ``q`` of the speeds (truncated
   generalised Lorentzian, Eq. (14)) and n from beta = 1/S (chi-square,
   Eq. (10)), per species for a mixture or an impurity scene (a scene of
   one species, built in or of one's own, is analysed as the pure gas);
4. returns a :class:`~superstat.study.result.BeckResult` with the verdicts
   (n = 3 and Eq. (18), ``n = 2 sigma - 1``) against what the plan expects.

Example::

    >>> import superstat
    >>> res = superstat.beck_test(superstat.PureGas(r=0.5), seed=0)   # doctest: +SKIP
    >>> print(res.table())                                           # doctest: +SKIP
    >>> res.plot("beck_n3_output")                                   # doctest: +SKIP
"""

from __future__ import annotations

import functools
import time

import numpy as np

from superstat._validation import check_choice, check_int
from superstat.study.plan import Plan
from superstat.study.plan import plan as make_plan
from superstat.study.result import BeckResult, PureGasReport, RunInfo, SpeciesReport

__all__ = ["beck_test", "check_before_run", "INFERENCE"]

INFERENCE = ("auto", "nuts", "binned")
"""Inference routes of the three fits: ``"auto"`` (the binned likelihood from 2e4
points per ensemble on: the same posterior at O(bins) cost), ``"nuts"``, ``"binned"``."""


def beck_test(
    scene,
    *,
    seed: int = 0,
    plan: Plan | None = None,
    scheme=None,
    n_particles: int | None = None,
    n_ensembles: int | None = None,
    n_impurities: int | None = None,
    t: float | None = None,
    q: float | None = None,
    budget_s: float | None = None,
    backend: str | None = None,
    inference: str = "auto",
    prior: str = "gamma",
    num_samples: int = 1000,
    num_warmup: int = 400,
    num_chains: int = 2,
) -> BeckResult:
    """Plan (unless ``plan`` is given), simulate and analyse a Beck test of ``scene``.

    Args:
      scene: :class:`~superstat.PureGas`, :class:`~superstat.Mixture`,
        :class:`~superstat.Impurity` or a scene of one's own (docs/scenes.md):
        one species is planned as the pure gas of its gain and simulated as
        itself; two or more are analysed species by species.
      seed: the seed of the simulation (``jax.random.PRNGKey(seed)``) and of
        the posterior sampling; an int >= 0.
      plan: a plan from :func:`superstat.plan` for this scene; then
        ``scheme``, the sizes, ``t``, ``q``, ``budget_s`` and ``backend`` come
        from it and must not be given.
      scheme, n_particles, n_ensembles, n_impurities, t, q, budget_s, backend:
        passed to :func:`superstat.plan` (settings left out are planned; ``q``,
        ``budget_s`` and ``backend`` default to 0.1, 40 s and ``"auto"``).
      inference: ``"auto"``, ``"nuts"`` or ``"binned"`` (:data:`INFERENCE`).
      prior: the prior of n, ``"gamma"`` or ``"pc"`` (penalised complexity).
      num_samples, num_warmup, num_chains: the posterior sampler's settings
        (``num_chains >= 2`` for R-hat).

    Runs in float64 (calls :func:`superstat.enable_x64`). Returns a
    :class:`~superstat.study.result.BeckResult`. Every argument is checked
    before anything is planned, compiled or simulated, and a plan whose
    settings, chosen or given, cost more than its budget is refused before
    simulating (:func:`check_before_run`: the message gives the cost and the
    settings, and ``budget_s`` overrides it).
    """
    import jax

    from superstat._precision import enable_x64
    from superstat.collisions import simulate
    from superstat.inference.pure_gas import check_beck_options
    from superstat.study.plan import check_plannable

    check_plannable(scene)
    seed = check_int("seed", seed, 0, 2**32 - 1)
    check_choice("inference", inference, INFERENCE)
    given = {"scheme": scheme, "n_particles": n_particles, "n_ensembles": n_ensembles,
             "n_impurities": n_impurities, "t": t, "q": q, "budget_s": budget_s,
             "backend": backend}
    if plan is not None:
        _check_given_plan(plan, scene, given)
    q = 0.1 if q is None else q
    backend = "auto" if backend is None else backend
    check_choice("backend", backend, ("auto", "jax", "numba"))
    opts = {"method": inference, "prior": prior, "num_warmup": num_warmup,
            "num_samples": num_samples, "num_chains": num_chains, "seed": seed}
    if n_ensembles is not None:  # a plan's sizes are checked below, before simulating
        check_beck_options(n_ensembles, q=q, **opts)
    if plan is None:
        plan = make_plan(scene, scheme, n_particles=n_particles, n_ensembles=n_ensembles,
                         n_impurities=n_impurities, t=t, q=q,
                         budget_s=40.0 if budget_s is None else budget_s, backend=backend)
    check_before_run(plan, **opts)
    enable_x64()
    t0 = time.perf_counter()
    run = simulate(jax.random.PRNGKey(seed), scene, **plan.simulate_kwargs(),
                   observe=("velocities", "S"))
    t_sim = time.perf_counter() - t0
    report, n_vel = _analyse(scene, run, plan, opts)
    t_plan = plan.seconds
    runtime = t_plan + time.perf_counter() - t0
    info = RunInfo(backend=run.backend, n_velocities=n_vel,
                   num_samples=num_samples, num_warmup=num_warmup, num_chains=num_chains,
                   prior=prior, seed=seed, plan_s=t_plan, simulate_s=t_sim, runtime_s=runtime)
    return BeckResult(plan=plan, info=info, report=report)


def check_before_run(plan: Plan, **opts) -> None:
    """Refuse, before anything is simulated, a plan that cannot run as asked.

    * The settings, chosen by the planner or given, have a predicted
      simulation cost over the budget (``plan.within_budget`` False): the
      message names the given settings, the cost and the settings the bias
      rule needs; raise ``budget_s`` (``--budget``) to run them anyway.
    * The analysis cannot use the plan with ``opts`` (the options of
      :func:`superstat.inference.beck_analysis`): too few ensembles for the
      method, too few particles per ensemble for the per-ensemble fits, too
      few tail speeds for the fraction ``q`` in some species, a bad option.
    """
    from superstat.inference.pure_gas import MIN_PARTICLES, MIN_TAIL, check_beck_options

    if not plan.within_budget:
        over = [p for p in plan.problems if "budget_s" in p]
        given = [k for k in ("n_particles", "n_ensembles", "n_impurities", "t")
                 if k not in plan.chosen and (k != "n_impurities" or plan.n_impurities)]
        what = ""
        if given:
            what = (" the given settings " + ", ".join(
                f"{k} = {getattr(plan, k):g}" for k in given)
                + f" are predicted to cost {plan.predicted_seconds:.3g} s of simulation;")
        raise ValueError("the plan is over its budget, nothing was simulated:" + what + " "
                         + "; ".join(over or plan.problems))

    check_beck_options(plan.n_ensembles, q=plan.q, **opts)
    for a, n in plan.counts.items():
        if plan.q * n < MIN_TAIL:
            raise ValueError(
                f"q = {plan.q:g} leaves about {plan.q * n:.0f} speeds per ensemble of species {a} "
                f"({n} particles) in the tail fit, which needs at least {MIN_TAIL}: raise "
                f"n_particles or q (q >= {min(1.0, 1.5 * MIN_TAIL / n):.3g} at this size)")
    if plan.n_particles < MIN_PARTICLES:
        raise ValueError(f"n_particles must be >= {MIN_PARTICLES} for the per-ensemble fits, "
                         f"got {plan.n_particles}")


def _check_given_plan(plan, scene, given):
    if not isinstance(plan, Plan):
        raise TypeError(f"plan must be a superstat.study.Plan, got {type(plan).__name__}")
    if plan.scene != scene:
        raise ValueError(f"plan is for {plan.scene!r}, not for scene {scene!r}")
    extra = [k for k, v in given.items() if v is not None]
    if extra:
        raise ValueError(f"{', '.join(extra)} given with a plan: set them in superstat.plan(...)")


@functools.singledispatch
def _analyse(scene, run, plan, opts):
    """Every scene from its protocol: one species, the pure gas's analysis; more, the species
    analysis (its species labelled as in ``run.species``; a type may register its own)."""
    from superstat.collisions.rules.generic import follows_protocol

    if not follows_protocol(scene):
        raise TypeError(f"no Beck-test analysis for a {type(scene).__name__} scene")
    if len(scene.species) == 1:
        return _pure_report(run, plan, opts)
    return _species_report(run, plan, opts)


def _pure_report(run, plan, opts):
    """One species: its velocities and ``beta = 1/S`` at the last time, the pure gas's fits."""
    from superstat.inference.pure_gas import beck_analysis

    c = np.asarray(run.velocities)[:, -1, :]
    beta = 1.0 / np.asarray(run.S)[:, -1, :]
    res = beck_analysis(c, beta, q=plan.q, **opts)
    return PureGasReport(analysis=res, c=c, name=plan.species[0]), int(c.size)


def _species_report(run, plan, opts):
    from superstat.inference.species import species_arrays, species_beck

    res = species_beck(run, plan.detail, q=plan.q, **opts)
    arrays = species_arrays(run)
    return SpeciesReport(analysis=res, arrays=arrays), int(
        sum(c.size for c, _ in arrays.values()))
