"""Extremes of the Beck-test inference: each case a right answer or a ValueError before work.

Surfaces: :func:`superstat.inference.beck_analysis` (and its checks
``check_beck_options``, ``check_ensemble_data``, ``ensemble_tail``),
:func:`superstat.inference.ensemble_fit.fit_ensembles`,
:func:`superstat.inference.species.species_beck`, the truncated Lorentzian
tail model (``models.tail``, ``models.ensembles``, the NumPy stage 1) and
:func:`superstat.enable_compilation_cache`.

Refusals: a ValueError whose message names the parameter, raised before any
fit (every fit entry is replaced by a function that fails the test if it is
reached, and each refusal must take well under a second). Right answers: the
tail model's normaliser against closed forms (deterministic), and sigma of
the exact law Eq. (2) recovered at every tail fraction (statistical, stated
false-alarm rate).
"""

import importlib
import math
import time
import types

import numpy as np
import pytest
from scipy import integrate, special, stats

import superstat
from superstat.inference import ensemble_fit, pure_gas, species
from superstat.inference.ensemble_fit import fit_ensembles, per_ensemble_mle
from superstat.inference.pure_gas import ensemble_tail
from superstat.scenes import Impurity, Mixture

NAN = float("nan")
INF = float("inf")


def _eq2(rng, shape):
    """Draws of Eq. (2), ``P(c) = (2/pi)(1 + c^2)^-2``: the Student-t with 3 degrees
    of freedom divided by sqrt(3) (its density is ``(1 + t^2/3)^-2`` up to a constant)."""
    return rng.standard_t(3.0, shape) / math.sqrt(3.0)


RNG = np.random.default_rng(0)
C4 = _eq2(RNG, (4, 600))
B4 = RNG.chisquare(3.0, (4, 600)) / 3.0
C2 = C4[:2]


def _with(a, idx, value):
    a = np.array(a, dtype=np.float64)
    a[idx] = value
    return a


# --------------------------------------------------------------- no fit is reached
@pytest.fixture
def no_fit(monkeypatch):
    """Every fit entry fails the test if it is reached."""

    def reached(*_a, **_k):  # pragma: no cover - must not be reached
        raise AssertionError("a fit was started before the arguments were checked")

    fit_module = importlib.import_module("superstat.inference.fit")

    monkeypatch.setattr(fit_module, "fit", reached)
    monkeypatch.setattr(ensemble_fit, "fit_ensembles", reached)
    monkeypatch.setattr(ensemble_fit, "per_ensemble_mle", reached)
    return reached


def _refused(fn, name, *, also=None):
    t0 = time.perf_counter()
    with pytest.raises(ValueError) as info:
        fn()
    dt = time.perf_counter() - t0
    msg = str(info.value)
    assert name in msg, f"{name!r} not named in: {msg}"
    if also is not None:
        assert also in msg, f"{also!r} not in: {msg}"
    assert dt < 2.0, f"refused only after {dt:.2f} s"
    return msg


