"""Figures of the Beck test: the velocity law on log-log axes and the three posteriors.

The density of the scaled velocity ``c = v / v0(t)`` (unit variance for the
pure gas) is shown against Eq. (2), ``(2/pi)(1 + c^2)^-2``, the fitted Beck
marginal (a Student-t with n degrees of freedom and unit variance, Eq. (12))
and the Gaussian; the posteriors of n (velocities), sigma (tail) and n
(beta = 1/S) against the value they should cover.
"""

from __future__ import annotations

import os

import numpy as np

__all__ = ["beck_figures", "species_figure"]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _log_density(c):
    """Histogram density of ``|c|`` per unit c on geometric bins (symmetric law: half of it)."""
    a = np.abs(np.ravel(c))
    edges = np.geomspace(max(a.min(), 1e-3), a.max(), 60)
    h, _ = np.histogram(a, edges)
    mid = np.sqrt(edges[1:] * edges[:-1])
    dens = h / (a.size * np.diff(edges)) / 2.0
    return mid, dens, h > 0


def beck_figures(outdir, c, fv, ft, fb, truth) -> list:
    """``pdf_loglog.png`` and ``posteriors.png`` of a one-species Beck test; their paths."""
    from scipy import stats

    plt = _plt()
    mid, dens, nz = _log_density(c)
    n = fv.summary["n"].mean
    scale = float(np.sqrt((n - 2.0) / n)) if n > 2 else float(np.median(np.abs(c)))
    fig, ax = plt.subplots(figsize=(6, 4.5))
    ax.loglog(mid[nz], dens[nz], "k.", label="simulation")
    ax.loglog(mid, 2 / np.pi / (1 + mid**2) ** 2, "C0-", label="Eq. (2)")
    ax.loglog(mid, stats.t.pdf(mid, n, scale=scale), "C1--", label=f"Beck marginal, n={n:.2f}")
    ax.loglog(mid, stats.norm.pdf(mid), "C2:", label="Gaussian")
    ax.set_ylim(max(dens[nz].min() / 3, 1e-12), 1)
    ax.set_xlabel("|c| = |v| / v0(t)")
    ax.set_ylabel("P(c)")
    ax.legend()
    fig.tight_layout()
    paths = [os.path.join(outdir, "pdf_loglog.png"), os.path.join(outdir, "posteriors.png")]
    fig.savefig(paths[0], dpi=110)
    plt.close(fig)
    fig, axs = plt.subplots(1, 3, figsize=(11, 3.3))
    panels = ((fv, "n", "n (velocities)", "n_velocities"), (ft, "sigma", "sigma (tail)",
              "sigma_tail"), (fb, "n", "n (beta = 1/S)", "n_beta"))
    for ax, (f, site, label, key) in zip(axs, panels, strict=True):
        ax.hist(f.draws(site).ravel(), bins=40, density=True, color="0.6")
        ax.axvline(truth[key], color="C3")
        ax.set_xlabel(label)
    fig.tight_layout()
    fig.savefig(paths[1], dpi=110)
    plt.close(fig)
    return paths


def species_figure(outdir, arrays, analysis, q) -> str:
    """``species_pdf_loglog.png``: each species' velocity law with its fitted Student-t
    (n from the velocities) and Eq. (2); its path."""
    from scipy import stats

    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4.5))
    lowest = 1.0
    for i, (name, (c, _)) in enumerate(arrays.items()):
        x = np.ravel(c) / np.sqrt(np.mean(np.ravel(c) ** 2))
        mid, dens, nz = _log_density(x)
        lowest = min(lowest, dens[nz].min())
        n = analysis["species"][name]["n_velocities"]["mean"]
        ax.loglog(mid[nz], dens[nz], ".", color=f"C{i}", label=f"species {name}")
        if n > 2:
            ax.loglog(mid, stats.t.pdf(mid, n, scale=np.sqrt((n - 2) / n)), "--", color=f"C{i}",
                      label=f"Student-t, n = {n:.2f}")
    ax.loglog(mid, 2 / np.pi / (1 + mid**2) ** 2, "k-", lw=0.8, label="Eq. (2)")
    ax.set_ylim(max(lowest / 3, 1e-12), 1)
    ax.set_xlabel("|c| / rms (per species)")
    ax.set_ylabel("P(c)")
    ax.set_title(f"tail fraction q = {q:g} for sigma")
    ax.legend(fontsize=8)
    fig.tight_layout()
    path = os.path.join(outdir, "species_pdf_loglog.png")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
