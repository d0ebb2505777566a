"""Tagged particles driven by the running gas (superstat.langevin.coupled) against the
exact references of docs/theory.md (time-scale separation).

Statistical tests use fixed seeds, and their errors are the spread over E = 16
independent gases (each with its own tagged particles): the ensembles are
independent, so the mean of E per-ensemble values over its standard error is
Student-t with E - 1 = 15 degrees of freedom, and a bound at the t quantile
of the stated rate holds whatever the tail of one particle's velocity (no
1/sqrt(N) error for a quantity with a heavy tail). Every test's false-alarm
rate is 1e-4 in all (Bonferroni over its comparisons).
"""

import importlib.util
from pathlib import Path

import jax
import numpy as np
import pytest
from scipy import linalg, stats

from superstat.langevin.coupled import coupled, kurtosis_law
from superstat.scenes import Mixture, PureGas

E, N, M = 16, 1024, 400
ROOT = Path(__file__).resolve().parents[2]


def _t_bound(alpha_total, n_checks):
    """Two-sided Student-t bound (E - 1 dof) at a total rate ``alpha_total`` over ``n_checks``."""
    return stats.t.isf(alpha_total / (2 * n_checks), E - 1)


def _z(per_ensemble, ref):
    """(mean over ensembles - ref) / standard error from their spread."""
    x = np.asarray(per_ensemble, np.float64)
    return (x.mean() - ref) / (x.std(ddof=1) / np.sqrt(x.size))


def _mean_square_exact(variant, gamma, f, times):
    r"""Exact mean of w^2 at ``times``: the linear system x' = -2 gamma x + y (x = <w^2>,
    y = <a^2>), y' = lambda (b x + c - y), with b = 0, c = 2 f^2 N/(N - 1) (seed: a random
    pair of the renormalised gas) or b = c = f^2 (self-consistent: <(w - c_j)^2> = <w^2> + 1),
    from the start x0 = f^2 N/((N - 1) gamma), y0 = b x0 + c."""
    b, c = (0.0, 2 * f * f * N / (N - 1)) if variant == "seed" else (f * f, f * f)
    x0 = f * f * N / ((N - 1) * gamma)
    a = np.array([[-2 * gamma, 1.0, 0.0], [b, -1.0, c], [0.0, 0.0, 0.0]])
    return np.array([(linalg.expm(a * t) @ [x0, b * x0 + c, 1.0])[0] for t in times])


@pytest.mark.parametrize("variant, gamma", [("seed", 1.0), ("self_consistent", 1.0),
                                            ("self_consistent", 0.5)])
def test_mean_square_velocity_exact(variant, gamma):
    """<w^2>(t) against its exact law (whose fixed point is the stationary variance
    <a^2>/(2 gamma): seed f^2 N/((N - 1) gamma) at every t from the stationary start;
    self-consistent f^2/(2 gamma - f^2)), r = 0.5 from a Gaussian start, t = 1 .. 4
    (an early gas, whose fourth moment is moderate). One comparison of the mean over the
    saves at 1e-4, Student-t (15 dof) on the spread of the 16 gases."""
    f = 0.75
    run = coupled(jax.random.key(3), PureGas(r=0.5), n_particles=N, n_tagged=M, gamma=gamma,
                  t=4.0, times=[1.0, 2.0, 3.0, 4.0], n_ensembles=E, variant=variant)
    exact = _mean_square_exact(variant, gamma, f, run.times).mean()
    per = (run.velocities**2).mean(axis=(1, 2))
    assert abs(_z(per, exact)) < _t_bound(1e-4, 1)
    if variant == "self_consistent":  # the fixed point: f^2/(2 gamma - f^2) > 0 for 2 gamma > f^2
        late = _mean_square_exact(variant, gamma, f, [200.0])[0]
        assert late == pytest.approx(f * f / (2 * gamma - f * f), rel=1e-9)


