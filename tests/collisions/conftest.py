"""Statistics shared by the collision tests, as fixtures.

Every statistical check here compares a measured value with its exact
expectation in units of its Monte Carlo standard error, at a two-sided
false-alarm rate of ``ALPHA = 1e-5`` per check.
"""

import numpy as np
import pytest
from scipy import stats

ALPHA = 1e-5
T_LONG = 1e4


@pytest.fixture
def t_bound():
    """``t_bound(m)``: the Student-t quantile for m members (m - 1 degrees of freedom)."""

    def t_bound(m):
        return stats.t.ppf(1 - ALPHA / 2, m - 1)

    return t_bound


@pytest.fixture
def z_score():
    """``z_score(samples, expected)``: the mean's distance from ``expected`` in standard errors."""

    def z_score(samples, expected):
        samples = np.asarray(samples)
        return (samples.mean() - expected) / (samples.std(ddof=1) / np.sqrt(len(samples)))

    return z_score


@pytest.fixture
def mixture_matrix():
    """``mixture_matrix(m1, m2, p, r11, r22, r12)``: the matrix A of dT/dt = A T for the
    species temperatures of a binary mixture (docs/theory.md §3.2), exact at infinite N."""

    def mixture_matrix(m1, m2, p, r11, r22, r12):
        g12 = (1 + r12) * m2 / (m1 + m2)
        g21 = (1 + r12) * m1 / (m1 + m2)
        a11 = p * (1 - r11**2) / 2 + (1 - p) * g12 * (2 - g12)
        a12 = (1 - p) * g12**2 * m1 / m2
        a22 = (1 - p) * (1 - r22**2) / 2 + p * g21 * (2 - g21)
        a21 = p * g21**2 * m2 / m1
        return np.array([[-a11, a12], [a21, -a22]])

    return mixture_matrix


@pytest.fixture
def z_max():
    """The normal quantile of a two-sided false alarm ``ALPHA``: 4.42."""
    return stats.norm.ppf(1 - ALPHA / 2)


@pytest.fixture
def long_stops():
    """Stops of a long run: t = 0 to 1e4 collisions per particle, every 50 units of t
    (t = 1e3 is a stop).

    200 intervals give :func:`cooling_martingale_z` the power of 1000 (a run of 1001
    stops costs more at every stop; the run is the same: the renormalisation points do not
    depend on the stops, so the 201-stop run is bit for bit the 1001-stop run read at
    every fifth stop). Power: a per-unit cooling factor off by a relative ``eps`` gives
    ``E[Y_i] = (1 + eps)^u_i ~ 1 + u_i eps`` over an interval of ``u_i`` units, so the
    statistic's mean moves by ``delta = eps U / (sqrt(M) sd(Y))`` (U the run's units, M
    intervals). The log-temperature increments add up over an interval (martingale
    differences), so ``sd(Y)`` grows like ``sqrt(u) = sqrt(U/M)`` and delta does not
    depend on M. Measured over 8 seeds of the tests' runs (r = 0, float64; mean +- its
    standard error over the seeds): delta/eps = 1900 +- 140 at M = 200 against
    2010 +- 75 at M = 1000 (batch, f = 0.5, N = 256), 3310 +- 240 against 3480 +- 140
    (N = 1024), 2.35e5 +- 0.20e5 against 2.27e5 +- 0.12e5 (exact, N = 512): the same
    within the seed-to-seed error, so the threshold 4.42 keeps its power."""
    return np.linspace(0.0, T_LONG, 201)


