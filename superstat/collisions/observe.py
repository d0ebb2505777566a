"""Observables of one member, computed on the fly at the requested times.

All in the units of :mod:`superstat.collisions.state`: velocities scaled by
``v0(t)`` and temperatures in units of the initial temperature ``T0``.
Species temperatures are ``T_a = m_a <v_a^2>`` (docs/theory.md §3.1); for
the Impurity scene the two "species" are the fluid and the impurities
(``T_imp = M <w^2>``). A mixture with an empty species (``round(p N)`` equal
to 0 or N) is refused by :func:`~superstat.collisions.simulate` before it runs.
"""

from __future__ import annotations

import jax.numpy as jnp

from superstat.collisions.kernels import masses, n_species1

__all__ = ["observe_member"]


def _log_species_temperatures(state, scene, cfg):
    dtype = state.x.dtype
    n = cfg.n_particles
    c = state.x[:, 0]
    two = 2.0 * state.log_v0
    if cfg.kind == "pure":
        return two + jnp.log(jnp.mean(c * c))
    if cfg.kind == "mixture":
        n1 = n_species1(scene, n)
        m = masses(scene, cfg, dtype)
        e = m * c * c
        one = jnp.arange(n) < n1
        t1 = jnp.sum(jnp.where(one, e, 0.0)) / n1
        t2 = jnp.sum(jnp.where(one, 0.0, e)) / (n - n1)
        return two + jnp.log(jnp.stack([t1, t2]))
    tf = jnp.mean(c[:n] ** 2)
    ti = scene.mass_ratio * jnp.mean(c[n:] ** 2)
    return two + jnp.log(jnp.stack([tf, ti]).astype(dtype))


def observe_member(state, scene, cfg, names, ecf_k, hist_edges):
    """A dict of this member's observables (names a tuple of OBSERVABLES)."""
    n = cfg.n_particles
    out = {"log_v0": state.log_v0}
    c = state.x[:n, 0]
    if "velocities" in names:
        out["velocities"] = c
        if cfg.n_impurities:
            out["impurity_velocities"] = state.x[n:, 0]
    if "S" in names:
        out["S"] = state.x[:n, 1]
        if cfg.n_impurities:
            out["impurity_S"] = state.x[n:, 1]
    if "temperature" in names:
        out["log_temperature"] = _log_species_temperatures(state, scene, cfg)
    if "counts" in names:
        out["collision_counts"] = state.counts
    if "ecf" in names:
        out["ecf"] = jnp.mean(jnp.cos(ecf_k[:, None] * c[None, :]), axis=1)
    if "histogram" in names:
        nb = hist_edges.shape[0] - 1
        b = jnp.searchsorted(hist_edges, c, side="right") - 1
        b = jnp.where((c == hist_edges[-1]), nb - 1, b)
        ok = (b >= 0) & (b < nb)
        out["histogram"] = jnp.zeros((nb,), jnp.int32).at[jnp.where(ok, b, nb)].add(1, mode="drop")
    return out