# ------------------------------------------------------------------- beck_analysis
BECK_CASES = [
    # (keyword arguments replacing the good call, parameter named, extra text)
    (dict(method="bogus"), "method", None),
    (dict(method=3), "method", None),
    (dict(method="two-stage", c=C2, beta=None), "method", "ensembles"),
    (dict(on_fail="bogus"), "on_fail", None),  # hierarchical path (4 ensembles)
    (dict(on_fail="bogus", c=C2, beta=None), "on_fail", None),  # pooled path
    (dict(on_fail=None), "on_fail", None),
    (dict(seed=-1), "seed", None),
    (dict(seed=1.5), "seed", None),
    (dict(seed="x"), "seed", None),
    (dict(num_samples=0), "num_samples", None),
    (dict(num_samples=-5), "num_samples", None),
    (dict(num_warmup=0), "num_warmup", None),
    (dict(num_chains=1), "num_chains", None),
    (dict(prior="flat"), "prior", None),
    (dict(q=0.0), "q", None),
    (dict(q=1.0), "q", None),
    (dict(q=NAN), "q", None),
    (dict(q=-0.1), "q", None),
    (dict(q="0.1"), "q", None),
    (dict(q=1e-4), "q", "at least 50"),  # 0 or 1 speeds per ensemble in the tail
    (dict(q=0.05), "q", "at least 50"),  # 30 per ensemble: below MIN_TAIL
    (dict(beta=B4[:3]), "beta", "shape"),  # checked before any fit
    (dict(c=C4[:2], beta=B4[:3]), "beta", "shape"),
    (dict(beta=_with(B4, (1, 7), NAN)), "beta", "NaN"),  # not dropped as padding
    (dict(beta=_with(B4, (2, 3), INF)), "beta", "infinite"),
    (dict(beta=-B4), "beta", "> 0"),
    (dict(beta=_with(B4, (0, 0), 0.0)), "beta", "> 0"),
    (dict(c=_with(C4, (0, 5), NAN)), "c", "NaN"),
    (dict(c=_with(C4, (3, 5), INF)), "c", "infinite"),
    (dict(c=_with(C4, (3, 5), -INF)), "c", "infinite"),
    (dict(c=C4[:, :5], beta=None), "c", "per ensemble: too few"),
    (dict(c=C4[:, :99], beta=None), "c", "per ensemble: too few"),
    (dict(c=[[0.1, 0.2, 0.3], [0.1, 0.2]], beta=None), "c", "rectangular"),
    (dict(c=[list(C4[0]), list(C4[1][:-1])], beta=None), "c", "rectangular"),
    (dict(c=C4.ravel(), beta=None), "c", "shape"),
    (dict(c=C4[None], beta=None), "c", "shape"),
    (dict(c=np.zeros((0, 600)), beta=None), "c", None),
    (dict(c=C4.astype(str), beta=None), "c", "real"),
    (dict(c=C4 + 1j, beta=None), "c", "real"),
    (dict(c=_with(C4, (1, slice(0, 400)), 0.0), beta=None), "c", "median"),
]


@pytest.mark.parametrize("i", range(len(BECK_CASES)))
def test_beck_analysis_refuses_before_any_fit(i, no_fit):
    kw, name, also = BECK_CASES[i]
    args = dict(c=C4, beta=B4)
    args.update(kw)
    _refused(lambda: pure_gas.beck_analysis(args.pop("c"), args.pop("beta"), **args), name,
             also=also)


def test_beck_analysis_refusals_name_the_valid_range():
    """The messages state what is allowed, not only what was wrong."""
    msg = _refused(lambda: pure_gas.check_beck_options(8, q=1.0), "q")
    assert "(0, 1)" in msg
    msg = _refused(lambda: pure_gas.beck_analysis(C4, q=1e-4), "q")
    assert "q must be in about [0.125, 1)" in msg  # 1.5 * 50 / 600
    msg = _refused(lambda: pure_gas.check_beck_options(8, seed=-1), "seed")
    assert "[0, 4294967295]" in msg


# ----------------------------------------------------------- the method reaches the fits
class _Stop(Exception):
    pass


def test_svi_is_refused_for_the_hierarchical_fits_before_any_fit(monkeypatch):
    """SVI has no grouped form: with 4 or more ensembles ``method='svi'`` is refused with
    fit's message before any fit runs (every fit is checked first)."""
    fit_module = importlib.import_module("superstat.inference.fit")

    def no_fit(*_a, **_k):  # pragma: no cover - must not be reached
        raise AssertionError("a fit ran before every fit was checked")

    monkeypatch.setattr(fit_module, "fit", no_fit)
    with pytest.raises(ValueError, match="grouped model"):
        pure_gas.beck_analysis(C4, B4, method="svi")


@pytest.mark.parametrize("method", ["nuts", "binned"])
def test_method_reaches_the_hierarchical_fits(monkeypatch, method):
    """With 4 or more ensembles a method of ``fit`` is passed on unchanged to ``fit`` on
    the hierarchical models (it used to be dropped on this path); the two-stage fit is
    not run."""
    fit_module = importlib.import_module("superstat.inference.fit")

    seen = []

    def record(model, data, **kw):
        seen.append((model.__name__, kw["method"], np.shape(data)))
        raise _Stop

    def two_stage(*_a, **_k):  # pragma: no cover - must not be reached
        raise AssertionError("two-stage fit run although a method was named")

    monkeypatch.setattr(fit_module, "fit", record)
    monkeypatch.setattr(ensemble_fit, "fit_ensembles", two_stage)
    with pytest.raises(_Stop):
        pure_gas.beck_analysis(C4, B4, method=method)
    assert seen == [("beck_marginal_ensembles", method, C4.shape)]


