"""Two-stage hierarchical fits over ensembles, and the truncated Lorentzian tail."""

import math

import numpy as np
import pytest
from scipy import integrate, stats

from superstat.inference.ensemble_fit import fit_ensembles, per_ensemble_mle
from superstat.inference.pure_gas import ensemble_tail


@pytest.mark.parametrize("sigma, b, xmin",
                         [(2.0, 1.0, 1.36), (0.7, 3.0, 2.0), (8.0, 0.5, 3.0), (2.0, 9.0, 3.0)])
def test_lorentzian_tail_norm_matches_quadrature(sigma, b, xmin):
    """The series normaliser against adaptive quadrature (deterministic; for
    b <= xmin^2 its truncation error is below 2^-1024; b > xmin^2:
    tests/test_extremes_inference.py). Tolerance: quadrature asked for a relative
    error of 1e-12, plus its own error estimate, plus the round-off of the
    series (1024 positive terms summed in float64: at most 1024 x 2.2e-16 = 2.3e-13
    relative), all relative errors of the integral, i.e. absolute in its log."""
    from superstat.models.tail import lorentzian_tail_log_norm

    val, err = integrate.quad(lambda x: (1 + x * x / b) ** -sigma, xmin, np.inf,
                              epsabs=0.0, epsrel=1e-12, limit=200)
    tol = 1e-12 + err / val + 1024 * np.finfo(float).eps
    assert abs(float(lorentzian_tail_log_norm(sigma, b, xmin)) - math.log(val)) < tol


def test_per_ensemble_mle_matches_scipy():
    """Stage 1 on full-range data uses the binned likelihood (200 bins): on i.i.d.
    Student-t(3) data its estimate of n per ensemble lies within z of its own
    standard error of the truth 3, and so does scipy's full-data MLE (which is at
    least as precise: the binned likelihood keeps part of the information), with z
    the normal quantile of a two-sided 1e-4 / 6 (3 ensembles, two estimators: 1e-4
    in all)."""
    rng = np.random.default_rng(4)
    v = rng.standard_t(3.0, (3, 4000)) * 0.6
    est = per_ensemble_mle("student_t", v)
    assert est.converged.all()
    z = stats.norm.isf(1e-4 / 12)
    for e in range(3):
        n_sc = stats.t.fit(v[e], floc=0.0)[0]
        n_hat = math.exp(est.y[e])
        se_n = est.se[e] * n_hat  # est.se is the standard error of log n
        assert abs(n_hat - 3.0) < z * se_n, (e, n_hat, se_n)
        assert abs(n_sc - 3.0) < z * se_n, (e, n_sc, se_n)


def test_two_stage_is_calibrated_on_iid_ensembles():
    """i.i.d. Student-t(3) ensembles with a random scale each: 40 replicas of
    8 x 2000 points. Coverage of the 95% interval of n: at least 31 of 40
    (the floor is computed: the smallest k with P(Bin(40, 0.95) < k) <= 5e-5;
    31 here), and the mean posterior sd within the two-sided 5e-5 band of
    sqrt(39 / chi2_39) times the scatter of the posterior means ([0.68, 1.74]):
    1e-4 in all. Power, stated: intervals covering 90% fall below the floor with
    probability 0.005, 80% with probability 0.27; 40 replicas at 1e-4 do not resolve
    a few per cent of coverage."""
    cover, means, sds = 0, [], []
    for rep in range(40):
        rng = np.random.default_rng(100 + rep)
        v = rng.standard_t(3.0, (8, 2000)) * np.exp(rng.normal(0, 0.2, (8, 1)))
        f = fit_ensembles("student_t", v, seed=rep, num_samples=500)
        s = f.summary["n"]
        cover += s.hdi95[0] <= 3.0 <= s.hdi95[1]
        means.append(s.mean)
        sds.append(s.sd)
    floor = int(stats.binom.ppf(5e-5, 40, 0.95))
    assert cover >= floor, (cover, floor)
    ratio = np.mean(sds) / np.std(means, ddof=1)
    lo, hi = (np.sqrt(39 / stats.chi2.isf(2.5e-5, 39)), np.sqrt(39 / stats.chi2.ppf(2.5e-5, 39)))
    assert lo < ratio < hi, (ratio, lo, hi)


def test_tail_fit_recovers_eq2_exponent():
    """Speeds of Eq. (2) (the unit-variance t_3) above the 0.9 quantile: the
    two-stage truncated-Lorentzian fit of 16 x 5000 points covers sigma = 2
    within 3.9 posterior sd (false-alarm rate 1e-4); a pure power law above the
    same threshold would sit 0.72/xmin^2 = 0.39 below it."""
    rng = np.random.default_rng(9)
    c = rng.standard_t(3.0, (16, 5000)) / math.sqrt(3.0)
    x, xmin = ensemble_tail(c, 0.1)
    f = fit_ensembles("tail", x, xmin=xmin, seed=2)
    s = f.summary["sigma"]
    assert abs(s.mean - 2.0) < 3.9 * s.sd, s
    assert 0.72 / xmin**2 > 5 * s.sd


