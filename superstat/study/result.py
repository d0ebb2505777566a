r"""The result of a Beck test, for every scene: :class:`BeckResult`.

A :class:`BeckResult` holds the plan, the posteriors of the three inferred
quantities (Beck's n from the velocities, Eq. (12); the tail exponent sigma
of Eq. (14), (18); n from beta = 1/S, Eq. (10)) per species, and what was
run. It prints (:meth:`BeckResult.table`), serialises
(:meth:`BeckResult.to_dict`, the JSON of ``examples/beck_n3.py``) and draws
(:meth:`BeckResult.plot`).

The scene-dependent part lives in a *report* object (one class per kind of
analysis: one species with a Student-t law, several species against their
theory), built by :func:`superstat.study.beck.beck_test`.
"""

from __future__ import annotations

import dataclasses
import json
import os

import numpy as np

from superstat.reporting import covers, entry, species_report_lines
from superstat.study.plan import QUANTITIES, Plan, _scene_dict, _scene_label, planned_as_line

__all__ = ["BeckResult"]


@dataclasses.dataclass(frozen=True)
class RunInfo:
    """What was run: the backend, the sizes, the inference options and the timings (s)."""

    backend: str
    n_velocities: int
    num_samples: int
    num_warmup: int
    num_chains: int
    prior: str
    seed: int
    plan_s: float
    simulate_s: float
    runtime_s: float


@dataclasses.dataclass(frozen=True)
class BeckResult:
    """The Beck test of one scene: plan, posteriors per species, verdicts, what was run.

    Attributes:
      plan: the :class:`~superstat.study.plan.Plan` the run followed.
      info: the backend, sizes, inference options and timings.
      report: the scene's analysis (its own ``lines``, ``to_dict``, ``plot``).

    Use :meth:`table` for the text, :meth:`to_dict` for the JSON,
    :meth:`plot` for the figures, :meth:`summary` for the intervals.
    """

    plan: Plan
    info: RunInfo
    report: object = dataclasses.field(repr=False)

    @property
    def species(self) -> tuple:
        """The species analysed (``("gas",)`` for a pure gas)."""
        return self.plan.species

    def summary(self) -> dict:
        """``{species: {quantity: {"mean", "hdi95", "r_hat", "ess"}}}`` for the three quantities."""
        return self.report.summary()

    def lines(self) -> list:
        """``[(always, text)]``: the printout, each line marked if it must be shown when quiet."""
        return self.report.lines(self)

    def table(self, *, quiet: bool = False) -> str:
        """The text ``examples/beck_n3.py`` prints (``quiet``: only the warnings)."""
        return "\n".join(t for always, t in self.lines() if always or not quiet)

    def to_dict(self) -> dict:
        """The JSON ``examples/beck_n3.py --json`` writes."""
        return self.report.to_dict(self)

    def write_json(self, path) -> None:
        """Write :meth:`to_dict` to ``path`` (a str or os.PathLike file path; its folder
        must exist). A bad path is a ``ValueError`` naming it, before anything is written."""
        path = _path("path", path)
        if os.path.isdir(path):
            raise ValueError(f"path {path!r} is a folder: give a file path such as out.json")
        folder = os.path.dirname(os.path.abspath(path))
        if not os.path.isdir(folder):
            raise ValueError(f"path {path!r}: its folder {folder!r} does not exist")
        with open(path, "w") as fh:
            json.dump(self.to_dict(), fh, indent=2)

    def plot(self, outdir) -> list:
        """Save the figures into ``outdir`` (a str or os.PathLike folder, created if
        needed); returns their paths. A bad ``outdir`` is a ``ValueError`` naming it."""
        outdir = _path("outdir", outdir)
        if os.path.exists(outdir) and not os.path.isdir(outdir):
            raise ValueError(f"outdir {outdir!r} is a file, not a folder")
        os.makedirs(outdir, exist_ok=True)
        return self.report.plot(self, outdir)


def _path(name, value) -> str:
    """``value`` as a path string: a non-empty str or os.PathLike, else ``ValueError``."""
    if isinstance(value, bytes) or not isinstance(value, (str, os.PathLike)):
        raise ValueError(f"{name} must be a path (a str or os.PathLike), got {value!r}")
    text = os.fspath(value)
    if not isinstance(text, str) or not text:
        raise ValueError(f"{name} must be a non-empty path, got {value!r}")
    return text


def _settings(result: BeckResult) -> dict:
    """The JSON ``settings`` every scene shares: sizes, time, what was planned, the scheme."""
    p = result.plan
    return {
        "n_particles": p.n_particles,
        "n_ensembles": p.n_ensembles,
        "t": p.t,
        "planned": list(p.chosen),
        "method": p.scheme.name,
        "backend": result.info.backend,
        "fraction": p.scheme.fraction,
        "snapshots": "one per ensemble (last time)",
    }


