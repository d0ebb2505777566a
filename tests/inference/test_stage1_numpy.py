"""Stage 1 of the two-stage fit in NumPy against the JAX solver it replaces.

Deterministic comparisons (fixed seeds, float64): the same negative
log-likelihood, gradient and Hessian as JAX's automatic derivatives of the
numpyro densities, and the same per-ensemble estimates, standard errors and
convergence flags, with no XLA compilation.
"""

import math

import numpy as np
import pytest

from superstat.inference import _stage1_numpy as s1
from superstat.inference.ensemble_fit import KINDS, _neg_loglik, per_ensemble_mle
from superstat.inference.pure_gas import ensemble_tail
from superstat.models.observations import ensemble_histograms


def _draws(kind, seed, E, N):
    """Data of the kind as the main job fits it: Student-t(3) velocities with a
    scale per ensemble; chi-square(3) beta with a mean per ensemble; the tail
    (q = 0.1) of the velocities after per-ensemble median scaling."""
    rng = np.random.default_rng(seed)
    scale = np.exp(rng.normal(0.0, 0.2, (E, 1)))
    if kind == "chi2":
        return rng.chisquare(3.0, (E, N)) / 3.0 * scale, None
    v = rng.standard_t(3.0, (E, N)) / math.sqrt(3.0) * scale
    if kind == "student_t":
        return v, None
    return ensemble_tail(v, 0.1)


def _jax_fgh(kind):
    """JAX's value, gradient and Hessian of ``_neg_loglik(kind, coord)``, jitted."""
    import jax

    f = _neg_loglik(kind, None if kind == "tail" else "arctan")
    return jax.jit(lambda th, *d: (f(th, *d), jax.grad(f)(th, *d), jax.hessian(f)(th, *d)))


def _rel(a, b):
    return np.max(np.abs(np.asarray(a) - np.asarray(b))) / np.max(np.abs(np.asarray(b)))


@pytest.mark.parametrize("kind", KINDS)
def test_likelihood_and_derivatives_match_jax(kind):
    """At random parameter points around the optimum: the value to 1e-10, the
    gradient and the Hessian to 1e-7 (relative to the largest entry)."""
    import jax.numpy as jnp

    x, xmin = _draws(kind, 11, 3, 4000)
    rng = np.random.default_rng(12)
    if kind == "tail":
        th = np.array([math.log(1.5), 0.0]) + rng.normal(0.0, 1.0, (5, 3, 2))
        th[0, :, 1] = [-12.0, 9.0, 0.0]  # b near either bound
    else:
        s0 = np.median(np.abs(x)) / 0.74 if kind == "student_t" else np.mean(x)
        centre = [math.log(3.0), math.log(s0)]
        th = np.array(centre) + rng.normal(0.0, 0.5, (5, 3, 2))
        support = "real" if kind == "student_t" else "positive"
        edges, counts, scale, _ = ensemble_histograms(x, support=support)
    jf = _jax_fgh(kind)
    for t in th:
        if kind == "tail":
            f, g, H = s1.tail_nll(t, x, xmin)
        else:
            f, g, H = s1.binned_nll(kind, t, edges, counts, scale)
        assert f.shape == (3,) and g.shape == (3, 2) and H.shape == (3, 2, 2)
        for e in range(3):
            if kind == "tail":
                d = (jnp.asarray(x[e]), xmin)
            else:
                d = (jnp.asarray(edges), jnp.asarray(counts[e]), jnp.asarray(scale[e]))
            fj, gj, Hj = (np.asarray(a) for a in jf(jnp.asarray(t[e]), *d))
            assert abs(f[e] / fj - 1.0) < 1e-10, (t[e], f[e], fj)
            assert _rel(g[e], gj) < 1e-7, (t[e], g[e], gj)
            assert _rel(H[e], Hj) < 1e-7, (t[e], H[e], Hj)
            assert np.array_equal(H[e], H[e].T)


def _assert_same_estimates(a, b):
    assert np.array_equal(a.converged, b.converged), (a.converged, b.converged)
    ok = a.converged
    assert np.all(np.abs(a.y[ok] - b.y[ok]) < 1e-6), (a.y, b.y)
    assert np.all(np.abs(a.se[ok] / b.se[ok] - 1.0) < 1e-5), (a.se, b.se)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("E, N", [pytest.param(8, 10000, marks=pytest.mark.slow), (4, 2000)])
