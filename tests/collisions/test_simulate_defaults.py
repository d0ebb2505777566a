"""simulate()'s defaults: one default scheme with plan() and beck_test(), and the fastest
route for the device (the compiled CPU loop of either scheme where numba and a CPU are
there, JAX on an accelerator, JAX where an option needs it), with the reason stated."""

import inspect

import jax
import pytest

import superstat
from superstat.collisions import numba_exact, schemes, simulate
from superstat.collisions.simulation import _scheme_arguments
from superstat.scenes import PureGas, SceneModel, scene_dataclass

KEY = jax.random.key(0)
GAS = PureGas(r=0.5)


def test_one_default_scheme_everywhere():
    """simulate, plan and beck_test leave the scheme to DEFAULT_SCHEME (the exact one)."""
    assert schemes.DEFAULT_SCHEME == schemes.Exact()
    assert schemes.as_scheme(None) is schemes.DEFAULT_SCHEME
    for fn in (superstat.simulate, superstat.plan, superstat.beck_test):
        assert inspect.signature(fn).parameters["scheme"].default is None, fn
    # what simulate hands its lower layers when neither scheme nor method is given
    assert _scheme_arguments(None, None, None) == (schemes.DEFAULT_SCHEME.name, None)


@pytest.mark.skipif(not numba_exact.available(), reason="numba is not installed")
@pytest.mark.parametrize("method", ["exact", "batch"])
def test_default_backend_on_a_cpu_is_the_compiled_loop(method):
    """Both schemes run the numba loop by default on a CPU, and the run says why."""
    assert jax.default_backend() == "cpu"
    run = simulate(KEY, GAS, n_particles=64, times=[1.0], method=method, observe=("S",))
    assert run.backend == "numba" and "backend='auto'" in run.backend_reason
    assert run.method == method
    assert schemes.choose_backend("auto", method) == "numba"


@pytest.mark.parametrize("method", ["exact", "batch"])
def test_default_backend_on_an_accelerator_is_jax(monkeypatch, method):
    monkeypatch.setattr(jax, "default_backend", lambda: "gpu")
    assert schemes.choose_backend("auto", method) == "jax"


def test_a_given_sharding_runs_on_jax_and_says_so():
    mesh = jax.sharding.Mesh(jax.devices()[:1], ("e",))
    sh = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("e"))
    run = simulate(KEY, GAS, n_particles=64, times=[1.0], method="batch", sharding=sh,
                   observe=("S",))
    assert run.backend == "jax" and "sharding" in run.backend_reason


@scene_dataclass
class FourSpecies(SceneModel):
    """Four equal species of one restitution (more than the compiled loops take)."""

    r: float

    species = ("1", "2", "3", "4")
    masses = (1.0, 1.0, 1.0, 1.0)
    fractions = (0.25, 0.25, 0.25, 0.25)

    @property
    def gains(self):
        g = (1.0 + self.r) / 2.0
        return ((g,) * 4,) * 4


@pytest.mark.skipif(not numba_exact.available(), reason="numba is not installed")
def test_a_scene_the_compiled_loop_cannot_take_runs_on_jax_and_says_so():
    """Under the default a 4-species scene falls back to JAX (reason stated); asked for
    numba explicitly, it is refused naming the limit."""
    run = simulate(KEY, FourSpecies(0.5), n_particles=64, times=[0.5], method="batch",
                   observe=("S",))
    assert run.backend == "jax" and "at most 3 species" in run.backend_reason
    with pytest.raises(ValueError, match="at most 3 species"):
        simulate(KEY, FourSpecies(0.5), n_particles=64, times=[0.5], method="batch",
                 backend="numba")


def test_a_fraction_without_a_scheme_is_refused_naming_the_default():
    with pytest.raises(ValueError, match="default scheme is 'exact'"):
        simulate(KEY, GAS, n_particles=64, times=[1.0], fraction=0.1)
