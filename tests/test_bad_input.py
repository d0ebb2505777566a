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
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from superstat.collisions import simulate
from superstat.collisions.driver import advance
from superstat.collisions.schemes import Batch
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


def _names(message, name) -> bool:
    """Whether ``message`` names ``name`` as a word (``r`` is not named by ``r11`` or
    ``during``)."""
    return re.search(rf"(?<![\w]){re.escape(name)}(?![\w])", message) is not None


def _raises_naming(fn, name, error=ValueError):
    with pytest.raises(error) as info:
        fn()
    assert _names(str(info.value), name), f"{name!r} not named in: {info.value}"
    return str(info.value)


def test_names_matches_whole_words_only():
    assert _names("r must be in [0, 1], got 2", "r")
    assert not _names("r11 must be in [0, 1], got 2", "r")
    assert not _names("the number of particles", "n")
    assert _names("gamma * dt = 3 overflows", "gamma * dt")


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
    # anything that is not a number or an array, at construction
    (lambda: PureGas(r=None), "r"),
    (lambda: PureGas(r=0.5 + 0j), "r"),
    (lambda: PureGas(r=object()), "r"),
    (lambda: PureGas(r={"r": 0.5}), "r"),
    (lambda: Mixture(m1=1.0, m2=None, p=0.5, r11=0.9, r22=0.9, r12=0.9), "m2"),
    (lambda: Impurity(r=0.5, r0=0.5, mass_ratio=object()), "mass_ratio"),
    (lambda: PureGas(r=np.float32(np.inf)), "overflow"),
]


@pytest.mark.parametrize("i", range(len(SCENE_CASES)))
def test_scenes(i):
    fn, name = SCENE_CASES[i]
    _raises_naming(fn, name)


def test_scene_list_fields_become_arrays_and_one_element_a_number():
    assert isinstance(PureGas(r=[0.25, 0.5]).r, np.ndarray)
    assert PureGas(r=[0.5]).r == 0.5 and isinstance(PureGas(r=[0.5]).r, float)
    assert PureGas(r=np.array([0.5])) == PureGas(r=0.5)
    assert Mixture(m1=[2.0], m2=1.0, p=np.array([0.5]), r11=0.9, r22=0.9, r12=0.9).p == 0.5
    assert Batch([0.5]) == Batch(0.5) and Batch(np.array([0.25])).fraction == 0.25
    # numpy scalars become plain numbers, so messages that show a scene print them as such
    assert repr(PureGas(r=np.float64(0.5))) == "PureGas(r=0.5)"


def test_rebuilding_a_scene_inside_jax_is_not_validated():
    """JAX rebuilds scenes from placeholder leaves inside its transformations: only a
    scene made by the user is refused."""
    tree = jax.tree_util.tree_structure(PureGas(r=0.5))
    assert jax.tree_util.tree_unflatten(tree, [None]).r is None
    assert jax.tree_util.tree_map(lambda v: None, Mixture(1.0, 2.0, 0.5, 0.9, 0.9, 0.9)).m1 is None
    assert float(jax.jit(lambda s: s.gain)(PureGas(r=0.5))) == 0.75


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
    (dict(scene=Mixture(p=np.array([[0.5, 0.25]]), **MIX), n_ensembles=2), "scene fields"),
    (dict(method="exact", fraction=0.1), "fraction"),
    (dict(scheme=Batch(0.01)), "fraction"),  # 0.01 * 64 / 2 < 1 pair per step
    (dict(method="euler"), "method"),
    (dict(observe=5), "observe"),
    (dict(observe=("velocities", 5)), "observe"),
    (dict(checkpoint=5), "checkpoint"),
    (dict(checkpoint=b"run.npz"), "checkpoint"),
    (dict(scene=Mixture(p=0.5, m1=1.0, m2=1e40, r11=0.9, r22=0.9, r12=0.9), dtype="float32"),
     "m2"),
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


