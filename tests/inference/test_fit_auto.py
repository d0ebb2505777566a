"""fit()'s default, Auto: the method it picks for each model and data size, and what it gives.

The choice is read without running anything: every method's ``run`` is
replaced by one that raises the method object it was called on.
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
from superstat.inference.methods import AUTO_BINNED_MIN_N
from superstat.models import (
    beck_marginal,
    beck_marginal_ensembles,
    lorentzian_sum,
    lorentzian_tail,
)

SMALL, LARGE = 2000, AUTO_BINNED_MIN_N + 1000
RNG = np.random.default_rng(3)


class Chosen(Exception):
    pass


@pytest.fixture
def chosen(monkeypatch):
    def run(self, *a, **k):
        raise Chosen(self)

    for c in (FullNUTS, BinnedNUTS, GaussianSVI, SubsampleHMC, GridQuadrature):
        monkeypatch.setattr(c, "run", run)

    def pick(*args, **kw):
        with pytest.raises(Chosen) as e:
            fit(*args, **kw)
        return e.value.args[0]

    return pick


def _v(n):
    return RNG.standard_t(3.0, n) / np.sqrt(3.0)


def four(v):
    a = [numpyro.sample(f"a{i}", dist.Normal(0.0, 1.0)) for i in range(4)]
    with numpyro.plate("n", v.shape[0]):
        numpyro.sample("v", dist.Normal(a[0] + a[1] + a[2] + a[3], 1.0), obs=v)


def four_observed(v):
    from superstat.models import observe

    a = [numpyro.sample(f"a{i}", dist.Normal(0.0, 1.0)) for i in range(4)]
    observe("v", dist.Normal(a[0] + a[1] + a[2] + a[3], 1.0), v)


four_observed.data_forms = True


def test_the_default_is_auto():
    import inspect

    assert inspect.signature(fit).parameters["method"].default in ("auto", Auto())


def test_auto_rule(chosen):
    nuts = FullNUTS()
    grid_full = GridQuadrature(n_bins=None, fallback=nuts)
    grid_binned = GridQuadrature(n_bins=200, fallback=nuts)
    assert chosen(beck_marginal, _v(SMALL)) == grid_full
    assert chosen(beck_marginal, _v(LARGE)) == grid_binned
    assert chosen(beck_marginal, _v(LARGE), log_likelihood=True) == grid_full
    xt = np.abs(_v(LARGE)) + 1.0
    assert chosen(lorentzian_tail, xt, model_kwargs={"xmin": 1.0}) == grid_full
    assert chosen(four, _v(LARGE)) == nuts  # unknown model: no grid, no binned form
    assert chosen(four_observed, _v(LARGE)) == BinnedNUTS()  # declared binned form
    assert chosen(four_observed, _v(SMALL)) == nuts
    assert chosen(lorentzian_sum, _v(LARGE)) == BinnedNUTS()  # a mixture: no quadrature
    assert chosen(beck_marginal, _v(LARGE), method=Auto(grid=False)) == BinnedNUTS()
    assert chosen(beck_marginal, _v(LARGE), method=Auto(n_bins=64)) == GridQuadrature(
        n_bins=64, fallback=nuts)
    assert chosen(beck_marginal_ensembles, _v(LARGE).reshape(4, -1)) == BinnedNUTS()
    assert chosen(beck_marginal_ensembles, _v(SMALL).reshape(4, -1)) == nuts


def test_the_grid_falls_back_when_it_cannot_hold_the_posterior(monkeypatch):
    """GridError from the quadrature: the fallback runs, and the result says so."""
    from superstat.inference import grid
    from superstat.inference.methods import Run

    def fail(*a, **k):
        raise grid.GridError("mass on the faces")

    def fake_nuts(self, p, key, *, num_chains, num_warmup, num_samples):
        d = np.random.default_rng(0).normal(3.0, 0.1, (num_chains, num_samples))
        return Run({"n": d, "log_scale": d * 0, "beta0": d}, 0, True, {}, [])

    monkeypatch.setattr(grid, "grid_posterior", fail)
    monkeypatch.setattr(FullNUTS, "run", fake_nuts)
    r = fit(beck_marginal, _v(SMALL), num_samples=500, on_fail="ignore")
    assert r.info["method"] == "nuts" and "mass on the faces" in r.info["fallback"]
    assert r.info["settings"] == FullNUTS()
    with pytest.raises(grid.GridError):
        fit(beck_marginal, _v(SMALL), method=GridQuadrature())


def test_grid_pointwise_log_likelihood_is_exact():
    """With the full data the grid gives pointwise log-likelihoods: at every stored draw
    they equal scipy's Student-t log density of each point (exact reference, to 1e-9)."""
    import superstat

    superstat.enable_x64()
    from scipy import stats

    x = _v(300)
    r = fit(beck_marginal, x, log_likelihood=True, num_samples=50, seed=2, on_fail="ignore")
    assert r.info["method"] == "grid" and r.info["settings"].n_bins is None
    ll = r._log_likelihood["v"]
    assert ll.shape == (2, 50, 300)
    n, scale = r.draws("n"), np.exp(r.draws("log_scale"))
    for c, d in ((0, 0), (1, 17), (1, 49)):
        ref = stats.t.logpdf(x, n[c, d], scale=scale[c, d])
        np.testing.assert_allclose(ll[c, d], ref, rtol=0, atol=1e-9)
