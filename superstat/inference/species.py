r"""The Beck test species by species: a run of a scene of two or more species against theory.

:func:`species_arrays` splits a :class:`~superstat.collisions.GasRun` into
per-species ``(c, beta)`` arrays of shape ``(E, N_a)`` (one snapshot per
ensemble, the last time); :func:`species_beck` runs
:func:`superstat.inference.beck_analysis` on each and compares every interval
with the theory of :mod:`superstat.planning.species_plan`: the tail
exponent's ``n_theory`` and ``sigma_theory`` (``covers_theory``) and the
late-time pseudo-true values the fits converge to (``covers_pseudo_true``),
with the expected bias of each (docs/theory.md §10). The per-ensemble scale
of every fit is free, so species velocities need no rescaling by their own
temperature. Each quantity is fitted jointly over the ensembles (one shape for
the law pooled over them, :data:`JOINT`), the fit whose limit is the
pseudo-true value; the two-stage fit's random-effects mean of ``log n_e`` is not,
for a species whose ensembles differ more than their sampling error
(docs/theory.md §10.3).

Measured species quantities that the theory also predicts exactly are
reported beside, derived from the scene protocol (the species, their masses
and which are passive): the log temperature ratios of the colliding species
(the mixture's ``log(T1/T2)``, docs/theory.md §3.2), and for a passive species
(an impurity) ``theta = <w^2>/<v^2>`` (§4.4) and its ``c^-4`` tail amplitude
relative to the fluid's (§4.5, :func:`tail_amplitude_ratio`).
"""

from __future__ import annotations

import math

import numpy as np

from superstat._validation import check_range
from superstat.reporting import covers, entry

__all__ = [
    "JOINT",
    "species_arrays",
    "species_beck",
    "check_species_inputs",
    "tail_amplitude_ratio",
    "exceedance_ratio_theory",
    "temperature_ratio_theory",
    "KEYS",
    "X0",
]

KEYS = ("n_velocities", "sigma_tail", "n_beta")
JOINT = "joint"
"""The species analysis's fit (``method="auto"`` from ``MIN_ENSEMBLES`` ensembles on): one
shape for the law pooled over the ensembles, each ensemble's scale free, with its jackknife
uncertainty over ensembles (:func:`superstat.inference.ensemble_fit.joint_mle`), the fit whose
limit the pseudo-true values are (docs/theory.md §10.3)."""


def species_arrays(run) -> dict:
    """``{name: (c, beta)}`` at the last time, one entry per species of the scene, in its
    order (``"1", "2"`` for a Mixture, ``"fluid", "impurity"`` for an Impurity)."""
    if run.velocities is None or run.S is None:
        raise ValueError("the run must observe ('velocities', 'S')")
    c = np.asarray(run.velocities)[:, -1, :]
    b = 1.0 / np.asarray(run.S)[:, -1, :]
    if run.species is not None:  # labels 1, 2, ... in the order of the scene's species
        lab = np.asarray(run.species)
        return {name: (c[:, lab == i + 1], b[:, lab == i + 1])
                for i, name in enumerate(run.scene.species)}
    if run.impurity_velocities is None or run.impurity_S is None:
        raise ValueError("species_arrays needs a Mixture or an Impurity run")
    ci = np.asarray(run.impurity_velocities)[:, -1, :]
    bi = 1.0 / np.asarray(run.impurity_S)[:, -1, :]
    return {"fluid": (c, b), "impurity": (ci, bi)}


def tail_amplitude_ratio(c_imp, c_fluid, *, x0: float = 4.0):
    """Exceedance ratio ``P(|w| > x0)/P(|v| > x0)``, ``x0`` in fluid rms velocities.

    Both are in units of the fluid's rms velocity (``c_fluid`` of unit mean
    square per ensemble after scaling). A ``c^-4`` density ``A (2/pi) c^-4``
    has ``P(|c| > x) = A (4/(3 pi)) x^-3``, so the ratio of exceedance counts
    above a common ``x0`` tends to the amplitude ratio as ``x0 -> inf``; at
    ``x0 = 4`` the next terms of Eq. (3) still matter (mean-field ratio 0.375
    against the amplitude 0.273 at r = r0 = 0.5, M/m = 3), so compare with
    :func:`exceedance_ratio_theory`. Returns ``(ratio, se)`` with the Poisson
    standard error (which ignores correlations within a gas).
    """
    cf = np.asarray(c_fluid, float)
    ci = np.asarray(c_imp, float)
    scale = np.sqrt(np.mean(cf**2, axis=1, keepdims=True))
    kf = float(np.sum(np.abs(cf / scale) > x0))
    ki = float(np.sum(np.abs(ci / scale) > x0))
    if kf == 0 or ki == 0:
        return float("nan"), float("nan")
    ratio = (ki / ci.size) / (kf / cf.size)
    return ratio, ratio * float(np.sqrt(1.0 / ki + 1.0 / kf))


