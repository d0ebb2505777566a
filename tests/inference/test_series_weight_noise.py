"""The posterior integrated over the noise of the composite weight (series_grid, docs/series.md
"Langevin series"), and the note on windows that straddle changes of beta."""

import math

import numpy as np
import pytest
from scipy import stats

from superstat.inference.series_grid import (
    MAX_STRETCH,
    WEIGHT_TAIL,
    _mixture_log_density,
    log_prior,
    weight_nodes,
    weight_stretch,
)
from superstat.inference.timeseries import STRADDLE_NOTE, straddle_note


@pytest.mark.parametrize("nu", [pytest.param(5.0, marks=pytest.mark.slow), 10.0,
                                pytest.param(30.0, marks=pytest.mark.slow)])
def test_mixture_of_gaussian_posteriors_is_student_t(nu):
    """Exact reference: with a Gaussian likelihood (sd 1e-3 in each coordinate, where the
    prior is flat to 0.2%), the mixture over g ~ chi-square(nu)/nu of the normalised
    posteriors of weight w g is the bivariate t with nu degrees of freedom, whose marginal is
    Student's t_nu. Checked on a grid of 0.125 sd over +-20 sd (deterministic): the
    marginal's 97.5% point within 0.5% of t_nu's (the 64 quantile nodes alone are off by
    0.3% at nu = 5); its variance within 0.5% of the nodes' own mixture variance
    ``mean(1/g)`` (the t mass beyond 20 sd carries 0.23% of the variance at nu = 5), which is
    itself within 3% of nu/(nu - 2) (2.8% at nu = 5, 0.6% at nu = 10)."""
    sd, h, half = 1e-3, 0.125, 20.0
    x = np.arange(-half, half + 0.5 * h, h)
    X, Y = np.meshgrid(x, x, indexing="ij")
    centre = np.array([math.log(3.0), math.log(2.0)])
    nodes = np.stack([centre[0] + sd * X, centre[1] + sd * Y], -1).reshape(-1, 2)
    w = 0.05
    pr = log_prior("chi2", nodes, 2.0)
    lj = pr + (-0.5 * (X**2 + Y**2)).ravel()  # weight w times a log likelihood
    lp = _mixture_log_density("chi2", nodes, lj, w, nu, 2.0)
    p = np.exp(lp - lp.max()).reshape(X.shape)
    marg = p.sum(axis=1)
    marg /= marg.sum()
    cdf = np.cumsum(marg) - 0.5 * marg
    q = float(np.interp(0.975, cdf, x))
    assert abs(q / stats.t.ppf(0.975, nu) - 1.0) < 5e-3
    var = float(np.sum(marg * x * x))
    rule = float(np.mean(1.0 / weight_nodes(nu)))
    assert abs(var / rule - 1.0) < 5e-3
    assert abs(rule / (nu / (nu - 2.0)) - 1.0) < 3e-2


def test_weight_nodes_and_stretch():
    """The nodes are chi-square(nu)/nu quantile midpoints (mean 1); the stretch is the ratio
    of the t radius to the Gaussian one at the tail mass, decreasing to 1, capped."""
    g = weight_nodes(10.0)
    assert g.size == 64 and np.all(np.diff(g) > 0)
    assert abs(g.mean() - 1.0) < 1e-2
    p = WEIGHT_TAIL
    assert weight_stretch(10.0) == pytest.approx(
        math.sqrt(10 * (p ** (-0.2) - 1)) / math.sqrt(-2 * math.log(p)), rel=1e-12)
    s = [weight_stretch(nu) for nu in (1.0, 3.0, 10.0, 100.0, 1e4)]
    assert s[0] == MAX_STRETCH and all(a >= b for a, b in zip(s, s[1:], strict=False))
    assert weight_stretch(math.inf) == 1.0 and weight_stretch(None) == 1.0
    assert 1.0 < s[-1] < 1.01


def test_straddle_note_formula():
    """Fraction 2/(tau + 1) of windows holding a change of beta; note above the threshold,
    with the holding time T / log((tau + 1)/(tau - 1)) and a tenth of it as advice."""
    tau_edge = 2.0 / STRADDLE_NOTE - 1.0
    assert straddle_note(40, tau_edge + 0.01) is None
    note = straddle_note(40, 5.0)
    hold = 40 / math.log(6 / 4)
    assert "33%" in note and f"{hold:.0f} samples" in note and f"T = {int(0.1 * hold)}" in note
    assert "does not apply" in straddle_note(40, 1.5)
    assert "shorter than a window" in straddle_note(40, 0.8)


def test_analysis_notes_windows_that_straddle_changes_of_beta():
    """Beta renewed after 30 samples on average, windows of 20: beta changes inside about
    half of the windows (tau about 2 windows per independent beta, estimated from 2000
    windows with about 90 degrees of freedom: the threshold tau = 7 is far), and the note
    says so; the posterior of n is integrated over the weight's noise and the table says
    it."""
    from superstat.inference import analyze_series, chi2_beta_series

    u, _ = chi2_beta_series(np.random.default_rng(5), n=4.0, beta0=2.0, n_windows=1333,
                            window=30)
    res = analyze_series(u, T=20, classes="chi2", seed=0)
    assert any("beta changes inside about" in n for n in res.notes), res.notes
    assert res.weight["integrated"] and "integrated over the weight's noise" in res.table()


@pytest.mark.slow
def test_integrating_the_weight_widens_the_posterior():
    """Few independent betas (mean holding time 400 samples, 40000 samples, T = 20): the
    weight has about 4 degrees of freedom, and the integrated posterior of log n is wider
    than the one at the estimated weight by about the Student-t factor sqrt(mean(1/g))
    (1.37; the posterior is not Gaussian, so the factor is not exact: 1.387 measured).
    Draws: 2 x 10000 i.i.d. from each grid, so the ratio of the two sds has a Monte Carlo
    error of about 0.015 (relative errors 0.5% and, for the heavier-tailed mixture, 1%);
    the tolerance, 0.4 of the factor's excess over 1 (0.15), is 10 such errors: false-alarm
    rate far below 1e-4."""
    from superstat.inference import analyze_series, chi2_beta_series

    u, _ = chi2_beta_series(np.random.default_rng(11), n=3.0, beta0=2.0, n_windows=100,
                            window=400)
    kw = {"T": 20, "classes": "chi2", "seed": 0, "num_samples": 10000}
    wide = analyze_series(u, weight_noise=True, **kw)
    plain = analyze_series(u, weight_noise=False, **kw)
    nu = wide.weight["nu"]
    assert not plain.weight["integrated"] and wide.weight["integrated"]
    ratio = (np.log(wide.fits["chi2"].draws["n"]).std()
             / np.log(plain.fits["chi2"].draws["n"]).std())
    expect = math.sqrt(float(np.mean(1.0 / weight_nodes(nu))))
    assert expect > 1.2, nu
    assert abs(ratio - expect) < 0.4 * (expect - 1.0), (ratio, expect, nu)


def test_weight_noise_must_be_a_bool():
    """Refused by name before anything runs."""
    from superstat.inference import analyze_series

    with pytest.raises(ValueError, match="weight_noise must be True or False"):
        analyze_series(np.ones(1000), weight_noise="yes")