def test_estimates_match_jax_solver(kind, E, N):
    """The default (NumPy) stage 1 and the JAX solver on the same data, 3 seeds:
    the same converged flags (all true here), log-scale estimates within 1e-6,
    standard errors within 1e-5 relative."""
    for seed in (1, 2, 3):
        x, xmin = _draws(kind, seed, E, N)
        a = per_ensemble_mle(kind, x, xmin=xmin)
        b = per_ensemble_mle(kind, x, xmin=xmin, backend="jax")
        assert a.converged.all()
        _assert_same_estimates(a, b)
        assert isinstance(a.y, np.ndarray) and a.theta.shape == (E, 2)


def test_tail_edge_cases_match_jax_solver():
    """Tail ensembles whose fits are awkward: a pure power law (b -> 0, its
    lower bound), six points, a Lorentzian wider than the threshold
    (b = 27 > xmin^2 = 2.25), and no point at all (not converged). Both
    solvers give the same converged flags and, where converged, estimates."""
    rng = np.random.default_rng(7)
    xmin, K = 1.5, 400

    def above(draw, k):
        out = np.empty(0)
        while out.size < k:
            d = draw(20000)
            out = np.concatenate([out, d[d > xmin]])
        return out[:k]

    x = np.full((4, K), np.nan)
    x[0] = xmin * rng.random(K) ** (-1.0 / 3.0)
    x[1, :6] = above(lambda m: np.abs(rng.standard_t(3.0, m)) / math.sqrt(3.0), 6)
    x[2] = above(lambda m: 3.0 * np.abs(rng.standard_t(3.0, m)), K)
    a = per_ensemble_mle("tail", x, xmin=xmin)
    b = per_ensemble_mle("tail", x, xmin=xmin, backend="jax")
    assert a.converged.tolist() == [True, True, True, False]
    _assert_same_estimates(a, b)
    assert a.theta[0, 1] < -10  # b -> 0
    assert a.theta[2, 1] > 0  # b > xmin^2: an interior optimum, b is not bounded by xmin^2
    assert np.isnan(a.y[3]) and np.isnan(b.y[3])


def test_numpy_stage1_compiles_nothing():
    """No XLA compilation in the default stage 1 (the JAX solver compiles one
    program per likelihood and shape)."""
    from jax import monitoring

    events = []

    def listener(name, _duration, **_kw):
        events.append(name)

    monitoring.register_event_duration_secs_listener(listener)
    try:
        for kind in KINDS:
            x, xmin = _draws(kind, 5, 3, 1500)
            assert per_ensemble_mle(kind, x, xmin=xmin).converged.all()
    finally:
        unregister = getattr(monitoring, "_unregister_event_duration_listener_by_callback", None)
        if unregister is not None:
            unregister(listener)
    assert not [e for e in events if "backend_compile" in e], events


def test_newton_step_is_the_jax_rule():
    """The closed-form 2 x 2 shifted, damped step against the LAPACK formulas
    of the JAX solver, on definite, indefinite and near-singular Hessians."""
    rng = np.random.default_rng(3)
    A = rng.normal(size=(200, 2, 2))
    H = A + np.swapaxes(A, 1, 2)
    H[:50] = A[:50] @ np.swapaxes(A[:50], 1, 2)
    H[50:60] = np.array([[1.0, 1.0], [1.0, 1.0 + 1e-9]]) * 1e3
    g = rng.normal(size=(200, 2)) * 10.0 ** rng.uniform(-3, 3, (200, 1))
    step = s1._newton_step(g, H)
    w = np.linalg.eigvalsh(H)
    lam = np.maximum(0.0, -w[:, 0]) * 1.01 + 1e-9 * np.abs(np.trace(H, axis1=1, axis2=2))
    ref = np.linalg.solve(H + lam[:, None, None] * np.eye(2), g[..., None])[..., 0]
    ref = ref * np.minimum(1.0, 1.0 / np.max(np.abs(ref), axis=1))[:, None]
    assert np.max(np.abs(step - ref) / (np.abs(ref) + 1e-12)) < 1e-6


def test_bad_backend():
    with pytest.raises(ValueError, match="backend"):
        per_ensemble_mle("student_t", np.ones((2, 10)) + np.arange(10), backend="torch")