def _inference_settings(result: BeckResult) -> dict:
    i = result.info
    return {
        "num_samples": i.num_samples,
        "num_warmup": i.num_warmup,
        "num_chains": i.num_chains,
        "prior_n": i.prior,
        "tail_rule": f"fraction q={result.plan.q} after per-ensemble median scaling",
    }


def _scene_line(result: BeckResult, extra: str) -> str:
    p, i = result.plan, result.info
    return (f"scene: {_scene_label(p.scene)}, {p.scheme.name} scheme, {p.n_ensembles} ensembles "
            f"x {p.n_particles} particles{extra}; plan {i.plan_s:.1f} s, "
            f"simulation {i.simulate_s:.1f} s")


# ------------------------------------------------------------------ one species
@dataclasses.dataclass(frozen=True)
class PureGasReport:
    """The Beck test of a one-species gas: a Student-t law of the velocities exists.

    ``name``: the species (``"gas"`` for a :class:`~superstat.PureGas`; a
    one-species scene of one's own keeps its own).
    """

    analysis: object  # superstat.inference.BeckAnalysis
    c: np.ndarray = dataclasses.field(repr=False)
    name: str = "gas"

    def summary(self) -> dict:
        return {self.name: {k: entry(self.analysis.summary(k)) for k in QUANTITIES}}

    def lines(self, result: BeckResult) -> list:
        res, p = self.analysis, result.plan
        d = p.detail
        fv, ft, fb = (res.fits[k] for k in QUANTITIES)
        bt_v, bt_b = res.beck_velocities, res.beck_beta
        diff, m = bt_v.difference, bt_v.two_sigma_minus_1
        chosen = ", ".join(p.chosen) or "none"
        out = [(False, _scene_line(result, "").replace(
            "; plan", f", t = {p.t:.4g}; {self.c.size} velocities (planned: {chosen}); plan"))]
        if p.planned_as is not None:
            out.append((False, planned_as_line(p)))
        rows = [
            ("n (velocities, Eq. 12)", "n_velocities", fv.summary["n"], fv.ok),
            (f"sigma (tail, q={p.q:g})", "sigma_tail", ft.summary["sigma"], ft.ok),
            ("n (beta = 1/S, Eq. 10)", "n_beta", fb.summary["n"], fb.ok),
        ]
        out.append((False, f"{'quantity':<26}{'mean':>8}{'hdi95_lo':>10}{'hdi95_hi':>10}"
                           f"{'truth':>8}{'exp.bias':>10}{'r_hat':>7}{'ess':>6}  ok"))
        for name, key, s, ok in rows:
            out.append((False,
                        f"{name:<26}{s.mean:8.4f}{s.hdi95[0]:10.4f}{s.hdi95[1]:10.4f}"
                        f"{d.truth[key]:8.4f}{d.bias[key]:+10.4f}{s.r_hat:7.3f}{s.ess:6.0f}  "
                        f"{'yes' if ok else 'NO'}"))
        out += [
            (False, f"2 sigma - 1 (Eq. 18): mean {m['mean']:.3f}, "
                    f"95% HDI [{m['hdi95'][0]:.3f}, {m['hdi95'][1]:.3f}]"),
            (False, f"n - (2 sigma - 1): mean {diff['mean']:.3f}, "
                    f"95% HDI [{diff['hdi95'][0]:.3f}, {diff['hdi95'][1]:.3f}]"
                    f" (truth {d.truth['difference']:+.4f}, expected bias "
                    f"{d.bias['difference']:+.4f})"),
            (False, "verdict (velocities): " + bt_v.verdict),
            (False, "verdict (beta = 1/S): " + bt_b.verdict),
        ]
        for f in (fv, ft, fb):
            if not f.ok:
                out.append((True, "!! DIAGNOSTICS FAILED: " + "; ".join(f.problems)))
        out += [(True, "!! NOTE: " + n) for n in res.notes]
        out += [(True, "note (finite N): " + n) for n in d.finite_n_notes]
        if not d.ok:
            out.append((True, "!! WARNING: the expected bias is not small against the interval "
                              "width; the intervals may exclude the truth for that reason alone:"))
            out += [(True, "!!   " + pr) for pr in d.problems]
            out.append((True, "!!   leave --t (and --particles) to the planner, or raise --t"))
        out.append((False, f"runtime {result.info.runtime_s:.1f} s"))
        return out

    def to_dict(self, result: BeckResult) -> dict:
        res, d = self.analysis, result.plan.detail
        fv = res.fits["n_velocities"]
        bt_v, bt_b = res.beck_velocities, res.beck_beta
        diff = bt_v.difference
        intervals = {k: res.summary(k) for k in ("n_velocities", "sigma_tail", "n_beta")}
        out = {k: entry(v) for k, v in intervals.items()}
        out["two_sigma_minus_1"] = bt_v.two_sigma_minus_1
        out["n_minus_two_sigma_minus_1"] = diff
        out["truth"] = d.truth
        out["expected"] = d.expected
        out["expected_bias"] = d.bias
        out["expected_bias_time"] = d.bias_time
        out["expected_bias_finite_n"] = d.bias_finite_n
        out["finite_n_notes"] = d.finite_n_notes
        out["expected_sd_iid"] = d.sd
        out["bias_warning"] = not d.ok
        out["bias_problems"] = d.problems
        out["covers_truth"] = {
            **{k: covers(v.hdi95, d.truth[k]) for k, v in intervals.items()},
            "difference": covers(diff["hdi95"], d.truth["difference"]),
        }
        for key, bt in (("beck_test_velocities", bt_v), ("beck_test_beta", bt_b)):
            out[key] = {"three_in_hdi95": bt.three_in_hdi95, "log10_bf_n3": bt.log10_bf_n3,
                        "bf_method": bt.bf_method}
        out["diagnostics_ok"] = bool(all(res.fits[k].ok for k in QUANTITIES))
        out["between_ensemble_tau"] = {
            k: entry(f.summary["tau"]) for k, f in res.fits.items() if "tau" in f.summary
        }
        out["notes"] = res.notes
        out["runtime_s"] = result.info.runtime_s
        out["scene"] = {**_scene_dict(result.plan.scene), "t": result.plan.t}
        if result.plan.planned_as is not None:
            out["scene"]["planned_as"] = _scene_dict(result.plan.planned_as)
        info = _inference_settings(result)
        out["settings"] = {
            **_settings(result),
            "n_velocities": result.info.n_velocities,
            "inference": fv.info["method"],
            "model": ("two-stage hierarchical (scale and shape per ensemble)" if res.hierarchical
                      else "pooled"),
            **{k: info[k] for k in ("num_samples", "num_warmup", "num_chains", "prior_n",
                                    "tail_rule")},
            "tail_model": "truncated Lorentzian (1 + x^2/b)^-sigma",
            "xmin": res.xmin,
            "seed": result.info.seed,
            "dtype": fv.info["dtype"],
            "predicted_simulation_s": d.predicted_seconds,
        }
        # the order of the keys as the job always wrote them
        order = ["n_particles", "n_ensembles", "t", "planned", "method", "backend", "fraction",
                 "snapshots", "n_velocities", "inference", "model", "num_samples", "num_warmup",
                 "num_chains", "prior_n", "tail_rule", "tail_model", "xmin", "seed", "dtype",
                 "predicted_simulation_s"]
        out["settings"] = {k: out["settings"][k] for k in order}
        return out

    def plot(self, result: BeckResult, outdir) -> list:
        from superstat.study.figures import beck_figures

        res, d = self.analysis, result.plan.detail
        return beck_figures(outdir, self.c, *(res.fits[k] for k in QUANTITIES), d.truth)


