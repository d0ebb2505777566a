"""The continuous-time mean-field path (superstat.planning.cf_ode) against exact facts,
against the batch map's f -> 0 limit, and its cost in t.

Deterministic numerics, no sampling. Each tolerance is derived from a stated
accuracy of the discretisation (given per test), not read off a run.
"""

import math

import numpy as np
import pytest

from superstat.planning import cf_ode
from superstat.planning import estimands as es

K = cf_ode._KAPPA


def eq2_excess(kappa):
    k2 = np.where(kappa > 0, kappa * kappa, 1.0)
    return np.where(kappa > 0, ((1 + kappa) * np.exp(-kappa) - np.exp(-0.5 * kappa**2)) / k2,
                    0.0)


@pytest.mark.parametrize("r", [0.0, 0.5, 0.9])
def test_eq2_is_a_fixed_point_to_the_interpolation_order(r):
    """Eq. (2) solves the scaled equation for every r (docs/theory.md §2.3), so the
    discrete right-hand side at Eq. (2) is the discretisation error alone: the
    four-point interpolation (error O(dk^4)) and the fifth-order difference. Halving
    dk must shrink it by at least 2^3 (order >= 3 with a margin for the kink at
    kappa = 0, where the stencils are one-sided), and at the solver's dk = 0.04 it is
    below 1e-6 (Eq. (2)'s excess has |E^(4)| <= 1: (dk^4/24) * 3 = 3e-7). The balanced
    system (the default for one species) removes exactly this value, so Eq. (2) is
    its fixed point to round-off."""
    w, g = cf_ode.pure_gas_channels(r)
    res = {}
    for dk in (0.08, 0.04):
        num = int(round(cf_ode.K_ODE / dk)) + 1
        s = cf_ode._System(w, g, (1.0,), num, dk, balanced=False)
        res[dk] = float(np.max(np.abs(s.rhs(0.0, eq2_excess(s.kappa)))))
        bal = cf_ode._System(w, g, (1.0,), num, dk)
        assert np.max(np.abs(bal.rhs(0.0, eq2_excess(s.kappa)))) < 1e-15
    assert res[0.04] < 1e-6, res
    assert res[0.08] / res[0.04] > 8.0, res


def test_cost_does_not_grow_with_t():
    """Right-hand-side evaluations to t = 1e2, 1e4, 1e6 (coarse grid, dk = 0.16, the
    step control is the same): past the transient the law moves algebraically, so
    the step grows like t and the count like log t at most. The bound: the count at
    t grows by less than the factor log(t)/log(1e2), i.e. 2 at 1e4 and 3 at 1e6."""
    w, g = cf_ode.pure_gas_channels(0.5)
    n = {t: cf_ode.solve(w, g, (1.0,), [t], step=8).nfev for t in (1e2, 1e4, 1e6)}
    assert n[1e4] < 2.0 * n[1e2], n
    assert n[1e6] < 3.0 * n[1e2], n


def test_one_species_in_disguise_is_the_pure_gas():
    """An equal-mass, equal-restitution mixture and an impurity with Q = P are the pure
    gas (docs/theory.md §10.1): their scaled laws equal the one-species solution up
    to the solver's tolerance (rtol 1e-7 of |E| <= 0.2: 2e-8; bound 1e-7)."""
    from superstat.planning.species_cf import channels
    from superstat.scenes import Impurity, Mixture

    w, g = cf_ode.pure_gas_channels(0.5)
    one = cf_ode.solve(w, g, (1.0,), [2.0, 5.0], step=8, balanced=False)
    ch = channels(Mixture(1.0, 1.0, 0.3, 0.5, 0.5, 0.5))
    mix = cf_ode.solve(ch.weight, ch.g, (1.0, 1.0), [2.0, 5.0], step=8)
    ch = channels(Impurity(0.5, 0.5, 1.0))  # Q = (1 - 0.5)/2 = P
    imp = cf_ode.solve(ch.weight, ch.g, (1.0, 1.0), [2.0, 5.0], step=8)
    for i in range(2):
        for sol in (mix, imp):
            for a in range(2):
                assert np.max(np.abs(sol.G(i)[a] - one.G(i)[0])) < 1e-7
    np.testing.assert_allclose(mix.var, 1.0, rtol=1e-12)


