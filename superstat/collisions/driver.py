"""The ensemble loop: advance every member to a common stop.

Members are independent: member e uses its own key, and its step ``s`` uses
``fold_in(key_e, s)``, so its result does not depend on which other members run
beside it, nor on where a run was stopped and resumed. The loop is over steps
of an all-members step function (not a vmap of per-member loops; the members'
particle tables are laid end to end so that one gather and one scatter serve
them all), and a member that is done is masked inside the step (the exact
scheme's ``limit = 0``) instead of by a select over its whole state.

Renormalisation (:func:`~superstat.collisions.state.renormalise`) happens at
every block boundary (at most one unit of t apart) and at every stop.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
from jax import lax

from superstat.collisions.schemes import scheme_of
from superstat.collisions.state import renormalise

__all__ = ["advance"]


def _keys_now(keys, states):
    return jax.vmap(jax.random.fold_in)(keys, states.n_steps)


@functools.partial(jax.jit, static_argnames=("cfg", "scene_axis"))
def advance(states, keys, scene, target_block, target_within, *, cfg, scene_axis=None):
    """Advance batched ``states`` (leading axis: members) to units
    ``target_block * B + target_within``; returns the states (renormalised).
    """
    big = cfg.units_per_block
    vren = jax.vmap(lambda s, sc: renormalise(s, sc, cfg), in_axes=(0, scene_axis))

    code = scheme_of(cfg)

    def inner(states, wt):
        return code.advance_within(states, wt, lambda s: _keys_now(keys, s), scene, cfg,
                                   scene_axis)

    def cond(states):
        blk, wit = states.block[0], states.within[0]
        return (blk < target_block) | ((blk == target_block) & (wit < target_within))

    def body(states):
        wt = jnp.where(states.block[0] == target_block, target_within, big).astype(jnp.int32)
        states = inner(states, wt)
        states = vren(states, scene)
        roll = states.within >= big
        return states._replace(
            block=jnp.where(roll, states.block + 1, states.block),
            within=jnp.where(roll, 0, states.within),
        )

    return lax.while_loop(cond, body, states)
