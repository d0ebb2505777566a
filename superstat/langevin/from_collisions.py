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
  species), :math:`f_{ab} = (1 + r_{ab}) m_b/(m_a + m_b)` per partner, Eq. (1).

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


def _pool(arr, keep):
    a = np.asarray(arr)
    return a[:, keep].reshape(-1)


def from_collision_run(run, scene, *, tau, species=None, keep=None, scale=None, gamma=None):
    """Build a :class:`FromSamples` source from an existing collision run.

    ``run.velocities`` has shape (n_ensembles, n_times, N); ``keep`` selects
    snapshot indices along the time axis (default: all). For a mixture,
    ``species`` is the label (as it appears in ``run.species``) of the test
    particle; labels sorted ascending are taken as species 1, 2.
    """
    name = type(scene).__name__
    n_times = np.asarray(run.velocities).shape[1]
    keep = np.arange(n_times) if keep is None else np.atleast_1d(np.arange(n_times)[keep])
    common = dict(tau=tau, scale=scale, gamma=gamma)
    if name == "PureGas":
        return FromSamples(_pool(run.velocities, keep), f_ab=(1 + float(scene.r)) / 2, **common)
    if name == "Impurity":
        f = (1 + float(scene.r0)) / (1 + float(scene.mass_ratio))
        return FromSamples(
            _pool(run.impurity_velocities, keep),
            partner_velocities=_pool(run.velocities, keep),
            f_ab=f,
            **common,
        )
    if name == "Mixture":
        labels = np.asarray(run.species)
        uniq = np.unique(labels)
        if species is None or species not in uniq:
            raise ValueError(f"species must be one of the labels {uniq.tolist()}, got {species!r}")
        mass = {uniq[0]: float(scene.m1), uniq[-1]: float(scene.m2)}
        r = {
            (uniq[0], uniq[0]): float(scene.r11),
            (uniq[-1], uniq[-1]): float(scene.r22),
            (uniq[0], uniq[-1]): float(scene.r12),
            (uniq[-1], uniq[0]): float(scene.r12),
        }
        vel = np.asarray(run.velocities)[:, keep]  # (E, K, N)
        own = vel[..., labels == species].reshape(-1)
        partners = vel.reshape(-1)
        lab = np.broadcast_to(labels, vel.shape).reshape(-1)
        ma = mass[species]
        f = np.array([(1 + r[(species, b)]) * mass[b] / (ma + mass[b]) for b in uniq])
        f_per = f[np.searchsorted(uniq, lab)]
        return FromSamples(own, partner_velocities=partners, partner_f=f_per, **common)
    raise ValueError(f"scene must be PureGas, Mixture or Impurity, got {name}")


def _check_before_run(scene, times, *, tau, species, keep, scale, gamma):
    positive_if_number("tau", tau)
    if tau is None or isinstance(tau, str):
        raise ValueError(f"tau must be a positive number, got {tau!r}")
    if scale is not None:
        positive_if_number("scale", scale)
    if gamma is not None:
        positive_if_number("gamma", gamma)
    name = type(scene).__name__
    if name not in ("PureGas", "Mixture", "Impurity"):
        raise ValueError(f"scene must be PureGas, Mixture or Impurity, got {name}")
    if name == "Mixture" and species not in (1, 2):
        raise ValueError(f"species must be one of the labels [1, 2] for a Mixture, got {species!r}")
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
    try:
        from superstat import collisions
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise ImportError("FromCollisions needs superstat.collisions") from exc
    run = collisions.simulate(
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
