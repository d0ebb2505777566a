"""analyze_series: its typed result, its refusals, its grid route against numpyro's model.

Theory in docs/theory.md §7.2-§7.4 and docs/series.md. Statistical tests use
fixed seeds and state their false-alarm rate.
"""

import json
import math

import jax.numpy as jnp
import numpy as np
import pytest

from superstat.inference import analyze_series, chi2_beta_series
from superstat.inference.series_grid import log_prior, pointwise_loglik, to_model
from superstat.inference.series_result import SeriesAnalysis
from superstat.inference.timeseries import loo_weights

# The module fixture's series analysis is shared: one xdist worker
# runs the module (--dist loadgroup in pyproject.toml).
pytestmark = pytest.mark.xdist_group("series_api")


@pytest.fixture(scope="module")
def small():
    """One small chi-square(3) series (8000 samples) and its analysis, all three classes."""
    u, _ = chi2_beta_series(np.random.default_rng(3), n=3.0, beta0=2.0, n_windows=40,
                            window=200)
    return u, analyze_series(u, T=40, seed=0)


def test_result_is_typed_frozen_and_json(small, tmp_path):
    """The result is a frozen SeriesAnalysis whose table names T, n with its HDI,
    r_hat, ESS, every class, its LOO weight and the verdict; to_dict is JSON; plot
    writes the three figures (deterministic)."""
    _, res = small
    assert isinstance(res, SeriesAnalysis)
    with pytest.raises(AttributeError):
        res.T = 3.0
    t = res.table()
    for word in ("long time T = 40.0", "given", "95% HDI", "r_hat", "ESS", "chi-square",
                 "inverse chi-square", "log-normal", "weight", "verdict"):
        assert word in t, word
    d = json.loads(json.dumps(res.to_dict()))
    assert d["window"] == 40 and d["n_windows"] == 200 and set(d["loo_weights"]) == {
        "chi2", "inv_chi2", "lognormal"}
    assert abs(sum(d["loo_weights"].values()) - 1.0) < 1e-12
    # the verdict is the documented rule applied to the elpd, the weights and the lead tests
    from superstat.inference.series_result import DECIDE_WEIGHT

    best = max(d["elpd"], key=d["elpd"].get)
    assert d["best"] == best
    decided = (d["loo_weights"][best] >= DECIDE_WEIGHT
               and all(c["significant"] for c in res.choice.values()))
    assert d["verdict"] == (best if decided else "undecided"), (d["verdict"], res.choice)
    # n's summary is what the chi-square class's draws say: their mean, and the shortest
    # interval holding 95% of them (at most as wide as arviz's HDI of the same draws)
    import arviz as az

    draws = np.asarray(res.fits["chi2"].draws["n"], np.float64).ravel()
    lo, hi = d["n"]["hdi95"]
    assert d["n"]["mean"] == pytest.approx(draws.mean(), rel=1e-12)
    inside = np.mean((draws >= lo) & (draws <= hi))
    assert 0.95 <= inside <= 0.95 + 2.0 / draws.size, inside
    a_lo, a_hi = az.hdi(draws, hdi_prob=0.95)
    assert hi - lo <= (a_hi - a_lo) * (1 + 1e-12), ((lo, hi), (a_lo, a_hi))
    paths = res.plot(tmp_path / "figs")
    assert [p.rsplit("/", 1)[1] for p in paths] == ["kurtosis.png", "betas.png", "density.png"]
    assert all((tmp_path / "figs" / n).stat().st_size > 1000 for n in
               ("kurtosis.png", "betas.png", "density.png"))


def test_scale_invariance(small):
    """u * 1e200 and u * 1e-200 give the posterior of u itself: the series is divided by
    its rms before anything else, so the window sums are equal to rounding and, with the
    same seed, the draws too (deterministic; agreement 1e-9 relative)."""
    u, res = small
    for f in (1e200, 1e-200):
        r = analyze_series(u * f, T=40, seed=0, classes="chi2")
        np.testing.assert_allclose(r.sums, res.sums, rtol=1e-9)
        assert abs(r.n["mean"] - res.n["mean"]) < 1e-7 * res.n["mean"]
        assert math.isclose(r.rms, res.rms * f, rel_tol=1e-12)


def test_loo_weights_rule():
    """Pseudo-BMA weights on the effective windows: exp(w elpd), normalised (exact)."""
    lw = loo_weights({"a": -100.0, "b": -100.0 - math.log(9.0) / 0.5}, 0.5)
    assert abs(lw["a"] - 0.9) < 1e-12 and abs(lw["b"] - 0.1) < 1e-12


@pytest.mark.parametrize("cls", ["chi2", pytest.param("inv_chi2", marks=pytest.mark.slow),
                                 pytest.param("lognormal", marks=pytest.mark.slow)])
