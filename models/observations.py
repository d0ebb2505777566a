"""How a model's observations enter the likelihood: full data, binned, subsampled.

Every model in this package calls :func:`observe` for its data, so the same
model function runs in the three likelihood modes chosen by
:func:`superstat.inference.fit`:

- a plain array: the exact likelihood, one ``numpyro.sample(obs=...)`` site;
- :class:`Binned`: a multinomial (histogram) likelihood. The data are binned in
  a bounded coordinate ``u = arctan(x / s0)`` (support ``"real"``, u in
  (-pi/2, pi/2)) or ``u = arctan(x / s0)`` on (0, pi/2) (support
  ``"positive"``), so that equal-width bins in u cover the whole support and
  no data fall outside. The probability of each bin is the integral of the
  model density over it, computed with Gauss-Legendre quadrature (nodes per bin
  fixed), so the cost per gradient is O(n_bins), independent of N. The bin
  probabilities are used unnormalised: their sum is 1 up to the quadrature
  error, which is part of the method's measured bias;
- :class:`Subsample`: ``numpyro.plate(..., subsample_size=m)``, for the
  energy-conserving subsampling sampler (HMCECS) with a Taylor proxy.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np
import numpyro

__all__ = [
    "Binned",
    "EnsembleBinned",
    "Subsample",
    "Weighted",
    "observe",
    "observe_ensembles",
    "make_binned",
    "make_binned_ensembles",
    "ensemble_histograms",
    "data_size",
    "bin_log_probs",
    "ensemble_bin_log_probs",
]

_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(6)


class Binned(NamedTuple):
    """Histogram of the data in the bounded coordinate u (see module docstring)."""

    edges_u: jnp.ndarray  # (n_bins + 1,)
    counts: jnp.ndarray  # (n_bins,)
    s0: jnp.ndarray  # scalar: the median |x| used in u = arctan(x / s0)


class Weighted(NamedTuple):
    """Data whose log-likelihood is multiplied by ``factor`` (an effective-sample-size
    ratio N_eff/N in (0, 1]: correlated samples count as fewer independent ones)."""

    data: object
    factor: float


class Subsample(NamedTuple):
    """Full data plus the size of the subsample drawn at each step."""

    values: jnp.ndarray
    size: int


class EnsembleBinned(NamedTuple):
    """Per-ensemble histograms in a bounded coordinate (see :func:`make_binned_ensembles`).

    ``edges``: (n_bins + 1,) common edges in the coordinate; ``counts``: (E, n_bins);
    ``scale``: (E,) the per-ensemble median ``s0_e`` (``"real"``/``"positive"``:
    ``u = arctan(x / s0_e)``) or the threshold ``xmin`` repeated (``"tail"``:
    ``w = xmin / x`` in (0, 1]); ``coord`` is ``"arctan"`` or ``"inverse"``.
    """

    edges: jnp.ndarray
    counts: jnp.ndarray
    scale: jnp.ndarray
    coord: str = "arctan"


def data_size(data) -> int:
    if isinstance(data, EnsembleBinned):
        return int(jnp.sum(data.counts))
    if isinstance(data, Weighted):
        return data_size(data.data)
    if isinstance(data, Binned):
        return int(jnp.sum(data.counts))
    if isinstance(data, Subsample):
        return int(data.values.shape[0])
    return int(data.shape[0])


def make_binned(x, *, n_bins: int = 200, support: str = "real", dtype=None) -> Binned:
    """Bin ``x`` (concrete, validated) into ``n_bins`` equal bins of u = arctan(x/s0).

    ``s0`` is the median of |x|, so the bins are densest where the data are.
    Cost O(N).
    """
    x = np.asarray(x, dtype=np.float64)
    s0 = float(np.median(np.abs(x)))
    if not s0 > 0:
        raise ValueError("cannot bin data whose median |x| is 0")
    lo = -np.pi / 2 if support == "real" else 0.0
    edges = np.linspace(lo, np.pi / 2, n_bins + 1)
    u = np.arctan(x / s0)
    idx = np.clip(((u - lo) / (np.pi / 2 - lo) * n_bins).astype(np.int64), 0, n_bins - 1)
    counts = np.bincount(idx, minlength=n_bins).astype(np.float64)
    dt = dtype if dtype is not None else jnp.result_type(float)
    return Binned(jnp.asarray(edges, dt), jnp.asarray(counts, dt), jnp.asarray(s0, dt))


def ensemble_histograms(x, *, n_bins: int = 200, support: str = "real", xmin=None):
    """NumPy core of :func:`make_binned_ensembles`: ``(edges, counts, scale, coord)``.

    The same bins as :func:`make_binned_ensembles`, as float64 NumPy arrays
    (for likelihoods evaluated without JAX). Cost O(E N).
    """
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 2:
        raise ValueError(f"ensemble data must have shape (ensembles, points), got {x.shape}")
    E = x.shape[0]
    counts = np.zeros((E, n_bins))
    if support == "tail":
        if xmin is None or not xmin > 0:
            raise ValueError("support='tail' needs the threshold xmin > 0")
        edges = np.linspace(0.0, 1.0, n_bins + 1)
        scale = np.full(E, float(xmin))
        for e in range(E):
            row = x[e][np.isfinite(x[e])]
            w = xmin / row
            idx = np.clip((w * n_bins).astype(np.int64), 0, n_bins - 1)
            counts[e] = np.bincount(idx, minlength=n_bins)
        coord = "inverse"
    else:
        lo = -np.pi / 2 if support == "real" else 0.0
        edges = np.linspace(lo, np.pi / 2, n_bins + 1)
        scale = np.empty(E)
        for e in range(E):
            row = x[e][np.isfinite(x[e])]
            s0 = float(np.median(np.abs(row)))
            if not s0 > 0:
                raise ValueError(f"cannot bin ensemble {e}: its median |x| is 0")
            scale[e] = s0
            u = np.arctan(row / s0)
            idx = np.clip(((u - lo) / (np.pi / 2 - lo) * n_bins).astype(np.int64), 0, n_bins - 1)
            counts[e] = np.bincount(idx, minlength=n_bins)
        coord = "arctan"
    return edges, counts, scale, coord


def make_binned_ensembles(x, *, n_bins: int = 200, support: str = "real", xmin=None, dtype=None):
    """Bin each row of ``x`` (E, N; ``nan`` marks padding) into ``n_bins`` common bins.

    ``support="real"``/``"positive"``: equal bins of ``u = arctan(x / s0_e)``, ``s0_e``
    the row's median ``|x|``; ``support="tail"``: equal bins of ``w = xmin / x``
    on (0, 1]. Cost O(E N). The NumPy arrays: :func:`ensemble_histograms`.
    """
    edges, counts, scale, coord = ensemble_histograms(x, n_bins=n_bins, support=support, xmin=xmin)
    dt = dtype if dtype is not None else jnp.result_type(float)
    return EnsembleBinned(
        jnp.asarray(edges, dt), jnp.asarray(counts, dt), jnp.asarray(scale, dt), coord
    )


def ensemble_bin_log_probs(d, b: EnsembleBinned):
    """(E, n_bins) log model probability of each bin; ``d`` has batch shape (E, 1)."""
    a, c = b.edges[:-1], b.edges[1:]
    half = 0.5 * (c - a)
    mid = 0.5 * (c + a)
    nodes = jnp.asarray(_GL_NODES, b.edges.dtype)
    weights = jnp.asarray(_GL_WEIGHTS, b.edges.dtype)
    u = (mid[:, None] + half[:, None] * nodes[None, :]).reshape(-1)  # (n_bins * nodes,)
    s = b.scale[:, None]
    if b.coord == "inverse":
        x = s / u[None, :]
        logj = jnp.log(s) - 2.0 * jnp.log(u)[None, :]
    else:
        x = s * jnp.tan(u)[None, :]
        logj = jnp.log(s) - 2.0 * jnp.log(jnp.cos(u))[None, :]
    logp = (d.log_prob(x) + logj).reshape(x.shape[0], a.shape[0], nodes.shape[0])
    logp = logp + jnp.log(weights)[None, None, :]
    return jnp.log(half)[None, :] + jax_logsumexp(logp, axis=2)


def observe_ensembles(name: str, d, data):
    """Likelihood of grouped data under ``d`` (batch shape ``(E, 1)``).

    ``data``: an ``(E, N)`` array (``nan`` entries are padding and contribute
    nothing), an :class:`EnsembleBinned`, or either wrapped in :class:`Weighted`.
    """
    if isinstance(data, Weighted):
        with numpyro.handlers.scale(scale=data.factor):
            return observe_ensembles(name, d, data.data)
    if isinstance(data, EnsembleBinned):
        lp = ensemble_bin_log_probs(d, data)
        numpyro.factor(name, jnp.sum(jnp.where(data.counts > 0, data.counts * lp, 0.0)))
        return None
    x = jnp.asarray(data)
    ok = jnp.isfinite(x)
    fill = jnp.where(ok, x, jnp.nanmax(x))
    numpyro.factor(name, jnp.sum(jnp.where(ok, d.log_prob(fill), 0.0)))
    return None


def bin_log_probs(dist, b: Binned):
    """log of the model probability of each bin, by Gauss-Legendre in u."""
    a, c = b.edges_u[:-1], b.edges_u[1:]
    half = 0.5 * (c - a)
    mid = 0.5 * (c + a)
    nodes = jnp.asarray(_GL_NODES, b.edges_u.dtype)
    weights = jnp.asarray(_GL_WEIGHTS, b.edges_u.dtype)
    u = mid[:, None] + half[:, None] * nodes[None, :]
    # keep the nodes strictly inside the open interval
    x = b.s0 * jnp.tan(u)
    dxdu = b.s0 / jnp.cos(u) ** 2
    logp = dist.log_prob(x) + jnp.log(dxdu) + jnp.log(weights)[None, :]
    return jnp.log(half) + jax_logsumexp(logp, axis=1)


def jax_logsumexp(a, axis):
    from jax.scipy.special import logsumexp

    return logsumexp(a, axis=axis)


def observe(name: str, dist, data):
    """Add the likelihood of ``data`` under ``dist`` (a numpyro distribution)."""
    if isinstance(data, Weighted):
        with numpyro.handlers.scale(scale=data.factor):
            return observe(name, dist, data.data)
    if isinstance(data, Binned):
        lp = bin_log_probs(dist, data)
        numpyro.factor(name, jnp.sum(jnp.where(data.counts > 0, data.counts * lp, 0.0)))
    elif isinstance(data, Subsample):
        with numpyro.plate(name + "_plate", data.values.shape[0], subsample_size=data.size):
            batch = numpyro.subsample(data.values, event_dim=0)
            numpyro.sample(name, dist, obs=batch)
    else:
        with numpyro.plate(name + "_plate", data.shape[0]):
            numpyro.sample(name, dist, obs=data)
