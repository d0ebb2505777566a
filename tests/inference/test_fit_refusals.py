"""fit() refuses bad arguments and incompatible combinations before any work.

Every method's ``run`` is replaced by one that fails the test, so a refusal
that came after the work had started (or no refusal at all) shows as an
AssertionError instead of the expected ValueError.
"""

import numpy as np
import numpyro
import numpyro.distributions as dist
import pytest

from superstat.inference import (
    Auto,
    BinnedNUTS,
    FullNUTS,
    GaussianSVI,
    GridQuadrature,
    SubsampleHMC,
    fit,
)
from superstat.inference import methods as M
from superstat.models import (
    beck_marginal,
    beck_marginal_ensembles,
    lorentzian_tail,
    small_beta_power_law,
)

RNG = np.random.default_rng(0)
X = RNG.standard_t(3.0, 400) / np.sqrt(3.0)
XT = np.abs(RNG.standard_t(3.0, 400)) / np.sqrt(3.0)  # speeds: mostly below 5


@pytest.fixture(autouse=True)
def no_work(monkeypatch):
    def run(self, *a, **k):
        raise AssertionError(f"{self!r} started work before refusing")

    for c in (FullNUTS, BinnedNUTS, GaussianSVI, SubsampleHMC, GridQuadrature, Auto):
        monkeypatch.setattr(c, "run", run)


def four(v):
    """A numpyro model with four parameters that reads raw data only."""
    a = [numpyro.sample(f"a{i}", dist.Normal(0.0, 1.0)) for i in range(4)]
    with numpyro.plate("n", v.shape[0]):
        numpyro.sample("v", dist.Normal(a[0] + a[1] + a[2] + a[3], 1.0), obs=v)


def no_latent(v):
    with numpyro.plate("n", v.shape[0]):
        numpyro.sample("v", dist.Normal(0.0, 1.0), obs=v)


def observes_nothing(v):
    numpyro.sample("a", dist.Normal(0.0, 1.0))


CASES = [
    # (what, call, message)
    ("svi with pointwise log-likelihoods",
     lambda: fit(beck_marginal, X, method="svi", log_likelihood=True), "log_likelihood"),
    ("binned with pointwise log-likelihoods",
     lambda: fit(beck_marginal, X, method="binned", log_likelihood=True), "log_likelihood"),
    ("binned grid with pointwise log-likelihoods",
     lambda: fit(beck_marginal, X, method="grid", log_likelihood=True), "log_likelihood"),
    ("subsample with pointwise log-likelihoods",
     lambda: fit(beck_marginal, X, method=SubsampleHMC(size=50), log_likelihood=True),
     "log_likelihood"),
    ("grouped model with pointwise log-likelihoods",
     lambda: fit(beck_marginal_ensembles, X.reshape(4, 100), method="nuts", log_likelihood=True),
     "log_likelihood"),
    ("seed a string", lambda: fit(beck_marginal, X, seed="x"), "seed"),
    ("seed a float", lambda: fit(beck_marginal, X, seed=1.5), "seed"),
    ("seed negative", lambda: fit(beck_marginal, X, seed=-1), "seed"),
    ("seed above 32 bits", lambda: fit(beck_marginal, X, seed=2**32), "seed"),
    ("seed a bool", lambda: fit(beck_marginal, X, seed=True), "seed"),
    ("min_size negative", lambda: fit(beck_marginal, X, min_size=-1), "min_size"),
    ("min_size 0", lambda: fit(beck_marginal, X, min_size=0), "min_size"),
    ("num_samples 0", lambda: fit(beck_marginal, X, num_samples=0), "num_samples"),
    ("num_warmup 0", lambda: fit(beck_marginal, X, num_warmup=0), "num_warmup"),
    ("one chain", lambda: fit(beck_marginal, X, num_chains=1), "num_chains"),
    ("on_fail unknown", lambda: fit(beck_marginal, X, on_fail="bogus"), "on_fail"),
    ("log_likelihood not a bool", lambda: fit(beck_marginal, X, log_likelihood="yes"),
     "log_likelihood"),
    ("ess_factor 0", lambda: fit(beck_marginal, X, ess_factor=0.0), "ess_factor"),
    ("ess_factor with svi", lambda: fit(beck_marginal, X, method="svi", ess_factor=0.5),
     "ess_factor"),
    ("ess_factor with a model that reads raw data",
     lambda: fit(four, X, method="nuts", ess_factor=0.5), "ess_factor"),
    ("dtype unknown", lambda: fit(beck_marginal, X, dtype="int8"), "dtype"),
    ("model_kwargs not a dict", lambda: fit(beck_marginal, X, model_kwargs=[1]), "model_kwargs"),
    ("a numpy function as the model", lambda: fit(np.mean, X), "numpyro model"),
    ("not callable", lambda: fit(3.0, X), "model"),
    ("a model without parameters", lambda: fit(no_latent, X), "no latent"),
    ("a model that observes nothing", lambda: fit(observes_nothing, X), "observes nothing"),
    ("an unknown model option", lambda: fit(beck_marginal, X, model_kwargs={"bogus": 1}),
     "cannot be run"),
    ("2-D data", lambda: fit(beck_marginal, X.reshape(20, 20)), "1-D"),
    ("3-D data", lambda: fit(beck_marginal, X.reshape(4, 10, 10)), "1-D"),
    ("a column of data", lambda: fit(beck_marginal, X[:, None]), "1-D"),
    ("a scalar", lambda: fit(beck_marginal, 1.0), "1-D"),
    ("1-D data for a grouped model", lambda: fit(beck_marginal_ensembles, X), "ensembles"),
    ("a tail model without its threshold", lambda: fit(lorentzian_tail, XT + 1.0), "xmin"),
    ("a tail model with most data below xmin",
     lambda: fit(lorentzian_tail, XT, model_kwargs={"xmin": 5.0}), "below"),
    ("a negative xmin", lambda: fit(lorentzian_tail, XT, model_kwargs={"xmin": -1.0}), "xmin"),
    ("xmin a string", lambda: fit(lorentzian_tail, XT, model_kwargs={"xmin": "a"}), "xmin"),
    ("two xmins", lambda: fit(lorentzian_tail, XT, model_kwargs={"xmin": [0.1, 0.2]}), "xmin"),
    ("data above beta_max",
     lambda: fit(small_beta_power_law, XT + 0.01, model_kwargs={"beta_max": 0.5}), "beta_max"),
    ("binned on a tail model",
     lambda: fit(lorentzian_tail, XT + 1.0, method="binned", model_kwargs={"xmin": 1.0}),
     "tail model"),
    ("binned on a model that reads raw data", lambda: fit(four, X, method="binned"),
     "observe"),
    ("grid on four parameters", lambda: fit(four, X, method=GridQuadrature(n_bins=None)),
     "at most 3"),
    ("grid on a grouped model", lambda: fit(beck_marginal_ensembles, X.reshape(4, 100),
                                            method="grid"), "grouped"),
    ("svi on a grouped model", lambda: fit(beck_marginal_ensembles, X.reshape(4, 100),
                                           method="svi"), "grouped"),
    ("a subsample as large as the data",
     lambda: fit(beck_marginal, X, method=SubsampleHMC(size=400)), "subsample size"),
    ("a subsample of a model that reads raw data",
     lambda: fit(four, X, method=SubsampleHMC(size=50)), "observe"),
    ("an unknown headline site", lambda: fit(beck_marginal, X, headline=("nn",)), "headline"),
    ("a grouped tail model without xmin, binned",
     lambda: fit(beck_marginal_ensembles, X.reshape(4, 100), method=BinnedNUTS(),
                 model_kwargs={"bogus": 1}), "cannot be run"),
]


