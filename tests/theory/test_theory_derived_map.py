"""The derived map of seed Eq. (13)-(20): facts (a), (b), (c) with stated tolerances."""

import math

import jax
import numpy as np
import pytest
from scipy import stats

from superstat.sampling import derived_map_population_step
from superstat.theory import (
    DerivedMapState,
    LogGrid,
    beck_marginal_logpdf,
    bulk_distance_to_student,
    derived_map_init,
    derived_map_step,
    induced_beta_logpdf,
    k0_marginal_logpdf,
    local_log_slope,
    log_singularity_coefficient,
    median_abs,
    relative_velocity_logpdf,
)

# The module fixture's compiled step is shared: one xdist worker
# runs the module (--dist loadgroup in pyproject.toml).
pytestmark = pytest.mark.xdist_group("theory_derived_map")

GRID = LogGrid()
V = np.asarray(GRID.v)


@pytest.fixture(scope="module")
def step_median():
    return jax.jit(lambda lp: derived_map_step(DerivedMapState(lp), GRID, scale="median"))


def _tail_amp(logp, sigma, v=1e5):
    i = np.searchsorted(V, v)
    return float(logp[i]) + 2 * sigma * math.log(V[i]), i


@pytest.mark.parametrize(
    "sigma,n_iter,tol", [(0.75, 1, 5e-3), (1.0, 3, 1e-3), (2.0, 3, 1e-3), (3.5, 3, 1e-3)]
)
def test_a_power_law_tail_is_preserved(step_median, sigma, n_iter, tol):
    """(a) Eq. (16)-(18): the local slope d log P/d log v stays -2 sigma on [1e4, 1e6], and the
    tail amplitude follows A' = 2 A c^(sigma-1/2) E|Z|^(2 sigma - 1) to 2e-3 (log)."""
    lp = beck_marginal_logpdf(V, 2 * sigma - 1, 1.0)
    i1, i2 = np.searchsorted(V, 1e4), np.searchsorted(V, 1e6)
    for _ in range(n_iter):
        a_old, _ = _tail_amp(lp, sigma)
        st, info = step_median(lp)
        lp = st.logp
        slope = np.asarray(local_log_slope(lp, GRID))[i1:i2]
        assert np.max(np.abs(slope + 2 * sigma)) < tol
        p = 2 * sigma - 1
        pred = (
            math.log(2)
            + a_old
            + (sigma - 0.5) * math.log(float(info.c_beta))
            + p / 2 * math.log(2)
            + math.lgamma((p + 1) / 2)
            - 0.5 * math.log(math.pi)
            - math.log(float(info.norm))
        )
        assert abs(_tail_amp(lp, sigma)[0] - pred) < 2e-3
        assert abs(float(info.norm) - 1) < 1e-3


def test_b_gaussian_maps_to_k0_and_is_not_a_fixed_point():
    """(b) Eq. (19)-(20): N(0,1) -> (a/pi) K0(a v), a = (2c)^-1/2; |log error| < 1e-4 for v < 8."""
    st0 = derived_map_init(lambda v: -0.5 * v * v - 0.5 * math.log(2 * math.pi), GRID)
    lr, p0 = jax.jit(lambda lp: relative_velocity_logpdf(lp, GRID))(st0.logp)
    m = V < 8
    np.testing.assert_allclose(
        np.asarray(lr)[m], (-(V**2) / 4 - 0.5 * math.log(4 * math.pi))[m], atol=1e-4
    )
    assert float(p0) == pytest.approx(1 / math.sqrt(4 * math.pi), rel=1e-10)
    st1, info = jax.jit(lambda s: derived_map_step(s, GRID, scale="fixed", c_beta=0.5))(st0)
    k0 = np.asarray(k0_marginal_logpdf(V, 0.5))  # a = 1 <=> beta0 = 1/2
    assert np.max(np.abs(np.asarray(st1.logp)[m] - k0[m])) < 1e-4
    # not a fixed point: at v = 5 the K0 law exceeds the Gaussian by a factor e^6.6
    i = np.searchsorted(V, 5.0)
    assert float(st1.logp[i]) - (-0.5 * V[i] ** 2 - 0.5 * math.log(2 * math.pi)) > 5.0
    # and the K0 law is not a fixed point either (second iterate differs from K0 at v = 3)
    st2, _ = jax.jit(lambda s: derived_map_step(s, GRID, scale="variance"))(st1)
    assert abs(float(st2.logp[i]) - k0[i]) > 0.1


