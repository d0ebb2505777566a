"""``benchmarks/appendix_b.py``: the mixture p = 1/2, r = 0.95 of the seed's Appendix B.

(a) The script's ``--quick`` mode simulates, fits and writes its table; the
measured ``T1/T2`` of every row agrees with the exact mean-field ratio at that
t (docs/theory.md §3.2) within the Student-t bound of the ensemble spread, and
the late-time theory values are those of docs/theory.md §3.2-§3.3.
(b) The stored raw results regenerate the published block exactly.
"""

import importlib.util
import json
import math
import os
import re

import numpy as np
import pytest
from scipy import stats

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCRIPT = os.path.join(ROOT, "benchmarks", "appendix_b.py")
FALSE_ALARM = 1e-4


def _script():
    spec = importlib.util.spec_from_file_location("appendix_b", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _tail_exponent_and_ratio(m1, m2, p, r11, r22, r12):
    """(s, T1/T2) written out from the formulas alone (the shared reference sheet, §2;
    NumPy and scipy, not the package): gains g_ab = (1 + r_ab) m_b/(m_a + m_b), the rates
    a_ij, R the positive root of a21 R^2 + (a11 - a22) R - a12 = 0, the cooling rate
    lambda = a11 - a12/R, and s the first root above 2 of rho(K(s)) = 1 - s lambda/2 with
    K(s)_ab = delta_ab sum_c x_c |1 - g_ac|^s + x_b g_ab^s (rho the largest eigenvalue),
    bracketed on a grid of 20000 points up to 200 and solved by brentq to 1e-13. Both this
    and the package's bisection converge far below the 1e-10 relative the test allows."""
    from scipy import optimize

    m, x, r = (m1, m2), (p, 1 - p), ((r11, r12), (r12, r22))
    g = [[(1 + r[a][b]) * m[b] / (m[a] + m[b]) for b in range(2)] for a in range(2)]
    a11 = p * (1 - r11**2) / 2 + (1 - p) * g[0][1] * (2 - g[0][1])
    a12 = (1 - p) * g[0][1] ** 2 * m1 / m2
    a22 = (1 - p) * (1 - r22**2) / 2 + p * g[1][0] * (2 - g[1][0])
    a21 = p * g[1][0] ** 2 * m2 / m1
    R = (-(a11 - a22) + math.sqrt((a11 - a22) ** 2 + 4 * a21 * a12)) / (2 * a21)
    lam = a11 - a12 / R

    def h(s):
        K = np.array([[(a == b) * sum(x[c] * abs(1 - g[a][c]) ** s for c in range(2))
                       + x[b] * g[a][b] ** s for b in range(2)] for a in range(2)])
        return max(np.linalg.eigvals(K).real) - (1 - s * lam / 2)

    grid = np.linspace(2.0 + 1e-6, 200.0, 20000)
    hs = np.array([h(s) for s in grid])
    i = int(np.flatnonzero(np.sign(hs[:-1]) != np.sign(hs[1:]))[0])
    return optimize.brentq(h, grid[i], grid[i + 1], xtol=1e-13, rtol=1e-15), R


def test_theory_values_of_the_scene():
    """``s`` and the late-time ``T1/T2`` at m2/m1 = 10, 100, 1000 against the formulas written
    out independently (:func:`_tail_exponent_and_ratio`; the ratio also against the package's
    rates: the positive root of ``a21 R^2 + (a11 - a22) R - a12 = 0``), and the exact
    mean-field ratio at t tends to it (its approach is ``exp(-(mu2 - mu1) t)``, below 1e-12
    of it by t = 2000 at m2/m1 = 1000, rate 0.049)."""
    import superstat
    from superstat.theory import mixture_rates

    superstat.enable_x64()
    mod = _script()
    for m2 in (10.0, 100.0, 1000.0):
        th = mod.theory(m2)
        s_ref, ratio_ref = _tail_exponent_and_ratio(1.0, m2, 0.5, 0.95, 0.95, 0.95)
        assert abs(th["s"] - s_ref) <= 1e-10 * s_ref
        assert abs(th["T_ratio"] - ratio_ref) <= 1e-12 * ratio_ref
        a11, a12, a21, a22 = (float(x) for x in mixture_rates(1.0, m2, 0.5, 0.95, 0.95, 0.95))
        root = (-(a11 - a22) + math.sqrt((a11 - a22) ** 2 + 4 * a21 * a12)) / (2 * a21)
        assert abs(th["T_ratio"] - root) < 1e-12 * root
        assert abs(mod.mean_field_T_ratio(m2, 2000.0) - root) < 1e-10 * root
        assert mod.mean_field_T_ratio(m2, 0.0) == pytest.approx(1.0, abs=1e-14)


def test_quick_run_writes_a_consistent_table(tmp_path):
    """Quick mode (m2/m1 = 100, 8 gases of 1000 particles and 4 of 250, t = 250): the table is
    written with every row; each row's ``T1/T2`` (mean over the E = 8 ensembles) agrees with
    the exact mean-field ratio at that t within the two-sided Student-t (E - 1 dof) quantile at
    false alarm 1e-4 in all (Bonferroni over the rows), in units of the ensemble spread's
    standard error. (The ratio of the means vs the mean of the ratios differs by
    O(1/N) = 0.2%, against a standard error of about 4%.)"""
    mod = _script()
    out = str(tmp_path)
    data = mod.main(["--quick", "--mass-ratios", "100", "--out-dir", out])
    with open(os.path.join(out, "appendix_b.json")) as fh:
        assert json.load(fh) == json.loads(json.dumps(data))
    with open(os.path.join(out, "appendix_b.md")) as fh:
        text = fh.read()
    assert os.path.getsize(os.path.join(out, "appendix_b.png")) > 0
    cases = data["simulation"]["cases"]
    rows = [(c, i) for c in cases for i in range(len(c["times"]))]
    assert rows
    for c, i in rows:
        r = np.asarray(c["sizes"]["N"]["rows"][i]["T_ratio"])
        E = r.size
        crit = stats.t.ppf(1.0 - FALSE_ALARM / (2 * len(rows)), E - 1)
        se = r.std(ddof=1) / math.sqrt(E)
        assert abs(r.mean() - c["T_ratio_mean_field"][i]) < crit * se, (c["mass_ratio"], i)
        # the printed cell is that mean and standard error
        assert f"{r.mean():.5f} ± {se:.5f}" in text
        for a in mod.SPECIES:
            for k in mod.KEYS:  # one estimate per ensemble; a failed fit (nan) is flagged
                v = np.asarray(c["sizes"]["N"]["rows"][i][a][k])
                assert v.size == E
                assert np.all(v[~np.isnan(v)] > 0)
                assert c["sizes"]["N"]["rows"][i]["not_converged"][a][k] >= np.sum(np.isnan(v))
    for c in cases:
        assert f"### m2/m1 = {c['mass_ratio']:g}:" in text
        n_rows = len(re.findall(r"^\| 250 \| [12] \|", text, flags=re.M))
        assert n_rows == 2 * 2 * len(cases)  # two tables, two species


def test_stored_results_regenerate_the_published_block():
    """The json beside ``benchmarks/appendix_b.md`` rewrites its generated block exactly (no
    simulation)."""
    mod = _script()
    paths = mod.paths(os.path.join(ROOT, "benchmarks"))
    with open(paths["json"]) as fh:
        data = json.load(fh)
    begin, end, body = mod.block(data)
    with open(paths["md"]) as fh:
        text = fh.read()
    i, j = text.index(begin), text.index(end) + len(end)
    assert text[i:j] == body