def test_method_object_reaches_the_pooled_fits_unchanged(monkeypatch):
    """Below 4 ensembles the pooled models get the method object itself."""
    fit_module = importlib.import_module("superstat.inference.fit")
    from superstat.inference import GridQuadrature

    seen = []
    obj = GridQuadrature()

    def record(model, data, **kw):
        seen.append((model.__name__, kw["method"]))
        if model.__name__ == "lorentzian_tail":
            raise _Stop
        return types.SimpleNamespace(draws=lambda site: np.full(10, 3.0))

    monkeypatch.setattr(fit_module, "fit", record)
    with pytest.raises(_Stop):
        pure_gas.beck_analysis(C2, method=obj)
    assert seen[0] == ("beck_marginal", obj) and seen[0][1] is obj
    assert seen[1][0] == "lorentzian_tail" and seen[1][1] is obj


def test_auto_keeps_the_two_stage_fit(monkeypatch):
    """``method="auto"`` (and ``"two-stage"``) with 4 ensembles: the two-stage fits, no ``fit``."""
    fit_module = importlib.import_module("superstat.inference.fit")

    def reached(*_a, **_k):  # pragma: no cover - must not be reached
        raise AssertionError("fit() called on the two-stage path")

    monkeypatch.setattr(fit_module, "fit", reached)
    for m in ("auto", "two-stage"):
        res = pure_gas.beck_analysis(C4, B4, method=m, num_samples=200, on_fail="ignore")
        assert res.hierarchical and res.fits["n_velocities"].info["two_stage"]


# -------------------------------------------------------------------- fit_ensembles
X_TAIL, XMIN = ensemble_tail(C4, 0.3)
FE_CASES = [
    (dict(kind="gauss"), "kind", ValueError),
    (dict(method="nuts"), "method", ValueError),
    (dict(method="bogus"), "method", ValueError),
    (dict(on_fail="bogus"), "on_fail", ValueError),
    (dict(seed=-1), "seed", ValueError),
    (dict(num_samples=0), "num_samples", ValueError),
    (dict(prior="flat"), "prior", ValueError),
    # not an option of the two-stage fit (it used to be swallowed): Python's own refusal
    (dict(num_warmup=100), "num_warmup", TypeError),
]


@pytest.mark.parametrize("i", range(len(FE_CASES)))
def test_fit_ensembles_refuses_before_stage1(i, monkeypatch):
    kw, name, exc = FE_CASES[i]

    def reached(*_a, **_k):  # pragma: no cover - must not be reached
        raise AssertionError("stage 1 started before the arguments were checked")

    monkeypatch.setattr(ensemble_fit, "per_ensemble_mle", reached)
    args = dict(kind="tail", data=X_TAIL, xmin=XMIN)
    args.update(kw)
    t0 = time.perf_counter()
    with pytest.raises(exc) as info:
        fit_ensembles(args.pop("kind"), args.pop("data"), **args)
    assert name in str(info.value), str(info.value)
    assert time.perf_counter() - t0 < 2.0


def test_non_convergence_says_why():
    """An ensemble whose tail likelihood has no interior maximum: the RuntimeError names
    the ensemble, its point count and what to change."""
    x = np.full((2, 300), np.nan)
    x[0] = 1.5 * np.random.default_rng(1).random(300) ** (-1.0 / 3.0)
    with pytest.raises(RuntimeError, match=r"ensembles \[1\], with \[0\] finite points"):
        fit_ensembles("tail", x, xmin=1.5)


# ---------------------------------------------------------------------- species_beck
def _mixture_run(scene, E=4, N=1600, seed=3):
    rng = np.random.default_rng(seed)
    n1 = int(round(float(scene.p) * N))
    sp = np.r_[np.ones(n1, int), np.full(N - n1, 2)]
    c = _eq2(rng, (E, 1, N))
    S = 3.0 / rng.chisquare(3.0, (E, 1, N))
    return types.SimpleNamespace(scene=scene, velocities=c, S=S, species=sp,
                                 impurity_velocities=None, impurity_S=None)


def _impurity_run(scene, E=4, N=800, n_imp=400, seed=4):
    rng = np.random.default_rng(seed)
    return types.SimpleNamespace(
        scene=scene, velocities=_eq2(rng, (E, 1, N)), S=3.0 / rng.chisquare(3.0, (E, 1, N)),
        species=None, impurity_velocities=_eq2(rng, (E, 1, n_imp)),
        impurity_S=3.0 / rng.chisquare(3.0, (E, 1, n_imp)))