def test_c_bulk_log_singularity_and_beta_tail(step_median):
    """(c) P(beta) beta^(3/2) -> P_rel(0) c^-1/2 (to 1e-6) and P' ~ P_rel(0) sqrt(2/(pi c)) log(1/v)
    near 0 (coefficient to 1e-4 relative); a Student-t's coefficient is ~0 (< 1e-9)."""
    n = 3.0
    lp = beck_marginal_logpdf(V, n, 3.0)
    assert abs(float(log_singularity_coefficient(lp, GRID))) < 1e-9
    st, info = step_median(lp)
    lr, p0 = relative_velocity_logpdf(lp, GRID)
    log_beta, logpb = induced_beta_logpdf(lr, info.c_beta, GRID)
    j = np.argmin(np.abs(np.asarray(log_beta) - math.log(1e10)))
    got = float(logpb[j]) + 1.5 * float(log_beta[j])
    assert got == pytest.approx(math.log(float(p0)) - 0.5 * math.log(float(info.c_beta)), abs=1e-6)
    coef = float(log_singularity_coefficient(st.logp, GRID))
    pred = float(info.p_rel0) * math.sqrt(2 / (math.pi * float(info.c_beta))) / float(info.norm)
    assert coef == pytest.approx(pred, rel=1e-4)
    # quantify the bulk: L1 distance over |v| < 10 to the Student-t with the same n and median.
    # Deterministic, so tested against its value computed another way: the median-keeping map
    # leaves the median of |v| at the input's, so the reference Student-t is the input itself,
    # and the same L1 integral is evaluated here directly against the input. The two differ
    # only through the grid median's error delta (relative): |d - d_direct| <= delta *
    # int |p + v p'| dv = 0.827 delta for a Student-t(3) scale family, to first order in delta.
    d = float(bulk_distance_to_student(st.logp, n, GRID))
    inside = V <= 10.0
    d_direct = 2 * GRID.h * np.sum(
        np.abs(np.exp(np.asarray(st.logp)) - np.exp(np.asarray(lp)))[inside] * V[inside]
    )
    med_true = stats.t.ppf(0.75, n) / math.sqrt(3.0)  # median |v| of the input (beta0 = 3)
    delta = abs(float(median_abs(st.logp, GRID)) / med_true - 1)
    assert delta < 1e-3  # the map keeps the median (grid interpolation error only)
    assert abs(d - d_direct) <= 0.83 * delta + 1e-12, (d, d_direct, delta)


def test_population_dynamics_matches_grid():
    """Population form v' = sqrt(c)(v_i - v_j) Z from N(0,1): P(|v'| < 0.5) and P(|v'| > 3) vs the
    K0 law (exact here). Binomial |z| < 4.4, false alarm 1e-5 each; fixed seed."""
    key = jax.random.PRNGKey(11)
    N = 400_000
    v = jax.random.normal(key, (N,))
    w = np.abs(np.asarray(derived_map_population_step(jax.random.PRNGKey(12), v, 0.5)))
    l = np.asarray(GRID.l)
    dens = 2 * np.exp(np.asarray(k0_marginal_logpdf(V, 0.5)) + l)
    cdf = (
        np.concatenate([[0], np.cumsum(0.5 * (dens[1:] + dens[:-1]) * GRID.h)])
        + 2 * np.exp(GRID.lo) * 6
    )
    for lo, hi in [(0.0, 0.5), (3.0, 1e8)]:
        pe = np.interp(hi, V, cdf) - (np.interp(lo, V, cdf) if lo > 0 else 0.0)
        ph = np.mean((w >= lo) & (w < hi))
        z = (ph - pe) / math.sqrt(pe * (1 - pe) / N)
        assert abs(z) < 4.4, (lo, hi, ph, pe, z)