@pytest.mark.slow  # compiles the batch scheme's JAX loop: about 10 s
def test_mean_square_velocity_exact_batch_gas():
    """The same exact <w^2>(t) with the gas advanced by the batch scheme (its JAX loop;
    a fraction 0.1 of the particles paired per step; the save times are those reached on
    its grid): the reference holds for any renormalised gas. One comparison at 1e-4,
    Student-t (15 dof) on the 16 gases."""
    from superstat.collisions import Batch

    run = coupled(jax.random.key(17), PureGas(r=0.5), n_particles=N, n_tagged=M, gamma=0.5,
                  t=4.0, times=[1.0, 2.0, 3.0, 4.0], n_ensembles=E, variant="self_consistent",
                  scheme=Batch(fraction=0.1))
    assert run.scheme == "batch"
    exact = _mean_square_exact("self_consistent", 0.5, 0.75, run.times).mean()
    assert abs(_z((run.velocities**2).mean(axis=(1, 2)), exact)) < _t_bound(1e-4, 1)


def test_beta_autocorrelation_and_renewal_counts():
    """Seed variant on the elastic gas (r = 1: collisions exchange velocities, so the law of
    a = |c_i - c_j| is exactly stationary): the autocorrelation of log beta = log(2 gamma /
    a^2) at lag tau is exp(-lambda tau) (a new amplitude is independent of the old), at
    tau = 0.5, 1, 2; and the renewal count at t is Poisson(t): mean t with the exact standard
    error sqrt(t / (E M)) (independent clocks). Four comparisons, 1e-4 in all (2.5e-5 each,
    Student-t 15 dof for the lags, normal for the count)."""
    gamma = 1.0
    times = np.arange(2.0, 12.01, 0.5)
    run = coupled(jax.random.key(5), PureGas(r=1.0), n_particles=N, n_tagged=M, gamma=gamma,
                  t=12.0, times=times, n_ensembles=E)
    lb = np.log(2 * gamma / run.amplitudes**2)
    bound = _t_bound(1e-4, 4)
    for lag in (1, 2, 4):
        per = []
        for e in range(E):
            x = lb[e] - lb[e].mean()
            per.append(np.mean(x[:-lag] * x[lag:]) / np.mean(x * x))
        assert abs(_z(per, np.exp(-0.5 * lag))) < bound, lag
    n = run.renewals[:, -1].ravel()
    t = run.times[-1]
    assert abs((n.mean() - t) / np.sqrt(t / n.size)) < stats.norm.isf(1e-4 / 8)


@pytest.mark.parametrize("gamma", [pytest.param(0.3, marks=pytest.mark.slow), 3.0])
def test_kurtosis_law(gamma):
    """Stationary kurtosis kappa = (6 gamma K_a + 3 lambda)/(2 gamma + lambda), with K_a =
    <a^4>/<a^2>^2 measured from the same run's amplitudes, on the elastic gas (the law of a
    stationary, K_a finite, about 3). Saves from t = 8/min(gamma, 1) on (the fourth moment
    forgets its start at the rates 4 gamma and 2 gamma + lambda, so e^-30 or less is
    left). One comparison at 1e-4: per gas kappa - law(K_a), Student-t (15 dof) on the
    spread of the 16 gases."""
    t0 = 8.0 / min(gamma, 1.0)
    times = np.linspace(t0, t0 + 20.0, 21)
    run = coupled(jax.random.key(7), PureGas(r=1.0), n_particles=N, n_tagged=M, gamma=gamma,
                  t=times[-1], times=times, n_ensembles=E)
    w, a = run.velocities, run.amplitudes
    kappa = (w**4).mean(axis=(1, 2)) / (w**2).mean(axis=(1, 2)) ** 2
    k_a = (a**4).mean(axis=(1, 2)) / (a**2).mean(axis=(1, 2)) ** 2
    assert abs(_z(kappa - kurtosis_law(gamma, k_a), 0.0)) < _t_bound(1e-4, 1)


