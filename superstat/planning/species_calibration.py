r"""Measured finite-N calibration of the species intervals, at the settings where it was measured.

A species analysis's interval (:func:`superstat.inference.species.species_beck`, the joint
fit with its jackknife error over ensembles) estimates what a gas of the run's size
gives, and the pseudo-true value it is compared with is the mean-field (N -> inf)
limit. Where the two differ by a part of the interval's width, as for the light species
of the seed's Appendix B mixture (docs/theory.md §10.3), the interval is moved by that
difference, measured over replicas of the very run the planner sets up
(benchmarks/species_replicas.md), and its standard error and the measurement's are
added in quadrature. Nothing is extrapolated: a calibration applies only to a plan
with the same scene, scheme, particles, impurities, ensembles, ``t`` and ``q``
(:func:`plan_key`); any other plan is analysed uncalibrated and says so.

On the log scale of the fit (``y = log n``, or ``log(sigma - 1/2)``), with the
fit's value ``y``, its standard error ``se`` (Student t of ``E - 1`` degrees of
freedom), the measured shift ``b`` and its standard error ``s_b``:

.. math::

    y \pm t_{E-1, 0.975}\, se \;\longrightarrow\;
    (y - b) \pm t_{E-1, 0.975} \sqrt{se^2 + s_b^2}.

Example::

    >>> lo, hi = calibrated_interval(0.0, 0.1, 7, shift=0.05, shift_se=0.0)
    >>> round(lo, 4), round(hi, 4)
    (-0.2865, 0.1865)
"""

from __future__ import annotations

import dataclasses
import math

__all__ = ["REPLICA_CALIBRATION", "plan_key", "calibration_key", "calibration_for",
           "calibrated_interval"]

REPLICA_CALIBRATION = {
    ("Mixture", (1.0, 1000.0, 0.5, 0.95, 0.95, 0.95), "exact", 10000, 0, 8, 17221.6, 0.1): {
        "species": {
            "1": {"n_velocities": (0.0770, 0.0124), "n_beta": (0.0031, 0.0028),
                  "sigma_tail": (0.1441, 0.0215)},
            "2": {"n_velocities": (-0.0003, 0.0013), "n_beta": (0.0003, 0.0004),
                  "sigma_tail": (0.0087, 0.0037)},
        },
        "replicas": 121,
        "source": "benchmarks/species_replicas.md",
    },
}
"""``{plan_key: {"species": {name: {key: (shift, shift_se)}}, "replicas", "source"}}``:
the mean of ``y - log(pseudo-true)`` over replicas of the plan (``y`` the joint fit's
log-scale value, the pseudo-true value the late-time one the analysis compares with) and
its standard error. Written from ``python benchmarks/species_replicas.py`` (its table
"Calibration")."""

OFFSET = {"n_velocities": 0.0, "n_beta": 0.0, "sigma_tail": 0.5}
"""The fits' log scales: ``log n``, ``log n`` and ``log(sigma - 1/2)``."""


def plan_key(plan) -> tuple:
    """The settings a calibration holds for: scene (type, field values), scheme, particles,
    impurities, ensembles, ``t`` (6 significant digits) and ``q`` of a
    :class:`~superstat.planning.species_plan.SpeciesPlan`."""
    scene = plan.scene
    fields = tuple(float(getattr(scene, f.name)) for f in dataclasses.fields(scene))
    return (type(scene).__name__, fields, str(plan.method), int(plan.n_particles),
            int(plan.n_impurities), int(plan.n_ensembles), float(f"{float(plan.t):.6g}"),
            float(plan.q))


def calibration_key(key) -> str:
    """A readable form of a :func:`plan_key`."""
    name, fields, method, n, n_imp, e, t, q = key
    return (f"{name}{tuple(fields)}, method={method}, n_particles={n}, n_impurities={n_imp}, "
            f"n_ensembles={e}, t={t:g}, q={q:g}")


def calibration_for(plan):
    """The entry of :data:`REPLICA_CALIBRATION` for ``plan``'s settings, or ``None``."""
    return REPLICA_CALIBRATION.get(plan_key(plan))


def calibrated_interval(y, se, dof, shift=0.0, shift_se=0.0, level=0.95) -> tuple:
    """``(lo, hi)`` on the fit's log scale: ``(y - shift) -+ t_dof sqrt(se^2 + shift_se^2)``
    (``t_dof`` the Student-t quantile of ``(1 + level)/2``; ``shift = shift_se = 0`` gives
    the uncalibrated interval)."""
    from scipy.special import stdtrit

    q = float(stdtrit(int(dof), 0.5 + 0.5 * float(level)))
    h = q * math.sqrt(float(se) ** 2 + float(shift_se) ** 2)
    c = float(y) - float(shift)
    return c - h, c + h
