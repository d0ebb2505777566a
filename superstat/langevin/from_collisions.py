r"""Beta from the collision Monte Carlo: :math:`v_{rel}` with real collision statistics.

:func:`FromCollisions` runs :func:`superstat.collisions.simulate` once (before
the Langevin run, outside any compiled code) and returns a
:class:`~superstat.langevin.derived.FromSamples` source whose pools are the
run's scaled velocities :math:`c = v/v_0(t)` at the kept snapshot times, pooled
over ensembles. Each renewal of the Langevin path is then one collision drawn
from the gas, Eq. (5)-(8):

- pure gas (``PureGas(r)``): :math:`v_{rel} = c_i - c_j`, :math:`f = (1 + r)/2`;
- impurity limit (``Impurity(r, r0, mass_ratio)``): :math:`v_i` from the
  impurities, :math:`v_j` from the fluid, :math:`f = (1 + r_0)/(1 + M/m)`;
- mixture (``Mixture(m1, m2, p, r11, r22, r12)``): :math:`v_i` from the chosen
  species, partners from all particles (partners are chosen regardless of
  species), :math:`f_{ab} = (1 + r_{ab}) m_b/(m_a + m_b)` per partner, Eq. (1);
- a scene of one's own (docs/scenes.md): :math:`v_i` from the chosen species
  (a passive one: its rows, ``run.impurity_velocities``), partners from all
  colliding particles, :math:`f_{ab} = g_{ab}` per partner.

Every :math:`f` is read off the scene's ``gains`` (the scene is the one source
of its collision channels).

What it is not: the gas is not stepped in lock-step with the Langevin path;
the snapshots stand for the gas's scaling state (stationary in scaled units).

Example::

    src = FromCollisions(jax.random.key(1), PureGas(r=0.5), n_particles=4096,
                         times=[20.0, 30.0], n_ensembles=4, tau=100.0)
"""

from __future__ import annotations

import numpy as np

from superstat._validation import check_array
from superstat.langevin._checks import positive_if_number
from superstat.langevin.derived import FromSamples

__all__ = ["FromCollisions", "from_collision_run"]


def _rules(scene):
    """The scene's rules (:mod:`superstat.collisions.rules`): which velocities it pools.

    Found by the scene's class (a built-in scene), else read off the scene
    protocol (a scene of one's own, docs/scenes.md).
    """
    from superstat.collisions.rules import rules_for

    return rules_for(scene, article="")


def from_collision_run(run, scene, *, tau, species=None, keep=None, scale=None, gamma=None):
    """Build a :class:`FromSamples` source from an existing collision run.

    ``run.velocities`` has shape (n_ensembles, n_times, N); ``keep`` selects
    snapshot indices along the time axis (default: all). For a mixture,
    ``species`` is the label (as it appears in ``run.species``) of the test
    particle; labels sorted ascending are taken as species 1, 2. What is pooled
    for each scene is its rules' ``pools`` (the list in the module docstring).
    """
    rules = _rules(scene)
    n_times = np.asarray(run.velocities).shape[1]
    keep = np.arange(n_times) if keep is None else np.atleast_1d(np.arange(n_times)[keep])
    pools = rules.pools(run, scene, keep, species)
    return FromSamples(pools.pop("samples"), **pools, tau=tau, scale=scale, gamma=gamma)


def _check_before_run(scene, times, *, tau, species, keep, scale, gamma):
    from superstat.scenes import check_scene

    check_scene(scene)  # the one check of a scene, as simulate makes it
    positive_if_number("tau", tau)
    if tau is None or isinstance(tau, str):
        raise ValueError(f"tau must be a positive number, got {tau!r}")
    if scale is not None:
        positive_if_number("scale", scale)
    if gamma is not None:
        positive_if_number("gamma", gamma)
    _rules(scene).check_source(scene, species)
    if keep is not None:
        n_times = int(np.size(check_array("times", times, ndim=(0, 1))))
        try:
            np.atleast_1d(np.arange(n_times)[keep])
        except (IndexError, TypeError, ValueError) as exc:
            raise ValueError(
                f"keep must select snapshot indices in [0, {n_times - 1}] (one per time), "
                f"got {keep!r}"
            ) from exc


def FromCollisions(  # noqa: N802 - a source constructor, named like the other sources
    key,
    scene,
    *,
    n_particles,
    times,
    tau,
    n_ensembles=1,
    species=None,
    keep=None,
    scale=None,
    gamma=None,
    dtype="float64",
    **simulate_kwargs,
):
    """Run the collision Monte Carlo and return a :class:`FromSamples` source.

    The source's own settings (``tau``, ``scale``, ``gamma``, ``species``,
    ``keep``) are validated before the collision run, so bad input costs no
    simulation.
    """
    _check_before_run(scene, times, tau=tau, species=species, keep=keep, scale=scale,
                      gamma=gamma)
    from superstat.collisions.simulation import simulate

    run = simulate(
        key,
        scene,
        n_particles=n_particles,
        times=times,
        n_ensembles=n_ensembles,
        dtype=dtype,
        **simulate_kwargs,
    )
    return from_collision_run(
        run, scene, tau=tau, species=species, keep=keep, scale=scale, gamma=gamma
    )
