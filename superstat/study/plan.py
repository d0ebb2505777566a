r"""One plan for every scene: :func:`plan` and :class:`Plan`.

A Beck-test run needs a time ``t`` (collisions per particle), a number of
particles ``N`` per ensemble and a number ``E`` of independent ensembles.
:func:`plan` chooses the ones the user does not give from the exact
mean-field theory of the scene under its scheme, so that the expected
finite-time bias of each inferred quantity is at most ``rho`` times its
expected posterior sd (docs/theory.md §8.2 for the pure gas, §10.3 for
mixtures and impurities), and states what the settings are expected to
give: the values the intervals should cover, the expected bias by cause
(finite time, finite N) and the cost.

The pure gas has its own planner (:func:`superstat.planning.plan_beck_run`),
which also plans a one-species scene of one's own (the scene protocol,
docs/scenes.md): one species collides with one gain ``g = g_11`` whatever
its mass, so its mean-field law is the pure gas's of restitution
``r = 2 g - 1`` (:func:`superstat.planning.beck_plan.pure_gas_of`); the plan
is that pure gas's, for the scene itself, and says so (``planned_as``).
Every scene of two or more species, built in or of one's own, is planned
from its channels by :func:`superstat.planning.species_plan.plan_species_run`.

Example::

    >>> import superstat
    >>> p = superstat.plan(superstat.PureGas(r=0.5))            # doctest: +SKIP
    >>> p.n_ensembles, p.n_particles                            # doctest: +SKIP
    (8, 10000)
"""

from __future__ import annotations

import dataclasses
import functools
import time

from superstat._validation import check_choice, check_positive, check_range
from superstat.collisions.schemes import Scheme, as_scheme

__all__ = ["Plan", "plan", "QUANTITIES"]

QUANTITIES = ("n_velocities", "sigma_tail", "n_beta")
"""The three inferred quantities of the Beck test, in the order they are reported."""