def _plan(scene, names, q=0.1):
    return types.SimpleNamespace(scene=scene, q=q, t=50.0, species={k: {} for k in names})


MIX = Mixture(1.0, 4.0, 0.5, 0.5, 0.5, 0.5)
MIX2 = Mixture(1.0, 2.0, 0.5, 0.5, 0.5, 0.5)
IMP = Impurity(0.5, 0.5, 3.0)
RUN_MIX = _mixture_run(MIX)
PLAN_MIX = _plan(MIX, ("1", "2"))
RUN_IMP = _impurity_run(IMP)
PLAN_IMP = _plan(IMP, ("fluid", "impurity"))
SPECIES_CASES = [
    (dict(method="bogus"), "method"),
    (dict(seed=-1), "seed"),
    (dict(num_samples=0), "num_samples"),
    (dict(prior="flat"), "prior"),
    (dict(plan=_plan(MIX2, ("1", "2"))), "plan"),  # another mixture's theory
    (dict(plan=_plan(Mixture(1.0, 4.0, 0.5, 0.5, 0.5, 0.6), ("1", "2"))), "plan"),
    (dict(plan=PLAN_IMP), "plan"),  # the other scene's plan (was a KeyError)
    (dict(run=RUN_IMP), "plan"),
    (dict(plan=None), "plan"),  # (was an AttributeError)
    (dict(plan="plan"), "plan"),
    (dict(plan=_plan(MIX, ("1",))), "plan"),
    (dict(q=0.3), "q"),  # not the plan's q: its pseudo-true sigma is for q = 0.1
    (dict(q=0.0), "q"),
    (dict(run=_mixture_run(MIX, N=300), plan=PLAN_MIX), "q"),  # 15 tail speeds in species 1
    (dict(run=_impurity_run(IMP, n_imp=40), plan=PLAN_IMP), "c of species impurity"),
    (dict(run=_impurity_run(Impurity(0.5, 0.5, 1e3)), plan=_plan(Impurity(0.5, 0.5, 1e3),
                                                                  ("fluid", "impurity"))),
     "mass_ratio"),
]


@pytest.mark.parametrize("i", range(len(SPECIES_CASES)))
def test_species_beck_refuses_before_any_fit(i, no_fit, monkeypatch):
    monkeypatch.setattr(pure_gas, "beck_analysis", no_fit)
    kw, name = SPECIES_CASES[i]
    args = dict(run=RUN_MIX, plan=PLAN_MIX)
    args.update(kw)
    _refused(lambda: species.species_beck(args.pop("run"), args.pop("plan"), **args), name)


def test_species_beck_checks_every_species_before_the_first_fit(monkeypatch):
    """Bad data in the second species is refused before the first species is fitted."""
    run = _mixture_run(MIX)
    run.S = np.array(run.S)
    run.S[0, 0, -1] = -1.0  # a species-2 particle with S < 0
    calls = []
    monkeypatch.setattr(pure_gas, "beck_analysis", lambda *a, **k: calls.append(1))
    _refused(lambda: species.species_beck(run, PLAN_MIX), "beta of species 2")
    assert not calls


# ----------------------------------------------------------------- compilation cache
def _cache_cases(tmp_path):
    f = tmp_path / "a_file"
    f.write_text("x")
    return [
        (dict(path=str(f)), "path", "file"),
        (dict(path=str(f / "sub")), "path", None),
        (dict(path=""), "path", "non-empty"),
        (dict(path=123), "path", None),
        (dict(path=b"folder"), "path", None),
        (dict(path="/proc"), "path", "written"),  # exists, takes no new file
        (dict(min_compile_seconds=-1), "min_compile_seconds", "[0, inf)"),
        (dict(min_compile_seconds="x"), "min_compile_seconds", None),
        (dict(min_compile_seconds=NAN), "min_compile_seconds", None),
        (dict(min_compile_seconds=True), "min_compile_seconds", None),
    ]


@pytest.mark.parametrize("i", range(10))
def test_compilation_cache_refuses_before_turning_on(i, tmp_path):
    import jax

    import superstat._cache as cache

    kw, name, also = _cache_cases(tmp_path)[i]
    args = dict(path=str(tmp_path / "ok"))
    args.update(kw)
    before = (jax.config.jax_compilation_cache_dir, cache.values_folder())
    _refused(lambda: superstat.enable_compilation_cache(
        args.pop("path"), min_compile_seconds=args.pop("min_compile_seconds", 0.0)), name,
        also=also)
    assert (jax.config.jax_compilation_cache_dir, cache.values_folder()) == before