@pytest.fixture
def cooling_martingale_z():
    """``cooling_martingale_z(run, r)``: z-score of the per-interval cooling factors of one
    long run against their exact mean.

    With zero momentum, every batch step multiplies the conditional mean of the
    sample temperature by exactly ``1 - K (1 - r^2)/(N - 1)`` (every exact-scheme
    collision by ``1 - (1 - r^2)/(N - 1)``). So between successive stops the
    ratio ``Y_i = T(t_(i+1)) / T(t_i) / factor^(units)`` has ``E[Y_i | past] = 1``:
    the ``Y_i - 1`` are martingale differences (uncorrelated, bounded at r = 0),
    and their mean over the intervals of the run (200 with ``long_stops``), in units of
    its standard error, is asymptotically N(0, 1) (martingale central limit theorem; the
    test is two-sided, so the skewness term of the studentised mean, O(1/sqrt(M)) in each
    tail with opposite signs, cancels in the rate). This
    tests the whole 10^4 collisions per particle at finite N, exactly, where
    ``log T(t)`` itself has no closed-form mean (E[log T] < log E[T]).
    """

    def cooling_martingale_z(run, r):
        cfg = run.config
        n = cfg.n_particles
        units = np.round(np.asarray(run.times, np.float64) * cfg.units_per_t)
        k = cfg.n_pairs if cfg.method == "batch" else 1
        log_f = np.log1p(-k * (1 - r * r) / (n - 1))
        lt = np.asarray(run.log_temperature[0], np.float64)
        y = np.exp(np.diff(lt) - np.diff(units) * log_f)
        return (y.mean() - 1) / (y.std(ddof=1) / np.sqrt(y.size))

    return cooling_martingale_z


@pytest.fixture
def pair_coefficients():
    """``pair_coefficients(scene, n)``: the seed Eq. (1) gains ``(g_ab, g_ba)`` of an ordered
    pair of rows ``(a, b)``, written out independently of the package (the sequential
    reference applies them one event at a time)."""
    from superstat.scenes import Mixture, PureGas

    def coefficients(scene, n):
        if isinstance(scene, PureGas):
            e = (1 + scene.r) / 2
            return lambda a, b: (e, e)
        if isinstance(scene, Mixture):
            n1 = round(scene.p * n)
            m = lambda i: scene.m1 if i < n1 else scene.m2  # noqa: E731
            s = lambda i: 1 if i < n1 else 2  # noqa: E731
            r = {(1, 1): scene.r11, (2, 2): scene.r22, (1, 2): scene.r12, (2, 1): scene.r12}

            def g(a, b):
                rr = r[(s(a), s(b))]
                return (1 + rr) * m(b) / (m(a) + m(b)), (1 + rr) * m(a) / (m(a) + m(b))

            return g
        gi = (1 + scene.r0) / (1 + scene.mass_ratio)
        e = (1 + scene.r) / 2
        return lambda a, b: (gi, 0.0) if a >= n else (e, e)

    return coefficients


@pytest.fixture
def compiled_loop_scenes():
    """Name -> ``(scene, n_impurities)``: one scene of each kind for the compiled loops' tests."""
    from superstat.scenes import Impurity, Mixture, PureGas

    return {
        "pure": (PureGas(r=0.3), 0),
        "mixture": (Mixture(m1=5.0, m2=1.0, p=0.4, r11=0.9, r22=0.2, r12=0.6), 0),
        "impurity": (Impurity(r=0.3, r0=0.7, mass_ratio=4.0), 3),
    }


@pytest.fixture
def renormalise_reference():
    """``renormalise(c, s, scene, n) -> (c, s, dlog_v0)``: a NumPy copy of
    superstat.collisions.state.renormalise (fluid rows 0..n-1), written apart."""
    from superstat.scenes import Mixture

    def renormalise(c, s, scene, n):
        if isinstance(scene, Mixture):
            n1 = round(scene.p * n)
            m = np.where(np.arange(n) < n1, scene.m1, scene.m2)
        else:
            m = np.ones(n)
        s1 = np.sum(m * c[:n])
        u = s1 / np.sum(m)
        t = (np.sum(m * c[:n] ** 2) - u * s1) / n
        return (c - u) / np.sqrt(t), s / t, 0.5 * np.log(t)

    return renormalise


@pytest.fixture
def resumed_after_interrupt(tmp_path):
    """``resumed_after_interrupt(module, run)``: ``run(checkpoint=path, resume=flag)``
    interrupted (KeyboardInterrupt) on the third call of ``module.advance_host``,
    then resumed from its checkpoint; returns the resumed run."""

    def resumed_after_interrupt(module, run):
        path = tmp_path / "run.npz"
        real = module.advance_host
        calls = []

        def interrupted(*args):
            calls.append(1)
            if len(calls) == 3:
                raise KeyboardInterrupt
            return real(*args)

        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(module, "advance_host", interrupted)
            with pytest.raises(KeyboardInterrupt):
                run(checkpoint=path, resume=False)
        assert len(calls) == 3
        return run(checkpoint=path, resume=True)

    return resumed_after_interrupt