@dataclasses.dataclass(frozen=True)
class Plan:
    """Settings of a Beck-test run and what they are expected to give.

    Attributes:
      scene, scheme: what is simulated, and how (:class:`~superstat.Exact`,
        :class:`~superstat.Batch`).
      n_particles, n_ensembles, n_impurities, t: the settings (``t`` in
        collisions per particle; ``n_impurities`` 0 except for an impurity).
      q: the tail fraction of the speeds for sigma.
      backend: the collision backend the run will use.
      chosen: the settings the planner chose (the others were given).
      truth: ``{species: {quantity: value}}``, what the intervals should cover
        (pure gas: one species, ``"gas"``; the scaling state, or the batch
        scheme's own stationary law).
      expected: the same at the planned ``t`` (the mean-field pseudo-true values).
      bias: ``{species: {quantity: expected - truth}}`` in total; ``bias_time``
        and ``bias_finite_n`` by cause (finite-N is measured for the pure gas
        only: zero elsewhere).
      sd: ``{species: {quantity: expected posterior sd}}`` for independent points.
      ok: False when some expected bias is not small against the interval;
        ``problems`` says which.
      notes: what else the user should know (finite-N, not predicted).
      predicted_seconds: the simulation's expected cost at the nominal rate;
        ``within_budget`` False when it exceeds the budget (``problems`` then
        gives the cost and the settings the bias rule needs).
      counts: ``{species: particles per ensemble}``.
      detail: the planner's full record (:class:`~superstat.planning.BeckPlan`
        or :class:`~superstat.planning.species_plan.SpeciesPlan`).
      seconds: how long the planning took.
      planned_as: for a one-species scene of one's own, the
        :class:`~superstat.PureGas` of the same gain whose theory the plan
        uses (``PureGas(r = 2 g - 1)``); ``None`` otherwise.
    """

    scene: object
    scheme: Scheme
    n_particles: int
    n_ensembles: int
    n_impurities: int
    t: float
    q: float
    backend: str
    chosen: tuple
    truth: dict
    expected: dict
    bias: dict
    bias_time: dict
    bias_finite_n: dict
    sd: dict
    ok: bool
    problems: tuple
    notes: tuple
    predicted_seconds: float
    within_budget: bool
    counts: dict
    detail: object = dataclasses.field(repr=False, compare=False)
    seconds: float = dataclasses.field(default=0.0, repr=False, compare=False)
    planned_as: object = None

    @property
    def species(self) -> tuple:
        """Names of the species the plan covers (``("gas",)`` for a pure gas)."""
        return tuple(self.truth)

    def simulate_kwargs(self) -> dict:
        """Keyword arguments of :func:`superstat.simulate` for this plan."""
        kw = {
            "n_particles": self.n_particles,
            "n_ensembles": self.n_ensembles,
            "times": [self.t],
            "scheme": self.scheme,
            "backend": self.backend,
        }
        if self.n_impurities:
            kw["n_impurities"] = self.n_impurities
        return kw

    def to_dict(self) -> dict:
        """The plan as JSON-ready data (``planned_as`` only where the plan has one)."""
        out = {
            "scene": _scene_dict(self.scene),
            "scheme": {"name": self.scheme.name, "fraction": self.scheme.fraction},
            "n_particles": self.n_particles,
            "n_ensembles": self.n_ensembles,
            "n_impurities": self.n_impurities,
            "t": self.t,
            "q": self.q,
            "backend": self.backend,
            "chosen": list(self.chosen),
            "truth": self.truth,
            "expected": self.expected,
            "bias": self.bias,
            "bias_time": self.bias_time,
            "bias_finite_n": self.bias_finite_n,
            "sd": self.sd,
            "ok": self.ok,
            "problems": list(self.problems),
            "notes": list(self.notes),
            "predicted_seconds": self.predicted_seconds,
            "within_budget": self.within_budget,
            "counts": self.counts,
        }
        if self.planned_as is not None:
            out["planned_as"] = _scene_dict(self.planned_as)
        return out

    def table(self) -> str:
        """The plan as text: settings, then one row per species and quantity."""
        lines = [
            f"{_scene_label(self.scene)}, {self.scheme.label()} scheme: {self.n_ensembles} "
            f"ensembles x {self.n_particles} particles"
            + (f" + {self.n_impurities} impurities" if self.n_impurities else "")
            + f", t = {self.t:.4g} (planned: {', '.join(self.chosen) or 'none'}); "
            f"predicted simulation {self.predicted_seconds:.3g} s",
            f"{'species':<10}{'quantity':<14}{'truth':>9}{'at t':>9}{'bias':>10}"
            f"{'(time)':>10}{'(N)':>10}{'sd':>9}",
        ]
        if self.planned_as is not None:
            lines.insert(1, planned_as_line(self))
        for a in self.species:
            for k in QUANTITIES:
                lines.append(
                    f"{a:<10}{k:<14}{self.truth[a][k]:9.4f}{self.expected[a][k]:9.4f}"
                    f"{self.bias[a][k]:+10.4f}{self.bias_time[a][k]:+10.4f}"
                    f"{self.bias_finite_n[a][k]:+10.4f}{self.sd[a][k]:9.4f}"
                )
        if not self.ok:
            lines += ["!! " + p for p in self.problems]
        lines += ["note: " + n for n in self.notes]
        return "\n".join(lines)


def _scene_dict(scene) -> dict:
    fields = {f.name: float(getattr(scene, f.name)) for f in dataclasses.fields(scene)}
    return {"kind": type(scene).__name__, **fields}


def _scene_label(scene) -> str:
    d = _scene_dict(scene)
    kind = d.pop("kind")
    return f"{kind}({', '.join(f'{k}={v:g}' for k, v in d.items())})"


def planned_as_line(p: Plan) -> str:
    """The line saying which pure gas a one-species scene was planned as."""
    g = (1.0 + float(p.planned_as.r)) / 2.0
    return (f"planned as {_scene_label(p.planned_as)}: one species of gain g = {g:.6g} "
            "(the mass cancels), whose mean-field law is the pure gas's of r = 2 g - 1")


