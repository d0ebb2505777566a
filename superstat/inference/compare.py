"""Model comparison by PSIS-LOO (arviz ``az.compare``), and prior sensitivity.

Used for chi-square against inverse-chi-square against log-normal
superstatistics (fits to beta samples), and Student-t against Gaussian (fits
to velocities). Each fit must have been run with ``log_likelihood=True``.
"""

from __future__ import annotations

from superstat.inference._arviz import arviz

__all__ = ["compare_models", "prior_sensitivity"]


def compare_models(fits: dict, *, ic: str = "loo"):
    """Rank fits (name -> Fit) by expected log predictive density.

    Returns ``(table, best)``: arviz's comparison DataFrame (columns include
    ``elpd_loo`` (or ``elpd_waic``), ``se``, ``dse``, ``weight``) and the name
    of the best model.
    """
    if len(fits) < 2:
        raise ValueError("compare_models needs at least two fits")
    for k, f in fits.items():
        if "log_likelihood" not in f.idata.groups():
            raise ValueError(
                f"fit {k!r} has no log_likelihood group: run fit(..., log_likelihood=True)"
            )
    table = arviz().compare({k: f.idata for k, f in fits.items()}, ic=ic)
    return table, str(table.index[0])


def prior_sensitivity(model, data, *, priors=("gamma", "pc"), param: str = "n", **fit_kwargs):
    """Fit ``model`` under each named prior for n; report how far the answer moves.

    Returns a dict prior -> {"mean", "hdi95", "sd"} plus ``"shift_in_sd"``: the
    largest difference of posterior means over the smallest posterior sd.
    """
    from superstat.inference.fit import fit

    out = {}
    base_kw = dict(fit_kwargs.pop("model_kwargs", {}) or {})
    for p in priors:
        r = fit(model, data, model_kwargs={**base_kw, "prior": p}, **fit_kwargs)
        s = r.summary[param]
        out[p] = {"mean": s.mean, "sd": s.sd, "hdi95": list(s.hdi95), "ok": r.ok}
    means = [v["mean"] for v in out.values()]
    sds = [v["sd"] for v in out.values()]
    out["shift_in_sd"] = float((max(means) - min(means)) / max(min(sds), 1e-300))
    return out