X0 = 4.0
"""Fluid rms velocities above which exceedances are counted for the tail amplitude."""


def exceedance_ratio_theory(scene, t, *, x0: float = X0, method="exact", fraction=0.02,
                            species=(0, 1)) -> float:
    """``P(|w| > x0)/P(|v| > x0)`` (fluid rms units) under the mean-field laws at time ``t``.

    ``species = (f, i)``: the rows of the fluid ``v`` and of the impurity ``w`` in the
    scene's species order (an :class:`~superstat.Impurity`: 0 and 1). From
    :func:`superstat.planning.species_cf` (any sign of ``Q``); as ``x0 -> inf`` it
    tends to :func:`superstat.theory.impurity_tail_amplitude`.
    """
    from superstat.planning import estimands as es
    from superstat.planning.species_cf import species_cf

    f, i = species
    k, G, var = species_cf(scene, t, method=method, fraction=fraction)
    rel = var[i] if f == 0 else var[i] / var[f]  # var: relative to the first species'
    pf = float(np.sum(es._tail_moments(k, G[f], x0)[1]))
    pi = float(np.sum(es._tail_moments(k, G[i], x0 / np.sqrt(rel))[1]))
    return pi / pf


def _same_scene(a, b) -> bool:
    """Whether two scenes are of one kind with equal parameters (element by element)."""
    import dataclasses

    if type(a) is not type(b):
        return False
    for f in dataclasses.fields(a):
        x = np.asarray(getattr(a, f.name), dtype=np.float64)
        y = np.asarray(getattr(b, f.name), dtype=np.float64)
        if x.shape != y.shape or not np.allclose(x, y, rtol=1e-12, atol=0.0):
            return False
    return True


def check_species_inputs(run, plan, *, q=None, method="auto", prior="gamma", num_warmup=400,
                         num_samples=1000, num_chains=2, seed=0) -> tuple[dict, dict]:
    """Check :func:`species_beck`'s arguments before any fit: ``(arrays, options)``.

    Refused with a ValueError naming the argument: what the scene's own
    ``check_mean_field()`` refuses (an impurity without a scaling state), a ``plan`` that is not a
    species plan, a plan for another scene than the run's (another kind, or
    other masses, fractions or restitutions), a plan without the run's
    species, ``q`` other than the plan's, every option
    :func:`superstat.inference.pure_gas.check_beck_options` refuses, and each
    species' data that :func:`superstat.inference.pure_gas.beck_analysis`
    refuses (too few particles, NaN, inf, ``beta <= 0``, too few tail points).
    """
    from superstat.inference.pure_gas import (
        _check_tail_counts,
        check_beck_options,
        check_ensemble_data,
        ensemble_tail,
    )

    if not all(hasattr(plan, k) for k in ("scene", "species", "q", "t")):
        raise ValueError(
            "plan must be a species plan (superstat.planning.plan_species_run for the run's "
            f"scene), got {type(plan).__name__}"
        )
    scene = getattr(run, "scene", None)
    check = getattr(scene, "check_mean_field", None)
    if check is not None:  # the scene's own refusals (an impurity without a scaling state)
        check()
    if not _same_scene(scene, plan.scene):
        raise ValueError(
            f"plan is for another scene ({plan.scene!r}) than the run ({scene!r}): its theory "
            "does not apply; plan the run's own scene"
        )
    if q is None:
        q = plan.q
    q = check_range("q", q, 0.0, 1.0, lo_open=True, hi_open=True)
    if not math.isclose(q, float(plan.q), rel_tol=1e-12):
        raise ValueError(
            f"q must be the plan's tail fraction {plan.q!r} (its pseudo-true sigma is for it), "
            f"got {q!r}"
        )
    arrays = species_arrays(run)
    missing = [k for k in arrays if k not in plan.species]
    if missing:
        raise ValueError(
            f"plan has no theory for species {missing} of the run (it has "
            f"{sorted(plan.species)}): plan the run's own scene"
        )
    opts = None
    for name, (c, beta) in arrays.items():
        c = check_ensemble_data(f"c of species {name}", c)
        check_ensemble_data(f"beta of species {name}", beta, positive=True)
        # "joint" needs what the two-stage fit needs (MIN_ENSEMBLES ensembles)
        opts = check_beck_options(c.shape[0], q=q,
                                  method="two-stage" if method == JOINT else method,
                                  prior=prior, num_warmup=num_warmup, num_samples=num_samples,
                                  num_chains=num_chains, seed=seed)
        opts["method"] = method
        x, _ = ensemble_tail(c, q)
        _check_tail_counts(x, q, c.shape[1])
    return arrays, opts