# ------------------------------------------------------------- several species
@dataclasses.dataclass(frozen=True)
class SpeciesReport:
    """The Beck test species by species, against each species' theory (docs/theory.md §10)."""

    analysis: dict  # superstat.inference.species.species_beck's result
    arrays: dict = dataclasses.field(repr=False)

    def summary(self) -> dict:
        return {a: {k: d[k] for k in QUANTITIES} for a, d in self.analysis["species"].items()}

    def lines(self, result: BeckResult) -> list:
        p = result.plan
        d = p.detail
        extra = ((f" + {p.n_impurities} impurities" if p.n_impurities else "")
                 + f", t = {p.t:.4g} (planned: {', '.join(p.chosen) or 'none'}; late-time state "
                 f"of the mean-field law by t = {d.t_stationary:g})")
        out = [(False, _scene_line(result, extra))]
        out += species_report_lines(self.analysis, d, tail_q=p.q)
        out.append((False, f"runtime {result.info.runtime_s:.1f} s"))
        return out

    def to_dict(self, result: BeckResult) -> dict:
        res, p = self.analysis, result.plan
        d = p.detail
        fields = _scene_dict(p.scene)
        kind = fields.pop("kind")
        return {
            "species": res["species"],
            "student_t_law": {a: v["student_t_law"] for a, v in res["species"].items()},
            "measured": res["measured"],
            "theory": {
                **d.species[list(d.species)[-1]]["extra"],
                "t_stationary": d.t_stationary,
                "stationary_converged": d.stationary_converged,
            },
            "not_predicted": d.not_predicted,
            "bias_warning": not d.ok,
            "bias_problems": d.problems,
            "diagnostics_ok": res["diagnostics_ok"],
            "notes": res["notes"],
            "runtime_s": result.info.runtime_s,
            "scene": {"kind": kind, **fields, "t": p.t},
            "settings": {
                **_settings(result),
                "n_impurities": d.n_impurities,
                **{k: v for k, v in _inference_settings(result).items()},
                "seed": result.info.seed,
                "predicted_simulation_s": d.predicted_seconds,
            },
        }

    def plot(self, result: BeckResult, outdir) -> list:
        from superstat.study.figures import species_figure

        return [species_figure(outdir, self.arrays, self.analysis, result.plan.q)]
