"""Inference methods as objects: short names, validation of fields, one way to set options."""

import numpy as np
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
from superstat.inference.methods import Method, resolve_method
from superstat.models import beck_marginal


def test_names_are_shortcuts_for_default_objects():
    assert resolve_method("nuts") == FullNUTS()
    assert resolve_method("binned") == BinnedNUTS()
    assert resolve_method("svi") == GaussianSVI()
    assert resolve_method("subsample") == SubsampleHMC()
    assert resolve_method("grid") == GridQuadrature()
    assert resolve_method("auto") == Auto()
    obj = BinnedNUTS(n_bins=300)
    assert resolve_method(obj) is obj


def test_every_method_object_is_exported_and_runs_itself():
    """Each class of the methods module is public in superstat.inference and has its own run."""
    import superstat.inference as inf
    from superstat.inference import methods

    classes = [c for c in vars(methods).values()
               if isinstance(c, type) and issubclass(c, Method) and c is not Method]
    assert {c.__name__ for c in classes} == {"FullNUTS", "BinnedNUTS", "GaussianSVI",
                                              "SubsampleHMC", "GridQuadrature", "Auto"}
    for c in classes:
        assert getattr(inf, c.__name__) is c and c.__name__ in inf.__all__
        assert c.run is not Method.run, c


@pytest.mark.parametrize("option", ["n_bins", "subsample_size", "svi_steps", "svi_lr",
                                    "target_accept", "chain_method"])
def test_the_old_keyword_options_are_gone(option):
    """Options are the fields of the method objects: fit() takes no method keyword."""
    x = np.random.default_rng(0).standard_t(3, 200)
    with pytest.raises(TypeError, match=option):
        fit(beck_marginal, x, method="nuts", **{option: 1})


@pytest.mark.parametrize("bad", ["gibbs", 3, None, FullNUTS])
def test_unknown_methods_are_refused(bad):
    x = np.random.default_rng(0).standard_t(3, 200)
    with pytest.raises(ValueError, match="method"):
        fit(beck_marginal, x, method=bad)


@pytest.mark.parametrize(
    "make, name",
    [(lambda: BinnedNUTS(n_bins=1), "n_bins"),
     (lambda: FullNUTS(target_accept=1.0), "target_accept"),
     (lambda: GaussianSVI(lr=-1.0), "lr"), (lambda: GaussianSVI(steps=0), "steps"),
     (lambda: SubsampleHMC(size=0), "size"),
     (lambda: SubsampleHMC(chain_method="vectorized"), "vectorized"),
     (lambda: Auto(chain_method="threads"), "chain_method"),
     (lambda: Auto(grid="yes"), "grid"), (lambda: Auto(min_n=0), "min_n"),
     (lambda: GridQuadrature(points=2), "points"), (lambda: GridQuadrature(span=1.0), "span"),
     (lambda: GridQuadrature(fallback="nuts"), "fallback"),
     (lambda: GridQuadrature(fallback=Auto()), "fallback")],
)
def test_fields_are_checked_when_made(make, name):
    with pytest.raises(ValueError, match=name):
        make()


@pytest.mark.slow
def test_object_and_shortcut_give_the_same_posterior():
    import superstat

    superstat.enable_x64()
    x = np.random.default_rng(1).standard_t(3, 2000) / np.sqrt(3.0)
    kw = {"num_samples": 200, "seed": 4, "on_fail": "ignore"}
    a = fit(beck_marginal, x, method="svi", **kw)
    b = fit(beck_marginal, x, method=GaussianSVI(), **kw)
    np.testing.assert_array_equal(a.draws("n"), b.draws("n"))
    assert a.info["settings"] == GaussianSVI()
