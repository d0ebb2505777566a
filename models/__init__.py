"""numpyro model functions for the superstatistics of granular gases.

One family per module; every model takes its observed data as the first
argument (a plain array, or the binned / subsampled / weighted forms of
:mod:`superstat.models.observations`) and keyword-only options, and carries two attributes used by
:func:`superstat.inference.fit`: ``support`` (``"real"``, ``"positive"`` or
``"tail"``) and ``headline`` (the sites whose diagnostics are checked).
"""

from .beck import beck_marginal, gaussian
from .beta import chi2_beta, inv_chi2_beta, lognormal_beta, small_beta_power_law
from .ensembles import (
    beck_marginal_ensembles,
    chi2_beta_ensembles,
    lorentzian_tail_ensembles,
)
from .lorentzian_sum import lorentzian_norm, lorentzian_sum
from .observations import (
    Binned,
    EnsembleBinned,
    Subsample,
    Weighted,
    make_binned,
    make_binned_ensembles,
    observe,
    observe_ensembles,
)
from .priors import PRIORS, PCStudentTDof, n_prior, pc_distance
from .tail import (
    LorentzianTail,
    ParetoTail,
    generalised_lorentzian,
    lorentzian_tail,
    lorentzian_tail_log_norm,
    power_law_tail,
)

__all__ = [
    "Binned",
    "Subsample",
    "Weighted",
    "make_binned",
    "observe",
    "beck_marginal",
    "gaussian",
    "chi2_beta",
    "inv_chi2_beta",
    "lognormal_beta",
    "small_beta_power_law",
    "lorentzian_sum",
    "lorentzian_norm",
    "PRIORS",
    "PCStudentTDof",
    "n_prior",
    "pc_distance",
    "ParetoTail",
    "power_law_tail",
    "generalised_lorentzian",
    "LorentzianTail",
    "lorentzian_tail",
    "lorentzian_tail_log_norm",
    "EnsembleBinned",
    "make_binned_ensembles",
    "observe_ensembles",
    "beck_marginal_ensembles",
    "chi2_beta_ensembles",
    "lorentzian_tail_ensembles",
]