def test_grid_log_density_is_the_models(cls):
    """The grid's log joint (prior with Jacobian + weight x likelihood) equals numpyro's
    log density of the model function in its unconstrained coordinates (1e-9, exact)."""
    import jax
    from numpyro.infer.util import log_density

    from superstat.models import window_sums as ws

    model = {"chi2": ws.chi2_window_sums, "inv_chi2": ws.inv_chi2_window_sums,
             "lognormal": ws.lognormal_window_sums}[cls]
    Q = np.array([3.0, 10.0, 25.0, 7.0, 60.0])
    k, c, w, g = 19.0, 1.3, 0.4, 1.7
    Z = np.array([[0.9, 0.3], [1.7, -0.4]])
    kw = {"k": k, "scale": c, "weight": w, "beta_guess": g}
    ll = pointwise_loglik(cls, to_model(cls, Z), Q, k, c)
    ours = log_prior(cls, to_model(cls, Z), g) + w * ll.sum(axis=1)
    dens = jax.jit(lambda q, p: log_density(model, (q,), kw, p)[0])
    for z, mine in zip(to_model(cls, Z), ours, strict=True):
        if cls == "lognormal":
            params = {"mu": jnp.asarray(z[0]), "s": jnp.asarray(math.exp(z[1]))}
            jac = z[1]
        else:
            params = {"n": jnp.asarray(math.exp(z[0])), "beta0": jnp.asarray(math.exp(z[1]))}
            jac = z[0] + z[1]
        ref = float(dens(jnp.asarray(Q), params)) + jac
        assert abs(mine - ref) < 1e-9 * max(1.0, abs(ref)), (mine, ref)


# ------------------------------------------------------------------ refusals

U = np.random.default_rng(0).standard_normal(4000)


@pytest.mark.parametrize("T", [True, 1, 0, -5, 2.5, float("nan"), float("inf"), "25",
                               [25, 30], [1], np.array([1.0]), object()])
def test_bad_T_is_refused_before_any_work(T):
    with pytest.raises(ValueError, match="T .*integer >= 2"):
        analyze_series(U, T=T)


def test_one_element_T_is_read_as_a_number():
    with pytest.raises(ValueError, match=r"T must be in \[2, 200\]"):
        analyze_series(U, T=[400])
    with pytest.raises(ValueError, match=r"T must be in \[2, 200\]"):
        analyze_series(U, T=np.array([400]))


@pytest.mark.parametrize("u, words", [
    (U.reshape(2, 2000), "1-D series"),
    (U.reshape(2, 20, 100), "1-D series"),
    (U[:50], "too short"),
    (np.ones(4000), "constant"),
    (np.where(np.arange(4000) == 7, np.nan, U), "non-finite.*index 7"),
    (np.where(np.arange(4000) == 9, np.inf, U), "non-finite"),
    ("1 2 3", "1-D array"),
    (np.array(["a"] * 200), "real numbers"),
])
def test_bad_series_is_refused(u, words):
    with pytest.raises(ValueError, match=words):
        analyze_series(u, T=20)


def test_constant_stretch_is_refused():
    u = U.copy()
    u[1000:1100] = 0.25
    with pytest.raises(ValueError, match="constant stretch .*100 equal values from index 1000"):
        analyze_series(u, T=20)


@pytest.mark.parametrize("classes, words", [
    (("chi2", "chi2"), "repeat"),
    ("lognormal", "must include 'chi2'"),
    ("chi", "classes must be one of"),
    ((), "at least one"),
    (("chi2", "gauss"), "classes must be one of"),
])
def test_bad_classes_are_refused(classes, words):
    with pytest.raises(ValueError, match=words):
        analyze_series(U, T=20, classes=classes)


def test_bare_class_string_is_one_name():
    """``classes="chi2"`` means the one class, not the letters c, h, i, 2."""
    u, _ = chi2_beta_series(np.random.default_rng(4), n=3.0, beta0=2.0, n_windows=20,
                            window=200)
    r = analyze_series(u, T=40, classes="chi2")
    assert r.classes == ("chi2",) and r.verdict == "chi2"


def test_grid_refuses_fit_options():
    with pytest.raises(ValueError, match="num_warmup"):
        analyze_series(U, T=20, num_warmup=100)


@pytest.mark.slow
def test_tabulated_density_matches_the_direct_one():
    """Above 2048 windows the quadrature classes interpolate a table in log Q; on 2100
    windows of a chi-square(3) series the interpolated pointwise log densities equal the
    direct ones to 1e-8 (deterministic; the interpolation error is about
    3 h^4 F4 / 128, 1e-10 here)."""
    from superstat.inference import series_grid as sg
    from superstat.inference.timeseries import window_sums

    u, _ = chi2_beta_series(np.random.default_rng(2), n=3.0, beta0=2.0, n_windows=130,
                            window=500)
    Q, k = window_sums(u, 30)
    assert Q.size > 2 * sg.TABLE_POINTS
    ev = sg._Evaluator("inv_chi2", Q, k, 1.0, 0.1, 2.0)
    assert ev.table is not None
    Z = np.array([[0.5, 0.7], [1.5, 0.2], [-0.5, 1.0]])
    direct = pointwise_loglik("inv_chi2", to_model("inv_chi2", Z), Q, k, 1.0)
    assert np.max(np.abs(ev.pointwise(Z) - direct)) < 1e-8