def test_large_gamma_limit_is_the_mixture_over_the_gas_amplitudes():
    """gamma -> infinity: E cos(k w) = E exp(-k^2 a^2 / (4 gamma)), the Gaussian mixture over
    the amplitudes of the same run, on the inelastic gas r = 0.5 (heavy-tailed amplitudes;
    cos and exp are bounded, so the spread error holds). Given the amplitude path, w is
    Gaussian of variance V (stationary start), V - a^2/(2 gamma) = e^{-2 gamma s0} (V_prev -
    a^2/(2 gamma)) with s0 the age of the current amplitude (at most Exp(lambda)) and
    E V_prev = E a^2/(2 gamma) = s^2 = f^2 N/((N - 1) gamma); since |e^-x - e^-y| <= |x - y|,
    the two sides differ by at most (k s)^2 lambda/(lambda + 2 gamma), 2e-4 at k s = 2 and
    gamma = 1e4. Checked at k s = 0.5, 1, 2 (1e-4 in all); tolerance: t bound x error + that
    bias bound."""
    gamma, f = 1e4, 0.75
    run = coupled(jax.random.key(11), PureGas(r=0.5), n_particles=N, n_tagged=M, gamma=gamma,
                  t=12.0, times=np.arange(4.0, 12.01, 1.0), n_ensembles=E)
    s = np.sqrt(f * f * N / ((N - 1) * gamma))
    bound = _t_bound(1e-4, 3)
    for ks in (0.5, 1.0, 2.0):
        k = ks / s
        d = (np.cos(k * run.velocities) - np.exp(-(k**2) * run.amplitudes**2 / (4 * gamma)))
        per = d.mean(axis=(1, 2))
        bias = ks**2 / (1 + 2 * gamma)
        se = per.std(ddof=1) / np.sqrt(E)
        assert abs(per.mean()) < bound * se + bias, ks


@pytest.mark.slow  # t = 60 at gamma = 0.005: about 6 s
def test_small_gamma_limit_is_gaussian():
    """gamma -> 0: the kicks average out, w / s -> N(0, 1), s^2 = <a^2>/(2 gamma). Elastic gas
    (K_a finite), gamma = 0.005, stationary start: given the amplitude path w is Gaussian of
    variance V, E V = s^2 at every t (seed), and by Jensen 0 <= E cos(k w) - exp(-k^2 s^2 / 2)
    <= (k^4/8) Var V with Var V / s^4 <= (kappa - 3)/3 = 2 gamma (K_a - 1)/(2 gamma + lambda)
    (the kurtosis law, K_a measured from the same run's amplitudes). Checked at k s = 1,
    2 (1e-4 in all), tolerance: t bound x error + the Jensen bound."""
    gamma, f = 0.005, 1.0
    run = coupled(jax.random.key(13), PureGas(r=1.0), n_particles=N, n_tagged=M, gamma=gamma,
                  t=60.0, times=np.arange(20.0, 60.01, 5.0), n_ensembles=E)
    s = np.sqrt(f * f * N / ((N - 1) * gamma))
    k_a = float((run.amplitudes**4).mean() / (run.amplitudes**2).mean() ** 2)
    var_v = 2 * gamma * (k_a - 1) / (2 * gamma + 1)
    bound = _t_bound(1e-4, 2)
    for ks in (1.0, 2.0):
        per = np.cos(ks * run.velocities / s).mean(axis=(1, 2)) - np.exp(-(ks**2) / 2)
        se = per.std(ddof=1) / np.sqrt(E)
        assert -bound * se < per.mean() < bound * se + ks**4 / 8 * var_v, ks