def test_variances_follow_the_exact_linear_law():
    """The variances are the closed-form solution of the linear equations (§3.2): at
    late times the ratio is the theory's temperature ratio T1/T2 (to round-off)."""
    from superstat import theory as th
    from superstat.planning.species_cf import channels
    from superstat.scenes import Mixture

    sc = Mixture(1.0, 4.0, 0.5, 0.5, 0.5, 0.5)
    ch = channels(sc)
    s = cf_ode._System(ch.weight, ch.g, (1.0, 0.25), 11, 1.0)
    v = s.var(200.0)
    ratio = (1.0 * v[0]) / (4.0 * v[1])  # T_a = m_a <v_a^2>
    R = float(th.mixture_temperature_ratio(1.0, 4.0, 0.5, 0.5, 0.5, 0.5))
    assert ratio == pytest.approx(R, rel=1e-10)


def _batch_limit(r, t, num):
    """Three-level Richardson limit R3 and the two-level R2 of the batch map on a grid of
    ``num`` points on [0, 40] (the map of superstat.theory.batch_cf_step)."""
    import jax
    import jax.numpy as jnp

    from superstat.theory import batch_cf_step

    with jax.enable_x64(True):
        run = jax.jit(lambda e, n, f: jax.lax.fori_loop(
            0, n, lambda _, x: batch_cf_step(x, 40.0, f, r), e))
        es_ = [np.asarray(run(jnp.zeros(num), int(round(t / h)), h)) for h in (0.02, 0.01, 0.005)]
    k = np.linspace(0.0, 40.0, num)
    g = [np.exp(-0.5 * k * k) + k * k * e for e in es_]
    step = (num - 1) // 2000
    r3 = ((g[0] - 6 * g[1] + 8 * g[2]) / 3)[::step]
    r2 = (2 * g[2] - g[1])[::step]
    return r2, r3


@pytest.mark.slow
@pytest.mark.parametrize("t", [10.0, 160.0])
def test_path_matches_the_batch_maps_limit(t):
    """r = 0.5: the batch map of step h is a first-order method in h for the same
    equation; its three-level Richardson limit R3 (h = 0.02, 0.01, 0.005) has a time
    error of order |R2 - R3|. Its spatial error (Catmull-Rom with the even
    extension across the kink at kappa = 0, first order there) is estimated by
    halving its grid: |R3(dk) - R3(dk/2)|. The ODE's spatial error is second order,
    bounded by (4/3)|G(dk) - G(2 dk)|. The ODE at dk = 0.02 and R3 on the halved
    grid must agree within three times the sum of the three estimates. (At t = 160
    the batch map's own grid error, 1e-3 in n and sigma, dominates: the present
    path, not the ODE, limits the comparison.)"""
    r2, r3 = _batch_limit(0.5, t, 4001)
    _, r3_coarse = _batch_limit(0.5, t, 2001)
    w, g = cf_ode.pure_gas_channels(0.5)
    fine = cf_ode.solve(w, g, (1.0,), [t], step=1).G()[0]
    coarse = cf_ode.solve(w, g, (1.0,), [t], step=2).G()[0]
    tol = 3.0 * (np.max(np.abs(r2 - r3)) + np.max(np.abs(r3 - r3_coarse))
                 + 4.0 / 3.0 * np.max(np.abs(fine - coarse)))
    assert np.max(np.abs(fine - r3)) < tol, (np.max(np.abs(fine - r3)), tol)


