"""Independent samples from ensemble runs, and an effective sample size.

Snapshots of one ensemble at successive times are correlated (a particle's
velocity changes only at its collisions, at rate 1 per unit t), so pooling
all snapshots as if independent makes the posterior over-confident. The
default is one snapshot per independent ensemble (the last time).

Particles of one finite ensemble are not exactly independent either: they
share the ensemble's own fluctuations (its sample temperature, by which
velocities and S are scaled, and its finite-N history). :func:`ensemble_ess_factor`
measures this. For each ensemble e it computes a fast point estimate of the
parameter from all its N particles (theta_e), and from two random halves
(h1_e, h2_e). The halves share the ensemble's common fluctuation, so
``var(h1 - h2) / 4`` estimates the variance the estimate would have from N
independent points, while the scatter of theta_e over ensembles measures the
actual variance. Their ratio, clipped to (0, 1], is the factor N_eff / N by
which :func:`superstat.inference.fit` (``ess_factor=``) scales the
log-likelihood. With E ensembles the ratio is uncertain by about
``sqrt(2/(E-1))`` relative; it is a point estimate.

Point estimators (cheap, consistent): :func:`quick_n_student_t` (n from the
ratio of the 0.99 and 0.75 quantiles of |v|, inverted on a grid of Student-t
quantiles) and :func:`quick_n_chi2` (Minka's closed-form approximation to
the Gamma-shape MLE, n = 2 alpha).
"""

from __future__ import annotations

import functools

import numpy as np

__all__ = ["independent_snapshots", "ensemble_ess_factor", "quick_n_student_t", "quick_n_chi2"]


def independent_snapshots(
    values, *, time_index: int = -1, rescale: str | None = None
) -> np.ndarray:
    """Pool ``values[e, time_index, :]`` over ensembles e (shape (E, n_times, N)).

    ``rescale="median"`` divides each ensemble by its own median of ``|x|``
    (then multiplies all by the pooled median, keeping the units) before
    pooling. Use it for scale-family models (Student-t with a free scale,
    chi-square with a free mean): a finite gas with a ``c^-4`` tail has a
    sample temperature that fluctuates from ensemble to ensemble by about
    ``N^(-1/3)`` (the sum of ``c^2`` is in the domain of a stable law of index
    3/2), so pooling raw scaled values mixes several scales, which fattens the
    pooled tail and biases n low (measured: n from beta = 1/S at N = 2500,
    32 ensembles, t = 40 gave 2.54-2.91 pooled raw, see benchmarks/inference.md).
    The median is insensitive to the tail particles that make T fluctuate.
    """
    a = np.asarray(values)
    if a.ndim != 3:
        raise ValueError(f"values must have shape (ensembles, times, particles), got {a.shape}")
    if rescale not in (None, "median"):
        raise ValueError(f"rescale must be None or 'median', got {rescale!r}")
    x = a[:, time_index, :]
    if rescale == "median":
        med = np.median(np.abs(x), axis=1, keepdims=True)
        if not np.all(med > 0):
            raise ValueError("an ensemble has median |x| = 0: cannot rescale it")
        x = x / med * np.median(np.abs(x))
    return x.ravel()


@functools.lru_cache(maxsize=1)
def _t_quantile_table():
    from scipy import stats

    n = np.geomspace(0.5, 1e4, 400)
    ratio = stats.t.ppf(0.995, n) / stats.t.ppf(0.875, n)  # |v| quantiles 0.99, 0.75
    return n, ratio


def quick_n_student_t(v) -> float:
    """n of a centred Student-t from the |v| quantile ratio q(0.99) / q(0.75)."""
    a = np.abs(np.asarray(v))
    r = np.quantile(a, 0.99) / np.quantile(a, 0.75)
    n, ratio = _t_quantile_table()
    # ratio decreases with n
    return float(np.exp(np.interp(-r, -ratio, np.log(n))))


def quick_n_chi2(beta) -> float:
    """n = 2 alpha of a Gamma law, Minka's approximation to the shape MLE."""
    b = np.asarray(beta)
    s = np.log(np.mean(b)) - np.mean(np.log(b))
    alpha = (3.0 - s + np.sqrt((s - 3.0) ** 2 + 24.0 * s)) / (12.0 * s)
    return float(2.0 * alpha)


def ensemble_ess_factor(values, estimator, *, seed: int = 0) -> tuple[float, dict]:
    """N_eff / N for particles pooled from ensembles; values shape (E, N), E >= 3.

    Returns ``(factor, info)`` with the per-ensemble estimates and both variances.
    """
    a = np.asarray(values)
    if a.ndim != 2 or a.shape[0] < 3:
        raise ValueError(f"values must have shape (ensembles >= 3, particles), got {a.shape}")
    rng = np.random.default_rng(seed)
    full, d = [], []
    for row in a:
        full.append(estimator(row))
        p = rng.permutation(row.size)
        h = row.size // 2
        d.append(estimator(row[p[:h]]) - estimator(row[p[h:]]))
    full, d = np.asarray(full), np.asarray(d)
    var_iid = float(np.mean(d**2) / 4.0)
    var_between = float(np.var(full, ddof=1))
    factor = float(np.clip(var_iid / var_between, 1e-3, 1.0)) if var_between > 0 else 1.0
    return factor, {
        "per_ensemble": full.tolist(),
        "var_iid": var_iid,
        "var_between": var_between,
        "n_ensembles": int(a.shape[0]),
    }
