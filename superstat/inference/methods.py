"""Inference methods as small configuration objects, one per method.

:func:`superstat.inference.fit` takes ``method=`` either as one of these
objects or as its short name (``"nuts"``, ``"binned"``, ``"svi"``,
``"subsample"``, ``"grid"``, ``"auto"``), which means the object with its defaults. Each
object holds exactly the options its method uses and checks them when it is
made, so an option that belongs to another method cannot be passed silently::

    >>> from superstat.inference.methods import BinnedNUTS
    >>> BinnedNUTS(n_bins=400).n_bins
    400
    >>> BinnedNUTS(n_bins=1)
    Traceback (most recent call last):
    ...
    ValueError: n_bins must be an integer >= 2, got 1

The measured cost and accuracy of each are in ``benchmarks/inference.md``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from superstat._validation import check_choice, check_int, check_positive, check_range

__all__ = [
    "FullNUTS",
    "BinnedNUTS",
    "GaussianSVI",
    "SubsampleHMC",
    "GridQuadrature",
    "Auto",
    "METHOD_NAMES",
    "resolve_method",
    "AUTO_BINNED_MIN_N",
]

AUTO_BINNED_MIN_N = 20_000
"""``Auto`` bins the data from this many points on: the binned posterior equals
the full-data one within a small fraction of its width there
(tests/inference/test_inference_methods.py) and costs O(n_bins) per gradient instead of O(N)."""

_CHAIN_METHODS = ("vectorized", "sequential", "parallel")


def _check_mcmc(obj) -> None:
    check_range("target_accept", obj.target_accept, 0.0, 1.0, lo_open=True, hi_open=True)
    check_choice("chain_method", obj.chain_method, _CHAIN_METHODS)


@dataclass(frozen=True)
class FullNUTS:
    """NUTS on the full data: the exact likelihood, O(N) per gradient.

    ``chain_method``: numpyro's ``"vectorized"`` (both chains in lock-step in
    one process; fastest measured on 2 cores), ``"sequential"`` or ``"parallel"``.
    """

    target_accept: float = 0.8
    chain_method: str = "vectorized"
    name = "nuts"

    def __post_init__(self):
        _check_mcmc(self)


@dataclass(frozen=True)
class BinnedNUTS:
    """NUTS on a histogram likelihood (``models.Binned``).

    O(n_bins) per gradient after one O(N) binning pass.
    """

    n_bins: int = 200
    target_accept: float = 0.8
    chain_method: str = "vectorized"
    name = "binned"

    def __post_init__(self):
        check_int("n_bins", self.n_bins, 2, None)
        _check_mcmc(self)


@dataclass(frozen=True)
class GaussianSVI:
    """Variational inference, multivariate-normal guide in the unconstrained space (no r_hat)."""

    steps: int = 3000
    lr: float = 0.01
    name = "svi"

    def __post_init__(self):
        check_int("steps", self.steps, 1, None)
        check_positive("lr", self.lr)


@dataclass(frozen=True)
class SubsampleHMC:
    """Energy-conserving subsampling HMC (HMCECS) with a Taylor control variate around the MAP.

    ``size`` points per step; the MAP comes from ``svi_steps`` Adam steps at ``svi_lr``.
    """

    size: int = 1000
    svi_steps: int = 3000
    svi_lr: float = 0.01
    target_accept: float = 0.8
    chain_method: str = "sequential"
    name = "subsample"

    def __post_init__(self):
        check_int("size", self.size, 1, None)
        check_int("svi_steps", self.svi_steps, 1, None)
        check_positive("svi_lr", self.svi_lr)
        _check_mcmc(self)


@dataclass(frozen=True)
class GridQuadrature:
    """The posterior on a grid of nodes (:mod:`superstat.inference.grid`): models of <= 3
    parameters.

    Deterministic: the mode and Hessian by Newton's method, then the exact
    (binned, for ``n_bins`` not None and a whole-range model) log posterior on
    ``points`` nodes per axis over ``span`` Laplace sds, widened while the
    grid's faces hold mass; i.i.d. draws from the gridded density. No warm-up,
    no chains to mix; its log evidence is in ``Fit.info["log_evidence"]``.
    ``points=None``: 401, 81, 41 nodes per axis in 1, 2, 3 dimensions.
    """

    n_bins: int | None = 200
    points: int | None = None
    span: float = 7.0
    name = "grid"

    def __post_init__(self):
        if self.n_bins is not None:
            check_int("n_bins", self.n_bins, 2, None)
        if self.points is not None:
            check_int("points", self.points, 3, 2001)
        check_range("span", self.span, 2.0, 50.0)


@dataclass(frozen=True)
class Auto:
    """``BinnedNUTS`` from ``min_n`` points on (whole-range models), ``FullNUTS`` below."""

    n_bins: int = 200
    min_n: int = AUTO_BINNED_MIN_N
    target_accept: float = 0.8
    chain_method: str = "vectorized"
    name = "auto"

    def __post_init__(self):
        check_int("n_bins", self.n_bins, 2, None)
        check_int("min_n", self.min_n, 1, None)
        _check_mcmc(self)

    def choose(self, n_points: int, *, binnable: bool):
        """The concrete method for ``n_points`` data (``binnable``: the model may be binned)."""
        if binnable and n_points >= self.min_n:
            return BinnedNUTS(self.n_bins, self.target_accept, self.chain_method)
        return FullNUTS(self.target_accept, self.chain_method)


_BY_NAME = {
    c.name: c for c in (FullNUTS, BinnedNUTS, GaussianSVI, SubsampleHMC, GridQuadrature, Auto)
}
METHOD_NAMES = tuple(_BY_NAME)

# fit()'s older keyword options -> (the methods that take them, the field's name there)
_LEGACY = {
    "n_bins": (("binned", "grid", "auto"), "n_bins"),
    "subsample_size": (("subsample",), "size"),
    "svi_steps": (("svi", "subsample"), None),
    "svi_lr": (("svi", "subsample"), None),
    "target_accept": (("nuts", "binned", "subsample", "auto"), "target_accept"),
    "chain_method": (("nuts", "binned", "subsample", "auto"), "chain_method"),
}


def _field(name: str, legacy: str) -> str:
    if legacy in ("svi_steps", "svi_lr"):
        return legacy.removeprefix("svi_") if name == "svi" else legacy
    return _LEGACY[legacy][1]


def resolve_method(method, **options):
    """A method object from ``method`` (an object or a name) and keyword options given to ``fit``.

    ``options`` holds only the options the caller gave (None = not given). An
    option that the chosen method does not take raises ``ValueError`` naming
    it and the methods that do; options given with a method object raise too
    (set them on the object).
    """
    given = {k: v for k, v in options.items() if v is not None}
    if isinstance(method, tuple(_BY_NAME.values())):
        if given:
            raise ValueError(
                f"option(s) {sorted(given)} given beside the method object {method!r}; "
                "set them on the object instead"
            )
        return method
    check_choice("method", method, METHOD_NAMES)
    cls = _BY_NAME[method]
    fields = {}
    for k, v in given.items():
        if k not in _LEGACY:
            raise TypeError(f"fit() got an unexpected option {k!r}")
        takers, _ = _LEGACY[k]
        if method not in takers:
            raise ValueError(
                f"option {k}={v!r} does not belong to method={method!r}; it is for {list(takers)}"
            )
        fields[_field(method, k)] = v
    if cls is SubsampleHMC and "chain_method" in fields and fields["chain_method"] == "vectorized":
        fields["chain_method"] = "sequential"  # HMCECS cannot vectorise chains
    return cls(**fields)


def replace(method, **changes):
    """A copy of a method object with some fields changed (``dataclasses.replace``)."""
    return dataclasses.replace(method, **changes)
