"""Tail exponent of Eq. (2) at growing data size: coverage and bias, with stated error rates.

A reduced version of benchmarks/tail_sweep.py: R independent
replicas of N i.i.d. velocities of Eq. (2) per size; sigma from the truncated
Lorentzian tail above the 0.9 quantile of the speeds, n from the Student-t,
both by the main job's stage-1 fits; the truths are sigma = 2, n = 3,
n - (2 sigma - 1) = 0.

Two checks per quantity and size, each at false-alarm rate ``ALPHA_EACH``:

- coverage: the number of 95% HDIs holding the truth is ``Binomial(R, 0.95)``
  for a calibrated posterior; fail when it is at or below the largest ``k`` with
  ``P(X <= k) <= ALPHA_EACH`` (R = 20: 12 or fewer);
- bias: ``t = mean(posterior mean - truth) / (scatter of the means / sqrt(R))``
  is Student-t with ``R - 1`` degrees of freedom when the estimator is unbiased
  (normal posterior means over i.i.d. replicas); fail when ``|t|`` exceeds its
  two-sided ``ALPHA_EACH`` point (R = 20: 6.04).

The slow test makes 12 such checks, so by the union bound its false-alarm rate
is at most ``12 ALPHA_EACH = 1e-4``. The checks can fail: the pure power law
above the same threshold (bias about -0.27 at q = 0.1, docs/theory.md §7.1)
fails both at N = 1e5 and 1e6, and the tests assert that it does.
"""

import importlib.util
import os

import numpy as np
import pytest
from scipy import stats

HERE = os.path.dirname(os.path.abspath(__file__))
_spec = importlib.util.spec_from_file_location(
    "tail_sweep", os.path.join(HERE, "..", "..", "benchmarks", "tail_sweep.py"))
tail_sweep = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(tail_sweep)

N_CHECKS = 12
ALPHA_EACH = 1e-4 / N_CHECKS  # family-wise false-alarm rate <= 1e-4 (union bound)


def coverage_floor(R, alpha=ALPHA_EACH, p=0.95):
    """Largest count k with P(Binomial(R, p) <= k) <= alpha: coverage at or below it fails."""
    k = int(stats.binom.ppf(alpha, R, p))
    while k >= 0 and stats.binom.cdf(k, R, p) > alpha:
        k -= 1
    return k


def bias_limit(R, alpha=ALPHA_EACH):
    """Two-sided alpha point of Student-t with R - 1 degrees of freedom."""
    return float(stats.t.isf(alpha / 2.0, R - 1))


def failures(stats_of, names):
    """The checks that fail, as strings, for the summaries ``stats_of[name]``."""
    out = []
    for k in names:
        s = stats_of[k]
        if s["cover"] <= coverage_floor(s["R"]):
            out.append(f"{k}: coverage {s['cover']}/{s['R']}")
        if abs(s["z"]) > bias_limit(s["R"]):
            out.append(f"{k}: bias {s['bias']:+.4f}, t = {s['z']:+.1f}")
    return out


def _pareto_replicas(N, R, q=0.1, seed=7):
    """Conjugate pure power-law posterior of sigma on R replicas (closed form, no compilation)."""
    from superstat.inference import ensemble_tail, pareto_conjugate

    rows = []
    for j in range(R):
        c = tail_sweep.scaling_state(np.random.default_rng([seed, N, j]), N)
        x, xmin = ensemble_tail(c[None, :], q)
        sh, rt = pareto_conjugate(x[np.isfinite(x)], xmin)
        a = np.random.default_rng(j).gamma(sh, 1.0 / rt, tail_sweep.NUM_DRAWS)
        rows.append({"sigma_pl": tail_sweep.reduce(0.5 * (a + 1.0), 2.0)})
    return tail_sweep.summarize(rows, "sigma_pl")


def test_thresholds_and_power_law_fails_fast():
    """The stated thresholds, the exactness of the Lorentzian tail for Eq. (2), and the
    power law failing the checks at 1e5 (a few seconds: nothing is compiled)."""
    import jax.numpy as jnp

    from superstat.models.tail import LorentzianTail

    assert coverage_floor(20) == 12
    assert stats.binom.cdf(12, 20, 0.95) <= ALPHA_EACH < stats.binom.cdf(13, 20, 0.95)
    assert bias_limit(20) == pytest.approx(6.035, abs=1e-3)
    # LorentzianTail(sigma=2, b=1, xmin) is the exact conditional law of |c| > xmin
    # under Eq. (2): S(x) = 1 - (2/pi)(atan x + x/(1+x^2)); the Pareto law is not.
    x = np.linspace(1.0, 40.0, 200)
    for xmin in (1.0, 1.36, 3.4):  # the normaliser needs b = 1 <= xmin^2
        xs = xmin + x
        surv = 1.0 - (2.0 / np.pi) * (np.arctan(xmin) + xmin / (1.0 + xmin**2))
        exact = np.log(4.0 / np.pi) - 2.0 * np.log1p(xs**2) - np.log(surv)
        got = np.asarray(LorentzianTail(2.0, 1.0, xmin).log_prob(jnp.asarray(xs)))
        np.testing.assert_allclose(got, exact, rtol=0, atol=1e-10)
    s = _pareto_replicas(100_000, 20)
    assert s["cover"] == 0 and s["bias"] < -0.2
    assert len(failures({"sigma_pl": s}, ["sigma_pl"])) == 2


@pytest.mark.slow
def test_lorentzian_tail_calibrated_at_1e5_and_1e6():
    """Coverage and bias of sigma, n and n - (2 sigma - 1) at N = 1e5, 1e6 (R = 20 each);
    family-wise false-alarm rate <= 1e-4. The pure power law fails the same checks."""
    names = ("sigma", "n", "diff")
    bad = []
    for N in (100_000, 1_000_000):
        res = tail_sweep.run_size(N, 20, q=0.1, seed=11, log=lambda *a: None)
        bad += [f"N={N:.0e} {f}" for f in failures(res["stats"], names)]
        pl = failures(res["stats"], ("sigma_pl", "diff_pl"))
        assert len(pl) == 4, f"the pure power law should fail all four checks at N={N:.0e}: {pl}"
    assert not bad, bad
