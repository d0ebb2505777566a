"""The result of :func:`superstat.inference.analyze_series`: table, JSON and figures.

Units: the series is divided by its root mean square ``rms`` before the
analysis (the analysis is scale-invariant in ``n``), so ``beta0`` and the
window betas are in units of ``1/rms^2``; ``T`` and the windows count samples.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np

__all__ = ["SeriesAnalysis", "DECIDE_WEIGHT", "CHOICE_ALPHA"]

DECIDE_WEIGHT = 0.9
"""The verdict names a class only when its LOO weight is at least this."""

CHOICE_ALPHA = 0.05
"""...and only when its lead over every rival passes both conditions of
:func:`superstat.inference.timeseries.lead_tests` at this one-sided level; otherwise
"undecided"."""

_LABEL = {"chi2": "chi-square", "inv_chi2": "inverse chi-square", "lognormal": "log-normal"}


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return [_jsonable(v) for v in x.tolist()]
    if isinstance(x, (np.floating, float)):
        v = float(x)
        return v if math.isfinite(v) else None
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.bool_,)):
        return bool(x)
    return x


@dataclass(frozen=True, eq=False)
class SeriesAnalysis:
    """Superstatistics of one series (module :mod:`superstat.inference.timeseries`).

    Fields: ``T`` (long time in samples) and ``T_source`` (``"kurtosis"`` or
    ``"given"``); ``window`` (samples per window of the fits, after thinning),
    ``thin``, ``dof`` and ``scale`` (``k``, ``c`` of ``beta Q / c ~
    chi-square(k)``), ``rho`` (autocorrelation at fixed beta); ``windows``,
    ``kappa`` (the local-kurtosis scan); ``sums`` (the window sums of squares ``Q_w``)
    and ``betas`` (plug-in ``k c / Q``, for the figures only); ``weight`` (composite weight
    dict, docs/theory.md §7.4, with ``integrated``: whether the posteriors are integrated
    over the weight's noise); ``method``; ``classes``; ``params`` (class ->
    site -> summary dict with mean, sd, hdi95, r_hat, ess); ``n`` (the summary
    of n, chi-square class); ``elpd`` (class -> summed LOO log predictive
    density), ``elpd_se`` (class -> its standard error), ``dse`` (class -> standard
    error of its difference to the best, corrected for the correlation of
    neighbouring windows), ``loo_weights`` (class -> weight), ``best`` (the
    class of largest elpd), ``verdict`` (``best`` when its weight is at least
    :data:`DECIDE_WEIGHT` and its lead over every rival passes the test of
    :func:`~superstat.inference.timeseries.lead_tests` at level
    :data:`CHOICE_ALPHA`, else ``"undecided"``), ``choice`` (rival -> that
    test's lead, se, tau, nu, z, z_needed, w_lo, significant); ``rms`` (the scale divided
    out); ``n_values``; ``notes``; ``fits`` (the per-class fit objects);
    ``samples`` (the rescaled, window-demeaned samples, for the density figure).
    """

    T: float
    T_source: str
    window: int
    thin: int
    dof: float
    scale: float
    rho: np.ndarray
    windows: np.ndarray
    kappa: np.ndarray
    sums: np.ndarray
    betas: np.ndarray
    weight: dict | None
    method: str
    classes: tuple
    params: dict
    n: dict
    elpd: dict
    elpd_se: dict
    dse: dict
    loo_weights: dict
    best: str
    verdict: str
    choice: dict
    rms: float
    n_values: int
    runtime_s: float
    notes: tuple = ()
    fits: dict = field(default_factory=dict, repr=False)
    samples: np.ndarray | None = field(default=None, repr=False)

    # ---------------------------------------------------------------- text

    def table(self) -> str:
        """A printable summary: T and how it was found, n with its HDI, each class, verdict."""
        lines = []
        how = ("local kurtosis reaches 3 (Beck, Cohen & Swinney 2005)"
               if self.T_source == "kurtosis" else "given")
        lines.append(f"series: {self.n_values} values; rms {self.rms:.6g} divided out "
                     "(beta in units of 1/rms^2)")
        lines.append(f"long time T = {self.T:.1f} samples ({how}); windows of {self.window} "
                     f"samples{f' after keeping every {self.thin}-th' if self.thin > 1 else ''}"
                     f", {self.sums.size} windows")
        lines.append(f"window sums: beta Q / c ~ chi-square(k), k = {self.dof:.2f}, "
                     f"c = {self.scale:.3f}" + (f"; autocorrelation lags kept: {self.rho.size - 1}"
                                                if self.rho.size > 1 else ""))
        if self.weight is not None:
            nu = self.weight.get("nu")
            lines.append(f"composite weight {self.weight['weight']:.4f} (windows per independent "
                         f"beta about {self.weight['tau_int']:.1f}"
                         + (f", estimated with about {nu:.0f} degrees of freedom" if nu else "")
                         + ")" + ("; posterior integrated over the weight's noise"
                                  if self.weight.get("integrated") else ""))
        s = self.n
        lines.append(f"n (chi-square class) = {s['mean']:.3f}, 95% HDI [{s['hdi95'][0]:.3f}, "
                     f"{s['hdi95'][1]:.3f}], r_hat {s['r_hat']:.3f}, ESS {s['ess']:.0f}  "
                     f"[{self.method}]")
        lines.append("")
        lines.append(f"{'class':<20} {'parameters (mean [95% HDI])':<52} {'elpd_loo':>11} "
                     f"{'dse':>7} {'weight':>7}")
        for c in self.classes:
            ps = self.params[c]
            names = ("n", "beta0") if c != "lognormal" else ("mu", "s")
            txt = ", ".join(f"{k} {ps[k]['mean']:.3g} [{ps[k]['hdi95'][0]:.3g}, "
                            f"{ps[k]['hdi95'][1]:.3g}]" for k in names)
            e = self.elpd.get(c)
            lines.append(f"{_LABEL[c]:<20} {txt:<52} "
                         f"{'' if e is None else f'{e:11.2f}'} "
                         f"{'' if c not in self.dse else f'{self.dse[c]:7.2f}'} "
                         f"{'' if c not in self.loo_weights else f'{self.loo_weights[c]:7.3f}'}")
        lines.append("")
        for r, v in self.choice.items():
            lines.append(f"lead of {_LABEL[self.best]} over {_LABEL[r]}: {v['lead']:.2f} "
                         f"+- {v['se']:.2f} (about {v['tau']:.1f} windows per independent beta, "
                         f"{v['nu']:.1f} degrees of freedom): z = {v['z']:.2f} (needed "
                         f"{v['z_needed']:.2f}), effective lead {v['w_lo'] * v['lead']:.2f} "
                         f"(needed {math.log(DECIDE_WEIGHT / (1 - DECIDE_WEIGHT)):.2f})")
        if self.choice:
            lw = self.loo_weights[self.best]
            if self.verdict == "undecided":
                why = []
                if lw < DECIDE_WEIGHT:
                    why.append(f"largest LOO weight {lw:.2f} < {DECIDE_WEIGHT}")
                if not all(v["significant"] for v in self.choice.values()):
                    why.append(f"lead not significant at one-sided {CHOICE_ALPHA}")
                if not why:
                    why.append("a class could not be fitted")
                lines.append(f"verdict: undecided ({'; '.join(why)}): the classes are not "
                             "told apart by this series")
            else:
                lines.append(f"verdict: {_LABEL[self.verdict]} (LOO weight {lw:.2f}, lead "
                             f"significant at one-sided {CHOICE_ALPHA})")
        if not self.choice and self.verdict == "undecided":
            lines.append("verdict: undecided (a class could not be fitted; see the notes)")
        for note in self.notes:
            lines.append(f"note: {note}")
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.table()

    def to_dict(self) -> dict:
        """Everything but the fit objects and the samples, as JSON-able types."""
        out = {
            "T": self.T, "T_source": self.T_source, "window": self.window, "thin": self.thin,
            "dof": self.dof, "scale": self.scale, "rho": self.rho, "n_windows": int(self.sums.size),
            "kurtosis_scan": {"windows": self.windows, "kappa": self.kappa},
            "weight": self.weight, "method": self.method, "classes": list(self.classes),
            "params": self.params, "n": self.n, "elpd": self.elpd, "elpd_se": self.elpd_se,
            "dse": self.dse, "loo_weights": self.loo_weights, "best": self.best,
            "verdict": self.verdict, "decide_weight": DECIDE_WEIGHT, "choice": self.choice,
            "choice_alpha": CHOICE_ALPHA, "rms": self.rms,
            "n_values": self.n_values, "runtime_s": self.runtime_s, "notes": list(self.notes),
        }
        return _jsonable(out)

    # ------------------------------------------------------------- figures

    def _class_params(self, c):
        return {k: v["mean"] for k, v in self.params[c].items()}

    def _beta_law(self, c):
        """``(log density of u = log beta, centre, sd)`` of class ``c`` at its posterior
        means (numpy; the laws of :mod:`superstat.models.window_sums`)."""
        p = self._class_params(c)
        if c == "chi2":
            hn = 0.5 * p["n"]
            rate = hn / p["beta0"]
            return ((lambda u: hn * math.log(rate) - math.lgamma(hn) + hn * u
                     - rate * np.exp(u)), math.log(p["beta0"]), 1.0 / math.sqrt(hn))
        if c == "inv_chi2":
            a, rate = 0.5 * p["n"] + 1.0, 0.5 * p["n"] * p["beta0"]
            return ((lambda u: a * math.log(rate) - math.lgamma(a) - a * u
                     - rate * np.exp(-u)), math.log(rate / a), 1.0 / math.sqrt(a))
        mu, sd = p["mu"], p["s"]
        return ((lambda u: -0.5 * ((u - mu) / sd) ** 2 - math.log(sd)
                 - 0.5 * math.log(2 * math.pi)), mu, sd)

    def _q_logpdf(self, c, q):
        """Log density of a window sum under class ``c`` at its posterior means:
        ``int p(Q | beta) f(beta) dbeta`` (beta Q / c ~ chi-square(k)), by the trapezoid
        rule over 4001 points in log beta (numpy)."""
        from scipy.special import gammaln

        logf, mu, sd = self._beta_law(c)
        k, sc = self.dof, self.scale
        x = np.asarray(q, np.float64) / sc
        u = np.linspace(mu - 14 * sd - 4.0, mu + 14 * sd + 4.0, 4001)
        lk = (0.5 * k * (u[None, :] - math.log(2.0)) + (0.5 * k - 1.0) * np.log(x)[:, None]
              - 0.5 * np.exp(u)[None, :] * x[:, None] - gammaln(0.5 * k))
        t = lk + logf(u)[None, :]
        m = t.max(axis=1, keepdims=True)
        return (m[:, 0] + np.log(np.trapezoid(np.exp(t - m), u, axis=1)) - math.log(sc))

    def _u_density(self, c, x):
        """Marginal density of one sample, ``int N(x; 0, 1/beta) f(beta) dbeta`` (Eq. (11))."""
        logf, mu, sd = self._beta_law(c)
        u = np.linspace(mu - 14 * sd, mu + 14 * sd, 4001)
        wts = np.exp(logf(u))
        b = np.exp(u)
        dens = np.sqrt(b[None, :] / (2 * math.pi)) * np.exp(-0.5 * b[None, :] * x[:, None] ** 2)
        return np.trapezoid(dens * wts[None, :], u, axis=1)

    def plot(self, outdir) -> list[str]:
        """Three figures in ``outdir`` (created): ``kurtosis.png`` (local kurtosis against
        the window length, T marked), ``betas.png`` (histogram of the plug-in window betas
        with each class's predicted law of ``k c / Q``, beta integrated over the window
        noise), ``density.png`` (the samples' density, log scale, against each class's
        marginal, Eq. (11)). Returns the paths."""
        import matplotlib
        import matplotlib.ticker

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        os.makedirs(outdir, exist_ok=True)
        paths = []
        fig, ax = plt.subplots(figsize=(6, 4))
        if self.windows.size:
            ax.semilogx(self.windows, self.kappa, "o-", ms=3, label="local kurtosis")
        ax.axhline(3.0, color="k", lw=0.8, ls=":", label="Gaussian value 3")
        ax.axvline(self.T, color="C3", lw=1.0, label=f"T = {self.T:.1f} ({self.T_source})")
        ax.set_xscale("log")
        ax.set_xlabel("window length (samples)")
        ax.set_ylabel("mean kurtosis of the windows")
        ax.legend(fontsize=8)
        fig.tight_layout()
        paths.append(os.path.join(outdir, "kurtosis.png"))
        fig.savefig(paths[-1], dpi=120)
        plt.close(fig)

        fig, ax = plt.subplots(figsize=(6, 4))
        kc = self.dof * self.scale
        b = self.betas
        lo, hi = np.quantile(b, [0.001, 0.995])
        edges = np.geomspace(max(lo, 1e-300), hi, 50)
        ax.hist(b, bins=edges, density=True, alpha=0.5, color="0.5", label="windows: k c / Q")
        grid = np.geomspace(edges[0], edges[-1], 300)
        for i, c in enumerate(self.classes):
            pdf = np.exp(self._q_logpdf(c, kc / grid)) * kc / grid**2
            ax.plot(grid, pdf, color=f"C{i}", label=f"{_LABEL[c]} (window noise included)")
        ax.set_xscale("log")
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_xlabel("window beta, k c / Q (units of 1/rms^2)")
        ax.set_ylabel("density")
        ax.legend(fontsize=8)
        fig.tight_layout()
        paths.append(os.path.join(outdir, "betas.png"))
        fig.savefig(paths[-1], dpi=120)
        plt.close(fig)

        fig, ax = plt.subplots(figsize=(6, 4))
        x = self.samples if self.samples is not None else np.array([0.0])
        lim = float(np.quantile(np.abs(x), 0.9999)) if x.size > 1 else 1.0
        edges = np.linspace(-lim, lim, 121)
        h, _ = np.histogram(x, bins=edges, density=True)
        mids = 0.5 * (edges[1:] + edges[:-1])
        ok = h > 0
        ax.semilogy(mids[ok], h[ok], ".", color="0.3", label="samples (window means removed)")
        xx = np.linspace(-lim, lim, 401)
        for i, c in enumerate(self.classes):
            ax.semilogy(xx, self._u_density(c, xx), color=f"C{i}", label=_LABEL[c])
        ax.set_xlabel("u / rms")
        ax.set_ylabel("density")
        ax.legend(fontsize=8)
        fig.tight_layout()
        paths.append(os.path.join(outdir, "density.png"))
        fig.savefig(paths[-1], dpi=120)
        plt.close(fig)
        return paths