def test_same_key_same_run_other_key_other_run():
    """Bit-identical from the same key; another key gives other velocities."""
    kw = dict(n_particles=N, n_tagged=8, gamma=1.0, t=2.0, n_saves=2, n_ensembles=E,
              variant="self_consistent")
    a = coupled(jax.random.key(1), PureGas(r=0.5), **kw)
    b = coupled(jax.random.key(1), PureGas(r=0.5), **kw)
    c = coupled(jax.random.key(2), PureGas(r=0.5), **kw)
    for name in ("velocities", "amplitudes", "renewals", "log_v0"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert not np.array_equal(a.velocities, c.velocities)
    d = a.to_dict()
    assert d["n_tagged"] == 8 and len(d["rows"]) == 2 and "| t |" in a.table()


GOOD = dict(n_particles=64, n_tagged=4, gamma=1.0, t=1.0)


@pytest.mark.parametrize("change, match", [
    (dict(gamma=0.0), "gamma must be in"),
    (dict(gamma=[-1.0]), "gamma must be in"),
    (dict(gamma=[1.0, 2.0]), "gamma must be one number"),
    (dict(t=0.0), "t must be in"),
    (dict(t="1"), "t must be a real number"),
    (dict(n_particles=1), "n_particles must be an integer in"),
    (dict(n_tagged=0), "n_tagged must be an integer in"),
    (dict(n_ensembles=0), "n_ensembles must be an integer in"),
    (dict(dt=0.0), "dt must be in"),
    (dict(variant="both"), "variant must be one of"),
    (dict(start="hot"), "start must be one of"),
    (dict(scheme="fast"), "scheme must be"),
    (dict(n_saves=0), "n_saves must be an integer in"),
    (dict(times=[0.5, 2.0]), "times must be non-decreasing and in"),
    (dict(times=[0.5], n_saves=2), "either times or n_saves"),
    (dict(dtype="float16"), "dtype"),
])
def test_bad_input_names_the_parameter(change, match):
    with pytest.raises(ValueError, match=match):
        coupled(jax.random.key(0), PureGas(r=0.5), **{**GOOD, **change})


def test_bad_key_and_multi_species_scene_refused():
    with pytest.raises(ValueError, match="key must be a JAX PRNG key"):
        coupled(0, PureGas(r=0.5), **GOOD)
    with pytest.raises(ValueError, match="key must be one PRNG key"):
        coupled(jax.random.split(jax.random.key(0), 2), PureGas(r=0.5), **GOOD)
    mix = Mixture(m1=1.0, m2=2.0, p=0.5, r11=0.5, r22=0.5, r12=0.5)
    with pytest.raises(ValueError, match="scene must have one colliding species"):
        coupled(jax.random.key(0), mix, **GOOD)


def _example():
    """examples/coupled.py as a module (its main(argv) runs in this process)."""
    spec = importlib.util.spec_from_file_location("example_coupled", ROOT / "examples/coupled.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("argv", [["--gammas", "0,1"], ["--gammas", "x"],
                                  ["--variants", "seed,both"], ["--particles", "50"]])
def test_example_refuses_bad_flags(argv, capsys):
    """A bad flag of examples/coupled.py exits with argparse's error naming it."""
    mod = _example()
    with pytest.raises(SystemExit) as exc:
        mod.main(argv)
    assert exc.value.code == 2 and argv[0] in capsys.readouterr().err


def test_example_answers_in_one_command(tmp_path, capsys):
    """examples/coupled.py main(argv) at tiny settings: its seed-variant rows report the
    renewal rate of the tagged clocks, Poisson with mean 1 per unit t: the pooled count over
    E M particles is within the normal bound at 1e-4 of lambda t = t (exact variance t)."""
    mod = _example()
    out = mod.main(["--particles", str(N), "--tagged", "50", "--ensembles", str(E), "--t", "1",
                    "--gammas", "1", "--variants", "seed", "--no-fits",
                    "--json", str(tmp_path / "c.json")])
    printed = capsys.readouterr().out
    assert "gamma" in printed and (tmp_path / "c.json").exists()
    row = out["runs"][0]
    n, t = E * 50, row["t"]
    assert abs(row["renewal_rate"] * t - t) / np.sqrt(t / n) < stats.norm.isf(0.5e-4)