@pytest.mark.slow
@pytest.mark.parametrize("r", [0.0, 0.5, 0.9, 0.99, 0.999])
def test_late_law_is_eq2(r):
    """At t = 2e4 / (1 - r^2)^2 (forty times the e-folding time 8/(1 - r^2)^2 of the
    slowest mode, the flatness law of docs/theory.md §2.4) the path has reached
    Eq. (2), the balanced system's exact fixed point, at every r: the distance left
    is below the solver's tolerance scale, 1e-6 in G (rtol 1e-7 of |E| <= 0.2 per
    step, a few hundred steps)."""
    w, g = cf_ode.pure_gas_channels(r)
    G, _ = cf_ode.law(w, g, (1.0,), 2e4 / (1 - r * r) ** 2)
    assert np.max(np.abs(G[0] - (1 + K) * np.exp(-K))) < 1e-6


def _species_batch_limit(scene, t, num):
    from superstat.planning.species_cf import _path, channels

    ch = channels(scene)
    var0 = (1.0, 0.25)
    g = []
    k = np.linspace(0.0, 40.0, num)
    for h in (0.02, 0.01, 0.005):
        e, _ = _path(ch, h, int(round(t / h)), var0, num)
        g.append(np.exp(-0.5 * k * k)[None, :] + (k * k)[None, :] * e)
    step = (num - 1) // 2000
    r3 = ((g[0] - 6 * g[1] + 8 * g[2]) / 3)[:, ::step]
    r2 = (2 * g[2] - g[1])[:, ::step]
    return r2, r3


@pytest.mark.slow
@pytest.mark.parametrize("scene", ["mixture", "impurity"])
def test_species_path_matches_the_batch_maps_limit(scene):
    """Mixture m2/m1 = 4, p = 1/2, r = 0.5, and an impurity of mass ratio 4
    (r = r0 = 0.5, initial variances 1 and 1/4), at t = 10: the species batch map with
    h = 0.02, 0.01, 0.005 (species_cf's discrete map) combined as in the pure-gas test,
    against the ODE, with the same three error estimates."""
    from superstat.planning.species_cf import channels
    from superstat.scenes import Impurity, Mixture

    sc = Mixture(1.0, 4.0, 0.5, 0.5, 0.5, 0.5) if scene == "mixture" else Impurity(0.5, 0.5, 4.0)
    t = 10.0
    r2, r3 = _species_batch_limit(sc, t, 4001)
    _, r3_coarse = _species_batch_limit(sc, t, 2001)
    ch = channels(sc)
    fine = cf_ode.solve(ch.weight, ch.g, (1.0, 0.25), [t], step=1).G()
    coarse = cf_ode.solve(ch.weight, ch.g, (1.0, 0.25), [t], step=2).G()
    tol = 3.0 * (np.max(np.abs(r2 - r3)) + np.max(np.abs(r3 - r3_coarse))
                 + 4.0 / 3.0 * np.max(np.abs(fine - coarse)))
    assert np.max(np.abs(fine - r3)) < tol, (np.max(np.abs(fine - r3)), tol)


def test_log_norm_is_stable_where_the_law_is_near_gaussian():
    """The tail normaliser in logs agrees with direct quadrature (relative 1e-9: both
    are accurate to ~1e-12) from sigma = 3/2 to 1e6, where the former math.log(2F1)
    failed (sigma above about 120)."""
    from scipy import integrate

    for sigma, b, xmin in ((1.5, 0.2, 3.0), (2.0, 1.0, 0.3), (120.0, 50.0, 1.0),
                           (1000.0, 300.0, 1.5), (1e6, 3e5, 1.0)):
        # direct: int_xmin^inf exp(-sigma log(1 + x^2/b) + sigma log(1 + xmin^2/b)) dx
        c0 = sigma * math.log1p(xmin * xmin / b)
        f = lambda x, s=sigma, b=b, c0=c0: math.exp(c0 - s * math.log1p(x * x / b))  # noqa: E731
        scale = b / (2 * sigma * xmin)
        val = integrate.quad(f, xmin, xmin + 60 * scale, limit=400, epsabs=0, epsrel=1e-12)[0]
        if sigma < 50:
            val += integrate.quad(f, xmin + 60 * scale, np.inf, limit=400)[0]
        assert es._log_norm(sigma, b, xmin) == pytest.approx(math.log(val) - c0, rel=1e-9)
    assert es._log_norm(0.5, 1.0, 1.0) == math.inf