def test_compilation_cache_accepts_a_new_nested_folder(tmp_path, monkeypatch):
    """A folder that does not exist yet is created and turned on (JAX's settings are
    recorded, not changed, so the rest of the process is not affected)."""
    import superstat._cache as cache

    updates = {}
    fake = types.SimpleNamespace(config=types.SimpleNamespace(
        update=lambda k, v: updates.__setitem__(k, v)))
    monkeypatch.setattr(cache, "jax", fake)
    monkeypatch.setattr(cache, "_VALUES_FOLDER", [None])
    folder = tmp_path / "a" / "b"
    assert superstat.enable_compilation_cache(folder, min_compile_seconds=2) == str(folder)
    assert folder.is_dir() and list(folder.iterdir()) == []  # the probe file is gone
    assert updates["jax_compilation_cache_dir"] == str(folder)
    assert updates["jax_persistent_cache_min_compile_time_secs"] == 2.0
    assert cache.values_folder() == str(folder)


# ------------------------------------------------- the tail model: exact normaliser
def _jit_norm():
    import jax

    from superstat.models.tail import lorentzian_tail_log_norm

    return jax.jit(lorentzian_tail_log_norm, static_argnums=2)


_JIT_NORM = _jit_norm()
NORM_GRID = [(s, th) for s in (0.55, 1.2, 2.0, 5.0, 40.0)
             for th in (1e-6, 0.3, 1.0, 2.5, 30.0, 1e3, 1e6)]  # th = b / xmin^2


def _exact_log_norm(sigma, b, xmin):
    """``log int_xmin^inf (1 + x^2/b)^-sigma dx = log((sqrt(b)/2) B(y; sigma - 1/2, 1/2))``,
    ``y = b / (b + xmin^2)``, by scipy's regularised incomplete beta function."""
    y = b / (b + xmin * xmin)
    a = sigma - 0.5
    return (0.5 * math.log(b) - math.log(2.0) + special.betaln(a, 0.5)
            + math.log(special.betainc(a, 0.5, y)))


@pytest.mark.parametrize("sigma, th", NORM_GRID)
def test_tail_normaliser_is_exact_for_every_b(sigma, th):
    """JAX (the numpyro models) and NumPy (stage 1) normalisers of the truncated
    Lorentzian against the incomplete beta function, for ``b`` from 1e-6 to 1e6
    times ``xmin^2`` (the model used to stop at ``b = xmin^2``): 1e-11 absolute.
    Deterministic."""
    import jax.numpy as jnp

    from superstat.inference._stage1_numpy import tail_log_kappa

    xmin = 0.7
    b = th * xmin * xmin
    ref = _exact_log_norm(sigma, b, xmin)
    got_jax = float(_JIT_NORM(jnp.float64(sigma), jnp.float64(b), xmin))
    kap = tail_log_kappa(np.array([sigma]), np.array([math.log(th)]))[0][0]
    got_np = math.log(xmin) + 0.5 * math.log(th) + kap
    assert got_jax == pytest.approx(ref, abs=1e-11)
    assert got_np == pytest.approx(ref, abs=1e-11)


@pytest.mark.parametrize("sigma, b, xmin", [(2.0, 1.0, 0.3), (0.7, 3.0, 0.5), (3.0, 50.0, 2.0)])
def test_tail_normaliser_matches_quadrature_beyond_the_old_bound(sigma, b, xmin):
    """b > xmin^2 against adaptive quadrature (deterministic)."""
    ref = math.log(integrate.quad(lambda x: (1 + x * x / b) ** -sigma, xmin, np.inf,
                                  epsabs=0.0, epsrel=1e-12, limit=400)[0])
    assert float(_JIT_NORM(sigma, b, xmin)) == pytest.approx(ref, abs=1e-10)