def test_checkpoint_folder_not_writable_is_refused_first():
    """/proc takes no new file for any user, root included (permission bits would not
    stop root), so the refusal is tested on every machine."""
    before = advance._cache_size()
    msg = _raises_naming(
        lambda: simulate(KEY, PureGas(r=0.5), n_particles=64, times=[1.0],
                         checkpoint="/proc/superstat-run.npz"),
        "checkpoint",
    )
    assert "not writable" in msg
    assert advance._cache_size() == before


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


# ------------------------------------------------------- a scene of one's own, checked
from superstat.scenes import SceneModel, scene_dataclass  # noqa: E402


@scene_dataclass
class Own(SceneModel):
    """Two species whose protocol members are given as they are (any shape, any value)."""

    x: float = 1.0
    masses_: object = ((1.0, 2.0),)
    fractions_: object = ((0.5, 0.5),)
    gains_: object = ((((0.75, 0.5), (0.8, 0.75)),),)

    species = ("1", "2")

    @property
    def masses(self):
        return self.masses_[0]

    @property
    def fractions(self):
        return self.fractions_[0]

    @property
    def gains(self):
        return self.gains_[0][0]


def own(**kw):
    """``Own`` with members replaced: ``masses=...`` and so on (wrapped so that they are not
    pytree leaves, as a property computed from fields would be)."""
    wrap = {"masses": lambda v: (v,), "fractions": lambda v: (v,), "gains": lambda v: ((v,),)}
    return Own(**{k + "_": wrap[k](v) for k, v in kw.items()})


@scene_dataclass
class NoGains(SceneModel):
    x: float = 1.0
    species = ("1", "2")
    masses = (1.0, 1.0)
    fractions = (0.5, 0.5)


@scene_dataclass
class ThreeNames(SceneModel):
    x: float = 1.0
    species = ("1", "2", "3")
    masses = (1.0, 1.0)
    fractions = (0.5, 0.5)
    gains = ((0.5, 0.5), (0.5, 0.5))


OWN_CASES = [
    (lambda: own(masses=(-1.0, 2.0)), "masses"),
    (lambda: own(masses=(1.0, 0.0)), "masses"),
    (lambda: own(masses=(1.0, NAN)), "masses"),
    (lambda: own(masses=2.0), "masses"),  # a bare float
    (lambda: own(masses=(1.0,)), "masses"),
    (lambda: own(gains=((0.75, NAN), (0.8, 0.75))), "gains"),
    (lambda: own(gains=((0.75, -0.5), (0.8, 0.75))), "gains"),
    (lambda: own(gains=((0.75, 2.5), (0.8, 0.75))), "gains"),
    (lambda: own(gains=((0.75,),)), "gains"),  # 1 x 1 for two species
    (lambda: own(gains=((0.75, 0.5), (0.8,))), "gains"),  # ragged
    (lambda: own(fractions=(0.3, 0.3)), "fractions"),
    (lambda: own(fractions=(1.2, -0.2)), "fractions"),
    (lambda: NoGains(), "gains"),
    (lambda: ThreeNames(), "masses"),
]


@pytest.mark.parametrize("i", range(len(OWN_CASES)))
def test_own_scene_is_checked_before_any_work(i, monkeypatch):
    """simulate, plan and beck_test share one check of the scene protocol, before any work."""
    import superstat
    import superstat.collisions as col

    make, name = OWN_CASES[i]
    before = advance._cache_size()
    _raises_naming(lambda: simulate(KEY, make(), n_particles=64, times=[1.0]), name)
    assert advance._cache_size() == before

    def boom(*a, **k):  # pragma: no cover - must not be reached
        raise AssertionError("simulated before the scene was checked")

    monkeypatch.setattr(col, "simulate", boom)
    _raises_naming(lambda: superstat.plan(make()), name)
    _raises_naming(lambda: superstat.beck_test(make()), name)


def test_good_own_scene_passes_the_check():
    from superstat.scenes import check_scene

    check_scene(Own())
    check_scene(Mixture(m1=2.0, m2=1.0, p=np.array([0.2, 0.7]), r11=0.9, r22=0.9, r12=0.9))


