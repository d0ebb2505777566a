"""Inference methods as configuration objects: shortcuts, validation, wrong options."""

import numpy as np
import pytest

import superstat
from superstat.inference import Auto, BinnedNUTS, FullNUTS, GaussianSVI, SubsampleHMC, fit
from superstat.inference.methods import resolve_method
from superstat.models import beck_marginal


def test_names_are_shortcuts_for_default_objects():
    assert resolve_method("nuts") == FullNUTS()
    assert resolve_method("binned", n_bins=300) == BinnedNUTS(n_bins=300)
    assert resolve_method("svi", svi_steps=50, svi_lr=0.1) == GaussianSVI(steps=50, lr=0.1)
    assert resolve_method("subsample", subsample_size=64) == SubsampleHMC(size=64)
    assert resolve_method("auto", n_bins=50).n_bins == 50


@pytest.mark.parametrize(
    "method, option",
    [("nuts", {"n_bins": 100}), ("svi", {"target_accept": 0.9}), ("binned", {"subsample_size": 10}),
     ("nuts", {"svi_lr": 0.1})],
)
def test_an_option_of_another_method_is_refused_before_any_work(method, option):
    x = np.random.default_rng(0).standard_t(3, 200)
    with pytest.raises(ValueError,
                       match=f"{next(iter(option))}.*does not belong to method='{method}'"):
        fit(beck_marginal, x, method=method, **option)


def test_options_beside_an_object_are_refused():
    with pytest.raises(ValueError, match="set them on the object"):
        resolve_method(BinnedNUTS(), n_bins=10)


@pytest.mark.parametrize(
    "make, name",
    [(lambda: BinnedNUTS(n_bins=1), "n_bins"),
     (lambda: FullNUTS(target_accept=1.0), "target_accept"),
     (lambda: GaussianSVI(lr=-1.0), "lr"), (lambda: SubsampleHMC(size=0), "size"),
     (lambda: Auto(chain_method="threads"), "chain_method")],
)
def test_fields_are_checked_when_made(make, name):
    with pytest.raises(ValueError, match=name):
        make()


@pytest.mark.slow
def test_object_and_shortcut_give_the_same_posterior():
    superstat.enable_x64()
    x = np.random.default_rng(1).standard_t(3, 2000) / np.sqrt(3.0)
    kw = {"num_samples": 200, "seed": 4, "on_fail": "ignore"}
    a = fit(beck_marginal, x, method="svi", svi_steps=300, svi_lr=0.05, **kw)
    b = fit(beck_marginal, x, method=GaussianSVI(steps=300, lr=0.05), **kw)
    np.testing.assert_array_equal(a.draws("n"), b.draws("n"))
    assert a.info["settings"] == GaussianSVI(steps=300, lr=0.05)