@pytest.mark.parametrize("what, call, message", CASES, ids=[c[0] for c in CASES])
def test_refused_before_any_work(what, call, message):
    with pytest.raises(ValueError, match=message):
        call()


def test_auto_refuses_what_its_choice_cannot_serve():
    """Auto resolves first, then its choice validates: a grouped model and pointwise terms."""
    with pytest.raises(ValueError, match="log_likelihood"):
        fit(beck_marginal_ensembles, X.reshape(4, 100), log_likelihood=True)


def test_grid_fallback_is_validated_too():
    """A fallback that could not serve the fit is refused before the grid runs."""
    with pytest.raises(ValueError, match="ess_factor"):
        fit(beck_marginal, X, method=GridQuadrature(fallback=GaussianSVI()), ess_factor=0.5)


def test_problem_fields_from_the_probe():
    """The abstract trace counts latent dimensions and pointwise sites (nothing runs)."""
    from superstat.inference.fit import _probe

    p = _probe(beck_marginal, X, {}, False)
    assert p["dims"] == 2 and p["pointwise"] and {"n", "beta0", "log_scale"} <= p["sites"]
    p4 = _probe(four, X, {}, False)
    assert p4["dims"] == 4
    pg = _probe(beck_marginal_ensembles, X.reshape(4, 100), {}, True)
    assert not pg["pointwise"]
    assert M.model_traits(beck_marginal) == (True, True)
    assert M.model_traits(four) == (False, False)


def test_check_fit_refuses_for_a_later_model_before_the_first_fit():
    """A caller that fits several models checks them all first (``check_fit``): a method
    object that the whole-range model accepts and the tail model refuses is refused
    before the first fit runs (every ``run`` fails the test here), with fit's message."""
    from superstat.inference.fit import check_fit

    method = BinnedNUTS()
    assert check_fit(beck_marginal, X, method=method).name == "binned"
    with pytest.raises(ValueError, match="not a tail model"):
        check_fit(lorentzian_tail, XT[XT > 0.5], method=method, model_kwargs={"xmin": 0.5})
    with pytest.raises(ValueError, match="not a tail model"):
        fit(lorentzian_tail, XT[XT > 0.5], method=method, model_kwargs={"xmin": 0.5})
    # grouped: pointwise terms are refused for the hierarchical model, by both
    with pytest.raises(ValueError, match="log_likelihood"):
        check_fit(beck_marginal_ensembles, X.reshape(4, 100), log_likelihood=True)
    with pytest.raises(ValueError, match="unknown option"):
        check_fit(beck_marginal, X, num_chain=2)


def test_beck_analysis_checks_every_fit_before_the_first(monkeypatch):
    """beck_analysis on the pooled path (fewer than MIN_ENSEMBLES ensembles) with a
    method object that the velocity model accepts and the tail model refuses: refused
    with fit's message before any fit runs (``fit`` is replaced by one that fails)."""
    import importlib

    from superstat.inference.pure_gas import beck_analysis

    fit_module = importlib.import_module("superstat.inference.fit")

    def no_fit(*a, **k):
        raise AssertionError("a fit ran before every fit was checked")

    monkeypatch.setattr(fit_module, "fit", no_fit)
    rng = np.random.default_rng(3)
    c = rng.standard_t(3.0, size=(2, 3000)) / np.sqrt(3.0)
    with pytest.raises(ValueError, match="not a tail model"):
        beck_analysis(c, q=0.1, method=BinnedNUTS())
