"""Inference layer: numpyro runs, diagnostics, the Beck test, time-series superstatistics."""

from superstat.inference.compare import compare_models, prior_sensitivity
from superstat.inference.diagnostics import (
    ESS_MIN,
    RHAT_MAX,
    DiagnosticsError,
    DiagnosticsWarning,
    ParamSummary,
    check_diagnostics,
    summarize,
)
from superstat.inference.ensembles import (
    ensemble_ess_factor,
    independent_snapshots,
    quick_n_chi2,
    quick_n_student_t,
)
from superstat.inference.fit import FLOAT32_MAX_N, METHODS, Fit, PrecisionWarning, fit
from superstat.inference.methods import (
    Auto,
    BinnedNUTS,
    FullNUTS,
    GaussianSVI,
    GridQuadrature,
    SubsampleHMC,
)
from superstat.inference.pure_gas import BeckAnalysis, beck_analysis, ensemble_tail
from superstat.inference.series_result import SeriesAnalysis
from superstat.inference.tail import TailData, pareto_conjugate, tail_data, threshold_scan
from superstat.inference.timeseries import (
    analyze_series,
    beta_per_window,
    chi2_beta_series,
    composite_weight,
    effective_dof,
    local_kurtosis,
    long_time_scale,
    window_autocorrelation,
    window_sums,
)
from superstat.inference.verdict import BeckVerdict, beck_verdict, savage_dickey

__all__ = [
    "ESS_MIN",
    "RHAT_MAX",
    "DiagnosticsError",
    "DiagnosticsWarning",
    "ParamSummary",
    "check_diagnostics",
    "summarize",
    "FLOAT32_MAX_N",
    "METHODS",
    "Fit",
    "PrecisionWarning",
    "fit",
    "BeckVerdict",
    "beck_verdict",
    "savage_dickey",
    "compare_models",
    "prior_sensitivity",
    "independent_snapshots",
    "ensemble_ess_factor",
    "quick_n_chi2",
    "quick_n_student_t",
    "TailData",
    "pareto_conjugate",
    "tail_data",
    "threshold_scan",
    "analyze_series",
    "SeriesAnalysis",
    "beta_per_window",
    "chi2_beta_series",
    "local_kurtosis",
    "long_time_scale",
    "window_sums",
    "window_autocorrelation",
    "effective_dof",
    "composite_weight",
    "BeckAnalysis",
    "beck_analysis",
    "ensemble_tail",
    "FullNUTS",
    "BinnedNUTS",
    "GaussianSVI",
    "SubsampleHMC",
    "GridQuadrature",
    "Auto",
]
