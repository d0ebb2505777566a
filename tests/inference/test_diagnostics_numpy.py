"""r_hat and bulk ESS in NumPy: the same numbers as arviz, and no arviz import on the way.

``superstat.inference._arviz.rhat`` / ``ess`` implement the rank-normalised
split-R-hat and the bulk ESS of Vehtari et al. (2021) without arviz; here they
are checked against ``az.rhat`` / ``az.ess`` (defaults ``method="rank"`` and
``method="bulk"``) on well-mixed, autocorrelated, non-mixed and heavy-tailed
chains, and a fresh interpreter checks that fitting imports arviz only when
``Fit.idata`` is asked for.
"""

import os
import pickle
import subprocess
import sys
import textwrap
import warnings

import numpy as np
import pytest

from superstat.inference._arviz import _average_ranks, arviz, ess, rhat

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
RTOL = 1e-8


@pytest.fixture(scope="module")
def az():
    return arviz()


def _ar1(rng, shape, rho):
    e = rng.standard_normal(shape)
    x = np.empty(shape)
    x[:, 0] = e[:, 0] / np.sqrt(1.0 - rho**2)
    for t in range(1, shape[1]):
        x[:, t] = rho * x[:, t - 1] + e[:, t]
    return x


def _draws(kind, seed, shape):
    rng = np.random.default_rng(seed)
    if kind == "iid":
        return rng.standard_normal(shape)
    if kind == "ar1":
        return _ar1(rng, shape, 0.9)
    if kind == "means":  # chain m centred on 1.5 m: not mixed
        return rng.standard_normal(shape) + 1.5 * np.arange(shape[0])[:, None]
    if kind == "cauchy":
        return rng.standard_cauchy(shape)
    raise ValueError(kind)


def _agree(ours, ref):
    ref = float(np.asarray(ref))
    if np.isnan(ref):
        return np.isnan(ours)
    return abs(ours - ref) <= RTOL * abs(ref)


SHAPES = [(1, 400), (2, 1000), (3, 333), (4, 250), (2, 51)]


@pytest.mark.parametrize("kind", ["iid", "ar1", "means", "cauchy"])
@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_rhat_and_ess_equal_arviz(az, kind, shape, seed):
    d = _draws(kind, seed, shape)
    r, e = rhat(d), ess(d)
    r_ref, e_ref = az.rhat(d), az.ess(d)
    assert _agree(r, r_ref), (r, float(r_ref))
    assert _agree(e, e_ref), (e, float(e_ref))
    if shape[0] == 1:
        assert np.isnan(r)  # one chain: no r_hat, as arviz
        assert np.isfinite(e)  # but ESS from its two halves
    if kind == "means" and shape[0] >= 2:
        assert r > 1.1
    if kind == "ar1" and shape[1] >= 250:
        assert e < 0.2 * d.size  # tau = (1 + rho) / (1 - rho) = 19
    if kind == "iid" and shape[0] >= 2:
        assert r < 1.05


@pytest.mark.parametrize("shape", [(2, 4), (2, 5), (2, 9), (3, 10), (1, 12), (2, 13)])
def test_short_chains_equal_arviz(az, shape):
    """Where the truncation of the autocorrelation sum starts (chains of 2 to 6 after splitting)."""
    for seed in range(20):
        d = np.random.default_rng(seed).standard_normal(shape)
        assert _agree(rhat(d), az.rhat(d))
        assert _agree(ess(d), az.ess(d))


