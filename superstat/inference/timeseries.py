"""Superstatistical analysis of a time series (Beck, Cohen & Swinney, PRE 72, 056133 (2005)).

Steps, for a series u(t) sampled at equal steps (t counts samples):

1. Long time scale T by the local-kurtosis criterion: the mean over windows of
   length dt of the window's kurtosis ``<(u - <u>)^4> / <(u - <u>)^2>^2``,
   kappa(dt), equals 3 (the Gaussian value) at dt = T. Windows here are
   non-overlapping (O(N) per dt, where the original slides them); kappa is
   evaluated on a log-spaced grid of dt and T is interpolated in log dt at
   the first crossing of 3. (The sample kurtosis of m Gaussian points is
   biased low, about ``3 (m - 1)/(m + 1)``; as in the original criterion the
   target is 3 itself, so short windows never cross it by bias alone.)
2. Window sums of squares ``Q_w = sum (u - m_w)^2`` over non-overlapping
   windows of T samples (``m_w`` the window mean, or 0 with ``demean=False``).
   Given the window's beta, ``beta Q / c ~ chi-square(k)``: ``k = T - 1``
   (``T`` without the mean) and ``c = 1`` for independent samples; for
   correlated samples ``k`` and ``c`` come from the autocorrelation measured
   in the series (``correlation="acf"``, docs/theory.md §7.3), or the series is
   thinned by its correlation time (``correlation="thin"``).
3. Bayesian fits of the three classes (chi-square, inverse chi-square,
   log-normal; :mod:`models.window_sums`) to the Q's, each window's beta
   integrated out (the exact likelihood of the window sums, docs/theory.md
   §7.2), and their leave-one-window-out comparison, with the posterior of n
   from the chi-square fit. By default each posterior is computed by
   quadrature on a grid and the LOO densities by quadrature on the same grid
   (:mod:`superstat.inference.series_grid`, seconds); ``method="nuts"`` runs
   NUTS and PSIS-LOO on the same models (minutes). The verdict names the
   class of largest LOO weight (:func:`loo_weights`) when that weight is at
   least 0.9 and its lead over each rival is larger than the noise of the
   series' independent betas (:func:`lead_tests`), and is "undecided"
   otherwise. Windows inside one holding time of beta share it, so the
   Q's are not independent: the likelihood is a composite one, and its
   weight (an effective-sample-size factor) is the ratio of
   the model-based variance of the estimate of n to its long-run variance
   measured from the series (a Godambe-sandwich magnitude adjustment,
   docs/theory.md §7.4), applied inside the model (its ``weight`` option), so
   every ``method`` of :func:`~superstat.inference.fit` accepts it. Without
   it the interval of n is too narrow by about the square root of the number
   of windows per holding time.

Window choice (docs/theory.md §7.3): windows much shorter than the holding
time of beta; a window that straddles a change of beta mixes two betas and
narrows the apparent beta law (n biased high by a fraction of order T/tau);
:func:`straddle_note` adds a note to the result when beta is estimated to change
inside more than a quarter of the windows. The posteriors are integrated over the
noise of the composite weight (``weight_noise``). Measured coverage:
``benchmarks/calibration_timeseries.md``.

Peers that do steps 1-2 without uncertainty (and read ``T/Q`` as an exact
beta): the ``Superstatistics`` repositories of LRydin and of schaefer-benjamin
on GitHub.
"""

from __future__ import annotations

import math

import numpy as np

from superstat._validation import check_choice, check_int
from superstat.inference._data import check_sample
from superstat.inference.series_result import SeriesAnalysis

__all__ = [
    "local_kurtosis",
    "long_time_scale",
    "beta_per_window",
    "window_sums",
    "window_autocorrelation",
    "effective_dof",
    "composite_weight",
    "SeriesAnalysis",
    "analyze_series",
    "loo_weights",
    "lead_tests",
    "long_run_tau",
    "straddle_fraction",
    "straddle_note",
    "chi2_beta_series",
]

CORRELATION = ("acf", "thin", "none")
CLASSES = ("chi2", "inv_chi2", "lognormal")


def local_kurtosis(u, window: int) -> float:
    """Mean kurtosis of the non-overlapping windows of ``window`` samples."""
    u = np.asarray(u, dtype=np.float64)
    m = u.size // window
    w = u[: m * window].reshape(m, window)
    d = w - w.mean(axis=1, keepdims=True)
    m2 = np.mean(d**2, axis=1)
    m4 = np.mean(d**4, axis=1)
    ok = m2 > 0
    return float(np.mean(m4[ok] / m2[ok] ** 2))