def test_a_class_instead_of_a_scene_is_refused_clearly(monkeypatch):
    import superstat
    import superstat.collisions as col

    monkeypatch.setattr(col, "simulate", lambda *a, **k: pytest.fail("simulated"))
    for fn in (lambda: simulate(KEY, PureGas, n_particles=64, times=[1.0]),
               lambda: superstat.plan(Mixture), lambda: superstat.beck_test(Own),
               lambda: FromCollisions(KEY, PureGas, n_particles=64, times=[1.0], tau=1.0)):
        msg = _raises_naming(fn, "scene", error=TypeError)
        assert "the class" in msg and "instance" in msg


# ------------------------------------------------------------- batch fraction, two routes
def test_batch_default_fraction_is_one_rule_on_both_routes():
    """``scheme=Batch()`` and ``method="batch"`` give the same configuration: the default
    fraction raised to 2/N at N = 64; an exact-scheme fraction is refused on both."""
    from superstat.collisions.config import make_config
    from superstat.collisions.simulation import _scheme_arguments

    cfgs = [make_config(PureGas(r=0.5), n_particles=64, method=m, fraction=f)
            for m, f in (_scheme_arguments(Batch(), None, None),
                         _scheme_arguments(None, "batch", None))]
    assert cfgs[0] == cfgs[1] and cfgs[0].fraction == 2 / 64
    assert _scheme_arguments(Batch(0.25), None, None) == _scheme_arguments(None, "batch", 0.25)
    for route in ((None, "exact", 0.1), ("exact", None, 0.1)):
        _raises_naming(lambda route=route: _scheme_arguments(*route), "fraction")
    msg = _raises_naming(lambda: _scheme_arguments(None, "exact", np.float64(0.1)), "fraction")
    assert "fraction=0.1 " in msg  # a plain number, not np.float64(0.1)


def test_sweep_mixing_fixed_and_swept_fields_is_accepted(monkeypatch):
    """docs/scenes.md: a sweep over some fields, the others fixed, runs (the fixed ones are
    repeated per member) and reaches the simulation itself."""
    from superstat.collisions import simulation
    from superstat.scenes import sweep_of

    sc = Mixture(p=np.array([0.5, 0.25]), **MIX)
    full = sweep_of(sc, 2)
    assert all(np.shape(getattr(full, k)) == (2,) for k in ("m1", "m2", "p", "r11"))
    np.testing.assert_array_equal(full.m1, [2.0, 2.0])

    class Reached(Exception):
        pass

    def reached(key, scene, *a, **k):
        assert np.shape(scene.m1) == (2,)
        raise Reached

    monkeypatch.setattr(simulation, "init_ensemble", reached)
    with pytest.raises(Reached):
        simulate(KEY, sc, n_particles=64, n_ensembles=2, times=[1.0], backend="jax")


# ------------------------------------------------------------------ plan and beck_test
def _no_simulate(monkeypatch):
    import superstat.collisions as col

    monkeypatch.setattr(col, "simulate", lambda *a, **k: pytest.fail("simulated"))


def test_given_settings_over_budget_are_refused_before_simulating(monkeypatch):
    """The budget holds for settings the user gives as for planned ones."""
    import superstat

    _no_simulate(monkeypatch)
    msg = _raises_naming(lambda: superstat.beck_test(PureGas(r=0.5), n_particles=2000,
                                                     n_ensembles=2, t=1e9), "budget_s")
    assert _names(msg, "n_particles") and _names(msg, "t") and "predicted to cost" in msg


def test_settings_given_with_a_plan_are_refused(monkeypatch):
    import superstat

    _no_simulate(monkeypatch)
    p = superstat.plan(PureGas(r=0.5), n_particles=2000, n_ensembles=4, t=20.0)
    for kw, name in ((dict(q=0.3), "q"), (dict(budget_s=10.0), "budget_s"),
                     (dict(backend="jax"), "backend")):
        _raises_naming(lambda kw=kw: superstat.beck_test(PureGas(r=0.5), plan=p, **kw), name)