def test_ties_antithetic_and_constant_equal_arviz(az):
    rng = np.random.default_rng(5)
    ties = np.round(rng.standard_normal((3, 200)))
    anti = -_ar1(rng, (2, 300), 0.7) * (-1.0) ** np.arange(300)  # negative lag-1 correlation
    # rho_1 close to -1: the first pair sum is not positive, the ESS bound S log10 S applies
    alt = (-1.0) ** np.arange(101) * (1.0 + 0.1 * rng.standard_normal((2, 101)))
    const = np.full((2, 101), 3.0)
    for d in (ties, anti, alt, const):
        assert _agree(ess(d), az.ess(d))
    for d in (ties, anti, alt):
        assert _agree(rhat(d), az.rhat(d))
    assert ess(alt) == pytest.approx(200 * np.log10(200), rel=1e-12)
    assert ess(const) == 2 * 2 * 50  # every draw of the split chains counts
    with np.errstate(all="ignore"):
        assert np.isnan(rhat(const))


def test_invalid_input_gives_nan():
    d = np.random.default_rng(0).standard_normal((2, 100))
    assert np.isnan(rhat(d[:, :3])) and np.isnan(ess(d[:, :3]))  # < 4 draws
    assert np.isnan(rhat(d[:1]))  # one chain
    d[1, 7] = np.nan
    assert np.isnan(rhat(d)) and np.isnan(ess(d))
    with pytest.raises(ValueError):
        rhat(np.zeros((2, 10, 3)))


def test_one_dimensional_input_is_one_chain(az):
    x = np.random.default_rng(1).standard_normal(300)
    assert np.isnan(rhat(x))
    assert _agree(ess(x), az.ess(x))
    assert ess(x) == ess(x[None, :])


def test_average_ranks_equal_scipy():
    from scipy import stats

    rng = np.random.default_rng(2)
    x = np.round(rng.standard_normal((4, 250)), 1)  # many ties
    np.testing.assert_array_equal(_average_ranks(x), stats.rankdata(x).reshape(x.shape))
    y = rng.standard_cauchy((2, 99))
    y[0, 3] = np.inf
    y[1, 5] = -np.inf
    np.testing.assert_array_equal(_average_ranks(y), stats.rankdata(y).reshape(y.shape))


def test_fit_from_draws_and_from_idata():
    from superstat.inference import Fit, summarize

    rng = np.random.default_rng(3)
    samples = {"n": rng.standard_normal((2, 50)) + 3.0, "v": rng.standard_normal((2, 50, 3))}
    summ = summarize(samples)
    f = Fit(samples, summ, True, [], {"method": "test"}, attrs={"method": "test"})
    np.testing.assert_array_equal(f.draws("n"), samples["n"])
    f.draws("n")[0, 0] = -1.0  # a copy: the fit keeps its draws
    np.testing.assert_array_equal(f.draws("n"), samples["n"])
    with pytest.raises(KeyError):
        f.draws("nope")
    g = pickle.loads(pickle.dumps(f))
    np.testing.assert_array_equal(g.draws("v"), samples["v"])
    assert g.summary == f.summary and g.ok and g.problems == [] and g.info == f.info
    idata = f.idata
    assert f.idata is idata  # built once
    assert "posterior" in idata.groups()
    np.testing.assert_array_equal(idata.posterior["v"].values, samples["v"])
    assert idata.posterior.attrs["method"] == "test"
    h = Fit(idata, summ, True, [], {})  # an InferenceData is accepted as it was
    assert h.idata is idata
    np.testing.assert_array_equal(h.draws("n"), samples["n"])


CHILD = textwrap.dedent(
    """
    import sys, warnings
    import numpy as np
    warnings.simplefilter("default")
    import superstat
    superstat.enable_x64()
    from superstat.inference import beck_analysis, fit
    from superstat.models import beck_marginal
    rng = np.random.default_rng(0)
    v = rng.standard_t(3.0, 400) / np.sqrt(3.0)
    r = fit(beck_marginal, v, num_warmup=100, num_samples=200, seed=1, on_fail="ignore")
    c = rng.standard_t(3.0, (4, 600)) / np.sqrt(3.0)
    beta = rng.chisquare(3.0, (4, 600)) / 3.0
    res = beck_analysis(c, beta, num_samples=200, on_fail="ignore")
    assert np.isfinite(r.summary["n"].r_hat) and np.isfinite(r.summary["n"].ess)
    assert all(np.isfinite(f.summary["tau"].ess) for f in res.fits.values())
    print("arviz before idata:", "arviz" in sys.modules)
    idata = r.idata
    assert "posterior" in idata.groups()
    np.testing.assert_array_equal(idata.posterior["n"].values, r.draws("n"))
    assert "posterior" in res.fits["n_velocities"].idata.groups()
    print("arviz after idata:", "arviz" in sys.modules)
    """
)