def test_bad_kind_and_shape():
    with pytest.raises(ValueError, match="kind"):
        per_ensemble_mle("gauss", np.ones((2, 10)))
    with pytest.raises(ValueError, match="shape"):
        per_ensemble_mle("student_t", np.ones(10))
    with pytest.raises(ValueError, match="xmin"):
        per_ensemble_mle("tail", np.ones((2, 10)))


@pytest.mark.parametrize("site, offset", [("n", 0.0), ("sigma", 0.5)])
def test_stage2_density_is_the_numpyro_model(site, offset):
    """The grid posterior evaluates the model's density without compiling it;
    it must equal numpyro's log density of models.ensembles.random_effects
    (plus the Jacobian of the grid coordinates), up to a constant. Tolerance: the
    float64 round-off of the two sums (a dozen terms each below 1e3 in size: about
    1e3 x 12 x 2.2e-16 = 3e-12), well below 1e-10; a term missing or wrong on
    either side moves the difference by far more."""
    import jax.numpy as jnp
    from numpyro.infer.util import log_density

    from superstat.inference.ensemble_fit import stage2_log_density
    from superstat.models.ensembles import random_effects

    y = np.log(np.array([3.1, 2.9, 3.0, 3.2]) - offset)
    se = np.array([0.05, 0.06, 0.05, 0.04])
    kw = {"se": jnp.asarray(se), "site": site, "offset": offset}
    pts = [(1.0, 0.01), (1.1, 0.05), (0.9, 0.2)]
    ours, theirs = [], []
    for mu, tau in pts:
        th = math.exp(mu) + offset
        params = {"n": th, "tau": tau} if site == "n" else {"m": 2 * th - 1, "tau": tau}
        lp = float(log_density(random_effects, (jnp.asarray(y),), kw, params)[0])
        jac = mu + (math.log(2.0) if site != "n" else 0.0)
        theirs.append(lp + jac)
        ours.append(float(stage2_log_density(np.array(mu), np.array(tau), y, se, site=site,
                                             offset=offset)))
    d = np.array(ours) - np.array(theirs)
    assert np.ptp(d) < 1e-10, d


@pytest.mark.slow
def test_two_stage_matches_full_hierarchical_nuts():
    """The two-stage fit against full NUTS on the one-stage hierarchical model
    (models.beck_marginal_ensembles: every ensemble's binned likelihood, shape
    and scale per ensemble, non-centred random effect) on the same data,
    16 x 5000 Student-t(3) points with a random scale per ensemble (n = 3 in every
    ensemble). Each check is two-sided at 2.5e-5 (z = 4.21):

    * each posterior covers the truth: |mean - 3| < z sd (for NUTS with its Monte
      Carlo standard error sd / sqrt(ESS) added in quadrature); with 8e4 points the
      posterior is normal about the maximum likelihood, whose scatter is the
      posterior sd (Bernstein-von Mises);
    * the two posterior sds agree within the Monte Carlo error of each: log of
      their ratio within z sqrt(1 / (2 ESS_2) + 1 / (2 M)), ESS_2 the effective
      size of NUTS's squared deviations and M the two-stage's independent draws
      (var(log sd_hat) = 1 / (2 ESS) for a normal posterior). The two models
      differ only by the Laplace approximation of each ensemble's likelihood and
      by profiling the scale instead of integrating it over a wide prior, a
      relative change of the sd of order 1 / 5000 = 2e-4 per ensemble, far
      inside the band (about 0.1).

    The two means are not compared with each other at Monte Carlo precision: the
    two-stage mean averages per-ensemble maximum-likelihood estimates, whose
    small-sample bias of order 1 / N_e adds up to about sqrt(E / N_e) = 0.06 of a
    posterior sd with an unknown constant, comparable to NUTS's Monte Carlo error;
    each is held to the truth instead. Three checks, 7.5e-5 in all.
    """
    from numpyro.diagnostics import effective_sample_size

    from superstat.inference import fit
    from superstat.models import beck_marginal_ensembles

    rng = np.random.default_rng(21)
    v = rng.standard_t(3.0, (16, 5000)) / math.sqrt(3.0) * np.exp(rng.normal(0, 0.1, (16, 1)))
    two_fit = fit_ensembles("student_t", v, seed=1, num_samples=10_000)
    two = two_fit.summary["n"]
    m_two = two_fit.draws("n").size
    full = fit(beck_marginal_ensembles, v, method="binned", seed=1, num_warmup=500,
               num_samples=1000)
    s = full.summary["n"]
    x = np.asarray(full.draws("n"))
    ess2 = float(effective_sample_size((x - x.mean()) ** 2))
    mcse = s.sd / math.sqrt(s.ess)
    z = stats.norm.isf(1.25e-5)
    assert abs(two.mean - 3.0) < z * two.sd, two
    assert abs(s.mean - 3.0) < z * math.hypot(s.sd, mcse), s
    band = z * math.sqrt(1.0 / (2 * ess2) + 1.0 / (2 * m_two))
    assert abs(math.log(two.sd / s.sd)) < band, (two, s, band)
