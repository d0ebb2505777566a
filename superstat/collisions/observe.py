"""Observables of one member, computed on the fly at the requested times.

All in the units of :mod:`superstat.collisions.state`: velocities scaled by
``v0(t)``, conditional variances S by ``v0(t)^2 exp(log_S_scale)``
(``log_S_scale`` 0 unless S had to be kept in range) and temperatures in
units of the initial temperature ``T0``.
Species temperatures are ``T_a = m_a <v_a^2>`` (docs/theory.md §3.1); for
the Impurity scene the two "species" are the fluid and the impurities
(``T_imp = M <w^2>``); each scene's measurement is in its module of
:mod:`superstat.collisions.rules`. A mixture with an empty species (``round(p N)`` equal
to 0 or N) is refused by :func:`~superstat.collisions.simulate` before it runs.
"""

from __future__ import annotations

import math

import jax.numpy as jnp

from superstat.collisions.rules import rules_for

__all__ = ["observe_member"]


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
        out["log_S_scale"] = state.S_exp * jnp.asarray(math.log(2.0), state.x.dtype)
        if cfg.n_impurities:
            out["impurity_S"] = state.x[n:, 1]
    if "temperature" in names:
        out["log_temperature"] = rules_for(scene).log_temperatures(state, scene, cfg)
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
