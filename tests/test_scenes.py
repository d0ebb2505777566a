"""Scenes: validation before compilation, pytree behaviour, sweeps."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from superstat.scenes import Impurity, Mixture, PureGas


@pytest.mark.parametrize(
    "make, name",
    [
        (lambda: PureGas(r=1.5), "r"),
        (lambda: PureGas(r=-0.1), "r"),
        (lambda: PureGas(r=math.nan), "r"),
        (lambda: Mixture(m1=0.0, m2=1.0, p=0.5, r11=1, r22=1, r12=1), "m1"),
        (lambda: Mixture(m1=1.0, m2=-2.0, p=0.5, r11=1, r22=1, r12=1), "m2"),
        (lambda: Mixture(m1=1.0, m2=1.0, p=1.2, r11=1, r22=1, r12=1), "p"),
        (lambda: Mixture(m1=1.0, m2=1.0, p=0.5, r11=2, r22=1, r12=1), "r11"),
        (lambda: Mixture(m1=1.0, m2=1.0, p=0.5, r11=1, r22=1, r12=math.inf), "r12"),
        (lambda: Mixture(m1=math.inf, m2=1.0, p=0.5, r11=1, r22=1, r12=1), "m1"),
        (lambda: Impurity(r=0.5, r0=-1.0, mass_ratio=2.0), "r0"),
        (lambda: Impurity(r=0.5, r0=0.5, mass_ratio=0.0), "mass_ratio"),
        (lambda: PureGas(r=np.array([0.5, 1.2])), "r"),
    ],
)
def test_bad_values_name_the_parameter(make, name):
    with pytest.raises(ValueError, match=rf"^{name} must"):
        make()


def test_scenes_are_pytrees_of_physical_fields():
    sc = Mixture(m1=2.0, m2=1.0, p=0.25, r11=0.9, r22=0.8, r12=0.7)
    leaves, tree = jax.tree_util.tree_flatten(sc)
    assert leaves == [2.0, 1.0, 0.25, 0.9, 0.8, 0.7]
    assert jax.tree_util.tree_unflatten(tree, leaves) == sc


def test_vmap_and_jit_over_scene_fields():
    def cooling(scene):
        return (1 - scene.r**2) / 2

    rs = jnp.array([0.0, 0.5, 1.0])
    out = jax.vmap(cooling)(PureGas(r=rs))
    np.testing.assert_allclose(out, [0.5, 0.375, 0.0])
    assert float(jax.jit(cooling)(PureGas(r=0.5))) == pytest.approx(0.375)
    assert float(jax.jit(lambda s: s.mass_ratio)(Impurity(r=0.1, r0=0.2, mass_ratio=3.0))) == 3.0


def test_mass_ratio_range_is_where_squared_variances_stay_normal_float64():
    """The planned mass ratios: the variance ratio 1/M and its square stay normal float64
    numbers at both ends, and a mixture just outside is refused naming m2/m1."""
    from superstat.scenes import MASS_RATIO_RANGE

    tiny = np.finfo(np.float64).tiny
    lo, hi = MASS_RATIO_RANGE
    assert (1.0 / hi) ** 2 >= tiny and lo**2 >= tiny
    assert (1.0 / (4 * hi)) ** 2 < tiny and (lo / 4) ** 2 < tiny
    Mixture(1.0, hi, 0.5, 0.5, 0.5, 0.5).check_mean_field()
    Mixture(1.0, lo, 0.5, 0.5, 0.5, 0.5).check_mean_field()
    for m2 in (2 * hi, lo / 2):
        with pytest.raises(ValueError,
                           match=r"mass ratio m2/m1 must be in \[1\.49e-154, 6\.7e\+153\]"):
            Mixture(1.0, m2, 0.5, 0.5, 0.5, 0.5).check_mean_field()


def test_scene_fields_beyond_float32_are_an_overflow():
    from superstat.scenes import check_scene_dtype

    check_scene_dtype(Mixture(1.0, 1e30, 0.5, 0.5, 0.5, 0.5), "float32")
    with pytest.raises(ValueError, match=r"^m2 = 1e\+40 is out of the range of float32 \(it would "
                                         r"overflow to inf\)"):
        check_scene_dtype(Mixture(1.0, 1e40, 0.5, 0.5, 0.5, 0.5), "float32")
    check_scene_dtype(Mixture(1.0, 1e40, 0.5, 0.5, 0.5, 0.5), "float64")