def plan(
    scene,
    scheme=None,
    *,
    n_particles: int | None = None,
    n_ensembles: int | None = None,
    n_impurities: int | None = None,
    t: float | None = None,
    q: float = 0.1,
    rho: float = 0.2,
    budget_s: float = 40.0,
    target_points: int = 80_000,
    backend: str = "auto",
) -> Plan:
    """Plan a Beck-test run of ``scene``: the settings not given, and what they give.

    Args:
      scene: :class:`~superstat.PureGas`, :class:`~superstat.Mixture`,
        :class:`~superstat.Impurity`, or a scene of one's own (a
        :class:`~superstat.scenes.SceneModel`, docs/scenes.md). One species:
        planned as the pure gas of its gain ``g`` (``r = 2 g - 1``, ``g`` in
        ``[1/2, 1)``; :func:`superstat.planning.beck_plan.pure_gas_of`).
      scheme: :class:`~superstat.Exact` (default) or :class:`~superstat.Batch`;
        a short name ``"exact"`` / ``"batch"`` is accepted.
      n_particles, n_ensembles, t: fixed if given, chosen otherwise (``E = 8``;
        ``N`` from ``target_points / E`` and the budget; ``t`` the shortest
        time meeting the bias rule). ``n_impurities``: impurity scenes only
        (default: as many as ``n_particles``).
      q: the fraction of the speeds in the tail fit, in (0, 1).
      rho: the bias rule, ``|expected bias| <= rho * sd``.
      budget_s: seconds of simulation the planner may spend (pure gas; at
        the nominal rate of the backend); a plan over it, its settings chosen
        or given, has ``within_budget`` False and :func:`superstat.beck_test`
        refuses to run it.
      target_points: the number of velocities aimed at, ``E * N``.
      backend: ``"auto"``, ``"jax"`` or ``"numba"``, as in
        :func:`superstat.simulate`.

    Raises ``ValueError`` naming the parameter for a setting out of range,
    and ``TypeError`` for a scene type with no planner. Turns on JAX's 64-bit
    mode (:func:`superstat.enable_x64`): the theory is computed in float64.
    """
    from superstat._precision import enable_x64

    t0 = time.perf_counter()
    check_plannable(scene)
    scheme = as_scheme(scheme)
    q = check_range("q", q, 0.0, 1.0, lo_open=True, hi_open=True)
    rho = check_positive("rho", rho)
    check_choice("backend", backend, ("auto", "jax", "numba"))
    enable_x64()  # the theory's values in float64, whatever ran before
    out = _planner(scene, scheme, n_particles=n_particles, n_ensembles=n_ensembles,
                   n_impurities=n_impurities, t=t, q=q, rho=rho, budget_s=budget_s,
                   target_points=target_points, backend=backend)
    return dataclasses.replace(out, seconds=time.perf_counter() - t0)


def check_plannable(scene) -> None:
    """:func:`superstat.scenes.check_scene`, before any work; a one-species scene that it
    refuses gets the planner's own, narrower message where that refuses it too (its
    gain must be in ``[1/2, 1)``, its fractions ``(1,)``:
    :func:`superstat.planning.beck_plan.pure_gas_of`)."""
    from superstat.scenes import check_scene

    try:
        check_scene(scene)
    except ValueError as exc:
        narrower = None
        if len(getattr(scene, "species", ())) == 1:
            from superstat.planning.beck_plan import pure_gas_of

            try:
                pure_gas_of(scene)
            except ValueError as mine:
                narrower = mine
            except Exception:  # a broken protocol: the generic message says what
                pass
        if narrower is not None:
            raise narrower from None
        raise exc from None


def _species(scene, scheme, *, n_impurities, budget_s, backend, **kw) -> Plan:
    from superstat.planning.species_plan import plan_species_run

    # the scene's own check_mean_field() (an impurity's |Q| < Q_c) refuses there, before work
    d = plan_species_run(scene, **scheme.kwargs(), n_particles=kw["n_particles"],
                         n_impurities=n_impurities, n_ensembles=kw["n_ensembles"],
                         t=kw["t"], q=kw["q"], rho=kw["rho"],
                         target_points=kw["target_points"], budget_s=budget_s,
                         backend=backend)
    return _from_species_plan(scene, scheme, d, backend)