def species_beck(
    run,
    plan,
    *,
    q=None,
    method="auto",
    prior="gamma",
    num_warmup=400,
    num_samples=1000,
    num_chains=2,
    seed=0,
) -> dict:
    """Per-species Beck test with the theory's values and whether each interval covers them.

    ``plan``: the :class:`superstat.planning.species_plan.SpeciesPlan` of the
    run's own scene; ``q``: the tail fraction, the plan's (``None``: taken from
    it). ``method``: ``"auto"`` (the joint fit, :data:`JOINT`, from
    ``MIN_ENSEMBLES`` ensembles on; below, the pooled fits of
    :func:`superstat.inference.pure_gas.beck_analysis`), ``"joint"``,
    ``"two-stage"`` (the random-effects fit over per-ensemble estimates, whose
    population value is ``exp(mean log n_e)``: for a species whose ensembles
    differ more than their sampling error, as the light species of a mixture at a
    large mass ratio, it is not the pseudo-true value, docs/theory.md §10.3) or any
    method :func:`superstat.inference.pure_gas.beck_analysis` takes. Every
    argument and every species' data is checked before the first
    fit (:func:`check_species_inputs`). Returns ``{"species": {name: {...}},
    "measured": {...}, "diagnostics_ok": bool, "notes": [...]}`` with, per
    species, the keys of the pure-gas JSON
    (``n_velocities``, ``sigma_tail``, ``n_beta``: mean, hdi95, r_hat, ess),
    ``n_theory``, ``sigma_theory``, ``covers_theory``, ``pseudo_true``,
    ``covers_pseudo_true``, ``calibrated`` (where the plan carries a measured finite-N
    calibration of its very settings, :mod:`superstat.planning.species_calibration`: per
    quantity the moved estimate and interval, which ``covers_theory`` and
    ``covers_pseudo_true`` then use; ``None`` elsewhere), ``covers_pseudo_true_uncalibrated``
    (the fit's own intervals), ``expected_bias`` (against the theory),
    ``expected_bias_time``, ``student_t_law`` and ``note``.
    """
    arrays, opts = check_species_inputs(run, plan, q=q, method=method, prior=prior,
                                        num_warmup=num_warmup, num_samples=num_samples,
                                        num_chains=num_chains, seed=seed)
    q = opts["q"]
    out, notes, ok_all = {}, [], True
    for name, (c, beta) in arrays.items():
        th = plan.species[name]
        res = _analysis(
            c,
            beta,
            q=q,
            method=method,
            prior=prior,
            num_warmup=num_warmup,
            num_samples=num_samples,
            num_chains=num_chains,
            seed=seed,
        )
        summ = {k: res.summary(k) for k in KEYS}
        ref = {
            "n_velocities": th["n_theory"],
            "n_beta": th["n_theory"],
            "sigma_tail": th["sigma_theory"],
        }
        ok = all(res.fits[k].ok for k in KEYS)
        ok_all &= ok
        d = {k: entry(summ[k]) for k in KEYS}
        m = res.beck_velocities.two_sigma_minus_1
        cal = _calibrated(res, th.get("calibration"), c.shape[0])
        iv = {k: (cal[k]["hdi95"] if cal else summ[k].hdi95) for k in KEYS}
        d.update(
            n_theory=th["n_theory"],
            sigma_theory=th["sigma_theory"],
            tail_exponent_theory=th["tail_exponent"],
            covers_theory={k: covers(iv[k], ref[k]) for k in KEYS},
            pseudo_true=th["truth"],
            covers_pseudo_true={k: covers(iv[k], th["truth"][k]) for k in KEYS},
            calibrated=cal,
            covers_pseudo_true_uncalibrated={k: covers(summ[k].hdi95, th["truth"][k])
                                             for k in KEYS},
            expected_bias=th["expected_bias"],
            expected_bias_time=th["bias_time"],
            model_bias=th["bias_model"],
            expected_sd_iid=th["sd"],
            two_sigma_minus_1=m,
            n_particles=int(c.shape[1]),
            n_velocities_total=int(c.size),
            student_t_law=bool(th["student_t_law"]),
            note=th["note"],
            diagnostics_ok=bool(ok),
            xmin=res.xmin,
            inference=res.fits["n_velocities"].info.get("method"),
        )
        for k in KEYS:
            if not res.fits[k].ok:
                notes.append(
                    f"species {name}, {k}: diagnostics failed: " + "; ".join(res.fits[k].problems)
                )
        notes.extend(f"species {name}: {n}" for n in res.notes)
        out[name] = d
    return {
        "species": out,
        "measured": _measured(run, arrays, plan),
        "diagnostics_ok": ok_all,
        "notes": notes,
    }