def test_plan_takes_a_one_element_q():
    import superstat

    p = superstat.plan(PureGas(r=0.5), q=[0.1], n_particles=2000, n_ensembles=2, t=5.0)
    assert p.q == 0.1


def test_mixture_mass_ratio_beyond_float64_is_refused_quickly():
    """m2/m1 = 1e300: refused naming the mass ratio and its range, not a NaN truth."""
    import time

    import superstat

    t0 = time.perf_counter()
    msg = _raises_naming(lambda: superstat.plan(Mixture(1.0, 1e300, 0.5, 0.5, 0.5, 0.5)), "m2")
    assert "[1.49e-154, 6.7e+153]" in msg and time.perf_counter() - t0 < 5.0
    _raises_naming(lambda: superstat.plan(Mixture(1e300, 1.0, 0.5, 0.5, 0.5, 0.5)), "m1")


# ----------------------------------------------------------------------- result paths
@pytest.mark.parametrize("bad", [5, None, b"out.json", ""])
def test_result_paths_must_be_paths(bad, tmp_path):
    from superstat.study.result import BeckResult

    res = BeckResult(plan=None, info=None, report=None)  # the path is checked first
    _raises_naming(lambda: res.write_json(bad), "path")
    _raises_naming(lambda: res.plot(bad), "outdir")
    _raises_naming(lambda: res.write_json(tmp_path), "path")
    (tmp_path / "f").write_text("x")
    _raises_naming(lambda: res.plot(tmp_path / "f"), "outdir")


# -------------------------------------------------------------------------- checkpoints
def test_checkpoint_of_another_n_particles_names_n_particles():
    """The exact scheme counts time in events, N per unit of t: the times differ too, but
    the setting named is the one the user changed."""
    import json

    from superstat.collisions import _checkpoint
    from superstat.collisions.config import make_config

    def fp(n):
        cfg = make_config(PureGas(r=0.5), n_particles=n, method="exact")
        return _checkpoint.fingerprint(cfg, PureGas(r=0.5), [n * 1, n * 2], 1,
                                       np.zeros((1, 2), np.uint32), ("velocities",))

    z = {"settings": np.array(json.dumps(fp(64).settings))}
    with pytest.raises(_checkpoint._Bad) as info:
        _checkpoint._compare_settings(z, fp(128))
    assert "'n_particles'" in str(info.value) and "'times'" not in str(info.value)


def test_text_file_as_checkpoint_is_not_a_checkpoint(tmp_path):
    from superstat.collisions import _checkpoint

    path = tmp_path / "notes.npz"
    path.write_text("t,c\n1,2\n")
    with pytest.raises(ValueError) as info:
        _checkpoint.load(path, None, None, None, units=None, stops=None, big=None)
    assert "not a checkpoint" in str(info.value) and "pickled" not in str(info.value)


# ------------------------------------------------------------------ examples/beck_n3.py
def _beck_n3():
    import importlib.util
    import pathlib

    path = pathlib.Path(__file__).resolve().parents[1] / "examples" / "beck_n3.py"
    spec = importlib.util.spec_from_file_location("beck_n3_script", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("args, flag", [
    (["--json", "{tmp}"], "--json"),  # a folder
    (["--json", "/proc/superstat.json"], "--json"),  # no file can be made there, even by root
    (["--json", "{tmp}/missing/out.json"], "--json"),
    (["--outdir", "/proc/x"], "--outdir"),
    (["--outdir", "{tmp}/a_file"], "--outdir"),
    (["--particles", "2000", "--ensembles", "2", "--t", "1e9", "--no-figures"], "--budget"),
])
def test_beck_n3_refuses_before_any_work(args, flag, tmp_path, capsys, monkeypatch):
    """Exit 2 naming the flag, before anything is simulated (the outputs are checked first,
    and given settings against the budget)."""
    _no_simulate(monkeypatch)
    (tmp_path / "a_file").write_text("x")
    with pytest.raises(SystemExit) as info:
        _beck_n3().main([a.format(tmp=tmp_path) for a in args])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert _names(err, flag), err
