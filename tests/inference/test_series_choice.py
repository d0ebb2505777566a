"""The verdict of analyze_series: the lead test of the LOO comparison (docs/series.md).

Statistical tests use fixed seeds and state their false-alarm rate (the
probability of failing when the code is right).
"""

import math

import numpy as np
import pytest
from scipy.signal import lfilter
from scipy.stats import chi2 as chi2_law
from scipy.stats import t as student_t

from superstat.inference.timeseries import _sokal, lead_tests, long_run_tau


def _ar1(rng, reps, M, phi):
    """``reps`` stationary AR(1) series of length ``M`` (unit innovations), burn-in 200."""
    e = rng.standard_normal((reps, M + 200))
    return lfilter([1.0], [1.0, -phi], e, axis=1)[:, 200:]


def test_lead_test_is_its_formula():
    """Lead, standard error, degrees of freedom and thresholds are those of the docstring
    (deterministic): tau the larger of 1/weight and the bias-corrected Sokal time of the
    pointwise differences, se = sqrt(M var(d) tau), nu = M / (2 W + 1), z_needed the
    one-sided t quantile, w_lo the lower chi-square bound of 1/tau; significant when
    z >= z_needed and w_lo * lead >= log 9."""
    rng = np.random.default_rng(3)
    M = 500
    d = _ar1(rng, 1, M, 0.5)[0] + 0.2
    for weight in (1.0, 0.02):
        out = lead_tests({"a": d, "b": np.zeros(M), "c": d}, "a", weight, alpha=0.01)
        assert set(out) == {"b", "c"}
        b = out["b"]
        lr = long_run_tau(d)
        tau = max(lr["tau"], 1.0 / weight)
        W = max(lr["window"], math.ceil(5.0 * tau))
        assert math.isclose(b["lead"], float(np.sum(d)), rel_tol=1e-12)
        assert math.isclose(b["tau"], tau, rel_tol=1e-12)
        assert math.isclose(b["se"], math.sqrt(M * np.var(d) * tau), rel_tol=1e-12)
        assert math.isclose(b["nu"], M / (2 * W + 1), rel_tol=1e-12)
        nu = M / (2 * W + 1)
        assert math.isclose(b["z_needed"], student_t.isf(0.01, nu), rel_tol=1e-9)
        assert math.isclose(b["w_lo"], chi2_law.ppf(0.01, nu) / nu / tau, rel_tol=1e-9)
        assert b["significant"] == (b["z"] >= b["z_needed"]
                                    and b["w_lo"] * b["lead"] >= math.log(9.0))
        # a tie is never significant
        assert out["c"]["lead"] == 0.0 and not out["c"]["significant"]
    # fewer windows per independent beta than the fit's weight says: the weight wins
    assert lead_tests({"a": d, "b": np.zeros(M)}, "a", 0.02)["b"]["tau"] == 50.0


def test_long_run_tau_bias_correction():
    """White noise: the correction is the exact factor 1 / (1 - (2W + 1)/M + tau/M)
    (deterministic). A series too short for its correlation gives an infinite tau."""
    x = np.random.default_rng(4).standard_normal(1000)
    lr = long_run_tau(x)
    t, W = _sokal(x)
    assert lr["tau_raw"] == t and lr["window"] == W
    assert math.isclose(lr["tau"], t / (1 - (2 * W + 1) / 1000 + t / 1000), rel_tol=1e-12)
    slow = np.cumsum(np.random.default_rng(5).standard_normal(60))  # a random walk
    assert long_run_tau(slow)["tau"] == math.inf


def test_no_lead_is_rarely_significant_with_few_independent_blocks():
    """Pointwise differences with no true lead (zero-mean AR(1), phi = 0.9: tau = 19,
    about 21 correlation times in 400 windows), the fit's weight set to 1 so that only
    the series' own correlation protects the test. At the level alpha = 0.005 the
    count of 600 nulls found significant is at most Binomial(600, 0.005) if the t
    condition holds its level (the second condition only lowers the count); 12 or
    more then has probability 6.7e-5 (the false-alarm rate). The uncorrected rule
    (raw Sokal tau, normal quantile) is about 3.5% here, 21 of 600 expected, so the
    check can fail."""
    x = _ar1(np.random.default_rng(11), 600, 400, 0.9)
    zero = np.zeros(400)
    sig = sum(lead_tests({"a": d, "b": zero}, "a", 1.0, alpha=0.005)["b"]["significant"]
              for d in x)
    assert sig < 12, sig


@pytest.mark.slow
def test_few_independent_betas_give_no_wrong_verdict():
    """Log-normal beta (s = 1, mean 2) held for 2000 samples on average, series of
    5e4 samples (25 holding times): the series holds too few independent betas to
    tell log-normal from inverse chi-square (the former rule, LOO weight >= 0.9 alone,
    named the inverse chi-square class in 2 of 4 such series). A wrong verdict needs a
    rival's lead to pass the test at one-sided 0.005 against the true class, which
    is at least as good on average: at most 0.01 per series for two rivals, so 3 or
    more wrong of 8 has probability below Binomial(8, 0.01) tail 5.4e-5 (the
    false-alarm rate)."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
    from calibration_timeseries import beta_series

    from superstat.inference import analyze_series

    wrong = 0
    for rep in range(8):
        rng = np.random.default_rng([77, rep])
        u, _ = beta_series(rng, "lognormal", 1.0, 2.0, 50_000, 2000)
        res = analyze_series(u, seed=rep)
        wrong += res.verdict not in ("lognormal", "undecided")
    assert wrong < 3, wrong


def test_a_class_that_cannot_be_fitted_leaves_the_verdict_undecided(monkeypatch):
    """A rival whose grid posterior fails is left out with a note, and the verdict is
    undecided (never a winner among the classes that remain); the table and the JSON
    carry the lead tests (deterministic)."""
    import json

    import superstat.inference.series_grid as sg
    from superstat.inference import analyze_series, chi2_beta_series

    u, _ = chi2_beta_series(np.random.default_rng(3), n=3.0, beta0=2.0, n_windows=40,
                            window=200)
    real = sg.grid_fit

    def failing(cls, *a, **k):
        if cls == "lognormal":
            raise RuntimeError("the posterior reaches the grid's faces")
        return real(cls, *a, **k)

    monkeypatch.setattr(sg, "grid_fit", failing)
    res = analyze_series(u, T=40, seed=0)
    assert res.classes == ("chi2", "inv_chi2") and res.verdict == "undecided"
    assert any("lognormal left out" in n for n in res.notes)
    assert set(res.choice) == {"chi2", "inv_chi2"} - {res.best}
    assert "lead of" in res.table() and "undecided" in res.table()
    d = json.loads(json.dumps(res.to_dict()))
    assert set(d["choice"]) == set(res.choice) and d["choice_alpha"] == 0.05
