"""Bad input, entry point by entry point: one ValueError naming the parameter.

Each table lists calls a hostile user might make and the parameter the error
must name. The promise tested: a ``ValueError`` (not another exception, and no
silent NaN) whose message names the parameter, raised before anything is
compiled or run (checked with the compilation caches where the work is jitted).
A one-element list or array is checked like a number, an array field element by
element. The last tests check the float32 extremes that are computed, not
refused.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from superstat.collisions import simulate
from superstat.collisions.driver import advance
from superstat.inference.verdict import beck_verdict
from superstat.langevin import (
    BeckChiSquare,
    DerivedFromDensity,
    EulerMaruyama,
    FixedBeta,
    FromCollisions,
    FromSamples,
    InverseChiSquare,
    LogNormal,
    MultiplicativeNoise,
    SelfConsistent,
    _driver,
    simulate_langevin,
    simulate_multiplicative,
)
from superstat.planning import propose_settings
from superstat.scenes import Impurity, Mixture, PureGas
from superstat.theory import (
    batch_tail_exponent,
    beck_marginal_logpdf,
    impurity_B2,
    impurity_B2_closed,
)

KEY = jax.random.key(0)
NAN = float("nan")
INF = float("inf")


def _raises_naming(fn, name):
    with pytest.raises(ValueError) as info:
        fn()
    assert name in str(info.value), f"{name!r} not named in: {info.value}"
    return str(info.value)


# --------------------------------------------------------------------------- scenes
SCENE_CASES = [
    (lambda: PureGas(r=-0.1), "r"),
    (lambda: PureGas(r=1.5), "r"),
    (lambda: PureGas(r=NAN), "r"),
    (lambda: PureGas(r=[1.5]), "r"),
    (lambda: PureGas(r=np.array([-1.0])), "r"),
    (lambda: PureGas(r=np.array([0.5, 2.0])), "r"),
    (lambda: PureGas(r="0.5"), "r"),
    (lambda: PureGas(r=True), "r"),
    (lambda: PureGas(r=[]), "r"),
    (lambda: Mixture(m1=-1.0, m2=1.0, p=0.5, r11=0.9, r22=0.9, r12=0.9), "m1"),
    (lambda: Mixture(m1=1.0, m2=[0.0], p=0.5, r11=0.9, r22=0.9, r12=0.9), "m2"),
    (lambda: Mixture(m1=1.0, m2=1.0, p=[1.5], r11=0.9, r22=0.9, r12=0.9), "p"),
    (lambda: Mixture(m1=1.0, m2=1.0, p=0.5, r11=INF, r22=0.9, r12=0.9), "r11"),
    (lambda: Mixture(m1=1.0, m2=1.0, p=0.5, r11=0.9, r22=np.array([2.0]), r12=0.9), "r22"),
    (lambda: Mixture(m1=1.0, m2=1.0, p=0.5, r11=0.9, r22=0.9, r12=-1.0), "r12"),
    (lambda: Impurity(r=0.5, r0=0.5, mass_ratio=[-1.0]), "mass_ratio"),
    (lambda: Impurity(r=0.5, r0=1.01, mass_ratio=1.0), "r0"),
    (lambda: Impurity(r=[NAN], r0=0.5, mass_ratio=1.0), "r"),
]


@pytest.mark.parametrize("i", range(len(SCENE_CASES)))
def test_scenes(i):
    fn, name = SCENE_CASES[i]
    _raises_naming(fn, name)


def test_scene_list_fields_become_arrays():
    assert isinstance(PureGas(r=[0.25, 0.5]).r, np.ndarray)
    assert float(PureGas(r=[0.5]).r[0]) == 0.5


# ------------------------------------------------------------------------- simulate
MIX = dict(m1=2.0, m2=1.0, r11=0.9, r22=0.9, r12=0.9)
SIM_CASES = [
    (dict(key="abc"), "key"),
    (dict(key=None), "key"),
    (dict(key=0), "key"),
    (dict(key=np.zeros(2)), "key"),
    (dict(key=jax.random.split(KEY, 3)), "key"),
    (dict(n_particles=2**40), "n_particles"),
    (dict(n_particles=64.0), "n_particles"),
    (dict(n_ensembles=-1), "n_ensembles"),
    (dict(times=[NAN]), "times"),
    (dict(times=[]), "times"),
    (dict(times=[0.0, 1e30]), "times"),
    (dict(checkpoint_every=NAN), "checkpoint_every"),
    (dict(checkpoint_every=-1.0), "checkpoint_every"),
    (dict(checkpoint="/nonexistent-folder-xyz/run.npz"), "checkpoint"),
    (dict(resume="yes"), "resume"),
    (dict(scene=Mixture(p=0.0, **MIX)), "p"),
    (dict(scene=Mixture(p=1.0, **MIX)), "p"),
    (dict(scene=Mixture(p=0.001, **MIX), n_particles=256), "p"),
    (dict(scene=Mixture(**{k: np.array([v, v]) for k, v in MIX.items()}, p=np.array([0.5, 0.0])),
          n_ensembles=2), "p"),
    (dict(scene=Mixture(p=np.array([0.5, 0.25]), **MIX), n_ensembles=2), "scene fields"),
    (dict(observe=("velocities", "ecf")), "ecf_k"),
    (dict(observe=("histogram",), hist_edges=[1.0, 0.0]), "hist_edges"),
    (dict(sharding="everywhere"), "sharding"),
    (dict(init_state="uniform"), "init_state"),
    (dict(n_ensembles=2**20, n_particles=2**30), "n_ensembles"),
]


@pytest.mark.parametrize("i", range(len(SIM_CASES)))
def test_simulate(i):
    kw, name = SIM_CASES[i]
    args = dict(key=KEY, scene=PureGas(r=0.5), n_particles=64, times=[0.0, 1.0])
    args.update(kw)
    before = advance._cache_size()
    _raises_naming(lambda: simulate(args.pop("key"), args.pop("scene"), **args), name)
    assert advance._cache_size() == before


def test_checkpoint_folder_not_writable_is_refused_first(tmp_path):
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o500)
    try:
        import os

        if os.access(folder, os.W_OK):  # running as root: permissions are not enforced
            pytest.skip("permissions not enforced for this user")
        before = advance._cache_size()
        _raises_naming(
            lambda: simulate(KEY, PureGas(r=0.5), n_particles=64, times=[1.0],
                             checkpoint=folder / "x.npz"),
            "checkpoint",
        )
        assert advance._cache_size() == before
    finally:
        folder.chmod(0o700)


def test_checkpoint_that_is_a_folder_is_refused(tmp_path):
    _raises_naming(
        lambda: simulate(KEY, PureGas(r=0.5), n_particles=64, times=[1.0], checkpoint=tmp_path),
        "checkpoint",
    )


# ------------------------------------------------------------------ langevin sources
SOURCE_CASES = [
    (lambda: FixedBeta(beta=[-1.0]), "beta"),
    (lambda: FixedBeta(beta=0.0), "beta"),
    (lambda: FixedBeta(beta="1"), "beta"),
    (lambda: BeckChiSquare(n=[-1.0], beta0=1.0, tau=1.0), "n"),
    (lambda: BeckChiSquare(n=np.array([-1.0]), beta0=1.0, tau=1.0), "n"),
    (lambda: BeckChiSquare(n=3.0, beta0=NAN, tau=1.0), "beta0"),
    (lambda: BeckChiSquare(n=3.0, beta0=1.0, tau=[-5.0]), "tau"),
    (lambda: BeckChiSquare(n=np.array([3.0, -1.0]), beta0=1.0, tau=1.0), "n"),
    (lambda: InverseChiSquare(n=[-1.0], beta0=1.0, tau=1.0), "n"),
    (lambda: InverseChiSquare(n=3.0, beta0=[0.0], tau=1.0), "beta0"),
    (lambda: InverseChiSquare(n=3.0, beta0=1.0, tau=np.array([-5.0])), "tau"),
    (lambda: LogNormal(mu=[INF]), "mu"),
    (lambda: LogNormal(s=[-1.0]), "s"),
    (lambda: LogNormal(tau=0.0), "tau"),
    (lambda: DerivedFromDensity("student_t", sigma=[0.2]), "sigma"),
    (lambda: DerivedFromDensity("student_t", sigma=np.array([0.5])), "sigma"),
    (lambda: DerivedFromDensity("gaussian", v0=[-1.0]), "v0"),
    (lambda: DerivedFromDensity("cauchy"), "density"),
    (lambda: DerivedFromDensity("gaussian", f_ab=[0.0]), "f_ab"),
    (lambda: DerivedFromDensity("gaussian", scale=[-1.0]), "scale"),
    (lambda: FromSamples(None), "velocities"),
    (lambda: FromSamples([1.0, NAN]), "velocities"),
    (lambda: FromSamples([1.0]), "velocities"),
    (lambda: FromSamples([1.0, 2.0], tau=[-1.0]), "tau"),
    (lambda: FromSamples([1.0, 2.0], partner_velocities=[1.0], partner_f=[1.0, 2.0]), "partner_f"),
    (lambda: SelfConsistent(tau=[-1.0]), "tau"),
    (lambda: SelfConsistent(T0=NAN), "T0"),
    (lambda: MultiplicativeNoise(a=[-1.0]), "a"),
    (lambda: MultiplicativeNoise(b=np.array([-0.5])), "b"),
    (lambda: MultiplicativeNoise(gamma=[0.0]), "gamma"),
    (lambda: MultiplicativeNoise(reading="hanggi"), "reading"),
]


@pytest.mark.parametrize("i", range(len(SOURCE_CASES)))
def test_sources(i):
    fn, name = SOURCE_CASES[i]
    _raises_naming(fn, name)


def test_from_collisions_validates_before_simulating():
    before = advance._cache_size()
    cases = [
        (dict(tau=-1.0), "tau"),
        (dict(tau=[NAN]), "tau"),
        (dict(tau=None), "tau"),
        (dict(tau=1.0, scale=-1.0), "scale"),
        (dict(tau=1.0, gamma=[0.0]), "gamma"),
        (dict(tau=1.0, keep=[5]), "keep"),
        (dict(tau=1.0, scene=Mixture(p=0.5, **MIX), species=3), "species"),
        (dict(tau=1.0, key="abc"), "key"),
    ]
    for kw, name in cases:
        args = dict(key=KEY, scene=PureGas(r=0.5), n_particles=64, times=[1.0, 2.0])
        args.update(kw)
        _raises_naming(
            lambda args=args: FromCollisions(args.pop("key"), args.pop("scene"), **args), name
        )
    assert advance._cache_size() == before


# ----------------------------------------------------------------- simulate_langevin
LANGEVIN_CASES = [
    (dict(key="abc"), "key"),
    (dict(key=None), "key"),
    (dict(key=0), "key"),
    (dict(gamma=-1.0), "gamma"),
    (dict(gamma=[1.0, 2.0]), "gamma"),
    (dict(dt=0.0), "dt"),
    (dict(dt=NAN), "dt"),
    (dict(dt=1e300, dtype="float32"), "dt"),
    (dict(dt=1e-300, dtype="float32"), "dt"),
    (dict(gamma=1e30, dt=1e10, dtype="float32"), "gamma * dt"),
    (dict(source=BeckChiSquare(n=1e300, beta0=1.0, tau=1.0), dtype="float32"), "n"),
    (dict(source=FixedBeta(beta=1e-45), dtype="float32"), "beta"),
    (dict(n_steps=2**40, save_every=2**40), "n_steps"),
    (dict(n_steps=0), "n_steps"),
    (dict(n_paths=2**40), "n_paths"),
    (dict(n_paths=2**30, n_steps=1000, save_every=1), "n_paths"),
    (dict(save_every=3), "save_every"),
    (dict(integrator=EulerMaruyama(), dt=3.0), "EulerMaruyama"),
    (dict(integrator="euler"), "integrator"),
    (dict(source="beck"), "source"),
    (dict(v0=[1.0, NAN]), "v0"),
    (dict(v0=np.zeros(3)), "v0"),
    (dict(v0=1e39, dtype="float32"), "v0"),
    (dict(renewal_capacity="lots"), "renewal_capacity"),
    (dict(renewal_capacity=0), "renewal_capacity"),
    (dict(gamma_tau=-1.0), "gamma_tau"),
    (dict(dtype="int32"), "dtype"),
    (dict(source=SelfConsistent(tau=1.0), n_paths=2, v0=0.0), "n_paths"),
    (dict(source=SelfConsistent(tau=1.0)), "v0"),
    (dict(source=DerivedFromDensity("gaussian", gamma=2.0)), "gamma"),
]


@pytest.mark.parametrize("i", range(len(LANGEVIN_CASES)))
def test_simulate_langevin(i):
    kw, name = LANGEVIN_CASES[i]
    args = dict(key=KEY, source=BeckChiSquare(3.0, 3.0, tau=10.0), gamma=1.0, dt=0.1,
                n_steps=10, n_paths=8)
    args.update(kw)
    before = _driver.scan_saves._cache_size()
    _raises_naming(lambda: simulate_langevin(args.pop("key"), args.pop("source"), **args), name)
    assert _driver.scan_saves._cache_size() == before


# ----------------------------------------------------------- simulate_multiplicative
MULT_CASES = [
    (dict(key="abc"), "key"),
    (dict(dt=10.0), "dt"),
    (dict(dt=1.9), "dt"),  # gamma dt < 2 but Euler's second moment diverges (b = 0.5)
    (dict(scene=MultiplicativeNoise(reading="stratonovich"), dt=2.5), "dt"),
    (dict(dt=-0.1), "dt"),
    (dict(dt=1e-300, dtype="float32"), "dt"),
    (dict(scene=MultiplicativeNoise(a=1e300), dtype="float32"), "a"),
    (dict(n_steps=2**40, save_every=2**40), "n_steps"),
    (dict(n_paths=2**40), "n_paths"),
    (dict(n_paths=2**31 - 1, n_steps=100), "n_paths"),
    (dict(save_every=3), "save_every"),
    (dict(x0=[NAN] * 8), "x0"),
    (dict(x0=np.zeros(3)), "x0"),
    (dict(scene=BeckChiSquare()), "scene"),
]


@pytest.mark.parametrize("i", range(len(MULT_CASES)))
def test_simulate_multiplicative(i):
    kw, name = MULT_CASES[i]
    args = dict(key=KEY, scene=MultiplicativeNoise(1.0, 1.0, 0.5), dt=0.01, n_steps=10, n_paths=8)
    args.update(kw)
    before = _driver.scan_saves._cache_size()
    _raises_naming(
        lambda: simulate_multiplicative(args.pop("key"), args.pop("scene"), **args), name
    )
    assert _driver.scan_saves._cache_size() == before


def test_multiplicative_stable_step_gives_euler_s_exact_moment():
    """A step inside the Euler limit dt < (2 gamma - b)/gamma^2 = 1.5 is accepted and gives
    the right answer: Ito Euler-Maruyama ``x' = (1 - gamma dt) x + sqrt(a + b x^2) sqrt(dt) z``
    has ``m2' = ((1 - gamma dt)^2 + b dt) m2 + a dt`` and
    ``m4' = (1 - gamma dt)^4 m4 + 6 (1 - gamma dt)^2 dt (a m2 + b m4) + 3 dt^2 (a^2 + 2 a b m2
    + b^2 m4)`` exactly, from x0 = 0. The mean of x^2 over 20000 paths after 20 steps of
    dt = 0.5 against m2, in units of its standard error sqrt((m4 - m2^2)/n): two-sided
    false-alarm rate 1e-4 (|z| < 3.89)."""
    g, a, b, dt, n = 1.0, 1.0, 0.5, 0.5, 20000
    run = simulate_multiplicative(KEY, MultiplicativeNoise(g, a, b), dt=dt, n_steps=20,
                                  n_paths=n, save_every=20, dtype="float64")
    x = np.asarray(run.x[:, -1], np.float64)
    assert np.all(np.isfinite(x))
    al = 1.0 - g * dt
    m2 = m4 = 0.0
    for _ in range(20):
        m4 = (al**4 * m4 + 6 * al**2 * dt * (a * m2 + b * m4)
              + 3 * dt**2 * (a * a + 2 * a * b * m2 + b * b * m4))
        m2 = (al**2 + b * dt) * m2 + a * dt
    assert m2 == pytest.approx(1.0 - 0.5**20, rel=1e-12)  # the fixed point a dt/(1 - 0.5) = 1
    z = (np.mean(x * x) - m2) / math.sqrt((m4 - m2 * m2) / n)
    assert abs(z) < 3.89, (np.mean(x * x), m2, z)


# --------------------------------------------------------------------- beck_verdict
GOOD_N = np.random.default_rng(0).gamma(30.0, 0.1, size=200)
BECK_CASES = [
    (dict(n_draws=None), "n_draws"),
    (dict(n_draws="abc"), "n_draws"),
    (dict(n_draws=np.full(200, NAN)), "n_draws"),
    (dict(n_draws=np.r_[GOOD_N, INF]), "n_draws"),
    (dict(n_draws=-GOOD_N), "n_draws"),
    (dict(n_draws=np.r_[GOOD_N, 0.0]), "n_draws"),
    (dict(n_draws=np.full(200, 3.0)), "n_draws"),
    (dict(n_draws=[3.0]), "n_draws"),
    (dict(n_draws=[]), "n_draws"),
    (dict(sigma_draws=np.r_[np.full(199, 2.0), NAN]), "sigma_draws"),
    (dict(sigma_draws=np.full(200, 0.4)), "sigma_draws"),
    (dict(sigma_draws=[2.0]), "sigma_draws"),
    (dict(prior="gamma"), "prior"),
    (dict(seed=-1), "seed"),
]


@pytest.mark.parametrize("i", range(len(BECK_CASES)))
def test_beck_verdict(i):
    kw, name = BECK_CASES[i]
    args = dict(n_draws=GOOD_N)
    args.update(kw)
    _raises_naming(lambda: beck_verdict(args.pop("n_draws"), **args), name)


# ------------------------------------------------------------------------ theory
THEORY_CASES = [
    (lambda: beck_marginal_logpdf(np.float32(1.0), 1e-300), "n"),
    (lambda: beck_marginal_logpdf(np.float32(1.0), 1e-40), "n"),
    (lambda: beck_marginal_logpdf(np.float32(1.0), 3.0, 1e-300), "beta0"),
    (lambda: beck_marginal_logpdf(np.float32(1.0), 3.0, 1e300), "beta0"),
    (lambda: beck_marginal_logpdf(1.0, [-1.0]), "n"),
    (lambda: beck_marginal_logpdf(1.0, 3.0, NAN), "beta0"),
    (lambda: batch_tail_exponent(np.float32(1e-3), 1 - 1e-9), "r"),
    (lambda: batch_tail_exponent(1.5, 0.5), "f"),
    (lambda: batch_tail_exponent(0.5, 1.0), "r"),
    (lambda: batch_tail_exponent(0.5, [NAN]), "r"),
    (lambda: impurity_B2(0.25, 0.99), "Q"),
    (lambda: impurity_B2(0.0, 1.0), "Q"),
    (lambda: impurity_B2_closed(0.0, 1.0), "Q"),
    (lambda: impurity_B2_closed(0.25, 0.77), "Q"),  # below Q_c = 0.79 but 1 - Q^3 < 3P(1-P)
    (lambda: impurity_B2(0.6, 0.5), "P"),
    (lambda: impurity_B2(0.1, -0.2), "Q"),
]


@pytest.mark.parametrize("i", range(len(THEORY_CASES)))
def test_theory(i):
    fn, name = THEORY_CASES[i]
    _raises_naming(fn, name)


@pytest.mark.parametrize("v", [0.0, 1.0, 3.0])
def test_beck_marginal_float32_at_huge_n_is_the_gaussian(v):
    """n = 1e38 and 1e300 (beyond float32) give the n -> inf limit N(0, 1/beta0) in float32."""
    gauss = -0.5 * math.log(2 * math.pi) - 0.5 * v * v
    for n in (1e38, 1e300):
        got = beck_marginal_logpdf(np.float32(v), n)
        assert got.dtype == jnp.float32
        assert float(got) == pytest.approx(gauss, rel=2e-6, abs=2e-6)


def test_beck_marginal_large_v_tiny_n_float32():
    """beta0 v^2 / n overflows float32 (n = 1e-30, v = 1e19): still finite and right.

    Reference: log C_n - (n + 1)/2 log1p(beta0 v^2/n) in float64 (scipy's Student-t).
    """
    from scipy import stats

    for v in (1e3, 1e19):
        want = stats.t.logpdf(v, 1e-30)
        got = float(beck_marginal_logpdf(np.float32(v), 1e-30))
        assert got == pytest.approx(want, rel=1e-5)


@pytest.mark.parametrize("f, r, want", [
    # references: the root of 1 - p^s - q^s - (1 - lambda^s)/f by mpmath at 50 digits
    (1e-12, 0.999999, 3.000000000001),
    (0.01, 0.9999, 3.0101038118128216),
    (0.001, 0.999, 3.001003146778553),
    (0.1, 0.99, 3.112277191141441),
])
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_batch_tail_exponent_near_elastic(f, r, want, dtype):
    """The root is accurate to 1e-5 in float32 and 1e-12 in float64 up to r -> 1."""
    got = float(batch_tail_exponent(dtype(f), dtype(r) if dtype is np.float64 else r))
    assert got == pytest.approx(want, rel=1e-5 if dtype is np.float32 else 1e-12)


# ------------------------------------------------------------------------ planning
PROPOSE_CASES = [
    (dict(z=NAN), "z"),
    (dict(z=-100.0), "z"),
    (dict(z=0.0), "z"),
    (dict(z=INF), "z"),
    (dict(grid=dict(n_particles=(2**40,))), "n_particles"),
    (dict(grid=dict(n_particles=(1,))), "n_particles"),
    (dict(grid=dict(n_ensembles=(0,))), "n_ensembles"),
    (dict(grid=dict(t=(-1.0,))), "t"),
    (dict(grid=dict(t=())), "t"),
    (dict(grid=dict(schemes=(("euler", 0.1),))), "method"),
    (dict(grid=dict(schemes=(("batch", 1.5),))), "fraction"),
    (dict(grid=dict(schemes=(("batch", 1e-6),), n_particles=(1024,))), "fraction"),
    (dict(grid=dict(n_paticles=(1024,))), "n_paticles"),
    (dict(r=1.0), "r"),
    (dict(cf_target=-1.0), "cf_target"),
]


@pytest.mark.parametrize("i", range(len(PROPOSE_CASES)))
def test_propose_settings(i):
    kw, name = PROPOSE_CASES[i]
    args = dict(r=0.5, cf_target=1e-2)
    args.update(kw)

    def no_probe(*a, **k):  # pragma: no cover - must not be reached
        raise AssertionError("throughput probed before validation")

    _raises_naming(lambda: propose_settings(args.pop("r"), throughput=no_probe, **args), name)