def long_time_scale(u, windows=None) -> tuple[float, np.ndarray, np.ndarray]:
    """T where the local kurtosis first reaches the Gaussian value; also (windows, kappa)."""
    u = check_sample("u", u, min_size=100)
    if windows is None:
        windows = np.unique(np.geomspace(8, max(16, u.size // 20), 40).astype(int))
    windows = np.asarray(windows)
    kappa = np.array([local_kurtosis(u, int(w)) for w in windows])
    target = 3.0
    excess = kappa - target
    idx = np.nonzero(excess >= 0)[0]
    if idx.size == 0:
        raise ValueError(
            "local kurtosis never reaches the Gaussian value over the windows tried: "
            "the series shows no superstatistical time-scale separation"
        )
    i = int(idx[0])
    if i == 0:
        return float(windows[0]), windows, kappa
    lw = np.log(windows[i - 1 : i + 1])
    e = excess[i - 1 : i + 1]
    T = float(np.exp(lw[0] + (0 - e[0]) * (lw[1] - lw[0]) / (e[1] - e[0])))
    return T, windows, kappa


def beta_per_window(u, T: int) -> np.ndarray:
    """Plug-in ``1 / variance`` of each non-overlapping window of ``T`` samples.

    This reads ``(T - 1)/Q`` as the window's beta and so ignores the chi-square
    noise of a finite window (relative variance about ``2/(T - 1)``); the fits
    of :func:`analyze_series` use :func:`window_sums` instead.
    """
    u = check_sample("u", u, min_size=2 * T)
    T = check_int("T", int(T), 2, None)
    m = u.size // T
    w = u[: m * T].reshape(m, T)
    return 1.0 / np.var(w, axis=1, ddof=1)


def _windows(u, T: int, demean: bool) -> np.ndarray:
    m = u.size // T
    w = u[: m * T].reshape(m, T)
    return w - w.mean(axis=1, keepdims=True) if demean else w


def window_sums(u, T: int, *, demean: bool = True) -> tuple[np.ndarray, int]:
    """``(Q, k)``: sums of squares of the non-overlapping windows of ``T`` samples.

    ``Q_w = sum_t (u_t - m_w)^2`` with ``m_w`` the window mean (``demean=True``,
    then ``k = T - 1``) or 0 (``k = T``); for independent Gaussian samples of
    inverse variance ``beta``, ``beta Q_w ~ chi-square(k)`` (docs/theory.md §7.2).
    """
    u = check_sample("u", u, min_size=2 * T)
    T = check_int("T", int(T), 2, None)
    w = _windows(u, T, demean)
    return np.sum(w * w, axis=1), (T - 1 if demean else T)


def window_autocorrelation(u, T: int, *, demean: bool = True, max_lag: int | None = None):
    """Autocorrelation ``rho_l`` of the samples at fixed beta, pooled over windows of ``T``.

    Each window is standardised by its own root mean square (so the
    fluctuating beta drops out), the lag products are averaged over windows,
    and the bias of the window mean is removed: for a window of ``T`` samples
    the demeaned estimate is ``(1 - l/T)(rho_l - tau/T)/(1 - tau/T)`` with
    ``tau = 1 + 2 sum rho_l``, inverted by fixed-point iteration. Lags are kept
    while the estimate exceeds ``4/sqrt(N)`` (N samples; the noise of a pooled
    lag product is ``1/sqrt(N)``), so an uncorrelated series gives ``[1.0]``
    except with probability about 3e-5. Returns ``rho`` with ``rho[0] = 1``.
    """
    u = check_sample("u", u, min_size=2 * T)
    T = check_int("T", int(T), 4, None)
    max_lag = T // 2 if max_lag is None else check_int("max_lag", max_lag, 1, T - 1)
    w = _windows(u, T, demean)
    rms = np.sqrt(np.mean(w * w, axis=1, keepdims=True))
    z = w[rms[:, 0] > 0] / rms[rms[:, 0] > 0]
    n_tot = z.size
    raw = np.array([np.mean(np.sum(z[:, : T - lag] * z[:, lag:], axis=1)) / T
                    for lag in range(1, max_lag + 1)])
    thresh = 4.0 / math.sqrt(n_tot)
    rho = raw.copy()
    tau = 1.0
    for _ in range(5 if demean else 1):
        if demean:
            lags = np.arange(1, max_lag + 1)
            rho = raw * (1.0 - tau / T) * T / (T - lags) + tau / T
        keep = np.cumprod(rho > thresh).astype(bool)
        tau = 1.0 + 2.0 * float(np.sum(rho[keep]))
    return np.concatenate([[1.0], rho[keep]])


def effective_dof(rho, T: int, *, demean: bool = True) -> tuple[float, float]:
    """``(k, c)`` with ``beta Q / c`` approximately chi-square(k) for correlated samples.

    ``Q = x^T A x`` with ``A`` the centring matrix (or the identity) and ``x``
    Gaussian with the Toeplitz correlation ``Sigma`` of ``rho`` over ``1/beta``:
    ``E[beta Q] = tr(A Sigma)``, ``Var[beta Q] = 2 tr((A Sigma)^2)``; matching a
    scaled chi-square (Satterthwaite) gives ``k = tr(A Sigma)^2 / tr((A Sigma)^2)``
    and ``c = tr((A Sigma)^2) / tr(A Sigma)`` (docs/theory.md §7.3). Exact for
    ``rho = [1]``: ``(T - 1, 1)`` or ``(T, 1)``.
    """
    T = check_int("T", int(T), 2, None)
    rho = np.asarray(rho, dtype=np.float64)
    if rho.size == 1:
        return float(T - 1 if demean else T), 1.0
    col = np.zeros(T)
    col[: min(T, rho.size)] = rho[:T]
    idx = np.abs(np.arange(T)[:, None] - np.arange(T)[None, :])
    S = col[idx]
    if demean:
        S = S - S.mean(axis=0, keepdims=True)
        S = S - S.mean(axis=1, keepdims=True)  # C S C (C symmetric, idempotent)
    a1 = float(np.trace(S))
    a2 = float(np.sum(S * S))
    return a1 * a1 / a2, a2 / a1


def _sokal(x, c: float = 5.0) -> tuple[float, int]:
    """``(tau, W)``: integrated autocorrelation time, Sokal's automatic window ``W >= c tau``."""
    x = np.asarray(x, dtype=np.float64) - np.mean(x)
    n = x.size
    f = np.fft.rfft(x, n=2 * n)
    acf = np.fft.irfft(f * np.conj(f))[:n]
    if not acf[0] > 0:  # a constant series: nothing correlated
        return 1.0, 0
    acf = acf / acf[0]
    taus = 2.0 * np.cumsum(acf) - 1.0
    ok = np.arange(n) >= c * taus
    W = int(np.argmax(ok)) if np.any(ok) else n - 1
    return float(max(taus[W], 1.0)), W


def _sokal_tau(x, c: float = 5.0) -> float:
    """Integrated autocorrelation time with Sokal's automatic window (``W >= c tau``)."""
    return _sokal(x, c)[0]


def long_run_tau(x, c: float = 5.0) -> dict:
    """Integrated autocorrelation time of ``x`` for a few independent blocks, and its noise.

    Sokal's windowed estimate ``tau_hat`` (window ``W``) is biased low when the
    series holds few correlation times: every autocovariance estimate is lowered
    by the variance of the sample mean, ``sigma^2 tau / M``, so that
    ``tau_hat ~ tau (1 - (2W + 1)/M) / (1 - tau/M)``; inverted,
    ``tau = tau_hat / (1 - (2W + 1)/M + tau_hat/M)`` (``inf`` where the
    denominator is below 0.05: the series is too short to measure tau). The
    estimate's relative variance is ``2 (2W + 1)/M`` (Madras & Sokal, J. Stat.
    Phys. 50, 109 (1988)), so a long-run variance built from it carries about
    ``nu = M / (2W + 1)`` degrees of freedom (a t law with ``nu`` degrees of
    freedom for a standardised sum, as for a windowed long-run variance with a
    fixed window fraction). Returns ``{"tau", "tau_raw", "window", "nu"}``.
    """
    x = np.asarray(x, dtype=np.float64)
    M = x.size
    t, W = _sokal(x, c)
    den = 1.0 - (2 * W + 1) / M + t / M
    return {"tau": t / den if den >= 0.05 else math.inf, "tau_raw": t, "window": W,
            "nu": M / (2 * W + 1)}


def _chi2_window_terms(Q, k, scale, th):
    """Per-window log-likelihood, score and Hessian of the chi-square window-sum law.

    Parameters ``th = (log n, log beta0)``; closed form (docs/theory.md §7.2):
    with ``h = k/2``, ``m = n/2``, ``y = (Q/c) beta0/n``, ``g = y/(1 + y)``,
    ``d l/d log beta0 = h - (h + m) g`` and
    ``d l/d log n = m [psi(h + m) - psi(m) - log1p(y)] - d l/d log beta0``.
    """
    from scipy.special import gammaln, polygamma, psi

    n, b0 = math.exp(th[0]), math.exp(th[1])
    h, m = 0.5 * k, 0.5 * n
    y = (Q / scale) * b0 / n
    g = y / (1.0 + y)
    g2 = y / (1.0 + y) ** 2
    ll = (gammaln(h + m) - gammaln(h) - gammaln(m) + (h - 1.0) * np.log(y)
          - (h + m) * np.log1p(y) + math.log(b0 / n) - math.log(scale))
    A = m * (psi(h + m) - psi(m) - np.log1p(y))
    sb = h - (h + m) * g
    sa = A - sb
    hbb = -(h + m) * g2
    hab = -m * g + (h + m) * g2
    dA = A + m * m * (polygamma(1, h + m) - polygamma(1, m)) + m * g
    haa = dA - hab
    hess = np.array([[haa.sum(), hab.sum()], [hab.sum(), hbb.sum()]])
    return ll, np.stack([sa, sb], axis=1), hess


def composite_weight(sums, k: float, scale: float = 1.0, *, beta_guess: float | None = None):
    """Weight of the window-sum composite likelihood, from the series itself.

    ``sums``: the window sums of squares ``Q_w`` (:func:`window_sums`).

    At the maximum of the chi-square window-sum likelihood (in ``log n``,
    ``log beta0``), the influence of window ``w`` on ``log n`` is
    ``psi_w = [H^-1 s_w]_n`` (``s_w`` its score, ``H`` the summed negative
    Hessian). If the windows were independent and the model right, the
    variance of the estimate would be ``[H^-1]_nn``; its long-run variance is
    ``M var(psi) tau_int`` (``tau_int`` the integrated autocorrelation time of
    ``psi`` along the series, Sokal's window, corrected for its bias in a short
    series by :func:`long_run_tau` and at most ``M``). The weight is their ratio,
    capped at 1 (docs/theory.md §7.4). Returns a dict with ``weight``,
    ``tau_int`` (in windows), ``tau_raw`` (before the bias correction), ``nu``
    (degrees of freedom of the long-run variance, :func:`long_run_tau`),
    ``n_mle``, ``beta0_mle``, ``sd_log_n`` (the sandwich standard deviation of
    ``log n``).
    """
    from scipy.optimize import minimize

    Q = np.asarray(sums, dtype=np.float64)
    if beta_guess is None:
        beta_guess = float(np.median(k * scale / Q))

    def nll(th):
        ll, s, _ = _chi2_window_terms(Q, k, scale, th)
        return -float(np.mean(ll)), -np.mean(s, axis=0)

    best = None
    for n0 in (1.0, 3.0, 10.0, 30.0):
        res = minimize(nll, np.array([math.log(n0), math.log(beta_guess)]), jac=True,
                       method="BFGS")
        if best is None or res.fun < best.fun:
            best = res
    _, S, Hs = _chi2_window_terms(Q, k, scale, best.x)
    Hinv = np.linalg.inv(-Hs)
    psi_w = S @ Hinv[:, 0]
    lr = long_run_tau(psi_w)
    tau = min(lr["tau"], float(psi_w.size))
    var_lr = psi_w.size * float(np.var(psi_w)) * tau
    weight = float(min(1.0, Hinv[0, 0] / var_lr))
    return {
        "weight": weight,
        "tau_int": tau,
        "tau_raw": lr["tau_raw"],
        "nu": lr["nu"],
        "n_mle": float(np.exp(best.x[0])),
        "beta0_mle": float(np.exp(best.x[1])),
        "sd_log_n": math.sqrt(var_lr),
    }


STRADDLE_NOTE = 0.25
"""A note warns when more than this fraction of the windows is estimated to hold a change
of beta (:func:`straddle_note`)."""


def straddle_fraction(T: int, tau: float) -> tuple[float, float]:
    """``(fraction of windows holding a change of beta, mean holding time in samples)``
    estimated from ``tau`` windows per independent beta (:func:`straddle_note`); ``(1, T)``
    for ``tau <= 1``."""
    tau = float(tau)
    if tau <= 1.0:
        return 1.0, float(T)
    return 2.0 / (tau + 1.0), T / math.log((tau + 1.0) / (tau - 1.0))


def straddle_note(T: int, tau: float) -> str | None:
    """A note when beta changes inside many windows (holding time comparable to the window).

    ``tau``: windows per independent beta (the composite weight's ``tau_int``). For beta
    renewed after exponential holding times of mean ``H`` samples, the beta of windows
    ``l`` apart is the same with probability ``rho^l``, ``rho = exp(-T/H)``, so
    ``tau = (1 + rho)/(1 - rho)``; inverted, the fraction of windows that hold a change of
    beta is ``1 - rho = 2/(tau + 1)`` and ``H = T / log((tau + 1)/(tau - 1))``. Such a
    window mixes two betas, so the fitted law of beta is narrower than the true one and the
    intervals of its shape (n, s) cover less than 95% (docs/series.md, "Holding times
    comparable to the window"). Returns None when the fraction is at most
    :data:`STRADDLE_NOTE`.
    """
    tau = float(tau)
    frac, hold = straddle_fraction(T, tau)
    if tau <= 1.0:
        return (f"the windows of {T} samples look independent (about {tau:.1f} windows per "
                "independent beta): beta changes faster than a window, so the window sums "
                "do not resolve it and the fitted law of beta is narrower than the true "
                "one; the holding time of beta is shorter than a window (give a shorter T, "
                "or the superstatistical description does not apply at this sampling)")
    if frac <= STRADDLE_NOTE:
        return None
    t_new = int(math.floor(0.1 * hold))
    advice = (f"for the shape, give a shorter window, T = {t_new} or less (a tenth of the "
              "holding time), if the series is long enough" if t_new >= 4 else
              "the holding time is too short for windows of 4 samples or more: the "
              "superstatistical description does not apply at this sampling")
    return (f"beta changes inside about {100 * frac:.0f}% of the windows (about {tau:.1f} "
            f"windows per independent beta: a holding time of about {hold:.0f} samples "
            f"against windows of {T}): the fitted law of beta is narrower than the true one "
            "and the intervals of its shape (n, s) cover less than 95%; " + advice)


def _check_T(T):
    """``T`` as an int >= 2 (a one-element list or array is read as its element), or None."""
    if T is None:
        return None
    msg = "T (window length in samples) must be an integer >= 2"
    if isinstance(T, (list, tuple, np.ndarray)):
        arr = np.asarray(T, dtype=object)
        if arr.size != 1:
            raise ValueError(f"{msg}, got {T!r}")
        T = arr.reshape(-1)[0]
    if isinstance(T, (bool, np.bool_)) or not isinstance(T, (int, float, np.integer,
                                                              np.floating)):
        raise ValueError(f"{msg}, got {T!r}")
    if isinstance(T, (float, np.floating)):
        if not math.isfinite(T) or T != math.floor(T):
            raise ValueError(f"{msg}, got {T!r}")
    v = int(T)
    if v < 2:
        raise ValueError(f"{msg}, got {v}")
    return v


def _check_classes(classes):
    if isinstance(classes, str):
        classes = (classes,)
    try:
        classes = tuple(classes)
    except TypeError:
        raise ValueError(f"classes must be names among {list(CLASSES)}, got {classes!r}") from None
    if not classes:
        raise ValueError(f"classes must name at least one of {list(CLASSES)}")
    for c in classes:
        check_choice("classes", c, CLASSES)
    if len(set(classes)) != len(classes):
        raise ValueError(f"classes must not repeat a class, got {list(classes)}")
    if "chi2" not in classes:
        raise ValueError("classes must include 'chi2' (the posterior of n comes from it)")
    return classes


def _check_series(u) -> np.ndarray:
    """The series as a 1-D float64 array, refusing what the analysis cannot use."""
    if isinstance(u, (str, bytes)) or u is None:
        raise ValueError(f"u must be a 1-D array of numbers, got {u!r}")
    arr = np.asarray(u)
    if arr.dtype == object or arr.dtype == np.bool_ or not np.issubdtype(arr.dtype, np.number) \
            or np.iscomplexobj(arr):
        raise ValueError(f"u must be a 1-D array of real numbers, got dtype {arr.dtype}")
    if arr.ndim != 1:
        raise ValueError(f"u must be a 1-D series, got shape {arr.shape} (pass one column)")
    arr = arr.astype(np.float64)
    bad = ~np.isfinite(arr)
    if np.any(bad):
        raise ValueError(
            f"u holds {int(bad.sum())} non-finite value(s) (NaN or inf; the first at index "
            f"{int(np.argmax(bad))}): drop or fill them first (the command line "
            "'superstat series' drops them and says how many)"
        )
    if arr.size < 100:
        raise ValueError(f"u holds {arr.size} value(s): too short, need at least 100")
    if np.all(arr == arr[0]):
        raise ValueError(f"u is constant (every value is {arr[0]!r}): nothing to fit")
    return arr


def _longest_run(u) -> tuple[int, int]:
    """(start, length) of the longest stretch of equal consecutive values."""
    change = np.flatnonzero(np.diff(u) != 0) + 1
    starts = np.concatenate([[0], change])
    ends = np.concatenate([change, [u.size]])
    i = int(np.argmax(ends - starts))
    return int(starts[i]), int(ends[i] - starts[i])


def _refuse_constant_windows(u, Q, T):
    """Refuse windows without variance (to rounding: below 1e-20 of the median window)."""
    if np.all(Q > 1e-20 * np.median(Q)):
        return
    i0, run = _longest_run(u)
    raise ValueError(
        f"u holds a constant stretch ({run} equal values from index {i0}): "
        f"{int(np.sum(Q <= 1e-20 * np.median(Q)))} window(s) of {T} samples have no "
        "variance, so their beta is infinite; remove the stretch (a gap in the recording, "
        "a stuck sensor) or choose a shorter T"
    )


def _rescale(u):
    """``(u / rms, rms)``, computed without overflow or underflow (scale-invariant in n)."""
    m = float(np.max(np.abs(u)))
    v = u / m
    r = float(np.sqrt(np.mean(v * v)))
    return v / r, m * r


def loo_weights(elpd: dict, weight: float) -> dict:
    """LOO weights of the classes: ``w_c ~ exp(weight * (elpd_c - max elpd))``.

    Pseudo-BMA weights (Yao et al., Bayesian Anal. 13, 917 (2018)) of the
    effective windows: the summed LOO log density of correlated windows
    over-counts the information by the inverse composite weight, so it is
    multiplied by the weight (the same magnitude adjustment as the
    likelihood's, docs/theory.md §7.4). The verdict is undecided when the
    largest is below :data:`~superstat.inference.series_result.DECIDE_WEIGHT`
    (0.9: an effective elpd lead of ``log 9 = 2.2`` over a single rival), or when
    the lead fails :func:`lead_tests`.
    """
    names = list(elpd)
    e = np.array([elpd[k] for k in names]) * weight
    p = np.exp(e - e.max())
    p = p / p.sum()
    return {k: float(v) for k, v in zip(names, p, strict=True)}


def _elpd_tables(loo_i: dict):
    """Summed elpd, its se, and the se of each difference to the best (Sokal-corrected)."""
    elpd = {k: float(np.sum(v)) for k, v in loo_i.items()}
    se = {k: float(math.sqrt(v.size * np.var(v) * _sokal_tau(v))) for k, v in loo_i.items()}
    best = max(elpd, key=elpd.get)
    dse = {}
    for k, v in loo_i.items():
        d = loo_i[best] - v
        dse[k] = 0.0 if k == best else float(math.sqrt(d.size * np.var(d) * _sokal_tau(d)))
    return elpd, se, dse, best


def lead_tests(loo_i: dict, best: str, weight: float, alpha: float | None = None) -> dict:
    """Does class ``best`` lead each rival by more than the noise of a few independent betas?

    For rival ``r`` the pointwise LOO differences ``d_i = elpd_i(best) - elpd_i(r)``
    of the ``M`` windows sum to the lead ``D``. Neighbouring windows share a
    beta: ``tau`` windows carry one independent beta, ``tau`` the larger of the
    fit's (``1/weight``, the composite weight, docs/theory.md §7.4) and the
    integrated autocorrelation time of the ``d_i``, both corrected for the bias
    of a short series (:func:`long_run_tau`). ``tau`` is itself estimated from
    the series, with ``nu = M / (2 W + 1)`` degrees of freedom (``W`` Sokal's
    window, at least ``5 tau``): few independent betas, few degrees of freedom.
    Two conditions, each at the one-sided level ``alpha`` (default
    :data:`~superstat.inference.series_result.CHOICE_ALPHA`):

    * the lead in units of its standard error ``se = sqrt(M var(d) tau)``,
      ``z = D / se``, exceeds the ``1 - alpha`` quantile of Student's t with
      ``nu`` degrees of freedom (the sampling noise of the lead);
    * the effective lead ``w_lo D`` is at least ``log 9`` (a LOO weight of 0.9
      against this rival, :func:`loo_weights`), with ``w_lo = (1/tau)
      chi2_nu(alpha) / nu`` the lower confidence bound of the effective weight
      (the noise of ``tau``).

    Returns rival -> dict(lead, se, tau, nu, z, z_needed, w_lo, significant).
    """
    # scipy.special, not scipy.stats (whose import takes about a second on a first call):
    # the t quantile is stdtrit, the chi-square quantile 2 P^-1(nu/2, alpha)
    from scipy.special import gammaincinv, stdtrit

    from superstat.inference.series_result import CHOICE_ALPHA, DECIDE_WEIGHT

    alpha = CHOICE_ALPHA if alpha is None else float(alpha)
    need_lr = math.log(DECIDE_WEIGHT / (1.0 - DECIDE_WEIGHT))
    out = {}
    for r, v in loo_i.items():
        if r == best:
            continue
        d = np.asarray(loo_i[best] - v, np.float64)
        M = d.size
        lr = long_run_tau(d)
        tau = min(max(lr["tau"], 1.0 / weight), float(M))
        W = max(lr["window"], int(math.ceil(5.0 * tau)))
        nu = M / (2 * W + 1)
        lead = float(np.sum(d))
        se = math.sqrt(M * float(np.var(d)) * tau)
        z = lead / se if se > 0 else (math.inf if lead > 0 else 0.0)
        need = float(stdtrit(nu, 1.0 - alpha))
        w_lo = 2.0 * float(gammaincinv(0.5 * nu, alpha)) / nu / tau
        out[r] = {"lead": lead, "se": se, "tau": tau, "nu": nu, "z": z, "z_needed": need,
                  "w_lo": w_lo, "significant": bool(z >= need and w_lo * lead >= need_lr)}
    return out


def analyze_series(
    u,
    *,
    T=None,
    seed: int = 0,
    on_fail: str = "warn",
    demean: bool = True,
    correlation: str = "acf",
    adjust: bool = True,
    weight_noise: bool = True,
    classes=CLASSES,
    method="grid",
    num_samples: int = 1000,
    **fit_kwargs,
):
    """Superstatistics of a series: steps 1-3 of the module docstring.

    Args:
        u: the series (1-D, at least 100 finite values; at equal steps). NaN or
            inf are refused (drop or fill them; ``superstat series`` drops
            them and reports it). A non-zero mean or a trend slower than a
            window is removed by ``demean`` (each window's own mean).
            Outliers are kept: a spike makes its window's beta small, which the
            classes' tails must explain (see docs/series.md).
        T: window length in samples, an integer >= 2 (default: the local-kurtosis
            criterion, step 1).
        demean: subtract each window's mean (``k = T - 1``); False for a series
            known to have zero mean (``k = T``).
        correlation: ``"acf"`` (effective ``k`` and ``c`` from the measured
            autocorrelation), ``"thin"`` (keep every m-th sample, m the ceiling
            of the integrated correlation time, then treat samples as
            independent) or ``"none"``. Windows of fewer than 4 samples are
            treated as independent samples.
        adjust: weight the composite likelihood by :func:`composite_weight`
            (False: windows treated as independent; intervals then too narrow
            when beta is held over several windows).
        weight_noise: integrate the posterior over the noise of the composite weight
            (estimated from the series with ``nu`` degrees of freedom,
            :func:`long_run_tau`): the mixture over ``g ~ chi-square(nu)/nu`` of the
            posteriors of weight ``g`` times the estimate, a Student t of ``nu`` degrees of
            freedom in the Gaussian limit (:mod:`superstat.inference.series_grid`; grid
            route only, a note says when it is not applied). False: the posterior at the
            estimated weight. Not applied when the weight is capped at 1.
        classes: names among ``"chi2"``, ``"inv_chi2"``, ``"lognormal"`` (a single
            name may be given as a string); ``"chi2"`` required (n comes from it).
        method: ``"grid"`` (default: quadrature on a grid for each class, LOO by
            quadrature on the same grid, :mod:`superstat.inference.series_grid`),
            or any method of :func:`superstat.inference.fit` (``"nuts"`` with
            PSIS-LOO from its pointwise log-likelihoods, ``"svi"``, ...).
        num_samples: draws per chain (2 chains).
        fit_kwargs: passed to :func:`superstat.inference.fit` (non-grid methods).

    Returns a :class:`~superstat.inference.series_result.SeriesAnalysis`
    (``.table()``, ``.to_dict()``, ``.plot(outdir)``); its ``notes`` say, among other
    things, when beta is estimated to change inside many windows (:func:`straddle_note`:
    the shape's intervals then cover less than 95%). The series is divided by
    its rms first, so ``beta0`` is in units of ``1/rms^2``. Switches JAX's 64-bit
    mode on if it is off (as :func:`superstat.enable_x64`).
    """
    import time

    from superstat.inference.series_result import DECIDE_WEIGHT, SeriesAnalysis

    t_start = time.perf_counter()
    Tg = _check_T(T)
    check_choice("correlation", correlation, CORRELATION)
    check_choice("on_fail", on_fail, ("warn", "raise", "ignore"))
    classes = _check_classes(classes)
    check_int("seed", seed, 0, None)
    check_int("num_samples", num_samples, 10, None)
    for name_, flag in (("demean", demean), ("adjust", adjust), ("weight_noise", weight_noise)):
        if not isinstance(flag, (bool, np.bool_)):
            raise ValueError(f"{name_} must be True or False, got {flag!r}")
    grid = isinstance(method, str) and method == "grid"
    if grid and fit_kwargs:
        raise ValueError(f"option(s) {sorted(fit_kwargs)} are for fit(); method='grid' takes "
                         "num_samples and seed only")
    if not grid:
        from superstat.inference.methods import resolve_method

        resolve_method(method)
    x = _check_series(u)
    n_values = x.size
    if Tg is not None and x.size // Tg < 20:
        raise ValueError(
            f"T must be in [2, {x.size // 20}] for this series of {x.size} values "
            f"(at least 20 windows), got {Tg}"
        )
    x, rms = _rescale(x)
    notes = []
    if Tg is not None:
        _refuse_constant_windows(x, window_sums(x, Tg, demean=demean)[0], Tg)
        T_val, windows, kappa, source = float(Tg), np.array([]), np.array([]), "given"
        Ti = Tg
    else:
        T_val, windows, kappa = long_time_scale(x)
        source = "kurtosis"
        Ti = max(4, int(round(T_val)))
        if x.size // Ti < 20:
            raise ValueError(
                f"the kurtosis time T = {T_val:.1f} leaves only {x.size // Ti} windows of "
                f"{Ti} samples: need at least 20 (a longer series, or a shorter T given)"
            )
    thin, rho = 1, np.array([1.0])
    if correlation != "none" and Ti >= 4:
        rho = window_autocorrelation(x, Ti, demean=demean)
    elif correlation != "none":
        notes.append(f"windows of {Ti} samples are too short to measure the autocorrelation: "
                     "samples treated as independent")
    if correlation == "thin" and rho.size > 1:
        thin = int(math.ceil(1.0 + 2.0 * float(np.sum(rho[1:]))))
        x = x[::thin]
        Ti = max(4, int(round(Ti / thin)))
        rho = np.array([1.0])
    Q, _ = window_sums(x, Ti, demean=demean)
    _refuse_constant_windows(x, Q, Ti)
    k, c = effective_dof(rho, Ti, demean=demean)
    if Q.size < 20:
        raise ValueError(f"only {Q.size} windows of length {Ti}: need at least 20 for the fits")
    betas = k * c / Q
    guess = float(np.median(betas))
    wdict = composite_weight(Q, k, c, beta_guess=guess) if adjust else None
    factor = wdict["weight"] if adjust else 1.0
    n_start = wdict["n_mle"] if adjust else composite_weight(Q, k, c, beta_guess=guess)["n_mle"]
    if adjust:
        note = straddle_note(Ti, wdict["tau_int"])
        if note:
            notes.append(note)
    weight_dof = None
    if adjust and weight_noise and factor < 1.0:
        weight_dof = float(wdict["nu"])
        if not grid:
            weight_dof = None
            notes.append("the posterior is at the estimated composite weight, not integrated "
                         f"over its noise (about {wdict['nu']:.0f} degrees of freedom; "
                         "method='grid' integrates it): intervals somewhat too narrow")
    if adjust:
        wdict = dict(wdict, integrated=weight_dof is not None)
    out_small = np.sum(betas > 1e3 * np.median(betas)) + np.sum(betas < 1e-3 * np.median(betas))
    if out_small:
        notes.append(f"{int(out_small)} window(s) with a beta over 1000 times from the median "
                     "(outliers or quiet stretches): they are kept")

    import jax

    if not jax.config.read("jax_enable_x64"):
        from superstat._precision import enable_x64

        enable_x64()
    fits, params, loo_i = {}, {}, {}
    if grid:
        from superstat.inference.diagnostics import summarize
        from superstat.inference.series_grid import grid_fit

        failed = []
        for name in classes:
            try:
                g = grid_fit(name, Q, k=k, c=c, weight=factor, beta_guess=guess,
                             n_mle=n_start, seed=seed, num_samples=num_samples,
                             loo=len(classes) > 1, weight_dof=weight_dof)
            except RuntimeError as exc:
                if name == "chi2":
                    raise
                failed.append(name)
                notes.append(f"class {name} left out of the comparison ({exc}); the verdict "
                             "is undecided")
                continue
            fits[name] = g
            params[name] = {kk: v.as_dict() for kk, v in summarize(g.draws).items()}
            if g.loo_i is not None:
                loo_i[name] = g.loo_i
        method_name = "grid"
    else:
        from superstat.inference._arviz import arviz
        from superstat.inference.fit import fit
        from superstat.models.window_sums import (
            chi2_window_sums,
            inv_chi2_window_sums,
            lognormal_window_sums,
        )

        models = {"chi2": chi2_window_sums, "inv_chi2": inv_chi2_window_sums,
                  "lognormal": lognormal_window_sums}
        want_ll = len(classes) > 1 and getattr(method, "name", method) == "nuts"
        for name in classes:
            f = fit(models[name], Q, seed=seed, method=method, num_samples=num_samples,
                    log_likelihood=want_ll, on_fail=on_fail,
                    model_kwargs={"k": float(k), "scale": float(c), "weight": float(factor),
                                  "beta_guess": guess}, **fit_kwargs)
            fits[name] = f
            params[name] = {kk: v.as_dict() for kk, v in f.summary.items()}
            if want_ll:
                loo = arviz().loo(f.idata, pointwise=True)
                loo_i[name] = np.asarray(loo.loo_i).ravel()
        method_name = fits["chi2"].info.get("method", str(method))
    asked = classes
    classes = tuple(c_ for c_ in classes if c_ in fits)
    choice = {}
    if len(loo_i) > 1:
        elpd, elpd_se, dse, best = _elpd_tables(loo_i)
        lw = loo_weights(elpd, factor)
        choice = lead_tests(loo_i, best, factor)
        decided = lw[best] >= DECIDE_WEIGHT and all(v["significant"] for v in choice.values())
        verdict = best if decided and len(loo_i) == len(asked) else "undecided"
    elif loo_i:
        elpd, elpd_se, dse, best = _elpd_tables(loo_i)
        lw, verdict = {best: 1.0}, "undecided"
    else:
        elpd, elpd_se, dse, lw, best, verdict = {}, {}, {}, {}, classes[0], classes[0]
    w_dm = _windows(x, Ti, demean)
    samples = (w_dm * math.sqrt(Ti / k) if demean else w_dm).ravel()
    return SeriesAnalysis(
        T=float(T_val), T_source=source, window=int(Ti), thin=int(thin), dof=float(k),
        scale=float(c), rho=rho, windows=np.asarray(windows), kappa=np.asarray(kappa), sums=Q,
        betas=betas, weight=wdict, method=method_name, classes=classes, params=params,
        n=params["chi2"]["n"], elpd=elpd, elpd_se=elpd_se, dse=dse, loo_weights=lw,
        best=best, verdict=verdict, choice=choice, rms=float(rms), n_values=int(n_values),
        runtime_s=time.perf_counter() - t_start, notes=tuple(notes), fits=fits,
        samples=samples,
    )


def chi2_beta_series(rng, *, n: float, beta0: float, n_windows: int, window: int):
    """Test series with a known beta process: beta ~ chi-square(n, mean beta0),
    redrawn at the renewal times of a Bernoulli process with mean holding time
    ``window`` samples (so blocks are not aligned with any analysis window);
    given beta the samples are iid Gaussian with variance 1/beta.

    Returns (u, betas_per_sample), both of length n_windows * window.
    """
    size = n_windows * window
    lengths = rng.geometric(1.0 / window, size=4 * n_windows + 10)
    starts = np.cumsum(lengths)
    n_blocks = int(np.searchsorted(starts, size)) + 1
    betas = rng.gamma(0.5 * n, 2.0 * beta0 / n, size=n_blocks)
    block = np.searchsorted(starts, np.arange(size), side="right")
    b = betas[block]
    u = rng.standard_normal(size) / np.sqrt(b)
    return u, b