def _calibrated(res, calibration, n_ensembles):
    """The intervals moved by the plan's measured finite-N shifts
    (:mod:`superstat.planning.species_calibration`), or ``None`` where the plan has none or
    the fits are not the joint fits it was measured for: ``{key: {"estimate", "hdi95",
    "shift_log", "shift_log_se", "replicas", "source"}}``."""
    from superstat.planning.species_calibration import OFFSET, calibrated_interval

    if not calibration:
        return None
    out = {}
    for k in KEYS:
        joint = res.fits[k].info.get("joint")
        if joint is None:  # another method than the joint fit: not what was measured
            return None
        off = OFFSET[k]
        y = math.log(float(joint["estimate"]) - off)
        b, b_se = calibration["shift_log"][k]
        lo, hi = calibrated_interval(y, float(joint["se_log"]), n_ensembles - 1, b, b_se)
        out[k] = {"estimate": math.exp(y - b) + off,
                  "hdi95": [math.exp(lo) + off, math.exp(hi) + off],
                  "shift_log": float(b), "shift_log_se": float(b_se),
                  "replicas": calibration["replicas"], "source": calibration["source"]}
    return out


def _analysis(c, beta, *, q, method, prior, num_warmup, num_samples, num_chains, seed):
    """One species' three fits and verdicts: the joint fit (``method`` ``"auto"`` from
    ``MIN_ENSEMBLES`` ensembles on, or ``"joint"``), else
    :func:`superstat.inference.pure_gas.beck_analysis` with ``method``."""
    from superstat.inference.ensemble_fit import fit_ensembles
    from superstat.inference.pure_gas import (
        MIN_ENSEMBLES,
        BeckAnalysis,
        beck_analysis,
        ensemble_tail,
    )
    from superstat.inference.verdict import beck_verdict
    from superstat.models.priors import n_prior

    E = c.shape[0]
    if not (method == JOINT or (method == "auto" and E >= MIN_ENSEMBLES)):
        return beck_analysis(c, beta, q=q, method=method, prior=prior, num_warmup=num_warmup,
                             num_samples=num_samples, num_chains=num_chains, seed=seed)
    kw = dict(method=JOINT, num_samples=num_samples, num_chains=num_chains, seed=seed)
    x, xmin = ensemble_tail(c, q)
    fits = {"n_velocities": fit_ensembles("student_t", c, **kw),
            "sigma_tail": fit_ensembles("tail", x, xmin=xmin, **kw),
            "n_beta": fit_ensembles("chi2", beta, **kw)}
    pr = n_prior(prior)
    bt_v = beck_verdict(fits["n_velocities"].draws("n"), fits["sigma_tail"].draws("sigma"),
                        prior=pr)
    bt_b = beck_verdict(fits["n_beta"].draws("n"), prior=pr)
    return BeckAnalysis(fits, bt_v, bt_b, xmin, q, True, [])