@functools.singledispatch
def _planner(scene, scheme, **kw) -> Plan:
    """Every scene, built in or of one's own, planned from its protocol: one species as the
    pure gas of its gain, more by the species planner (a type may register its own)."""
    from superstat.collisions.rules.generic import follows_protocol

    if not follows_protocol(scene):
        raise TypeError(
            f"no Beck-test planner for a {type(scene).__name__} scene: a scene provides the "
            "scene protocol (superstat.scenes.SceneModel, docs/scenes.md)"
        )
    if len(scene.species) == 1:
        return _pure(scene, scheme, **kw)
    return _species(scene, scheme, **kw)


def _pure(scene, scheme, *, n_impurities, **kw) -> Plan:
    """The plan of a one-species scene: the pure gas's (:func:`plan_beck_run` at its ``r``),
    for ``scene`` itself, with its species' name (``"gas"`` for a
    :class:`~superstat.PureGas`)."""
    from superstat.planning.beck_plan import plan_beck_run, pure_gas_of

    if n_impurities is not None:
        raise ValueError(f"n_impurities applies only to an Impurity scene, not a "
                         f"{type(scene).__name__}")
    gas = pure_gas_of(scene)  # refuses a gain outside [1/2, 1) before any work
    d = plan_beck_run(gas.r, **scheme.kwargs(), n_particles=kw["n_particles"],
                      n_ensembles=kw["n_ensembles"], t=kw["t"], q=kw["q"],
                      rho=kw["rho"], budget_s=kw["budget_s"],
                      target_points=kw["target_points"], backend=kw["backend"])
    name = scene.species[0]

    def one(v):
        return {name: {k: v[k] for k in QUANTITIES}}

    return Plan(
        scene=scene, scheme=scheme, n_particles=d.n_particles, n_ensembles=d.n_ensembles,
        n_impurities=0, t=d.t, q=d.q, backend=kw["backend"], chosen=tuple(d.chosen),
        truth=one(d.truth), expected=one(d.expected), bias=one(d.bias),
        bias_time=one(d.bias_time), bias_finite_n=one(d.bias_finite_n), sd=one(d.sd),
        ok=bool(d.ok), problems=tuple(d.problems), notes=tuple(d.finite_n_notes),
        predicted_seconds=float(d.predicted_seconds),
        within_budget=bool(d.within_budget), counts={name: int(d.n_particles)}, detail=d,
        planned_as=None if gas is scene else gas,
    )


def _from_species_plan(scene, scheme, d, backend) -> Plan:
    """The :class:`Plan` of a :class:`~superstat.planning.species_plan.SpeciesPlan`."""
    sp = d.species

    def per(key):
        return {a: {k: float(sp[a][key][k]) for k in QUANTITIES} for a in sp}

    def finite_n(a):
        b = sp[a].get("bias_finite_n")
        return {k: float(b[k]) if b is not None else 0.0 for k in QUANTITIES}

    fin = {a: finite_n(a) for a in sp}
    bias_t = per("bias_time")
    return Plan(
        scene=scene, scheme=scheme, n_particles=d.n_particles, n_ensembles=d.n_ensembles,
        n_impurities=int(d.n_impurities), t=d.t, q=d.q, backend=backend,
        chosen=tuple(d.chosen), truth=per("truth"), expected=per("expected"),
        bias={a: {k: bias_t[a][k] + fin[a][k] for k in QUANTITIES} for a in sp},
        bias_time=bias_t, bias_finite_n=fin,
        sd=per("sd"), ok=bool(d.ok), problems=tuple(d.problems),
        notes=tuple(d.finite_n_notes) + tuple("not predicted: " + n for n in d.not_predicted),
        predicted_seconds=float(d.predicted_seconds),
        within_budget=bool(d.within_budget),
        counts={a: int(n) for a, n in scene.sizes(d.n_particles, d.n_impurities).items()},
        detail=d,
    )