@pytest.mark.parametrize("xmin", [0.01, 0.3, 0.7188, 1.0, 1.36, 3.4])
def test_lorentzian_tail_is_the_exact_law_of_eq2_at_every_threshold(xmin):
    """``LorentzianTail(2, 1, xmin)`` is the conditional law of |c| > xmin under Eq. (2),
    ``S(x) = 1 - (2/pi)(atan x + x/(1 + x^2))``, also below xmin = 1 (tail fraction
    above 0.18), where the model used to need ``b <= xmin^2``. Deterministic, 1e-10."""
    import jax.numpy as jnp

    from superstat.models.tail import LorentzianTail

    xs = xmin + np.linspace(1e-3, 40.0, 200)
    surv = 1.0 - (2.0 / np.pi) * (np.arctan(xmin) + xmin / (1.0 + xmin**2))
    exact = np.log(4.0 / np.pi) - 2.0 * np.log1p(xs**2) - np.log(surv)
    got = np.asarray(LorentzianTail(2.0, 1.0, xmin).log_prob(jnp.asarray(xs)))
    np.testing.assert_allclose(got, exact, rtol=0, atol=1e-10)


def test_tail_normaliser_gradient_is_finite_and_matches_stage1():
    """JAX's gradient of the normaliser in ``(sigma, log b)`` on both sides of the series
    switch (y = 0.97) equals the NumPy stage 1's analytic one (1e-9 relative); no NaN
    from the branch that is not used."""
    import jax
    import jax.numpy as jnp

    from superstat.inference._stage1_numpy import tail_log_kappa
    from superstat.models.tail import lorentzian_tail_log_norm

    xmin = 0.8
    f = jax.jit(jax.grad(
        lambda p: lorentzian_tail_log_norm(p[0], xmin * xmin * jnp.exp(p[1]), xmin)))
    for sigma in (0.6, 2.0, 9.0):
        for th2 in (-12.0, 0.0, math.log(0.97 / 0.03) - 1e-3, math.log(0.97 / 0.03) + 1e-3, 14.0):
            g = np.asarray(f(jnp.array([sigma, th2])))
            _, ks, kt, *_ = tail_log_kappa(np.array([sigma]), np.array([th2]))
            ref = np.array([ks[0], 0.5 + kt[0]])
            assert np.all(np.isfinite(g))
            np.testing.assert_allclose(g, ref, rtol=1e-9, atol=1e-12)


# ------------------------------------ the tail model: no threshold bias, every q
Q_RATE = 1e-4
Q_FRACTIONS = (0.1, 0.3, 0.5)


@pytest.mark.parametrize("q", Q_FRACTIONS)
def test_sigma_of_eq2_has_no_threshold_bias(q):
    """Exact draws of Eq. (2) (Student-t(3)/sqrt(3), 16 independent ensembles of
    20000): the per-ensemble maximum-likelihood sigma of the truncated Lorentzian
    above the q-quantile, q = 0.1, 0.3, 0.5, is unbiased for sigma = 2. One-sample
    Student-t test on the 16 estimates of log(sigma - 1/2) against log(3/2) (they are
    independent, and at 2000-10000 points each their law is Gaussian to O(1/K));
    two-sided, per q at Q_RATE / 3, so 1e-4 over the three. A fit with b bounded by
    xmin^2 (xmin = 0.72 and 0.44 at q = 0.3, 0.5, against b = 1) is biased low at
    those q and fails this test."""
    rng = np.random.default_rng(20 + int(q * 10))
    c = _eq2(rng, (16, 20000))
    x, xmin = ensemble_tail(c, q)
    est = per_ensemble_mle("tail", x, xmin=xmin)
    assert est.converged.all()
    y = est.y
    t = (y.mean() - math.log(1.5)) / (y.std(ddof=1) / math.sqrt(y.size))
    bound = stats.t.isf(Q_RATE / 3 / 2, y.size - 1)
    assert abs(t) < bound, (q, xmin, np.exp(y) + 0.5, t, bound)
    b = xmin * xmin * np.exp(est.theta[:, 1])
    if q >= 0.3:
        assert np.median(b) > xmin * xmin  # the optimum lies beyond the old bound


def test_tail_fraction_near_one_is_a_right_answer():
    """q = 0.99 (xmin = 0.008: b / xmin^2 = 1.6e4, the complement form of the
    normaliser) on 8 x 5000 draws of Eq. (2): the two-stage sigma covers 2 within
    3.9 posterior sd (two-sided 1e-4)."""
    rng = np.random.default_rng(5)
    c = _eq2(rng, (8, 5000))
    res = pure_gas.beck_analysis(c, q=0.99, num_samples=500)
    s = res.summary("sigma_tail")
    assert res.xmin < 0.02
    assert abs(s.mean - 2.0) < 3.9 * s.sd, s