def _measured(run, arrays, plan) -> dict:
    """Measured species quantities with the theory's value beside, from the scene protocol.

    Between the species that collide with one another (not passive), ``T_a/T_b`` of the
    first against each other, ``T = m <c^2>`` per ensemble (the masses of the scene), as
    ``log_T{a}_over_T{b}`` with its standard error over the ensembles and the theory's late
    ratio (:func:`temperature_ratio_theory`; docs/theory.md §3.2). For a passive species
    (an impurity) against the first colliding one (the fluid): ``theta = <w^2>/<v^2>``
    (§4.4) and the exceedance ratio above ``X0`` fluid rms velocities
    (:func:`tail_amplitude_ratio`, its mean-field value :func:`exceedance_ratio_theory`
    beside, and the ``c^-4`` amplitude where the theory gives one, §4.5). The keys of a
    passive species carry ``_{name}`` when the scene has more than one.
    """
    scene = run.scene
    names = list(arrays)
    passive = scene.is_passive() if hasattr(scene, "is_passive") else (False,) * len(names)
    masses = [float(m) for m in scene.masses]
    active = [i for i, pas in enumerate(passive) if not pas]
    out = {}
    if not active:
        return out
    a = active[0]
    ca = arrays[names[a]][0]
    for b in active[1:]:
        cb = arrays[names[b]][0]
        per = np.log(masses[a] * np.mean(ca**2, axis=1)) - np.log(masses[b] * np.mean(cb**2,
                                                                                    axis=1))
        key = f"log_T{names[a]}_over_T{names[b]}"
        out[key] = float(np.mean(per))
        out[key + "_se"] = float(np.std(per, ddof=1) / np.sqrt(per.size)) if per.size > 1 \
            else None
        out[key + "_theory"] = float(np.log(temperature_ratio_theory(plan, names[a], names[b])))
    several = sum(passive) > 1
    for i in (j for j, pas in enumerate(passive) if pas):
        name = names[i]
        suffix = f"_{name}" if several else ""
        ci = arrays[name][0]
        per = np.mean(ci**2, axis=1) / np.mean(ca**2, axis=1)
        ex = plan.species[name]["extra"]
        amp, se = tail_amplitude_ratio(ci, ca, x0=X0)
        theta = ex.get("theta")
        if theta is None:  # T_i/T_a of the channels' late state, over the masses
            theta = temperature_ratio_theory(plan, name, names[a]) * masses[a] / masses[i]
        vals = {
            "theta": float(np.mean(per)),
            "theta_se": float(np.std(per, ddof=1) / np.sqrt(per.size)) if per.size > 1 else None,
            "theta_theory": theta,
            "exceedance_ratio_x0": X0,
            "exceedance_ratio": amp,
            "exceedance_ratio_se": se,
            "exceedance_ratio_theory": exceedance_ratio_theory(
                scene, plan.t, x0=X0, method=plan.method, fraction=plan.fraction or 0.02,
                species=(a, i)),
        }
        if "tail_amplitude" in ex:
            vals["tail_amplitude_theory"] = ex["tail_amplitude"]
        out.update({k + suffix: v for k, v in vals.items()})
    return out


def temperature_ratio_theory(plan, a, b) -> float:
    """The late-time ``T_a/T_b`` of the plan's scene, from its theory.

    The scene's own theory where it gives the ratio (``extra`` of species ``a``:
    ``temperature_ratios`` ``{name: T_name/T_ref}`` as
    :func:`superstat.theory.mixture.channel_theory` writes it, or
    ``temperature_ratio_T{a}_over_T{b}`` as the Mixture's closed form, docs/theory.md
    §3.2); else the channels' (:func:`~superstat.theory.mixture.channel_theory`).
    """
    for extra in (plan.species[a]["extra"], plan.species[b]["extra"]):
        ratios = extra.get("temperature_ratios", {})
        if a in ratios and b in ratios:
            return float(ratios[a]) / float(ratios[b])
    key = f"temperature_ratio_T{a}_over_T{b}"
    if key in plan.species[a]["extra"]:
        return float(plan.species[a]["extra"][key])
    from superstat.theory.mixture import channel_theory

    th = channel_theory(plan.scene)
    for d in (th[a], th[b]):
        ratios = d.extra["temperature_ratios"]
        if a in ratios and b in ratios:
            return float(ratios[a]) / float(ratios[b])
    raise ValueError(f"no theory of T_{a}/T_{b}: species {a} and {b} do not meet")
