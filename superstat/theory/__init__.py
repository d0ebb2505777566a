"""Theory: closed forms, superstatistics integrals and fixed points.

Every simulation of the project has an exact answer here to be checked
against. All functions are written in JAX (``jax.numpy``, ``jax.scipy.special``),
vectorised and differentiable in their continuous parameters; concrete bad
input raises ``ValueError`` naming the parameter before anything is traced.

Modules (one concept each):

* :mod:`.beta_densities` -- chi-square, inverse chi-square and log-normal laws of ``beta``
  (seed Eq. (10));
* :mod:`.marginals` -- Student-t (Eq. (12)) and K0 (Eq. (20)) marginals,
  ``n``/``sigma``/``q``/``v0`` conversions;
* :mod:`.quadrature` -- the marginal for any ``f(beta)`` (Eq. (9), (11)) by log-space quadrature;
* :mod:`.scaling` -- the pure inelastic Maxwell gas: Eq. (2), its cf, cooling, flatness growth;
* :mod:`.batch` -- the discrete-step scheme with a fraction ``f`` colliding per step;
* :mod:`.mixture` -- binary mixtures: temperature ratio, cooling rate, tail exponent;
* :mod:`.impurity` -- the impurity limit (Ben-Naim & Krapivsky; Eq. (3), (B1)-(B3));
* :mod:`.langevin_stationary` -- the Langevin equation of Appendix A;
* :mod:`.derived_map` -- the derived map ``P -> P_rel -> P(beta) -> P'`` of Eq. (13)-(20);
* :mod:`._special` -- ``k0e``, ``log_k0`` and stable log-gamma ratios.

Everything here is deterministic. The Monte Carlo samplers that check these
laws by population dynamics (``impurity_population``,
``derived_map_population_step``) live in :mod:`superstat.sampling`.
"""

from superstat.theory._special import k0e, log_gamma_ratio_half, log_k0
from superstat.theory.batch import (
    batch_cf_step,
    batch_flatness_after,
    batch_stationary_cf,
    batch_stationary_flatness,
    batch_tail_exponent,
    batch_temperature_factor,
    batch_velocity_tail_exponent,
)
from superstat.theory.beta_densities import (
    chi2_beta_logpdf,
    inv_chi2_beta_logpdf,
    lognormal_beta_logpdf,
)
from superstat.theory.derived_map import (
    DerivedMapInfo,
    DerivedMapState,
    LogGrid,
    bulk_distance_to_student,
    derived_map_init,
    derived_map_step,
    induced_beta_logpdf,
    iterate_derived_map,
    local_log_slope,
    log_singularity_coefficient,
    median_abs,
    relative_velocity_logpdf,
    superstat_from_relative,
)
from superstat.theory.impurity import (
    impurity_A,
    impurity_B,
    impurity_B2,
    impurity_B2_closed,
    impurity_critical_Q,
    impurity_pdf,
    impurity_PQ,
    impurity_tail_amplitude,
    impurity_theta,
    impurity_truncation,
)
from superstat.theory.langevin_stationary import (
    appendix_a_exponent,
    appendix_a_logpdf,
    appendix_a_pdf,
    appendix_a_second_moment,
)
from superstat.theory.marginals import (
    beck_marginal_logpdf,
    beck_marginal_pdf,
    beta0_from_v0,
    k0_marginal_logpdf,
    k0_marginal_pdf,
    n_from_sigma,
    n_from_tsallis_q,
    sigma_from_n,
    tsallis_q,
    v0_from_beta0,
)
from superstat.theory.mixture import (
    mixture_cooling_rate,
    mixture_rates,
    mixture_tail_exponent,
    mixture_temperature_ratio,
)
from superstat.theory.quadrature import (
    log_beta_grid,
    superstat_marginal_logpdf,
    superstat_marginal_pdf,
)
from superstat.theory.scaling import (
    flatness,
    scaling_cf,
    scaling_logpdf,
    scaling_pdf,
    temperature,
    temperature_decay_rate,
)

__all__ = [
    # special functions
    "k0e",
    "log_k0",
    "log_gamma_ratio_half",
    # superstatistics
    "chi2_beta_logpdf",
    "inv_chi2_beta_logpdf",
    "lognormal_beta_logpdf",
    "beck_marginal_logpdf",
    "beck_marginal_pdf",
    "k0_marginal_logpdf",
    "k0_marginal_pdf",
    "superstat_marginal_logpdf",
    "superstat_marginal_pdf",
    "log_beta_grid",
    "sigma_from_n",
    "n_from_sigma",
    "tsallis_q",
    "n_from_tsallis_q",
    "v0_from_beta0",
    "beta0_from_v0",
    # pure inelastic Maxwell gas
    "scaling_pdf",
    "scaling_logpdf",
    "scaling_cf",
    "temperature_decay_rate",
    "temperature",
    "flatness",
    # batch scheme
    "batch_temperature_factor",
    "batch_tail_exponent",
    "batch_velocity_tail_exponent",
    "batch_stationary_flatness",
    "batch_flatness_after",
    "batch_stationary_cf",
    "batch_cf_step",
    # mixtures
    "mixture_rates",
    "mixture_temperature_ratio",
    "mixture_cooling_rate",
    "mixture_tail_exponent",
    # impurity limit
    "impurity_PQ",
    "impurity_A",
    "impurity_truncation",
    "impurity_B",
    "impurity_B2",
    "impurity_B2_closed",
    "impurity_theta",
    "impurity_critical_Q",
    "impurity_pdf",
    "impurity_tail_amplitude",
    # Appendix A
    "appendix_a_exponent",
    "appendix_a_logpdf",
    "appendix_a_pdf",
    "appendix_a_second_moment",
    # derived map
    "LogGrid",
    "DerivedMapState",
    "DerivedMapInfo",
    "derived_map_init",
    "relative_velocity_logpdf",
    "induced_beta_logpdf",
    "superstat_from_relative",
    "derived_map_step",
    "iterate_derived_map",
    "local_log_slope",
    "log_singularity_coefficient",
    "bulk_distance_to_student",
    "median_abs",
]
