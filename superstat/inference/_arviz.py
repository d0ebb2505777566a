r"""Convergence statistics in NumPy, and the few arviz calls the package makes.

``rhat`` and ``ess`` are the rank-normalised split-R-hat and the bulk effective
sample size of

    Vehtari, Gelman, Simpson, Carpenter & Bürkner (2021), "Rank-normalization,
    folding, and localization: an improved R-hat for assessing convergence of
    MCMC", Bayesian Analysis 16(2), 667-718 (arXiv:1903.08008),

computed here with NumPy and SciPy, with the conventions of Stan and of
arviz's ``az.rhat(..., method="rank")`` and ``az.ess(..., method="bulk")``
(same splitting, same rank offset, same truncation of the autocorrelation
sum), so the numbers agree with arviz to rounding. arviz itself is imported
only where it is needed, by :func:`arviz` (for :func:`to_idata`, and for
``az.compare`` in :mod:`superstat.inference.compare`): importing it costs
seconds, and its first ``rhat`` call compiles numba code.

arviz 1.x moved ``from_dict`` to a single dict-of-groups argument and returns
``xarray.DataTree``; 0.23 takes one keyword per group and returns
``InferenceData``; :func:`to_idata` handles both.
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy import special

__all__ = ["arviz", "arviz_major", "to_idata", "posterior_array", "hdi", "rhat", "ess"]

# Blom's fractional offset of the rank normalisation (Vehtari et al. 2021).
RANK_OFFSET = 3.0 / 8.0
# Fewest draws per chain for which arviz returns a number (it returns nan below).
MIN_DRAWS = 4


def arviz():
    """The arviz module, imported on first use.

    arviz 0.23 opens the first import of each day with a FutureWarning about
    its coming 1.0 refactor (arviz/__init__.py, ``_warn_once_per_day``). It is
    about arviz's own API, which this module already adapts to, so it is
    silenced here, for this one message and only while arviz is imported.
    """
    with warnings.catch_warnings():
        warnings.filterwarnings(
            "ignore", message=r"\s*ArviZ is undergoing a major refactor", category=FutureWarning
        )
        import arviz as az
    return az


def arviz_major() -> int:
    """Major version of the installed arviz (imports it)."""
    return int(arviz().__version__.split(".")[0])


def __getattr__(name):
    # ``from superstat.inference._arviz import az`` (and ``ARVIZ_MAJOR``) still
    # work, importing arviz only when asked for.
    if name == "az":
        return arviz()
    if name == "ARVIZ_MAJOR":
        return arviz_major()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def to_idata(posterior: dict, *, log_likelihood: dict | None = None, attrs: dict | None = None):
    """Arrays of shape (chain, draw, ...) to arviz InferenceData / DataTree (imports arviz)."""
    az = arviz()
    post = {k: np.asarray(v) for k, v in posterior.items()}
    groups = {"posterior": post}
    if log_likelihood:
        groups["log_likelihood"] = {k: np.asarray(v) for k, v in log_likelihood.items()}
    if arviz_major() >= 1:  # pragma: no cover - not installed here
        idata = az.from_dict(groups)
    else:
        idata = az.from_dict(**groups)
    if attrs:
        try:
            idata.posterior.attrs.update({k: str(v) for k, v in attrs.items()})
        except Exception:  # pragma: no cover
            pass
    return idata


def posterior_array(idata, name: str) -> np.ndarray:
    """Draws of one posterior variable as a numpy array (chain, draw, ...)."""
    return np.asarray(idata.posterior[name].values)


def hdi(draws, prob: float = 0.95) -> tuple[float, float]:
    """Highest-density interval of (chain, draw) draws (shortest interval, as arviz).

    Raises ``ValueError`` for no draws at all, or ``prob`` outside (0, 1).
    """
    if not 0.0 < prob < 1.0:
        raise ValueError(f"prob must be in (0, 1), got {prob!r}")
    x = np.sort(np.ravel(draws))
    n = x.size
    if n == 0:
        raise ValueError("no draws to take an interval of (num_samples must be >= 1)")
    k = int(np.floor(prob * n))
    if k < 1 or k >= n:
        return float(x[0]), float(x[-1])
    widths = x[k:] - x[: n - k]
    i = int(np.argmin(widths))
    return float(x[i]), float(x[i + k])


# --------------------------------------------------------------------------
# R-hat and ESS (Vehtari et al. 2021)
# --------------------------------------------------------------------------


def _chains(draws) -> np.ndarray:
    """``draws`` as a float64 array (chain, draw); a 1-D array is one chain."""
    d = np.asarray(draws, dtype=np.float64)
    if d.ndim < 2:
        d = np.atleast_2d(d)
    if d.ndim != 2:
        raise ValueError(f"draws must have shape (chain, draw), got {d.shape}")
    return d


def _split_chains(d: np.ndarray) -> np.ndarray:
    """(M, N) -> (2M, floor(N/2)): first and last halves of each chain.

    With N odd the middle draw is left out (as Stan and arviz do).
    """
    half = d.shape[1] // 2
    return np.concatenate([d[:, :half], d[:, d.shape[1] - half:]], axis=0)


def _average_ranks(x: np.ndarray) -> np.ndarray:
    """Ranks 1..S of the values of ``x`` pooled, ties given their average rank."""
    flat = x.ravel()
    s = flat.size
    order = np.argsort(flat, kind="mergesort")
    v = flat[order]
    first = np.empty(s, dtype=bool)
    first[0] = True
    first[1:] = v[1:] != v[:-1]
    start = np.flatnonzero(first)  # 0-based position of each run of equal values
    stop = np.append(start[1:], s)  # one past its end
    avg = 0.5 * (start + 1 + stop)  # mean of the ranks start+1 .. stop
    ranks = np.empty(s)
    ranks[order] = avg[np.cumsum(first) - 1]
    return ranks.reshape(x.shape)


def _rank_normalise(x: np.ndarray) -> np.ndarray:
    r"""Normal scores of the pooled ranks:
    :math:`z = \Phi^{-1}\big((r - 3/8) / (S - 2 \cdot 3/8 + 1)\big)`, ``S`` draws in all."""
    r = _average_ranks(x)
    return special.ndtri((r - RANK_OFFSET) / (x.size - 2.0 * RANK_OFFSET + 1.0))


def _rhat_basic(z: np.ndarray) -> float:
    r"""Potential scale reduction of (M, N) chains: :math:`\sqrt{\widehat{var}^+ / W}`."""
    if np.isnan(z).any():
        return float("nan")
    _, n = z.shape
    w = np.mean(np.var(z, axis=1, ddof=1))
    b = n * np.var(np.mean(z, axis=1), ddof=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return float(np.sqrt((b / w + n - 1.0) / n))


def rhat(draws) -> float:
    r"""Rank-normalised split-R-hat (Vehtari et al. 2021), as ``az.rhat(draws)``.

    ``draws``: shape (chain, draw). Each of the ``M`` chains is split in
    halves, giving ``M' = 2M`` chains of ``N = floor(draws / 2)``. For chains
    :math:`\theta_{nm}` the classic R-hat is

    .. math::

        W = \frac{1}{M'} \sum_m s_m^2, \quad
        B = \frac{N}{M' - 1} \sum_m (\bar\theta_{\cdot m} - \bar\theta_{\cdot\cdot})^2, \quad
        \widehat{var}^+ = \frac{N - 1}{N} W + \frac{B}{N}, \quad
        \hat R = \sqrt{\widehat{var}^+ / W},

    with :math:`s_m^2` the sample variance of chain ``m``. It is applied to the
    rank-normalised draws :math:`z = \Phi^{-1}((r - 3/8) / (S + 1/4))` (``r``
    the average rank of a draw among all ``S = M'N`` of them), giving the bulk
    R-hat, and to the rank-normalised folded draws
    :math:`\zeta = |\theta - \mathrm{median}(\theta)|`, giving the tail R-hat;
    the result is the larger of the two.

    Returns nan, as arviz does, for fewer than 2 chains, fewer than 4 draws
    per chain, or any nan among the draws.
    """
    d = _chains(draws)
    if d.shape[0] < 2 or d.shape[1] < MIN_DRAWS or np.isnan(d).any():
        return float("nan")
    s = _split_chains(d)
    bulk = _rhat_basic(_rank_normalise(s))
    folded = np.abs(s - np.median(s))
    tail = _rhat_basic(_rank_normalise(folded))
    return float(max(bulk, tail))  # argument order as arviz's, for its nan handling


def _autocovariance(z: np.ndarray) -> np.ndarray:
    r"""Per-chain autocovariance at every lag ``t``, by FFT.

    .. math::

        \hat\gamma_{t,m} = \frac{1}{N} \sum_{n=1}^{N-t} (z_{nm} - \bar z_m)(z_{n+t,m} - \bar z_m)

    The chains are zero-padded to a power of two of at least ``2N`` so that
    the circular correlation of the FFT is the linear one.
    """
    n = z.shape[1]
    c = z - z.mean(axis=1, keepdims=True)
    size = 1 << int(2 * n - 1).bit_length()
    f = np.fft.rfft(c, n=size, axis=1)
    return np.fft.irfft(f.real**2 + f.imag**2, n=size, axis=1)[:, :n] / n


def _ess_basic(z: np.ndarray) -> float:
    r"""Effective sample size of (M, N) chains with Geyer's initial monotone sequence.

    .. math::

        \hat\rho_t = 1 - \frac{W - \frac{1}{M} \sum_m \hat\gamma_{t,m}}{\widehat{var}^+}
        \ (\hat\rho_0 = 1), \quad
        \hat P_k = \hat\rho_{2k} + \hat\rho_{2k+1}, \quad
        \hat\tau = -1 + 2 \sum_{k=0}^{K-1} \min_{j \le k} \hat P_j + \hat\rho_{2K}, \quad
        \widehat{ESS} = \frac{MN}{\hat\tau},

    ``W`` and :math:`\widehat{var}^+` as in :func:`rhat`. ``K``: the first
    ``k`` whose pair sum :math:`\hat P_k` is not positive (Geyer's initial
    positive sequence), at most the last ``k`` with ``2k + 1 < N - 1``. The
    running minimum makes the sequence monotone (Geyer's initial monotone
    sequence). The last term
    :math:`\hat\rho_{2K}` is kept if it is positive or its pair sum is not
    negative, else taken as 0 (as in Stan). :math:`\hat\tau` is bounded below
    by :math:`1/\log_{10}(MN)`, so the ESS is at most :math:`MN \log_{10}(MN)`.
    """
    if np.max(z) - np.min(z) < np.finfo(np.float64).resolution:
        return float(z.size)  # constant: arviz counts every draw
    m, n = z.shape
    acov = _autocovariance(z)
    w = np.mean(acov[:, 0]) * n / (n - 1.0)
    var_plus = w * (n - 1.0) / n
    if m > 1:
        var_plus += np.var(np.mean(z, axis=1), ddof=1)
    rho = 1.0 - (w - np.mean(acov, axis=0)) / var_plus
    rho[0] = 1.0
    if np.isnan(rho[1]):
        return float("nan")
    k_max = max(0, (n - 3) // 2)
    pairs = rho[0 : 2 * k_max + 2 : 2] + rho[1 : 2 * k_max + 2 : 2]
    stop = np.flatnonzero(~(pairs[:k_max] > 0.0))
    k = int(stop[0]) if stop.size else k_max
    last = rho[2 * k]
    if not (last > 0.0 or (k >= 1 and pairs[k] >= 0.0)):
        last = 0.0
    tau = -1.0 + 2.0 * np.sum(np.minimum.accumulate(pairs[:k])) + last
    s = m * n
    tau = max(tau, 1.0 / np.log10(s))
    return float(s / tau)


def ess(draws) -> float:
    r"""Bulk effective sample size (Vehtari et al. 2021), as ``az.ess(draws)``.

    ``draws``: shape (chain, draw); one chain is allowed. The chains are
    split in halves and rank-normalised as in :func:`rhat`, and the
    effective sample size of the normal scores is taken with the
    autocorrelations of :func:`_ess_basic` (FFT autocovariances combined
    across chains, Geyer's initial monotone sequence).

    Returns nan for fewer than 4 draws per chain or any nan among the draws.
    """
    d = _chains(draws)
    if d.shape[0] < 1 or d.shape[1] < MIN_DRAWS or np.isnan(d).any():
        return float("nan")
    return _ess_basic(_rank_normalise(_split_chains(d)))