@pytest.mark.slow  # a fresh interpreter importing the package and fitting: about 20 s
def test_fitting_does_not_import_arviz_until_idata(tmp_path):
    env = {**os.environ, "PYTHONPATH": ROOT, "XDG_CACHE_HOME": str(tmp_path)}  # fresh arviz stamp
    p = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True,
                       timeout=600, env=env, cwd=ROOT)
    assert p.returncode == 0, p.stderr[-3000:]
    assert "arviz before idata: False" in p.stdout, p.stdout
    assert "arviz after idata: True" in p.stdout, p.stdout
    assert "ArviZ is undergoing" not in p.stderr, p.stderr[-3000:]  # banner silenced on import


def test_compare_models_on_fits_built_from_draws():
    """``compare_models`` (arviz ``az.compare``) on Fits whose InferenceData,
    log_likelihood group included, is built on demand."""
    from superstat.inference import Fit, compare_models

    rng = np.random.default_rng(6)
    x = rng.standard_normal(200)
    fits = {}
    for name, sd in (("right", 1.0), ("wide", 3.0)):
        mu = rng.normal(np.mean(x), sd / np.sqrt(x.size), (2, 300))
        ll = -0.5 * ((x - mu[..., None]) / sd) ** 2 - np.log(sd * np.sqrt(2 * np.pi))
        fits[name] = Fit({"mu": mu}, {}, True, [], {}, log_likelihood={"obs": ll})
    table, best = compare_models(fits)
    assert best == "right" and list(table.index) == ["right", "wide"]
    assert fits["wide"].idata.log_likelihood["obs"].shape == (2, 300, x.size)
    with pytest.raises(ValueError, match="log_likelihood"):
        compare_models({"a": fits["right"], "b": Fit({"mu": np.zeros((2, 10))}, {}, True, [], {})})


@pytest.mark.slow  # two NUTS compilations: about a minute
def test_compare_models_builds_idata_with_log_likelihood():
    """``log_likelihood=True`` fits keep their pointwise terms for the InferenceData
    built later, which ``compare_models`` (arviz ``az.compare``) ranks."""
    import superstat
    from superstat.inference import compare_models, fit
    from superstat.inference._arviz import arviz
    from superstat.models import beck_marginal

    superstat.enable_x64()
    v = np.random.default_rng(4).standard_t(3.0, 300) / np.sqrt(3.0)
    kw = dict(num_warmup=100, num_samples=100, seed=1, on_fail="ignore", log_likelihood=True)
    fits = {p: fit(beck_marginal, v, model_kwargs={"prior": p}, **kw) for p in ("gamma", "pc")}
    for f in fits.values():
        ll = f.idata.log_likelihood
        assert [ll[k].shape for k in ll.data_vars] == [(2, 100, v.size)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # Pareto-k warnings on 100 draws
        table, best = compare_models(fits)
        loo = {k: float(arviz().loo(f.idata).elpd_loo) for k, f in fits.items()}
    # the ranking is the one az.loo gives each fit on its own (same PSIS estimate:
    # equal to round-off), and ``best`` is its top: fails if the order or the
    # criterion (ic) were mixed up
    assert set(table.index) == set(fits)
    for k in fits:
        assert abs(float(table.loc[k, "elpd_loo"]) - loo[k]) <= 1e-9 * abs(loo[k]), (k, loo)
    assert best == max(loo, key=loo.get) == table.index[0], (best, loo)
