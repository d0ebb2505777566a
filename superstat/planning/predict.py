r"""What a setting is expected to give: bias and noise of the pure-gas observables.

For the pure gas started from Gaussian velocities (the default of
:func:`superstat.collisions.simulate`), the mean-field (``N -> inf``) law at
any time is known exactly through its characteristic function:

* batch scheme, fraction ``f`` per step: ``steps = t / f`` iterations of
  ``G -> (1 - f) G(k/lambda) + f G(pk/lambda) G(qk/lambda)``
  (:func:`superstat.theory.batch_stationary_cf` with ``init="gaussian"``);
* exact continuous-time scheme: the ``f -> 0`` limit of the same map, the
  continuous-time equation of docs/theory.md §2.3, integrated by an implicit
  adaptive solver (:mod:`superstat.planning.cf_ode`, cost growing like ``log t``).

From ``G`` the median of ``|c|`` follows by Gil-Pelaez inversion,
``P(|c| < x) = (2/pi) int_0^inf G(k) sin(k x)/k dk``, which gives the
median-scaled deviation ``d_k`` of :mod:`superstat.planning.measures` with no
sampling. What the finite sample adds is noise, ``se_k = s_k / sqrt(N E)``,
``s_k`` the influence-function standard deviation of the statistic under
Eq. (2), computed here by quadrature; and a bias of order ``1/N`` (measured in
the tests, small against the noise for ``N >= 10^3``).

The tail exponent of the batch scheme's stationary law, ``2 sigma = s + 1``
with ``s`` from :func:`superstat.theory.batch_tail_exponent`, is the scheme's
bias of the fitted ``sigma`` (``sigma = 2`` for Eq. (2)).

Time ``t`` counts collisions per particle.
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import numpy as np
from scipy import integrate

from superstat._validation import check_choice, check_int, check_positive, check_range
from superstat.collisions.schemes import is_discrete
from superstat.planning import batch_path, cf_ode
from superstat.planning.measures import DEFAULT_KS, EQ2_MEDIAN_ABS, scaling_cf

__all__ = [
    "ExpectedAccuracy",
    "mean_field_deviation",
    "noise_per_sample",
    "sigma_bias",
    "expected_accuracy",
    "run_expected_accuracy",
]

_K_MAX = 40.0
_NUM = 2001


class ExpectedAccuracy(NamedTuple):
    """Expected accuracy of a pure-gas run (all dimensionless).

    bias: (n_k,) mean-field deviation ``d_k`` of the median-scaled ecf from
        Eq. (2) at the run's final time (finite time and time step).
    noise: (n_k,) standard error of the measured ``d_k`` from ``N E`` particles.
    cf_distance: ``max_k (|bias_k| + z noise_k)``; with the default ``z = 3``
        each measured ``|d_k|`` stays below it with probability above 99.8%.
    sigma_bias: bias of the stationary tail exponent ``sigma`` of the scheme
        (0 for the exact scheme).
    ks: the ``k`` (in units of the median |c|) the deviations refer to.
    """

    bias: np.ndarray
    noise: np.ndarray
    cf_distance: float
    sigma_bias: float
    ks: tuple


def _median_abs_from_cf(G: np.ndarray) -> float:
    k = np.linspace(0.0, _K_MAX, _NUM)

    def cdf(x):
        with np.errstate(invalid="ignore", divide="ignore"):
            kern = np.where(k > 0, np.sin(k * x) / np.where(k > 0, k, 1.0), x)
        return (2.0 / math.pi) * integrate.trapezoid(G * kern, k)

    lo, hi = 1e-3, 10.0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if cdf(mid) < 0.5:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def _deviation_from_grid(G: np.ndarray, ks) -> np.ndarray:
    k = np.linspace(0.0, _K_MAX, _NUM)
    m = _median_abs_from_cf(G)
    ks = np.asarray(ks, dtype=float)
    return np.interp(ks / m, k, G) - scaling_cf(ks / EQ2_MEDIAN_ABS)


def mean_field_deviation(r, t, *, method="batch", fraction=0.02, ks=DEFAULT_KS) -> np.ndarray:
    """Mean-field deviation ``d_k`` at time ``t`` from a Gaussian start.

    Args:
      r: restitution, ``0 <= r < 1``.
      t: time in collisions per particle, ``> 0``.
      method: ``"batch"`` (fraction ``fraction`` per step) or ``"exact"``.
      ks: ``k`` in units of the median ``|c|``.

    Example::

        >>> d = mean_field_deviation(0.5, 40.0, method="batch", fraction=0.05)
        >>> d.shape
        (3,)
    """
    r = check_range("r", r, 0.0, 1.0, hi_open=True)
    t = check_positive("t", t)
    check_choice("method", method, ("batch", "exact"))
    from superstat.planning.estimands import mean_field_cf

    if cf_ode.uses_discrete_map(method):
        f = check_range("fraction", fraction, 0.0, 1.0, lo_open=True)
        steps = max(1, int(round(t / f)))
        return _deviation_from_grid(batch_path.batch_cf_grid(r, f, steps), ks)
    _, G = mean_field_cf(float(r), float(t), "exact")
    return _deviation_from_grid(G, ks)


@functools.lru_cache(maxsize=16)
def _influence_sd(ks: tuple) -> np.ndarray:
    """Standard deviation of the influence function of ``d_k`` under Eq. (2)."""
    m = EQ2_MEDIAN_ABS
    dens = lambda c: (2.0 / math.pi) / (1.0 + c * c) ** 2  # noqa: E731
    g = 2.0 * dens(m)  # density of |c| at its median
    out = []
    for k in ks:
        w = k / m
        phi = float(scaling_cf(k / m))
        # d/dm E cos(w c) with w = k/m: E[sin(w c) w c / m], an oscillatory integral
        dphi = 2 * integrate.quad(lambda c, w=w: w * c / m * dens(c), 0, np.inf, weight="sin",
                                  wvar=w)[0]

        def sq(c, phi=phi, dphi=dphi, w=w):
            ind = 1.0 if c < m else 0.0
            val = math.cos(w * c) - phi + dphi * (0.5 - ind) / g
            return val * val * dens(c)

        v = integrate.quad(sq, 0, m, limit=200)[0] + integrate.quad(sq, m, 50.0, limit=800)[0]
        # beyond c = 50 the integrand is (cos(w c) - phi - dphi/(2g))^2 dens(c), dens ~ (2/pi) c^-4
        tail_mean = (0.5 + (phi + dphi / (2 * g)) ** 2) * (2.0 / math.pi) / (3 * 50.0**3)
        out.append(math.sqrt(2 * (v + tail_mean)))
    return np.asarray(out)


def noise_per_sample(ks=DEFAULT_KS) -> np.ndarray:
    """``s_k``: the standard error of ``d_k`` from ``n`` independent particles is
    ``s_k/sqrt(n)``."""
    return _influence_sd(tuple(float(k) for k in ks)).copy()


def sigma_bias(r, *, method="batch", fraction=0.02) -> float:
    """Bias of the stationary tail exponent ``sigma`` (``P ~ c^(-2 sigma)``) of the scheme."""
    check_choice("method", method, ("batch", "exact"))
    if not is_discrete(method):
        return 0.0
    import jax

    from superstat.theory import batch_velocity_tail_exponent

    r = check_range("r", r, 0.0, 1.0, hi_open=True)
    f = check_range("fraction", fraction, 0.0, 1.0, lo_open=True)
    with jax.enable_x64(True):
        return float(batch_velocity_tail_exponent(f, r)) / 2.0 - 2.0


def expected_accuracy(
    r, *, n_particles, n_ensembles=1, t, method="batch", fraction=0.02, ks=DEFAULT_KS, z=3.0
) -> ExpectedAccuracy:
    """Expected accuracy of a pure-gas run with these settings (one snapshot at ``t``).

    Example::

        >>> acc = expected_accuracy(0.5, n_particles=2**14, n_ensembles=4, t=40.0)
        >>> acc.cf_distance > 0
        True
    """
    check_int("n_particles", n_particles, 2)
    check_int("n_ensembles", n_ensembles, 1)
    bias = mean_field_deviation(r, t, method=method, fraction=fraction, ks=ks)
    noise = noise_per_sample(ks) / math.sqrt(n_particles * n_ensembles)
    return ExpectedAccuracy(
        bias=bias,
        noise=noise,
        cf_distance=float(np.max(np.abs(bias) + z * noise)),
        sigma_bias=sigma_bias(r, method=method, fraction=fraction),
        ks=tuple(float(k) for k in ks),
    )


def run_expected_accuracy(run, *, ks=DEFAULT_KS, z=3.0) -> ExpectedAccuracy:
    """The accuracy a finished pure-gas :class:`~superstat.collisions.GasRun` should have.

    Reads the run's own settings (scheme, fraction, N, ensembles, final time)
    and returns :func:`expected_accuracy` for them, so a result can be reported
    beside what its settings promise. Only the pure gas from a Gaussian start
    has this exact reference.
    """
    from superstat.scenes import PureGas

    if not isinstance(run.scene, PureGas):
        raise ValueError(
            f"run_expected_accuracy needs a PureGas run, got {type(run.scene).__name__}")
    r = np.asarray(run.scene.r)
    if r.ndim:
        raise ValueError("run_expected_accuracy needs a run of one scene, not a parameter sweep")
    n_ens = int(np.shape(run.log_v0)[0])
    return expected_accuracy(
        float(r),
        n_particles=int(run.n_particles),
        n_ensembles=n_ens,
        t=float(run.times[-1]),
        method=run.method,
        fraction=float(run.fraction) if run.scheme.discrete else 0.02,
        ks=ks,
        z=z,
    )
